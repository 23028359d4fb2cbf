"""Speed bands: the vehicle games on boxes whose Ux and v_H axes cover one band of speeds each.

The paper's box covers 1-12 m/s; a highway pair at 28-30 m/s lies far outside it.  A band set is a
list of overlapping speed intervals [lo, hi] (e.g. 1-12, 10-22, 20-32, 28-40 m/s) at one resolution
(``BandResolution``: node counts of the axes and the x_rel node spacing, solver settings): band b's box is
the paper's box with Ux, v_H in [lo_b, hi_b] and x_rel in [-X_b, X_b].  These diagonal bands hold a pair
only when both speeds lie in one interval (|Ux - v_H| within the 2-4 m/s overlaps at the edges); a set may
add cross boxes (``band_set``'s ``cross``: Ux over interval i, v_H over interval j), which answer the pairs
no diagonal band holds, e.g. a robot merging at 15 m/s beside 27 m/s traffic (10-22 x 20-32).  For a box
with Ux in [a, b] and v_H in [c, d] (``x_extent``; a = c, b = d on the diagonal):

    X_b = L + max(d_brake, d_chase),
    d_brake = max over the box's corner speeds of  max_{t <= T} [s_R(t) - s_H(t)]   (robot behind, both
              braking at their limits: b_R = min(|Fx_min| / m, mu g), b_H = a_max; s(t) the distance
              braked in t),
    d_chase = max(0, d - a) min(T, t_chase)   (a faster human closing from behind at the box's largest
              relative speed while the robot dodges; t_chase = ``CHASE_TIME``),

with L the car length (the boxes touch at |x_rel| = L when aligned) and T the solver horizon.  The
x_rel node count follows from the resolution's spacing (odd, so x_rel = 0 is a node).  The heading and
yaw-rate axes shrink with speed (``angle_extents``), so that their nodes stay where the states are:

    psi_half = asin(min(1, V_LAT / min(a, c)))   (the relative lateral speed v_H sin psi_rel the paper box
                                                   holds at its top speed, V_LAT = 12 m/s: +-pi/2 up to
                                                   12 m/s, +-0.64 rad at 20 m/s, +-0.44 rad at 28 m/s),
    r_half = min(1, 1.25 mu g / a)               (the robot's friction-limited yaw rate at the box's lowest
                                                   Ux, with a 25 % margin for transients; the paper's 1 rad/s
                                                   below 11 m/s).

With the paper's +-pi/2 and +-1 rad/s at 28 m/s the 7 heading and 5 yaw-rate nodes of the cheap
resolution lie 0.52 rad / 0.5 rad/s apart (14 m/s of lateral speed; a spinning car), and the interpolated
gradient there had the wrong sign in r (dV/dr > 0 with the human on the left: the safety row steered the
robot towards it, measured on ``highway_careless``).  States beyond these axes are the off-grid rule's
(clamped within one node spacing, else unverified).  Whether the
unsafe set stays off the x_rel faces is measured, not assumed: ``x_face_check``.  ``BAND_SETS`` holds the
presets: ``bands-paper`` (the paper's resolution per band) and ``bands-cheap`` (coarse-like, tens of
seconds per band on 2 cores); the 8-D slew game's band sets add the steering axis (``bands-slew-cheap``, and
``bands-slew-medium`` at the paper's x_rel and y_rel spacing with the cos/sin(delta) terms, and
``bands-slew-speed``, the same with 9 nodes on each speed axis and the two cross boxes that highway traffic
needs: 10-22 x 20-32 and 20-32 x 10-22 m/s, ``SLEW_SPEED_CROSS``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from .build import AXIS_NAMES, DELTA_RANGE, RANGES, default_game
from .grid import Grid
from .solver import SolverSettings
from .vehicle_game import VehicleGame

CHASE_TIME = 1.5
"""t_chase [s] of ``x_extent``: on the paper's box the unsafe set reaches x_rel = -15 m behind the robot
at 11 m/s closing speed (measured on the paper-grid V), about (15 - L) / 11 = 1 s of closing; 1.5 s adds
a margin."""
SPEED_EDGES = ((1.0, 12.0), (10.0, 22.0), (20.0, 32.0), (28.0, 40.0))
"""The band set's speed intervals [m/s] (Ux and v_H alike); neighbours overlap by 2-4 m/s."""
V_LAT = 12.0
"""[m/s] of ``angle_extents``: the paper box's top speed (at which its +-pi/2 heading axis ends)."""
YAW_MARGIN = 1.25
"""Margin over the friction-limited yaw rate mu g / Ux of ``angle_extents``."""
X_AXIS, PSI_AXIS, UX_AXIS, VH_AXIS, R_AXIS = 0, 2, 3, 5, 6


