"""Safety statistics on synthetic logs with known answers; bootstrap and paired comparison."""

import numpy as np
import pandas as pd
import pytest

from analysis.safety import run_statistics
from analysis.stats import aggregate, bootstrap_ci, paired_comparison
from weaving_cosim.cosim import WeavingRoad


def synthetic_log(n=501, dt=0.01):
    """Robot 0.5 m left of a straight eastbound plan, 1 m ahead; V dips below zero for 0.5 s."""
    t = np.arange(n) * dt
    ux = 10.0
    log = pd.DataFrame({"t": t, "x": ux * t + 1.0, "y": 0.5, "psi": 0.0, "ux": ux, "uy": 0.0, "r": 0.0,
                        "delta": 0.01 * np.sin(2 * np.pi * t), "ref_x": ux * t, "ref_y": 0.0,
                        "ref_heading": 0.0, "human_x": ux * t, "human_y": 3.5, "human_psi": 0.0, "human_v": ux,
                        "human_V": np.where((t >= 2.0) & (t < 2.5), -0.2, 1.0), "min_dist": 1.5,
                        "ctrl_n_constraint_rows": np.where(t < 1.0, 3, 0), "ctrl_mode": "mpc",
                        "off_road": False, "control_time": 1e-3})
    return log


def test_run_statistics_known_values():
    log = synthetic_log()
    road = WeavingRoad(edge="weave", lane_y=(0.0, 3.5), lane_width=3.5, weave_start_x=-10.0, weave_end_x=100.0)
    s = run_statistics(log, road)
    assert s["mean_lateral_deviation"] == pytest.approx(0.5)
    assert s["mean_longitudinal_deviation"] == pytest.approx(1.0)
    assert s["min_V"] == pytest.approx(-0.2)
    assert s["time_V_negative"] == pytest.approx(0.5, abs=0.011)
    assert s["intervention_fraction"] == pytest.approx(1.0 / 5.0, abs=0.01)
    assert s["peak_steering_rate"] == pytest.approx(0.01 * 2 * np.pi, rel=1e-3)
    assert s["peak_lateral_accel"] == pytest.approx(0.0)
    assert not s["collided"] and s["min_distance"] == 1.5
    assert s["lane_excursion"] == pytest.approx(0.0)  # 0.5 + 0.935 < 1.75 + 3.5 edge
    wide = log.assign(y=-1.5)  # right edge at -1.75: box reaches -2.435
    assert run_statistics(wide, road)["lane_excursion"] == pytest.approx(0.685)
    with pytest.raises(ValueError, match="no column"):
        run_statistics(log.drop(columns=["ref_x"]))


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small = bootstrap_ci(rng.normal(1.0, 1.0, 20))
    large = bootstrap_ci(rng.normal(1.0, 1.0, 2000))
    assert small[1] < small[0] < small[2] and large[1] < 1.0 < large[2]
    assert large[2] - large[1] < small[2] - small[1]
    assert np.isnan(bootstrap_ci([np.nan])[0])


def test_aggregate_and_paired_comparison():
    summary = pd.DataFrame({"controller": ["tracking", "safe"] * 3, "seed": [1, 1, 2, 2, 3, 3],
                            "min_V": [-0.5, 0.1, -0.3, 0.2, -0.4, 0.3], "collided": [True, False] * 3})
    agg = aggregate(summary, ["controller"], ["min_V", "collided"])
    safe = agg.set_index("controller").loc["safe"]
    assert safe["n"] == 3 and safe["min_V"] == pytest.approx(0.2) and safe["collided"] == 0.0
    paired = paired_comparison(summary, "controller", "tracking", ["min_V"], ["seed"])
    assert paired.loc[0, "pairs"] == 3 and paired.loc[0, "min_V_diff"] == pytest.approx(0.6)
    with pytest.raises(ValueError, match="no run has"):
        paired_comparison(summary, "controller", "switching", ["min_V"], ["seed"])
