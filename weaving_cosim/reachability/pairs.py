"""Every car is a pair: the robot's relative state and V against many vehicles in one compiled call.

For vehicles j with global state (x, y, psi, v) and box length L_j x width W_j, against the robot's global
(x, y, psi, Ux, Uy, r):

    x_rel_j = relative_state(robot, vehicle_j)             (``relative_dynamics``, Leung et al. eq. (4))
    V_j     = V(x_rel_j) - r_j,   r_j = hypot(max(L_j - L_H, 0) / 2, max(W_j - W_H, 0) / 2)

with V the value function's multilinear interpolation and its out-of-grid rule (``off_grid``: beyond the
x_rel / y_rel extent the clamped value plus the separation left out, clamped with the conservative correction
or flagged unverified otherwise),
and L_H x W_H the human box V was solved for (``VehicleGame.human_size``, the file's ``dynamics.human_size``).
The size correction r_j keeps V conservative for a car larger than that box: the larger box lies in the
solved box grown by a disk of radius r_j, so its signed distance (the terminal value) is at least
l(x) - r_j; the game's value is monotone in its terminal value and shifts with a constant, so the larger
car's value is at least V(x) - r_j.  The gradient (and so the HJI row) is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import wrap_angle_scalar
from ..vehicles.params import X1
from .relative_dynamics import relative_state
from .interpolation import interp_kernel
from .value_function import ValueFunction, ValueQuery

N_STATE = 7
"""The pair's relative state (``relative_dynamics.STATE``)."""


@njit(cache=True)
def _relative_kernel(robot, others, x_rel):
    c = math.cos(robot[2])
    s = math.sin(robot[2])
    for k in range(others.shape[0]):
        dx = others[k, 0] - robot[0]
        dy = others[k, 1] - robot[1]
        x_rel[k, 0] = c * dx + s * dy
        x_rel[k, 1] = -s * dx + c * dy
        x_rel[k, 2] = wrap_angle_scalar(others[k, 2] - robot[2])
        x_rel[k, 3] = robot[3]
        x_rel[k, 4] = robot[4]
        x_rel[k, 5] = others[k, 3]
        x_rel[k, 6] = robot[5]


@njit(cache=True)
def pairs_kernel(robot, others, delta, values, shape, lo, spacing, periodic, strides, clamp, x_rel, out, inside):
    """x_rel (k, 7) of the robot (6,) against ``others`` (k, >= 4), or (k, 8) with the robot's steering angle
    ``delta`` last (the slew game's state), and the interpolation (``out`` (k, ndim + 1): V, grad V;
    ``inside`` (k,)) of ``interpolation.interp_kernel`` at them."""
    _relative_kernel(robot, others, x_rel)
    if x_rel.shape[1] > N_STATE:
        x_rel[:, N_STATE] = delta
    interp_kernel(values, shape, lo, spacing, periodic, strides, x_rel, clamp, out, inside)


def human_size(value_function) -> tuple[float, float]:
    """(L_H, W_H) [m] of the human box the value function was solved for (the X1's where it does not say)."""
    size = (getattr(value_function, "metadata", None) or {}).get("dynamics", {}).get("human_size")
    return (float(size[0]), float(size[1])) if size else (X1.length, X1.width)


def size_margins(value_function, sizes) -> np.ndarray:
    """r_j (k,) of the module docstring for boxes ``sizes`` (k, 2) = (length, width) [m]."""
    sizes = np.asarray(sizes, dtype=float).reshape(-1, 2)
    length, width = human_size(value_function)
    return np.hypot(np.maximum(sizes[:, 0] - length, 0.0) / 2, np.maximum(sizes[:, 1] - width, 0.0) / 2)


def with_steering(x_rel, delta: float) -> np.ndarray:
    """x_rel (..., 7) with the robot's steering angle ``delta`` [rad] appended: the 8-D slew game's state
    (``slew_game``)."""
    x_rel = np.asarray(x_rel, dtype=float)
    return np.concatenate([x_rel, np.full(x_rel.shape[:-1] + (1,), float(delta))], axis=-1)


def evaluate_pairs(value_function, robot, others, sizes=None, delta: float | None = None
                   ) -> tuple[np.ndarray, ValueQuery]:
    """(x_rel (k, 7), or (k, 8) with ``delta`` given, and the ``ValueQuery`` with the size correction) of
    ``robot`` (6,) against ``others`` (k, 4) = (x, y, psi, v), boxes ``sizes`` (k, 2) (None: the solved
    human box); ``delta``: the robot's steering angle [rad] for an 8-D (slew game) value function.  A grid
    ``ValueFunction`` of that dimension is read in one compiled call (``pairs_kernel``); any other
    ``ValueFunctionLike`` through its ``evaluate``.  Inputs are checked by the caller (``control.inputs``)."""
    robot = np.ascontiguousarray(robot, dtype=np.float64).reshape(6)
    others = np.ascontiguousarray(others, dtype=np.float64).reshape(-1, 4)
    vf = value_function
    ndim = N_STATE if delta is None else N_STATE + 1
    if isinstance(vf, ValueFunction) and vf.grid.ndim == ndim:
        k = others.shape[0]
        x_rel, out, inside = np.empty((k, ndim)), np.empty((k, ndim + 1)), np.empty(k, dtype=np.bool_)
        pairs_kernel(robot, others, 0.0 if delta is None else float(delta), vf.values.reshape(-1), *vf.geometry,
                     vf.out_of_grid != "inf", x_rel, out, inside)
        query = vf.query_from(x_rel, out, inside)
    else:
        x_rel = relative_state(robot, others)
        if delta is not None:
            x_rel = with_steering(x_rel, delta)
        query = vf.evaluate(x_rel)
    if sizes is None:
        return x_rel, query
    margin = size_margins(vf, sizes)
    if not margin.any():
        return x_rel, query
    return x_rel, ValueQuery(np.asarray(query.value, dtype=float) - margin, query.gradient, query.status)
