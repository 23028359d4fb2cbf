"""The vehicle game's saddle point against brute force over the input sets (independent of the solver)."""

import numpy as np
import pytest

from weaving_cosim.reachability import (hamiltonian, optimal_robot_input, relative_dynamics, solve_game,
                                        worst_case_human_input)
from weaving_cosim.vehicles import X1, X1_HUMAN
from weaving_cosim.vehicles.unicycle import Unicycle

LO = np.array([-15, -5, -np.pi / 2, 1, -2, 1, -1])
HI = np.array([15, 5, np.pi / 2, 12, 2, 12, 1])


def random_pairs(n, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 7)), LO + (HI - LO) * rng.random((n, 7))


def robot_objective(grad, x, u, steer_terms=False):
    f = relative_dynamics(x, u, [0.0, 0.0], steer_terms=steer_terms)
    return f[..., [3, 4, 6]] @ grad[[3, 4, 6]]


def test_human_input_is_feasible_and_minimal():
    grad, x = random_pairs(30, 1)
    u = worst_case_human_input(grad, x)
    uni = Unicycle(X1_HUMAN)
    assert uni.is_feasible(u, x[:, 5], tol=1e-7).all()
    for k in range(len(x)):
        v = x[k, 5]
        om, a = np.meshgrid(np.linspace(-X1_HUMAN.kappa_max * v, X1_HUMAN.kappa_max * v, 401),
                            np.linspace(-X1_HUMAN.a_max, X1_HUMAN.a_drive_max, 401))
        cand = np.stack([om.ravel(), a.ravel()], -1)
        cand = cand[uni.is_feasible(cand, v)]
        brute = (cand @ grad[k, [2, 5]]).min()
        found = u[k] @ grad[k, [2, 5]]
        assert found <= brute + 1e-9


def test_human_tie_keeps_straight():
    # no heading sensitivity: the human does not turn (mirror symmetry of the game)
    u = worst_case_human_input([0, 0, 0, 0, 0, -1.0, 0], [0, 0, 0, 8, 0, 8, 0])
    assert u[0] == 0.0 and u[1] == pytest.approx(X1_HUMAN.a_drive_max)
    u = worst_case_human_input([0, 0, 0, 0, 0, 1.0, 0], [0, 0, 0, 8, 0, 8, 0])
    assert u[0] == 0.0 and u[1] == pytest.approx(-X1_HUMAN.a_max)


def test_robot_maximisation_is_certified_against_brute_force():
    grad, x = random_pairs(25, 2)
    sol = solve_game(grad, x)
    deltas = np.linspace(-X1.delta_max, X1.delta_max, 31)
    for k in range(len(x)):
        fx = np.linspace(X1.fx_min, min(X1.fx_max, X1.p_max / x[k, 3]), 1001)
        d, f = np.meshgrid(deltas, fx)
        brute = robot_objective(grad[k], x[k], np.stack([d.ravel(), f.ravel()], -1)).max()
        found = robot_objective(grad[k], x[k], sol.robot[k])
        assert found >= brute - sol.gap[k] - 1e-9  # certificate: true max - found <= gap
        assert sol.gap[k] <= 2e-3 * np.abs(grad[k, [3, 4, 6]]).sum()
    assert (np.abs(sol.robot[:, 0]) <= X1.delta_max + 1e-12).all()
    assert (sol.robot[:, 1] >= X1.fx_min - 1e-9).all()
    assert (sol.robot[:, 1] <= np.minimum(X1.fx_max, X1.p_max / x[:, 3]) + 1e-9).all()


def test_robot_with_steer_terms_matches_brute_force():
    grad, x = random_pairs(10, 3)
    u = optimal_robot_input(grad, x, steer_terms=True)
    for k in range(len(x)):
        d, f = np.meshgrid(np.linspace(-X1.delta_max, X1.delta_max, 121),
                           np.linspace(X1.fx_min, min(X1.fx_max, X1.p_max / x[k, 3]), 401))
        brute = robot_objective(grad[k], x[k], np.stack([d.ravel(), f.ravel()], -1), True).max()
        assert robot_objective(grad[k], x[k], u[k], True) >= brute - 1e-3 * np.abs(grad[k]).sum()


def test_hamiltonian_is_grad_dot_f_at_the_saddle_point_and_separates():
    grad, x = random_pairs(30, 4)
    sol = solve_game(grad, x)
    f = relative_dynamics(x, sol.robot, sol.human, steer_terms=False)
    np.testing.assert_allclose(hamiltonian(grad, x), (grad * f).sum(-1), rtol=1e-12, atol=1e-9)
    # any other human input can only raise grad . f, any other robot input only lower it
    rng = np.random.default_rng(5)
    other_h = Unicycle(X1_HUMAN).clip_control(rng.normal(size=(30, 2)) * [0.5, 4], x[:, 5])
    other_r = np.stack([rng.uniform(-X1.delta_max, X1.delta_max, 30), rng.uniform(X1.fx_min, 2000, 30)], -1)
    assert ((grad * relative_dynamics(x, sol.robot, other_h, steer_terms=False)).sum(-1)
            >= sol.hamiltonian - 1e-9).all()
    assert ((grad * relative_dynamics(x, other_r, sol.human, steer_terms=False)).sum(-1)
            <= sol.hamiltonian + sol.gap + 1e-9).all()


