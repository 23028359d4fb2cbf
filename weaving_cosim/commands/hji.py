"""``weaving-cosim hji build|info|plot``: build, inspect and plot cached HJI value functions."""

from __future__ import annotations

import argparse
import dataclasses

from ..cache_dir import add_cache_dir_argument


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hji", help="HJI reachability: build, inspect and plot cached value functions",
                       description="Solve the robot/human HJI game on a grid and cache V (hji_cache/).")
    hsub = p.add_subparsers(dest="hji_command", metavar="ACTION")

    b = hsub.add_parser("build", help="solve the game and write the cache file (skipped if cached)")
    b.add_argument("--preset", default="paper",
                   help="grid preset: coarse, medium, paper (7-D) or slew-coarse, slew-medium, slew-medium-steer "
                        "(its game with the cos/sin(delta) terms), slew-medium-stop (that game with speeds from "
                        "0 m/s and the low-speed robot), slew-speed-stop (and 11 nodes on Ux and v_H: the merge "
                        "scenarios' V), slew-wide-stop (and y_rel over +-7.5 m), slew-paper (8-D slew game, "
                        "steering angle as a state; default paper), or a speed-band set: bands-cheap, "
                        "bands-paper, bands-slew-cheap, bands-slew-medium, bands-slew-speed (and 9 nodes on Ux "
                        "and v_H, and two cross boxes for pairs of unequal speeds) (reachability.bands; one cached "
                        "file per band)")
    b.add_argument("--shape", default=None,
                   help="7 comma-separated sizes over the paper's box, e.g. 9,9,7,5,5,5,5, or 8 for the slew game "
                        "(the last over the steering range) (overrides --preset)")
    b.add_argument("--order", type=int, choices=(1, 2), default=None,
                   help="accuracy: 1 = first-order upwind + forward Euler (quick looks), 2 = ENO2 + TVD-RK2 "
                        "(default; the controllers' cache)")
    b.add_argument("--dissipation", choices=("local", "global"), default=None, help="Lax-Friedrichs variant")
    b.add_argument("--horizon", type=float, default=None, help="maximum backward time [s] (preset default 5)")
    b.add_argument("--tol", type=float, default=None, help="convergence tolerance on max |dV| per second")
    b.add_argument("--steer-terms", action="store_true", help="keep the cos/sin(delta) terms (sampled steering)")
    add_cache_dir_argument(b)
    b.add_argument("--force", action="store_true", help="rebuild even if a cached file exists")
    b.add_argument("--workers", type=int, default=1,
                   help="band sets: local worker processes building bands in parallel (default 1)")
    b.add_argument("--scheduler", default=None,
                   help="band sets: Dask scheduler address (e.g. tcp://host:8786) to build the bands on; needs the "
                        "'dask' extra")
    b.set_defaults(func=run_build)

    i = hsub.add_parser("info", help="verify a cache file and print what it holds")
    i.add_argument("file")
    i.add_argument("--ndim", type=int, default=None, help="fail unless the value function has this dimension")
    i.set_defaults(func=run_info)

    q = hsub.add_parser("plot", help="PNG of V over (x_rel, y_rel) slices, like the paper's figure 3")
    q.add_argument("file")
    q.add_argument("--out", default=None, help="PNG path (default: FILE with .png)")
    q.add_argument("--ux", type=float, default=8.0, help="robot speed Ux [m/s] (default 8)")
    q.add_argument("--vh", default="6,8,10", help="comma-separated human speeds, one panel each (default 6,8,10)")
    q.add_argument("--psi", type=float, default=0.0, help="relative heading [rad] (default 0)")
    q.add_argument("--uy", type=float, default=0.0, help="robot lateral speed [m/s] (default 0)")
    q.add_argument("--r", type=float, default=0.0, help="robot yaw rate [rad/s] (default 0)")
    q.add_argument("--delta", default="-0.1,0,0.1",
                   help="8-D slew game only: comma-separated steering angles [rad], one column each (default -0.1,0,0.1; "
                        "a leading minus needs the = form: --delta=-0.2,0.2)")
    q.set_defaults(func=run_plot)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _settings(args, base):
    from dataclasses import replace

    changes = {}
    if args.order is not None:
        changes.update(space_order=args.order, time_order=args.order)
    if args.dissipation is not None:
        changes["dissipation"] = args.dissipation
    if args.horizon is not None:
        changes["horizon"] = args.horizon
    if args.tol is not None:
        changes["tol"] = args.tol
    return replace(base, **changes)


