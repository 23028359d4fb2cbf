"""Band-set builds: wall time and peak memory per band with 1 and 2 local workers and on a Dask LocalCluster
with 2 workers, and the x-face check per band (``reachability.band_build``).

Usage: python benchmarks/bench_band_build.py [--preset bands-cheap] [--out benchmarks/band_build.json]
Every mode rebuilds every band (force) into its own temporary cache folder, so no mode reads another's
files; the last mode's files are copied to ``--keep`` if given (to reuse them as a cache).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from weaving_cosim.atomic import atomic_write_bytes, atomic_write_json
from weaving_cosim.reachability.band_build import build_band_set


def run_mode(preset: str, mode: str) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        t0 = time.perf_counter()
        if mode == "dask-2":
            from dask.distributed import LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
                records = build_band_set(preset, scheduler=cluster.scheduler_address, cache_dir=folder, force=True,
                                         threads=1, progress=False)
        else:
            records = build_band_set(preset, workers=int(mode.split("-")[1]), cache_dir=folder, force=True,
                                     progress=False)
        wall = time.perf_counter() - t0
        files = [Path(r["path"]) for r in records]
        kept = [(f.name, f.read_bytes()) for f in files]
    return {"mode": mode, "wall_s": wall, "records": records, "_files": kept}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--preset", default="bands-cheap")
    ap.add_argument("--modes", nargs="+", default=["local-1", "local-2", "dask-2"])
    ap.add_argument("--out", default="benchmarks/band_build.json")
    ap.add_argument("--keep", default=None, help="copy the last mode's band files into this folder")
    args = ap.parse_args()
    results = []
    for mode in args.modes:
        res = run_mode(args.preset, mode)
        files = res.pop("_files")
        results.append(res)
        print(f"{mode}: {res['wall_s']:.1f} s for {len(res['records'])} bands")
        for r in res["records"]:
            faces = r["x_faces"]
            print(f"  band {r['band']:>6s} {tuple(r['shape'])}: {r['wall_s']:6.1f} s, peak {r['peak_rss_mb']:5.0f} MB, "
                  f"x faces {'clear' if faces['ok'] else 'TOUCHED'} (unsafe set {faces['low']['unsafe_distance_m']:.1f} m "
                  f"from x = -X, {faces['high']['unsafe_distance_m']:.1f} m from x = +X)")
        atomic_write_json(args.out, {"preset": args.preset, "modes": results})
        if args.keep:
            Path(args.keep).mkdir(parents=True, exist_ok=True)
            for name, data in files:
                atomic_write_bytes(Path(args.keep) / name, data)
    base = results[0]["wall_s"]
    print("ratios to " + results[0]["mode"] + ": " + ", ".join(f"{r['mode']} {base / r['wall_s']:.2f}x" for r in results))


if __name__ == "__main__":
    main()
