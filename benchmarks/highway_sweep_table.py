"""The highway sweep's table: per controller and human behaviour, the runs, the runs whose V(x0) > eps
(the pair starts outside the unsafe set plus its buffer: there a safe controller should never collide),
collisions among those and among all runs, and the mean min V.

Usage: python benchmarks/highway_sweep_table.py BATCH_DIR
V(x0) is the logged V of the designated human at t = 0 (``<id>_V`` of the first log row).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd


def rows(batch: Path) -> pd.DataFrame:
    out = []
    for case in sorted((batch / "cases").iterdir()):
        summary, spec = case / "summary.json", case / "case.json"
        if not summary.is_file():
            continue
        s, c = json.loads(summary.read_text()), json.loads(spec.read_text())
        scenario = c["scenario"]
        human = scenario["humans"][0]
        log = pd.read_parquet(case / "log.parquet", columns=[f"{human['id']}_V"])
        out.append({"controller": scenario["robot"]["controller"], "behaviour": human["behaviour"],
                    "v0": float(log.iloc[0, 0]), "eps": float(scenario["value_function"]["eps"]),
                    "collided": bool(s["collided"]), "min_V": float(s["min_V"]), "off_road": bool(s["off_road"]),
                    "robot_speed": scenario["robot"]["speed"], "human_speed": human["speed"]})
    return pd.DataFrame(out)


def table(df: pd.DataFrame) -> str:
    lines = ["| controller | human | runs | V(x0) > eps | collided among them | collided (all) | off road | mean min V [m] |",
             "|---|---|---|---|---|---|---|---|"]
    for (ctrl, beh), g in df.groupby(["controller", "behaviour"], sort=False):
        ok = g[g.v0 > g.eps]
        lines.append(f"| {ctrl} | {beh} | {len(g)} | {len(ok)} | {int(ok.collided.sum())} / {len(ok)} | "
                     f"{int(g.collided.sum())} / {len(g)} | {int(g.off_road.sum())} / {len(g)} | {g.min_V.mean():.2f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("batch")
    args = ap.parse_args()
    df = rows(Path(args.batch))
    print(table(df))
    print(f"speeds: robot {df.robot_speed.min():.1f}-{df.robot_speed.max():.1f} m/s, "
          f"human {df.human_speed.min():.1f}-{df.human_speed.max():.1f} m/s")


if __name__ == "__main__":
    main()
