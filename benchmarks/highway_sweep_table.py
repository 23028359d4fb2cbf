"""The highway sweep's table: per controller and human behaviour (and both behaviours pooled), the runs,
the runs whose V(x0) > eps (the pair starts outside the unsafe set plus its buffer: there a safe controller
should never collide), collisions among those with their Wilson 95 % interval and among all runs, min V,
min box distance, off-road runs, unverified steps and the safety layer's active fraction.

Usage: python benchmarks/highway_sweep_table.py BATCH_DIR [BATCH_DIR ...]
(several folders: e.g. one sweep run in chunks of seeds; a case id found twice is counted once).  Only
seeds whose every (controller, human) cell is done enter the table (``--all-seeds``: every done run), so
that the controllers are compared on the same draws even when a batch stopped part-way.

V(x0) is the logged V of the designated human at t = 0 (``<id>_V`` of the first log row) and its grid
status (``<id>_grid``).  "min V (trusted)" is over the steps whose V the controllers may use (in the grid
or clamped, ``reachability.off_grid.usable``): the summary's min_V also holds the conservative number an
unverified state gets for the log, which says nothing about the distance.  The band of x0 is the
memoryless choice (``reachability.banded.select_bands``) of the value function's band set at the start
speeds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pandas as pd

from analysis.stats import wilson_interval

LABEL = {"tracking": "tracking-only MPC", "safe": "MPC+HJI", "switching": "switching"}
TRUSTED = ("in grid", "clamped")


def case_row(case: Path) -> dict | None:
    """One run's row (None while the case is not done)."""
    summary, spec = case / "summary.json", case / "case.json"
    if not summary.is_file():
        return None
    s, c = json.loads(summary.read_text()), json.loads(spec.read_text())
    scenario = c["scenario"]
    human = scenario["humans"][0]
    hid = human["id"]
    log = pd.read_parquet(case / "log.parquet", columns=["x", "y", "ux", f"{hid}_x", f"{hid}_y", f"{hid}_v",
                                                          f"{hid}_V", f"{hid}_grid"])
    first = log.iloc[0]
    trusted = log[f"{hid}_grid"].isin(TRUSTED)
    return {"case_id": case.name, "controller": scenario["robot"]["controller"], "behaviour": human["behaviour"],
            "seed": scenario["seed"], "v0": float(first[f"{hid}_V"]), "grid0": first[f"{hid}_grid"],
            "eps": float(scenario["value_function"]["eps"]), "vf": scenario["value_function"]["path"],
            "dx0": float(first[f"{hid}_x"] - first["x"]), "dy0": float(first[f"{hid}_y"] - first["y"]),
            "ux0": float(first["ux"]), "vh0": float(first[f"{hid}_v"]),
            "collided": bool(s["collided"]), "min_V": s["min_V"],
            "min_V_trusted": float(log.loc[trusted, f"{hid}_V"].min()) if trusted.any() else math.nan,
            "min_distance": float(s["min_distance"]), "off_road": bool(s["off_road"]),
            "unverified_steps": int(s["unverified_steps"]), "clamped_steps": int(s["clamped_steps"]),
            "active": float(s["intervention_fraction"])}


def rows(batches) -> pd.DataFrame:
    out = {}
    for batch in batches:
        cases = Path(batch) / "cases"
        if not cases.is_dir():
            raise SystemExit(f"{batch}: no cases/ folder (not a batch output folder)")
        for case in sorted(cases.iterdir()):
            if case.name not in out and (row := case_row(case)) is not None:
                out[case.name] = row
    if not out:
        raise SystemExit(f"no finished case in {', '.join(map(str, batches))}")
    return pd.DataFrame(list(out.values()))


