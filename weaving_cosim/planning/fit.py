"""Calibrate the human intent mixture to logged co-simulation runs (generalised EM).

Each logged human track is one draw from the mixture: its intent i is fixed over the track with prior
pi_i.  E-step: responsibilities rho_i ∝ pi_i prod_k L_i(k) (``intent_filter.transition_log_likelihoods``).
M-step: pi = mean rho; the behaviour parameters theta (a_yield, a_accel, merge_gap, lane_change_speed,
careless_speed, obs_sigma_a, obs_sigma_vy) maximise sum_tracks sum_i rho_i sum_k log L_i(k; theta)
- |log theta - log theta_0|^2 / (2 prior_log_std^2): a MAP estimate under a weak log-normal prior around
the initial values (bounded Nelder-Mead in log-parameters, the likelihood being piecewise in
merge_gap).  A parameter is only fitted while the intents it shapes (``OWNERS``) explain at least
``min_tracks`` tracks in all (sum of responsibilities): otherwise the mixture is degenerate (an unseen
intent would be bent into a copy of a seen one) and the parameter keeps its initial value.  The fitted residual stds
are also the sampler's process noise (sigma_a, sigma_vy), which holds when logs are resampled at the
planner's step ``dt``.

Logs are run logs (``weaving_cosim.runlog.schema``): time ``t`` [s], robot ``x, y, psi, ux, uy`` (global, m,
rad, m/s) and per human id H ``H_x, H_y, H_psi, H_v`` (``runlog.human_ids``); any sampling rate (resampled to
``dt``); rows where a human's columns are NaN are gaps.  Other columns are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import pandas as pd
from scipy.optimize import minimize

from ..vehicles.params import X1
from .human_model import ACCELERATE, CARELESS, KEEP, YIELD, HumanModelParams
from .intent_filter import transition_log_likelihoods
from ..road import as_road
from ..runlog.schema import human_column, human_ids as logged_human_ids

FITTED = ("a_yield", "a_accel", "merge_gap", "lane_change_speed", "careless_speed", "obs_sigma_a", "obs_sigma_vy")
OWNERS = {"a_yield": (YIELD,), "a_accel": (ACCELERATE,), "merge_gap": (YIELD, ACCELERATE),
          "lane_change_speed": (YIELD, ACCELERATE), "careless_speed": (CARELESS,),
          "obs_sigma_a": (YIELD, ACCELERATE, KEEP, CARELESS), "obs_sigma_vy": (YIELD, ACCELERATE, KEEP, CARELESS)}
"""The intents whose behaviour each fitted parameter shapes."""


@dataclass(frozen=True)
class Track:
    """One human's resampled history: road-frame states (N + 1, 4), robot (N, 3), dts, own/goal lane y."""

    human: np.ndarray
    robot: np.ndarray
    dts: np.ndarray
    y_own: np.ndarray
    y_goal: np.ndarray


@dataclass(frozen=True)
class FitResult:
    params: HumanModelParams
    responsibilities: np.ndarray
    """(n_tracks, 4) posterior intent of each track."""
    log_likelihood: float
    n_tracks: int
    n_transitions: int


ROBOT_COLUMNS = ("x", "y", "psi", "ux", "uy")
HUMAN_FIELDS = ("x", "y", "psi", "v")


def extract_tracks(logs, road, dt: float = 0.1,
                   robot_goal_lane: int | None = None, human_ids: Sequence[str] | None = None,
                   min_transitions: int = 5) -> list[Track]:
    """Resample each log at ``dt`` [s] and cut every human's rows into tracks (split at NaN gaps)."""
    road = as_road(road)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s, got {dt!r}")
    frames = [logs] if isinstance(logs, pd.DataFrame) else list(logs)
    tracks = []
    for n, log in enumerate(frames):
        if not isinstance(log, pd.DataFrame):
            raise ValueError(f"logs[{n}] must be a pandas DataFrame, got {type(log).__name__}")
        missing = [c for c in ("t", *ROBOT_COLUMNS) if c not in log.columns]
        if missing:
            raise ValueError(f"logs[{n}] lacks column(s) {missing}; needs 't', robot "
                             f"{list(ROBOT_COLUMNS)} and per human H: H_x, H_y, H_psi, H_v")
        ids = logged_human_ids(log) if human_ids is None else list(human_ids)
        for h in ids:
            cols = [human_column(h, f) for f in HUMAN_FIELDS]
            if any(c not in log.columns for c in cols):
                raise ValueError(f"logs[{n}] lacks human columns {cols}")
        t = log["t"].to_numpy(dtype=float)
        if t.size < 2 or not (np.diff(t) > 0).all():
            raise ValueError(f"logs[{n}] column 't' must be strictly increasing with >= 2 rows")
        grid = np.arange(t[0], t[-1] + 1e-9, dt)
        rx, ry, rpsi, rux, ruy = (np.interp(grid, t, log[c].to_numpy(dtype=float)) for c in ROBOT_COLUMNS)
        robot = np.stack([rx, ry, rux * np.cos(rpsi) - ruy * np.sin(rpsi)], axis=1)
        r_goal = robot_goal_lane
        if r_goal is None and len(road.lane_y) == 2:
            r_goal = 1 - road.lane_at(ry[0])
        for h in ids:
            raw = log[[human_column(h, f) for f in HUMAN_FIELDS]].to_numpy(dtype=float)
            ok_raw = np.isfinite(raw).all(axis=1)
            if ok_raw.sum() < 2:
                continue
            hx, hy, hpsi, hv = (np.interp(grid, t[ok_raw], raw[ok_raw, i]) for i in range(4))
            ok = np.interp(grid, t, ok_raw.astype(float)) > 0.999
            hum = np.stack([hx, hy, hv * np.cos(hpsi), hv * np.sin(hpsi)], axis=1)
            for seg in np.split(np.arange(grid.size), np.flatnonzero(np.diff(ok.astype(int)) != 0) + 1):
                if not ok[seg[0]] or seg.size < min_transitions + 1:
                    continue
                hs, rs = hum[seg], robot[seg]
                goal = road.merge_target(road.lane_at(hs[0, 1]), road.lane_at(rs[0, 1]), r_goal)
                own = np.asarray(road.lane_y)[np.argmin(np.abs(np.subtract.outer(hs[:-1, 1], road.lane_y)), 1)]
                tracks.append(Track(human=hs, robot=rs[:-1], dts=np.full(seg.size - 1, dt), y_own=own,
                                    y_goal=np.full(seg.size - 1, road.lane_y[goal])))
    return tracks


