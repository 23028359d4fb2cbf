"""Batch results on disk: one folder per case, written atomically, and a manifest of what is done.

Layout of an output folder::

    sweep.json              the sweep's fingerprint, name and cases (a folder holds one sweep)
    manifest.json           case_id -> {status: done | failed | queued, error, seconds, attempts}
    cases/<case_id>/case.json      the case and its fully resolved scenario
    cases/<case_id>/log.parquet    per-step log
    cases/<case_id>/summary.json   summary row (written last: its presence marks the case done)
    summary.parquet, summary.csv   all summary rows, rebuilt after every batch

Every file is written with ``weaving_cosim.atomic``, so an interrupted batch never leaves a half-written
file under a final name.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.parquet as pq

from ..atomic import atomic_write_bytes, atomic_write_json, atomic_write_parquet
from .sweep import Sweep


class ResultStore:
    """The output folder of one sweep (see the module docstring)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self._lock = threading.Lock()

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    def case_dir(self, case_id: str) -> Path:
        return self.root / "cases" / case_id

    def open_for(self, sweep: Sweep, force: bool = False) -> None:
        """Claim the folder for ``sweep``; refuse a folder holding another sweep's results unless ``force``."""
        meta = self.root / "sweep.json"
        if meta.exists():
            try:
                held = json.loads(meta.read_text())["fingerprint"]
            except (ValueError, KeyError) as exc:
                raise ValueError(f"{meta}: unreadable sweep record ({exc}); pass --force to start over") from None
            if held != sweep.fingerprint() and not force:
                raise ValueError(f"{self.root} holds results of a different sweep (fingerprint {held}, this sweep "
                                 f"{sweep.fingerprint()}); choose another --out or pass --force to overwrite")
            if held != sweep.fingerprint():
                self.manifest_path.unlink(missing_ok=True)
        elif self.root.exists() and any(self.root.iterdir()) and not force:
            raise ValueError(f"{self.root} is not empty and holds no sweep results; choose another --out "
                             f"or pass --force")
        atomic_write_json(meta, {"fingerprint": sweep.fingerprint(), "name": sweep.name, "source": sweep.source,
                                 "cases": [c.to_json() for c in sweep.cases]})

    def manifest(self) -> dict[str, dict]:
        try:
            return json.loads(self.manifest_path.read_text())
        except FileNotFoundError:
            return {}
        except ValueError:
            return {}  # an unreadable manifest is rebuilt from the case folders (``is_done``)

    def update(self, case_id: str, **entry: Any) -> None:
        """Set the manifest entry of ``case_id`` (read-modify-write under a lock, atomic on disk)."""
        with self._lock:
            m = self.manifest()
            m[case_id] = {**m.get(case_id, {}), **entry}
            atomic_write_json(self.manifest_path, m)

    def check_case(self, case_id: str) -> str | None:
        """None if the case's results are complete and readable, else why not."""
        d = self.case_dir(case_id)
        summary = d / "summary.json"
        if not summary.exists():
            return "no summary"
        try:
            json.loads(summary.read_text())
        except ValueError as exc:
            return f"{summary} unreadable: {exc}"
        try:
            pq.read_metadata(d / "log.parquet")
        except Exception as exc:  # pyarrow raises several types for corrupt files
            return f"{d / 'log.parquet'} unreadable: {exc}"
        return None

    def summaries(self, case_ids: list[str]) -> pd.DataFrame:
        rows = [json.loads((self.case_dir(c) / "summary.json").read_text()) for c in case_ids
                if self.check_case(c) is None]
        return pd.DataFrame(rows)

    def write_summary_table(self, df: pd.DataFrame) -> None:
        atomic_write_parquet(self.root / "summary.parquet", df)
        atomic_write_bytes(self.root / "summary.csv", df.to_csv(index=False).encode())

    def read_log(self, case_id: str) -> pd.DataFrame:
        return pd.read_parquet(self.case_dir(case_id) / "log.parquet")
