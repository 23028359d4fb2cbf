"""The 8-D game in the plant's low-speed form (``SlewGame.low_speed``): the certified Fx maximum of the blended
model, the kinematic robot at a standstill, the dynamic game unchanged above the blend band, and a grid that
covers stopped cars."""

import math

import numpy as np
import pytest

from weaving_cosim.reachability import off_grid
from weaving_cosim.reachability.build import (PRESETS, STANDSTILL_SPEEDS, build_value_function, cache_key, game_for,
                                              open_value_function, slew_grid)
from weaving_cosim.reachability.game import fx_branch_and_bound
from weaving_cosim.reachability.slew_game import SlewGame, solve_slew_game
from weaving_cosim.reachability.solver import SolverSettings
from weaving_cosim.vehicles import X1
from weaving_cosim.vehicles.bicycle import body_accel
from weaving_cosim.vehicles.low_speed import NO_BLEND, POWER_SPEED_FLOOR, LowSpeedSettings, low_speed_accel

LS = LowSpeedSettings()
P = X1.packed()


def objective(q, ux, uy, r, delta, fx, ls):
    return float(np.dot(q, low_speed_accel(ux, uy, r, delta, fx, P, True, ls)))


@pytest.mark.parametrize("ux", [0.0, 0.4, 1.0, 1.5, 2.0, 2.7, 3.0, 6.0])
def test_the_blended_fx_maximum_is_certified_against_a_dense_search(ux):
    """max over Fx of q . a of the blended model (kinematic below 1 m/s, blended to 3 m/s) never exceeds the
    branch and bound's value plus its certified gap, on a dense Fx grid, at random directions and states."""
    rng = np.random.default_rng(int(ux * 10))
    f_hi = min(X1.fx_max, X1.p_max / max(ux, POWER_SPEED_FLOOR))
    forces = np.linspace(X1.fx_min, f_hi, 1201)
    for _ in range(40):
        q = rng.normal(size=3)
        uy, r, delta = rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-X1.delta_max, X1.delta_max)
        fx, val, gap = fx_branch_and_bound(q[0], q[1], q[2], ux, uy, r, delta, P, True, 1e-3 * np.abs(q).sum(),
                                           LS.packed())
        assert X1.fx_min <= fx <= f_hi
        assert val == pytest.approx(objective(q, ux, uy, r, delta, fx, LS.packed()), abs=1e-9)
        dense = max(objective(q, ux, uy, r, delta, f, LS.packed()) for f in forces)
        assert dense <= val + gap + 1e-9 * (1 + abs(val))


def test_without_the_blend_the_accelerations_are_the_dynamic_bicycles():
    """``NO_BLEND`` (every game on the paper's box) gives ``body_accel`` bit for bit, and the blend itself is
    the dynamic model from v_dyn up."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        ux = rng.uniform(0.2, 12)
        args = (ux, rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-8000, 5000))
        assert low_speed_accel(*args[:4], args[4], P, True, NO_BLEND) == body_accel(*args[:4], args[4], P, True)
        if ux >= LS.v_dyn:
            assert low_speed_accel(*args[:4], args[4], P, True, LS.packed()) == body_accel(*args[:4], args[4], P, True)


def test_a_stopped_robot_gains_lateral_speed_only_by_driving_off_along_its_steering():
    """At Ux = Uy = r = 0 the kinematic bicycle's best dUy is the drive's (Fx - drag_0) / m times
    b tan(delta) / L at the state's steering angle (no sideways slide), and it cannot brake into reverse."""
    delta = 0.2
    x = np.array([5.0, 3.0, 0.0, 0.0, 0.0, 6.0, 0.0, delta])
    grad = np.zeros(8)
    grad[4] = 1.0
    sol = solve_slew_game(grad, x, X1, steer_terms=True, low_speed=LS)
    f_hi = min(X1.fx_max, X1.p_max / POWER_SPEED_FLOOR)
    lateral = (f_hi - X1.drag_0) / X1.mass * X1.b * math.tan(delta) / (X1.a + X1.b)
    assert sol.robot[1] == pytest.approx(f_hi, rel=1e-3)
    assert float(sol.hamiltonian) == pytest.approx(lateral, rel=1e-3)  # H = max dUy here (grad V = e_Uy)
    grad[4], grad[3] = 0.0, -1.0  # the most negative dUx: braking at a standstill holds the car
    sol = solve_slew_game(grad, x, X1, steer_terms=True, low_speed=LS)
    assert low_speed_accel(0.0, 0.0, 0.0, delta, sol.robot[1], P, True, LS.packed())[0] == 0.0


