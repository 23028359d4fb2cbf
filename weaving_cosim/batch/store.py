"""Batch results on disk: one folder per case, written atomically, and a manifest of what is done.

Layout of an output folder::

    batch.lock              held by the running batch (``lock``; pid and host inside)
    sweep.json              the sweep's fingerprint, name and cases (a folder holds one sweep)
    manifest.json           case_id -> {status, error, seconds, attempts[, pid, host]}
    cases/<case_id>/case.lock      held while the case runs (by the runner and its worker process)
    cases/<case_id>/case.json      the case and its fully resolved scenario
    cases/<case_id>/log.parquet    per-step log
    cases/<case_id>/summary.json   summary row (written last: its presence marks the case done)
    cases/<case_id>/stderr.txt     the worker's error output
    summary.parquet, summary.csv   all summary rows, written when a batch ends (absent while one runs)

Manifest states: ``queued`` (submitted), ``running`` (worker ``pid`` on ``host``), ``done``, ``failed``
(``error`` says why), ``interrupted`` (the batch stopped before the case ended).  A new batch on the folder
holds its lock, so no earlier runner is alive: it rechecks every ``queued`` / ``running`` entry against
the case folder (``done`` if the results are complete, else ``interrupted``) and reruns what is not done.

Every file is written with ``weaving_cosim.atomic``, so an interrupted batch never leaves a half-written
file under a final name; temporaries left by a SIGKILL are removed by the next batch, under the locks.
"""

from __future__ import annotations

import json
import shutil
import socket
import threading
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.parquet as pq

from ..atomic import TMP_SUFFIX, atomic_write_bytes, atomic_write_json, atomic_write_parquet
from .lock import FileLock, LockedError
from .sweep import Sweep

UNFINISHED = ("queued", "running")
"""Manifest states of a case that a live batch is working on (stale once that batch is gone)."""
SUMMARY_FILES = ("summary.parquet", "summary.csv")


def remove_temporaries(folder: Path) -> list[Path]:
    """Delete the in-flight files of ``weaving_cosim.atomic`` (``.<name>.<random>.tmp``) in ``folder``;
    only call it while holding the folder's lock (no write can be in flight)."""
    found = sorted(Path(folder).glob(f".*{TMP_SUFFIX}"))
    for p in found:
        p.unlink(missing_ok=True)
    return found


def case_lock(d: Path) -> FileLock:
    """The lock of case folder ``d`` (held while the case runs)."""
    return FileLock(d / "case.lock", f"case folder {d}")


def check_case_dir(d: Path) -> str | None:
    """None if the case folder's results are complete and readable, else why not."""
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


def discard_results(d: Path) -> None:
    """Remove case folder ``d``'s results, the summary (which marks them complete, ``check_case_dir``) first."""
    for name in ("summary.json", "log.parquet"):
        (d / name).unlink(missing_ok=True)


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

    def lock(self) -> FileLock:
        """The folder's batch lock (take it with ``acquire``; ``LockedError`` names a live holder)."""
        return FileLock(self.root / "batch.lock", f"batch folder {self.root}")

    def case_lock(self, case_id: str) -> FileLock:
        return case_lock(self.case_dir(case_id))

    def open_for(self, sweep: Sweep, force: bool = False) -> None:
        """Claim the folder for ``sweep`` (call it holding ``lock()``); refuse a folder holding another sweep's
        results unless ``force``, which deletes them.  Removes leftovers of a killed batch: temporaries,
        the summary table of an earlier batch (rewritten when this one ends), stale case locks."""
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
                shutil.rmtree(self.root / "cases", ignore_errors=True)
        elif self.root.exists() and any(p.name != "batch.lock" for p in self.root.iterdir()) and not force:
            raise ValueError(f"{self.root} is not empty and holds no sweep results; choose another --out "
                             f"or pass --force")
        remove_temporaries(self.root)
        for name in SUMMARY_FILES:
            (self.root / name).unlink(missing_ok=True)
        atomic_write_json(meta, {"fingerprint": sweep.fingerprint(), "name": sweep.name, "source": sweep.source,
                                 "cases": [c.to_json() for c in sweep.cases]})
        for d in sorted((self.root / "cases").glob("*/")):
            if (d / "case.lock").exists() or any(d.glob(f".*{TMP_SUFFIX}")):
                self.tidy_case(d.name)

    def tidy_case(self, case_id: str) -> None:
        """Remove the temporaries and the stale lock file of a case folder nobody works in (else leave it)."""
        try:
            with self.case_lock(case_id).acquire():
                remove_temporaries(self.case_dir(case_id))
        except LockedError:
            pass

    def reconcile(self, problems: dict[str, str | None]) -> dict[str, dict]:
        """Make the manifest true for a folder no other batch holds, given ``check_case`` of every case:
        complete results are ``done``; an unfinished entry (``UNFINISHED``) without them is
        ``interrupted``.  Returns the manifest."""
        with self._lock:
            m = self.manifest()
            for cid, problem in problems.items():
                entry = m.get(cid, {})
                if problem is None and entry.get("status") != "done":
                    m[cid] = _entry(entry, status="done", error="")
                elif problem is not None and entry.get("status") in UNFINISHED:
                    m[cid] = _entry(entry, status="interrupted",
                                    error=f"the batch stopped while the case was {entry['status']}")
            atomic_write_json(self.manifest_path, m)
            return m

    def manifest(self) -> dict[str, dict]:
        try:
            return json.loads(self.manifest_path.read_text())
        except FileNotFoundError:
            return {}
        except ValueError:
            return {}  # an unreadable manifest is rebuilt from the case folders (``is_done``)

    def update(self, case_id: str, **entry: Any) -> None:
        """Set fields of the manifest entry of ``case_id`` (read-modify-write under a lock, atomic on disk);
        ``pid`` and ``host`` are kept only while the status is ``running``."""
        self.update_many([case_id], **entry)

    def update_many(self, case_ids: list[str], **entry: Any) -> None:
        """``update`` of several cases in one manifest write."""
        with self._lock:
            m = self.manifest()
            for case_id in case_ids:
                m[case_id] = _entry(m.get(case_id, {}), **entry)
            atomic_write_json(self.manifest_path, m)

    def mark_running(self, case_id: str, pid: int) -> None:
        self.update(case_id, status="running", pid=pid, host=socket.gethostname())

    def check_case(self, case_id: str) -> str | None:
        """None if the case's results are complete and readable, else why not."""
        return check_case_dir(self.case_dir(case_id))

    def summaries(self, case_ids: list[str]) -> pd.DataFrame:
        rows = [json.loads((self.case_dir(c) / "summary.json").read_text()) for c in case_ids
                if self.check_case(c) is None]
        return pd.DataFrame(rows)

    def write_summary_table(self, df: pd.DataFrame) -> None:
        atomic_write_parquet(self.root / "summary.parquet", df)
        atomic_write_bytes(self.root / "summary.csv", df.to_csv(index=False).encode())

    def read_log(self, case_id: str) -> pd.DataFrame:
        return pd.read_parquet(self.case_dir(case_id) / "log.parquet")


def _entry(old: dict, **fields: Any) -> dict:
    new = {**old, **fields}
    if new.get("status") != "running":
        new.pop("pid", None)
        new.pop("host", None)
    return new
