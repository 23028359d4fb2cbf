"""Vehicle parameters (SI units) and their packed form for compiled kernels.

Figures for the X1 research car are those of Leung et al. (section IV-A, "Experimental Vehicle Platform";
Brown, Funke et al. 2017).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..validation import check_number_fields

GRAVITY = 9.80665
"""Standard gravity g [m/s^2]."""

# Indices into the packed parameter vector read by the compiled kernels (see ``VehicleParams.packed``).
P_M, P_IZZ, P_A, P_B, P_H, P_MU, P_CAF, P_CAR = 0, 1, 2, 3, 4, 5, 6, 7
P_FX_MAX, P_P_MAX, P_FX_MIN, P_BRAKE_FRONT = 8, 9, 10, 11
P_DRAG0, P_DRAG1, P_G = 12, 13, 14
N_PACKED = 15


@dataclass(frozen=True)
class VehicleParams:
    """Single-track vehicle with coupled Fiala tires.

    Lengths in m, masses in kg, forces in N, angles in rad, power in W.
    """

    mass: float
    """m [kg]."""
    izz: float
    """Yaw inertia I_zz [kg m^2]."""
    a: float
    """CG to front axle [m]."""
    b: float
    """CG to rear axle [m]."""
    h: float
    """CG height [m]."""
    mu: float
    """Tire-road friction coefficient [-]."""
    c_alpha_f: float
    """Front axle cornering stiffness [N/rad]."""
    c_alpha_r: float
    """Rear axle cornering stiffness [N/rad]."""
    fx_max: float
    """Drive force limit [N] (also Fx <= p_max / Ux)."""
    p_max: float
    """Drive power limit [W]."""
    fx_min: float
    """Brake force limit [N] (negative)."""
    brake_split_front: float
    """Fraction of a braking force applied at the front axle; drive is 100 % rear."""
    delta_max: float
    """Steering limit |delta| <= delta_max [rad]."""
    delta_rate_max: float
    """Steering slew rate limit [rad/s]."""
    drag_0: float
    """Constant drag [N]: F_drag = -(drag_0 + drag_1 Ux)."""
    drag_1: float
    """Linear drag coefficient [N/(m/s)]."""
    length: float
    """Bounding-box length [m] (box centred on the CG reference point)."""
    width: float
    """Bounding-box width [m]."""
    g: float = GRAVITY
    """Gravity [m/s^2]."""

    def __post_init__(self) -> None:
        check_number_fields(self, nonnegative=("h",), positive=(
            "mass", "izz", "a", "b", "mu", "c_alpha_f", "c_alpha_r", "fx_max", "p_max", "delta_max",
            "delta_rate_max", "length", "width", "g"))
        if self.fx_min >= 0:
            raise ValueError(f"VehicleParams.fx_min must be < 0 (a braking force), got {self.fx_min!r}")
        if not 0.0 <= self.brake_split_front <= 1.0:
            raise ValueError(f"VehicleParams.brake_split_front must be in [0, 1], got {self.brake_split_front!r}")

    @property
    def wheelbase(self) -> float:
        """L = a + b [m]."""
        return self.a + self.b

    @property
    def kappa_max(self) -> float:
        """Largest path curvature at the steering limit, tan(delta_max) / L [1/m]."""
        return math.tan(self.delta_max) / self.wheelbase

    def fx_upper(self, ux: float) -> float:
        """Largest longitudinal force at forward speed ``ux`` [m/s]: min(fx_max, p_max / Ux) [N]."""
        return min(self.fx_max, self.p_max / ux)

    def clip_steering(self, delta: float) -> float:
        """|delta| <= delta_max [rad]."""
        return min(max(delta, -self.delta_max), self.delta_max)

    def slew_steering(self, delta: float, previous: float, dt: float) -> float:
        """``delta`` within delta_rate_max * ``dt`` [s] of the ``previous`` steering [rad]."""
        step = self.delta_rate_max * dt
        return min(max(delta, previous - step), previous + step)

    def clip_input(self, delta: float, fx: float, ux: float) -> tuple[float, float]:
        """Actuator limits: |delta| <= delta_max, fx_min <= Fx <= ``fx_upper(ux)``."""
        return self.clip_steering(delta), min(max(fx, self.fx_min), self.fx_upper(ux))

    def understeer_gradient(self) -> float:
        """K = (m / L) (b / C_af - a / C_ar) [rad/(m/s^2)]; r_ss = Ux delta / (L + K Ux^2)."""
        return self.mass / self.wheelbase * (self.b / self.c_alpha_f - self.a / self.c_alpha_r)

    def packed(self) -> np.ndarray:
        """Parameters as a float64 vector for the compiled kernels (index constants ``P_*``)."""
        p = np.empty(N_PACKED)
        p[P_M], p[P_IZZ], p[P_A], p[P_B], p[P_H] = self.mass, self.izz, self.a, self.b, self.h
        p[P_MU], p[P_CAF], p[P_CAR] = self.mu, self.c_alpha_f, self.c_alpha_r
        p[P_FX_MAX], p[P_P_MAX], p[P_FX_MIN] = self.fx_max, self.p_max, self.fx_min
        p[P_BRAKE_FRONT], p[P_DRAG0], p[P_DRAG1], p[P_G] = (
            self.brake_split_front, self.drag_0, self.drag_1, self.g)
        p.setflags(write=False)
        return p

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


X1 = VehicleParams(
    mass=1964.0,
    izz=2900.0,
    a=1.4978,
    b=1.3722,
    h=0.47,
    mu=0.92,
    c_alpha_f=140e3,
    c_alpha_r=190e3,
    fx_max=5600.0,
    p_max=75e3,
    fx_min=-16793.7,
    brake_split_front=0.6,
    delta_max=math.radians(18.0),
    delta_rate_max=0.344,
    drag_0=241.0,
    drag_1=25.1,
    length=3.797,
    width=1.87,
)
"""The Stanford X1 steer-by-wire car (corner masses 484 / 455 / 521 / 504 kg sum to ``mass``)."""


@dataclass(frozen=True)
class HumanLimits:
    """Input limits of the human's extended unicycle (released code of the paper).

    Friction circle a^2 + (omega v)^2 <= a_max^2, drive a <= min(fx_max/m, p_max/(m v)),
    curvature |omega| <= kappa_max v.
    """

    a_max: float
    """Friction-circle radius [m/s^2] (0.9 mu g)."""
    a_drive_max: float
    """Drive acceleration limit fx_max / m [m/s^2]."""
    power_per_mass: float
    """p_max / m [W/kg]; a <= power_per_mass / v."""
    kappa_max: float
    """Curvature limit [1/m]."""

    @classmethod
    def from_vehicle(cls, p: VehicleParams, friction_fraction: float = 0.9) -> "HumanLimits":
        return cls(a_max=friction_fraction * p.mu * p.g, a_drive_max=p.fx_max / p.mass,
                   power_per_mass=p.p_max / p.mass, kappa_max=p.kappa_max)

    def packed(self) -> np.ndarray:
        out = np.array([self.a_max, self.a_drive_max, self.power_per_mass, self.kappa_max])
        out.setflags(write=False)
        return out


X1_HUMAN = HumanLimits.from_vehicle(X1)
"""Human limits equal to the robot's steady-state limits (as the paper assumes)."""
