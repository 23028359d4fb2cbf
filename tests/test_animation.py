"""``weaving-cosim animate`` on the log of a short real co-simulation (SUMO, the careless-human scenario cut
to 3 s, the analytic value-function stand-in): the file has one frame per ``--every`` seconds of the log; the safety
marker is drawn exactly on the frames whose step the run log's intervention rule flags."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from weaving_cosim.animation import animation_gif_bytes, frame_rows, render_frames, write_animation
from weaving_cosim.cli import main
from weaving_cosim.cosim import run_scenario
from weaving_cosim.runlog import read_log
from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIO = Path(__file__).resolve().parents[1] / "sumo_scenarios" / "scenarios" / "weave_careless.toml"
DURATION = 3.0


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    sc = load_scenario(SCENARIO)
    d = sc.to_dict()
    d["duration"] = DURATION
    d["value_function"].update(path="analytic", eps=0.05)  # the shipped scenario's paper grid takes ~8 min
    out = tmp_path_factory.mktemp("run")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_scenario(scenario_from_dict(d, sc.source), out_dir=out)
    return out, result


def n_frames(path: Path) -> int:
    with Image.open(path) as im:
        return im.n_frames


def test_animate_command_writes_one_frame_per_every_seconds(run_dir, capsys):
    out, result = run_dir
    assert len(result.log) == round(DURATION / 0.01)
    gif = out / "a.gif"
    assert main(["animate", str(out), "--out", str(gif), "--every", "0.5", "--fps", "4",
                 "--network", "weave"]) == 0
    assert n_frames(gif) == round(DURATION / 0.5)  # t = 0, 0.5, ..., 2.5
    assert "6 frames" in capsys.readouterr().out
    # default output and every 0.25 s
    assert main(["animate", str(out), "--every", "0.25"]) == 0
    assert n_frames(out / "animation.gif") == round(DURATION / 0.25)


def test_animate_reads_the_network_of_a_batch_case(run_dir, tmp_path, capsys):
    out, _ = run_dir
    case = tmp_path / "case"
    case.mkdir()
    (case / "log.parquet").write_bytes((out / "log.parquet").read_bytes())
    (case / "case.json").write_text(json.dumps({"scenario": {"sumo": {"network": "weave"}}}))
    assert main(["animate", str(case), "--every", "1.0"]) == 0
    assert "no lane lines" not in capsys.readouterr().err
    assert n_frames(case / "animation.gif") == 3
    (case / "case.json").write_text(json.dumps({"scenario": {"sumo": {"network": "nowhere"}}}))
    assert main(["animate", str(case)]) == 1
    assert "--network must be one of" in capsys.readouterr().err


def test_safety_marker_follows_the_intervention_rule(run_dir):
    _, result = run_dir
    log = result.log.copy()
    rows = frame_rows(log, 0.5)
    log["ctrl_n_constraint_rows"] = 0
    log.loc[rows[2], "ctrl_n_constraint_rows"] = 3  # the HJI constraint active on frame 2's step only
    frames = render_frames(log, result.road, every=0.5)
    red = [int(np.sum((f[..., 0] > 200) & (f[..., 1] < 60) & (f[..., 2] < 60))) for f in frames]
    assert red[2] > 200  # the marker's red box
    assert all(r < 20 for i, r in enumerate(red) if i != 2)


def test_gif_bytes_and_bad_input(run_dir, tmp_path):
    out, result = run_dir
    log = read_log(out)
    data = animation_gif_bytes(log, result.road, every=1.0)
    assert data[:6] == b"GIF89a"
    with pytest.raises(ValueError, match="fps"):
        animation_gif_bytes(log, result.road, fps=0)
    with pytest.raises(ValueError, match="every"):
        render_frames(log, every=-1)
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        write_animation(log, None, tmp_path / "a.avi")
    with pytest.raises(ValueError, match="ref_x"):
        render_frames(log.drop(columns=["ref_x"]))
    assert not (tmp_path / "a.avi").exists()


def synthetic_traffic(log, ahead: float = 10.0, every: float = 0.1):
    """One 4.5 m x 1.8 m car ``ahead`` m in front of the robot at every SUMO step (0.1 s) of ``log``."""
    from weaving_cosim.runlog.traffic import traffic_frame

    rows = log.iloc[frame_rows(log, every)]
    return traffic_frame([(float(r["t"]), "car1", float(r["x"]) + ahead, float(r["y"]), 0.0, 4.5, 1.8)
                          for _, r in rows.iterrows()])


def grey_pixels(frame) -> int:
    """Pixels of the traffic boxes' colour (matplotlib "0.45": RGB 115, 115, 115)."""
    return int(np.sum(np.all(np.abs(frame.astype(int) - 115) <= 6, axis=-1)))


