"""Builds of a band set (``bands``) as independent tasks: in this process, in local worker processes, or
on a Dask cluster (``scheduler``, as ``batch`` does); and the banded value function from their caches.

Each band is one ``build.build_value_function`` call cached under its own key (the file
``<set>-<lo>-<hi>-<key>.npz``: the key hashes the band's grid, so bands and resolutions never share a
file).  A task returns its record: band, path, whether it was cached, wall time, the peak resident memory
of the process that ran it during the task (sampled from /proc every 20 ms, else ``ru_maxrss``) and the
x-face check (``bands.x_face_check``).  Local workers are ``workers`` spawned processes, each with cores /
workers numba threads, so the bands do not oversubscribe the cores.
"""

from __future__ import annotations

import os
import resource
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from ..cache_dir import cache_dir as resolve_cache_dir
from .banded import BandedValueFunction
from .bands import Band, BandSet, get_band_set, x_face_check
from .build import build_value_function, cache_path, check_cached, open_value_function


def band_file_name(band_set: BandSet, band: Band) -> str:
    return f"{band_set.name}-{band.label}"


def band_path(band_set: BandSet, band: Band, cache_dir=None) -> Path:
    """The band's cache file (``build.cache_path`` under ``band_file_name``)."""
    return cache_path(band.grid, band.game, band.settings, cache_dir, band_file_name(band_set, band))


class _PeakRSS:
    """Peak resident memory [MB] of this process while the context is open."""

    def __enter__(self):
        self.peak, self._stop = self._rss(), threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    @staticmethod
    def _rss() -> float:
        try:
            with open("/proc/self/statm") as fh:
                return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except (OSError, ValueError, IndexError):
            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    def _sample(self) -> None:
        while not self._stop.wait(0.02):
            self.peak = max(self.peak, self._rss())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self._rss())


def build_band(band_set: BandSet, index: int, cache_dir: str, force: bool = False, threads: int | None = None,
               progress: bool = False) -> dict:
    """Build (or find cached) band ``index`` of ``band_set``; returns its record (module doc)."""
    if threads:
        import numba

        numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
    band = band_set.bands[index]
    path = band_path(band_set, band, cache_dir)
    cached = path.exists() and not force
    start = time.perf_counter()
    with _PeakRSS() as mem:
        if cached:
            check_cached(path, band.grid)
        else:
            build_value_function(band.grid, band.game, band.settings, cache_dir, progress, force=True,
                                 name=band_file_name(band_set, band))
        vf = open_value_function(path, band.game)
    check = x_face_check(vf.values, vf.grid)
    return {"band": band.label, "index": index, "path": str(path), "cached": cached, "shape": list(band.grid.shape),
            "nodes": band.grid.size, "x_half_m": band.grid.hi[0], "wall_s": time.perf_counter() - start,
            "peak_rss_mb": mem.peak, "pid": os.getpid(), "x_faces": check}


def _local_threads(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def build_band_set(band_set: BandSet | str, workers: int = 1, scheduler: str | None = None, cache_dir=None, force: bool = False,
                   progress: bool = True, threads: int | None = None) -> list[dict]:
    """Build every band of ``band_set`` (or the preset of that name): ``workers`` == 1 and no ``scheduler``: here, one after the
    other; ``workers`` > 1: that many local processes; ``scheduler``: a Dask scheduler address (tasks
    ``pure=False``).  ``threads``: numba threads per task (default cores / workers; on Dask, unset).  Prints
    one line per band as it ends; returns the records in band order."""
    band_set = get_band_set(band_set) if isinstance(band_set, str) else band_set
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    folder = str(resolve_cache_dir(cache_dir))
    n = len(band_set.bands)
    records: list[dict | None] = [None] * n
    t0 = time.perf_counter()

    def report(rec: dict) -> None:
        records[rec["index"]] = rec
        done = sum(r is not None for r in records)
        print(f"[{done}/{n}] band {rec['band']} m/s {tuple(rec['shape'])}: "
              f"{'cached' if rec['cached'] else 'built'} in {rec['wall_s']:.1f} s, peak {rec['peak_rss_mb']:.0f} MB, "
              f"x faces {'clear' if rec['x_faces']['ok'] else 'TOUCHED'} ({time.perf_counter() - t0:.0f} s) "
              f"{rec['path']}", file=sys.stderr, flush=True)

    if scheduler:
        from dask.distributed import Client, as_completed as dask_as_completed

        with Client(scheduler) as client:
            futures = [client.submit(build_band, band_set, i, folder, force, threads, False, pure=False) for i in range(n)]
            for fut in dask_as_completed(futures):
                report(fut.result())
    elif workers == 1:
        for i in range(n):
            report(build_band(band_set, i, folder, force, threads or _local_threads(1), progress))
    else:
        per = threads or _local_threads(workers)
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(build_band, band_set, i, folder, force, per, False) for i in range(n)]
            for fut in as_completed(futures):
                report(fut.result())
    return records


def load_band_set(band_set: BandSet | str, cache_dir=None, out_of_grid: str = "conservative", progress: bool = True,
                  build: bool = True, interpolation: str = "multilinear") -> BandedValueFunction:
    """The banded value function of ``band_set`` (or the preset of that name) from its band caches, building
    missing bands here first (``build`` False: a missing band raises FileNotFoundError naming it and the
    build command); every band read with ``interpolation`` (``ValueFunction.interpolation``)."""
    band_set = get_band_set(band_set) if isinstance(band_set, str) else band_set
    name = band_set.name
    vfs = []
    for band in band_set.bands:
        path = band_path(band_set, band, cache_dir)
        if not path.exists():
            if not build:
                raise FileNotFoundError(f"band {band.label} m/s of band set {name!r} is not built ({path}): run "
                                        f"`weaving-cosim hji build --preset {name}`")
            build_value_function(band.grid, band.game, band.settings, cache_dir, progress,
                                 name=band_file_name(band_set, band))
        vfs.append(open_value_function(check_cached(path, band.grid), band.game, out_of_grid, interpolation))
    return BandedValueFunction(tuple(vfs), band_set.edge, name)
