"""Our own collision and road-departure checks, run at every controller step.

Collision: signed distance between the robot's and each other vehicle's bounding box (oriented
rectangles, ``geometry.box_signed_distance``); a distance < 0 is a collision.  Road departure: any corner
of the robot's box outside the drivable area (``road.DrivableArea``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import box_signed_distance_scalar
from .road import DrivableArea


@njit(cache=True)
def _distances_kernel(x, y, psi, length, width, others, out):
    c = math.cos(psi)
    s = math.sin(psi)
    for k in range(others.shape[0]):
        dx = others[k, 0] - x
        dy = others[k, 1] - y
        out[k] = box_signed_distance_scalar(c * dx + s * dy, -s * dx + c * dy, others[k, 2] - psi,
                                            length, width, others[k, 3], others[k, 4])


def signed_distances(robot_pose, length: float, width: float, others) -> np.ndarray:
    """Signed box distances [m] from the robot (pose (x, y, psi), size ``length`` x ``width``) to each row of
    ``others`` (n, 5) = (x, y, psi, length, width) (box centres, global frame)."""
    others = np.ascontiguousarray(others, dtype=float).reshape(-1, 5)
    out = np.empty(others.shape[0])
    x, y, psi = map(float, robot_pose)
    _distances_kernel(x, y, psi, float(length), float(width), others, out)
    return out


@njit(cache=True)
def _corners_kernel(x, y, psi, length, width, out):
    c = math.cos(psi)
    s = math.sin(psi)
    hl, hw = 0.5 * length, 0.5 * width
    k = 0
    for sx, sy in ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)):
        out[k, 0] = x + sx * hl * c - sy * hw * s
        out[k, 1] = y + sx * hl * s + sy * hw * c
        k += 1


def box_corners(x: float, y: float, psi: float, length: float, width: float) -> np.ndarray:
    """The four corners (4, 2) [m] of a box centred at (x, y) with heading psi [rad]."""
    out = np.empty((4, 2))
    _corners_kernel(float(x), float(y), float(psi), float(length), float(width), out)
    return out


def off_road(area: DrivableArea, robot_pose, length: float, width: float) -> bool:
    """True when a corner of the robot's box lies outside the drivable area."""
    return not bool(area.contains(box_corners(*robot_pose, length, width)).all())
