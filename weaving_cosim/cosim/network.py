"""SUMO networks of this project: plain-XML sources in ``sumo_scenarios/networks/<name>/`` built into
``<name>.net.xml`` with the eclipse-sumo ``netconvert`` on first use.

The build is cached: the output's name carries a hash of the source files, the netconvert options and
the SUMO version, so editing a source rebuilds it and an unchanged network is never rebuilt.  The build
writes to a temporary file, appends an XML comment holding the SHA-256 of what netconvert wrote, and
renames it into place (atomic; concurrent builds of the same sources are harmless).  A cached file is used
only if it passes that checksum: an empty, truncated or garbled one is rebuilt, saying so on stderr.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from ..atomic import atomic_write

SCENARIO_ROOT = Path(__file__).resolve().parents[2] / "sumo_scenarios"
"""The ``sumo_scenarios/`` folder of the repository (networks, demand, vehicle types, scenarios)."""
NETWORK_ROOT = SCENARIO_ROOT / "networks"

NETCONVERT_OPTIONS = ("--no-turnarounds", "true", "--offset.disable-normalization", "true",
                      "--no-warnings", "true")
"""Coordinates are kept exactly as written in the node/edge files (no offset normalisation)."""


def sumo_binary(name: str) -> str:
    """Path of a SUMO executable (``sumo``, ``sumo-gui``, ``netconvert``) of the eclipse-sumo package."""
    import sumo

    path = Path(sumo.SUMO_HOME) / "bin" / name
    if not path.exists():
        raise FileNotFoundError(f"SUMO executable {name!r} not found in the eclipse-sumo package ({path})")
    return str(path)


SOURCE_KINDS = (("nod", "--node-files"), ("edg", "--edge-files"), ("con", "--connection-files"))
"""The source files of a network folder ``<name>/<name>.<kind>.xml`` (all three needed) and their flags."""
CHECKSUM_MARK = b"\n<!-- weaving_cosim sha256 "
"""Start of the comment appended to a built ``.net.xml``: the SHA-256 (hex) of the bytes before it."""


def available_networks() -> list[str]:
    """Names of the network folders under ``sumo_scenarios/networks``."""
    return sorted(p.name for p in NETWORK_ROOT.iterdir() if p.is_dir())


def network_sources(name: str) -> list[Path]:
    """The ``.nod.xml``, ``.edg.xml`` and ``.con.xml`` files of network ``name`` (ValueError naming the
    folder or the missing file)."""
    folder = NETWORK_ROOT / name
    if not folder.is_dir():
        raise ValueError(f"unknown network {name!r}: no folder {folder}; available: {', '.join(available_networks())}")
    paths = [folder / f"{name}.{kind}.xml" for kind, _ in SOURCE_KINDS]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise ValueError(f"network {name!r}: source file {missing[0]} is missing (a network folder holds "
                         f"{', '.join(p.name for p in paths)})")
    return paths


def sources_hash(paths: list[Path]) -> str:
    """SHA-256 (first 16 hex digits) of the SUMO version, the netconvert options and the sources' names
    and contents."""
    h = hashlib.sha256(metadata.version("eclipse-sumo").encode() + b"\0" + "\0".join(NETCONVERT_OPTIONS).encode())
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _seal(data: bytes) -> bytes:
    return data + CHECKSUM_MARK + hashlib.sha256(data).hexdigest().encode() + b" -->\n"


def net_file_problem(path: Path) -> str | None:
    """None if the built network ``path`` passes its checksum (``CHECKSUM_MARK``), else what is wrong."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        return f"is unreadable ({exc})"
    if not data.strip():
        return "is empty"
    body, mark, _ = data.rpartition(CHECKSUM_MARK)
    if not mark:
        return "has no checksum (truncated, or not written by this package)"
    if _seal(body) != data:
        return "fails its checksum (truncated or corrupted)"
    return None


def build_network(name: str) -> Path:
    """Path of the built ``.net.xml`` of network ``name``, running netconvert if the cache is stale."""
    sources = network_sources(name)
    folder = sources[0].parent
    out = folder / f"{name}.{sources_hash(sources)}.net.xml"
    if out.exists():
        problem = net_file_problem(out)
        if problem is None:
            return out
        print(f"network {name!r}: cached {out} {problem}; rebuilding it", file=sys.stderr)
    cmd = [sumo_binary("netconvert")]
    for (_, flag), src in zip(SOURCE_KINDS, sources):
        cmd += [flag, str(src)]

    def netconvert(tmp: Path) -> None:
        proc = subprocess.run(cmd + ["--output-file", str(tmp), *NETCONVERT_OPTIONS], capture_output=True, text=True)
        if proc.returncode != 0:
            raise ValueError(f"netconvert failed for network {name!r} (exit {proc.returncode}):\n"
                             f"{proc.stderr.strip() or proc.stdout.strip()}")
        tmp.write_bytes(_seal(tmp.read_bytes()))

    for stale in folder.glob(f"{name}.*.net.xml"):
        if stale != out:
            stale.unlink(missing_ok=True)
    atomic_write(out, netconvert)
    return out
