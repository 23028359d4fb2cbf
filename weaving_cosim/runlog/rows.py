"""Building one log row (columns of ``schema``) per controller step, and the controller's ``info`` columns."""

from __future__ import annotations

import functools
import math
from dataclasses import fields

import numpy as np

from .schema import INFO_PREFIX, human_column


@functools.lru_cache(maxsize=None)
def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def info_columns(info, human_ids: list[str], n_pairs: int | None = None) -> dict:
    """Log columns from a controller's ``info`` (a dataclass such as ``control.StepInfo``, or a dict):
    scalars -> ``ctrl_<name>``; per-human arrays -> ``<id>_ctrl_<name>``; short tuples -> ``ctrl_<name>_<k>``.
    ``n_pairs``: the controller saw that many pairs, the ``human_ids`` first; per-pair arrays give the
    designated humans' columns (default: one entry per human)."""
    n_pairs = len(human_ids) if n_pairs is None else n_pairs
    if info is None:
        return {}
    items = info.items() if isinstance(info, dict) else ((name, getattr(info, name)) for name in _field_names(type(info)))
    out = {}
    for key, val in items:
        if isinstance(val, (bool, int, float, str, np.generic)):
            out[f"{INFO_PREFIX}_{key}"] = val.item() if isinstance(val, np.generic) else val
        elif isinstance(val, np.ndarray) and val.ndim == 1 and val.size == n_pairs >= len(human_ids):
            for hid, v in zip(human_ids, val[: len(human_ids)].tolist()):
                out[human_column(hid, f"{INFO_PREFIX}_{key}")] = v
        elif isinstance(val, tuple) and len(val) <= 8 and all(isinstance(v, (int, float)) for v in val):
            for k, v in enumerate(val):
                out[f"{INFO_PREFIX}_{key}_{k}"] = float(v)
    return out


def robot_columns(t: float, sumo_time: float, robot, delta: float, fx: float, ref) -> dict:
    """Time, robot state (x, y, psi, Ux, Uy, r), applied inputs and the reference (x, y, heading, v) at t."""
    return {"t": t, "sumo_time": sumo_time, "x": robot[0], "y": robot[1], "psi": robot[2], "ux": robot[3],
            "uy": robot[4], "r": robot[5], "delta": delta, "fx": fx, "ref_x": ref[0], "ref_y": ref[1],
            "ref_heading": ref[2], "ref_v": ref[3]}


def human_columns(hid: str, true_state, seen, dist: float, value: float, grid: str) -> dict:
    """One human's columns: true (x, y, psi, v), perceived (x, y), box distance, V and its grid status label."""
    return {human_column(hid, "x"): true_state[0], human_column(hid, "y"): true_state[1],
            human_column(hid, "psi"): true_state[2], human_column(hid, "v"): true_state[3],
            human_column(hid, "seen_x"): seen[0], human_column(hid, "seen_y"): seen[1],
            human_column(hid, "dist"): dist, human_column(hid, "V"): value, human_column(hid, "grid"): grid}


def check_columns(control_time: float, dists, ids: list[str], off_road: bool, n_vehicles: int,
                  sumo_status: dict | None) -> dict:
    """The checks at this step: nearest vehicle, collision, road departure, and (on rows that end a SUMO
    step, ``sumo_status`` = {pose_error, sumo_collision}) the coupling check; NaN / False between."""
    j = int(np.argmin(dists)) if len(dists) else -1
    out = {"control_time": control_time, "min_dist": dists[j] if j >= 0 else math.inf,
           "nearest": ids[j] if j >= 0 else "", "collided": bool(len(dists) and dists[j] < 0),
           "off_road": off_road, "n_vehicles": n_vehicles}
    out.update(sumo_status if sumo_status is not None else {"pose_error": math.nan, "sumo_collision": False})
    return out


def pair_columns(ids: list[str], values, status, binding: int, seen_values, n_active: int, n_critical: int,
                 traffic_dists, traffic_ids: list[str]) -> dict:
    """The ``pair_*`` columns (``schema.COLUMNS``): ``values``/``status`` (n,) at the true relative states of
    the pairs ``ids`` (None without a value function), ``binding`` the binding pair's index (-1: none) into
    the controller's ``seen_values``, and the distances to the traffic."""
    from ..reachability.off_grid import CLAMPED, UNVERIFIED

    out = {"pair_min_V": math.nan, "pair_min_id": "", "pair_binding": "", "pair_binding_V": math.nan,
           "pair_active": int(n_active), "pair_critical": int(n_critical), "pair_clamped": 0, "pair_unverified": 0}
    if values is not None and len(values):
        j = int(np.argmin(values))
        out.update(pair_min_V=float(values[j]), pair_min_id=ids[j], pair_clamped=int((status == CLAMPED).sum()),
                   pair_unverified=int((status == UNVERIFIED).sum()))
    if binding >= 0:
        out.update(pair_binding=ids[binding], pair_binding_V=float(seen_values[binding]))
    k = int(np.argmin(traffic_dists)) if len(traffic_dists) else -1
    out.update(pair_traffic_dist=float(traffic_dists[k]) if k >= 0 else math.inf,
               pair_traffic_id=traffic_ids[k] if k >= 0 else "")
    return out
