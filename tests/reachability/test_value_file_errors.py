"""Bad value-function files: every error names the file; ``hji info`` verifies; ``hji build`` on a broken
cache says how to rebuild (issue 12, item 6)."""

import json

import numpy as np
import pytest

from weaving_cosim.cli import main
from weaving_cosim.reachability import ValueFunction, cache_path
from weaving_cosim.reachability.cache_file import FORMAT, VERSION, checksum, read_value_file, write_value_file
from weaving_cosim.reachability.grid import Grid
from weaving_cosim.reachability.vehicle_game import VehicleGame
from weaving_cosim.reachability.solver import SolverSettings

GRID = Grid((-2.0, 0.0, -1.0), (2.0, 3.0, 1.0), (9, 7, 5), names=("a", "b", "c"))
META = {"grid": GRID.to_dict(), "dynamics": {"name": "test"}}


def raw_value_file(path, values, meta):
    """A file with a valid format and checksum whatever its content (``write_value_file`` refuses NaN)."""
    text = json.dumps({"format": FORMAT, "version": VERSION, **meta}, sort_keys=True)
    values = np.ascontiguousarray(values, dtype=np.float32)
    with open(path, "wb") as fh:
        np.savez(fh, values=values, meta=np.frombuffer(text.encode(), dtype=np.uint8),
                 checksum=np.frombuffer(checksum(text, values).encode(), dtype=np.uint8))
    return path


@pytest.mark.parametrize("content, what", [
    (b"x_rel,y_rel,V\n0,0,1.5\n", "not an .npz archive"),
    (b"", "empty"),
    (None, "an .npy array"),
])
def test_not_a_value_file_is_named_without_numpy_advice(tmp_path, content, what):
    path = tmp_path / "v.npz"
    if content is None:
        np.save(path.with_suffix(".npy"), np.zeros(3))
        path.with_suffix(".npy").rename(path)
    else:
        path.write_bytes(content)
    with pytest.raises(ValueError) as exc:
        ValueFunction.load(path)
    assert str(path) in str(exc.value) and what in str(exc.value)
    assert "pickle" not in str(exc.value)


def test_nan_values_are_refused_naming_the_file(tmp_path):
    values = np.zeros(GRID.shape, np.float32)
    values[1, 2, 3] = np.nan
    path = raw_value_file(tmp_path / "nan.npz", values, META)
    with pytest.raises(ValueError, match=f"{path} holds 1 NaN or inf"):
        ValueFunction.load(path)
    with pytest.raises(ValueError, match=str(path)):
        read_value_file(path)


def test_dimension_is_checked_against_what_the_caller_needs(tmp_path):
    path = write_value_file(tmp_path / "v3.npz", np.zeros(GRID.shape, np.float32), META)
    assert ValueFunction.load(path, ndim=3).grid == GRID
    with pytest.raises(ValueError) as exc:
        ValueFunction.load(path, ndim=7)
    assert str(path) in str(exc.value) and "3-D" in str(exc.value) and "7-D" in str(exc.value)


def test_unreadable_model_in_valid_file_is_named(tmp_path):
    path = raw_value_file(tmp_path / "g.npz", np.zeros(GRID.shape, np.float32),
                          {"grid": {**GRID.to_dict(), "lo": "nope"}, "dynamics": {"name": "test"}})
    with pytest.raises(ValueError, match=f"{path}"):
        ValueFunction.load(path)
    bad_params = raw_value_file(tmp_path / "p.npz", np.zeros(GRID.shape, np.float32),
                                {"grid": GRID.to_dict(), "dynamics": {"params": {"colour": 1}}})
    with pytest.raises(ValueError, match=f"{bad_params}: unreadable grid or model"):
        ValueFunction.load(bad_params)


def test_hji_info_runs_the_same_verification(tmp_path, capsys):
    good = write_value_file(tmp_path / "good.npz", np.ones(GRID.shape, np.float32), META)
    assert main(["hji", "info", str(good)]) == 0
    assert "verified (3-D)" in capsys.readouterr().out
    assert main(["hji", "info", str(good), "--ndim", "7"]) == 1
    err = capsys.readouterr().err
    assert str(good) in err and "7-D one is needed" in err
    values = np.ones(GRID.shape, np.float32)
    values[0, 0, 0] = np.inf
    bad = raw_value_file(tmp_path / "inf.npz", values, META)
    assert main(["hji", "info", str(bad)]) == 1
    assert f"{bad} holds 1 NaN or inf" in capsys.readouterr().err
    assert main(["hji", "plot", str(good)]) == 1
    assert str(good) in capsys.readouterr().err


def test_hji_build_on_a_broken_cache_says_to_pass_force(tmp_path, capsys):
    shape, settings = (5, 5, 5, 3, 3, 3, 3), SolverSettings(space_order=1, time_order=1, horizon=0.05)
    path = cache_path(shape, VehicleGame(), settings, tmp_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"PK\x03\x04 truncated")
    args = ["hji", "build", "--shape", ",".join(map(str, shape)), "--horizon", "0.05", "--order", "1",
            "--cache-dir", str(tmp_path)]
    assert main(args) == 1
    captured = capsys.readouterr()
    assert "cached" not in captured.out
    assert str(path) in captured.err and "--force" in captured.err and "delete the file" in captured.err
