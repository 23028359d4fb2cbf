"""The straight chase (``systems.chase``): its exact tube against physics, and the solver against it."""

import numpy as np
import pytest

from weaving_cosim.reachability.solver import SolverSettings, solve
from weaving_cosim.reachability.systems.chase import BOUNDARY, ChaseGame, chase_grid
from weaving_cosim.vehicles.low_speed import stopping_distance
from weaving_cosim.vehicles.params import X1

GAME = ChaseGame()
BOX = chase_grid((3, 3, 3))
V_MAX = BOX.hi[1]


def random_states(n, seed=0):
    lo, hi = np.asarray(BOX.lo), np.asarray(BOX.hi)
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, 3))


def test_the_dominant_inputs_are_a_saddle():
    """Neither car does better by leaving its extreme input: robot deviations never raise min V0, human
    deviations never lower it (any constant level, same integration).  Values are compared above the floor
    -L + 0.05 m: a trajectory through x_rel = 0 reads -L to within the time step's sampling."""
    x = random_states(300)
    floor = -GAME.contact_distance + 0.05
    exact = np.maximum(GAME.play(x, 3.0, V_MAX), floor)
    rng = np.random.default_rng(1)
    for _ in range(4):
        level = rng.uniform(0, 1, len(x))
        assert (np.maximum(GAME.play(x, 3.0, V_MAX, robot_level=level), floor) <= exact + 1e-9).all()
        assert (np.maximum(GAME.play(x, 3.0, V_MAX, human_level=level), floor) >= exact - 1e-9).all()
    swapped = np.where(x[:, 0] < 0, 0.0, 1.0)  # the wrong extreme for both: strictly different somewhere
    assert (GAME.play(x, 3.0, V_MAX, robot_level=swapped) < exact - 0.5).sum() > 50


def test_braking_behind_a_stopped_car_matches_the_stopping_distance():
    """Human stopped ahead: V = gap - the robot's analytic stopping distance under full braking with drag."""
    u0 = np.array([2.0, 6.0, 10.0])
    x = np.stack([np.full(3, 20.0), u0, np.zeros(3)], axis=-1)
    expected = 20.0 - X1.length - np.array([stopping_distance(u) for u in u0])
    np.testing.assert_allclose(GAME.play(x, 3.0, V_MAX, dt=1e-4), expected, atol=2e-3)
    both_at_top = np.array([[-6.0, V_MAX, V_MAX]])  # neither can close or open the gap
    np.testing.assert_allclose(GAME.play(both_at_top, 3.0, V_MAX), GAME.terminal_value(both_at_top))


def test_the_solver_converges_to_the_chase_tube():
    """ENO2/RK2 with local Lax-Friedrichs on the chase: V <= V0, and the overstatement of V near the
    boundary (-0.5 < exact < 1.5 m) falls about linearly with the spacing (first order: kinks in V)."""
    worst = []
    for shape in [(13, 11, 11), (25, 21, 21), (49, 41, 41)]:
        grid = chase_grid(shape)
        x = grid.states()
        v0 = GAME.terminal_value(x)
        values = solve(grid, GAME.dynamics(), v0.astype(np.float32), SolverSettings(horizon=3.0, tol=None),
                       boundary=BOUNDARY).values.reshape(shape)
        assert (values <= v0 + 1e-5).all()
        exact = GAME.play(x, 3.0, V_MAX, dt=2e-3)
        near = (exact > -0.5) & (exact < 1.5)
        worst.append(float((values - exact)[near].max()))
    assert worst[0] > 1.6 * worst[1] > 1.6**2 * worst[2]
    assert worst[2] < 0.7
    assert worst[0] > 1.0  # the shipped spacing (2.5 m, 1.2 m/s) overstates straight chases by metres


def test_chase_input_errors():
    with pytest.raises(ValueError, match="3 sizes"):
        chase_grid((3, 3))
    with pytest.raises(ValueError, match="3 entries"):
        GAME.play(np.zeros((2, 4)), 1.0, V_MAX)
    with pytest.raises(ValueError, match="dt > 0"):
        GAME.play(np.zeros(3), 1.0, V_MAX, dt=0.0)
    with pytest.raises(ValueError, match=r"human_level must lie in \[0, 1\]"):
        GAME.play(np.zeros((2, 3)), 1.0, V_MAX, human_level=[0.5, 1.5])
