"""Aggregate safety statistics with bootstrap confidence intervals, and paired controller comparisons."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd


def bootstrap_ci(values, n_boot: int = 2000, level: float = 0.95, seed: int = 0,
                 statistic=np.mean) -> tuple[float, float, float]:
    """(statistic, lower, upper): percentile bootstrap over the finite entries of ``values``."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (np.nan, np.nan, np.nan)
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    boots = statistic(x[rng.integers(0, x.size, size=(n_boot, x.size))], axis=1)
    alpha = (1 - level) / 2
    lo, hi = np.quantile(boots, [alpha, 1 - alpha])
    return float(statistic(x)), float(lo), float(hi)


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """(rate, lower, upper): Wilson score interval of a binomial rate (Wilson 1927), which unlike the
    percentile bootstrap does not collapse to zero width at 0 or n successes (0 of 10: [0, 0.28])."""
    from scipy.stats import norm

    if n == 0:
        return (np.nan, np.nan, np.nan)
    z = float(norm.ppf(0.5 + level / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(p), float(max(centre - half, 0.0)), float(min(centre + half, 1.0))


def aggregate(summary: pd.DataFrame, by: Sequence[str], metrics: Sequence[str], n_boot: int = 2000,
              level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """One row per group of ``by``: n, and for each metric its mean with a 95 % interval (columns
    ``<metric>``, ``<metric>_lo``, ``<metric>_hi``): booleans give rates with the Wilson interval, numbers
    the percentile bootstrap."""
    missing = [c for c in [*by, *metrics] if c not in summary.columns]
    if missing:
        raise ValueError(f"summary table has no column(s) {missing}; it has {sorted(summary.columns)}")
    rows = []
    for key, group in summary.groupby(list(by), sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(by, key))
        row["n"] = len(group)
        for m in metrics:
            if group[m].dtype == bool:
                row[m], row[f"{m}_lo"], row[f"{m}_hi"] = wilson_interval(int(group[m].sum()), len(group), level)
            else:
                row[m], row[f"{m}_lo"], row[f"{m}_hi"] = bootstrap_ci(group[m].astype(float), n_boot, level, seed)
        rows.append(row)
    return pd.DataFrame(rows)


def conditional_rate(summary: pd.DataFrame, by: Sequence[str], event: str, given: str,
                     level: float = 0.95) -> pd.DataFrame:
    """Per group of ``by``: ``<given>_n`` (runs where the boolean column ``given`` is True) and the rate of
    ``event`` among them with its Wilson interval (``<event>_given_<given>``, ``_lo``, ``_hi``; NaN for no
    such run); runs where ``given`` is missing (None) count as not given."""
    missing = [c for c in [*by, event, given] if c not in summary.columns]
    if missing:
        raise ValueError(f"summary table has no column(s) {missing}; it has {sorted(summary.columns)}")
    name = f"{event}_given_{given}"
    rows = []
    for key, group in summary.groupby(list(by), sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        chosen = group[group[given].fillna(False).astype(bool)]
        rate = wilson_interval(int(chosen[event].astype(bool).sum()), len(chosen), level)
        rows.append({**dict(zip(by, key)), f"{given}_n": len(chosen),
                     name: rate[0], f"{name}_lo": rate[1], f"{name}_hi": rate[2]})
    return pd.DataFrame(rows)


def paired_comparison(summary: pd.DataFrame, factor: str, baseline: str, metrics: Sequence[str],
                      pair_on: Sequence[str], n_boot: int = 2000, level: float = 0.95,
                      seed: int = 0) -> pd.DataFrame:
    """Per level of ``factor`` other than ``baseline``: mean difference (level - baseline) of each metric
    over runs paired on ``pair_on`` (identical scenario and seed), with a bootstrap CI."""
    missing = [c for c in [factor, *metrics, *pair_on] if c not in summary.columns]
    if missing:
        raise ValueError(f"summary table has no column(s) {missing}; it has {sorted(summary.columns)}")
    if baseline not in set(summary[factor]):
        raise ValueError(f"no run has {factor} = {baseline!r} (levels: {sorted(set(summary[factor]))})")
    base = summary[summary[factor] == baseline].set_index(list(pair_on))
    rows = []
    for level_value in sorted(set(summary[factor]) - {baseline}, key=str):
        other = summary[summary[factor] == level_value].set_index(list(pair_on))
        common = base.index.intersection(other.index)
        row = {factor: level_value, "baseline": baseline, "pairs": len(common)}
        for m in metrics:
            diff = other.loc[common, m].astype(float).to_numpy() - base.loc[common, m].astype(float).to_numpy()
            row[f"{m}_diff"], row[f"{m}_diff_lo"], row[f"{m}_diff_hi"] = bootstrap_ci(diff, n_boot, level, seed)
        rows.append(row)
    return pd.DataFrame(rows)
