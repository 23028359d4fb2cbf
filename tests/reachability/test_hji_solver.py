"""Grid, finite-difference schemes and the level-set solver on problems with known answers."""

import math

import numpy as np
import pytest

from weaving_cosim.reachability import Grid, SolverSettings, solve
from weaving_cosim.reachability.systems.air3d import Air3D, air3d_grid
from weaving_cosim.reachability.systems.isotropic import IsotropicGame
from weaving_cosim.reachability.schemes import (EXTRAPOLATE, NEUMANN, PERIODIC, Reflection, block_derivatives,
                                                stencil_tables)

GAME = IsotropicGame(robot_speed=0.5, human_speed=1.0, radius=1.0)


def test_grid_maps_and_validation():
    g = Grid((0.0, -1.0), (1.0, 1.0), (11, 8), (False, True), ("a", "b"))
    np.testing.assert_allclose(g.spacing, [0.1, 0.25])
    np.testing.assert_allclose(g.axis(1), [-1, -0.75, -0.5, -0.25, 0, 0.25, 0.5, 0.75])
    assert g.size == 88 and list(g.strides) == [8, 1]
    assert g.states().shape == (11, 8, 2)
    np.testing.assert_allclose(g.fractional_index([0.35, 1.0]), [3.5, 0.0])  # periodic wrap of hi
    assert g.nearest_index([[0.33, -0.2]])[0][0] == 3
    assert g.contains([[0.5, 7.0], [1.2, 0.0]]).tolist() == [True, False]
    assert Grid.from_dict(g.to_dict()) == g
    with pytest.raises(ValueError, match="hi > lo"):
        Grid((0.0,), (0.0,), (5,))
    with pytest.raises(ValueError, match="3 axes"):
        Grid((0, 0), (1, 1), (3, 3, 3))
    with pytest.raises(ValueError, match="size >= 2"):
        Grid((0,), (1,), (1,))
    with pytest.raises(ValueError, match="finite"):
        Grid((0, -np.inf), (1, 1), (3, 3))


def derivatives(v, shape, codes, spacing, order, reflection=None):
    """(D-, D+) at every node through the solver's stencil kernel (one block over the whole grid)."""
    n, size = len(shape), int(np.prod(shape))
    strides = [int(np.prod(shape[i + 1:])) for i in range(n)]
    axis = -1 if reflection is None else reflection.axis
    flip = (reflection or Reflection(0)).flip_strides(Grid((0.0,) * n, (1.0,) * n, shape))
    off, w, flags = stencil_tables(shape, strides, codes, axis)
    xs, ps, jumps = np.empty((size, n)), np.empty((size, n)), np.empty((size, n))
    block_derivatives(np.asarray(v, dtype=np.float64).ravel(), 0, size, False, np.zeros(n, dtype=np.int64), 0,
                      np.asarray(shape), np.asarray(strides), np.asarray(spacing, dtype=float), np.zeros(n),
                      off.ravel(), w.ravel(), flags.ravel(), axis, flip, order, xs, ps, jumps)
    return ps - jumps, ps + jumps, xs


def test_one_sided_differences_and_ghosts():
    h = 0.5
    x = np.arange(6) * h
    dm, dp, xs = derivatives(x**2, (6,), (EXTRAPOLATE,), (h,), 2)  # ENO2 is exact on quadratics inside
    np.testing.assert_allclose(xs[:, 0], x)
    np.testing.assert_allclose(dm[2:4, 0], 2 * x[2:4])
    np.testing.assert_allclose(dp[2:4, 0], 2 * x[2:4])
    dm, dp, _ = derivatives(x**2, (6,), (EXTRAPOLATE,), (h,), 1)  # first order is off by h
    np.testing.assert_allclose(dm[1:, 0], 2 * x[1:] - h)
    np.testing.assert_allclose(dp[:-1, 0], 2 * x[:-1] + h)
    lin = np.array([1.0, 3.0, 5.0])  # ghosts: linear extrapolation keeps the slope, Neumann kills it
    dm, dp, _ = derivatives(lin, (3,), (EXTRAPOLATE,), (1.0,), 2)
    np.testing.assert_allclose(dm[:, 0], 2.0)
    np.testing.assert_allclose(dp[:, 0], 2.0)
    dm, dp, _ = derivatives(lin, (3,), (NEUMANN,), (1.0,), 1)
    assert dm[0, 0] == 0.0 and dp[2, 0] == 0.0
    dm, dp, _ = derivatives(lin, (3,), (PERIODIC,), (1.0,), 1)
    assert dm[0, 0] == -4.0 and dp[2, 0] == -4.0
    # 2-D: the stencil follows each axis' stride; V = 3 a + b^2 on a 5 x 6 grid
    a, b = np.meshgrid(np.arange(5.0), np.arange(6.0) * h, indexing="ij")
    dm, dp, xs = derivatives(3 * a + b**2, (5, 6), (EXTRAPOLATE, EXTRAPOLATE), (1.0, h), 2)
    np.testing.assert_allclose(dm[:, 0], 3.0)
    np.testing.assert_allclose(dp[:, 0], 3.0)
    inner = ((xs[:, 1] > h) & (xs[:, 1] < 4 * h))
    np.testing.assert_allclose(dm[inner, 1], 2 * xs[inner, 1])


