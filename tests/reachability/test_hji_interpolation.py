"""ValueFunction's ``"conservative"`` interpolation (``reachability.interpolation``) against functions with a
known interpolation error, the V <= V0 bound on the solver-built coarse value function, and the ``"residual"``
interpolation's V <= V0 at every state."""

import subprocess
import sys

import numpy as np
import pytest

from weaving_cosim.reachability import Grid, ValueFunction, terminal_value
from weaving_cosim.reachability.interp_error import compare, refinement, report

GRID = Grid((-2.0, 0.0, -1.0), (2.0, 3.0, 1.0), (9, 7, 5), names=("a", "b", "c"))
CONVEX = (lambda a: np.maximum(0.3 * a, 1.1 * a - 0.37), lambda b: (b - 1.3) ** 2, lambda c: np.abs(c - 0.21))
"""Convex in each axis, kinks inside cells (a = 0.4625, c = 0.21) and a smooth bowl (b)."""


def separable(funcs, x):
    return sum(f(x[..., i]) for i, f in enumerate(funcs))


def pair(funcs, grid=GRID):
    vf = ValueFunction(grid, separable(funcs, grid.states()), params=None, human_limits=None)
    return vf, vf.with_interpolation("conservative")


def box_states(vf, n=20_000, seed=0):
    """``n`` uniform states in the vehicle grid's box and their exact box distance V0."""
    lo, hi = np.array(vf.grid.lo), np.array(vf.grid.hi)
    x = lo + (hi - lo) * np.random.default_rng(seed).random((n, 7))
    return x, terminal_value(x)


def points(n=4000, seed=0):
    return np.random.default_rng(seed).uniform(GRID.lo, GRID.hi, (n, 3))


def test_a_convex_kink_inside_a_cell_is_recovered_exactly():
    """1-D, f = max(0, x - 0.5): the secant lines from both neighbours meet at the kink, so the conservative
    value is f on the kink's cell (the chord overstates it by up to 0.25); linear cells are unchanged."""
    grid = Grid((-2.0,), (2.0,), (5,))
    f = lambda x: np.maximum(0.0, x - 0.5)  # noqa: E731
    vf = ValueFunction(grid, f(grid.axis(0)), params=None, human_limits=None)
    x = np.linspace(-2.0, 1.0, 61)[:, None]
    assert (vf.value(x) - f(x[:, 0])).max() == pytest.approx(0.25)
    np.testing.assert_allclose(vf.with_interpolation("conservative").value(x), f(x[:, 0]), atol=1e-6)


def test_never_above_a_separable_convex_function():
    """For f = sum_d g_d(x_d), g_d convex, the multilinear interpolant is the sum of the 1-D chords and the
    estimate the sum of their e_d (the constant offsets of the other axes cancel), so the conservative
    value is sum_d max(l_L, l_R) <= f everywhere, faces (one line) included.  The price on smooth convexity:
    mid-cell the lines lie 3 h^2 f''/8 below f (the chord h^2 f''/8 above): 0.19 m for the bowl (h = 0.5)."""
    plain, cons = pair(CONVEX)
    x = points()
    exact = separable(CONVEX, x)
    assert (plain.value(x) - exact).max() > 0.1
    assert (cons.value(x) - exact).max() <= 1e-5
    assert np.median(exact - cons.value(x)) < 0.2  # and not far below it


def test_concave_nodes_and_gradient_are_left_as_they_are():
    """Concave along every axis: the chord is already below f and the estimate is 0.  At the nodes the
    estimate vanishes for any data (V - e continuous).  The gradient is the multilinear one in both modes."""
    plain, cons = pair(tuple(lambda v, f=f: -f(v) for f in CONVEX))
    x = points()
    np.testing.assert_allclose(cons.value(x), plain.value(x), atol=1e-5)  # float32 node values
    rough = ValueFunction(GRID, np.random.default_rng(1).normal(size=GRID.shape), params=None, human_limits=None)
    nodes = GRID.states().reshape(-1, 3)
    np.testing.assert_allclose(rough.with_interpolation("conservative").value(nodes), rough.values.reshape(-1),
                               atol=1e-6)
    q, qc = rough.evaluate(x), rough.with_interpolation("conservative").evaluate(x)
    np.testing.assert_array_equal(q.gradient, qc.gradient)
    assert (qc.value <= q.value + 1e-12).all() and (qc.value < q.value - 1e-3).any()


def test_interpolation_mode_is_validated_and_loaded(coarse):
    path, vf = coarse
    with pytest.raises(ValueError, match="interpolation must be one of"):
        ValueFunction(GRID, np.zeros(GRID.shape), interpolation="cubic")
    with pytest.raises(ValueError, match="interpolation must be one of"):
        vf.with_interpolation("cubic")
    loaded = ValueFunction.load(path, interpolation="conservative")
    assert loaded.interpolation == "conservative" and vf.interpolation == "multilinear"
    assert vf.with_interpolation("conservative").values is vf.values


