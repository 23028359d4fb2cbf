"""Batch runs on the real SUMO: kill and resume, per-case timeout, corrupted results, Dask, report."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from analysis.report import write_report
from weaving_cosim.batch import load_sweep, run_batch
from weaving_cosim.batch.store import ResultStore

DATA = Path(__file__).resolve().parents[1] / "data"
# Columns that depend on wall-clock time, not on (scenario, seed).
HUMAN = "human"
TIMING = ("real_time_factor", "wall_time", "time_", "control_time")


def make_sweep(tmp_path: Path, seeds: int = 4, controllers=("tracking",), duration: float = 4.0) -> Path:
    path = tmp_path / "sweep.toml"
    ctrl = ", ".join(f'"{c}"' for c in controllers)
    path.write_text(f'name = "t"\nbase = "{DATA / "batch_base.toml"}"\nseeds = {{ start = 1, count = {seeds} }}\n'
                    f'[parameters]\n"robot.controller" = [{ctrl}]\n"duration" = [{duration}]\n')
    return path


def deterministic(summary: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in summary.columns if not c.startswith(TIMING)]
    return summary[cols].sort_values("case_id").reset_index(drop=True)


def test_killed_batch_resumes_to_the_full_result_set(tmp_path):
    sweep_path, out = make_sweep(tmp_path, seeds=4, duration=6.0), tmp_path / "out"
    cmd = [sys.executable, "-m", "weaving_cosim.cli", "batch", str(sweep_path), "--out", str(out),
           "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    try:
        while time.time() < deadline:  # wait for one finished case and one running
            manifest = json.loads((out / "manifest.json").read_text()) if (out / "manifest.json").exists() else {}
            done = [k for k, v in manifest.items() if v.get("status") == "done"]
            running = [k for k, v in manifest.items() if v.get("status") == "running"]
            if done and running:
                break
            assert proc.poll() is None, "batch ended before it could be killed"
            time.sleep(0.1)
        else:
            pytest.fail("no case finished within 120 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    time.sleep(0.5)
    sweep = load_sweep(sweep_path)
    result = run_batch(sweep, out, workers=2, progress=False)
    assert result.failed == {}
    assert 1 <= result.skipped < 4 and result.ran == 4 - result.skipped
    assert sorted(result.summary["case_id"]) == sorted(c.case_id for c in sweep.cases)
    on_disk = pd.read_parquet(out / "summary.parquet")
    assert len(on_disk) == 4 and on_disk["case_id"].is_unique
    assert not list(out.rglob("*.tmp")), "an interrupted write left a temporary file"
    # Nothing left to do: a third run runs no case.
    again = run_batch(sweep, out, workers=2, progress=False)
    assert again.ran == 0 and again.skipped == 4


def test_timeout_is_recorded_as_failure_then_corrupted_log_is_rerun(tmp_path):
    # 30 s of driving, about 2 s of wall time: a 4 s case started warm (fork server) can finish inside 0.3 s
    sweep = load_sweep(make_sweep(tmp_path, seeds=2, duration=30.0))
    out = tmp_path / "out"
    first = run_batch(sweep, out, workers=2, timeout=0.3, progress=False)
    assert len(first.failed) == 2 and all("timed out" in e for e in first.failed.values())
    manifest = json.loads((out / "manifest.json").read_text())
    assert {v["status"] for v in manifest.values()} == {"failed"}
    second = run_batch(sweep, out, workers=2, progress=False)
    assert second.ran == 2 and not second.failed and len(second.summary) == 2
    victim = sweep.cases[0].case_id
    log = out / "cases" / victim / "log.parquet"
    log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    third = run_batch(sweep, out, workers=2, progress=False)
    assert third.ran == 1 and third.skipped == 1 and not third.failed
    assert len(pd.read_parquet(log)) > 0
    pd.testing.assert_frame_equal(deterministic(third.summary), deterministic(second.summary))


def test_folder_of_another_sweep_is_refused_unless_forced(tmp_path):
    out = tmp_path / "out"
    run_batch(load_sweep(make_sweep(tmp_path, seeds=1, duration=1.0)), out, progress=False)
    other = load_sweep(make_sweep(tmp_path, seeds=1, duration=2.0))
    with pytest.raises(ValueError, match="different sweep"):
        run_batch(other, out, progress=False)
    assert run_batch(other, out, force=True, progress=False).ran == 1


def test_dask_process_cluster_gives_the_same_summary_as_local_workers(tmp_path):
    """Two worker processes (as on a real cluster: each imports the package and runs its own libsumo).
    dask is in the ``test`` extra, so a missing dask fails here instead of skipping."""
    from dask import distributed

    sweep = load_sweep(make_sweep(tmp_path, seeds=2))
    local = run_batch(sweep, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_batch(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert not local.failed and not remote.failed
    pd.testing.assert_frame_equal(deterministic(local.summary), deterministic(remote.summary))


def test_report_has_tables_figures_and_the_paired_comparison(tmp_path, coarse):
    """Tracking-only and MPC+HJI (the solved coarse V) on the same two seeds: the page renders the paired
    comparison, and its mean min-distance difference is the one recomputed from the summary (per seed,
    MPC+HJI minus tracking-only, averaged)."""
    vf_path, _ = coarse
    sweep_path = make_sweep(tmp_path, seeds=2, controllers=("tracking", "safe"))
    sweep_path.write_text(sweep_path.read_text() + f'"value_function.path" = ["{vf_path}"]\n')
    out = tmp_path / "out"
    result = run_batch(load_sweep(sweep_path), out, progress=False)
    assert not result.failed
    page = write_report(out).read_text()
    assert page.count("data:image/png;base64,") == 3
    assert "The answer" in page and "All statistics by controller" in page and "tracking-only MPC" in page
    assert page.count("data:image/gif;base64,") == 2  # the showcase case animated per controller
    answer = page.split("The answer")[1].split("<h2>")[0]
    collided = int(result.summary.loc[result.summary["controller"] == "tracking", "collided"].sum())
    assert f"tracking-only MPC {collided} of 2 runs" in answer
    table = pd.read_csv(out / "tables" / "by_controller.csv")
    assert table["n"].tolist() == [2, 2] and "min_distance_lo" in table.columns
    summary = result.summary.set_index(["controller", "seed"])["min_distance"]
    expected = float((summary["safe"] - summary["tracking"]).mean())
    paired = pd.read_csv(out / "tables" / "paired.csv")
    assert paired["controller"].tolist() == ["safe"] and paired.loc[0, "pairs"] == 2
    assert paired.loc[0, "min_distance_diff"] == pytest.approx(expected, abs=1e-9)
    section = page.split("Paired comparison against tracking-only MPC")[1].split("<h2>")[0]
    assert "<td>safe</td>" in section and f"<td>{expected:.3g}</td>" in section
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == [
        "distributions.png", "time_lapse.png", "v_over_time.png"]
    assert sorted(p.name for p in (out / "figures").glob("*.gif")) == ["animation_safe.gif", "animation_tracking.gif"]
    # per-pair statistics: one row per controller and pair (the human, the traffic lumped), collisions
    # recomputed from the logs' own box distances
    pairs = pd.read_csv(out / "tables" / "pairs.csv")
    assert "<h2>Pairs</h2>" in page and set(pairs["pair"]) == {HUMAN, "traffic"}
    store = ResultStore(out)
    for controller, group in result.summary.groupby("controller"):
        hits = sum(bool((store.read_log(c)[f"{HUMAN}_dist"] < 0).any()) for c in group["case_id"])
        row = pairs[(pairs["controller"] == controller) & (pairs["pair"] == HUMAN)].iloc[0]
        assert row["n"] == 2 and row["collisions"] == hits


def test_missing_value_function_fails_before_any_case_runs(tmp_path):
    sweep = load_sweep(make_sweep(tmp_path, seeds=1, controllers=("tracking", "safe")))
    with pytest.raises(ValueError, match="value_function.path"):
        run_batch(sweep, tmp_path / "out", progress=False)
    assert not list((tmp_path / "out").glob("cases/*/summary.json"))


def test_crashing_case_is_recorded_with_its_error_and_the_batch_goes_on(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{DATA / "batch_base.toml"}"\n[parameters]\n"robot.position" = [240.0, 99999.0]\n'
                    '"duration" = [1.0]\n')
    sweep = load_sweep(path)
    result = run_batch(sweep, tmp_path / "out", workers=2, progress=False)
    assert len(result.summary) == 1 and len(result.failed) == 1
    (error,) = result.failed.values()
    assert "exit code 1" in error and "off lane" in error
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert sorted(v["status"] for v in manifest.values()) == ["done", "failed"]
