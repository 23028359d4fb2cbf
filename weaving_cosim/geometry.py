"""Planar geometry: angle wrapping and the signed distance between two oriented rectangles."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .validation import as_batch, as_finite_array


@njit(cache=True)
def wrap_angle_scalar(a):
    """Angle [rad] wrapped to (-pi, pi]."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


def wrap_angle(a) -> np.ndarray:
    """Angles [rad] wrapped to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    return a - 2.0 * np.pi * np.ceil((a - np.pi) / (2.0 * np.pi))


@njit(cache=True)
def _point_box_distance(px, py, hl, hw):
    """Distance from a point to an axis-aligned box [-hl, hl] x [-hw, hw] (0 inside)."""
    ex = max(abs(px) - hl, 0.0)
    ey = max(abs(py) - hw, 0.0)
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def box_signed_distance_scalar(dx, dy, dpsi, length_a, width_a, length_b, width_b):
    """Signed distance [m] between box A (centred at the origin, axis-aligned) and box B (centred at
    (dx, dy), rotated by dpsi).

    Separated: Euclidean distance between the rectangles (attained at a vertex of one of them).
    Overlapping: minus the penetration depth, the smallest overlap of the projections onto the four
    edge normals (separating-axis theorem; exact for convex polygons in 2-D).
    """
    ha, wa = 0.5 * length_a, 0.5 * width_a
    hb, wb = 0.5 * length_b, 0.5 * width_b
    c = math.cos(dpsi)
    s = math.sin(dpsi)
    ac, as_ = abs(c), abs(s)
    # Overlap of the projections on A's axes (x, y) and B's axes (u, v).
    ox = ha + hb * ac + wb * as_ - abs(dx)
    oy = wa + hb * as_ + wb * ac - abs(dy)
    ou = hb + ha * ac + wa * as_ - abs(dx * c + dy * s)
    ov = wb + ha * as_ + wa * ac - abs(-dx * s + dy * c)
    if ox >= 0.0 and oy >= 0.0 and ou >= 0.0 and ov >= 0.0:
        return -min(min(ox, oy), min(ou, ov))
    best = math.inf
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            # Vertex of B in A's frame.
            bx = dx + sx * hb * c - sy * wb * s
            by = dy + sx * hb * s + sy * wb * c
            best = min(best, _point_box_distance(bx, by, ha, wa))
            # Vertex of A in B's frame.
            px, py = sx * ha - dx, sy * wa - dy
            best = min(best, _point_box_distance(px * c + py * s, -px * s + py * c, hb, wb))
    return best


@njit(cache=True, parallel=True)
def _box_kernel(pose, length_a, width_a, length_b, width_b):
    out = np.empty(pose.shape[0], dtype=pose.dtype)
    for i in prange(pose.shape[0]):
        out[i] = box_signed_distance_scalar(pose[i, 0], pose[i, 1], pose[i, 2],
                                            length_a, width_a, length_b, width_b)
    return out


def box_signed_distance(pose, length_a: float, width_a: float, length_b: float, width_b: float) -> np.ndarray:
    """Signed distance [m] between box A (origin, axis-aligned) and box B at ``pose`` (..., 3) =
    (x, y, psi) in A's frame; box sizes in m.  Positive apart, negative (penetration) overlapping."""
    pose = as_batch(pose, "box pose (x, y, psi)", 3)
    sizes = as_finite_array([length_a, width_a, length_b, width_b], "box sizes")
    if np.any(sizes <= 0):
        raise ValueError(f"box lengths and widths must be > 0 m, got {sizes.tolist()}")
    lead = pose.shape[:-1]
    flat = np.ascontiguousarray(pose.reshape(-1, 3))
    return _box_kernel(flat, *map(float, sizes)).reshape(lead)
