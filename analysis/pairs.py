"""Per-pair statistics of co-simulation logs (every car is a pair, ``weaving_cosim.reachability.pairs``).

Per run and pair (each designated human, and the traffic lumped as one pair ``TRAFFIC``): collided (a step
with the robot's box overlapping it: ``<id>_dist`` < 0, traffic ``pair_traffic_dist`` < 0), min_V (``<id>_V``;
traffic: ``pair_min_V`` on the steps where a traffic car was the least-V pair), min_distance [m] and
bound_fraction (steps on which it was the binding pair, ``pair_binding``).  Per run: active2_fraction, the
steps with two or more pairs holding HJI rows (``pair_active`` >= 2).  Over a batch (``pairs_table``): per
controller, sweep factor and pair, the runs, collisions, the collision rate with its Wilson interval, mean
and worst min V, mean bound fraction and mean active2_fraction.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from weaving_cosim.runlog.schema import human_column, human_ids

from .stats import wilson_interval

TRAFFIC = "traffic"
"""The pair name of the SUMO background traffic (all traffic cars together)."""
PAIR_COLUMNS = ("pair_active", "pair_binding", "pair_min_V", "pair_min_id", "pair_traffic_dist")


def has_pairs(log: pd.DataFrame) -> bool:
    """Whether ``log`` carries the ``pair_*`` columns (``weaving_cosim.runlog.schema``)."""
    return all(c in log.columns for c in PAIR_COLUMNS)


def _min(series: pd.Series) -> float:
    x = series.to_numpy(dtype=float)
    x = x[~np.isnan(x)]
    return float(x.min()) if x.size else np.nan


def pair_statistics(log: pd.DataFrame) -> pd.DataFrame:
    """One row per pair of the run (module docstring): pair, collided, min_V, min_distance, bound_fraction."""
    if not has_pairs(log):
        raise ValueError(f"log has no pair columns {list(PAIR_COLUMNS)}: it predates the pairs layer or is not a "
                         "weaving_cosim run log")
    ids = human_ids(log)
    binding = log["pair_binding"].astype(str)
    rows = []
    for hid in ids:
        dist = log[human_column(hid, "dist")]
        rows.append({"pair": hid, "collided": bool((dist < 0).any()), "min_V": _min(log[human_column(hid, "V")]),
                     "min_distance": _min(dist), "bound_fraction": float((binding == hid).mean())})
    traffic_min = ~log["pair_min_id"].isin(ids) & (log["pair_min_id"] != "")
    dist = log["pair_traffic_dist"]
    rows.append({"pair": TRAFFIC, "collided": bool((dist < 0).any()),
                 "min_V": _min(log.loc[traffic_min, "pair_min_V"]), "min_distance": _min(dist),
                 "bound_fraction": float((~binding.isin(ids) & (binding != "")).mean())})
    return pd.DataFrame(rows)


def active_fraction(log: pd.DataFrame, at_least: int = 2) -> float:
    """Fraction of steps with at least ``at_least`` pairs holding HJI rows."""
    return float((log["pair_active"] >= at_least).mean()) if len(log) else np.nan


def run_pairs(logs: dict, summary: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per-pair rows of every run: ``logs`` case_id -> log, ``summary`` with ``case_id`` and the ``by`` columns."""
    parts = []
    for _, row in summary.iterrows():
        log = logs.get(row["case_id"])
        if log is None or not has_pairs(log):
            continue
        stats = pair_statistics(log).assign(case_id=row["case_id"], active2_fraction=active_fraction(log))
        parts.append(stats.assign(**{c: row[c] for c in by}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def pairs_table(per_run: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per ``by`` group and pair: n, collisions, collision_rate (_lo, _hi: Wilson 95 %), mean_min_V,
    worst_min_V, bound_fraction, active2_fraction (means over runs)."""
    if per_run.empty:
        return pd.DataFrame()
    rows = []
    for key, g in per_run.groupby([*by, "pair"], sort=True, dropna=False):
        n, hits = len(g), int(g["collided"].sum())
        rate, lo, hi = wilson_interval(hits, n)
        finite = g["min_V"].replace([np.inf, -np.inf], np.nan)
        rows.append({**dict(zip([*by, "pair"], key if isinstance(key, tuple) else (key,))), "n": n,
                     "collisions": hits, "collision_rate": rate, "collision_rate_lo": lo, "collision_rate_hi": hi,
                     "mean_min_V": float(finite.mean()), "worst_min_V": float(finite.min()),
                     "bound_fraction": float(g["bound_fraction"].mean()),
                     "active2_fraction": float(g["active2_fraction"].mean())})
    return pd.DataFrame(rows)
