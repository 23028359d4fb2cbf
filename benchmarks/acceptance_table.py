"""The acceptance sweep's table (issue #14): per controller, value function, interpolation and eps, the runs, the runs that
started with V(x0) > eps (summary ``safe_start``), collisions among them with the Wilson 95 % interval,
the fraction of them with min V >= -0.05 m (and with min V on the grid >= -0.05 m: summary ``min_V_in_grid``, the
steps with no clamped or unverified pair), mean lateral deviation from the plan and intervention fraction;
and the same per human behaviour.

Usage: python benchmarks/acceptance_table.py BATCH_DIR [BATCH_DIR ...]
(the three ``sumo_scenarios/sweeps/acceptance_*.toml`` folders).  Only the seeds done for every controller of
a folder enter the table, so the rows compare the same draws even when a batch stopped part-way.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from analysis.stats import wilson_interval

KEY = ["controller", "value_function", "interpolation", "eps [m]"]
"""A row of the table: the controller and its safety layer's settings."""
MIN_V_FLOOR = -0.05
"""The issue's bar: min V >= -0.05 m in at least 99 % of the safe starts."""


def runs(folder: Path) -> pd.DataFrame:
    rows = []
    for summary in sorted(folder.glob("cases/*/summary.json")):
        s = json.loads(summary.read_text())
        case = json.loads((summary.parent / "case.json").read_text())
        overrides = dict(case.get("overrides", []))
        rows.append({"folder": folder.name, "controller": s["controller"], "seed": s["seed"],
                     "value_function": overrides.get("value_function.path", "?"),
                     "interpolation": case["scenario"]["value_function"]["interpolation"],
                     "eps [m]": case["scenario"]["value_function"]["eps"],
                     "behaviour": s.get("humans.0.behaviour", "?"), "collided": bool(s["collided"]),
                     "safe_start": bool(s.get("safe_start")), "min_V": s["min_V"],
                     "min_V_in_grid": s.get("min_V_in_grid"),
                     "lateral": s["mean_lateral_deviation"], "intervention": s["intervention_fraction"]})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    cells = df.groupby("seed")[KEY].apply(lambda g: len(g.drop_duplicates()))
    return df[df["seed"].isin(cells[cells == cells.max()].index)]


def table(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    out = []
    for key, g in df.groupby(by, sort=True):
        ok = g[g["safe_start"]]
        rate, lo, hi = wilson_interval(int(ok["collided"].sum()), len(ok))
        out.append({**dict(zip(by, key if isinstance(key, tuple) else (key,))), "runs": len(g),
                    "V(x0) > eps": len(ok), "collided among them": f"{int(ok['collided'].sum())} [{100 * lo:.0f}-"
                                                                 f"{100 * hi:.0f} %]" if len(ok) else "-",
                    "min V >= -0.05 among them": f"{(ok['min_V'].fillna(-1e9) >= MIN_V_FLOOR).mean():.2f}"
                    if len(ok) else "-",
                    "on the grid": f"{(ok['min_V_in_grid'].astype(float).fillna(-1e9) >= MIN_V_FLOOR).mean():.2f}"
                    if len(ok) else "-",
                    "mean lateral deviation [m]": round(float(g["lateral"].mean()), 3),
                    "intervention fraction": round(float(g["intervention"].mean()), 3)})
    return pd.DataFrame(out)


def markdown(df: pd.DataFrame) -> str:
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    args = ap.parse_args()
    df = pd.concat([runs(f) for f in args.folders], ignore_index=True)
    if df.empty:
        raise SystemExit("no finished case in " + ", ".join(map(str, args.folders)))
    print(markdown(table(df, KEY)))
    print()
    print(markdown(table(df, ["behaviour", *KEY])))


if __name__ == "__main__":
    main()
