"""The vehicle game's value function on the coarse preset (the ``coarse`` fixture of ``conftest.py``): tube
property, shape, symmetry, closed loop, velocity faces, and the cache file."""

import numpy as np
import pytest

from weaving_cosim.reachability import (PRESETS, ValueFunction, VehicleGame, build_value_function, cache_path,
                                        optimal_robot_input, relative_dynamics, terminal_value,
                                        worst_case_human_input)
from weaving_cosim.reachability import build as build_module
from weaving_cosim.reachability.cache_file import read_value_file
from weaving_cosim.reachability.build import vehicle_grid
from weaving_cosim.reachability.game import solve_game
from weaving_cosim.reachability.solver import SolverSettings, solve
from weaving_cosim.reachability.symmetry import MIRROR, asymmetry, foldable, half_grid, unfold
from weaving_cosim.reachability.vehicle_game import robot_support, robot_table
from weaving_cosim.reachability.slew_game import SlewGame
from weaving_cosim.vehicles import X1
from weaving_cosim.vehicles.integrate import rk4


def test_tube_property(coarse):
    """The solver clips every stage to [min V0, V0] (``solver`` module doc), so these only check that the
    build ran the tube; the face treatment is tested without the clip below."""
    _, vf = coarse
    v0 = VehicleGame().terminal_value(vf.grid)
    assert (vf.values <= v0 + 1e-6).all()  # V(t) = min(V(t), V0)
    assert vf.values.min() >= v0.min() - 1e-3
    assert 0.05 < np.mean(vf.values <= 0) < 0.5
    assert vf.metadata["boundary"] == list(VehicleGame.boundary(vf.grid))


def test_speed_faces_keep_v_above_the_terminal_minimum_without_the_clip():
    """Without the tube (and its clip), first order: V(tau, x) = V0 at a state reachable from x, so min V0 <= V
    everywhere (exact).  With the game's speed-face treatment (Neumann on Ux and v_H: the speed saturates)
    the monotone first-order scheme keeps that; extrapolating the speed faces instead invents values below
    min V0 there (on this grid about 0.27 m below after 1 s)."""
    game, grid = VehicleGame(), vehicle_grid((5, 5, 3, 3, 3, 3, 3))
    dyn, v0 = game.dynamics(grid), game.terminal_value(grid)
    settings = SolverSettings(space_order=1, time_order=1, horizon=1.0, tol=None, tube=False)
    faces = solve(grid, dyn, v0, settings, boundary=game.boundary(grid)).values
    assert faces.min() >= v0.min() - 1e-4
    extrapolated = solve(grid, dyn, v0, settings, boundary="extrapolate").values
    assert extrapolated.min() < v0.min() - 0.1
    low = np.unravel_index(np.argmin(extrapolated), grid.shape)
    assert low[3] in (0, grid.shape[3] - 1) or low[5] in (0, grid.shape[5] - 1)  # at a speed face


def test_half_solve_with_the_mirror_equals_the_full_grid_solve():
    """The build's half solve (mirror plane y = 0, ghosts from mirrored nodes with psi, Uy, r flipped) against
    a plain solve of the whole grid, ENO2/RK2 with the build's faces: equal at every node, in particular in
    the cells on and next to the mirror plane."""
    game, grid = VehicleGame(), vehicle_grid((7, 5, 5, 3, 3, 3, 3))
    half = half_grid(grid)
    settings = SolverSettings(horizon=0.5, tol=None)
    full = solve(grid, game.dynamics(grid), game.terminal_value(grid), settings, boundary=game.boundary(grid))
    folded = solve(half, game.dynamics(half), game.terminal_value(half), settings, boundary=game.boundary(half),
                   reflection=MIRROR)
    assert np.abs(full.values - game.terminal_value(grid)).max() > 1.0  # the solve moved V
    np.testing.assert_allclose(unfold(folded.values, grid), full.values, atol=1e-3)
    np.testing.assert_allclose(folded.values[:, :2], full.values[:, 2:4], atol=1e-3)  # y = 0 and y = h rows