def run_build(args: argparse.Namespace) -> int:
    from ..cache_dir import cache_dir as resolve_cache_dir
    from ..reachability.build import PRESETS, build_value_function, cache_path, check_cached, game_for, resolve
    from ..reachability.solver import SolverSettings

    from ..reachability.bands import BAND_SETS

    if args.shape is None and args.preset in BAND_SETS:
        return run_band_build(args)
    if args.shape is not None:
        try:
            target = tuple(int(s) for s in args.shape.split(","))
        except ValueError as exc:
            raise ValueError(f"--shape must be 7 or 8 comma-separated integers, got {args.shape!r}") from exc
        base = SolverSettings()
    else:
        if args.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {sorted(PRESETS) + sorted(BAND_SETS)}, got {args.preset!r}")
        target, base = args.preset, PRESETS[args.preset].settings
    settings = _settings(args, base)
    cache_dir = resolve_cache_dir(args.cache_dir)
    name, grid, _ = resolve(target, settings)
    preset_game = game_for(grid, preset=name)
    game = dataclasses.replace(preset_game, steer_terms=args.steer_terms or preset_game.steer_terms)
    path = cache_path(target, game, settings, cache_dir)
    cached = path.exists() and not args.force
    if cached:
        check_cached(path, grid)  # a broken file: the error says to pass --force or delete it
    print(f"HJI {game.name} game, {name} grid {grid.shape} ({grid.size:,} nodes), order {settings.space_order}/"
          f"{settings.time_order}, horizon {settings.horizon:g} s: {'cached (verified)' if cached else 'building'} {path}")
    if not cached:
        build_value_function(target, game, settings, cache_dir, progress=True, force=True)
    print(path)
    return 0


def run_band_build(args: argparse.Namespace) -> int:
    """``hji build --preset <band set>``: every band as its own task (``reachability.band_build``)."""
    from ..reachability.band_build import build_band_set
    from ..reachability.bands import BAND_SETS

    if args.order is not None or args.dissipation or args.horizon is not None or args.tol is not None or args.steer_terms:
        raise ValueError(f"--preset {args.preset}: a band set fixes its solver settings; drop --order, --dissipation, "
                         "--horizon, --tol and --steer-terms")
    band_set = BAND_SETS[args.preset]
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local worker(s)"
    print(f"HJI band set {band_set.name}: {len(band_set.bands)} bands "
          f"({', '.join(b.label for b in band_set.bands)} m/s) on {where}")
    records = build_band_set(args.preset, workers=args.workers, scheduler=args.scheduler, cache_dir=args.cache_dir,
                             force=args.force)
    for rec in records:
        print(rec["path"])
    return 0


def run_info(args: argparse.Namespace) -> int:
    from ..reachability.value_function import verify_value_file

    values, meta, model = verify_value_file(args.file, args.ndim)  # the checks of ValueFunction.load
    g = model.grid
    print(f"{args.file}: format {meta['format']} v{meta['version']}, created {meta.get('created')}, "
          f"preset {meta.get('preset')}, code {meta.get('code')}; verified ({g.ndim}-D)")
    for name, lo, hi, n in zip(g.names, g.lo, g.hi, g.shape):
        print(f"  {name:8s} [{lo:8.3f}, {hi:8.3f}] x {n}")
    if "convergence" not in meta:
        print(f"  nodes {values.size:,}; no solver record; V: min {values.min():.3f}, max {values.max():.3f}")
        return 0
    try:
        _print_record(meta, values)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{args.file}: incomplete solver record in its metadata ({exc!r})") from None
    return 0