def _track_logliks(params, tracks, road, length):
    """(n_tracks, 4) summed log-likelihood of each track under each intent."""
    return np.array([transition_log_likelihoods(params, tr.human, tr.robot, tr.dts, tr.y_own, tr.y_goal,
                                                road.lane_width, length).sum(axis=0) for tr in tracks])


def _responsibilities(prior, ll):
    logp = np.log(np.maximum(prior, 1e-12))[None, :] + ll
    m = logp.max(axis=1, keepdims=True)
    rho = np.exp(logp - m)
    total = m[:, 0] + np.log(rho.sum(axis=1))
    return rho / rho.sum(axis=1, keepdims=True), float(total.sum())


def fit_human_model(logs, road, initial: HumanModelParams = HumanModelParams(), dt: float = 0.1,
                    n_iter: int = 8, robot_goal_lane: int | None = None,
                    human_ids: Sequence[str] | None = None, length: float = X1.length,
                    fit_prior: bool = True, prior_log_std: float = 1.0, min_tracks: float = 1.0) -> FitResult:
    """Fit the intent mixture to ``logs`` (a DataFrame or a sequence of them, format in the module
    docstring) on ``road`` (a ``weaving_cosim.road.WeavingRoad``)."""
    road = as_road(road)
    if not isinstance(n_iter, int) or n_iter < 1:
        raise ValueError(f"n_iter must be an int >= 1, got {n_iter!r}")
    if not (math.isfinite(prior_log_std) and prior_log_std > 0):
        raise ValueError(f"prior_log_std must be > 0, got {prior_log_std!r}")
    if not (math.isfinite(min_tracks) and min_tracks >= 0):
        raise ValueError(f"min_tracks must be >= 0, got {min_tracks!r}")
    tracks = extract_tracks(logs, road, dt, robot_goal_lane, human_ids)
    if not tracks:
        raise ValueError("no human track with enough observations in the logs")
    params = initial
    prior = params.prior_array()
    x_init = np.log([max(getattr(params, f), 1e-3) for f in FITTED])
    x0, bounds = x_init.copy(), [(x - 5.0, x + 5.0) for x in x_init]
    for _ in range(n_iter):
        rho, _ = _responsibilities(prior, _track_logliks(params, tracks, road, length))
        if fit_prior:
            prior = np.maximum(rho.mean(axis=0), 1e-3)
            prior = prior / prior.sum()
            params = replace(params, prior=tuple(float(p) for p in prior))

        counts = rho.sum(axis=0)
        free = np.array([counts[list(OWNERS[f])].sum() >= min_tracks for f in FITTED])
        if not free.any():
            continue

        def neg_q(xf, rho=rho, free=free):
            x = x0.copy()
            x[free] = xf
            trial = replace(params, **dict(zip(FITTED, np.exp(x))))
            penalty = 0.5 * float((((xf - x_init[free]) / prior_log_std) ** 2).sum())
            return penalty - float((rho * _track_logliks(trial, tracks, road, length)).sum())

        res = minimize(neg_q, x0[free], method="Nelder-Mead", bounds=[b for b, f in zip(bounds, free) if f],
                       options={"maxiter": 400, "xatol": 1e-3, "fatol": 1e-3})
        x0[free] = res.x
        fitted = dict(zip(FITTED, (float(v) for v in np.exp(x0))))
        params = replace(params, sigma_a=fitted["obs_sigma_a"], sigma_vy=fitted["obs_sigma_vy"], **fitted)
    rho, total = _responsibilities(prior, _track_logliks(params, tracks, road, length))
    return FitResult(params=params, responsibilities=rho, log_likelihood=total, n_tracks=len(tracks),
                     n_transitions=int(sum(tr.dts.size for tr in tracks)))