def test_slices_match_reference_solves_and_paper_shape(coarse):
    _, vf = coarse
    ys = np.array([3.4, 4.3, 5.0])
    states = np.stack(np.broadcast_arrays(0.0, ys, 0.0, 8.0, 0.0, 8.0, 0.0), -1)
    # independent reference: the same game solved with hj_reachability and a brute-force Hamiltonian on the
    # coarse and on a 13x13x9x7x5x7x5 grid gave about 0.05-0.09, 0.83-0.87, 1.44-1.48 (second/third order)
    np.testing.assert_allclose(vf.evaluate(states).value, [0.07, 0.85, 1.46], atol=0.12)
    # unsafe to be just behind a slower car: the human 6 m ahead at 4 m/s is worse than 6 m behind
    ahead, behind = vf.evaluate(np.array([[6.0, 0, 0, 8, 0, 4, 0], [-6.0, 0, 0, 8, 0, 4, 0]])).value
    assert ahead < behind - 0.5
    # the unsafe set of a slower human reaches further ahead than behind (pear shape)
    xs = np.linspace(-15, 15, 301)
    line = vf.evaluate(np.stack(np.broadcast_arrays(xs, 0.0, 0.0, 8.0, 0.0, 5.0, 0.0), -1)).value
    unsafe = xs[line <= 0]
    assert unsafe.max() > -unsafe.min() + 0.5
    # V grows with lateral separation at equal speeds
    lateral = vf.evaluate(np.stack(np.broadcast_arrays(0.0, np.linspace(2, 5, 7), 0.0, 8.0, 0.0, 8.0, 0.0), -1)).value
    assert (np.diff(lateral) > 0).all()


def test_mirror_symmetry_is_exact(coarse):
    """The build solves on the y >= 0 half with a mirror boundary, so V is exactly symmetric."""
    _, vf = coarse
    v = vf.values
    assert vf.metadata["folded"]
    np.testing.assert_array_equal(v, v[:, ::-1, ::-1, :, ::-1, :, ::-1])  # (x, -y, -psi, Ux, -Uy, v, -r)
    q = vf.evaluate(np.array([[1.0, 2.0, 0.1, 8, 0.3, 7, 0.1], [1.0, -2.0, -0.1, 8, -0.3, 7, -0.1]]))
    assert q.value[0] == pytest.approx(q.value[1], abs=1e-6)
    np.testing.assert_allclose(q.gradient[0] * [1, -1, -1, 1, -1, 1, -1], q.gradient[1], atol=1e-5)


def test_fold_and_unfold():
    grid = PRESETS["coarse"].grid
    half = half_grid(grid)
    assert half.shape == (9, 5, 7, 5, 5, 5, 5) and half.lo[1] == 0.0 and np.allclose(half.spacing, grid.spacing)
    rng = np.random.default_rng(1)
    full = unfold(rng.random(half.shape), grid)
    assert full.shape == grid.shape and asymmetry(full, grid)["max"] == 0.0
    np.testing.assert_array_equal(full, unfold(full[:, 4:], grid))
    lopsided = vehicle_grid((9, 8, 7, 5, 5, 5, 5))
    assert not foldable(lopsided)
    with pytest.raises(ValueError, match="odd number of nodes"):
        half_grid(lopsided)
    with pytest.raises(ValueError, match="expected"):
        unfold(np.zeros(grid.shape), grid)


