"""``weaving-cosim hji build|info|plot``."""

import numpy as np

from weaving_cosim.cli import main
from weaving_cosim.reachability import ValueFunction


def test_build_info_plot(tmp_path, capsys):
    cache = tmp_path / "cache"
    args = ["hji", "build", "--shape", "5,5,5,3,3,3,3", "--horizon", "0.05", "--order", "1", "--cache-dir", str(cache)]
    assert main(args) == 0
    files = list(cache.glob("custom-*.npz"))
    assert len(files) == 1
    out = capsys.readouterr().out
    assert "building" in out and str(files[0]) in out
    assert main(args) == 0 and "cached" in capsys.readouterr().out
    vf = ValueFunction.load(files[0])
    assert vf.grid.shape == (5, 5, 5, 3, 3, 3, 3) and vf.metadata["solver"]["space_order"] == 1
    assert main(["hji", "info", str(files[0])]) == 0
    info = capsys.readouterr().out
    assert "space order 1" in info and "x_rel" in info and "converged" in info and "y >= 0 half" in info
    png = tmp_path / "slices.png"
    assert main(["hji", "plot", str(files[0]), "--out", str(png), "--vh", "6,8"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.isfinite(vf.values).all()


def test_user_errors_exit_1(tmp_path, capsys):
    assert main(["hji", "build", "--preset", "huge", "--cache-dir", str(tmp_path)]) == 1
    assert "--preset must be one of" in capsys.readouterr().err
    assert main(["hji", "build", "--shape", "5,5,x", "--cache-dir", str(tmp_path)]) == 1
    assert main(["hji", "build", "--shape", "5,5,5", "--cache-dir", str(tmp_path)]) == 1
    assert "7 sizes" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    assert main(["hji", "info", str(bad)]) == 1
    assert "bad.npz" in capsys.readouterr().err
    assert main(["hji", "info", str(tmp_path / "none.npz")]) == 1


def test_band_set_build_one_task_and_file_per_band(tmp_path, capsys, monkeypatch):
    from weaving_cosim.reachability import bands
    from weaving_cosim.reachability.solver import SolverSettings

    tiny = bands.band_set("bands-tiny", bands.BandResolution(
        10.0, (5, 5, 3, 3, 3, 3), SolverSettings(horizon=0.05, tol=None, space_order=1, time_order=1)))
    monkeypatch.setitem(bands.BAND_SETS, "bands-tiny", tiny)
    args = ["hji", "build", "--preset", "bands-tiny", "--cache-dir", str(tmp_path)]
    assert main(args) == 0
    files = sorted(tmp_path.glob("bands-tiny-*.npz"))
    assert [f.name.rsplit("-", 1)[0] for f in files] == [f"bands-tiny-{b.label}" for b in
                                                          sorted(tiny.bands, key=lambda b: f"bands-tiny-{b.label}")]
    err = capsys.readouterr().err
    assert all(f"band {b.label} m/s" in err for b in tiny.bands) and err.count("built in") == 4
    assert main(args) == 0 and capsys.readouterr().err.count("cached in") == 4
    assert main(args + ["--horizon", "3"]) == 1
    assert "fixes its solver settings" in capsys.readouterr().err
    assert main(["hji", "build", "--preset", "bands-huge", "--cache-dir", str(tmp_path)]) == 1
    assert "bands-cheap" in capsys.readouterr().err
