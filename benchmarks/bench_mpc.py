"""Time ``SafeMPC.step`` (interpolation, projection, linearisation, HJI rows, OSQP update and solve) in
closed loop on the scripted swerve scenario, split by whether the HJI constraint was active.

    .venv/bin/python benchmarks/bench_mpc.py [--vf analytic|<preset>] [--repeats 3]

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vf", default="analytic", help="analytic, or an HJI grid preset (e.g. coarse, slew-medium)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--speed", type=float, default=8.0)
    args = ap.parse_args()

    from weaving_cosim.control import NominalTrajectory, SafeMPC, simulate_closed_loop
    from weaving_cosim.reachability.analytic import AnalyticValueFunction

    if args.vf == "analytic":
        vf = AnalyticValueFunction()
    else:
        from weaving_cosim.reachability import load_value_function
        vf = load_value_function(args.vf)
    warm = SafeMPC(vf, NominalTrajectory.arc(args.speed, 0.0, 3.0))  # compile / warm the numba caches
    simulate_closed_loop(warm, [0, 0, 0, args.speed, 0, 0], [[0, 3.7, 0, args.speed]], duration=0.5)
    infos, cpu = [], []
    start = time.perf_counter()
    for _ in range(args.repeats):
        ctrl = SafeMPC(vf, NominalTrajectory.arc(args.speed, 0.0, 10.0))
        step = ctrl.step

        def timed_step(*a, step=step):
            c0 = time.thread_time_ns()
            out = step(*a)
            cpu.append((time.thread_time_ns() - c0) * 1e-6)
            return out

        ctrl.step = timed_step
        res = simulate_closed_loop(ctrl, [0, 0, 0, args.speed, 0, 0], [[0.0, 3.7, 0.0, args.speed]], duration=7.0,
                                   human_policy=swerve, progress=True)
        infos += res.infos
    cpu = np.asarray(cpu)
    wall = time.perf_counter() - start
    active = np.array([i.constrained.any() for i in infos])
    fields = ("total_time", "linearise_time", "safety_time", "update_time", "solve_time")
    print(f"SafeMPC.step, value function: {args.vf}, {len(infos)} steps ({active.sum()} with the HJI constraint "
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