def _print_record(meta: dict, values) -> None:
    import numpy as np

    conv, solver = meta["convergence"], meta["solver"]
    print(f"  nodes {values.size:,}; solver: space order {solver['space_order']}, time order {solver['time_order']}, "
          f"{solver['dissipation']} LF, cfl {solver['cfl']}, tube {solver['tube']}, "
          f"{'solved on the y >= 0 half (mirror)' if meta.get('folded') else 'solved on the full grid'}")
    print(f"  horizon reached {conv['time']:.3f} s of {solver['horizon']:g} s in {conv['steps']} steps "
          f"(dt {conv['dt']:.4g} s), converged {conv['converged']} (tol {solver['tol']}); wall {conv['wall_time_s']:.1f} s, "
          f"sweep {conv['sweep_time_s'] * 1e3:.1f} ms")
    print("  max |dV| per check: " + ", ".join(f"{t:.1f} s: {c:.3g}" for t, c in conv["history"]))
    dyn = meta["dynamics"]
    slew = f", steering slew limit {dyn['params']['delta_rate_max']:g} rad/s" if dyn["name"] == "slew" else ""
    if dyn.get("low_speed"):
        ls = dyn["low_speed"]
        slew += f", low-speed robot (kinematic below {ls['v_kin']:g} m/s, blended to {ls['v_dyn']:g} m/s)"
    print(f"  game {dyn['name']} ({len(meta['grid']['shape'])}-D){slew}, steer_terms {dyn.get('steer_terms')}; "
          f"robot table {meta.get('robot_table')}")
    print(f"  V: min {values.min():.3f} (terminal min {meta.get('terminal_min', float('nan')):.3f}), max {values.max():.3f}, "
          f"unsafe (V <= 0) {np.mean(values <= 0) * 100:.1f} % of nodes")


def _floats(text: str, flag: str) -> list[float]:
    try:
        return [float(s) for s in text.split(",")]
    except ValueError as exc:
        raise ValueError(f"{flag} must be comma-separated numbers, got {text!r}") from exc


def run_plot(args: argparse.Namespace) -> int:
    """V over (x_rel, y_rel): one row per human speed; for the 8-D slew game one column per steering angle."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..atomic import atomic_write
    from ..reachability.value_function import ValueFunction

    vf = ValueFunction.load(args.file, out_of_grid="clamp")
    if vf.grid.ndim not in (7, 8):
        raise ValueError(f"value-function file {args.file}: plot needs the 7-D vehicle or 8-D slew value function, "
                         f"got {vf.grid.ndim} axes")
    speeds = _floats(args.vh, "--vh")
    deltas = _floats(args.delta, "--delta") if vf.grid.ndim == 8 else [None]
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".png")
    g = vf.grid
    xs = np.linspace(g.lo[0], g.hi[0], 241)
    ys = np.linspace(g.lo[1], g.hi[1], 121)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    fig, axes = plt.subplots(len(speeds), len(deltas), figsize=(8.0 * len(deltas), 2.9 * len(speeds)), squeeze=False)
    for row, vh in enumerate(speeds):
        for col, delta in enumerate(deltas):
            ax = axes[row, col]
            pose = (X, Y, args.psi, args.ux, args.uy, vh, args.r) + (() if delta is None else (delta,))
            V = vf.evaluate(np.stack(np.broadcast_arrays(*pose), -1)).value
            cs = ax.contourf(X, Y, V, levels=np.linspace(-3, 6, 19), cmap="RdYlGn", extend="both")
            ax.contour(X, Y, V, levels=[0.0], colors="k", linewidths=1.5)
            ax.add_patch(plt.Rectangle((-vf.params.length / 2, -vf.params.width / 2), vf.params.length,
                                       vf.params.width, fill=False, color="b", lw=1.2))
            steer = "" if delta is None else f", delta = {delta:g} rad"
            ax.set_title(f"Ux = {args.ux:g} m/s, v_H = {vh:g} m/s, psi_rel = {args.psi:g}{steer}", fontsize=9)
            ax.set_xlabel("x_rel [m] (human ahead > 0)")
            ax.set_ylabel("y_rel [m]")
            ax.set_aspect("equal")
    fig.colorbar(cs, ax=axes.ravel().tolist(), label="V [m] (black: V = 0, unsafe inside)")
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    print(out)
    return 0
