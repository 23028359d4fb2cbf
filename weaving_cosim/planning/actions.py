"""Robot action library (Leung et al., section II) and its open-loop rollouts in road coordinates.

An action is (longitudinal acceleration a, lateral target lane), held for one ply of ``ply_dt``.
Longitudinal: double integrator with v >= 0.  Lateral: triple integrator y''' = j driven by the state
feedback j = -lambda^3 (y - y_target) - 3 lambda^2 y' - 3 lambda y'' (triple closed-loop pole at
-lambda), discretised exactly, so y, y', y'' stay continuous when the target switches and a lane change
is a smooth, overshoot-free S-curve (step response 1 - e^{-lambda t} (1 + lambda t + (lambda t)^2 / 2)).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.linalg import expm


@dataclass(frozen=True)
class ActionLibrary:
    """Candidate robot actions: ``accelerations`` [m/s^2] x 2 lateral targets (own lane, other lane),
    each held ``ply_dt`` [s], ``n_plies`` plies after the committed action, integrated at ``dt`` [s]."""

    accelerations: tuple[float, ...] = (0.0, -3.0, 4.0, -6.0)
    n_plies: int = 4
    ply_dt: float = 0.3
    dt: float = 0.1
    lateral_bandwidth: float = 2.0
    """Triple-pole lambda [1/s] of the lateral profile: 90 % of a lane change in 5.3 / lambda s."""

    def __post_init__(self) -> None:
        acc = tuple(float(a) for a in self.accelerations)
        object.__setattr__(self, "accelerations", acc)
        if not acc or not all(math.isfinite(a) for a in acc):
            raise ValueError(f"ActionLibrary.accelerations must be finite numbers, got {acc!r}")
        if not isinstance(self.n_plies, int) or self.n_plies < 1:
            raise ValueError(f"ActionLibrary.n_plies must be an int >= 1, got {self.n_plies!r}")
        for name in ("ply_dt", "dt", "lateral_bandwidth"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ActionLibrary.{name} must be > 0, got {v!r}")
        ratio = self.ply_dt / self.dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"ActionLibrary.ply_dt ({self.ply_dt}) must be a multiple of dt ({self.dt})")

    @property
    def n_actions(self) -> int:
        """Actions per ply: accelerations x 2 lateral targets."""
        return 2 * len(self.accelerations)

    @property
    def steps_per_ply(self) -> int:
        return int(round(self.ply_dt / self.dt))

    @property
    def n_steps(self) -> int:
        """Steps of the scored horizon: the committed ply plus ``n_plies`` plies."""
        return (self.n_plies + 1) * self.steps_per_ply

    def action(self, index: int) -> tuple[float, int]:
        """Action ``index`` as (acceleration [m/s^2], target 0 = own lane / 1 = other lane)."""
        return self.accelerations[index // 2], index % 2

    def sequences(self) -> np.ndarray:
        """All n_actions ** n_plies sequences, (C, n_plies) int, lexicographic (ply 0 most significant)."""
        return _sequences(self.n_actions, self.n_plies)


@lru_cache(maxsize=8)
def _sequences(n_actions: int, n_plies: int) -> np.ndarray:
    seq = np.array(list(itertools.product(range(n_actions), repeat=n_plies)), dtype=np.int64)
    seq.setflags(write=False)
    return seq


@lru_cache(maxsize=16)
def lateral_transition(bandwidth: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation (A_d, b_d) of the closed-loop lateral triple integrator over ``dt``:
    z_{k+1} = A_d z_k + b_d y_target with z = (y, y', y'')."""
    lam = bandwidth
    a_cl = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-lam ** 3, -3 * lam ** 2, -3 * lam]])
    m = np.zeros((4, 4))
    m[:3, :3] = a_cl
    m[2, 3] = lam ** 3
    e = expm(m * dt)
    ad, bd = e[:3, :3].copy(), e[:3, 3].copy()
    ad.setflags(write=False)
    bd.setflags(write=False)
    return ad, bd


@dataclass(frozen=True)
class RobotRollout:
    """Open-loop robot trajectories in road coordinates, arrays (C, T + 1) at t0 + k dt (k = 0 .. T).

    ``a`` is (C, T): the longitudinal acceleration actually applied over step k (0 once stopped);
    ``y_target`` (C, T) the lateral target of step k.
    """

    s: np.ndarray
    y: np.ndarray
    v: np.ndarray
    vy: np.ndarray
    ay: np.ndarray
    a: np.ndarray
    y_target: np.ndarray = field(repr=False)


