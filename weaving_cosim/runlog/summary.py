"""The one summary of a run log: outcome, safety statistics and timing, as a flat dict.

Outcome: collided (a step with min_dist < 0), collision_time [s], collision_speed (robot speed
hypot(Ux, Uy) [m/s] at the first collision; None without one), collision_with (vehicle id), sumo_collision
(SUMO's own report), min_V (over all pairs, designated humans and traffic, and steps: ``pair_min_V`` with the
humans' ``<id>_V``; None without a value function, or with the ``"inf"`` out-of-grid policy while every pair
was off the grid), min_V_humans (the same over the designated humans' ``<id>_V`` only: SUMO's followers,
which the controller ranks below the humans, ``MPCSettings.traffic_hji_weight``, read V ~ -2 m when they
queue at their minGap behind a stopped robot), min_V_in_grid (min_V over the steps on which no pair was
clamped or unverified: V read from the grid, far pairs as V at the box plus the distance beyond it, without
the Lipschitz correction that reads two stopped cars as V ~ -4.5 m; None without such a step), min_distance
[m],
initial_V (the smallest V over the pairs at the first step: V(x0); None as for min_V) and
safe_start (initial_V > eps: the runs the safety promise covers; None without a value function), clamped_steps / unverified_steps (steps on which some pair's true relative state was
"clamped" / "unverified": ``<id>_grid`` of the humans, ``pair_clamped`` / ``pair_unverified`` of all pairs;
``reachability.off_grid``), traffic_collisions (traffic vehicles the robot's box overlapped, counted once
each, from ``pair_traffic_dist`` / ``pair_traffic_id``), min_distance_traffic [m].

Safety statistics (deviation from the plan in the reference's frame at the same time):
e_lat = -(x - x_ref) sin(h_ref) + (y - y_ref) cos(h_ref), e_lon = (x - x_ref) cos(h_ref) + (y - y_ref) sin(h_ref);
lateral acceleration a_y = dUy/dt + r Ux (finite differences).  The safety layer intervened on a step when
the controller added HJI rows (``ctrl_n_constraint_rows`` > 0) or applied an avoidance input (``ctrl_mode``
"avoid", "fallback-avoid" or "unverified-avoid").  time_V_negative [s], intervention_fraction, mean/max_lateral_deviation,
mean_longitudinal_deviation [m], peak_steering_rate [rad/s], peak_lateral_accel [m/s^2], lane_excursion
(largest distance [m] of the robot's box, heading neglected, beyond the section's road edges inside the
section), time_off_road [s] (total), control_time_median / _p99 [s].

Run (``summarize``): scenario, controller, ended ("duration", "end_of_road": the robot passed the end of its
route's last edge, "robot left the network", "collision": the first contact with ``end_on_collision``, the
contact step logged, SUMO's own check not reached), weave_completed / weave_time (the robot's centre within 0.5 m
of the goal lane's centre line inside the weaving section; the first such t), off_road / off_road_time
(the first step off the road), max_pose_error [m], sim_time [s], steps, max_vehicles (context range),
max_vehicles_sumo, wall_time / wall_time_total [s], real_time_factor, and time_<part> [s] of the loop.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .schema import human_column, human_ids, require

AVOID_MODES = ("avoid", "fallback-avoid", "unverified-avoid")
REQUIRED = ("t", "x", "y", "psi", "ux", "uy", "r", "delta", "ref_x", "ref_y", "ref_heading", "min_dist")
PAIR_MIN_V = "pair_min_V"
TIMED_PARTS = ("sumo", "plan", "control", "dynamics", "checks", "perception")


def min_value(log: pd.DataFrame, ids=None, pairs: bool = True) -> pd.Series:
    """Per step: the smallest V over the humans and, where logged and ``pairs``, over all pairs (NaN without a
    value function)."""
    cols = [human_column(h, "V") for h in (human_ids(log) if ids is None else ids)]
    cols += [PAIR_MIN_V] if pairs else []
    cols = [c for c in cols if c in log.columns]
    if not cols:
        return pd.Series(np.nan, index=log.index)
    return log[cols].min(axis=1, skipna=True)


def grid_mask(log: pd.DataFrame, label: str, ids=None) -> pd.Series:
    """Per step: some human's ``<id>_grid`` is ``label`` or, where logged, some pair's (``pair_<label>``)."""
    cols = [c for c in (human_column(h, "grid") for h in (human_ids(log) if ids is None else ids)) if c in log.columns]
    hit = (log[cols] == label).any(axis=1) if cols else pd.Series(False, index=log.index)
    count = f"pair_{label}"
    if count in log.columns:
        hit |= log[count].fillna(0).astype(float) > 0
    return hit


def grid_steps(log: pd.DataFrame, label: str, ids=None) -> int:
    """Steps on which some human's or pair's state was ``label`` (``grid_mask``)."""
    return int(grid_mask(log, label, ids).sum()) if len(log) else 0


def traffic_outcome(log: pd.DataFrame) -> dict:
    """traffic_collisions and min_distance_traffic (module docstring; 0 / None where the log has no traffic
    columns or no traffic came in range)."""
    if "pair_traffic_dist" not in log.columns or not len(log):
        return {"traffic_collisions": 0, "min_distance_traffic": None}
    d = log["pair_traffic_dist"].to_numpy(dtype=float)
    hit = log.loc[d < 0, "pair_traffic_id"]
    return {"traffic_collisions": int(hit.nunique()),
            "min_distance_traffic": float(d.min()) if np.isfinite(d).any() else None}


def intervention(log: pd.DataFrame) -> pd.Series:
    """Per step: whether the safety constraint or the avoidance switch was active."""
    active = pd.Series(False, index=log.index)
    if "ctrl_n_constraint_rows" in log.columns:
        active |= log["ctrl_n_constraint_rows"].fillna(0).astype(float) > 0
    if "ctrl_mode" in log.columns:
        active |= log["ctrl_mode"].isin(AVOID_MODES)
    return active


def plan_deviation(log: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(lateral, longitudinal) deviation [m] of the robot from the reference at each step."""
    dx, dy = log["x"] - log["ref_x"], log["y"] - log["ref_y"]
    c, s = np.cos(log["ref_heading"]), np.sin(log["ref_heading"])
    return (-dx * s + dy * c).to_numpy(), (dx * c + dy * s).to_numpy()


