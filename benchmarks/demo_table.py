"""The README's demo table from a demo output folder's ``summary.parquet``: per controller and human
behaviour the collisions with their Wilson 95 % interval, among all runs and among the runs whose V(x0) >
eps (``safe_start``), the mean of the runs' min V over the designated human (``min_V_humans``; min V over
all pairs counts SUMO's followers closing to their minGap behind a stopped robot) and min box distance, the safety layer's active
fraction, weaves completed, mean lateral deviation from the plan and off-road runs; then collisions with
background traffic per controller.

Usage: python benchmarks/demo_table.py [OUT_DIR]   (default results/demo)
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from analysis.stats import wilson_interval

LABEL = {"tracking": "tracking-only MPC", "safe": "MPC+HJI", "switching": "switching"}
BEHAVIOURS = ("careless", "aggressive", "adversarial")


def count(flags: pd.Series, interval: bool = True) -> str:
    k, n = int(flags.sum()), len(flags)
    if not interval:
        return f"{k} / {n}"
    _, lo, hi = wilson_interval(k, n)
    return f"{k} / {n} [{100 * lo:.0f}, {100 * hi:.0f} %]"


def table(summary: pd.DataFrame) -> str:
    lines = ["| controller | human | collided [95 % CI] | collided among V(x0) > eps "
             "| min V, human [m] (mean over runs) | min box distance [m] | safety layer active | weave completed "
             "| mean lateral deviation from plan [m] | off road |", "|---|---|---|---|---|---|---|---|---|---|"]
    for behaviour in BEHAVIOURS:
        for controller, label in LABEL.items():
            g = summary[(summary["controller"] == controller) & (summary["humans.0.behaviour"] == behaviour)]
            if g.empty:
                continue
            safe = g[g["safe_start"].astype(bool)]
            lines.append(f"| {label} | {behaviour} | {count(g['collided'])} | {count(safe['collided'])} "
                         f"| {g['min_V_humans'].mean():.2f} | {g['min_distance'].mean():.2f} "
                         f"| {100 * g['intervention_fraction'].mean():.1f} % | {count(g['weave_completed'], False)} "
                         f"| {g['mean_lateral_deviation'].mean():.3f} | {count(g['off_road'], False)} |")
    traffic = summary.groupby("controller")["traffic_collisions"].apply(lambda s: int((s > 0).sum()))
    runs = summary.groupby("controller").size()
    lines.append("")
    lines.append("Collisions with background traffic: " + ", ".join(
        f"{LABEL[c]} {traffic[c]} of {runs[c]} runs" for c in LABEL if c in traffic))
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "results/demo")
    path = out / "summary.parquet"
    if not path.is_file():
        raise SystemExit(f"{path}: no summary (run `weaving-cosim demo --out {out}` first)")
    print(table(pd.read_parquet(path)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
