"""Per-pair statistics (``analysis.pairs``) on a log with known answers."""

import numpy as np
import pandas as pd
import pytest

from analysis.pairs import TRAFFIC, active_fraction, pair_statistics, pairs_table


def log():
    n = 10
    d = {"t": np.arange(n) * 0.01}
    for hid, dist, v in (("a", [1.0] * 9 + [-0.2], np.linspace(2.0, -0.5, n)), ("b", [2.0] * n, [np.inf] * 5 + [0.3] * 5)):
        d.update({f"{hid}_x": 0.0, f"{hid}_y": 0.0, f"{hid}_psi": 0.0, f"{hid}_v": 0.0, f"{hid}_dist": dist, f"{hid}_V": v})
    d["pair_active"] = [0, 1, 2, 2, 3, 0, 0, 1, 0, 0]
    d["pair_binding"] = ["", "a", "a", "b", "car7", "", "", "car7", "", ""]
    d["pair_min_id"] = ["a"] * 4 + ["car7"] * 2 + ["a"] * 4
    d["pair_min_V"] = [0.5, 0.4, 0.3, 0.2, 0.15, 0.25, 0.1, 0.0, -0.1, -0.5]
    d["pair_traffic_dist"] = [5.0] * 4 + [-0.1] + [3.0] * 5
    return pd.DataFrame(d)


def test_pair_statistics_known_values():
    st = pair_statistics(log()).set_index("pair")
    assert list(st.index) == ["a", "b", TRAFFIC]
    assert st.loc["a", "collided"] and not st.loc["b", "collided"] and st.loc[TRAFFIC, "collided"]
    assert st.loc["a", "min_V"] == pytest.approx(-0.5) and st.loc["b", "min_V"] == pytest.approx(0.3)
    assert st.loc[TRAFFIC, "min_V"] == pytest.approx(0.15)  # pair_min_V where a traffic car was the least
    assert st.loc["a", "bound_fraction"] == pytest.approx(0.2) and st.loc[TRAFFIC, "bound_fraction"] == pytest.approx(0.2)
    assert active_fraction(log()) == pytest.approx(0.3)


def test_pairs_table_aggregates_runs():
    per_run = pd.concat([pair_statistics(log()).assign(controller=c, active2_fraction=0.3) for c in ("x", "x", "y")])
    t = pairs_table(per_run, ["controller"]).set_index(["controller", "pair"])
    assert t.loc[("x", "a"), "n"] == 2 and t.loc[("x", "a"), "collisions"] == 2
    assert t.loc[("x", "b"), "collision_rate"] == 0.0 and t.loc[("x", "b"), "collision_rate_hi"] > 0
    assert t.loc[("y", "a"), "worst_min_V"] == pytest.approx(-0.5)


def test_log_without_pair_columns_is_refused():
    with pytest.raises(ValueError, match="no pair columns"):
        pair_statistics(log().drop(columns=["pair_active"]))