def test_traffic_boxes_are_drawn_from_the_traffic_file(run_dir, tmp_path, capsys):
    out, result = run_dir
    from weaving_cosim.runlog import read_traffic
    from weaving_cosim.runlog.io import write_run

    assert len(result.traffic) == 0 and (out / "traffic.parquet").is_file()  # demand "none": an empty table
    traffic = synthetic_traffic(result.log)
    case = tmp_path / "case"
    write_run(case, result.log, result.summary, traffic)
    assert read_traffic(case).equals(traffic)
    plain = render_frames(result.log, result.road, every=0.5)
    boxed = render_frames(result.log, result.road, every=0.5, traffic=traffic)
    assert len(boxed) == len(plain) == round(DURATION / 0.5)
    assert all(grey_pixels(b) - grey_pixels(p) > 40 for b, p in zip(boxed, plain))  # a box outline per frame
    late = traffic[traffic["t"] < 0.85]  # the last snapshot at 0.8 s: drawn up to 0.9 s (one step old at most)
    frames = render_frames(result.log, result.road, every=0.5, traffic=late)
    assert [grey_pixels(f) - grey_pixels(p) > 40 for f, p in zip(frames, plain)] == [True, True] + [False] * 4
    assert main(["animate", str(case), "--every", "0.5", "--network", "weave"]) == 0
    assert n_frames(case / "animation.gif") == round(DURATION / 0.5)
    assert "30 traffic snapshots" in capsys.readouterr().out


def test_highway_env_renderer_writes_one_frame_per_every_seconds(run_dir, tmp_path, capsys):
    out, result = run_dir
    from weaving_cosim.runlog.io import write_run

    case = tmp_path / "case"
    write_run(case, result.log, result.summary, synthetic_traffic(result.log))
    gif = case / "hw.gif"
    assert main(["animate", str(case), "--renderer", "highway-env", "--network", "weave", "--every", "0.5",
                 "--out", str(gif)]) == 0
    assert n_frames(gif) == round(DURATION / 0.5)
    assert "6 frames" in capsys.readouterr().out
    from weaving_cosim.cosim import build_network, load_network_map
    from weaving_cosim.cosim.highway_render import TRAFFIC_COLOR, render_highway_frames

    netmap = load_network_map(build_network("weave"))
    with_car = render_highway_frames(result.log, netmap, 1.0, synthetic_traffic(result.log))
    without = render_highway_frames(result.log, netmap, 1.0)
    grey = [int(np.sum(np.all(f == TRAFFIC_COLOR, axis=-1))) for f in with_car]
    assert len(with_car) == 3 and all(g > 200 for g in grey)  # 4.5 m x 1.8 m at 11 px/m, less the outline
    assert all(int(np.sum(np.all(f == TRAFFIC_COLOR, axis=-1))) == 0 for f in without)
    assert main(["animate", str(out), "--renderer", "highway-env"]) == 1  # no case.json, no --network
    assert "needs the run's network" in capsys.readouterr().err
    import highway_env

    highway_env.__version__, version = "2.0.0", highway_env.__version__
    try:
        assert main(["animate", str(case), "--renderer", "highway-env", "--network", "weave"]) == 1
    finally:
        highway_env.__version__ = version
    assert "--renderer highway-env supports highway-env 1.12.x; found highway-env 2.0.0" in capsys.readouterr().err
