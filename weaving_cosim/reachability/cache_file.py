"""Value-function cache file: V on the grid plus everything needed to trust it.

Layout: an uncompressed ``.npz`` (zip) holding
  ``values``   float32 array with the grid's shape,
  ``meta``     UTF-8 JSON (uint8): format name and version, grid, dynamics (name, vehicle parameters,
               human limits, steer_terms), solver settings, horizon, convergence record, creation time,
  ``checksum`` SHA-256 (hex, uint8) of the JSON text followed by the raw bytes of ``values``.
Written with ``weaving_cosim.atomic``, so a crash or Ctrl-C never leaves a half-written file under the
final name.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import atomic_write

FORMAT = "weaving-cosim-hji-value"
VERSION = 1


def checksum(meta_json: str, values: np.ndarray) -> str:
    digest = hashlib.sha256(meta_json.encode())
    digest.update(np.ascontiguousarray(values).tobytes())
    return digest.hexdigest()


def write_value_file(path, values: np.ndarray, meta: dict) -> Path:
    """Atomically write ``values`` (float32) and ``meta`` (JSON-serialisable dict) to ``path``."""
    path = Path(path)
    values = np.ascontiguousarray(values, dtype=np.float32)
    if not np.isfinite(values).all():
        raise ValueError(f"refusing to write {path}: the value array holds NaN or inf")
    full = {"format": FORMAT, "version": VERSION, **meta}
    text = json.dumps(full, sort_keys=True)
    mac = checksum(text, values)

    def save(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, values=values, meta=np.frombuffer(text.encode(), dtype=np.uint8),
                     checksum=np.frombuffer(mac.encode(), dtype=np.uint8))

    atomic_write(path, save)
    return path


ZIP_MAGIC = b"PK\x03\x04"
"""First bytes of an ``.npz`` (zip) archive."""


def read_value_file(path) -> tuple[np.ndarray, dict]:
    """(values, meta) from a cache file; ValueError naming the file if it is not an ``.npz`` archive, is
    truncated or corrupted, of another format or version, fails its checksum, or holds NaN / inf."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"value-function file {path} does not exist")
    with open(path, "rb") as fh:
        head = fh.read(len(ZIP_MAGIC))
    if head != ZIP_MAGIC:
        kind = "empty" if not head else "an .npy array" if head.startswith(b"\x93NUM") else "not an .npz archive"
        raise ValueError(f"value-function file {path} is {kind}: expected a value function written by "
                         f"`weaving-cosim hji build` (an .npz archive of {FORMAT!r})")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = {"values", "meta", "checksum"} - set(data.files)
            if missing:
                raise ValueError(f"value-function file {path} lacks the entries {sorted(missing)}")
            values = data["values"]
            text = data["meta"].tobytes().decode()
            stored = data["checksum"].tobytes().decode()
    except (zipfile.BadZipFile, OSError, EOFError, UnicodeDecodeError) as exc:
        raise ValueError(f"value-function file {path} is truncated or corrupted ({exc})") from exc
    except ValueError as exc:
        if str(path) in str(exc):
            raise
        if "allow_pickle" in str(exc):
            raise ValueError(f"value-function file {path} holds pickled (object) data, which is never loaded") from None
        raise ValueError(f"value-function file {path} is truncated or corrupted ({exc})") from exc
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"value-function file {path}: metadata is not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"value-function file {path}: metadata is not a JSON object")
    if meta.get("format") != FORMAT:
        raise ValueError(f"value-function file {path} has format {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise ValueError(f"value-function file {path} has format version {meta.get('version')!r}; "
                         f"this code reads version {VERSION}: rebuild it")
    if checksum(text, values) != stored:
        raise ValueError(f"value-function file {path} fails its checksum (corrupted): rebuild it")
    grid = meta.get("grid")
    shape = grid.get("shape") if isinstance(grid, dict) else None
    if values.dtype != np.float32 or not isinstance(shape, list) or list(values.shape) != shape:
        raise ValueError(f"value-function file {path}: values of shape {values.shape} / {values.dtype} do not "
                         f"match the grid shape {shape}")
    if not np.isfinite(values).all():
        raise ValueError(f"value-function file {path} holds {np.count_nonzero(~np.isfinite(values))} NaN or inf "
                         f"values: rebuild it")
    return values, meta
