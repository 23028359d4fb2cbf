"""The controllers' inputs checked (robot state, human states), the humans evaluated against the value
function, and the optimal avoidance input (``reachability.game.optimal_robot_input``).

A value function is 7-D (the paper's game, x_rel of ``relative_state``) or 8-D (``reachability.slew_game``:
the robot's steering angle delta appended, ``value_dim``); on the 8-D V the avoidance input is the slew
game's bang-bang (delta_dot*, Fx*), applied as the command (delta + delta_dot* period, Fx*).

Humans whose V may be used (``reachability.off_grid.usable``: in the grid, or clamped with its
conservative correction) are judged by V <= eps; an ``UNVERIFIED`` human is never judged safe: the safe
controllers apply ``unverified_avoidance`` against it.  A "human" is any vehicle paired with the robot (a
designated human or SUMO traffic, ``reachability.pairs``): rows (x, y, psi, v) or (x, y, psi, v, length,
width) for a box other than the one V was solved for."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..reachability.game import optimal_robot_input
from ..reachability.off_grid import LABELS, UNVERIFIED, usable
from ..reachability.pairs import evaluate_pairs, with_steering
from ..reachability.relative_dynamics import relative_state
from ..reachability.slew_game import DELTA_AXIS, slew_optimal_robot_input

MODEL_UX_FLOOR = 1.0
"""[m/s] The dynamic bicycle is read at Ux >= this (the lowest Ux node of the paper's box) for the HJI rows and
the avoidance input; V is read at the true state (``model_states``).  A V whose game has the robot's
low-speed form (``ValueFunction.low_speed``, Ux from 0) has both read in that form at the true Ux."""
VALUE_DIMS = (7, 8)
"""State dimensions a controller's value function may have: the 7-D game's, the 8-D slew game's."""


def as_robot(robot_state) -> np.ndarray:
    try:
        x = np.asarray(robot_state, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"robot_state must be numeric (x, y, psi, Ux, Uy, r), got {robot_state!r}") from exc
    if x.size != 6:
        raise ValueError(f"robot_state must have 6 entries (x, y, psi, Ux, Uy, r), got {x.size}")
    if not np.isfinite(x).all():
        raise ValueError(f"robot_state must be finite, got {x.tolist()}")
    if x[3] < 0:
        raise ValueError(f"robot_state Ux must be >= 0 m/s (the robot does not reverse), got {x[3]!r}")
    return x


def as_humans(humans) -> np.ndarray:
    try:
        h = np.asarray(humans if humans is not None else [], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"humans must be a sequence of (x, y, psi, v), got {humans!r}") from exc
    if h.size == 0:
        return np.zeros((0, 4))
    if h.ndim == 1:
        h = h[None, :]
    if h.ndim != 2 or h.shape[1] not in (4, 6):
        raise ValueError(f"humans must have shape (k, 4) of (x, y, psi, v) or (k, 6) with (length, width), "
                         f"got {h.shape}")
    if not np.isfinite(h).all():
        bad = int(np.flatnonzero(~np.isfinite(h).all(axis=1))[0])
        raise ValueError(f"human {bad} state must be finite, got {h[bad].tolist()}")
    if h.shape[1] == 6 and (h[:, 4:] <= 0).any():
        raise ValueError(f"human box length and width must be > 0 m, got {h[:, 4:].tolist()}")
    return h


def value_dim(value_function) -> int:
    """The state dimension ``value_function`` is evaluated at: its ``ndim``, else its grid's, else 7 (the
    analytic stand-in); ValueError if not one of ``VALUE_DIMS``."""
    ndim = getattr(value_function, "ndim", None)
    if ndim is None:
        grid = getattr(value_function, "grid", None)
        ndim = 7 if grid is None else grid.ndim
    if ndim not in VALUE_DIMS:
        raise ValueError(f"the controllers need a 7-D or 8-D value function, got a {ndim}-D one")
    return int(ndim)


def query_states(value_function, robot: np.ndarray, humans: np.ndarray, delta: float) -> np.ndarray:
    """The states V is evaluated at for each human: x_rel (k, 7) of ``relative_state``, with the robot's
    steering angle ``delta`` [rad] appended (k, 8) for an 8-D value function."""
    x_rel = relative_state(robot[:6], humans)
    return with_steering(x_rel, delta) if value_dim(value_function) == 8 else x_rel


def model_states(x_rel) -> np.ndarray:
    """A contiguous copy of ``x_rel`` with Ux >= ``MODEL_UX_FLOOR`` (where the games' model is read).  A
    state below the floor is read as the same motion at the floor's speed: Ux, Uy and r scaled by
    MODEL_UX_FLOOR / Ux, so the slip angles atan((Uy + a r) / Ux), atan((Uy - b r) / Ux) and the path
    curvature r / Ux are kept (raising Ux alone made the dynamic model read slip the plant did not have:
    at 0.92 m/s with full steering lock it gave dr = -1.6 rad/s^2, which the HJI row counted as a gain
    of +0.3 m/s in V while V fell at 0.27 m/s)."""
    x = np.array(x_rel, dtype=float, order="C")
    ux = x[..., 3]
    slow = (ux < MODEL_UX_FLOOR) & (ux > 0.0)
    scale = np.where(slow, MODEL_UX_FLOOR / np.where(slow, ux, 1.0), 1.0)
    x[..., 4] *= scale
    x[..., 6] *= scale
    np.maximum(ux, MODEL_UX_FLOOR, out=ux)
    return x


def evaluate_humans(value_function, robot: np.ndarray, humans: np.ndarray, delta: float = 0.0):
    """(x_rel (k, 7 or 8), query) of every human against the robot in one call (``reachability.pairs``, with
    the size correction for rows that give a box; an 8-D V at the robot's steering angle ``delta``); (None,
    None) without a value function or humans."""
    if value_function is None or humans.shape[0] == 0:
        return None, None
    return evaluate_pairs(value_function, robot[:6], humans[:, :4], humans[:, 4:6] if humans.shape[1] == 6 else None,
                          delta if value_dim(value_function) == 8 else None)


USABLE_CODES = usable(np.arange(len(LABELS)))
"""``off_grid.usable`` per status code (index), for the compiled test."""


@njit(cache=True)
def _critical_kernel(values, status, usable_codes, eps, mask):
    for i in range(values.shape[0]):
        s = status[i]
        mask[i] = (0 <= s < usable_codes.shape[0] and usable_codes[s] and math.isfinite(values[i])
                   and values[i] <= eps)


def critical_mask(values, status, eps: float) -> np.ndarray:
    """Per human: V usable (``off_grid.usable`` of the status codes), finite and <= eps."""
    values = np.asarray(values, dtype=float)
    mask = np.empty(values.shape, dtype=np.bool_)
    _critical_kernel(values.reshape(-1), np.asarray(status).reshape(-1).astype(np.int64), USABLE_CODES, float(eps),
                     mask.reshape(-1))
    return mask


@njit(cache=True)
def _most_critical_kernel(values, mask, n_max):
    idx = np.flatnonzero(mask)
    for a in range(1, idx.size):  # stable insertion sort by value (a handful of humans)
        i = idx[a]
        b = a
        while b > 0 and values[idx[b - 1]] > values[i]:
            idx[b] = idx[b - 1]
            b -= 1
        idx[b] = i
    return idx[:n_max].copy()


def most_critical(values, mask, n_max: int) -> np.ndarray:
    """Indices of the (at most ``n_max``) humans in ``mask`` in order of increasing V (ties: by index)."""
    return _most_critical_kernel(np.asarray(values, dtype=float), np.asarray(mask, dtype=np.bool_), int(n_max))


def critical(query, eps: float) -> bool:
    """Some human with a usable V has V <= eps (``query`` a ``ValueQuery`` or None)."""
    return query is not None and bool(critical_mask(query.value, query.status, eps).any())


def avoidance_input(value_function, x_rel, query, among=None, period: float = 0.01) -> np.ndarray | None:
    """Optimal avoidance input u_R* = argmax_uR min_uH grad V . f against the human of least V among
    ``among`` (default: those with a usable, finite V), with the value function's model, as a command
    (delta, Fx): ``reachability.game.optimal_robot_input`` on a 7-D V; on an 8-D V the slew game's
    (delta_dot*, Fx*) (``slew_optimal_robot_input``, in the game's low-speed form at the true Ux where it has
    one, else read at Ux >= ``MODEL_UX_FLOOR``) as (delta + delta_dot* ``period``, Fx*); None if there is
    none."""
    if query is None:
        return None
    if among is None:
        among = usable(query.status) & np.isfinite(query.value)
    if not among.any():
        return None
    i = int(np.flatnonzero(among)[np.argmin(np.asarray(query.value)[among])])
    vf = value_function
    low_speed = getattr(vf, "low_speed", None)  # a game in the low-speed form: its model at the true Ux
    x = np.array(x_rel[i], dtype=float) if low_speed is not None else model_states(x_rel[i])
    if x.shape[-1] == 8:
        rate, fx = slew_optimal_robot_input(query.gradient[i], x, vf.params, vf.steer_terms, low_speed).reshape(2)
        return np.array([x[DELTA_AXIS] + rate * period, fx])
    return optimal_robot_input(query.gradient[i], x, vf.params, vf.human_limits, vf.steer_terms).reshape(2)


def unverified_avoidance(value_function, x_rel, query, period: float = 0.01,
                         trusted: np.ndarray | None = None) -> np.ndarray | None:
    """The fallback for humans whose V is not trusted (``off_grid.UNVERIFIED``): the optimal avoidance input
    (``avoidance_input``) against the one of least (clamped, corrected) V, from the gradient at its clamped
    state; None if no human is unverified.  ``trusted`` (N,) bool: unverified humans it does not act on
    (``SafeMPC``'s followers beside a designated human's rows)."""
    if query is None:
        return None
    unverified = np.asarray(query.status) == UNVERIFIED
    if trusted is not None:
        unverified &= ~np.asarray(trusted, dtype=bool)
    return avoidance_input(value_function, x_rel, query, unverified, period)
