"""The console script: --help, --version, and the open-loop drive."""

import subprocess
import sys

import pytest

from weaving_cosim import __version__
from weaving_cosim.cli import main


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out
    assert main([]) == 2
    assert "drive" in capsys.readouterr().out


def test_drive_prints_a_summary_close_to_the_linear_model(capsys):
    assert main(["drive", "--speed", "10", "--steer", "0.01", "--duration", "6"]) == 0
    out = capsys.readouterr().out
    r = float(out.split("r = ")[1].split()[0])
    r_ss = float(out.split("r_ss")[1].split()[0])
    assert r == pytest.approx(r_ss, rel=0.03)


def test_drive_rejects_bad_arguments(capsys):
    assert main(["drive", "--speed", "-3"]) == 1
    assert "--speed must be > 0" in capsys.readouterr().err


def test_console_script_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "weaving_cosim.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and __version__ in out.stdout