def complete_seeds(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of the seeds that every (controller, behaviour) cell of ``df`` holds."""
    cells = df.groupby(["controller", "behaviour"]).seed.apply(frozenset)
    keep = frozenset.intersection(*cells)
    return df[df.seed.isin(keep)]


def _rate(k: int, n: int) -> str:
    if n == 0:
        return "- / 0"
    _, lo, hi = wilson_interval(k, n)
    return f"{k} / {n} [{100 * lo:.0f}-{100 * hi:.0f} %]"


def _line(ctrl: str, beh: str, g: pd.DataFrame) -> str:
    ok = g[g.v0 > g.eps]
    k = int(ok.collided.sum())
    unv = g.unverified_steps
    return (f"| {LABEL.get(ctrl, ctrl)} | {beh} | {len(g)} | {len(ok)} | {_rate(k, len(ok))} | "
            f"{int(g.collided.sum())} / {len(g)} | {g.min_V_trusted.mean():.2f} / {g.min_V_trusted.min():.2f} | "
            f"{g.min_distance.mean():.2f} | {int(g.off_road.sum())} / {len(g)} | "
            f"{int((unv > 0).sum())} runs, {int(unv.sum())} steps | {100 * g.active.mean():.1f} % |")


def table(df: pd.DataFrame) -> str:
    lines = ["| controller | human | runs | V(x0) > eps | collided among them [Wilson 95 %] | collided (all) | "
             "min V trusted [m] (mean / worst) | min box distance [m] (mean) | off road | unverified | "
             "safety layer active |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    ctrls = [c for c in LABEL if c in set(df.controller)] + sorted(set(df.controller) - set(LABEL))
    behaviours = list(dict.fromkeys(df.behaviour))
    for beh in behaviours:
        for ctrl in ctrls:
            g = df[(df.controller == ctrl) & (df.behaviour == beh)]
            if len(g):
                lines.append(_line(ctrl, beh, g))
    if len(behaviours) > 1:
        for ctrl in ctrls:
            lines.append(_line(ctrl, "both", df[df.controller == ctrl]))
    return "\n".join(lines)


def checks(df: pd.DataFrame) -> str:
    """The start states: speeds, offsets, V(x0) and its status, the band of x0, seeds per cell."""
    from weaving_cosim.reachability.banded import select_bands
    from weaving_cosim.reachability.bands import BAND_SETS

    lines = [f"runs {len(df)}; seeds per (controller, human): "
             f"{sorted(set(df.groupby(['controller', 'behaviour']).seed.nunique()))}; all cells on the same seeds: "
             f"{df.groupby(['controller', 'behaviour']).seed.apply(frozenset).nunique() == 1}",
             f"start: robot {df.ux0.min():.1f}-{df.ux0.max():.1f} m/s, human {df.vh0.min():.1f}-{df.vh0.max():.1f} m/s, "
             f"x_H - x_R {df.dx0.min():+.1f} to {df.dx0.max():+.1f} m, y_H - y_R {df.dy0.min():.2f}-{df.dy0.max():.2f} m",
             f"V(x0) {df.v0.min():.2f}-{df.v0.max():.2f} m (eps {sorted(set(df.eps))}), status at t = 0: "
             f"{dict(df.grid0.value_counts())}"]
    for vf in sorted(set(df.vf)):
        name = vf.partition(":")[2]
        if name in BAND_SETS:
            bs = BAND_SETS[name]
            sub = df[df.vf == vf]
            band = select_bands(sub.ux0.to_numpy(), sub.vh0.to_numpy(), *bs.boxes())
            counts = pd.Series([bs.bands[b].label for b in band]).value_counts()
            lines.append(f"band of x0 ({name}): " + ", ".join(f"{k} m/s: {v} runs" for k, v in counts.items()))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("batch", nargs="+", help="batch output folder(s)")
    ap.add_argument("--csv", help="also write the per-run rows to this CSV file")
    ap.add_argument("--all-seeds", action="store_true", help="every done run, not only the complete seeds")
    args = ap.parse_args()
    df = rows(args.batch)
    if not args.all_seeds:
        full = complete_seeds(df)
        if len(full) < len(df):
            print(f"left out {len(df) - len(full)} runs of seeds not done in every cell "
                  f"({sorted(set(df.seed) - set(full.seed))}; --all-seeds keeps them)")
        df = full
    print(table(df))
    print(checks(df))
    if args.csv:
        df.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
