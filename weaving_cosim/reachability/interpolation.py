"""Interpolation kernels of ``ValueFunction``: multilinear V and grad V, the conservative correction, and the
terminal residual.

``interp_kernel``: V and grad V by multilinear interpolation (the gradient from nodal slopes computed at
the cell's corners on the fly, ``_slope``).  Between nodes the multilinear interpolant overstates a function
where it is convex along the cell (it is the chord): the box distance V0 and the value V built from it have
convex kinks (corner-to-corner poses, the switch of the separating axis), and the chord across a kink
reads V too high (measured in BENCHMARKS.md, "HJI interpolation error").

``overstatement_kernel`` estimates that overstatement from the neighbouring nodes, axis by axis.  Along
axis d, with nodes i-1, i, i+1, i+2, node values v_-1 .. v_2 and the fraction t in [0, 1] of the cell
[i, i+1], a function convex over the four nodes lies above both secant lines extended into the cell,

    l_L(t) = v_0 + t (v_0 - v_-1),     l_R(t) = v_1 - (1 - t) (v_2 - v_1),

(a convex function's slope on the cell is at least the left secant's and at most the right secant's), so

    e_d = max(0, chord(t) - max(l_L, l_R)),     chord(t) = v_0 + t (v_1 - v_0),

bounds the chord's overstatement there, and is 0 where the nodes are concave (the chord then lies below).
A missing neighbour (a non-periodic face) drops its line; with neither, e_d = 0.  The estimate of the cell
is sum_d of e_d on the cell's edges along d, weighted multilinearly over the other axes; it is 0 at the
nodes, so ``V - e`` is continuous.  It is an estimate, not a bound: a kink crossing the cell diagonally
(between edges, e.g. where the separating axis of the boxes switches) shows on no edge; the vehicle value
functions bound that part by V <= V0 (``ValueFunction``'s ``"conservative"`` interpolation).

``terminal_residual_kernel`` (the ``"residual"`` mode of the vehicle games) interpolates W = V - V0 instead of V
and adds the exact box distance V0 back:

    V_res(x) = V0(x) + I[V - V0](x) = I[V](x) - (I[V0](x) - V0(x)),

I the multilinear interpolant over the grid (V0 depends on x_rel, y_rel, psi_rel only, so I[V0] is the
trilinear interpolant of the nodal V0 over the cell's position axes).  The tube keeps W <= 0 at every node,
and the weights are >= 0, so I[W] <= 0 and V_res <= V0 at every state: no state whose boxes touch reads
V_res > 0, which the chord of V across a kink of V0 (up to 0.64 m on the paper's spacing) does.  Where the
tube is active over the cell (W = 0 at its corners) V_res = V0 exactly.  The gradient is likewise
grad I[V] - grad I[V0] + grad V0, the interpolated gradients from the nodal slopes (``_slope``) of V and of
V0 and the exact one of V0 (central differences of ``box_signed_distance_scalar``): along the speed, yaw-rate
and steering axes, through which the inputs act, it is the multilinear gradient.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import box_signed_distance_scalar

INTERPOLATIONS = ("multilinear", "conservative", "residual")
"""``ValueFunction.interpolation`` modes (the first is the default)."""


@njit(cache=True, inline="always")
def _slope(values, off, j, size, stride, h, periodic):
    """dV/dx along one axis at the node of flat index ``off`` (index ``j`` of ``size`` on that axis): central
    difference, one-sided on a non-periodic face (``numpy.gradient(edge_order=1)``'s float32 result)."""
    if periodic:
        up = off + stride if j + 1 < size else off - j * stride
        down = off - stride if j > 0 else off + (size - 1) * stride
        return np.float32(np.float32(values[up] - values[down]) / (2.0 * h))
    if j == 0:
        return np.float32(np.float32(values[off + stride] - values[off]) / h)
    if j == size - 1:
        return np.float32(np.float32(values[off] - values[off - stride]) / h)
    return np.float32(np.float32(values[off + stride] - values[off - stride]) / (2.0 * h))


@njit(cache=True, inline="always")
def _locate(xq, shape, lo, spacing, periodic, i0, frac):
    """Cell index ``i0`` and fraction ``frac`` of the point ``xq`` (clamped into the box on non-periodic
    axes, wrapped on periodic ones); returns whether the point lay inside the box."""
    ok = True
    for d in range(shape.shape[0]):
        s = (xq[d] - lo[d]) / spacing[d]
        if periodic[d]:
            s = s - shape[d] * math.floor(s / shape[d])
            k = min(int(math.floor(s)), shape[d] - 1)
        else:
            if s < -1e-9 or s > shape[d] - 1 + 1e-9:
                ok = False
            s = min(max(s, 0.0), shape[d] - 1.0)
            k = min(int(math.floor(s)), shape[d] - 2)
        i0[d] = k
        frac[d] = s - k
    return ok


@njit(cache=True, inline="always")
def _corner(corner, i0, frac, shape, strides, jc):
    """(multilinear weight, flat offset) of the cell's corner number ``corner`` (bit d set: the upper node
    along axis d); its node indices into ``jc``."""
    w = 1.0
    off = 0
    for d in range(shape.shape[0]):
        j = i0[d] + ((corner >> d) & 1)
        if j == shape[d]:  # periodic wrap
            j = 0
        jc[d] = j
        w *= frac[d] if (corner >> d) & 1 else 1.0 - frac[d]
        off += j * strides[d]
    return w, off


@njit(cache=True)
def interp_kernel(values, shape, lo, spacing, periodic, strides, x, clamp, out, inside):
    """V and grad V at each row of ``x``: the multilinear interpolant of V and of the nodal slopes
    (``_slope``, computed at the cell's 2^n corners on the fly, so no gradient table is stored)."""
    n = shape.shape[0]
    i0 = np.empty(n, dtype=np.int64)
    jc = np.empty(n, dtype=np.int64)
    frac = np.empty(n)
    for q in range(x.shape[0]):
        ok = _locate(x[q], shape, lo, spacing, periodic, i0, frac)
        inside[q] = ok
        if not ok and not clamp:
            out[q, 0] = math.inf
            for c in range(1, n + 1):
                out[q, c] = 0.0
            continue
        for c in range(n + 1):
            out[q, c] = 0.0
        for corner in range(1 << n):
            w, off = _corner(corner, i0, frac, shape, strides, jc)
            if w != 0.0:
                out[q, 0] += w * values[off]
                for d in range(n):
                    out[q, d + 1] += w * _slope(values, off, jc[d], shape[d], strides[d], spacing[d], periodic[d])


@njit(cache=True, inline="always")
def _edge_excess(values, off, j, size, stride, periodic, t):
    """e_d of the module doc on the edge from the node at flat index ``off`` (index ``j`` on axis d) to the
    next node along d, at fraction ``t``."""
    up = off + stride if j + 1 < size else off - j * stride  # j + 1 < size unless periodic (wrap)
    v0, v1 = values[off], values[up]
    chord = v0 + t * (v1 - v0)
    low = -math.inf
    if j > 0 or periodic:
        low = v0 + t * (v0 - values[off - stride if j > 0 else off + (size - 1) * stride])
    if j + 2 < size or periodic:
        j1 = j + 1 if j + 1 < size else 0
        v2 = values[up + stride if j1 + 1 < size else up - j1 * stride]
        low = max(low, v1 - (1.0 - t) * (v2 - v1))
    return max(0.0, chord - low)


@njit(cache=True)
def overstatement_kernel(values, shape, lo, spacing, periodic, strides, x, out):
    """The chord's estimated overstatement (module doc) at each row of ``x`` (clamped into the box)."""
    n = shape.shape[0]
    i0 = np.empty(n, dtype=np.int64)
    jc = np.empty(n, dtype=np.int64)
    frac = np.empty(n)
    for q in range(x.shape[0]):
        _locate(x[q], shape, lo, spacing, periodic, i0, frac)
        total = 0.0
        for corner in range(1 << n):
            w, off = _corner(corner, i0, frac, shape, strides, jc)
            for d in range(n):
                if (corner >> d) & 1 or frac[d] == 0.0 or frac[d] == 1.0:
                    continue  # each edge along d once, from its lower corner; e_d = 0 at a node
                w_other = w / (1.0 - frac[d])
                if w_other != 0.0:
                    total += w_other * _edge_excess(values, off, i0[d], shape[d], strides[d], periodic[d], frac[d])
        out[q] = total


@njit(cache=True)
def terminal_cap_kernel(value, x, length_a, width_a, length_b, width_b):
    """value[q] = min(value[q], V0(x[q])) for finite values, V0 the box distance at (x_rel, y_rel, psi_rel)
    (``geometry.box_signed_distance_scalar``; serial: a query is one to a few states)."""
    for q in range(x.shape[0]):
        if math.isfinite(value[q]):
            v0 = box_signed_distance_scalar(x[q, 0], x[q, 1], x[q, 2], length_a, width_a, length_b, width_b)
            value[q] = min(value[q], v0)


TERMINAL_STEP = 1e-5
"""Step [m, rad] of the central differences of the exact V0 (``terminal_residual_kernel``)."""


@njit(cache=True)
def terminal_nodes_kernel(shape, lo, spacing, length_a, width_a, length_b, width_b):
    """V0 (float32, flat in C order) at the nodes of the box of ``shape``, ``lo``, ``spacing`` over (x_rel, y_rel,
    psi_rel): ``terminal_residual_kernel``'s table (serial: a process that forks after it stays fork-safe)."""
    out = np.empty(shape[0] * shape[1] * shape[2], dtype=np.float32)
    k = 0
    for i in range(shape[0]):
        for j in range(shape[1]):
            for m in range(shape[2]):
                out[k] = box_signed_distance_scalar(lo[0] + i * spacing[0], lo[1] + j * spacing[1],
                                                    lo[2] + m * spacing[2], length_a, width_a, length_b, width_b)
                k += 1
    return out


@njit(cache=True)
def terminal_residual_kernel(v0_nodes, shape, lo, spacing, periodic, strides, x, length_a, width_a, length_b,
                             width_b, out):
    """``out`` (k, ndim + 1) of ``interp_kernel`` at ``x`` (k, ndim) turned into the terminal residual's V and
    grad V (module doc); ``v0_nodes`` the flat V0 at the nodes of the grid's first three axes (x_rel, y_rel,
    psi_rel; ``shape`` .. ``strides`` of those three).  Rows are moved into the position box first, as the
    clamped interpolation; rows with a non-finite V (the ``"inf"`` policy) stay as they are."""
    i0 = np.empty(3, dtype=np.int64)
    jc = np.empty(3, dtype=np.int64)
    frac = np.empty(3)
    p = np.empty(3)
    for q in range(x.shape[0]):
        if not math.isfinite(out[q, 0]):
            continue
        _locate(x[q], shape, lo, spacing, periodic, i0, frac)
        for d in range(3):
            p[d] = lo[d] + (i0[d] + frac[d]) * spacing[d]
        chord = 0.0
        for corner in range(8):
            w, off = _corner(corner, i0, frac, shape, strides, jc)
            if w != 0.0:
                chord += w * v0_nodes[off]
                for d in range(3):
                    out[q, d + 1] -= w * _slope(v0_nodes, off, jc[d], shape[d], strides[d], spacing[d], periodic[d])
        out[q, 0] += box_signed_distance_scalar(p[0], p[1], p[2], length_a, width_a, length_b, width_b) - chord
        for d in range(3):
            h = TERMINAL_STEP
            p[d] += h
            up = box_signed_distance_scalar(p[0], p[1], p[2], length_a, width_a, length_b, width_b)
            p[d] -= 2.0 * h
            down = box_signed_distance_scalar(p[0], p[1], p[2], length_a, width_a, length_b, width_b)
            p[d] += h
            out[q, d + 1] += (up - down) / (2.0 * h)