def _first(log: pd.DataFrame, mask, column: str):
    hit = log.loc[mask, column]
    return hit.iloc[0] if len(hit) else None


def outcome(log: pd.DataFrame, ids=None, eps: float | None = None) -> dict:
    """collided, collision_time/_speed/_with, sumo_collision, min_V, initial_V, safe_start (with ``eps``),
    min_distance (module docstring)."""
    hit = log[log["min_dist"] < 0] if len(log) else log
    v_all = min_value(log, ids).to_numpy(dtype=float) if len(log) else np.empty(0)
    v_first = float(v_all[0]) if len(v_all) and np.isfinite(v_all[0]) else None
    on_grid = np.ones(len(v_all), bool)
    if len(log):
        on_grid = ~(grid_mask(log, "clamped", ids) | grid_mask(log, "unverified", ids)).to_numpy()
    v_grid = v_all[on_grid & np.isfinite(v_all)]
    v_hum = min_value(log, ids, pairs=False).to_numpy(dtype=float) if len(log) else np.empty(0)
    return {"collided": bool(len(hit)),
            "collision_time": float(hit["t"].iloc[0]) if len(hit) else None,
            "collision_speed": float(math.hypot(hit["ux"].iloc[0], hit["uy"].iloc[0])) if len(hit) else None,
            "collision_with": str(hit["nearest"].iloc[0]) if len(hit) and "nearest" in hit else None,
            "sumo_collision": bool(log["sumo_collision"].any()) if "sumo_collision" in log and len(log) else False,
            "min_V": float(np.nanmin(v_all)) if np.isfinite(v_all).any() else None,
            "min_V_humans": float(np.nanmin(v_hum)) if np.isfinite(v_hum).any() else None,
            "min_V_in_grid": float(v_grid.min()) if len(v_grid) else None,
            "initial_V": v_first, "safe_start": None if v_first is None or eps is None else bool(v_first > eps),
            "min_distance": float(log["min_dist"].min()) if len(log) else None,
            "clamped_steps": grid_steps(log, "clamped", ids), "unverified_steps": grid_steps(log, "unverified", ids),
            **traffic_outcome(log)}


