"""SafeMPC and SwitchingController in closed loop on the solver-built coarse value function (``conftest.py``).

Safety buffer: on this grid the interpolant of V0 overstates the box distance by up to
``coarse_interpolation_error.over`` (about 0.7 m) near its zero level, so with the paper's eps = 0.05 a
state at distance 0 can read V ~ 0.7 and the constraint stays off until after contact (measured: the
careless drift then overlaps the boxes by 0.1 m).  The tests use eps = that measured overstatement, so V
<= eps wherever the true distance is <= 0, and start from states with V > eps.  What must hold then
(the 7-D game's guarantee, up to the interpolation error): box distance > 0, V >= -(the measured
understatement), and on every constrained step the applied input satisfies the HJI row of that step up
to the solver's tolerance, the slack sigma_HJI and the reported shortfall of the capped row.
"""

import warnings

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, SwitchingController, simulate_closed_loop
from weaving_cosim.control import avoidance_input
from weaving_cosim.control.inputs import model_states
from weaving_cosim.control.safety import hji_constraint
from weaving_cosim.reachability import relative_state, terminal_value, worst_case_human_input
from weaving_cosim.reachability.off_grid import UNVERIFIED
from weaving_cosim.vehicles.params import X1

LANE = 3.7
ROBOT0 = [0.0, 0.0, 0.0, 8.0, 0.0, 0.0]
STARTS = {"side": [0.0, 4.5, 0.0, 8.0], "behind": [-6.0, LANE, 0.0, 9.0], "ahead": [6.0, LANE, 0.0, 7.0]}
"""Human starts (global x, y, psi, v) against the robot at the origin at 8 m/s: beside it 4.5 m to the left,
6 m behind and faster, 6 m ahead and slower (one lane to the left)."""


class Observed:
    """A controller that remembers the robot state it was last given (for humans that react to the robot)."""

    def __init__(self, inner):
        self.inner, self.robot = inner, None

    def step(self, robot, humans, t):
        self.robot = np.asarray(robot, dtype=float).copy()
        return self.inner.step(robot, humans, t)


def heading_rate(human, psi_target):
    """omega steering the human's heading to ``psi_target`` with gain 3 1/s."""
    return 3.0 * (psi_target - human[2])


def careless(vf, seen):
    """Drifts from t = 1 s at 1 m/s lateral speed into the robot's lane (towards y = 0) without regard."""
    def policy(t, h):
        psi_d = -np.arcsin(1.0 / h[0, 3]) if t >= 1.0 and h[0, 1] > 0.0 else 0.0
        return np.array([[heading_rate(h[0], psi_d), 0.0]])
    return policy


def aggressive(vf, seen):
    """Cuts in towards the robot's current y at up to 2 m/s lateral speed, keeping its speed."""
    def policy(t, h):
        limit = np.arcsin(min(2.0 / h[0, 3], 1.0))
        return np.array([[heading_rate(h[0], np.clip(0.8 * (seen.robot[1] - h[0, 1]), -limit, limit)), 0.0]])
    return policy


def worst_case(vf, seen):
    """u_H* = argmin_uH grad V . f at the current relative state (the game's worst case)."""
    def policy(t, h):
        x = relative_state(seen.robot, h)
        q = vf.evaluate(x)
        return worst_case_human_input(q.gradient, x) if q.in_grid.all() else np.zeros((1, 2))
    return policy


def run(controller, vf, human0, behaviour, duration):
    seen = Observed(controller)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # rare QP faults are handled (hold) and counted
        res = simulate_closed_loop(seen, ROBOT0, [human0], duration=duration, human_policy=behaviour(vf, seen))
    x_rel = relative_state(res.robot, res.humans[:, 0])
    return res, x_rel, terminal_value(x_rel)


