"""Every car is a pair (``reachability.pairs``): one compiled call gives the same relative states and V as
``relative_state`` + ``ValueFunction.evaluate`` (the independent path) for every off-grid class, and the
size correction is a lower bound of the larger box's signed distance."""

from dataclasses import replace

import numpy as np
import pytest

from weaving_cosim.control.inputs import as_humans, evaluate_humans
from weaving_cosim.reachability import relative_state, terminal_value
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.off_grid import CLAMPED, FAR, IN_GRID, UNVERIFIED
from weaving_cosim.reachability.pairs import evaluate_pairs, human_size, size_margins
from weaving_cosim.vehicles.params import X1

ROBOT = np.array([100.0, -3.0, 0.05, 8.0, 0.1, 0.02])


def others(n=200, seed=0):
    rng = np.random.default_rng(seed)
    x = ROBOT[0] + rng.uniform(-30, 30, n)
    y = ROBOT[1] + rng.uniform(-8, 8, n)
    psi = rng.uniform(-2.5, 2.5, n)
    v = rng.uniform(0.0, 16.0, n)
    return np.stack([x, y, psi, v], axis=1)


def test_one_call_matches_relative_state_and_evaluate(coarse):
    _, vf = coarse
    h = others()
    x_rel, q = evaluate_pairs(vf, ROBOT, h)
    ref_x = relative_state(ROBOT, h)
    ref = vf.evaluate(ref_x)
    np.testing.assert_allclose(x_rel, ref_x, atol=1e-12)
    np.testing.assert_array_equal(q.status, ref.status)
    np.testing.assert_allclose(q.value, ref.value, atol=1e-9)
    np.testing.assert_allclose(q.gradient, ref.gradient, atol=1e-9)
    # every class occurs, and none reads +inf under the conservative policy (FAR: V at the box + the distance)
    assert {IN_GRID, FAR, CLAMPED, UNVERIFIED} <= set(q.status.tolist())
    assert np.isfinite(q.value).all()


def test_other_value_functions_go_through_evaluate():
    vf = AnalyticValueFunction()
    h = others(20)
    x_rel, q = evaluate_pairs(vf, ROBOT, h)
    np.testing.assert_allclose(q.value, vf.evaluate(relative_state(ROBOT, h)).value)


def test_size_correction_bounds_the_larger_box():
    """V - r <= signed distance to the larger box wherever V <= the X1 box's signed distance (the tube is a
    min with the terminal value): checked on the terminal value itself at random relative poses."""
    car = replace(X1, length=4.5, width=1.8)
    r = float(size_margins(None, [[car.length, car.width]])[0])
    assert r == pytest.approx(np.hypot((4.5 - X1.length) / 2, 0.0))
    rng = np.random.default_rng(1)
    x = np.zeros((20000, 7))
    x[:, 0], x[:, 1], x[:, 2] = rng.uniform(-8, 8, 20000), rng.uniform(-4, 4, 20000), rng.uniform(-np.pi, np.pi, 20000)
    small, big = terminal_value(x, X1, X1), terminal_value(x, X1, car)
    assert (small - r <= big + 1e-9).all()
    # tight behind the robot: the longer car reaches (4.5 - 3.797) / 2 closer
    x0 = np.zeros((1, 7))
    x0[0, 0] = -10.0
    assert terminal_value(x0, X1, car)[0] == pytest.approx(terminal_value(x0, X1, X1)[0] - r)


def test_controller_rows_with_boxes(coarse):
    _, vf = coarse
    assert human_size(vf) == (X1.length, X1.width)
    h = others(30)
    rows = np.hstack([h, np.tile([4.5, 1.8], (30, 1))])
    _, q4 = evaluate_humans(vf, ROBOT, as_humans(h))
    _, q6 = evaluate_humans(vf, ROBOT, as_humans(rows))
    r = size_margins(vf, [[4.5, 1.8]])[0]
    np.testing.assert_allclose(q6.value, q4.value - r)
    np.testing.assert_array_equal(q6.status, q4.status)
    with pytest.raises(ValueError, match="length and width must be > 0"):
        as_humans(np.hstack([h, np.zeros((30, 2))]))
    with pytest.raises(ValueError, match=r"\(k, 6\)"):
        as_humans(np.zeros((2, 5)))


@pytest.mark.parametrize("out_of_grid", ["inf", "conservative"])
def test_one_call_on_an_8d_value_function_is_the_evaluate_path(out_of_grid):
    """The slew game's V (steering angle as the 8th state): ``evaluate_pairs`` with ``delta`` gives exactly
    (bit for bit) ``relative_state`` + ``with_steering`` + ``ValueFunction.evaluate``, off the grid too."""
    from weaving_cosim.reachability import ValueFunction
    from weaving_cosim.reachability.build import slew_grid
    from weaving_cosim.reachability.pairs import with_steering

    grid = slew_grid((7, 5, 5, 3, 3, 3, 3, 5))
    x = grid.states()
    values = np.hypot(x[..., 0] / 4.0, x[..., 1]) - 1.0 + 0.1 * x[..., 7] + 0.05 * x[..., 3] * x[..., 2]
    vf = ValueFunction(grid, values, X1, None, out_of_grid=out_of_grid)
    h = others(300, seed=1)
    for delta in (-0.3, 0.0, 0.17):
        x_rel, q = evaluate_pairs(vf, ROBOT, h, delta=delta)
        ref_x = with_steering(relative_state(ROBOT, h), delta)
        ref = vf.evaluate(ref_x)
        np.testing.assert_array_equal(x_rel, ref_x)
        np.testing.assert_array_equal(q.status, ref.status)
        np.testing.assert_array_equal(q.value, ref.value)
        np.testing.assert_array_equal(q.gradient, ref.gradient)
    assert len(set(q.status.tolist())) >= 2
