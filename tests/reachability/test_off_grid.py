"""Off the grid is never silently safe (``reachability.off_grid``): classification per axis, the conservative
correction checked against the solver's own values beyond a face, and the off-grid cases of issue #14 in
closed loop on the solver-built coarse value function (``conftest.py``) and in a short SUMO run.

Coarse grid: x_rel [-15, 15], y_rel [-5, 5], psi_rel [-pi/2, pi/2], Ux [1, 12] and v_H [1, 12] (spacing
2.75 m/s), Uy [-2, 2] (1 m/s), r [-1, 1] (0.5 rad/s).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, SwitchingController, simulate_closed_loop
from weaving_cosim.reachability import Grid, ValueFunction, relative_state, terminal_value
from weaving_cosim.reachability.off_grid import CLAMPED, FAR, IN_GRID, UNVERIFIED, axis_slopes
from weaving_cosim.vehicles.params import X1

BASE = np.array([5.0, 3.7, 0.0, 8.0, 0.0, 8.0, 0.0])


def with_axis(**changes):
    x = BASE.copy()
    for name, val in changes.items():
        x[("x_rel", "y_rel", "psi_rel", "ux", "uy", "v_h", "r").index(name)] = val
    return x


CASES = [({}, IN_GRID), ({"x_rel": 20.0}, FAR), ({"y_rel": -6.0, "v_h": 0.0}, FAR),
         ({"v_h": 0.0}, CLAMPED), ({"v_h": 14.0}, CLAMPED), ({"ux": 14.0}, CLAMPED), ({"ux": 0.4}, CLAMPED),
         ({"uy": -2.9}, CLAMPED), ({"r": 1.4}, CLAMPED),
         ({"psi_rel": 1.7}, UNVERIFIED), ({"v_h": 15.0}, UNVERIFIED), ({"uy": 3.1}, UNVERIFIED),
         ({"r": -1.6}, UNVERIFIED)]


def test_classification_and_the_conservative_value(coarse):
    _, vf = coarse
    x = np.array([with_axis(**c) for c, _ in CASES])
    q, c, inf = vf.evaluate(x), vf.with_out_of_grid("clamp").evaluate(x), vf.with_out_of_grid("inf").evaluate(x)
    expected = np.array([s for _, s in CASES])
    for query in (q, c, inf):  # every policy classifies the same way
        np.testing.assert_array_equal(query.status, expected)
    far = expected == FAR
    assert np.isinf(inf.value[expected != IN_GRID]).all()
    # clamped / unverified: V(clamp(x)) - sum_i L_i |x_i - clamp(x_i)|, the gradient of the clamped point but
    # above the top Ux face, where its Ux entry is 0 (the game credits no speed there)
    off = ~far
    lo, hi = np.array(vf.grid.lo), np.array(vf.grid.hi)
    beyond = np.abs(x - np.clip(x, lo, hi))
    slopes = axis_slopes(vf.values, vf.grid)
    np.testing.assert_allclose(q.value[off], c.value[off] - beyond[off] @ slopes, atol=1e-5)
    np.testing.assert_array_equal(q.gradient, c.gradient)
    face = vf.evaluate(np.clip(x, lo, hi)).gradient
    fast = np.zeros_like(x, dtype=bool)
    fast[:, 3] = x[:, 3] > hi[3]
    assert fast.sum() == 1 and face[fast][0] != 0.0 and q.gradient[fast][0] == 0.0
    np.testing.assert_allclose(q.gradient[~fast], face[~fast], rtol=1e-12, atol=1e-12)
    assert np.isfinite(q.value).all() and (q.value[off] <= c.value[off]).all()
    # far: V(clamp(x)) + the position distance beyond the box, less the other axes' corrections (v_H = 0 here)
    sep = np.hypot(beyond[:, 0], beyond[:, 1])
    np.testing.assert_allclose(q.value[far], c.value[far] + sep[far] - beyond[far, 2:] @ slopes[2:], atol=1e-5)
    np.testing.assert_allclose(sep[far], [5.0, 1.0])


def test_a_car_closing_in_from_beyond_the_box_reads_a_finite_v_that_falls_to_the_face(coarse):
    """Far is not +inf: a human 1-3 m beyond the y face heading at the robot reads V(face) + distance, so V
    falls continuously as it closes (no jump from +inf to the box's value on entry) and the HJI row can act
    before it enters; the same car parallel, two lanes over, stays above the demo's eps."""
    _, vf = coarse
    ys = np.array([8.0, 7.0, 6.0, 5.5, 5.0, 4.9])
    closing = vf.evaluate(np.array([with_axis(y_rel=y, psi_rel=-0.5) for y in ys]))
    assert (closing.status[:-2] == FAR).all() and closing.status[-1] == IN_GRID
    assert np.all(np.diff(closing.value) < 0) and np.isfinite(closing.value).all()
    assert abs(closing.value[-2] - closing.value[-1]) < 0.5  # continuous across the face
    parallel = vf.evaluate(with_axis(y_rel=7.4))
    assert parallel.status == FAR and parallel.value > 0.8


def test_axis_slopes_are_the_interpolants_lipschitz_constants():
    grid = Grid((-1.0, 0.0, 2.0), (1.0, 3.0, 5.0), (5, 4, 6))
    rng = np.random.default_rng(1)
    vf = ValueFunction(grid, rng.normal(size=grid.shape), params=None, human_limits=None)
    slopes = axis_slopes(vf.values, grid)
    x = rng.uniform(grid.lo, grid.hi, (4000, 3))
    for i in range(3):
        e = np.eye(3)[i] * 1e-4
        a, b = np.clip(x - e, grid.lo, grid.hi), np.clip(x + e, grid.lo, grid.hi)
        measured = np.abs(vf.value(b) - vf.value(a)) / (b[:, i] - a[:, i])
        assert measured.max() <= slopes[i] * (1 + 1e-3)  # a bound ...
        assert measured.max() >= 0.8 * slopes[i]  # ... and nearly attained


@pytest.mark.parametrize("axis,face", [(3, "lower"), (3, "upper"), (5, "lower"), (5, "upper"), (4, "upper"), (6, "lower")])
def test_the_correction_is_conservative_against_the_solved_values_beyond_a_face(coarse, axis, face):
    """Drop the face layer of the solved coarse V along one axis, extrapolate to it with the conservative
    policy (one node spacing beyond the new face: clamped) and compare with the solver's values there: the
    corrected V must not exceed them at any node of the dropped layer."""
    _, vf = coarse
    g = vf.grid
    keep = slice(1, None) if face == "lower" else slice(0, -1)
    lo, hi = list(g.lo), list(g.hi)
    if face == "lower":
        lo[axis] += g.spacing[axis]
    else:
        hi[axis] -= g.spacing[axis]
    shape = list(g.shape)
    shape[axis] -= 1
    sub = ValueFunction(Grid(tuple(lo), tuple(hi), tuple(shape), g.periodic, g.names),
                        np.asarray(vf.values)[(slice(None),) * axis + (keep,)], params=None, human_limits=None)
    layer = np.take(g.states(), 0 if face == "lower" else -1, axis=axis).reshape(-1, 7)
    truth = np.take(np.asarray(vf.values), 0 if face == "lower" else -1, axis=axis).reshape(-1)
    q = sub.evaluate(layer)
    assert (q.status == CLAMPED).all()
    assert (q.value <= truth + 1e-5).all()
    clamped_only = sub.with_out_of_grid("clamp").value(layer)
    assert (clamped_only > truth + 1e-3).any() or axis == 6  # plain clamping would overstate V somewhere


# ------------------------------------------------------------------ closed loop, the off-grid cases
SETTINGS = MPCSettings(eps=0.71)
"""eps = the coarse grid's measured interpolation overstatement (``conftest.coarse_interpolation_error``)."""


def drift(t, h):
    """Careless: from t = 0.5 s drifts towards y = 0 at 1 m/s lateral speed."""
    psi_d = -math.asin(1.0 / max(h[0, 3], 1.0)) if t >= 0.5 and h[0, 1] > 0.0 else 0.0
    return np.array([[3.0 * (psi_d - h[0, 2]), 0.0]])


def closed_loop(vf, controller, robot0, human0, policy, duration, speed):
    ctrl = controller(vf, NominalTrajectory.arc(speed, 0.0, 10.0), settings=SETTINGS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = simulate_closed_loop(ctrl, robot0, [human0], duration=duration, human_policy=policy)
    x_rel = relative_state(res.robot, res.humans[:, 0])
    status, values = res.series("grid_status")[:, 0], res.series("values")[:, 0]
    in_range = (np.abs(x_rel[:, 0]) <= 15.0) & (np.abs(x_rel[:, 1]) <= 5.0)
    np.testing.assert_array_equal(status == FAR, ~in_range)  # +inf only beyond the position extent ...
    assert np.isfinite(values[in_range]).all()  # ... never a silent +inf in range
    modes = np.array([i.mode for i in res.infos])
    np.testing.assert_array_equal(modes == "unverified-avoid", status == UNVERIFIED)  # the fallback, every time
    assert res.infos[-1].unverified_count == int((status == UNVERIFIED).sum())
    return res, x_rel, terminal_value(x_rel), status


CONTROLLERS = [SafeMPC, SwitchingController]


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_car_stopped_ahead(coarse, controller):
    """A car standing still (v_H = 0, below the 1 m/s face) 22 m ahead: clamped, the constraint brakes the
    robot from 8 m/s; 1.5 m to the side of the robot's line and dead ahead (y_rel = 0: V is symmetric, no
    side to steer to) alike, no contact: the robot can stop (the low-speed plant, ux_min = 0; below V's
    1 m/s Ux face the robot's own state is clamped too)."""
    _, vf = coarse
    for y in (1.5, 0.0):
        res, x_rel, dist, status = closed_loop(vf, controller, [0, 0, 0, 8.0, 0, 0], [22.0, y, 0.0, 0.0], None,
                                               4.0, 8.0)
        assert (status[x_rel[:, 0] <= 15.0] == CLAMPED).all()
        assert res.robot[:, 3].min() < 1.0  # below V's face, where the robot used to be held
        assert dist.min() > 0.0


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_robot_at_14_with_a_careless_human(coarse, controller):
    """Robot at 14 m/s (2 m/s beyond the 12 m/s Ux face: clamped, or unverified past one spacing) beside a
    careless human drifting in: avoided."""
    _, vf = coarse
    res, x_rel, dist, status = closed_loop(vf, controller, [0, 0, 0, 14.0, 0, 0], [0.0, 4.5, 0.0, 11.0], drift,
                                           3.0, 14.0)
    assert (status == CLAMPED).any() and dist.min() > 0.0


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_human_at_14_behind_cutting_in(coarse, controller):
    """Human at 14 m/s (beyond the 12 m/s v_H face: clamped) coming from behind and drifting in: avoided."""
    _, vf = coarse
    res, x_rel, dist, status = closed_loop(vf, controller, [0, 0, 0, 8.0, 0, 0], [-8.0, 3.7, 0.0, 14.0], drift,
                                           3.0, 8.0)
    assert (status == CLAMPED).any() and dist.min() > 0.0


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_heading_beyond_90_degrees_is_unverified_and_takes_the_fallback(coarse, controller):
    """A car ahead turning across the robot's lane, psi_rel = -2 rad (beyond the grid's -pi/2 face):
    unverified on every step in range, the avoidance fallback applied and counted on each of them."""
    _, vf = coarse
    res, x_rel, dist, status = closed_loop(vf, controller, [0, 0, 0, 8.0, 0, 0], [12.0, 6.0, -2.0, 3.0], None,
                                           1.0, 8.0)
    in_range = status != FAR
    assert in_range.any() and (status[in_range] == UNVERIFIED).all()
    assert res.infos[-1].unverified_count == int(in_range.sum())


def test_an_unverified_follower_does_not_override_a_designated_humans_rows(coarse):
    """A traffic car closing from behind at 15 m/s (3 m/s above the coarse grid's v_H face: ``UNVERIFIED``) while
    the designated human 5 m ahead at 3 m/s has HJI rows: the follower is flagged, but trusted to brake like a
    follower with rows (``MPCSettings.traffic_hji_weight``), so the QP with the human's rows gives the step
    (hard braking); counted as a designated human (``n_designated`` None), the same car takes the fallback,
    which speeds up into the human.  Without the human's rows, or with the unverified car ahead, the fallback
    stays."""
    _, vf = coarse
    robot, human, follower = [0.0, 0.0, 0.0, 6.0, 0.0, 0.0], [5.0, 0.0, 0.0, 3.0], [-8.0, 0.0, 0.0, 15.0]

    def step(humans, n_designated):
        ctrl = SafeMPC(vf, NominalTrajectory.arc(6.0, 0.0, 10.0), settings=SETTINGS)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return ctrl.step(robot, humans, 0.0, n_designated=n_designated)

    u, info = step([human, follower], 1)
    assert info.grid_status.tolist() == [IN_GRID, UNVERIFIED] and info.constrained.tolist() == [True, False]
    assert info.mode == "mpc" and info.unverified_count == 0 and u[1] < 0.5 * X1.fx_min
    u_all, info = step([human, follower], None)
    assert info.mode == "unverified-avoid" and info.unverified_count == 1 and u_all[1] > 0.0
    far_human = [5.0, 40.0, 0.0, 3.0]  # no rows for the human: the follower's fallback holds
    assert step([far_human, follower], 1)[1].mode == "unverified-avoid"
    ahead = [8.0, 0.0, 0.0, 15.0]  # an unverified traffic car ahead is not a follower
    info = step([human, ahead], 1)[1]
    assert info.grid_status[1] == UNVERIFIED and info.mode == "unverified-avoid"


def test_with_traffic_force_only_an_unverified_traffic_car_gets_the_fallbacks_force_not_its_swerve(coarse):
    """``MPCSettings.traffic_force_only``: an unverified SUMO car (15 m/s, above the coarse grid's v_H face) beside
    the robot takes the fallback's drive force with the MPC's steering; the same car as a designated human, or
    without the setting, takes the whole avoidance input, which steers away."""
    _, vf = coarse
    robot, car = [0.0, 0.0, 0.0, 6.0, 0.0, 0.0], [-2.0, 3.0, 0.0, 15.0]

    def step(n_designated, force_only):
        ctrl = SafeMPC(vf, NominalTrajectory.arc(6.0, 0.0, 10.0),
                       settings=replace(SETTINGS, traffic_force_only=force_only))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return ctrl.step(robot, [car], 0.0, n_designated=n_designated)

    u_full, info = step(0, False)
    assert info.grid_status.tolist() == [UNVERIFIED] and info.mode == "unverified-avoid"
    u_force, info = step(0, True)
    assert info.mode == "unverified-avoid" and info.unverified_count == 1
    u_human, _ = step(1, True)
    np.testing.assert_array_equal(u_human, u_full)
    assert u_force[1] == u_full[1] and abs(u_force[0]) < 1e-3 < abs(u_full[0] - u_force[0])
