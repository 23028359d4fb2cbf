"""Intervals of the report's statistics."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest, norm

from analysis.stats import aggregate, conditional_rate, wilson_interval


def test_wilson_interval_at_zero_successes_is_the_closed_form():
    # At k = 0 the score interval's upper end solves p = z^2 (1 - p) / n: p = z^2 / (n + z^2).
    z = norm.ppf(0.975)
    for n in (3, 10, 30):
        rate, lo, hi = wilson_interval(0, n)
        assert rate == 0.0 and lo == pytest.approx(0.0, abs=1e-15)
        assert hi == pytest.approx(z * z / (n + z * z), rel=1e-12)


def test_wilson_interval_agrees_with_scipy():
    for k, n in ((1, 7), (5, 10), (29, 30)):
        ci = binomtest(k, n).proportion_ci(0.95, method="wilson")
        _, lo, hi = wilson_interval(k, n)
        assert (lo, hi) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_aggregate_gives_rates_a_wilson_interval_and_numbers_a_bootstrap():
    df = pd.DataFrame({"controller": ["a"] * 10, "collided": [False] * 10,
                       "min_V": np.linspace(0.0, 1.0, 10)})
    row = aggregate(df, ["controller"], ["collided", "min_V"]).iloc[0]
    assert row["collided"] == 0.0 and row["collided_hi"] > 0.2  # not a zero-width interval
    assert row["min_V_lo"] < row["min_V"] < row["min_V_hi"]


def test_conditional_rate_counts_only_the_runs_given_and_gives_the_wilson_interval():
    summary = pd.DataFrame({"controller": ["a"] * 5 + ["b"] * 3,
                            "collided": [True, True, False, True, False, True, False, False],
                            "safe_start": [True, False, True, None, True, False, False, None]})
    out = conditional_rate(summary, ["controller"], "collided", "safe_start").set_index("controller")
    # a: safe starts are runs 0, 2, 4 with one collision; b: none
    assert out.loc["a", "safe_start_n"] == 3
    assert out.loc["a", "collided_given_safe_start"] == pytest.approx(1 / 3)
    assert (out.loc["a", "collided_given_safe_start_lo"], out.loc["a", "collided_given_safe_start_hi"]) == \
        pytest.approx(wilson_interval(1, 3)[1:])
    assert out.loc["b", "safe_start_n"] == 0 and np.isnan(out.loc["b", "collided_given_safe_start"])
    with pytest.raises(ValueError, match="no column"):
        conditional_rate(summary, ["controller"], "collided", "V0_above_eps")
