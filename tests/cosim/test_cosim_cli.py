"""``weaving-cosim run``: summary printed, files written atomically, user errors exit 1 with the message."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from weaving_cosim.cli import main

SCENARIO = """
name = "cli_smoke"
duration = 2.0
[sumo]
network = "merge"
[robot]
edge = "in_right"
lane = 0
position = 250.0
speed = 8.0
goal_lane = 1
controller = "tracking"
[[humans]]
id = "human"
edge = "in_left"
lane = 0
position = 250.0
speed = 8.0
behaviour = "careless"
params = { drift_time = 100.0 }
"""


def test_run_prints_summary_and_writes_outputs(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    for needle in ("scenario cli_smoke (tracking controller): 2.0 s simulated", "collided          no",
                   "min V             n/a", "min distance      1.830 m", "weave completed   no",
                   "real-time factor"):
        assert needle in text
    summary = json.loads((out / "summary.json").read_text())
    log = pd.read_parquet(out / "log.parquet")
    assert summary["steps"] == len(log) == 200 and summary["collided"] is False
    assert {"t", "x", "y", "psi", "delta", "fx", "human_x", "human_V", "min_dist", "pose_error"} <= set(log.columns)
    assert not list(Path(out).glob("*.tmp"))  # no temp files left behind


def test_run_user_errors_exit_1(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIO.replace('edge = "in_right"', 'edge = "in_nowhere"'))
    assert main(["run", str(path), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "edge 'in_nowhere' is not in network" in err and str(path) in err
    assert main(["run", str(path.with_name("none.toml"))]) == 1
    assert "does not exist" in capsys.readouterr().err
    path.write_text(SCENARIO)
    assert main(["run", str(path), "--controller", "safe", "--no-progress"]) == 1
    assert "key 'value_function.path' is empty but robot.controller = 'safe' needs" in capsys.readouterr().err