def test_the_point_game_at_a_standstill_needs_the_low_speed_form():
    x = np.array([5.0, 3.0, 0.0, 0.0, 0.0, 6.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="Ux must be > 0 m/s"):
        solve_slew_game(np.ones(8), x, X1, steer_terms=True)
    assert np.isfinite(solve_slew_game(np.ones(8), x, X1, steer_terms=True, low_speed=LS).hamiltonian)


def test_the_stop_preset_covers_stopped_cars_with_its_own_cache_key():
    preset = PRESETS["slew-medium-stop"]
    grid = preset.grid
    for axis in ("ux", "v_h"):
        i = grid.names.index(axis)
        assert (grid.lo[i], grid.hi[i]) == STANDSTILL_SPEEDS
    game = game_for(grid, preset="slew-medium-stop")
    assert game.low_speed == LowSpeedSettings() and game.steer_terms
    steer = PRESETS["slew-medium-steer"]
    assert cache_key(grid, game, preset.settings) != cache_key(steer.grid, game_for(steer.grid, preset="slew-medium-steer"),
                                                               steer.settings)
    with pytest.raises(ValueError, match="Ux > 0 m/s"):
        SlewGame(steer_terms=True).check_grid(grid)
    SlewGame(steer_terms=True, low_speed=LS).check_grid(grid)


def test_the_speed_preset_is_the_stop_preset_with_eleven_nodes_on_both_speed_axes():
    stop, fine = PRESETS["slew-medium-stop"], PRESETS["slew-speed-stop"]
    for i, name in enumerate(stop.grid.names):
        lo_hi = (fine.grid.lo[i], fine.grid.hi[i])
        assert lo_hi == (stop.grid.lo[i], stop.grid.hi[i])
        assert fine.grid.shape[i] == (11 if name in ("ux", "v_h") else stop.grid.shape[i])
    assert fine.grid.spacing[fine.grid.names.index("ux")] == pytest.approx(1.2)
    assert (fine.steer_terms, fine.low_speed, fine.settings) == (stop.steer_terms, stop.low_speed, stop.settings)


def test_the_wide_preset_is_the_stop_preset_with_a_wider_lateral_extent_at_the_same_spacing():
    stop, wide = PRESETS["slew-medium-stop"], PRESETS["slew-wide-stop"]
    y = wide.grid.names.index("y_rel")
    assert (wide.grid.lo[y], wide.grid.hi[y]) == (-7.5, 7.5)
    np.testing.assert_allclose(wide.grid.spacing, stop.grid.spacing)
    for i in range(8):
        if i != y:
            assert (wide.grid.lo[i], wide.grid.hi[i], wide.grid.shape[i]) == (stop.grid.lo[i], stop.grid.hi[i],
                                                                               stop.grid.shape[i])
    assert (wide.steer_terms, wide.low_speed, wide.settings) == (stop.steer_terms, stop.low_speed, stop.settings)
    with pytest.raises(ValueError, match="y_half must be a positive number"):
        slew_grid((5, 5, 3, 3, 3, 3, 3, 3), y_half=-1.0)


@pytest.fixture(scope="module")
def stop_vf(tmp_path_factory):
    """A tiny standstill grid: x_rel nodes every 7.5 m, psi_rel -pi/2, 0, pi/2, speeds 0 / 6 / 12 m/s."""
    grid = slew_grid((5, 5, 3, 3, 3, 3, 3, 3), standstill=True)
    path = build_value_function(grid, SlewGame(steer_terms=True, low_speed=LS), SolverSettings(horizon=1.0, tol=None),
                                cache_dir=tmp_path_factory.mktemp("stop"), progress=False)
    with pytest.raises(ValueError, match="low_speed: file"):
        open_value_function(path, SlewGame(steer_terms=True))
    return open_value_function(path, SlewGame(steer_terms=True, low_speed=LS))


def test_a_stopped_pair_reads_on_the_grid_and_keeps_its_distance_when_both_stand(stop_vf):
    """Both cars stopped, the human 7.5 m ahead in the robot's lane, heading the same way: the human cannot
    reverse and cannot turn back within the horizon, the robot stands, so V is the terminal distance
    (7.5 m less the half lengths), up to the scheme's dissipation; and the state is in the grid."""
    assert stop_vf.low_speed == LS  # what the controllers read the rows and the avoidance input in
    x = np.array([7.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    q = stop_vf.evaluate(x)
    assert int(q.status) == off_grid.IN_GRID
    gap = 7.5 - X1.length
    assert gap - 0.5 <= float(q.value) <= gap + 1e-6
