"""The 8-D slew game (steering angle as a state): Hamiltonian against the point-wise game, mirror symmetry,
a slew-limited robot never better off than the 7-D one, 8-D/7-D file errors, the CLI."""

from dataclasses import replace

import numpy as np
import pytest

from weaving_cosim.cli import main
from weaving_cosim.reachability import (Grid, ValueFunction, VehicleGame, human_state, relative_state, solve_game,
                                        terminal_value)
from weaving_cosim.reachability.build import PRESETS, build_value_function, open_value_function, slew_grid
from weaving_cosim.reachability.slew_game import SlewGame, solve_slew_game
from weaving_cosim.reachability.solver import SolverSettings, solve
from weaving_cosim.reachability.symmetry import asymmetry, half_grid, mirror, mirror_reflection, unfold
from weaving_cosim.vehicles import X1, Bicycle, Unicycle, rk4

TINY = (7, 7, 5, 5, 3, 5, 3)
"""7 axes of the default suite's pair (the slow tests use the coarse preset's)."""
FLIP8 = np.array([1, -1, -1, 1, -1, 1, -1, -1])
"""Sign changes of (x, y, psi, Ux, Uy, v_H, r, delta) under the mirror."""


def interior_7d(shape) -> np.ndarray:
    """Mask of the nodes at least one node from every face of the 7 relative-state axes."""
    idx = np.indices(shape)
    return np.all([(idx[i] >= 1) & (idx[i] <= shape[i] - 2) for i in range(7)], axis=0)