def hji_row_residuals(res, x_rel, vf, settings):
    """Per constrained step: M u_0 + b + sigma_HJI + shortfall + tol (>= 0 when the row holds), with M, b
    recomputed from the step's state, the worst-case human of its gradient and the control applied the
    step before (``safety.hji_constraint`` on the robot's own model at ``inputs.model_states``, as SafeMPC reads it); tol = the primal residual the controller accepts plus OSQP's
    relative tolerance on the row's value."""
    out = []
    for i, info in enumerate(res.infos):
        if not info.constrained[0] or i == 0:
            continue
        q = vf.evaluate(x_rel[i])
        u_h = worst_case_human_input(q.gradient, x_rel[i])
        m, b = hji_constraint(model_states(x_rel[i]), q.gradient, res.controls[i - 1], u_h, X1, settings.steer_terms)
        row = float(m[0] @ res.controls[i] + b[0])
        tol = settings.accept_prim_res + settings.osqp_eps_rel * abs(float(m[0] @ res.controls[i]))
        out.append(row + info.hji_slack[0] + info.hji_shortfall[0] + tol)
    return np.array(out)


@pytest.fixture(scope="module")
def settings(coarse_interpolation_error):
    return MPCSettings(eps=coarse_interpolation_error.over)


def check_safe(res, dist, vf, settings, interp):
    """Started with V > eps in the grid; never touched; V >= -(interpolation understatement) while in the grid."""
    values, in_grid = res.series("values")[:, 0], res.series("in_grid")[:, 0]
    assert values[0] > settings.eps and in_grid[0]
    assert dist.min() > 0.0
    assert values[in_grid].min() >= -interp.under


CASES = [("careless", "side"), ("careless", "behind"), ("careless", "ahead"),
         ("aggressive", "side"), ("aggressive", "behind"), ("aggressive", "ahead"),
         pytest.param("worst_case", "side", marks=pytest.mark.xfail(
             strict=True, reason="steering slew limit (7-D game steers instantly): the worst-case human beside "
                                 "the robot makes it collide while in the grid (issues #13/#14)")),
         ("worst_case", "ahead")]
BEHAVIOURS = {"careless": (careless, 5.0), "aggressive": (aggressive, 4.0), "worst_case": (worst_case, 1.5)}
"""Durations [s]; the worst-case human ahead brakes through the grid's lower speed face (v_H = 1 m/s) after
about 1.45 s (from then on V = +inf, see the lower-face tests below)."""


@pytest.mark.parametrize("behaviour,start", CASES)
def test_safe_mpc_on_the_solved_value_function(coarse, coarse_interpolation_error, settings, behaviour, start):
    _, vf = coarse
    policy, duration = BEHAVIOURS[behaviour]
    res, x_rel, dist = run(SafeMPC(vf, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings), vf,
                           STARTS[start], policy, duration)
    check_safe(res, dist, vf, settings, coarse_interpolation_error)
    assert res.series("constrained")[:, 0].any()
    residual = hji_row_residuals(res, x_rel, vf, settings)
    assert residual.size > 0 and residual.min() >= 0.0


SWITCHING_CASES = [c for c in CASES if not hasattr(c, "marks")]


@pytest.mark.parametrize("behaviour,start", SWITCHING_CASES)
def test_switching_controller_on_the_solved_value_function(coarse, coarse_interpolation_error, settings,
                                                           behaviour, start):
    _, vf = coarse
    policy, duration = BEHAVIOURS[behaviour]
    ctrl = SwitchingController(vf, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings)
    res, x_rel, dist = run(ctrl, vf, STARTS[start], policy, duration)
    check_safe(res, dist, vf, settings, coarse_interpolation_error)
    values, status = res.series("values")[:, 0], res.series("grid_status")[:, 0]
    modes = np.array([i.mode for i in res.infos])
    unverified = status == UNVERIFIED
    # switches exactly when V <= eps (V in the grid or clamped), or the pair is unverified (off_grid)
    np.testing.assert_array_equal(np.isin(modes, ("avoid", "unverified-avoid")), (values <= settings.eps) | unverified)
    np.testing.assert_array_equal(modes == "unverified-avoid", unverified)
    assert res.robot[:, 3].min() > 0.0  # the speed floor keeps the robot in the bicycle model's domain


