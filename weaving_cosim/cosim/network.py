"""SUMO networks of this project: plain-XML sources in ``sumo_scenarios/networks/<name>/`` built into
``<name>.net.xml`` with the eclipse-sumo ``netconvert`` on first use.

The build is cached: the output's name carries a hash of the source files and of the netconvert options,
so editing a source rebuilds it and an unchanged network is never rebuilt.  The build writes to a temporary
file and renames it into place (atomic; concurrent builds of the same sources are harmless).
"""

from __future__ import annotations

import hashlib
import subprocess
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


def available_networks() -> list[str]:
    """Names of the network source folders under ``sumo_scenarios/networks``."""
    return sorted(p.name for p in NETWORK_ROOT.iterdir() if (p / f"{p.name}.nod.xml").exists())


def network_sources(name: str) -> list[Path]:
    """The ``.nod.xml``, ``.edg.xml`` and (optional) ``.con.xml`` files of network ``name``."""
    folder = NETWORK_ROOT / name
    nod, edg, con = (folder / f"{name}.{kind}.xml" for kind in ("nod", "edg", "con"))
    if not nod.exists() or not edg.exists():
        raise ValueError(f"unknown network {name!r}: expected {nod} and {edg}; available: "
                         f"{', '.join(available_networks())}")
    return [nod, edg] + ([con] if con.exists() else [])


def sources_hash(paths: list[Path]) -> str:
    """SHA-256 (first 16 hex digits) of the netconvert options and the sources' names and contents."""
    h = hashlib.sha256("\0".join(NETCONVERT_OPTIONS).encode())
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def build_network(name: str) -> Path:
    """Path of the built ``.net.xml`` of network ``name``, running netconvert if the cache is stale."""
    sources = network_sources(name)
    folder = sources[0].parent
    out = folder / f"{name}.{sources_hash(sources)}.net.xml"
    if out.exists():
        return out
    flags = ["--node-files", "--edge-files", "--connection-files"]
    cmd = [sumo_binary("netconvert")]
    for flag, src in zip(flags, sources):
        cmd += [flag, str(src)]

    def netconvert(tmp: Path) -> None:
        proc = subprocess.run(cmd + ["--output-file", str(tmp), *NETCONVERT_OPTIONS], capture_output=True, text=True)
        if proc.returncode != 0:
            raise ValueError(f"netconvert failed for network {name!r} (exit {proc.returncode}):\n"
                             f"{proc.stderr.strip() or proc.stdout.strip()}")

    for stale in folder.glob(f"{name}.*.net.xml"):
        stale.unlink(missing_ok=True)
    atomic_write(out, netconvert)
    return out