@pytest.mark.parametrize("order", [1, 2])
def test_mirror_ghosts_match_the_full_grid(order):
    """On half of a grid symmetric under (a, b) -> (-a, -b), the reflection's ghosts give the full grid's
    one-sided differences; V = a^2 + a b + cos(3 b) has that symmetry and no other."""
    a, b = np.meshgrid(np.linspace(-2, 2, 9), np.linspace(-1, 1, 7), indexing="ij")
    v = a**2 + a * b + np.cos(3 * b)
    full = derivatives(v, (9, 7), (EXTRAPOLATE, EXTRAPOLATE), (0.5, 1 / 3), order)
    half = derivatives(v[4:], (5, 7), (EXTRAPOLATE, EXTRAPOLATE), (0.5, 1 / 3), order, Reflection(0, (1,)))
    for f, h in zip(full[:2], half[:2]):
        np.testing.assert_allclose(h, f.reshape(9, 7, 2)[4:].reshape(-1, 2), atol=1e-12)


def test_half_grid_solve_with_reflection_equals_the_full_solve():
    full_grid, half_grid = Grid((-3.0, -3.0), (3.0, 3.0), (41, 41)), Grid((0.0, -3.0), (3.0, 3.0), (21, 41))
    settings = SolverSettings(horizon=0.6, tol=None)
    full = solve(full_grid, GAME.dynamics(), GAME.terminal_value(full_grid), settings)
    half = solve(half_grid, GAME.dynamics(), GAME.terminal_value(half_grid), settings, reflection=Reflection(0))
    np.testing.assert_allclose(half.values, full.values[20:], atol=1e-5)
    assert half.steps == full.steps
    with pytest.raises(ValueError, match="start at 0"):
        solve(full_grid, GAME.dynamics(), GAME.terminal_value(full_grid), settings, reflection=Reflection(0))
    with pytest.raises(ValueError, match="symmetric about 0"):
        solve(Grid((0.0, 0.0), (3.0, 3.0), (21, 21)), GAME.dynamics(), np.zeros((21, 21)), settings,
              reflection=Reflection(0, (1,)))


@pytest.mark.parametrize("order", [1, 2])
def test_neumann_face_is_the_saturated_state_and_extrapolation_the_open_line(order):
    """1-D isotropic game on x in [0.5, 3.5] from V0 = x - 1 (= |x| - R there), speed c = b - a = 0.5, tube off
    (so no clip hides the faces).  Derivation: V(tau, x) = min of V0 over the states reachable in tau.
    If x saturates at the lower face (a speed box: the state cannot leave it, the Neumann treatment) the
    reachable set is [max(x - c tau, 0.5), ...] and V = max(x - c tau, 0.5) - 1, so V = -0.5 on and next to
    the face at tau = 1.  On the open line (what linear extrapolation continues) V = max(x - c tau, 0) - 1:
    -1.0 on the face, -0.95 at the next node."""
    g = Grid((0.5,), (3.5,), (61,))
    settings = SolverSettings(space_order=order, time_order=order, horizon=1.0, tol=None, tube=False)
    x, c = g.axis(0), GAME.human_speed - GAME.robot_speed
    saturated = solve(g, GAME.dynamics(), x - 1.0, settings, boundary="neumann").values
    open_line = solve(g, GAME.dynamics(), x - 1.0, settings, boundary="extrapolate").values
    np.testing.assert_allclose(saturated[:3], np.maximum(x[:3] - c, 0.5) - 1.0, atol=1e-4)
    np.testing.assert_allclose(open_line[:3], np.maximum(x[:3] - c, 0.0) - 1.0, atol=1e-4)
    # the two differ by c tau - (x - x_face) near the face and agree away from it (beyond the kink at x = 1)
    np.testing.assert_allclose(saturated[x > 1.2], open_line[x > 1.2], atol=1e-3)