def test_fallback_avoid_is_the_optimal_avoidance_input(coarse, settings):
    """QP that never solves (1 ADMM iteration, no inaccurate iterate accepted) with a human at V <= eps: the
    first fault holds the control, every later one applies the optimal avoidance input (slew-limited)."""
    _, vf = coarse
    s = MPCSettings(**{**settings.__dict__, "osqp_max_iter": 1, "accept_prim_res": 1e-12})
    ctrl = SafeMPC(vf, NominalTrajectory.arc(8.0, 0.0, 5.0), settings=s)
    human = [0.0, 3.2, 0.0, 8.0]
    controls = []
    with pytest.warns(RuntimeWarning, match="applying fallback-avoid"):
        for k in range(3):
            before = ctrl.applied_control
            u, info = ctrl.step(ROBOT0, [human], 0.01 * k)
            controls.append((info.mode, u, before))
    assert info.values[0] <= s.eps and info.fallback_count == 2
    assert [m for m, _, _ in controls] == ["hold", "fallback-avoid", "fallback-avoid"]
    x_rel = relative_state(np.array(ROBOT0), np.array([human]))
    q = vf.evaluate(x_rel)
    for _, u, before in controls[1:]:
        step = vf.params.delta_rate_max * s.period
        expected = avoidance_input(vf, x_rel, q)
        expected[0] = np.clip(expected[0], before[0] - step, before[0] + step)
        np.testing.assert_allclose(u, expected, rtol=1e-9)


def test_human_leaving_through_the_lower_x_face(coarse, settings):
    """A slower human falls behind out of the grid (x_rel < -15 m): from that step on it is flagged out of
    grid (far), V rises with the distance beyond the face and no row is added; inside, the same run is judged
    by V."""
    _, vf = coarse
    res, x_rel, dist = run(SafeMPC(vf, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings), vf,
                           [-10.0, LANE, 0.0, 4.0], lambda vf, seen: (lambda t, h: np.zeros((1, 2))), 2.0)
    in_grid = res.series("in_grid")[:, 0]
    assert in_grid[0] and not in_grid[-1]
    np.testing.assert_array_equal(in_grid, (x_rel[:, 0] - vf.grid.lo[0]) / vf.grid.spacing[0] >= -1e-9)  # lower x face
    out = ~in_grid
    far = res.series("values")[out, 0]  # V at the x face plus the distance beyond it: finite, rising, no row
    assert np.isfinite(far).all() and (np.diff(far) > 0).all() and not res.series("constrained")[out, 0].any()
    assert dist.min() > 0.0


def test_human_stopping_ahead_leaves_through_the_lower_speed_face(coarse, settings):
    """Human 14 m ahead in the robot's lane at 4 m/s brakes at 4 m/s^2 to a stop: it crosses v_H = 1 m/s (the
    lower speed face) 0.75 s in, then stands; the robot at 8 m/s must not hit it.  It brakes at full force
    to a stop (the low-speed plant, ``vehicles.low_speed``; ux_min = 0) and stands 0.83 m short of the car
    (measured; this was a strict xfail while the robot was held at Ux >= 1 m/s)."""
    _, vf = coarse

    def brake(vf, seen):
        return lambda t, h: np.array([[0.0, -4.0 if h[0, 3] > 0.05 else -h[0, 3] / 0.01]])

    res, x_rel, dist = run(SafeMPC(vf, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings), vf,
                           [14.0, 0.0, 0.0, 4.0], brake, 4.0)
    assert res.series("values")[0, 0] > settings.eps
    assert dist.min() > 0.0
    assert res.robot[-1, 3] < 0.1  # stopped
