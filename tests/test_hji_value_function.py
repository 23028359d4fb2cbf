"""ValueFunction: multilinear interpolation, grid gradient, out-of-grid policies, validation."""

import numpy as np
import pytest

from weaving_cosim.reachability import Grid, ValueFunction
from weaving_cosim.reachability.cache_file import write_value_file

GRID = Grid((-2.0, 0.0, -1.0), (2.0, 3.0, 1.0), (9, 7, 5), names=("a", "b", "c"))


def field(x):
    """Multilinear in (a, b, c): reproduced exactly by multilinear interpolation."""
    return 0.5 * x[..., 0] - 0.2 * x[..., 1] + 0.3 * x[..., 0] * x[..., 2] + 0.1 * x[..., 0] * x[..., 1] * x[..., 2]


def test_multilinear_values_are_exact_and_gradient_consistent():
    vf = ValueFunction(GRID, field(GRID.states()), params=None, human_limits=None)
    pts = np.random.default_rng(0).uniform([-1.9, 0.1, -0.9], [1.9, 2.9, 0.9], (50, 3))
    q = vf.evaluate(pts)
    np.testing.assert_allclose(q.value, field(pts), atol=1e-5)
    assert q.gradient.shape == (50, 3) and q.in_grid.all()
    # gradient from the grid agrees with the slope of V (central differences of the interpolant)
    h = 1e-4
    for d in range(3):
        e = np.eye(3)[d] * h
        fd = (vf.evaluate(pts + e).value - vf.evaluate(pts - e).value) / (2 * h)
        np.testing.assert_allclose(q.gradient[:, d], fd, atol=0.05)
    # exact at nodes for a field linear along each axis separately
    node = GRID.states()[4, 3, 2]
    np.testing.assert_allclose(vf.evaluate(node).gradient, [0.5 + 0.3 * node[2] + 0.1 * node[1] * node[2],
                                                          -0.2 + 0.1 * node[0] * node[2],
                                                          0.3 * node[0] + 0.1 * node[0] * node[1]], atol=1e-5)


def test_out_of_grid_policies_and_periodic_axes():
    vf = ValueFunction(GRID, field(GRID.states()), params=None, human_limits=None)
    outside = np.array([[3.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    q = vf.evaluate(outside)
    assert q.value[0] == np.inf and (q.gradient[0] == 0).all() and q.in_grid.tolist() == [False, True]
    c = vf.with_out_of_grid("clamp").evaluate(outside)
    assert c.value[0] == pytest.approx(field(np.array([2.0, 1.0, 0.0]))) and not c.in_grid[0]
    ring = Grid((0.0,), (2 * np.pi,), (16,), (True,))
    wave = ValueFunction(ring, np.sin(ring.axis(0)), params=None, human_limits=None)
    np.testing.assert_allclose(wave.evaluate(np.array([[0.3], [0.3 + 2 * np.pi], [-2 * np.pi + 0.3]])).value,
                               wave.evaluate(np.array([0.3])).value, atol=1e-6)
    assert wave.evaluate(np.array([100.0])).in_grid


def test_validation():
    with pytest.raises(ValueError, match="shape"):
        ValueFunction(GRID, np.zeros((9, 7)), params=None, human_limits=None)
    with pytest.raises(ValueError, match="finite"):
        ValueFunction(GRID, np.full(GRID.shape, np.nan), params=None, human_limits=None)
    with pytest.raises(ValueError, match="out_of_grid"):
        ValueFunction(GRID, np.zeros(GRID.shape), out_of_grid="zero")
    vf = ValueFunction(GRID, np.zeros(GRID.shape), params=None, human_limits=None)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        vf.evaluate(np.zeros(7))
    with pytest.raises(ValueError, match="finite"):
        vf.evaluate(np.array([np.nan, 0, 0]))


def test_file_roundtrip(tmp_path):
    values = field(GRID.states()).astype(np.float32)
    path = write_value_file(tmp_path / "v.npz", values, {"grid": GRID.to_dict(), "dynamics": {"name": "test"}})
    vf = ValueFunction.load(path)
    assert vf.grid == GRID and vf.params is None and vf.source == path
    np.testing.assert_array_equal(vf.values, values)
    with pytest.raises(ValueError, match="grid"):
        ValueFunction.load(path, grid=Grid((-2.0, 0.0, -1.0), (2.0, 3.0, 1.0), (9, 7, 6)))
    with pytest.raises(ValueError, match="NaN"):
        write_value_file(tmp_path / "w.npz", np.full((2, 2), np.nan, np.float32), {"grid": {"shape": [2, 2]}})
    assert not (tmp_path / "w.npz").exists()
