"""Finite-difference building blocks of the level-set solver (Osher & Fedkiw, ch. 3-5).

Boundary codes per axis: ``EXTRAPOLATE`` (linear extrapolation of the two nodes next to the face),
``NEUMANN`` (constant extrapolation: zero normal slope), ``PERIODIC``; and a ``Reflection``: the lower
face of one axis (at coordinate 0) is a mirror plane of the problem, V(.., -x_a, .., -x_f, ..) = V(x) for
the reflected axis a and the ``flip`` axes f (symmetric about 0), so the ghosts below the face are nodes
of the grid (a symmetric problem is solved on half its grid).  Every value the stencil needs, ghost or
not, is w1 V[k + o1] + w2 V[k + o2] with (o1, o2, w1, w2) tabulated per axis, node index and stencil
offset (``stencil_tables``, passed flattened), plus, for mirror ghosts, the node's flip offset
sum_f stride_f (n_f - 1 - 2 i_f); so the stencil near a face needs no special cases.

One-sided derivatives at node i along an axis (spacing h):
  first order:  D- = (V_i - V_{i-1}) / h,  D+ = (V_{i+1} - V_i) / h;
  ENO2:         D- = (V_i - V_{i-1}) / h + m(D2_{i-1}, D2_i) / (2h),
                D+ = (V_{i+1} - V_i) / h - m(D2_{i+1}, D2_i) / (2h),
  with D2_j = V_{j+1} - 2 V_j + V_{j-1} and m(far, near) the one of smaller magnitude, a tie going to
  the far side for both D- and D+ so the scheme is mirror symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

EXTRAPOLATE, NEUMANN, PERIODIC = 0, 1, 2
BOUNDARIES = {"extrapolate": EXTRAPOLATE, "neumann": NEUMANN, "periodic": PERIODIC}
OFFSETS = (-2, -1, 0, 1, 2)


@dataclass(frozen=True)
class Reflection:
    """Mirror plane at the lower face (coordinate 0) of ``axis``; the ``flip`` axes change sign with it."""

    axis: int
    flip: tuple[int, ...] = ()

    def check(self, grid) -> None:
        """The grid must start at 0 on ``axis`` and be symmetric about 0 (non-periodic) on the flip axes."""
        if not 0 <= self.axis < grid.ndim or any(not 0 <= f < grid.ndim or f == self.axis for f in self.flip):
            raise ValueError(f"reflection axes {self.axis}, {self.flip} do not fit a {grid.ndim}-D grid")
        if grid.periodic[self.axis] or abs(grid.lo[self.axis]) > 1e-12:
            raise ValueError(f"reflection axis {self.axis} ({grid.names[self.axis]}) must be non-periodic and start "
                             f"at 0, got [{grid.lo[self.axis]}, {grid.hi[self.axis]}]")
        for f in self.flip:
            if grid.periodic[f] or abs(grid.lo[f] + grid.hi[f]) > 1e-9 * (grid.hi[f] - grid.lo[f]):
                raise ValueError(f"flip axis {f} ({grid.names[f]}) must be non-periodic and symmetric about 0, "
                                 f"got [{grid.lo[f]}, {grid.hi[f]}]")

    def flip_strides(self, grid) -> np.ndarray:
        """stride_f on the flip axes, 0 elsewhere (int64)."""
        return np.array([s if f in self.flip else 0 for f, s in enumerate(grid.strides)], dtype=np.int64)


def stencil_tables(shape, strides, codes, reflection_axis: int = -1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(offsets int64 (ndim, n_max, 5, 2), weights float64 (ndim, n_max, 5, 2), mirror flags int64
    (ndim, n_max, 5, 2)): the stencil value at offset o of node i along axis d is
    sum_s weights[d, i, o, s] V[k + offsets[d, i, o, s] + flags[d, i, o, s] flip(k)], k the node's flat index
    and flip(k) its flip offset; below the lower face of ``reflection_axis`` the ghosts are mirror nodes."""
    n_max = int(max(shape))
    off = np.zeros((len(shape), n_max, 5, 2), dtype=np.int64)
    w = np.zeros((len(shape), n_max, 5, 2))
    flags = np.zeros((len(shape), n_max, 5, 2), dtype=np.int64)
    for d, (n, stride, code) in enumerate(zip(shape, strides, codes)):
        for i in range(n):
            for c, o in enumerate(OFFSETS):
                j = i + o
                if 0 <= j < n:
                    off[d, i, c, 0], w[d, i, c, 0] = o * stride, 1.0
                elif code == PERIODIC:
                    off[d, i, c, 0], w[d, i, c, 0] = (j % n - i) * stride, 1.0
                elif j < 0 and d == reflection_axis:
                    off[d, i, c, 0], w[d, i, c, 0], flags[d, i, c, 0] = (-j - i) * stride, 1.0, 1
                else:
                    edge, inner, m = (0, 1, -j) if j < 0 else (n - 1, n - 2, j - n + 1)
                    off[d, i, c, 0] = (edge - i) * stride
                    if code == NEUMANN:
                        w[d, i, c, 0] = 1.0
                    else:  # V_ghost = V_edge + m (V_edge - V_inner)
                        w[d, i, c, 0] = 1.0 + m
                        off[d, i, c, 1], w[d, i, c, 1] = (inner - i) * stride, -float(m)
    return off, w, flags