@njit(cache=True)
def _rollout_kernel(state0, accel, y_target, ad, bd, dt, s, y, v, vy, ay, a):
    c, t = accel.shape
    for i in range(c):
        s[i, 0], v[i, 0], y[i, 0], vy[i, 0], ay[i, 0] = state0[0], state0[2], state0[1], state0[3], state0[4]
        for k in range(t):
            v[i, k + 1] = max(v[i, k] + accel[i, k] * dt, 0.0)
            s[i, k + 1] = s[i, k] + 0.5 * (v[i, k] + v[i, k + 1]) * dt
            a[i, k] = (v[i, k + 1] - v[i, k]) / dt
            z0, z1, z2 = y[i, k], vy[i, k], ay[i, k]
            g = y_target[i, k]
            y[i, k + 1] = ad[0, 0] * z0 + ad[0, 1] * z1 + ad[0, 2] * z2 + bd[0] * g
            vy[i, k + 1] = ad[1, 0] * z0 + ad[1, 1] * z1 + ad[1, 2] * z2 + bd[1] * g
            ay[i, k + 1] = ad[2, 0] * z0 + ad[2, 1] * z1 + ad[2, 2] * z2 + bd[2] * g


def rollout(lib: ActionLibrary, state0, accel: np.ndarray, y_target: np.ndarray) -> RobotRollout:
    """Integrate per-step commands ``accel``, ``y_target`` (C, T) from state0 = (s, y, v, vy, ay).

    Longitudinal: v_{k+1} = max(v_k + a dt, 0), s_{k+1} = s_k + (v_k + v_{k+1}) dt / 2 (exact for the
    applied acceleration).  Lateral: ``lateral_transition``.
    """
    state0 = np.asarray(state0, dtype=float)
    if state0.shape != (5,) or not np.isfinite(state0).all():
        raise ValueError(f"state0 must be a finite (s, y, v, vy, ay), got {state0!r}")
    accel = np.ascontiguousarray(accel, dtype=float)
    y_target = np.ascontiguousarray(y_target, dtype=float)
    if accel.ndim != 2 or y_target.shape != accel.shape:
        raise ValueError(f"accel and y_target must be equal (C, T) arrays, got {accel.shape}, {y_target.shape}")
    c, t = accel.shape
    ad, bd = lateral_transition(lib.lateral_bandwidth, lib.dt)
    s, y, v, vy, ay = (np.empty((c, t + 1)) for _ in range(5))
    a = np.empty((c, t))
    _rollout_kernel(state0, accel, y_target, ad, bd, lib.dt, s, y, v, vy, ay, a)
    return RobotRollout(s=s, y=y, v=v, vy=vy, ay=ay, a=a, y_target=y_target)


def candidate_commands(lib: ActionLibrary, committed: tuple[float, float], targets: tuple[float, float],
                       extra_steps: int = 0, seq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step commands of candidates: the committed (a, y_target) for one ply, then each sequence.

    ``targets`` are the lateral targets (own lane y, other lane y) [m].  ``extra_steps`` more steps hold
    a = 0 and the last target (the extension to the tracking horizon).  ``seq`` (C, n_plies) selects
    sequences (default: all of ``lib.sequences()``).  Returns (seq, accel (C, T), y_target (C, T)).
    """
    seq = lib.sequences() if seq is None else np.asarray(seq, dtype=np.int64).reshape(-1, lib.n_plies)
    k = lib.steps_per_ply
    accel = np.empty((seq.shape[0], k * (1 + lib.n_plies) + extra_steps))
    ytgt = np.empty(accel.shape)
    _fill_commands(seq, np.asarray(lib.accelerations), float(committed[0]), float(committed[1]),
                   np.asarray(targets, dtype=float), k, extra_steps, accel, ytgt)
    return seq, accel, ytgt


@njit(cache=True)
def _fill_commands(seq, accelerations, a0, y0, targets, k, extra, accel, ytgt):
    """accel, ytgt (C, T): the committed (a0, y0) for ``k`` steps, then each ply's action for ``k`` steps,
    then ``extra`` steps of a = 0 and the last target."""
    for i in range(seq.shape[0]):
        accel[i, :k], ytgt[i, :k] = a0, y0
        g = y0
        for p in range(seq.shape[1]):
            a, g = accelerations[seq[i, p] // 2], targets[seq[i, p] % 2]
            accel[i, k * (p + 1):k * (p + 2)], ytgt[i, k * (p + 1):k * (p + 2)] = a, g
        accel[i, k * (seq.shape[1] + 1):], ytgt[i, k * (seq.shape[1] + 1):] = 0.0, g
