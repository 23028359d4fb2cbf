"""One cache-directory rule: ``hji build --cache-dir X`` writes the file that ``run --cache-dir X`` reads;
the environment variable and the default (the repository's hji_cache/, whatever the working directory)."""

import dataclasses
from pathlib import Path


from weaving_cosim import cache_dir as rule
from weaving_cosim.cli import main
from weaving_cosim.reachability import build


def test_default_and_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(rule.ENV_VAR, raising=False)
    monkeypatch.chdir(tmp_path)
    repo = Path(__file__).resolve().parents[1]
    assert rule.cache_dir() == repo / "hji_cache" == build.cache_path("coarse").parent
    monkeypatch.setenv(rule.ENV_VAR, str(tmp_path / "env"))
    assert build.cache_path("coarse").parent == tmp_path / "env"
    assert rule.cache_dir(tmp_path / "given") == tmp_path / "given"
    with rule.use_cache_dir(tmp_path / "cli"):
        assert build.cache_path("coarse").parent == tmp_path / "cli"
    assert build.cache_path("coarse").parent == tmp_path / "env"  # restored


def test_hji_build_and_run_use_the_same_file(monkeypatch, tmp_path, capsys):
    monkeypatch.delenv(rule.ENV_VAR, raising=False)
    real_solve = build.solve
    # keep it fast: the coarse preset's cache file, solved to 0.02 s only (the key is the preset's)
    monkeypatch.setattr(build, "solve", lambda grid, dyn, v0, settings, **kw: real_solve(
        grid, dyn, v0, dataclasses.replace(settings, horizon=0.02), **kw))
    folder = tmp_path / "cache"
    assert main(["hji", "build", "--preset", "coarse", "--cache-dir", str(folder)]) == 0
    files = list(folder.glob("coarse-*.npz"))
    assert len(files) == 1 and str(files[0]) in capsys.readouterr().out

    def no_build(*args, **kw):
        raise AssertionError("run did not find the file hji build wrote")

    monkeypatch.setattr(build, "solve", no_build)
    loaded = []
    real_load = build.ValueFunction.load
    monkeypatch.setattr(build.ValueFunction, "load", lambda path, *a, **kw: loaded.append(Path(path)) or real_load(path, *a, **kw))
    scenario = tmp_path / "s.toml"
    scenario.write_text('duration = 0.2\n[sumo]\nnetwork = "merge"\n[robot]\nedge = "in_right"\nlane = 0\n'
                        'position = 250.0\nspeed = 8.0\ngoal_lane = 1\ncontroller = "safe"\n'
                        '[value_function]\npath = "auto:coarse"\n')
    assert main(["run", str(scenario), "--cache-dir", str(folder), "--no-progress"]) == 0
    assert loaded == [files[0]]
    assert rule.ENV_VAR not in __import__("os").environ
