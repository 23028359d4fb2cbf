"""Time ``SafeMPC.step`` (interpolation, projection, linearisation, HJI rows, OSQP update and solve) in
closed loop on the scripted swerve scenario, split by whether the HJI constraint was active.

    .venv/bin/python benchmarks/bench_mpc.py [--vf analytic|<preset>] [--repeats 3] [--hji-lead 1.0]
                                             [--interpolation residual]
    .venv/bin/python benchmarks/bench_mpc.py --pairs 1,2,4 [--traffic 10] [--vf coarse|paper]

``--pairs``: the step with n = 1, 2, 4 active pair constraints (humans beside left, beside right, behind,
ahead of the robot at its speed, each with a usable V below a wide eps = 8 m so that every one holds HJI
rows on every step), plus ``--traffic`` cars beyond the grid's reach (evaluated in the same pairs call,
V = +inf), 3 s closed loop per repeat, one ``SafeMPC`` (``max_humans`` = 4) throughout: the QP is sized once.

``--vf <preset>`` (``coarse``, ``medium``, ``paper``, or an 8-D slew-game preset such as ``slew-medium``: the
HJI rows act through the steering rate) uses the reachability cache (built on first use).  Quotes medians and p99 in ms
of wall time (``StepInfo`` split) and of the calling thread's CPU time for the whole step (immune to
preemption by other processes on a loaded machine; OSQP and the kernels run in the calling thread).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def swerve(t, humans, omega=0.3):
    w = -omega if 1.0 < t < 2.0 else omega if 2.0 < t < 4.0 else -omega if 4.0 < t < 5.0 else 0.0
    return np.tile([w, 0.0], (humans.shape[0], 1))


def value_function(name: str):
    if name == "analytic":
        from weaving_cosim.reachability.analytic import AnalyticValueFunction
        return AnalyticValueFunction()
    if name.endswith(".npz"):  # a cache file, e.g. one built by an earlier commit
        from weaving_cosim.reachability import ValueFunction
        return ValueFunction.load(name)
    from weaving_cosim.reachability import load_value_function
    return load_value_function(name)


def cpu_timed(ctrl, cpu: list) -> None:
    """Wrap ``ctrl.step`` to append the calling thread's CPU time of each step [ms] to ``cpu``."""
    step = ctrl.step

    def timed_step(*a):
        c0 = time.thread_time_ns()
        out = step(*a)
        cpu.append((time.thread_time_ns() - c0) * 1e-6)
        return out

    ctrl.step = timed_step


PAIR_OFFSETS = ((0.0, 3.7), (0.0, -3.7), (-9.0, 0.0), (10.0, 0.0))
"""(x, y) [m] of the pairs around the robot, in the order they are added."""


