"""Cached SUMO networks: verified by their checksum and rebuilt when broken; missing sources named
(issue 12, item 5).  Works on a copy of the network folders."""

import shutil
from pathlib import Path

import pytest

from weaving_cosim.cosim import network
from weaving_cosim.cosim.network import build_network, net_file_problem
from weaving_cosim.cosim.road import load_network_map


@pytest.fixture
def networks(tmp_path, monkeypatch):
    root = tmp_path / "networks"
    for name in ("weave", "merge"):
        (root / name).mkdir(parents=True)
        for src in network.network_sources(name):
            shutil.copy(src, root / name / src.name)
    monkeypatch.setattr(network, "NETWORK_ROOT", root)
    return root


def test_good_cache_is_reused_and_carries_a_valid_checksum(networks):
    first = build_network("weave")
    mtime = first.stat().st_mtime_ns
    assert net_file_problem(first) is None
    assert build_network("weave") == first and first.stat().st_mtime_ns == mtime
    assert load_network_map(first).road.n_lanes == 3  # SUMO's reader accepts the checksum comment


@pytest.mark.parametrize("damage, problem", [
    (lambda data: data[: len(data) // 2], "has no checksum"),
    (lambda data: b"", "is empty"),
    (lambda data: bytes(range(256)) * 8, "has no checksum"),
    (lambda data: data.replace(b'speed="', b'speed="9', 1), "fails its checksum"),
])
def test_broken_cache_is_rebuilt_with_a_message(networks, capsys, damage, problem):
    path = build_network("weave")
    good = path.read_bytes()
    path.write_bytes(damage(good))
    assert problem in net_file_problem(path)
    assert build_network("weave") == path
    err = capsys.readouterr().err
    assert f"network 'weave': cached {path} {problem}" in err and "rebuilding it" in err
    assert net_file_problem(path) is None
    assert load_network_map(path).road.n_lanes == 3


def test_edited_source_rebuilds_under_a_new_name_and_removes_the_stale_file(networks):
    old = build_network("merge")
    edg = networks / "merge" / "merge.edg.xml"
    edg.write_text(edg.read_text().replace('speed="', 'speed="1', 1))
    new = build_network("merge")
    assert new != old and not old.exists() and net_file_problem(new) is None


@pytest.mark.parametrize("kind", ["nod", "edg", "con"])
def test_missing_source_file_is_named(networks, kind):
    missing = networks / "weave" / f"weave.{kind}.xml"
    missing.unlink()
    assert "weave" in network.available_networks()  # so the scenario check does not say "must be one of"
    with pytest.raises(ValueError, match=f"network 'weave': source file {missing} is missing"):
        build_network("weave")


def test_unknown_network_lists_the_available_ones(networks):
    with pytest.raises(ValueError, match="unknown network 'nope'.*available: merge, weave"):
        build_network("nope")
    assert isinstance(network.NETWORK_ROOT, Path)