def test_mirror_symmetry():
    grad, x = random_pairs(20, 6)
    flip = np.array([1, -1, -1, 1, -1, 1, -1])
    a, b = solve_game(grad, x), solve_game(grad * flip, x * flip)
    np.testing.assert_allclose(a.hamiltonian, b.hamiltonian, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(a.robot[:, 0], -b.robot[:, 0])
    np.testing.assert_allclose(a.human[:, 0], -b.human[:, 0], atol=1e-12)


def test_broadcasting_and_validation():
    grad, x = random_pairs(4, 7)
    assert optimal_robot_input(grad[0], x).shape == (4, 2)
    assert worst_case_human_input(grad, x[0]).shape == (4, 2)
    assert hamiltonian(grad[0], x[0]).shape == ()
    assert hamiltonian(grad.reshape(2, 2, 7), x.reshape(2, 2, 7)).shape == (2, 2)
    with pytest.raises(ValueError, match=r"\(\.\.\., 7\)"):
        hamiltonian(grad[:, :6], x)
    with pytest.raises(ValueError, match="finite"):
        hamiltonian(np.full(7, np.nan), x[0])
    with pytest.raises(ValueError, match="Ux must be > 0"):
        optimal_robot_input(grad[0], [0, 0, 0, 0.0, 0, 5, 0])
    with pytest.raises(ValueError, match="broadcast"):
        hamiltonian(grad[:3], x)
    with pytest.raises(ValueError, match="HumanLimits"):
        worst_case_human_input(grad, x, limits=X1)


# ------------------------------------------------------------------------- the solver's grid Hamiltonian
@pytest.fixture(scope="module")
def table_game():
    """The vehicle game's grid Hamiltonian on a small grid (27 table cells) and random nodes of it."""
    from weaving_cosim.reachability import VehicleGame, vehicle_grid

    game, grid = VehicleGame(), vehicle_grid((5, 5, 5, 3, 3, 3, 3))
    table = game.table(grid)
    dyn = game.dynamics(grid, table)
    rng = np.random.default_rng(11)
    idx = np.stack([rng.integers(0, n, 300) for n in grid.shape], -1)
    x = np.stack([grid.axis(d)[idx[:, d]] for d in range(7)], -1)
    cell = (idx[:, 3] * grid.shape[4] + idx[:, 4]) * grid.shape[6] + idx[:, 6]
    return dyn, table, x, cell


def test_grid_hamiltonian_brackets_the_game_hamiltonian(table_game):
    """At grid nodes H_table <= H <= H_table + gap |q| (``vehicle_game`` module doc): the table's
    accelerations are achievable (so H_table is never optimistic) and its error per unit |q|, q = (p3, p4, p6),
    is at most the cell's ``RobotTable.gap``.  H is the point-wise game (branch and bound, certified to
    ``GameSolution.gap``), independent of the table."""
    dyn, table, x, cell = table_game
    p = np.random.default_rng(12).normal(size=x.shape) * [1, 1, 3, 1, 1, 1, 3]
    h_table = np.empty(len(x))
    dyn.hamiltonian(x, p, dyn.aux, h_table)
    sol = solve_game(p, x)
    q = np.linalg.norm(p[:, [3, 4, 6]], axis=-1)
    assert (h_table <= sol.hamiltonian + sol.gap + 1e-9).all()
    assert (sol.hamiltonian <= h_table + table.gap[cell] * q + 1e-9).all()
    assert (sol.hamiltonian - h_table).max() > 1e-6  # the bracket is not trivially tight: the table errs


def test_partial_bounds_cover_the_hamiltonians_slopes(table_game):
    """alpha_i >= |dH/dp_i| (the solver's partial bounds): central differences of the point-wise H along
    each p_i, at gradients dominated by +-e_i (where the slope is the largest |f_i| the inputs reach), stay
    within alpha_i (plus the certified gaps over the step) and reach at least 90 % of it for some sign."""
    dyn, table, x, cell = table_game
    x = x[:40]
    alpha = np.empty(x.shape)
    dyn.partials(x, dyn.aux, alpha)
    rng = np.random.default_rng(13)
    step = 0.05
    for i in range(7):
        best = np.zeros(len(x))
        for sign in (1.0, -1.0):
            p = 0.01 * rng.normal(size=x.shape)
            p[:, i] = sign
            e = np.zeros(7)
            e[i] = step
            hi, lo = solve_game(p + e, x), solve_game(p - e, x)
            slope = np.abs(hi.hamiltonian - lo.hamiltonian) / (2 * step)
            assert (slope <= alpha[:, i] + (hi.gap + lo.gap) / (2 * step) + 1e-9).all(), f"axis {i}"
            best = np.maximum(best, slope)
        assert (best >= 0.9 * alpha[:, i]).all(), f"axis {i}: bound loose by {np.min(best / alpha[:, i]):.2f}"
