"""Writing and reading a run's files: ``log.parquet``, ``traffic.parquet`` (``traffic``) and ``summary.json``
(``weaving_cosim.atomic``)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..atomic import atomic_write_json, atomic_write_parquet
from .traffic import TRAFFIC_FILE, write_traffic

LOG_FILE = "log.parquet"
SUMMARY_FILE = "summary.json"


def write_log(path: str | Path, log: pd.DataFrame) -> Path:
    return atomic_write_parquet(Path(path), log)


def write_summary(path: str | Path, summary: dict, indent: int | None = 1) -> Path:
    return atomic_write_json(Path(path), summary, indent=indent)


def write_run(out_dir: str | Path, log: pd.DataFrame, summary: dict,
              traffic: pd.DataFrame | None = None) -> tuple[Path, Path]:
    """``out_dir/log.parquet``, ``out_dir/traffic.parquet`` (when ``traffic`` is given), then
    ``out_dir/summary.json`` (the summary last: it marks the run done)."""
    out = Path(out_dir)
    log_path = write_log(out / LOG_FILE, log)
    if traffic is not None:
        write_traffic(out / TRAFFIC_FILE, traffic)
    return log_path, write_summary(out / SUMMARY_FILE, summary, indent=2)


def read_log(path: str | Path) -> pd.DataFrame:
    """A run log (a ``log.parquet`` file, or a folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / LOG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"run log {path} does not exist")
    return pd.read_parquet(path)


def read_summary(path: str | Path) -> dict:
    """A run summary (a ``summary.json`` file, or a folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / SUMMARY_FILE
    return json.loads(path.read_text())