def test_vehicle_value_function_is_bounded_by_the_terminal_value(coarse):
    """The tube has V <= V0 at every state, so the conservative value is at most the exact box distance
    (the multilinear one is not: it overstates V0 near its kinks), and at most the multilinear value;
    off the grid the policies act as before (beyond x/y: V at the box plus the distance beyond it)."""
    _, vf = coarse
    cons = vf.with_interpolation("conservative")
    x, v0 = box_states(vf, seed=2)
    plain, q = vf.value(x), cons.evaluate(x)
    assert (plain - v0).max() > 0.2
    assert (q.value <= v0 + 1e-6).all() and (q.value <= plain + 1e-9).all()
    far = np.array([[20.0, 0.0, 0.0, 8.0, 0.0, 8.0, 0.0], [0.0, 3.0, 0.0, 8.0, 0.0, 0.5, 0.0]])
    out = cons.evaluate(far)
    beside = cons.with_out_of_grid("clamp").value(far[:1] - [5.0, 0, 0, 0, 0, 0, 0])[0]  # at the x face
    assert out.value[0] == pytest.approx(beside + 5.0)
    assert np.isfinite(out.value[1]) and out.value[1] <= vf.value(far)[1]
    assert cons.with_out_of_grid("inf").value(far)[1] == np.inf


def test_refined_pair_comparison_on_an_analytic_function():
    """``interp_error.compare`` on a pair sampled from the separable convex function: the fine nodes are
    exact, so the errors are the interpolants' own (multilinear > 0.1 somewhere, conservative <= 0), the
    shared nodes agree, and the regions split the points."""
    fine_grid = Grid(GRID.lo, GRID.hi, (17, 7, 9), names=GRID.names)
    assert refinement(GRID, fine_grid).tolist() == [2, 1, 2]
    with pytest.raises(ValueError, match="does not refine"):
        refinement(GRID, Grid(GRID.lo, GRID.hi, (12, 7, 9)))
    coarse, _ = pair(CONVEX)
    fine, _ = pair(CONVEX, fine_grid)
    c = compare(coarse, fine)
    assert c.states.shape == (17 * 7 * 9 - 9 * 7 * 5, 3)
    np.testing.assert_allclose(c.fine, separable(CONVEX, c.states), atol=1e-5)
    r = report(c)
    for part in ("total", "interpolation"):  # the same here: the coarse nodes are exact
        assert r[part]["multilinear"]["all"]["max"] > 0.1 and r[part]["conservative"]["all"]["max"] <= 1e-5
    assert abs(r["shared"]["all"]["max"]) <= 1e-6
    per = r["total"]["multilinear"]
    assert sum(per[k]["n"] for k in ("boundary", "faces", "interior")) == c.states.shape[0]


def test_residual_interpolation_never_reads_above_the_box_distance(coarse):
    """The terminal residual V0 + I[V - V0] (``interpolation.terminal_residual_kernel``): the tube keeps
    V - V0 <= 0 at the nodes, so the residual value is at most the exact box distance at every state, where
    the multilinear one overstates it by more than 0.2 m; at the nodes the three agree, and where the tube is
    active over a cell (V = V0 at its corners) the residual value and gradient are V0's exact ones."""
    _, vf = coarse
    res = vf.with_interpolation("residual")
    x, v0 = box_states(vf, seed=3)
    q, qm = res.evaluate(x), vf.evaluate(x)
    assert (qm.value - v0).max() > 0.2
    assert (q.value <= v0 + 1e-9).all()
    nodes = vf.grid.states().reshape(-1, 7)[::97]
    np.testing.assert_allclose(res.value(nodes), vf.value(nodes), atol=1e-5)
    np.testing.assert_array_equal(q.gradient[:, 3:], qm.gradient[:, 3:])  # the inputs' axes: multilinear
    # a tube-active value function (V = V0 at every node): the residual reads V0 and its gradient exactly
    tube = ValueFunction(vf.grid, terminal_value(vf.grid.states()), vf.params, vf.human_limits,
                         interpolation="residual")
    inner = x[(np.abs(x[:, 0]) < 12) & (np.abs(x[:, 1]) < 4) & (np.abs(x[:, 2]) < 1.2)][:2000]
    qt = tube.evaluate(inner)
    np.testing.assert_allclose(qt.value, terminal_value(inner), atol=2e-6)
    h = 1e-6
    for d in range(3):
        step = np.zeros(7)
        step[d] = h
        slope = (terminal_value(inner + step) - terminal_value(inner - step)) / (2 * h)
        assert np.median(np.abs(qt.gradient[:, d] - slope)) < 1e-4
    np.testing.assert_allclose(qt.gradient[:, 3:], 0.0, atol=1e-6)


def test_residual_interpolation_needs_a_vehicle_game_solved_as_a_tube(coarse):
    vf = ValueFunction(GRID, np.zeros(GRID.shape), params=None, human_limits=None, interpolation="residual")
    with pytest.raises(ValueError, match="'residual' interpolation needs a vehicle game"):
        vf.value(points(3))
    _, solved = coarse
    no_tube = ValueFunction(solved.grid, solved.values, solved.params, solved.human_limits, interpolation="residual",
                            metadata={**solved.metadata, "solver": {**solved.metadata["solver"], "tube": False}})
    with pytest.raises(ValueError, match="solver.tube false"):
        no_tube.value(np.zeros((1, 7)) + [1.0, 3.2, 0.05, 8.0, 0.1, 7.5, 0.02])


def test_residual_interpolation_starts_no_thread_pool(coarse):
    """The batch's fork server queries V before it forks its cases (``batch.forkserver``): the residual mode's
    node table is built serially, so the query leaves numba's (OpenMP) thread pool unstarted and the forks safe."""
    path, _ = coarse
    code = ("import numpy as np, numba.np.ufunc.parallel as p\n"
            "from weaving_cosim.reachability import ValueFunction\n"
            f"vf = ValueFunction.load({str(path)!r}, interpolation='residual')\n"
            "vf.evaluate(np.array([1.0, 3.2, 0.05, 8.0, 0.1, 7.5, 0.02]))\n"
            "print(p._is_initialized)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
