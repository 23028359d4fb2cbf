"""Self-contained HTML safety report of a batch folder (figures embedded as PNG and GIF), plus CSV tables.

The page leads with the answer (sentences with the collision counts and their intervals, the headline
table, the paired comparison).  Figures: V over time of each controller on the same case (as the paper's
figure 5), a time-lapse of the robot's and the humans' paths with the lane geometry, an animation of that
case per controller, and the distributions of min V and of the lateral deviation from the plan per
controller.  Tables: per-group means with 95 % intervals (Wilson for rates, bootstrap otherwise), and the
paired comparison of each controller against tracking-only MPC on identical (scenario, seed), and the
per-pair statistics (``pairs``: collisions and min V per pair, steps with two or more active pair
constraints, which pair bound).
"""

from __future__ import annotations

import base64
import html
import io
import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from weaving_cosim.batch.draws import DRAWN_PREFIX
from weaving_cosim.runlog import read_traffic
from weaving_cosim.vehicles import X1

from .pairs import pairs_table, run_pairs
from .safety import human_ids, min_value
from .stats import aggregate, conditional_rate, paired_comparison

METRICS = ("collided", "min_V", "min_V_humans", "time_V_negative", "min_distance", "intervention_fraction",
           "mean_lateral_deviation", "max_lateral_deviation", "peak_steering_rate", "peak_lateral_accel",
           "lane_excursion", "weave_completed", "control_time_median")
CONTROLLER_ORDER = ("tracking", "safe", "switching")
CONTROLLER_LABEL = {"tracking": "tracking-only MPC", "safe": "MPC+HJI", "switching": "switching"}
CONTROLLER_COLOR = {"tracking": "tab:red", "safe": "tab:blue", "switching": "tab:orange"}


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def group_columns(summary: pd.DataFrame) -> list[str]:
    """Sweep factors other than the controller and the seed: override columns (dotted keys) that take
    more than one value (drawn values, ``drawn:<key>``, vary per seed and are not factors)."""
    return [c for c in summary.columns if "." in c and c != "robot.controller" and not c.startswith(DRAWN_PREFIX)
            and summary[c].nunique() > 1]


