"""Finite-difference building blocks of the level-set solver (Osher & Fedkiw, ch. 3-5).

Boundary codes per axis: ``EXTRAPOLATE`` (linear extrapolation of the two nodes next to the face),
``NEUMANN`` (constant extrapolation: zero normal slope), ``PERIODIC``.

One-sided derivatives at node i along an axis (spacing h):
  first order:  D- = (V_i - V_{i-1}) / h,  D+ = (V_{i+1} - V_i) / h;
  ENO2:         D- = (V_i - V_{i-1}) / h + m(D2_{i-1}, D2_i) / (2h),
                D+ = (V_{i+1} - V_i) / h - m(D2_{i+1}, D2_i) / (2h),
  with D2_j = V_{j+1} - 2 V_j + V_{j-1} and m(far, near) the one of smaller magnitude, a tie going to
  the far side for both D- and D+ so the scheme is mirror symmetric.
"""

from __future__ import annotations

from numba import njit

EXTRAPOLATE, NEUMANN, PERIODIC = 0, 1, 2
BOUNDARIES = {"extrapolate": EXTRAPOLATE, "neumann": NEUMANN, "periodic": PERIODIC}


@njit(cache=True, inline="always")
def value_along(v, k, i, o, n, stride, bc):
    """V at node index i + o along an axis of n nodes (ghost values from the boundary code ``bc``);
    ``k`` is the flat index of node i."""
    j = i + o
    if 0 <= j < n:
        return v[k + o * stride]
    if bc == PERIODIC:
        return v[k + ((j % n) - i) * stride]
    if j < 0:
        v0 = v[k - i * stride]
        if bc == NEUMANN:
            return v0
        return v0 + (-j) * (v0 - v[k + (1 - i) * stride])
    vn = v[k + (n - 1 - i) * stride]
    if bc == NEUMANN:
        return vn
    return vn + (j - n + 1) * (vn - v[k + (n - 2 - i) * stride])


@njit(cache=True, inline="always")
def eno_pick(far, near):
    """The second difference of smaller magnitude; ties go to ``far``."""
    return far if abs(far) <= abs(near) else near


@njit(cache=True, inline="always")
def one_sided(v, k, i, n, stride, bc, h, order):
    """(D-, D+) of V at node i along one axis: first order (``order`` 1) or ENO2 (``order`` 2)."""
    vm1 = value_along(v, k, i, -1, n, stride, bc)
    v0 = v[k]
    vp1 = value_along(v, k, i, 1, n, stride, bc)
    dm = (v0 - vm1) / h
    dp = (vp1 - v0) / h
    if order == 2:
        vm2 = value_along(v, k, i, -2, n, stride, bc)
        vp2 = value_along(v, k, i, 2, n, stride, bc)
        d2m = vm2 - 2.0 * vm1 + v0
        d2c = vm1 - 2.0 * v0 + vp1
        d2p = v0 - 2.0 * vp1 + vp2
        dm += eno_pick(d2m, d2c) / (2.0 * h)
        dp -= eno_pick(d2p, d2c) / (2.0 * h)
    return dm, dp
