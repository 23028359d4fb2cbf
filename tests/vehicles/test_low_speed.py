"""The low-speed form of the bicycle model (``vehicles.low_speed``) against physics: continuity of the blend,
the kinematic limit of the dynamic model, stopping distance under full braking, no reversing."""

import math

import numpy as np
import pytest

from weaving_cosim.vehicles.bicycle import Bicycle, body_accel
from weaving_cosim.vehicles.integrate import rk4
from weaving_cosim.vehicles.low_speed import (LowSpeedBicycle, LowSpeedSettings, low_speed_accel, stopping_distance)
from weaving_cosim.vehicles.params import X1

P, LS = X1.packed(), LowSpeedSettings().packed()


def kinematic_state(ux, delta):
    """(Ux, Uy, r) of the kinematic bicycle at steering ``delta``."""
    curv = math.tan(delta) / X1.wheelbase
    return ux, ux * X1.b * curv, ux * curv


def test_blend_is_continuous_and_exact_at_its_ends():
    """Across the band [v_kin, v_dyn] the accelerations change by at most C dUx per step (no jump), are the
    dynamic model's bit for bit at and above v_dyn, and the kinematic model's below v_kin."""
    s = LowSpeedSettings()
    delta, fx = 0.08, 500.0
    speeds = np.linspace(0.2, 4.0, 3801)  # 1 mm/s steps
    acc = np.array([low_speed_accel(*kinematic_state(u, delta), delta, fx, P, True, LS) for u in speeds])
    jumps = np.abs(np.diff(acc, axis=0)).max(axis=0)
    assert (jumps < 0.02).all(), jumps  # a step of 1 mm/s moves no acceleration by more than 0.02 SI units
    for u in (s.v_dyn, 3.5, 8.0):
        x = kinematic_state(u, delta)
        assert low_speed_accel(*x, delta, fx, P, True, LS) == body_accel(*x, delta, fx, P, True)
    ux, uy, r = 0.5, 0.01, -0.02  # off the kinematic values: relaxed towards them
    dux, duy, dr = low_speed_accel(ux, uy, r, delta, fx, P, True, LS)
    _, uy_k, r_k = kinematic_state(ux, delta)
    assert dux == pytest.approx((fx - X1.drag_0 - X1.drag_1 * ux) / X1.mass, rel=1e-12)
    curv = math.tan(delta) / X1.wheelbase
    assert duy == pytest.approx(dux * X1.b * curv + (uy_k - uy) / s.relax_time, rel=1e-12)
    assert dr == pytest.approx(dux * curv + (r_k - r) / s.relax_time, rel=1e-12)


@pytest.mark.parametrize("ux", [2.0, 3.0])
def test_kinematic_limit_matches_the_dynamic_model(ux):
    """At low speed the dynamic bicycle's steady cornering (speed held by Fx = drag) is the kinematic one:
    r = Ux tan(delta) / L within 1 % (understeer K Ux^2 << L) and Uy = b r within 5 % (the rear slip
    m a Ux^2 r / (L C_ar) is 1-2 % of b r here)."""
    delta = 0.1
    plant = Bicycle(X1, steer_terms=True)
    x = np.array([0.0, 0.0, 0.0, ux, 0.0, 0.0])
    for _ in range(300):  # 3 s
        x = rk4(plant.derivative, x, 0.01, np.array([delta, X1.drag_0 + X1.drag_1 * x[3]]), substeps=2)
    _, uy_k, r_k = kinematic_state(x[3], delta)
    assert x[3] == pytest.approx(ux, rel=0.02)
    assert x[5] == pytest.approx(r_k, rel=0.01)
    assert x[4] == pytest.approx(uy_k, rel=0.05)


@pytest.mark.parametrize("u0", [8.0, 2.5])
def test_full_braking_stops_at_the_analytic_distance_and_stays_stopped(u0):
    """m dUx = fx_min - drag_0 - drag_1 Ux to a stop: the distance matches the closed form within 1 cm, the
    stop time within one step, and afterwards Ux = 0 and x stays put (no reversing)."""
    plant, dt = LowSpeedBicycle(X1), 0.01
    x = np.array([0.0, 0.0, 0.0, u0, 0.0, 0.0])
    steps = 0
    while x[3] > 0.0:
        x = plant.step(x, [0.0, X1.fx_min], dt)
        steps += 1
    a, b, m = -X1.fx_min + X1.drag_0, X1.drag_1, X1.mass
    assert steps * dt == pytest.approx((m / b) * math.log1p(b * u0 / a), abs=dt)
    assert x[0] == pytest.approx(stopping_distance(u0), abs=0.01)
    held = x.copy()
    for _ in range(100):
        x = plant.step(x, [0.2, X1.fx_min], dt)
    assert x[3] == 0.0 and x[0] == pytest.approx(held[0], abs=1e-9) and abs(x[5]) < 1e-9


def test_low_speed_model_drives_off_from_a_standstill_and_rejects_reversing_states():
    plant = LowSpeedBicycle(X1)
    x = np.zeros(6)
    for _ in range(100):
        x = plant.step(x, [0.0, 3000.0], 0.01)
    assert x[3] == pytest.approx((3000.0 - X1.drag_0) / X1.mass * 1.0, rel=0.05) and x[0] > 0
    with pytest.raises(ValueError, match="Ux must be >= 0"):
        plant.derivative([0, 0, 0, -0.5, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="v_kin < v_dyn"):
        LowSpeedSettings(v_kin=3.0, v_dyn=2.0)
    assert plant.clip_control([0.5, 9000.0], 0.0).tolist() == [X1.delta_max, X1.fx_max]