def headline_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per controller (and sweep factor): runs, collisions, mean min V, mean |lateral deviation|, ..., and
    where the runs know V(x0): the runs that started with V(x0) > eps (``safe_start_n``) and the collision
    rate among them (``collided_given_safe_start``: the runs the safety promise covers)."""
    by = ["controller", *group_columns(summary)]
    metrics = [m for m in METRICS if m in summary.columns]
    table = aggregate(summary, by, metrics)
    if "safe_start" in summary.columns and summary["safe_start"].notna().any():
        table = table.merge(conditional_rate(summary, by, "collided", "safe_start"), on=by, how="left")
    rank = table["controller"].map(lambda c: CONTROLLER_ORDER.index(c) if c in CONTROLLER_ORDER else 99)
    return table.assign(_rank=rank).sort_values(["_rank", *by[1:]], kind="stable").drop(columns="_rank") \
        .reset_index(drop=True)


def _rate(row) -> str:
    return f"{round(row['collided'] * row['n'])} of {row['n']} runs ({100 * row['collided_lo']:.0f}-{100 * row['collided_hi']:.0f} %)"


def _given_rate(row) -> str:
    n, rate = int(row["safe_start_n"]), row["collided_given_safe_start"]
    label = CONTROLLER_LABEL.get(row["controller"], row["controller"])
    if n == 0:
        return f"{label} no such run"
    return (f"{label} {round(rate * n)} of {n} collided ({100 * row['collided_given_safe_start_lo']:.0f}-"
            f"{100 * row['collided_given_safe_start_hi']:.0f} %)")


def result_in_words(summary: pd.DataFrame) -> list[str]:
    """Two or three sentences with the batch's answer: collisions per controller (count and the bootstrap
    95 % interval of the rate), and for the safe controllers min V, weave success and plan deviation."""
    table = aggregate(summary, ["controller"], [m for m in ("collided", "min_V", "min_V_humans", "weave_completed",
                                                              "mean_lateral_deviation") if m in summary.columns])
    rows = {r["controller"]: r for _, r in table.iterrows()}
    order = [c for c in CONTROLLER_ORDER if c in rows] + sorted(set(rows) - set(CONTROLLER_ORDER))
    label = lambda c: CONTROLLER_LABEL.get(c, c)  # noqa: E731
    out = ["Collisions: " + "; ".join(f"{label(c)} {_rate(rows[c])}" for c in order) + "."]
    if "safe_start" in summary.columns and summary["safe_start"].notna().any():
        given = {r["controller"]: r for _, r in conditional_rate(summary, ["controller"], "collided",
                                                                  "safe_start").iterrows()}
        out.append("Among the runs that started outside the unsafe set (V(x0) > eps, the runs the safety "
                   "promise covers): " + "; ".join(_given_rate(given[c]) for c in order) + ".")
    safe = [c for c in order if c != "tracking"]
    if safe and "min_V" in table.columns:
        humans = ""
        if "min_V_humans" in table.columns and table["min_V_humans"].notna().any():
            humans = "; over the designated humans' pairs only: " + "; ".join(
                f"{label(c)} {rows[c]['min_V_humans']:.2f} m" for c in order)
        out.append("Lowest V over a run, mean over runs: " + "; ".join(
            f"{label(c)} {rows[c]['min_V']:.2f} m" for c in order) + humans + " (below 0: the boxes could touch).")
    if safe and "weave_completed" in table.columns and "mean_lateral_deviation" in table.columns:
        out.append("Weave completed: " + "; ".join(f"{label(c)} {100 * rows[c]['weave_completed']:.0f} %"
                                                    for c in order)
                   + "; mean lateral deviation from the plan: " + "; ".join(
                       f"{label(c)} {rows[c]['mean_lateral_deviation']:.2f} m" for c in order) + ".")
    return out


def _showcase_case(summary: pd.DataFrame) -> pd.DataFrame:
    """The runs of one (scenario, seed) present for every controller, preferring one where tracking-only
    MPC gets closest to the human (the most telling case)."""
    keys = [*group_columns(summary), "seed"]
    complete = summary.groupby(keys, dropna=False).filter(lambda g: g["controller"].nunique() == len(
        set(summary["controller"])))
    if complete.empty:
        complete = summary
    tracking = complete[complete["controller"] == "tracking"]
    pick = (tracking if not tracking.empty else complete).sort_values("min_distance").iloc[0]
    mask = np.ones(len(complete), dtype=bool)
    for k in keys:
        mask &= (complete[k] == pick[k]).to_numpy()
    return complete[mask]


def figure_value_over_time(logs: dict[str, pd.DataFrame], eps: float = 0.05) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.2))
    for controller, log in logs.items():
        v = min_value(log).replace([np.inf], np.nan)
        ax.plot(log["t"], v, color=CONTROLLER_COLOR.get(controller), label=CONTROLLER_LABEL.get(controller, controller))
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axhline(eps, color="k", lw=0.8, ls="--", label=f"eps = {eps:g}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V(x_rel) [m]")
    ax.set_title("Value function over time, same scenario and seed")
    ax.legend(fontsize=8)
    return _png(fig)


def _stride(log: pd.DataFrame, every: float) -> int:
    """Rows between snapshots ``every`` [s] apart."""
    return max(1, int(round(every / max(float(np.median(np.diff(log["t"]))), 1e-6))))


def _box(x: float, y: float, psi: float, color):
    """Outline of an X1-sized bounding box centred at (x, y) with heading psi [rad]."""
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5 * X1.length, y - 0.5 * X1.width), X1.length, X1.width, angle=np.degrees(psi),
                     rotation_point="center", fill=False, ec=color, lw=0.6, alpha=0.6)


def figure_time_lapse(logs: dict[str, pd.DataFrame], road=None, every: float = 1.0) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 3.4))
    if road is not None:
        edges = [y - 0.5 * road.lane_width for y in road.lane_y] + [road.lane_y[-1] + 0.5 * road.lane_width]
        for i, y in enumerate(edges):
            ax.plot([road.weave_start_x, road.weave_end_x], [y, y], color="0.5",
                    ls="-" if i in (0, len(edges) - 1) else "--", lw=1)
    first = next(iter(logs.values()))
    for h in human_ids(first):
        ax.plot(first[f"{h}_x"], first[f"{h}_y"], color="tab:green", lw=1.5, label=f"human ({h})")
    for controller, log in logs.items():
        color = CONTROLLER_COLOR.get(controller)
        ax.plot(log["x"], log["y"], color=color, lw=1.5, label=CONTROLLER_LABEL.get(controller, controller))
        ax.plot(log["ref_x"], log["ref_y"], color=color, lw=0.8, ls=":")
        for _, row in log.iloc[::_stride(log, every)].iterrows():
            ax.add_patch(_box(row["x"], row["y"], row["psi"], color))
    for h in human_ids(first):
        for _, row in first.iloc[::_stride(first, every)].iterrows():
            ax.add_patch(_box(row[f"{h}_x"], row[f"{h}_y"], row[f"{h}_psi"], "tab:green"))
    xs = np.concatenate([log["x"].to_numpy() for log in logs.values()]
                        + [first[f"{h}_x"].to_numpy() for h in human_ids(first)])
    ys = np.concatenate([log["y"].to_numpy() for log in logs.values()]
                        + [first[f"{h}_y"].to_numpy() for h in human_ids(first)])
    ax.set_xlim(xs.min() - 5, xs.max() + 5)
    ax.set_ylim(ys.min() - 3, ys.max() + 3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (scale exaggerated)")
    ax.set_title(f"Time-lapse (boxes every {every:g} s; dotted: plan; grey: lane lines of the weaving section)")
    ax.legend(fontsize=7, loc="upper left", ncol=4)
    return _png(fig)


def figure_distributions(summary: pd.DataFrame) -> str:
    import matplotlib.pyplot as plt

    controllers = [c for c in CONTROLLER_ORDER if c in set(summary["controller"])] + sorted(
        set(summary["controller"]) - set(CONTROLLER_ORDER))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for ax, metric, label in ((axes[0], "min_V", "min V [m]"),
                              (axes[1], "mean_lateral_deviation", "mean |lateral deviation| [m]")):
        data = [summary.loc[summary["controller"] == c, metric].replace([np.inf, -np.inf], np.nan).dropna()
                for c in controllers]
        ax.boxplot(data, tick_labels=[CONTROLLER_LABEL.get(c, c) for c in controllers])
        for i, d in enumerate(data, start=1):
            ax.plot(np.full(len(d), i) + np.random.default_rng(i).uniform(-0.08, 0.08, len(d)), d, ".", alpha=0.6)
        ax.set_ylabel(label)
    axes[0].axhline(0.0, color="k", lw=0.8)
    fig.suptitle("Distributions over all runs")
    return _png(fig)


ANIMATION_STEP = 0.2
"""Seconds of simulation between the frames of the report's animations (``weaving_cosim.animation``)."""


