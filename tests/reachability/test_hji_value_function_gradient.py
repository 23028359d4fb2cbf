"""ValueFunction's gradient, computed at the cell corners on the fly, against an independent reference:
numpy.gradient's nodal central differences (one-sided on the faces, wrapped on periodic axes), stored as a
table and interpolated multilinearly -- the table the class held before; the results must be bit-identical."""

import itertools

import numpy as np

from weaving_cosim.reachability.grid import Grid
from weaving_cosim.reachability.value_function import ValueFunction


def reference(values: np.ndarray, grid: Grid, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, grad V) at the in-grid rows of ``x`` from a nodal table, interpolated in the corner order."""
    h = grid.spacing
    slopes = np.empty(values.shape + (grid.ndim,), dtype=np.float32)
    for i in range(grid.ndim):
        if grid.periodic[i]:
            slopes[..., i] = (np.roll(values, -1, axis=i) - np.roll(values, 1, axis=i)) / (2.0 * h[i])
        else:
            slopes[..., i] = np.gradient(values, h[i], axis=i, edge_order=1)
    v_out, g_out = np.zeros(len(x)), np.zeros((len(x), grid.ndim))
    for q, point in enumerate(x):
        s = (point - np.asarray(grid.lo)) / h
        k, f = np.empty(grid.ndim, dtype=int), np.empty(grid.ndim)
        for d in range(grid.ndim):
            if grid.periodic[d]:
                s[d] -= grid.shape[d] * np.floor(s[d] / grid.shape[d])
                k[d] = min(int(np.floor(s[d])), grid.shape[d] - 1)
            else:
                k[d] = min(int(np.floor(s[d])), grid.shape[d] - 2)
            f[d] = s[d] - k[d]
        for corner in range(1 << grid.ndim):
            bits = [(corner >> d) & 1 for d in range(grid.ndim)]
            w = 1.0
            for d in range(grid.ndim):
                w *= f[d] if bits[d] else 1.0 - f[d]
            if w != 0.0:
                idx = tuple((k[d] + bits[d]) % grid.shape[d] for d in range(grid.ndim))
                v_out[q] += w * values[idx]
                for d in range(grid.ndim):
                    g_out[q, d] += w * slopes[idx + (d,)]
    return v_out, g_out


def test_gradient_on_the_fly_is_bit_identical_to_the_nodal_table():
    grid = Grid((-1.0, 0.0, -np.pi), (2.0, 0.5, np.pi), (6, 4, 8), (False, False, True))
    rng = np.random.default_rng(3)
    values = rng.normal(size=grid.shape).astype(np.float32)
    vf = ValueFunction(grid, values, params=None, human_limits=None)
    nodes = np.array(list(itertools.product(*(grid.axis(d) for d in range(3)))))  # every node, faces included
    inside = rng.uniform([-1.0, 0.0, -5.0], [2.0, 0.5, 5.0], size=(300, 3))  # psi wraps beyond +-pi
    x = np.concatenate([nodes, inside])
    q = vf.evaluate(x)
    v_ref, g_ref = reference(values, grid, x)
    assert q.in_grid.all()
    assert np.array_equal(q.value, v_ref) and np.array_equal(q.gradient, g_ref)