def pairs_benchmark(args) -> None:
    """Median / p99 step time grouped by the number of pairs that held HJI rows on the step (module docstring)."""
    from dataclasses import replace

    from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, simulate_closed_loop

    vf = value_function(args.vf)
    settings = replace(MPCSettings(), eps=8.0, max_humans=4)
    far = [(30.0 + 12.0 * i, 3.7 * (i % 3 - 1), 0.0, args.speed) for i in range(args.traffic)]
    infos, cpu = [], []
    for n in (int(x) for x in args.pairs.split(",")):
        humans = [(dx, dy, 0.0, args.speed) for dx, dy in PAIR_OFFSETS[:n]] + far
        ctrl = SafeMPC(vf, NominalTrajectory.arc(args.speed, 0.0, 10.0), settings=settings)
        simulate_closed_loop(ctrl, [0, 0, 0, args.speed, 0, 0], humans, duration=0.3)  # warm caches
        cpu_timed(ctrl, cpu)
        for _ in range(args.repeats):
            ctrl.reset()
            infos += simulate_closed_loop(ctrl, [0, 0, 0, args.speed, 0, 0], humans, duration=3.0).infos
    cpu = np.asarray(cpu)
    active = np.array([int(i.constrained.sum()) for i in infos])
    print(f"SafeMPC.step by active pair constraints, value function: {args.vf}, pairs {args.pairs} plus "
          f"{args.traffic} far cars, {len(infos)} steps, load average "
          f"{' / '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'active':>7s}{'steps':>7s}{'full step':>22s}{'safety part':>22s}{'OSQP solve':>22s}{'thread CPU':>22s}"
          f"{'iterations':>12s}   (ms: median / p99)")
    for k in sorted(set(active.tolist())):
        mask = active == k
        row = f"{k:7d}{mask.sum():7d}"
        for f in ("total_time", "safety_time", "solve_time"):
            x = np.array([getattr(i, f) for i, m in zip(infos, mask) if m]) * 1e3
            row += f"{np.median(x):12.3f} / {np.percentile(x, 99):6.3f}"
        row += f"{np.median(cpu[mask]):12.3f} / {np.percentile(cpu[mask], 99):6.3f}"
        it = np.array([i.iterations for i, m in zip(infos, mask) if m])
        print(row + f"{np.median(it):7.0f} / {np.percentile(it, 99):3.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vf", default="analytic",
                    help="analytic, an HJI grid preset (e.g. coarse, slew-medium) or a value-function file (.npz)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--speed", type=float, default=8.0)
    ap.add_argument("--pairs", default="", help="comma-separated numbers of active pair constraints")
    ap.add_argument("--traffic", type=int, default=10, help="far cars beside the pairs (with --pairs)")
    ap.add_argument("--interpolation", default="multilinear",
                    help="ValueFunction.interpolation of a grid value function (multilinear, conservative, residual)")
    ap.add_argument("--hji-lead", type=float, default=0.0,
                    help="MPCSettings.hji_lead [s] (the look-ahead HJI trigger; 0: the paper's V <= eps)")
    args = ap.parse_args()
    if args.pairs:
        return pairs_benchmark(args)

    from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, simulate_closed_loop

    vf = value_function(args.vf)
    if args.vf != "analytic":
        vf = vf.with_interpolation(args.interpolation)
    settings = MPCSettings(hji_lead=args.hji_lead)
    warm = SafeMPC(vf, NominalTrajectory.arc(args.speed, 0.0, 3.0), settings=settings)  # compile / warm numba
    simulate_closed_loop(warm, [0, 0, 0, args.speed, 0, 0], [[0, 3.7, 0, args.speed]], duration=0.5)
    infos, cpu = [], []
    start = time.perf_counter()
    for _ in range(args.repeats):
        ctrl = SafeMPC(vf, NominalTrajectory.arc(args.speed, 0.0, 10.0), settings=settings)
        cpu_timed(ctrl, cpu)
        res = simulate_closed_loop(ctrl, [0, 0, 0, args.speed, 0, 0], [[0.0, 3.7, 0.0, args.speed]], duration=7.0,
                                   human_policy=swerve, progress=True)
        infos += res.infos
    cpu = np.asarray(cpu)
    wall = time.perf_counter() - start
    active = np.array([i.constrained.any() for i in infos])
    fields = ("total_time", "linearise_time", "safety_time", "update_time", "solve_time")
    print(f"SafeMPC.step, value function: {args.vf} ({getattr(vf, 'interpolation', 'analytic')}), hji_lead {args.hji_lead:g} s, {len(infos)} steps ({active.sum()} with the HJI constraint "
          f"active), closed-loop wall {wall:.1f} s, load average {' / '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'':10s}" + "".join(f"{f.replace('_time', ''):>22s}" for f in fields) + f"{'iterations':>16s}"
          + f"{'thread CPU (total)':>24s}")
    for label, mask in (("inactive", ~active), ("active", active), ("all", np.ones_like(active))):
        if not mask.any():
            continue
        row = f"{label:10s}"
        for f in fields:
            x = np.array([getattr(i, f) for i, m in zip(infos, mask) if m]) * 1e3
            row += f"{np.median(x):10.3f} / {np.percentile(x, 99):7.3f} ms"
        it = np.array([i.iterations for i, m in zip(infos, mask) if m])
        row += f"{np.median(it):8.0f} / {np.percentile(it, 99):5.0f}"
        row += f"{np.median(cpu[mask]):10.3f} / {np.percentile(cpu[mask], 99):7.3f} ms"
        print(row)
    print("(median / p99; modes:", {m: sum(i.mode == m for i in infos) for m in {i.mode for i in infos}}, ")")


if __name__ == "__main__":
    main()