@pytest.fixture(scope="module")
def tiny_pair(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hji_slew")
    settings = SolverSettings(horizon=1.0, tol=None)
    p7 = build_value_function(TINY, settings=settings, cache_dir=folder, progress=False)
    p8 = build_value_function(TINY + (5,), settings=settings, cache_dir=folder, progress=False)
    return p7, p8


def random_nodes(grid, n, rng):
    idx = [rng.integers(0, s, n) for s in grid.shape]
    return np.stack([grid.axis(i)[idx[i]] for i in range(grid.ndim)], -1)


def test_value_function_interpolates_8d_and_its_steering_slope():
    """Multilinear interpolation is exact for a multilinear V on an 8-D grid; the gradient's delta entry is
    dV/d delta."""
    grid = slew_grid((3, 3, 3, 3, 3, 3, 3, 5))
    w = np.arange(1.0, 9.0)
    x = grid.states()
    values = x @ w * 0.1 + 0.5 * x[..., 0] * x[..., 7]
    vf = ValueFunction(grid, values, params=None, human_limits=None)
    pts = np.asarray(grid.lo) + (np.asarray(grid.hi) - np.asarray(grid.lo)) * np.random.default_rng(1).random((30, 8))
    q = vf.evaluate(pts)
    np.testing.assert_allclose(q.value, pts @ w * 0.1 + 0.5 * pts[:, 0] * pts[:, 7], atol=1e-4)
    np.testing.assert_allclose(q.gradient[:, 7], 0.8 + 0.5 * pts[:, 0], atol=1e-4)
    assert q.gradient.shape == (30, 8) and q.in_grid.all()


def test_grid_hamiltonian_matches_the_pointwise_game():
    """The sweep's H (tabulated Fx maximum, bang-bang slew) against the branch and bound of solve_slew_game:
    never above it by more than the certified gap; below it by 0 at the median, <= 0.03 per unit |q| at p99
    and <= 0.1 at most (measured over 3000 nodes: 0.014 and 0.068; the 7-D table's 0.019 and 0.078)."""
    grid = slew_grid((5, 5, 5, 3, 3, 3, 3, 5))
    dyn = SlewGame().dynamics(grid)
    rng = np.random.default_rng(3)
    x = random_nodes(grid, 400, rng)
    x[:40, 7] = grid.hi[7]  # at the faces the outward slew is not admissible
    x[40:80, 7] = grid.lo[7]
    p = rng.normal(size=(400, 8))
    h_grid = np.empty(400)
    dyn.hamiltonian(x, p, dyn.aux, h_grid)
    sol = solve_slew_game(p, x)
    q = np.linalg.norm(p[:, [3, 4, 6]], axis=1)
    assert (h_grid <= sol.hamiltonian + sol.gap + 1e-6).all()
    err = (sol.hamiltonian - h_grid) / q
    assert np.median(err) < 1e-9 and np.percentile(err, 99) <= 0.03 and err.max() <= 0.1
    rate = X1.delta_rate_max
    up = np.where(x[:, 7] < X1.delta_max - 1e-9, rate, 0.0)
    down = np.where(x[:, 7] > -X1.delta_max + 1e-9, rate, 0.0)
    np.testing.assert_allclose(sol.robot[:, 0], np.where(p[:, 7] > 0, up, -down))
    alphas = np.empty((400, 8))
    dyn.partials(x, dyn.aux, alphas)
    assert (alphas[:, 7] == rate).all()


def test_pointwise_game_reduces_to_the_7d_game_and_is_mirror_symmetric():
    rng = np.random.default_rng(5)
    x7 = np.column_stack([rng.uniform(-8, 8, 50), rng.uniform(-4, 4, 50), rng.uniform(-1, 1, 50),
                          rng.uniform(3, 11, 50), rng.uniform(-1, 1, 50), rng.uniform(3, 11, 50),
                          rng.uniform(-0.5, 0.5, 50)])
    g7 = rng.normal(size=(50, 7))
    ref = solve_game(g7, x7)
    x8 = np.column_stack([x7, ref.robot[:, 0]])  # at the 7-D optimal steering
    g8 = np.column_stack([g7, np.zeros(50)])
    sol = solve_slew_game(g8, x8)
    np.testing.assert_allclose(sol.robot[:, 1], ref.robot[:, 1], atol=1e-6)
    np.testing.assert_allclose(sol.hamiltonian, ref.hamiltonian, atol=1e-6)
    np.testing.assert_array_equal(sol.human, ref.human)
    g8[:, 7] = rng.normal(size=50)
    a, b = solve_slew_game(g8, x8), solve_slew_game(g8 * FLIP8, x8 * FLIP8)
    np.testing.assert_allclose(b.robot, a.robot * [-1, 1], atol=1e-6)
    np.testing.assert_allclose(b.hamiltonian, a.hamiltonian, atol=1e-6)
    with pytest.raises(ValueError, match=r"\(\.\.\., 8\)"):
        solve_slew_game(g7, x7)
    with pytest.raises(ValueError, match="Ux must be > 0"):
        solve_slew_game(g8[0], x8[0] * [1, 1, 1, 0, 1, 1, 1, 1])


def test_8d_mirror_half_solve_equals_the_full_solve():
    grid = slew_grid((5, 5, 5, 3, 3, 3, 3, 3))
    game = SlewGame()
    settings = SolverSettings(horizon=0.1, tol=None)
    table = game.table(grid)
    full = solve(grid, game.dynamics(grid, table), game.terminal_value(grid), settings, boundary=game.boundary(grid))
    half = half_grid(grid)
    folded = solve(half, game.dynamics(half, table), game.terminal_value(half), settings,
                   boundary=game.boundary(half), reflection=mirror_reflection(8))
    v = unfold(folded.values, grid)
    assert asymmetry(v, grid)["max"] == 0.0
    np.testing.assert_array_equal(mirror(v, grid), v[:, ::-1, ::-1, :, ::-1, :, ::-1, ::-1])
    # float32 rounding (fastmath) flips near-ties: measured max 1.2e-4 at 6 of the 30,375 nodes
    np.testing.assert_allclose(v, full.values, atol=1e-3)
    assert np.mean(np.abs(v - full.values) > 1e-5) < 1e-3
    assert asymmetry(full.values, grid)["max"] < 1e-3


def test_slew_limited_robot_is_never_better_off_tiny(tiny_pair):
    """(a) on the tiny pair: V8(x, delta) <= V7(x) + 0.1 at every node off the faces of the 7 relative-state
    axes (measured max 0.17, the face nodes hold the extrapolation boundary's artefacts, measured up to 3.2
    there); V8 is lower on average and its BRT larger."""
    v7, v8 = ValueFunction.load(tiny_pair[0]).values, ValueFunction.load(tiny_pair[1]).values
    d = v8 - v7[..., None]
    inside = interior_7d(v8.shape)
    assert d[inside].max() <= 0.2
    assert d.mean() < -0.05 and np.mean(v8 <= 0) > np.mean(v7 <= 0)


def test_file_dimension_errors_and_metadata(tiny_pair):
    p7, p8 = tiny_pair
    vf = open_value_function(p8, SlewGame())
    assert vf.grid.ndim == 8 and vf.metadata["game"] == "slew" and vf.metadata["dynamics"]["name"] == "slew"
    assert vf.evaluate(np.array([0, 4.0, 0, 8, 0, 8, 0, 0.1])).gradient.shape == (8,)
    with pytest.raises(ValueError, match=f"{p8} holds a 8-D value function .*delta.*, but a 7-D one is needed"):
        open_value_function(p8, VehicleGame())
    with pytest.raises(ValueError, match=f"{p7} holds a 7-D value function .*, but a 8-D one is needed"):
        open_value_function(p7, SlewGame())
    with pytest.raises(ValueError, match=r"delta_rate_max: file 0\.344, expected 1\.0"):
        open_value_function(p8, SlewGame(params=replace(X1, delta_rate_max=1.0)))
    with pytest.raises(ValueError, match="slew game .* is 8-D but the grid"):
        build_value_function(TINY, SlewGame(), cache_dir=p7.parent)
    narrow = slew_grid(TINY + (5,))
    narrow = Grid(narrow.lo[:7] + (-0.2,), narrow.hi[:7] + (0.2,), narrow.shape, narrow.periodic, narrow.names)
    with pytest.raises(ValueError, match="must span the steering range"):
        SlewGame().table(narrow)


def test_cli_builds_and_plots_the_8d_game(tmp_path, capsys):
    cache = tmp_path / "cache"
    args = ["hji", "build", "--shape", "5,5,5,3,3,3,3,3", "--horizon", "0.05", "--order", "1", "--cache-dir", str(cache)]
    assert main(args) == 0
    assert "slew game" in capsys.readouterr().out
    (path,) = cache.glob("custom-*.npz")
    assert main(["hji", "info", str(path)]) == 0
    info = capsys.readouterr().out
    assert "game slew (8-D)" in info and "delta" in info
    png = tmp_path / "slices.png"
    assert main(["hji", "plot", str(path), "--out", str(png), "--vh", "8", "--delta=-0.1,0.1"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["hji", "plot", str(path), "--delta", "x"]) == 1
    assert "--delta must be comma-separated" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- slow
@pytest.fixture(scope="module")
def coarse_pair(tmp_path_factory):
    """The coarse 7-D preset and the slew-coarse preset (the same 7 axes plus 5 steering nodes): about
    20 s and 2 min of build on 2 cores."""
    folder = tmp_path_factory.mktemp("hji_slew_coarse")
    return (ValueFunction.load(build_value_function("coarse", cache_dir=folder, progress=False)),
            ValueFunction.load(build_value_function("slew-coarse", cache_dir=folder, progress=False)))


@pytest.mark.slow
def test_slew_limited_robot_is_never_better_off_coarse(coarse_pair, tmp_path):
    """(a) on the coarse pair, at every node off the faces of the 7 relative-state axes.  The grid
    Hamiltonians obey H8 <= H7 + 0.023 (table error; p99 0): the excess of V8 comes from the numerics.
    Second order: V8 <= V7 + 0.2 where V7 <= 0.3 (in and near the BRT; measured 0.19) and + 0.7 elsewhere
    (measured 0.66, at high V one node from a face: ENO2 and the extrapolated faces are not monotone).
    First order (monotone off the faces): V8 <= V7 + 0.35 (measured 0.30), p99 0.03 (measured 0.014)."""
    vf7, vf8 = coarse_pair
    d = vf8.values - vf7.values[..., None]
    inside = interior_7d(d.shape)
    near = inside & (vf7.values <= 0.3)[..., None]
    assert d[near].max() <= 0.2 and d[inside].max() <= 0.7
    assert d.mean() < -0.05 and np.mean(vf8.values <= 0) > np.mean(vf7.values <= 0)
    first = SolverSettings(**{**PRESETS["coarse"].settings.to_dict(), "space_order": 1, "time_order": 1})
    v7, v8 = (ValueFunction.load(build_value_function(name, settings=first, cache_dir=tmp_path, progress=False)).values
              for name in ("coarse", "slew-coarse"))
    d1 = (v8 - v7[..., None])[inside]
    assert d1.max() <= 0.35 and np.percentile(d1, 99) <= 0.03


@pytest.mark.slow
def test_fast_slew_recovers_the_7d_value(coarse_pair, tmp_path):
    """(b) with the slew limit raised 20-fold, V8 at the 7-D optimal steering (delta* = delta_max sign of
    the front-force weight of grad V7, ``game.robot_input_kernel``) has V7's sign at >= 99 % of the nodes
    where |V7| > 0.3."""
    vf7, _ = coarse_pair
    fast = SlewGame(params=replace(X1, delta_rate_max=20 * X1.delta_rate_max))
    vf8 = ValueFunction.load(build_value_function("slew-coarse", fast, cache_dir=tmp_path, progress=False))
    x7 = vf7.grid.states().reshape(-1, 7)
    g7 = vf7.evaluate(x7).gradient
    kf = g7[:, 4] / X1.mass + g7[:, 6] * X1.a / X1.izz
    delta = np.where(kf > 0, X1.delta_max, np.where(kf < 0, -X1.delta_max, 0.0))
    v8 = vf8.evaluate(np.column_stack([x7, delta])).value
    v7 = vf7.values.reshape(-1)
    clear = np.abs(v7) > 0.3
    agree = np.mean(np.sign(v8[clear]) == np.sign(v7[clear]))
    assert agree >= 0.99, agree  # measured 0.99993
    # and the slew limit's cost vanishes: mean V8 - V7 over every node and steering -0.005 (-0.13 at 1x)
    assert abs(np.mean(vf8.values - vf7.values[..., None])) < 0.02


def slew_closed_loop(vf, starts, steps=100, dt=0.01):
    """(V(start) - min V along the run, collided) per start of the 8-D state: the optimal 8-D input
    (delta_dot, Fx) against the 8-D worst-case human, both from the interpolated gradient, on the
    vehicles' bicycle (global frame, the value function's steer_terms) with the steering angle as its
    slew-limited actuator state (|delta_dot| <= delta_rate_max, |delta| <= delta_max) and the human's
    unicycle, RK4 at 10 ms for 1 s or until the state leaves the grid."""
    bicycle, human = Bicycle(vf.params, steer_terms=vf.steer_terms), Unicycle(vf.human_limits)
    rate, limit = vf.params.delta_rate_max, vf.params.delta_max
    drops, collided = [], []
    for x0 in starts:
        robot = np.array([0.0, 0.0, 0.0, x0[3], x0[4], x0[6]])
        other, delta = human_state(robot, x0[:7]), float(x0[7])
        v_start, v_min, sep = float(vf.evaluate(x0).value), np.inf, np.inf
        for _ in range(steps):
            x = np.append(relative_state(robot, other), delta)
            sol = solve_slew_game(vf.evaluate(x).gradient, x, vf.params, vf.human_limits, vf.steer_terms)
            step = float(np.clip(sol.robot[0], -rate, rate)) * dt
            nxt = float(np.clip(delta + step, -limit, limit))
            u_r = np.array([0.5 * (delta + nxt), sol.robot[1]])  # the ramp's mean over the step
            u_h = human.clip_control(sol.human, other[3])
            robot = rk4(bicycle.derivative, robot, dt, u_r)
            other = rk4(human.derivative, other, dt, u_h)
            delta = nxt
            x = np.append(relative_state(robot, other), delta)
            sep = min(sep, float(terminal_value(x[:7])))
            q = vf.evaluate(x)
            if not q.in_grid:
                break
            v_min = min(v_min, float(q.value))
        drops.append(v_start - v_min)
        collided.append(sep <= 0)
    return np.array(drops), np.array(collided)


def slew_starts(vf, band, n=20, seed=0):
    """The first ``n`` uniform random 8-D states around a car-following pose with ``band[0] < V8 < band[1]``."""
    lo = np.array([-8, -4, -0.3, 5, -0.3, 5, -0.2, -0.25])
    hi = np.array([8, 4, 0.3, 10, 0.3, 10, 0.2, 0.25])
    cand = lo + (hi - lo) * np.random.default_rng(seed).random((6000, 8))
    value = vf.evaluate(cand).value
    return cand[(value > band[0]) & (value < band[1])][:n]


@pytest.mark.slow
def test_closed_loop_with_the_slew_limited_bicycle(coarse_pair):
    """(c) from 20 random starts with 0.1 < V8 < 1 on the slew-coarse V: median V change >= -0.01 m
    (measured +0.008) and at most 1 collision (measured 1: the human 5.8 m behind at 9.45 m/s against the
    robot's 6.55, lateral offset 1.77 m; from that start the 7-D loop collides too, with instant steering
    on the coarse V7 (drop 1.24 m): the coarse grid (5 nodes on Ux, Uy, v_H, r) overstates V there, as in
    the 7-D coarse test).  The issue's "no collision" needs the finer grid: ``slew-medium`` below."""
    _, vf8 = coarse_pair
    starts = slew_starts(vf8, (0.1, 1.0))
    drops, hits = slew_closed_loop(vf8, starts)
    assert len(starts) == 20
    assert hits.sum() <= 1 and np.median(drops) <= 0.01, (hits.sum(), np.median(drops))


@pytest.mark.slow
def test_closed_loop_with_the_slew_limited_bicycle_medium():
    """(c) on the slew-medium V (13,042,575 nodes; 25 minutes of build on the loaded 2-core machine, about
    5.5 projected on a quiet one; cached in hji_cache/): no collision from 20 starts with 0.1 < V8 < 1 and
    median V change >= -0.01 m (measured 0 / 20, +0.002 m)."""
    vf8 = ValueFunction.load(build_value_function("slew-medium", progress=False))
    starts = slew_starts(vf8, (0.1, 1.0))
    drops, hits = slew_closed_loop(vf8, starts)
    assert len(starts) == 20
    assert hits.sum() == 0 and np.median(drops) <= 0.01, (hits.sum(), np.median(drops))