@njit(cache=True, inline="always")
def eno_pick(far, near):
    """The second difference of smaller magnitude; ties go to ``far``."""
    return far if abs(far) <= abs(near) else near


@njit(cache=True, inline="always")
def _ghost(v, k, base, off, w, flags, flip):
    return (w[base] * v[k + off[base] + flags[base] * flip]
            + w[base + 1] * v[k + off[base + 1] + flags[base + 1] * flip])


@njit(cache=True, fastmath=True)
def block_derivatives(v, k0, m, advance, idx, first, shape, strides, spacing, lo, off, w, flags, mirror_axis,
                      flip_strides, order, xs, ps, jumps):
    """Coordinates, central gradient (D- + D+)/2 and half-jump (D+ - D-)/2 of V at the ``m`` consecutive
    nodes starting at flat index k0 (multi-index ``idx``, advanced in place like an odometer over axes
    >= ``first``; ``advance`` says whether to step before the first node).  ``off``/``w``/``flags`` are the
    flattened ``stencil_tables`` (used within ``order`` nodes of a face; plain strides elsewhere),
    ``mirror_axis`` and ``flip_strides`` those of the ``Reflection`` (-1 and unused without one); ``order``
    1 (first order) or 2 (ENO2)."""
    n = shape.shape[0]
    n_max = off.shape[0] // (10 * n)
    inv_h = np.empty(n)
    for d in range(n):
        inv_h[d] = 1.0 / spacing[d]
    for b in range(m):
        k = k0 + b
        if advance or b > 0:
            d = n - 1
            idx[d] += 1
            while idx[d] == shape[d] and d > first:
                idx[d] = 0
                d -= 1
                idx[d] += 1
        v0 = v[k]
        for d in range(n):
            ih = inv_h[d]
            i = idx[d]
            xs[b, d] = lo[d] + i * spacing[d]
            st = strides[d]
            top = shape[d] - 1 - i
            if i >= order and top >= order:
                vm1 = v[k - st]
                vp1 = v[k + st]
                if order == 2:
                    vm2 = v[k - 2 * st]
                    vp2 = v[k + 2 * st]
            else:
                flip = 0
                if d == mirror_axis and i < order:
                    for f in range(n):
                        flip += flip_strides[f] * (shape[f] - 1 - 2 * idx[f])
                base = (d * n_max + i) * 10
                vm1 = v[k - st] if i >= 1 else _ghost(v, k, base + 2, off, w, flags, flip)
                vp1 = v[k + st] if top >= 1 else _ghost(v, k, base + 6, off, w, flags, flip)
                if order == 2:
                    vm2 = v[k - 2 * st] if i >= 2 else _ghost(v, k, base, off, w, flags, flip)
                    vp2 = v[k + 2 * st] if top >= 2 else _ghost(v, k, base + 8, off, w, flags, flip)
            dm = (v0 - vm1) * ih
            dp = (vp1 - v0) * ih
            if order == 2:
                d2c = vm1 - 2.0 * v0 + vp1
                dm += eno_pick(vm2 - 2.0 * vm1 + v0, d2c) * (0.5 * ih)
                dp -= eno_pick(v0 - 2.0 * vp1 + vp2, d2c) * (0.5 * ih)
            ps[b, d] = 0.5 * (dm + dp)
            jumps[b, d] = 0.5 * (dp - dm)
