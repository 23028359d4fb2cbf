"""The run's traffic file, ``traffic.parquet`` beside ``log.parquet``: the background traffic's boxes in long
format, one row per (SUMO step, vehicle), for figures and animations.

Columns (``TRAFFIC_COLUMNS``): t [s] (the log's clock), id, x, y [m] (box centre), psi [rad CCW from east],
length, width [m].  Rows are written once per SUMO step (``sumo.step_length``, 0.1 s: the traffic is only
known there, and it is the animation's frame period), and only for the vehicles within ``RECORD_RANGE`` of
the robot along x (the animation's default 60 m window shows 21 m behind and 39 m ahead), so the file
stays small (tens of kB for a 20 s run in medium traffic).  The designated humans are in the main log, not
here.  Both backends write it (``cosim.loop``); a run folder without one (older runs) reads as no traffic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..atomic import atomic_write_parquet
from .schema import Column

TRAFFIC_FILE = "traffic.parquet"
TRAFFIC_COLUMNS: tuple[Column, ...] = (
    Column("t", "s", "time since the robot entered (the run log's t)"),
    Column("id", "", "vehicle id (SUMO's, or hw<n> on highway-env)"),
    Column("x", "m", "box centre x"),
    Column("y", "m", "box centre y"),
    Column("psi", "rad", "heading"),
    Column("length", "m", "box length"),
    Column("width", "m", "box width"),
)
RECORD_RANGE = 45.0
"""Traffic whose centre lies within this distance [m] of the robot's along x is recorded."""
_NAMES = [c.name for c in TRAFFIC_COLUMNS]


def traffic_records(t: float, robot_x: float, traffic: np.ndarray, ids: list[str]) -> list[tuple]:
    """Rows (t, id, x, y, psi, length, width) of ``traffic`` ((n, >= 5): x, y, psi, length, width, ...) within
    ``RECORD_RANGE`` of ``robot_x``."""
    return [(float(t), str(vid), *(float(v) for v in row[:5])) for row, vid in zip(traffic, ids)
            if abs(float(row[0]) - robot_x) <= RECORD_RANGE]


def traffic_frame(records: list[tuple]) -> pd.DataFrame:
    """The traffic table of ``records`` (``traffic_records``), with the file's columns and dtypes."""
    df = pd.DataFrame(records, columns=_NAMES)
    return df.astype({n: (str if n == "id" else float) for n in _NAMES})


def write_traffic(path: str | Path, traffic: pd.DataFrame) -> Path:
    """Write the traffic table (``weaving_cosim.atomic``); ValueError naming missing columns."""
    missing = [n for n in _NAMES if n not in traffic.columns]
    if missing:
        raise ValueError(f"traffic table has no column(s) {missing} (runlog.traffic.TRAFFIC_COLUMNS)")
    return atomic_write_parquet(Path(path), traffic[_NAMES])


def read_traffic(path: str | Path) -> pd.DataFrame:
    """The traffic table of a run (a ``traffic.parquet`` file, or a run folder; a folder without one: an
    empty table); ValueError naming the file when its columns are not the schema's."""
    path = Path(path)
    if path.is_dir():
        path = path / TRAFFIC_FILE
        if not path.is_file():
            return traffic_frame([])
    if not path.is_file():
        raise FileNotFoundError(f"traffic file {path} does not exist")
    df = pd.read_parquet(path)
    missing = [n for n in _NAMES if n not in df.columns]
    if missing:
        raise ValueError(f"{path}: no column(s) {missing}; a traffic file needs {_NAMES} (runlog.traffic)")
    return df


def snapshot(traffic: pd.DataFrame, t: float, max_age: float) -> pd.DataFrame:
    """The rows of the latest recorded time <= ``t`` (none if that is more than ``max_age`` [s] before)."""
    if not len(traffic):
        return traffic
    times = np.unique(traffic["t"].to_numpy(dtype=float))
    k = int(np.searchsorted(times, t + 1e-9)) - 1
    if k < 0 or t - times[k] > max_age + 1e-9:
        return traffic.iloc[:0]
    return traffic[traffic["t"].to_numpy(dtype=float) == times[k]]
