"""Per-run safety statistics from a co-simulation per-step log (columns of ``weaving_cosim.cosim.loop``).

Deviation from the plan is measured in the reference's frame at the same time:
e_lat = -(x - x_ref) sin(h_ref) + (y - y_ref) cos(h_ref), e_lon = (x - x_ref) cos(h_ref) + (y - y_ref) sin(h_ref).
Lateral acceleration a_y = dUy/dt + r Ux (finite differences of the logged states).
The safety layer intervened on a step when the controller added HJI rows (``ctrl_n_constraint_rows`` > 0)
or applied an avoidance input (``ctrl_mode`` "avoid" or "fallback-avoid").
"""

from __future__ import annotations

import numpy as np
import pandas as pd

REQUIRED = ("t", "x", "y", "psi", "ux", "uy", "r", "delta", "ref_x", "ref_y", "ref_heading", "min_dist")
AVOID_MODES = ("avoid", "fallback-avoid")


def human_ids(log: pd.DataFrame) -> list[str]:
    """Ids of the humans logged (``<id>_V`` columns)."""
    return [c[:-2] for c in log.columns if c.endswith("_V") and f"{c[:-2]}_x" in log.columns]


def min_value(log: pd.DataFrame) -> pd.Series:
    """Per step: the smallest V over the humans (NaN without a value function)."""
    cols = [f"{h}_V" for h in human_ids(log)]
    if not cols:
        return pd.Series(np.nan, index=log.index)
    return log[cols].min(axis=1, skipna=True)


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


def run_statistics(log: pd.DataFrame, road=None, half_width: float = 0.935) -> dict:
    """Safety statistics of one run.

    ``road`` (a ``weaving_cosim.cosim.WeavingRoad``: lane_y, lane_width, weave_start_x, weave_end_x) gives
    the lane-boundary excursion: the largest distance [m] of the robot's box (half width ``half_width``,
    X1: 0.935 m, heading neglected) beyond the section's road edges while inside the section; NaN if None.
    """
    missing = [c for c in REQUIRED if c not in log.columns]
    if missing:
        raise ValueError(f"log has no column(s) {missing}; expected a weaving_cosim.cosim per-step log")
    if len(log) < 2:
        raise ValueError(f"log has {len(log)} row(s); statistics need at least 2 steps")
    t = log["t"].to_numpy(dtype=float)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    v = min_value(log).to_numpy(dtype=float)
    e_lat, e_lon = plan_deviation(log)
    steer_rate = np.abs(np.gradient(log["delta"].to_numpy(dtype=float), t))
    a_lat = np.gradient(log["uy"].to_numpy(dtype=float), t) + log["r"].to_numpy() * log["ux"].to_numpy()
    active = intervention(log).to_numpy()
    collided = log["min_dist"].to_numpy() < 0
    stats = {
        "collided": bool(collided.any()),
        "collision_speed": float(log["ux"].to_numpy()[collided.argmax()]) if collided.any() else 0.0,
        "min_V": float(np.nanmin(v)) if np.isfinite(v).any() else np.nan,
        "time_V_negative": float(dt[np.nan_to_num(v, nan=np.inf) < 0].sum()),
        "min_distance": float(log["min_dist"].min()),
        "intervention_fraction": float(dt[active].sum() / dt.sum()),
        "mean_lateral_deviation": float(np.mean(np.abs(e_lat))),
        "max_lateral_deviation": float(np.max(np.abs(e_lat))),
        "mean_longitudinal_deviation": float(np.mean(np.abs(e_lon))),
        "peak_steering_rate": float(steer_rate.max()),
        "peak_lateral_accel": float(np.abs(a_lat).max()),
        "lane_excursion": np.nan,
    }
    if road is not None:
        inside = ((log["x"] >= road.weave_start_x) & (log["x"] <= road.weave_end_x)).to_numpy()
        y = log["y"].to_numpy()[inside]
        lo = road.lane_y[0] - 0.5 * road.lane_width
        hi = road.lane_y[-1] + 0.5 * road.lane_width
        stats["lane_excursion"] = float(max(0.0, np.max(y + half_width - hi, initial=0.0),
                                            np.max(lo - (y - half_width), initial=0.0)))
    if "off_road" in log.columns:
        stats["off_road_time"] = float(dt[log["off_road"].to_numpy(dtype=bool)].sum())
    if "control_time" in log.columns:
        ct = log["control_time"].to_numpy(dtype=float)
        stats["control_time_median"] = float(np.median(ct))
        stats["control_time_p99"] = float(np.quantile(ct, 0.99))
    return stats
