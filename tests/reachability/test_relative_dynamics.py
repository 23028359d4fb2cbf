"""Relative dynamics re-derived from two global-frame simulations; rotation sign; bad input."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from weaving_cosim.geometry import wrap_angle
from weaving_cosim.reachability import human_state, relative_dynamics, relative_state
from weaving_cosim.vehicles import X1, Bicycle, Unicycle, simulate


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    robot=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi), st.floats(6, 20),
                    st.floats(-0.5, 0.5), st.floats(-0.3, 0.3)),
    human=st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(-math.pi, math.pi), st.floats(3, 20)),
    u_r=st.tuples(st.floats(-0.1, 0.1), st.floats(-2500, 2500)),
    u_h=st.tuples(st.floats(-0.3, 0.3), st.floats(-1.5, 1.5)),
    steer_terms=st.booleans(),
)
def test_relative_state_of_two_global_simulations_matches_integrated_relative_dynamics(
        robot, human, u_r, u_h, steer_terms):
    dt, steps = 0.005, 400  # 2 s, inputs held constant
    robot_traj = simulate(Bicycle(X1, steer_terms).derivative, robot, dt, steps, np.array(u_r))
    human_traj = simulate(Unicycle().derivative, human, dt, steps, np.array(u_h))
    x0 = relative_state(np.array(robot), np.array(human))
    rel_traj = simulate(lambda x: relative_dynamics(x, u_r, u_h, X1, steer_terms), x0, dt, steps)
    expected = relative_state(robot_traj[-1], human_traj[-1])
    got = rel_traj[-1].copy()
    got[2] = wrap_angle(got[2])
    err = got - expected
    err[2] = wrap_angle(err[2])
    assert np.linalg.norm(err) <= 1e-6 * max(1.0, np.linalg.norm(expected))


def test_rotation_uses_minus_robot_heading():
    """Robot heading north, human 10 m north of it: the human is straight ahead (x_rel = 10, y_rel = 0)."""
    robot = np.array([5.0, 5.0, math.pi / 2, 10.0, 0.0, 0.0])
    x = relative_state(robot, np.array([5.0, 15.0, math.pi / 2, 8.0]))
    np.testing.assert_allclose(x, [10.0, 0.0, 0.0, 10.0, 0.0, 8.0, 0.0], atol=1e-12)
    # A human 10 m east of a north-facing robot is on its right: y_rel = -10.
    x = relative_state(robot, np.array([15.0, 5.0, 0.0, 8.0]))
    np.testing.assert_allclose(x[:3], [0.0, -10.0, -math.pi / 2], atol=1e-12)


def test_psi_rel_wrapped_to_half_open_interval_and_inverse_map():
    robot = np.array([0.0, 0.0, 3.0, 10.0, 0.1, 0.0])
    x = relative_state(robot, np.array([1.0, 2.0, -3.0, 8.0]))
    assert -math.pi < x[2] <= math.pi
    assert x[2] == pytest.approx(2 * math.pi - 6.0)
    assert wrap_angle(math.pi) == pytest.approx(math.pi) and wrap_angle(-math.pi) == pytest.approx(math.pi)
    np.testing.assert_allclose(human_state(robot, x), [1.0, 2.0, -3.0, 8.0], atol=1e-12)


def test_relative_dynamics_broadcasts_and_keeps_float32():
    x = np.tile(np.array([1.0, 2.0, 0.1, 8.0, 0.0, 8.0, 0.0]), (5, 1))
    out = relative_dynamics(x, [0.05, 500.0], np.zeros((5, 2)))
    assert out.shape == (5, 7)
    np.testing.assert_allclose(out, np.tile(out[0], (5, 1)))
    out32 = relative_dynamics(x.astype(np.float32), np.float32([0.05, 500.0]), np.float32([0.0, 0.0]))
    assert out32.dtype == np.float32
    np.testing.assert_allclose(out32, out, rtol=1e-4, atol=1e-4)


def test_relative_dynamics_rejects_bad_input():
    good = np.array([1.0, 2.0, 0.1, 8.0, 0.0, 8.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        relative_dynamics(np.where(np.arange(7) == 1, np.nan, good), [0, 0], [0, 0])
    with pytest.raises(ValueError, match="Ux must be > 0"):
        relative_dynamics(np.where(np.arange(7) == 3, -1.0, good), [0, 0], [0, 0])
    with pytest.raises(ValueError, match=r"\(\.\.\., 7\)"):
        relative_dynamics(good[:6], [0, 0], [0, 0])
    with pytest.raises(ValueError, match=r"human control"):
        relative_dynamics(good, [0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        relative_dynamics(good, [0, np.inf], [0, 0])
    with pytest.raises(ValueError, match="robot state"):
        relative_state(np.zeros(4), np.zeros(4))
