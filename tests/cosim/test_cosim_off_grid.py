"""Off-grid states in the SUMO co-simulation (``reachability.off_grid``): the run log's ``<id>_grid`` column,
the summary's clamped/unverified step counts, ``run``'s warning, and the ``value_function.out_of_grid`` key.
Short runs (2-3 s) on the merge network with the solver-built coarse value function (``conftest.py``)."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from weaving_cosim.cli import main
from weaving_cosim.cosim import run_scenario
from weaving_cosim.scenario import scenario_from_dict


def scenario(vf_path, *, robot_speed=8.0, human=None, out_of_grid=None, duration=3.0) -> dict:
    vf = {"path": str(vf_path), "eps": 0.71}
    if out_of_grid is not None:
        vf["out_of_grid"] = out_of_grid
    return {"name": "off_grid", "duration": duration, "sumo": {"network": "merge"},
            "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": robot_speed, "goal_lane": 1,
                      "controller": "safe", "lane_change_start": 200.0},
            "value_function": vf,
            "humans": [{"id": "human", "edge": "in_right", "lane": 0, "position": 268.0, "speed": 0.5,
                        "behaviour": "careless", "params": {"drift_time": 100.0}, **(human or {})}]}


def run(d: dict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_scenario(scenario_from_dict(d))


def test_crawling_car_ahead_is_clamped_never_a_silent_inf(coarse):
    """A car crawling at 0.5 m/s (below V's 1 m/s face) 18 m ahead in the robot's lane: every step with the
    pair within the grid's position extent reads a finite V, flagged "clamped"; the constraint brakes the
    robot.  With the paper's "inf" policy the same steps read +inf: the classification still shows them."""
    path, _ = coarse
    res = run(scenario(path))
    log, s = res.log, res.summary
    grid = log["human_grid"]
    assert set(grid) <= {"far", "clamped"} and (grid == "clamped").any()
    assert np.isfinite(log.loc[grid == "clamped", "human_V"]).all()
    far = log.loc[grid == "far", "human_V"]  # beyond the x extent: V at the face plus the distance beyond it
    assert np.isfinite(far).all() and (far.diff().dropna() <= 1e-9).all()  # closing in: V falls, never +inf
    assert s["clamped_steps"] == int((grid == "clamped").sum()) and s["unverified_steps"] == 0
    assert s["min_V"] is not None and s["min_V"] < 0.71
    assert log["ctrl_n_constraint_rows"].gt(0).any() and log["ux"].iloc[-1] < 4.0  # braked
    inf = run(scenario(path, out_of_grid="inf"))
    assert (inf.log["human_grid"] == "clamped").any()
    assert np.isinf(inf.log["human_V"]).all() and inf.summary["min_V"] is None  # what "inf" does: no constraint
    assert not inf.log["ctrl_n_constraint_rows"].gt(0).any()


def test_run_warns_about_unverified_steps(coarse, tmp_path, capsys):
    """Robot at 15 m/s (3 m/s beyond V's 12 m/s Ux face, more than one 2.75 m/s spacing) with a human beside
    (``max_speed`` 15 m/s, above V's v_H axis: one warning): unverified, the fallback applied on every such
    step, counted, and ``run`` prints a warning."""
    path, _ = coarse
    d = scenario(path, robot_speed=15.0, human={"edge": "in_left", "position": 252.0, "speed": 15.0,
                                                "max_speed": 15.0}, duration=1.0)
    toml = tmp_path / "fast.toml"
    toml.write_text(_toml(d))
    out = tmp_path / "out"
    with pytest.warns(UserWarning) as record:
        assert main(["run", str(toml), "--out", str(out), "--no-progress"]) == 0
    above = [w for w in record if "humans.0.max_speed" in str(w.message)]
    assert len(above) == 1 and "above the value function's v_H axis (up to 12 m/s)" in str(above[0].message)
    captured = capsys.readouterr()
    assert "WARNING: on " in captured.err and "unverified" in captured.err
    log = pd.read_parquet(out / "log.parquet")
    unverified = log["human_grid"] == "unverified"
    assert unverified.any()
    assert (log.loc[unverified, "ctrl_mode"] == "unverified-avoid").all()
    assert log["ctrl_unverified_count"].iloc[-1] == int(unverified.sum())


def test_out_of_grid_key_is_validated():
    d = scenario("x.npz", out_of_grid="never")
    with pytest.raises(ValueError, match=r"key 'value_function.out_of_grid' must be one of 'conservative', 'inf', "
                                         r"'clamp', got 'never'"):
        scenario_from_dict(d, "s.toml")
    assert scenario_from_dict(scenario("x.npz")).value_function.out_of_grid == "conservative"


def _toml(d: dict) -> str:
    def value(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in d.items() if not isinstance(v, (dict, list))]
    for table in ("sumo", "robot", "value_function"):
        lines += [f"[{table}]"] + [f"{k} = {value(v)}" for k, v in d[table].items()]
    for h in d["humans"]:
        lines += ["[[humans]]"] + [f"{k} = {value(v)}" for k, v in h.items()]
    return "\n".join(lines) + "\n"