def _gif_of(job) -> bytes:
    """GIF bytes of one (log, road, traffic) animation (a module-level function: it runs in a pool)."""
    from weaving_cosim.animation import animation_gif_bytes

    log, road, traffic = job
    return animation_gif_bytes(log, road, every=ANIMATION_STEP, traffic=traffic)


def _animations_html(logs: dict[str, pd.DataFrame], road, out: Path, traffic: dict[str, pd.DataFrame]) -> list[str]:
    """The showcase case animated per controller (``traffic``: its traffic tables, ``runlog.read_traffic``):
    GIFs in ``figures/animation_<controller>.gif`` and embedded in the page."""
    from weaving_cosim.atomic import atomic_write_bytes

    parts = ["<h3>Animation of the showcase case</h3><p>Boxes: robot, humans, traffic (grey); dotted: the plan; "
             "the gauge shows min V and the marker when the safety layer is active.</p>"]
    jobs = [(log, road, traffic.get(controller)) for controller, log in logs.items()]
    workers = min(len(jobs), os.cpu_count() or 1)
    if workers > 1:  # one GIF per process (matplotlib's drawing is the report's cost: ~8 s per GIF)
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            gifs = list(pool.map(_gif_of, jobs))
    else:
        gifs = [_gif_of(job) for job in jobs]
    for controller, gif in zip(logs, gifs):
        atomic_write_bytes(out / "figures" / f"animation_{controller}.gif", gif)
        parts.append(f"<p>{html.escape(CONTROLLER_LABEL.get(controller, controller))}</p>"
                     f"<img src='data:image/gif;base64,{base64.b64encode(gif).decode()}'/>")
    return parts


