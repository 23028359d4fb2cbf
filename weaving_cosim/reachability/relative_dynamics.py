"""7-state robot/human relative dynamics in the robot's body frame (Leung et al., eq. (4)).

x_rel = (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r), u_R = (delta, Fx), u_H = (omega, a):

    [x_rel, y_rel] = R(-psi_R) [x_H - x_R, y_H - y_R],   psi_rel = psi_H - psi_R
    dx_rel   = v_H cos(psi_rel) - Ux + y_rel r
    dy_rel   = v_H sin(psi_rel) - Uy - x_rel r
    dpsi_rel = omega - r
    dUx, dUy, dr: the robot bicycle model (``vehicles.bicycle.body_accel``; its low-speed form for a game with one)
    dv_H     = a

Terminal value V(0, x_rel): signed distance between the two vehicles' bounding boxes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..geometry import box_signed_distance, wrap_angle
from ..validation import as_batch, broadcast_batch, check_positive, float_dtype
from ..vehicles.low_speed import NO_BLEND, low_speed_accel
from ..vehicles.params import X1, VehicleParams

STATE = ("x_rel", "y_rel", "psi_rel", "ux", "uy", "v_h", "r")
ROBOT_CONTROL = ("delta", "fx")
HUMAN_CONTROL = ("omega", "a")


@njit(cache=True)
def relative_dynamics_scalar(x, y, psi, ux, uy, vh, r, delta, fx, omega, a, p, steer_terms, ls):
    """d(x_rel)/dt for one state as a 7-tuple; ``p`` is ``VehicleParams.packed()``, ``ls`` the packed low-speed
    blend of the robot's accelerations (``vehicles.low_speed``; ``NO_BLEND``: the dynamic bicycle)."""
    dux, duy, dr = low_speed_accel(ux, uy, r, delta, fx, p, steer_terms, ls)
    return (vh * math.cos(psi) - ux + y * r, vh * math.sin(psi) - uy - x * r, omega - r,
            dux, duy, a, dr)


@njit(cache=True, parallel=True)  # no fastmath: it would reach the shared vehicle models (``_numba_cache``)
def _relative_kernel(x, ur, uh, p, steer_terms):
    n = max(x.shape[0], ur.shape[0], uh.shape[0])
    out = np.empty((n, 7), dtype=x.dtype)
    for kk in prange(n):
        k = np.int64(kk)  # prange indices may be unsigned: keep the row arithmetic signed
        i = k if x.shape[0] > 1 else 0
        j = k if ur.shape[0] > 1 else 0
        m = k if uh.shape[0] > 1 else 0
        (out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4], out[k, 5],
         out[k, 6]) = relative_dynamics_scalar(x[i, 0], x[i, 1], x[i, 2], x[i, 3], x[i, 4], x[i, 5], x[i, 6],
                                     ur[j, 0], ur[j, 1], uh[m, 0], uh[m, 1], p, steer_terms, NO_BLEND)
    return out


def relative_dynamics(x_rel, u_r, u_h, params: VehicleParams = X1, steer_terms: bool = True) -> np.ndarray:
    """d(x_rel)/dt, shape (..., 7), broadcasting the leading axes of x_rel (..., 7), u_R and u_H (..., 2).

    float32 inputs give a float32 result; otherwise float64.  ``steer_terms=False`` drops the
    cos/sin(delta) terms, as the paper's reachability model does.
    """
    dtype = float_dtype(x_rel, u_r, u_h)
    x = as_batch(x_rel, "relative state (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r)", 7, dtype)
    ur = as_batch(u_r, "robot control (delta, Fx)", 2, dtype)
    uh = as_batch(u_h, "human control (omega, a)", 2, dtype)
    lead, (xf, urf, uhf) = broadcast_batch({"x_rel": x, "u_R": ur, "u_H": uh})
    check_positive(xf[:, 3], "relative state Ux")
    return _relative_kernel(xf, urf, uhf, params.packed().astype(dtype), bool(steer_terms)).reshape(lead + (7,))


def relative_state(robot, human) -> np.ndarray:
    """x_rel (..., 7) from global robot states (x, y, psi, Ux, Uy, r) and human states (x, y, psi, v)."""
    rob = as_batch(robot, "robot state (x, y, psi, Ux, Uy, r)", 6)
    hum = as_batch(human, "human state (x, y, psi, v)", 4)
    try:
        lead = np.broadcast_shapes(rob.shape[:-1], hum.shape[:-1])
    except ValueError as exc:
        raise ValueError(f"batch axes do not broadcast: robot{rob.shape}, human{hum.shape}") from exc
    rob, hum = np.broadcast_to(rob, lead + (6,)), np.broadcast_to(hum, lead + (4,))
    dx, dy = hum[..., 0] - rob[..., 0], hum[..., 1] - rob[..., 1]
    c, s = np.cos(rob[..., 2]), np.sin(rob[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(hum[..., 2] - rob[..., 2]),
                     rob[..., 3], rob[..., 4], hum[..., 3], rob[..., 5]], axis=-1)


def human_state(robot, x_rel) -> np.ndarray:
    """Inverse of ``relative_state``: the human's global (x, y, psi, v) from the robot's global state."""
    rob = as_batch(robot, "robot state (x, y, psi, Ux, Uy, r)", 6)
    x = as_batch(x_rel, "relative state", 7)
    c, s = np.cos(rob[..., 2]), np.sin(rob[..., 2])
    return np.stack(np.broadcast_arrays(rob[..., 0] + c * x[..., 0] - s * x[..., 1],
                                        rob[..., 1] + s * x[..., 0] + c * x[..., 1],
                                        wrap_angle(rob[..., 2] + x[..., 2]), x[..., 5]), axis=-1)


def terminal_value(x_rel, robot: VehicleParams = X1, human: VehicleParams = X1) -> np.ndarray:
    """V(0, x_rel) [m]: signed distance between the robot's and the human's bounding boxes."""
    x = as_batch(x_rel, "relative state", 7)
    return box_signed_distance(x[..., :3], robot.length, robot.width, human.length, human.width)