def test_dynamics_without_their_own_sweep_use_the_generic_one():
    from dataclasses import replace

    g = Grid((-3.0, -3.0), (3.0, 3.0), (31, 31))
    settings = SolverSettings(horizon=0.3, tol=None)
    own = solve(g, GAME.dynamics(), GAME.terminal_value(g), settings)
    generic = solve(g, replace(GAME.dynamics(), sweep=None), GAME.terminal_value(g), settings)
    np.testing.assert_allclose(generic.values, own.values, atol=1e-6)


def radius_error(shape, lo, hi, order, horizon=1.0, dissipation="local"):
    g = Grid(lo, hi, shape)
    r = solve(g, GAME.dynamics(), GAME.terminal_value(g),
              SolverSettings(space_order=order, time_order=order, horizon=horizon, tol=None, dissipation=dissipation))
    exact = GAME.radius + (GAME.human_speed - GAME.robot_speed) * r.time
    measure = (r.values <= 0).sum() * np.prod(g.spacing)
    radius = measure / 2 if g.ndim == 1 else math.sqrt(measure / math.pi)
    return abs(radius - exact), r, g


@pytest.mark.parametrize("order", [1, 2])
def test_1d_and_2d_zero_level_converges_under_refinement(order):
    e1 = [radius_error((n,), (-3.0,), (3.0,), order)[0] for n in (61, 121, 241)]
    e2 = [radius_error((n, n), (-3.0, -3.0), (3.0, 3.0), order)[0] for n in (41, 81, 161)]
    for e in (e1, e2):
        assert e[-1] < e[0] and e[-1] < 0.025
    # away from the kink at the origin V matches the closed form
    err, r, g = radius_error((161, 161), (-3.0, -3.0), (3.0, 3.0), order)
    far = np.linalg.norm(g.states(), axis=-1) > 1.0
    assert np.abs(r.values - GAME.exact(g, r.time))[far].max() < (0.06 if order == 1 else 0.03)


def test_second_order_beats_first_order_in_2d():
    assert radius_error((81, 81), (-3.0, -3.0), (3.0, 3.0), 2)[0] < radius_error((81, 81), (-3.0, -3.0), (3.0, 3.0), 1)[0]


def test_global_lax_friedrichs_accuracy_and_tube():
    """The isotropic game's partial bounds are constant, so global LF is the local scheme there: the same
    accuracy against the closed form (radius and values away from the kink)."""
    g = Grid((-3.0, -3.0), (3.0, 3.0), (61, 61))
    v0 = GAME.terminal_value(g)
    a = solve(g, GAME.dynamics(), v0, SolverSettings(dissipation="global", horizon=0.5, tol=None))
    assert (a.values <= v0).all()
    err, r, g = radius_error((81, 81), (-3.0, -3.0), (3.0, 3.0), 2, 0.5, dissipation="global")
    assert err < 0.05
    far = np.linalg.norm(g.states(), axis=-1) > 1.0
    assert np.abs(r.values - GAME.exact(g, r.time))[far].max() < 0.03