@dataclass(frozen=True)
class BandResolution:
    """Node counts of the axes other than x_rel (y, psi, Ux, Uy, v_H, r and, for the 8-D slew game, delta:
    0 = the 7-D game), the x_rel node spacing [m], the solver settings of every band and whether the game
    keeps the bicycle's cos/sin(delta) terms (``VehicleGame.steer_terms``: the plant's model)."""

    x_spacing: float
    shape: tuple[int, ...]
    settings: SolverSettings
    delta_nodes: int = 0
    steer_terms: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.x_spacing) and self.x_spacing > 0):
            raise ValueError(f"BandResolution.x_spacing must be > 0 m, got {self.x_spacing!r}")
        if len(self.shape) != 6 or any(int(n) != n or n < 2 for n in self.shape):
            raise ValueError(f"BandResolution.shape needs 6 integer sizes >= 2 (y, psi, Ux, Uy, v_H, r), got {self.shape}")
        if self.delta_nodes != 0 and self.delta_nodes < 2:
            raise ValueError(f"BandResolution.delta_nodes must be 0 (7-D) or >= 2, got {self.delta_nodes!r}")


@dataclass(frozen=True)
class Band:
    """One band: its Ux interval [m/s], its grid, solver settings and game; ``human_speeds`` the v_H interval of
    a cross box (None: the same as Ux, a diagonal band)."""

    speeds: tuple[float, float]
    grid: Grid
    settings: SolverSettings
    game: VehicleGame
    human_speeds: tuple[float, float] | None = None

    @property
    def vh_speeds(self) -> tuple[float, float]:
        return self.speeds if self.human_speeds is None else self.human_speeds

    @property
    def cross(self) -> bool:
        return self.human_speeds is not None

    @property
    def label(self) -> str:
        lab = f"{self.speeds[0]:g}-{self.speeds[1]:g}"
        return lab + (f"x{self.human_speeds[0]:g}-{self.human_speeds[1]:g}" if self.cross else "")


