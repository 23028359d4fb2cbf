"""Finite-difference building blocks of the level-set solver (Osher & Fedkiw, ch. 3-5).

Boundary codes per axis: ``EXTRAPOLATE`` (linear extrapolation of the two nodes next to the face),
``NEUMANN`` (constant extrapolation: zero normal slope), ``PERIODIC``.  Every value the stencil needs,
ghost or not, is w1 V[k + o1] + w2 V[k + o2] with (o1, o2, w1, w2) tabulated per axis, node index and
stencil offset (``stencil_tables``, passed flattened), so the stencil near a face needs no special cases.

One-sided derivatives at node i along an axis (spacing h):
  first order:  D- = (V_i - V_{i-1}) / h,  D+ = (V_{i+1} - V_i) / h;
  ENO2:         D- = (V_i - V_{i-1}) / h + m(D2_{i-1}, D2_i) / (2h),
                D+ = (V_{i+1} - V_i) / h - m(D2_{i+1}, D2_i) / (2h),
  with D2_j = V_{j+1} - 2 V_j + V_{j-1} and m(far, near) the one of smaller magnitude, a tie going to
  the far side for both D- and D+ so the scheme is mirror symmetric.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EXTRAPOLATE, NEUMANN, PERIODIC = 0, 1, 2
BOUNDARIES = {"extrapolate": EXTRAPOLATE, "neumann": NEUMANN, "periodic": PERIODIC}
OFFSETS = (-2, -1, 0, 1, 2)


def stencil_tables(shape, strides, codes) -> tuple[np.ndarray, np.ndarray]:
    """(offsets int64 (ndim, n_max, 5, 2), weights float64 (ndim, n_max, 5, 2)): the stencil value at offset
    o of node i along axis d is sum_s weights[d, i, o, s] V[k + offsets[d, i, o, s]], k the node's flat index."""
    n_max = int(max(shape))
    off = np.zeros((len(shape), n_max, 5, 2), dtype=np.int64)
    w = np.zeros((len(shape), n_max, 5, 2))
    for d, (n, stride, code) in enumerate(zip(shape, strides, codes)):
        for i in range(n):
            for c, o in enumerate(OFFSETS):
                j = i + o
                if 0 <= j < n:
                    off[d, i, c, 0], w[d, i, c, 0] = o * stride, 1.0
                elif code == PERIODIC:
                    off[d, i, c, 0], w[d, i, c, 0] = (j % n - i) * stride, 1.0
                else:
                    edge, inner, m = (0, 1, -j) if j < 0 else (n - 1, n - 2, j - n + 1)
                    off[d, i, c, 0] = (edge - i) * stride
                    if code == NEUMANN:
                        w[d, i, c, 0] = 1.0
                    else:  # V_ghost = V_edge + m (V_edge - V_inner)
                        w[d, i, c, 0] = 1.0 + m
                        off[d, i, c, 1], w[d, i, c, 1] = (inner - i) * stride, -float(m)
    return off, w


@njit(cache=True, inline="always")
def eno_pick(far, near):
    """The second difference of smaller magnitude; ties go to ``far``."""
    return far if abs(far) <= abs(near) else near


@njit(cache=True)
def block_derivatives(v, k0, m, advance, idx, first, shape, strides, spacing, lo, off, w, order, xs, ps, jumps):
    """Coordinates, central gradient (D- + D+)/2 and half-jump (D+ - D-)/2 of V at the ``m`` consecutive
    nodes starting at flat index k0 (multi-index ``idx``, advanced in place like an odometer over axes
    >= ``first``; ``advance`` says whether to step before the first node).  ``off``/``w`` are the flattened
    ``stencil_tables`` (used within ``order`` nodes of a face; plain strides elsewhere); ``order`` 1 (first
    order) or 2 (ENO2)."""
    n = shape.shape[0]
    n_max = off.shape[0] // (10 * n)
    for b in range(m):
        k = k0 + b
        if advance or b > 0:
            d = n - 1
            idx[d] += 1
            while idx[d] == shape[d] and d > first:
                idx[d] = 0
                d -= 1
                idx[d] += 1
        for d in range(n):
            h = spacing[d]
            i = idx[d]
            xs[b, d] = lo[d] + i * h
            v0 = v[k]
            interior = order <= i < shape[d] - order
            if interior:
                st = strides[d]
                vm1 = v[k - st]
                vp1 = v[k + st]
            else:
                base = (d * n_max + i) * 10
                vm1 = w[base + 2] * v[k + off[base + 2]] + w[base + 3] * v[k + off[base + 3]]
                vp1 = w[base + 6] * v[k + off[base + 6]] + w[base + 7] * v[k + off[base + 7]]
            dm = (v0 - vm1) / h
            dp = (vp1 - v0) / h
            if order == 2:
                if interior:
                    vm2 = v[k - 2 * st]
                    vp2 = v[k + 2 * st]
                else:
                    vm2 = w[base] * v[k + off[base]] + w[base + 1] * v[k + off[base + 1]]
                    vp2 = w[base + 8] * v[k + off[base + 8]] + w[base + 9] * v[k + off[base + 9]]
                d2c = vm1 - 2.0 * v0 + vp1
                dm += eno_pick(vm2 - 2.0 * vm1 + v0, d2c) / (2.0 * h)
                dp -= eno_pick(v0 - 2.0 * vp1 + vp2, d2c) / (2.0 * h)
            ps[b, d] = 0.5 * (dm + dp)
            jumps[b, d] = 0.5 * (dp - dm)