@pytest.mark.parametrize("dissipation", ["local", "global"])
def test_one_step_is_the_lax_friedrichs_update_with_the_chosen_bounds(dissipation):
    """One forward-Euler step of air3d (partial bounds vary with the state), recomputed here from the
    module doc's formula: V1 = V0 + dt (H(x, (D- + D+)/2) + sum_i alpha_i (D+ - D-)/2) with alpha_i the
    node's bounds (local) or their grid maximum (global); the two settings give different V1."""
    game, g = Air3D(), air3d_grid((21, 16, 20))
    v0 = game.terminal_value(g)
    dt = 1e-3  # below the CFL step: one step
    r = solve(g, game.dynamics(), v0, SolverSettings(space_order=2, time_order=1, horizon=dt, tol=None,
                                                     dissipation=dissipation, tube=False))
    assert r.steps == 1 and r.dt == pytest.approx(dt)
    dm, dp, _ = derivatives(v0, g.shape, (EXTRAPOLATE, EXTRAPOLATE, PERIODIC), g.spacing, 2)
    x = g.states().reshape(-1, 3)
    dyn = game.dynamics()
    h, alpha = np.empty(g.size), np.empty((g.size, 3))
    dyn.hamiltonian(x, 0.5 * (dm + dp), dyn.aux, h)
    dyn.partials(x, dyn.aux, alpha)
    if dissipation == "global":
        alpha = np.broadcast_to(alpha.max(axis=0), alpha.shape)
    expected = v0.reshape(-1) + dt * (h + (alpha * 0.5 * (dp - dm)).sum(-1))
    np.testing.assert_allclose(r.values.reshape(-1), expected, atol=2e-6)
    other = solve(g, game.dynamics(), v0, SolverSettings(space_order=2, time_order=1, horizon=dt, tol=None, tube=False,
                                                         dissipation="global" if dissipation == "local" else "local"))
    assert np.abs(other.values - r.values).max() > 1e-4


def test_convergence_stop_and_record():
    # a game where nothing moves converges at the first check
    still = IsotropicGame(robot_speed=0.999999, human_speed=1.0)
    g = Grid((-2.0,), (2.0,), (41,))
    r = solve(g, still.dynamics(), still.terminal_value(g), SolverSettings(horizon=10.0, tol=1e-3, check_every=0.5))
    assert r.converged and r.time == pytest.approx(0.5, abs=r.dt) and len(r.history) == 1
    r = solve(g, GAME.dynamics(), GAME.terminal_value(g), SolverSettings(horizon=1.0, tol=1e-3, check_every=0.5))
    assert not r.converged and r.time == pytest.approx(1.0)
    assert set(r.record()) >= {"time", "steps", "dt", "converged", "history"}


def air3d_volume(shape, order):
    game, g = Air3D(), air3d_grid(shape)
    r = solve(g, game.dynamics(), game.terminal_value(g),
              SolverSettings(space_order=order, time_order=order, horizon=2.8, tol=None))
    return (r.values <= 0).sum() * np.prod(g.spacing), r, g


def test_air3d_matches_higher_resolution_and_published_shape():
    coarse, r, g = air3d_volume((31, 24, 30), 2)
    fine, _, _ = air3d_volume((46, 36, 45), 2)
    assert abs(coarse - fine) / fine < 0.03
    # published shape (Mitchell et al. 2005, fig. 3): symmetric in y -> -y, psi -> -psi; reaches further
    # ahead of the evader (x > 0) than behind; contains the capture circle
    v = r.values
    np.testing.assert_allclose(v, v[:, ::-1, :][:, :, (-np.arange(30)) % 30], atol=0.05)
    x = g.axis(0)
    unsafe = (v <= 0).any(axis=(1, 2))
    assert x[unsafe].max() > 12 and x[unsafe].min() > -6 + 1e-9 and abs(x[unsafe].min()) < x[unsafe].max()
    assert (v[np.hypot(*np.meshgrid(x, g.axis(1), indexing="ij")) <= 5] <= 0).all()


@pytest.mark.slow
def test_air3d_reference_volume_at_high_resolution():
    coarse, _, _ = air3d_volume((51, 40, 50), 2)
    fine, _, _ = air3d_volume((151, 120, 150), 2)
    assert abs(coarse - fine) / fine < 0.02


def test_solver_rejects_bad_input():
    g = Grid((-1.0, -1.0), (1.0, 1.0), (11, 11))
    dyn = GAME.dynamics()
    with pytest.raises(ValueError, match="shape"):
        solve(g, dyn, np.zeros((11, 10)))
    with pytest.raises(ValueError, match="finite"):
        solve(g, dyn, np.full((11, 11), np.nan))
    with pytest.raises(ValueError, match="boundary"):
        solve(g, dyn, GAME.terminal_value(g), boundary=("extrapolate",))
    with pytest.raises(ValueError, match="space_order"):
        SolverSettings(space_order=3)
    with pytest.raises(ValueError, match="dissipation"):
        SolverSettings(dissipation="none")
    with pytest.raises(ValueError, match="cfl"):
        SolverSettings(cfl=1.5)