@dataclass(frozen=True)
class BandSet:
    """A preset: overlapping bands at one resolution, the diagonal ones first (sorted by speed), then the cross
    boxes; ``edge`` [m/s] is the hysteresis depth of ``banded``."""

    name: str
    bands: tuple[Band, ...]
    note: str
    edge: float = 0.5

    @property
    def diagonal(self) -> tuple[Band, ...]:
        return tuple(b for b in self.bands if not b.cross)

    @property
    def speed_range(self) -> tuple[float, float]:
        """Speeds [m/s] some band covers."""
        return self.diagonal[0].speeds[0], self.diagonal[-1].speeds[1]

    def boxes(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(Ux intervals (n, 2), v_H intervals (n, 2), number of diagonal bands): ``banded.select_bands``'s input."""
        return (np.array([b.speeds for b in self.bands], dtype=float),
                np.array([b.vh_speeds for b in self.bands], dtype=float), len(self.diagonal))


def braking_closure(ux: float, vh: float, horizon: float, params: VehicleParams = X1,
                    limits: HumanLimits = X1_HUMAN, samples: int = 2001) -> float:
    """max_{t <= horizon} [s_R(t) - s_H(t)] [m]: the gap a robot behind at ``ux`` closes on a human ahead at
    ``vh`` when both brake at their limits (b_R = min(|Fx_min| / m, mu g), b_H = a_max) from t = 0."""
    b_r = min(-params.fx_min / params.mass, params.mu * params.g)
    b_h = limits.a_max
    t = np.linspace(0.0, horizon, samples)

    def braked(v0: float, b: float) -> np.ndarray:
        tt = np.minimum(t, v0 / b)
        return v0 * tt - 0.5 * b * tt ** 2

    return float(np.max(braked(ux, b_r) - braked(vh, b_h)))


def x_extent(speeds: tuple[float, float], horizon: float, params: VehicleParams = X1,
             limits: HumanLimits = X1_HUMAN, human_speeds: tuple[float, float] | None = None) -> float:
    """X_b [m] of the module doc for a box with Ux over ``speeds`` and v_H over ``human_speeds`` (None: the
    same, a diagonal band)."""
    lo, hi = speeds
    vlo, vhi = speeds if human_speeds is None else human_speeds
    d_brake = max(braking_closure(ux, vh, horizon, params, limits) for ux in (lo, hi) for vh in (vlo, vhi))
    d_chase = max(0.0, vhi - lo) * min(horizon, CHASE_TIME)
    return params.length + max(d_brake, d_chase)


def angle_extents(speeds: tuple[float, float], params: VehicleParams = X1,
                  human_speeds: tuple[float, float] | None = None) -> tuple[float, float]:
    """(psi_half [rad], r_half [rad/s]) of the module doc for a box with Ux over ``speeds`` and v_H over
    ``human_speeds`` (None: the same), capped at the paper box's (``build.RANGES``)."""
    lo = speeds[0]
    lo_both = lo if human_speeds is None else min(lo, human_speeds[0])
    psi_cap, r_cap = RANGES[PSI_AXIS][1], RANGES[R_AXIS][1]
    return (min(psi_cap, math.asin(min(1.0, V_LAT / lo_both))),
            min(r_cap, YAW_MARGIN * params.mu * params.g / lo))


def _interval(speeds) -> tuple[float, float]:
    lo, hi = float(speeds[0]), float(speeds[1])
    if not 0 < lo < hi:
        raise ValueError(f"a speed band needs 0 < lo < hi m/s, got {speeds}")
    return lo, hi


def band_grid(speeds: tuple[float, float], resolution: BandResolution, params: VehicleParams = X1,
              limits: HumanLimits = X1_HUMAN, human_speeds: tuple[float, float] | None = None) -> Grid:
    """The band's grid: the paper's box (``build.RANGES``) with Ux over ``speeds`` and v_H over ``human_speeds``
    (None: the same), x_rel over +-``x_extent`` and psi_rel, r over +-``angle_extents``, at ``resolution``
    (x_rel nodes: the odd count whose spacing is at most x_spacing)."""
    lo, hi = _interval(speeds)
    vh = None if human_speeds is None else _interval(human_speeds)
    half = x_extent((lo, hi), resolution.settings.horizon, params, limits, vh)
    nx = 2 * math.ceil(half / resolution.x_spacing) + 1
    ranges = [(-half, half)] + list(RANGES[1:])
    ranges[UX_AXIS] = (lo, hi)
    ranges[VH_AXIS] = (lo, hi) if vh is None else vh
    psi_half, r_half = angle_extents((lo, hi), params, vh)
    ranges[PSI_AXIS], ranges[R_AXIS] = (-psi_half, psi_half), (-r_half, r_half)
    shape = (nx,) + tuple(int(n) for n in resolution.shape)
    names = AXIS_NAMES
    if resolution.delta_nodes:
        ranges.append(DELTA_RANGE)
        shape += (resolution.delta_nodes,)
        names += ("delta",)
    return Grid(tuple(r[0] for r in ranges), tuple(r[1] for r in ranges), shape, (False,) * len(shape), names)


def band_set(name: str, resolution: BandResolution, edges=SPEED_EDGES, note: str = "", edge: float = 0.5,
             cross=()) -> BandSet:
    """A ``BandSet`` of the speed intervals ``edges`` (sorted, each overlapping the next by more than
    2 ``edge``, so that the hysteresis has room) at ``resolution``, plus a cross box per (i, j) in ``cross``
    (i != j indices into ``edges``: Ux over edges[i], v_H over edges[j])."""
    edges = tuple((float(a), float(b)) for a, b in edges)
    for (a0, b0), (a1, b1) in zip(edges, edges[1:]):
        if not (a0 < a1 and b0 < b1 and b0 - a1 > 2 * edge):
            raise ValueError(f"band set {name!r}: bands {a0:g}-{b0:g} and {a1:g}-{b1:g} must be sorted and overlap "
                             f"by more than 2 edge = {2 * edge:g} m/s")
    cross = tuple((int(i), int(j)) for i, j in cross)
    for i, j in cross:
        if i == j or not (0 <= i < len(edges) and 0 <= j < len(edges)):
            raise ValueError(f"band set {name!r}: cross box {(i, j)} needs two different indices into its "
                             f"{len(edges)} speed intervals")
    if len(set(cross)) != len(cross):
        raise ValueError(f"band set {name!r}: cross boxes {cross} repeat")
    boxes = [(e, None) for e in edges] + [(edges[i], edges[j]) for i, j in cross]
    grids = [band_grid(ux, resolution, human_speeds=vh) for ux, vh in boxes]
    game = default_game(grids[0].ndim, resolution.steer_terms)
    bands = tuple(Band(ux, g, resolution.settings, game, vh) for (ux, vh), g in zip(boxes, grids))
    return BandSet(name, bands, note, edge)


PAPER_RESOLUTION = BandResolution(30.0 / 12, (13, 9, 9, 9, 9, 9), SolverSettings(horizon=5.0, tol=1e-3))
"""The paper's grid per band: x_rel spacing 2.5 m (13 nodes over 30 m), 13 x 9 x 9 x 9 x 9 x 9 elsewhere."""
CHEAP_RESOLUTION = BandResolution(5.0, (9, 7, 5, 5, 5, 5), SolverSettings(horizon=2.0, tol=1e-3))
"""The ``coarse`` preset's axes but x_rel spacing 5 m and horizon 2 s: tens of seconds per band."""
SLEW_MEDIUM_RESOLUTION = BandResolution(30.0 / 12, (13, 7, 5, 5, 5, 5), SolverSettings(horizon=2.0, tol=1e-3), 5,
                                        steer_terms=True)
"""The 8-D slew game at the paper's x_rel and y_rel spacing (2.5 m, 0.83 m), 7 heading and 5 nodes on each other
axis, with the cos/sin(delta) terms, to 2 s: on ``bands-slew-cheap``'s 5 m x 1.25 m the interpolated V read 0.4 m
at contact (the highway sweep, issue 18: 14 collisions in 86 safe starts, 6 in 68 here).  Solved to 3 s instead
(x_rel to +-37.9 m, 33 min against 17 on 2 cores) the sweep gave 7 in 72: the 2 s tube is kept."""

SLEW_SPEED_RESOLUTION = BandResolution(30.0 / 12, (13, 7, 9, 5, 9, 5), SolverSettings(horizon=2.0, tol=1e-3), 5,
                                       steer_terms=True)
"""``SLEW_MEDIUM_RESOLUTION`` with 9 nodes instead of 5 on Ux and v_H (1.5 m/s apart over a 12 m/s band): at
8 m/s the finer speed axis was what removed the rear-end chases (``slew-speed-stop``)."""

SLEW_SPEED_CROSS = ((1, 2), (2, 1))
"""``bands-slew-speed``'s cross boxes (indices into ``SPEED_EDGES``): Ux 10-22 x v_H 20-32 m/s (a robot merging at
10-22 m/s beside main-line traffic) and Ux 20-32 x v_H 10-22 m/s (the robot at main-line speed beside a slower car
from the ramp).  On the logged unverified steps of ``sweeps/highway_traffic.toml`` and ``sweeps/highway.toml``
(eighteenth session) the pairs no diagonal band held fell in these two boxes or in boxes two bands apart (a
stopped robot beside traffic), none in the other two boxes next to the diagonal (20-32 x 28-40, 28-40 x 20-32):
SUMO's main-line cars stay below 32 m/s.  Each box costs 25-30 min to
build on 2 cores (x_rel to +-37 and +-45 m: the closing speeds of up to 22 m/s)."""

BAND_SETS = {
    "bands-paper": band_set("bands-paper", PAPER_RESOLUTION,
                            note="1-12, 10-22, 20-32, 28-40 m/s at the paper's resolution (about 10 min per band on "
                                 "2 cores)"),
    "bands-cheap": band_set("bands-cheap", CHEAP_RESOLUTION,
                            note="1-12, 10-22, 20-32, 28-40 m/s, coarse axes, x_rel spacing 5 m, horizon 2 s (tens "
                                 "of seconds per band)"),
    "bands-slew-cheap": band_set("bands-slew-cheap", BandResolution(5.0, (9, 7, 5, 5, 5, 5),
                                                                    SolverSettings(horizon=2.0, tol=1e-3), 5),
                                 note="the 8-D slew game on the bands-cheap boxes plus 5 steering nodes"),
    "bands-slew-medium": band_set("bands-slew-medium", SLEW_MEDIUM_RESOLUTION,
                                  note="the 8-D slew game with the plant's cos/sin(delta) terms, x_rel spacing 2.5 m "
                                       "and 13 y_rel nodes (the paper's), 5 steering nodes: the highway sweep's V "
                                       "(issue 18; 5.4-6.5 million nodes, 4-5 min per band on 2 cores)"),
    "bands-slew-speed": band_set("bands-slew-speed", SLEW_SPEED_RESOLUTION, cross=SLEW_SPEED_CROSS,
                                 note="bands-slew-medium with 9 nodes on Ux and v_H (17-21 million nodes, 14-16 min "
                                      "per band on 2 cores), plus the cross boxes 10-22 x 20-32 and 20-32 x 10-22 "
                                      "m/s"),
}
"""Band-set presets by name (``hji build --preset <name>``)."""
TOP_SPEED = max(bs.speed_range[1] for bs in BAND_SETS.values())
"""The highest speed [m/s] a band set covers (the scenario schema's speed cap)."""


def x_face_check(values: np.ndarray, grid: Grid) -> dict:
    """Whether the unsafe set {V <= 0} touches the x_rel faces of a band's V: per face (``low``: x_rel = -X,
    the human behind; ``high``: ahead) the fraction of face nodes with V <= 0, min V on the face, and the
    distance [m] from the face to the nearest unsafe node (inf if none); ``ok`` when no face node is unsafe."""
    v = np.asarray(values)
    if v.shape != grid.shape:
        raise ValueError(f"values of shape {v.shape} do not match the grid {grid.shape}")
    unsafe_x = np.flatnonzero((v <= 0).reshape(v.shape[0], -1).any(axis=1))
    x = grid.axis(X_AXIS)
    out = {}
    for face, idx, dist in (("low", 0, x[unsafe_x] - x[0]), ("high", -1, x[-1] - x[unsafe_x])):
        f = v[idx]
        out[face] = {"unsafe_fraction": float(np.mean(f <= 0)), "v_min": float(f.min()),
                     "unsafe_distance_m": float(dist.min()) if dist.size else math.inf}
    out["ok"] = out["low"]["unsafe_fraction"] == 0 and out["high"]["unsafe_fraction"] == 0
    return out


def get_band_set(name: str) -> BandSet:
    if name not in BAND_SETS:
        raise ValueError(f"unknown band set {name!r}; choose one of {sorted(BAND_SETS)}")
    return BAND_SETS[name]
