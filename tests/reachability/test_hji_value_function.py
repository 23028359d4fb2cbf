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
    vf = ValueFunction(GRID, field(GRID.states()), params=None, human_limits=None, out_of_grid="inf")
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


# spacing 0.5, 0.25 and 0.1 on the three axes: a kernel that used one axis' spacing for another misreads
UNEVEN = Grid((-2.0, 1.0, -0.3), (2.0, 3.0, 0.5), (9, 9, 9), names=("a", "b", "c"))


def field_gradient(x):
    """Exact gradient of ``field``: each component is multilinear in the other two coordinates."""
    a, b, c = x[..., 0], x[..., 1], x[..., 2]
    return np.stack([0.5 + 0.3 * c + 0.1 * b * c, -0.2 + 0.1 * a * c, 0.3 * a + 0.1 * a * b], -1)


def test_gradient_is_exact_per_axis_on_an_uneven_grid():
    """Central (one-sided on faces) differences are exact for a field linear along each axis, and the
    gradient components are multilinear, so the interpolated gradient equals the exact one everywhere."""
    assert len(set(np.round(UNEVEN.spacing, 9))) == 3
    vf = ValueFunction(UNEVEN, field(UNEVEN.states()), params=None, human_limits=None)
    pts = np.random.default_rng(1).uniform(UNEVEN.lo, UNEVEN.hi, (200, 3))
    q = vf.evaluate(pts)
    np.testing.assert_allclose(q.value, field(pts), atol=1e-5)
    np.testing.assert_allclose(q.gradient, field_gradient(pts), atol=1e-5)
    nodes = UNEVEN.states().reshape(-1, 3)  # including every face node
    np.testing.assert_allclose(vf.evaluate(nodes).gradient, field_gradient(nodes), atol=1e-5)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("face", ["lower", "upper"])
def test_every_face_on_and_just_past(axis, face):
    """On the face: in grid, exact value.  Just past it (1e-6 of a cell): out of grid; "inf" gives V = +inf and
    a zero gradient, "clamp" the value and gradient of the nearest face point."""
    vf = ValueFunction(UNEVEN, field(UNEVEN.states()), params=None, human_limits=None, out_of_grid="inf")
    clamp = vf.with_out_of_grid("clamp")
    centre = 0.5 * (np.array(UNEVEN.lo) + np.array(UNEVEN.hi)) + 0.013  # off the node lines
    on = centre.copy()
    on[axis] = UNEVEN.lo[axis] if face == "lower" else UNEVEN.hi[axis]
    past = on.copy()
    past[axis] += (-1 if face == "lower" else 1) * 1e-6 * UNEVEN.spacing[axis]
    farther = on.copy()
    farther[axis] += (-1 if face == "lower" else 1) * 2.0 * UNEVEN.spacing[axis]
    q = vf.evaluate(np.array([on, past, farther]))
    assert q.in_grid.tolist() == [True, False, False]
    assert q.value[0] == pytest.approx(field(on), abs=1e-5)
    assert np.isinf(q.value[1:]).all() and (q.gradient[1:] == 0).all()
    c = clamp.evaluate(np.array([on, past, farther]))
    assert c.in_grid.tolist() == [True, False, False]
    np.testing.assert_allclose(c.value, field(on), atol=1e-5)
    np.testing.assert_allclose(c.gradient, np.broadcast_to(field_gradient(on), (3, 3)), atol=1e-5)