def test_robot_table_is_conservative_and_accurate():
    ux, uy, r = np.array([3.0, 8.0]), np.array([-1.0, 0.5]), np.array([-0.5, 0.0])
    table = robot_table(ux, uy, r)
    rng = np.random.default_rng(0)
    for c in range(8):
        x = np.array([0, 0, 0, ux[c // 4], uy[(c // 2) % 2], 8.0, r[c % 2]])
        for q in rng.normal(size=(20, 3)):
            grad = np.array([0, 0, 0, q[0], 0, 0, 0.0])
            grad[[3, 4, 6]] = q
            sol = solve_game(grad, x)
            best = relative_dynamics(x, sol.robot, [0, 0], steer_terms=False)[[3, 4, 6]] @ q
            tab = robot_support(q[0], q[1], q[2], table.points, c, table.res)
            assert tab <= best + sol.gap + 1e-9  # tabulated points are achievable
            assert best - tab <= 0.05 * np.linalg.norm(q)
    assert table.certified and (table.gap > 0).all()


CONSERVATIVE_EPS = 0.05
"""eps with the conservative interpolation in the closed-loop check (the paper's value)."""


def near_boundary_starts(vf, band, n=20, seed=0):
    """The first ``n`` of uniform random states around a car-following pose with ``band[0] < V < band[1]``."""
    lo, hi = np.array([-8, -4, -0.3, 5, -0.3, 5, -0.2]), np.array([8, 4, 0.3, 10, 0.3, 10, 0.2])
    cand = lo + (hi - lo) * np.random.default_rng(seed).random((6000, 7))
    value = vf.evaluate(cand).value
    return cand[(value > band[0]) & (value < band[1])][:n]


def closed_loop(vf, starts, controller, steps=100):
    """(V(start) - min V along the run, collided) per start: ``controller(grad V, x)`` against the worst-case
    human of the same gradient, simulated through relative_dynamics (RK4, 10 ms, 1 s or until out of grid)."""
    drops, collided = [], []
    for x0 in starts:
        x, v_start, v_min, sep = x0.copy(), float(vf.evaluate(x0).value), np.inf, np.inf
        for _ in range(steps):
            q = vf.evaluate(x)
            u_h = worst_case_human_input(q.gradient, x)
            x = rk4(lambda s: relative_dynamics(s, controller(q.gradient, x), u_h, steer_terms=False), x, 0.01)
            sep = min(sep, float(terminal_value(x)))
            if not vf.evaluate(x).in_grid:
                break
            v_min = min(v_min, float(vf.evaluate(x).value))
        drops.append(v_start - v_min)
        collided.append(sep <= 0)
    return np.array(drops), np.array(collided)


def optimal(grad, x):
    return optimal_robot_input(grad, x)


def passive(grad, x):
    return np.array([0.0, X1.drag_0 + X1.drag_1 * x[3]])


def test_closed_loop_optimal_control_keeps_v_up(coarse, coarse_interpolation_error):
    """Bounds derived from the measured interpolation error (``conftest``): the interpolant lies within
    [V - under, V + over] of the grid's V, so a start reading V > over has V > 0 (no collision under the
    optimal control: the game's guarantee, simulated with the game's own dynamics), and along a run where
    the exact V does not fall (the optimal control) the interpolant falls by at most over + under.
    Coasting is not bound by that: it falls further and collides."""
    _, vf = coarse
    err = coarse_interpolation_error
    starts = near_boundary_starts(vf, (err.over, err.over + 0.6), n=8)
    opt_drop, opt_hits = closed_loop(vf, starts, optimal)
    passive_drop, passive_hits = closed_loop(vf, starts, passive)
    assert len(starts) == 8
    assert opt_hits.sum() == 0 and passive_hits.sum() > 0
    assert np.median(opt_drop) <= err.over + err.under < np.median(passive_drop)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["medium", "paper"])
def test_closed_loop_on_the_fine_grids(preset):
    """On the medium and paper grids, from 20 states with 0.4 < V < 1 (beyond the interpolation error near
    the box corners that sets eps = 0.4), the optimal control never collides and V does not fall at the
    median, while coasting collides in most runs (measured: 0/20 on both, median drop -0.008 / -0.007 m;
    coasting 13/20 and 15/20).  The paper grid builds in about 8 minutes on 2 cores if not cached."""
    vf = ValueFunction.load(build_value_function(preset, progress=False))
    starts = near_boundary_starts(vf, (0.4, 1.0))
    opt_drop, opt_hits = closed_loop(vf, starts, optimal)
    passive_drop, passive_hits = closed_loop(vf, starts, passive)
    assert len(starts) == 20
    assert opt_hits.sum() == 0 and np.median(opt_drop) <= 0.01 and np.mean(opt_drop <= 0.05) >= 0.8
    assert passive_hits.sum() >= 10 and np.median(passive_drop) > 1.0


@pytest.mark.slow
def test_closed_loop_from_low_values_with_the_conservative_interpolation():
    """Paper grid, 20 starts with EPS < V < 0.6 (the range eps = 0.4 left out): read by the multilinear
    interpolant, 4 of 20 collide under the optimal control (measured; they read 0.10-0.38 while the
    boxes are 0.04 m apart or overlap, or the grid's V itself is high); read by the ``"conservative"``
    interpolation (``reachability.interpolation``) those starts fall below EPS and none of the 20 it
    picks collides (measured 0/20).  The gradient, and so the control, is the same in both modes."""
    vf = ValueFunction.load(build_value_function("paper", progress=False))
    cons = vf.with_interpolation("conservative")
    plain_starts, cons_starts = (near_boundary_starts(v, (CONSERVATIVE_EPS, 0.6)) for v in (vf, cons))
    _, plain_hits = closed_loop(vf, plain_starts, optimal)
    _, cons_hits = closed_loop(cons, cons_starts, optimal)
    assert len(plain_starts) == len(cons_starts) == 20
    assert plain_hits.sum() >= 2 and cons_hits.sum() == 0


def test_cache_hit_mismatch_and_corruption(coarse, tmp_path, monkeypatch):
    path, vf = coarse
    # a second call is a cache hit (no solve)
    monkeypatch.setattr(build_module, "solve", lambda *a, **k: pytest.fail("solved again"))
    assert build_value_function("coarse", cache_dir=path.parent, progress=False) == path
    assert vf.params == X1 and vf.steer_terms is False and vf.metadata["solver"]["space_order"] == 2
    with pytest.raises(ValueError, match=r"params\.mu: file 0\.92, expected 0\.5"):
        ValueFunction.load(path, params=VehicleGame().params.__class__(**{**X1.to_dict(), "mu": 0.5}))
    with pytest.raises(ValueError, match="steer_terms: file False, expected True"):
        ValueFunction.load(path, steer_terms=True)
    data = bytearray(path.read_bytes())
    bad = tmp_path / "flipped.npz"
    data[len(data) // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=f"{bad}.*(checksum|corrupted)"):
        ValueFunction.load(bad)
    short = tmp_path / "short.npz"
    short.write_bytes(path.read_bytes()[: len(data) // 3])
    with pytest.raises(ValueError, match=f"{short}.*truncated or corrupted"):
        read_value_file(short)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_value_file(tmp_path / "missing.npz")


def test_cache_key_ignores_prose_not_code():
    doc = 'def f(x):\n    """V."""\n    return x + 1  # note\nN = 3\n"""About N."""\n'
    assert build_module._code_only(doc) == build_module._code_only("def f(x):\n    return x + 1\nN = 3\n")
    assert build_module._code_only(doc) != build_module._code_only("def f(x):\n    return x + 2\nN = 3\n")


def test_interrupted_build_leaves_no_file(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(build_module, "solve", interrupted)
    monkeypatch.setattr(VehicleGame, "table", lambda self, grid: None)
    monkeypatch.setattr(VehicleGame, "dynamics", lambda self, grid, table=None: None)
    with pytest.raises(KeyboardInterrupt):
        build_value_function("coarse", cache_dir=tmp_path, progress=False)
    assert list(tmp_path.iterdir()) == []
    # and an interrupted write leaves neither the file nor its temporary
    from weaving_cosim.reachability import cache_file

    monkeypatch.setattr(cache_file.np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cache_file.write_value_file(tmp_path / "v.npz", np.zeros((2, 2), np.float32), {"grid": {"shape": [2, 2]}})
    assert list(tmp_path.iterdir()) == []


def test_build_inputs_are_validated(tmp_path):
    with pytest.raises(ValueError, match="unknown grid preset"):
        build_value_function("huge", cache_dir=tmp_path)
    with pytest.raises(ValueError, match="7 sizes"):
        build_value_function((9, 9, 7), cache_dir=tmp_path)
    with pytest.raises(ValueError, match="VehicleGame"):
        build_value_function("coarse", game="x", cache_dir=tmp_path)
    assert cache_path("coarse", cache_dir=tmp_path) != cache_path("paper", cache_dir=tmp_path)
    assert cache_path("coarse", VehicleGame(steer_terms=True), cache_dir=tmp_path) != cache_path("coarse", cache_dir=tmp_path)
    assert set(PRESETS) == {"coarse", "medium", "paper", "slew-coarse", "slew-medium", "slew-medium-steer",
                            "slew-medium-stop", "slew-wide-stop", "slew-speed-stop", "slew-paper"}
    # a preset's steer_terms picks its default game: slew-medium-steer is slew-medium's grid and solver with the
    # cos/sin(delta) terms kept, the same inputs as an explicit SlewGame(steer_terms=True)
    steer = cache_path("slew-medium-steer", cache_dir=tmp_path).name.split("-")[-1]
    assert steer == cache_path("slew-medium", SlewGame(steer_terms=True), cache_dir=tmp_path).name.split("-")[-1]
    assert steer != cache_path("slew-medium", cache_dir=tmp_path).name.split("-")[-1]
    assert PRESETS["paper"].grid.size == 9_979_281 and PRESETS["slew-paper"].grid.size == 9_979_281 * 7


@pytest.mark.slow
def test_first_order_is_more_optimistic_than_second(coarse):
    """First vs third order flipped about 3 % of the node signs in the independent hj_reachability solves of
    this game (see ``test_slices_match_reference_solves_and_paper_shape``), first order the more optimistic."""
    path, second = coarse
    settings = PRESETS["coarse"].settings
    first_path = build_value_function("coarse", settings=settings.__class__(**{**settings.to_dict(), "space_order": 1,
                                                                            "time_order": 1}),
                                      cache_dir=path.parent, progress=False)
    a, b = ValueFunction.load(first_path).values, second.values
    differ = np.sign(a) != np.sign(b)
    assert 0.005 < differ.mean() < 0.06
    assert (a[differ] > b[differ]).mean() > 0.9