def safety_statistics(log: pd.DataFrame, road, width: float, ids=None) -> dict:
    """The safety statistics of the module docstring (NaN where the log has < 2 steps or no ``road``);
    ``width``: the robot's box width [m]."""
    names = ("time_V_negative", "intervention_fraction", "mean_lateral_deviation", "max_lateral_deviation",
             "mean_longitudinal_deviation", "peak_steering_rate", "peak_lateral_accel", "lane_excursion")
    if len(log) < 2:
        return dict.fromkeys(names, math.nan)
    t = log["t"].to_numpy(dtype=float)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    v = min_value(log, ids).to_numpy(dtype=float)
    e_lat, e_lon = plan_deviation(log)
    a_lat = np.gradient(log["uy"].to_numpy(dtype=float), t) + log["r"].to_numpy() * log["ux"].to_numpy()
    stats = dict(zip(names, (
        float(dt[np.nan_to_num(v, nan=np.inf) < 0].sum()),
        float(dt[intervention(log).to_numpy()].sum() / dt.sum()),
        float(np.mean(np.abs(e_lat))), float(np.max(np.abs(e_lat))), float(np.mean(np.abs(e_lon))),
        float(np.abs(np.gradient(log["delta"].to_numpy(dtype=float), t)).max()),
        float(np.abs(a_lat).max()), math.nan)))
    if road is not None:
        inside = ((log["x"] >= road.weave_start_x) & (log["x"] <= road.weave_end_x)).to_numpy()
        y, half = log["y"].to_numpy()[inside], 0.5 * width
        stats["lane_excursion"] = float(max(0.0, np.max(y + half - road.y_max, initial=0.0),
                                            np.max(road.y_min - (y - half), initial=0.0)))
    if "off_road" in log.columns:
        stats["time_off_road"] = float(dt[log["off_road"].to_numpy(dtype=bool)].sum())
    if "control_time" in log.columns:
        ct = log["control_time"].to_numpy(dtype=float)
        stats["control_time_median"] = float(np.median(ct))
        stats["control_time_p99"] = float(np.quantile(ct, 0.99))
    return stats


def run_statistics(log: pd.DataFrame, road=None, width: float | None = None) -> dict:
    """Outcome and safety statistics of a log (at least 2 steps; ``width`` defaults to the X1's)."""
    require(log, REQUIRED, "run_statistics")
    if len(log) < 2:
        raise ValueError(f"log has {len(log)} row(s); statistics need at least 2 steps")
    if width is None:
        from ..vehicles.params import X1

        width = X1.width
    return {**outcome(log), **safety_statistics(log, road, width)}


def summarize(log: pd.DataFrame, road, *, scenario: str, controller: str, ended: str, human_ids: list[str],
              goal_lane: int, control_dt: float, width: float, wall: tuple[float, float], timings: dict,
              max_vehicles_sumo: int, eps: float | None = None) -> dict:
    """Flat summary of a run (keys in the module docstring); ``wall`` = (loop, total) wall time [s]; ``eps``
    [m] the safety layer's threshold (``safe_start``)."""
    out = {"scenario": scenario, "controller": controller, "ended": ended, **outcome(log, human_ids, eps)}
    inside = (log["x"] >= road.weave_start_x) & (log["x"] <= road.weave_end_x) if len(log) else None
    weave_t = _first(log, (np.abs(log["y"] - road.centre_y(goal_lane)) <= 0.5) & inside, "t") if len(log) else None
    off_t = _first(log, log["off_road"], "t") if len(log) else None
    out.update(weave_completed=weave_t is not None, weave_time=None if weave_t is None else float(weave_t),
               off_road=off_t is not None, off_road_time=None if off_t is None else float(off_t),
               max_pose_error=float(log["pose_error"].max()) if len(log) else None)
    sim_time, (loop_wall, total_wall) = float(len(log) * control_dt), wall
    out.update(sim_time=sim_time, steps=int(len(log)), max_vehicles=int(log["n_vehicles"].max()) if len(log) else 0,
               wall_time=loop_wall, wall_time_total=total_wall,
               real_time_factor=sim_time / loop_wall if loop_wall > 0 else None)
    out.update({f"time_{key}": float(timings.get(key, 0.0)) for key in TIMED_PARTS})
    out["max_vehicles_sumo"] = max_vehicles_sumo
    stats = safety_statistics(log, road, width, human_ids)
    out.update({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in stats.items()})
    return out