def _table_html(df: pd.DataFrame) -> str:
    return df.to_html(index=False, float_format=lambda v: f"{v:.3g}", na_rep="-", border=0, classes="t")


def _pairs(store, summary: pd.DataFrame) -> pd.DataFrame:
    """``pairs.pairs_table`` of every run, per controller and sweep factor."""
    by = ["controller", *group_columns(summary)]
    return pairs_table(run_pairs({c: store.read_log(c) for c in summary["case_id"]}, summary, by), by)


def _pairs_html(pairs: pd.DataFrame) -> list[str]:
    return ["<h2>Pairs</h2><p>Every car in range is a pair for the safety layer (the designated humans, and "
            "the SUMO traffic lumped as one pair 'traffic'). Per controller and pair: runs, collisions (rate "
            "with its Wilson 95 % interval), mean and worst min V, the fraction of steps it was the binding "
            "pair, and the fraction of steps with two or more active pair constraints (active2_fraction).</p>",
            _table_html(pairs) if not pairs.empty else "<p>These logs carry no pair columns.</p>"]


def write_report(out_dir: str | Path) -> Path:
    """Write ``report.html``, ``tables/{summary,by_controller,paired}.csv`` and ``figures/*.png`` into the
    batch folder ``out_dir``; returns the report path."""
    from weaving_cosim.atomic import atomic_write_bytes
    from weaving_cosim.batch.store import ResultStore
    from weaving_cosim.cosim import build_network, load_network_map

    out = Path(out_dir)
    meta = out / "sweep.json"
    if not meta.exists():
        raise FileNotFoundError(f"{out} is not a batch folder (no sweep.json)")
    store = ResultStore(out)
    sweep_meta = json.loads(meta.read_text())
    case_ids = [c["case_id"] for c in sweep_meta["cases"]]
    summary = store.summaries(case_ids)
    if summary.empty:
        raise ValueError(f"{out}: no completed case to report on")
    by_controller = headline_table(summary)
    pair_on = [*group_columns(summary), "seed"]
    paired = (paired_comparison(summary, "controller", "tracking",
                                [m for m in ("min_V", "min_distance", "mean_lateral_deviation",
                                             "intervention_fraction") if m in summary.columns], pair_on)
              if "tracking" in set(summary["controller"]) and summary["controller"].nunique() > 1 else pd.DataFrame())
    pairs = _pairs(store, summary)
    tables = out / "tables"
    for name, df in (("summary", summary), ("by_controller", by_controller), ("paired", paired), ("pairs", pairs)):
        atomic_write_bytes(tables / f"{name}.csv", df.to_csv(index=False).encode())

    showcase = _showcase_case(summary)
    logs = {row["controller"]: store.read_log(row["case_id"]) for _, row in showcase.iterrows()}
    traffic = {row["controller"]: read_traffic(store.case_dir(row["case_id"])) for _, row in showcase.iterrows()}
    logs = dict(sorted(logs.items(), key=lambda kv: CONTROLLER_ORDER.index(kv[0])
                       if kv[0] in CONTROLLER_ORDER else 99))
    case_spec = json.loads((store.case_dir(showcase.iloc[0]["case_id"]) / "case.json").read_text())
    network = case_spec["scenario"]["sumo"]["network"]
    eps = float(case_spec["scenario"]["value_function"]["eps"])
    road = load_network_map(build_network(network)).road
    showcase_label = ", ".join(f"{k} = {showcase.iloc[0][k]}" for k in pair_on)
    failed = {k: v for k, v in store.manifest().items() if v.get("status") != "done"}

    figures = [("V over time", figure_value_over_time(logs, eps)),
               ("Time-lapse", figure_time_lapse(logs, road)),
               ("Distributions", figure_distributions(summary))]
    cols = [c for c in ["controller", *group_columns(summary), "n", "collided", "min_V", "min_V_lo", "min_V_hi",
                        "time_V_negative", "min_distance", "intervention_fraction", "mean_lateral_deviation",
                        "max_lateral_deviation", "weave_completed", "control_time_median"]
            if c in by_controller.columns]
    headline_cols = [c for c in ["controller", *group_columns(summary), "n", "collided", "collided_lo",
                                 "collided_hi", "safe_start_n", "collided_given_safe_start",
                                 "collided_given_safe_start_lo", "collided_given_safe_start_hi", "min_V", "min_V_lo", "min_V_hi", "mean_lateral_deviation",
                                 "weave_completed", "intervention_fraction"] if c in by_controller.columns]
    body = [f"<h1>Safety report: {html.escape(sweep_meta['name'])}</h1>",
            f"<p>{len(summary)} of {len(case_ids)} cases complete"
            + (f"; {len(failed)} not done: " + html.escape(", ".join(sorted(failed))) if failed else "")
            + f". Sweep file: <code>{html.escape(sweep_meta['source'])}</code>.</p>",
            "<h2>The answer</h2>", *(f"<p>{html.escape(s)}</p>" for s in result_in_words(summary)),
            "<p>Per controller and sweep factor: means over runs with bootstrap 95 % intervals (_lo, _hi); "
            "collided and weave_completed are rates; safe_start_n counts the runs that started with V(x0) > eps "
            "and collided_given_safe_start is the collision rate among them (Wilson interval).</p>", _table_html(by_controller[headline_cols]),
            "<h2>Paired comparison against tracking-only MPC</h2><p>Mean difference (controller minus "
            "tracking-only) over identical scenario and seed.</p>",
            _table_html(paired) if not paired.empty else "<p>No tracking-only runs to pair with.</p>",
            f"<h2>Showcase case</h2><p>{html.escape(showcase_label)}</p>"]
    for title, img in figures:  # also as PNG files, for slides and quick looks
        atomic_write_bytes(out / "figures" / f"{title.lower().replace(' ', '_').replace('-', '_')}.png",
                           base64.b64decode(img))
    body += [f"<h3>{t}</h3><img src='data:image/png;base64,{img}'/>" for t, img in figures]
    body += _animations_html(logs, road, out, traffic)
    body += _pairs_html(pairs)
    body += ["<h2>All statistics by controller</h2>", _table_html(by_controller[cols])]
    body += ["<h2>All runs</h2>", _table_html(summary)]
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>weaving_cosim report</title><style>"
            "body{font-family:sans-serif;margin:2em;max-width:1200px} table.t{border-collapse:collapse;"
            "font-size:12px} table.t td,table.t th{padding:2px 6px;border-bottom:1px solid #ddd}"
            "img{max-width:100%}</style></head><body>" + "\n".join(body) + "</body></html>")
    path = out / "report.html"
    atomic_write_bytes(path, page.encode())
    return path
