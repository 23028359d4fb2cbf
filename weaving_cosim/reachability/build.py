"""Grid presets and the cached build of the vehicle games' value functions (7-D ``VehicleGame``, 8-D
``SlewGame``: the preset's or grid's dimension picks the default game).

A grid symmetric on the mirror axes (every preset) is solved on its y >= 0 half with the mirror plane
as a boundary (``symmetry``): half the work, and V exactly symmetric.

``build_value_function`` solves the game on first use (tqdm progress bar) and writes the result to
``cache_dir`` under a name holding a hash of every input (grid, vehicle parameters, human limits,
steer_terms, solver settings, boundary treatment, table resolution and the source of the code that
determines V); later calls with the same inputs return the cached file after verifying its checksum.
"""

from __future__ import annotations

import ast
import datetime
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cache_dir import cache_dir as resolve_cache_dir
from ..vehicles.low_speed import LowSpeedSettings
from ..vehicles.params import X1
from .cache_file import VERSION, write_value_file
from .grid import Grid
from .solver import SolverSettings, solve
from .slew_game import SlewGame
from .symmetry import foldable, half_grid, mirror_reflection, unfold
from .value_function import ValueFunction, verify_value_file
from .vehicle_game import DIRECTION_RES, VehicleGame

RANGES = ((-15.0, 15.0), (-5.0, 5.0), (-math.pi / 2, math.pi / 2), (1.0, 12.0), (-2.0, 2.0), (1.0, 12.0), (-1.0, 1.0))
"""The paper's box over (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r) [m, m, rad, m/s, m/s, m/s, rad/s]."""
AXIS_NAMES = ("x_rel", "y_rel", "psi_rel", "ux", "uy", "v_h", "r")
DELTA_RANGE = (-X1.delta_max, X1.delta_max)
"""The slew grid's steering axis [rad]: the X1's steering limit."""


def vehicle_grid(shape) -> Grid:
    """The paper's box with the given 7 sizes."""
    shape = tuple(shape)
    if len(shape) != 7:
        raise ValueError(f"the vehicle grid needs 7 sizes (x, y, psi, Ux, Uy, v_H, r), got {len(shape)}: {shape}")
    return Grid(tuple(r[0] for r in RANGES), tuple(r[1] for r in RANGES), shape, (False,) * 7, AXIS_NAMES)


STANDSTILL_SPEEDS = (0.0, 12.0)
"""Ux and v_H range [m/s] of the grids that cover stopped cars (``slew_grid(standstill=True)``)."""


def slew_grid(shape, standstill: bool = False, y_half: float | None = None) -> Grid:
    """The paper's box plus the steering axis ``DELTA_RANGE``, with the given 8 sizes (``SlewGame``); with
    ``standstill`` the Ux and v_H axes span ``STANDSTILL_SPEEDS`` (for a game with the low-speed form);
    ``y_half`` [m]: y_rel over [-y_half, y_half] instead of the paper's +-5 m."""
    shape = tuple(shape)
    if len(shape) != 8:
        raise ValueError(f"the slew grid needs 8 sizes (x, y, psi, Ux, Uy, v_H, r, delta), got {len(shape)}: {shape}")
    ranges = RANGES + (DELTA_RANGE,)
    if y_half is not None:
        if not (math.isfinite(y_half) and y_half > 0):
            raise ValueError(f"y_half must be a positive number of metres, got {y_half!r}")
        ranges = ranges[:1] + ((-y_half, y_half),) + ranges[2:]
    if standstill:
        ranges = ranges[:3] + (STANDSTILL_SPEEDS, ranges[4], STANDSTILL_SPEEDS) + ranges[6:]
    return Grid(tuple(r[0] for r in ranges), tuple(r[1] for r in ranges), shape, (False,) * 8, AXIS_NAMES + ("delta",))


@dataclass(frozen=True)
class Preset:
    grid: Grid
    settings: SolverSettings
    note: str
    steer_terms: bool = False
    """The preset's game keeps the bicycle's cos/sin(delta) terms (the plant's model; the paper's dropped them)."""
    low_speed: LowSpeedSettings | None = None
    """The preset's (8-D) game plays the plant's low-speed form (``SlewGame.low_speed``)."""


def _stop_preset(shape, note: str, y_half: float | None = None) -> Preset:
    """A preset of the low-speed slew game (speeds from 0 m/s, the plant's cos/sin(delta) terms and low-speed
    form) solved to 3 s on ``slew_grid(shape, standstill=True, y_half=y_half)``."""
    return Preset(slew_grid(shape, standstill=True, y_half=y_half), SolverSettings(horizon=3.0, tol=1e-3), note,
                  steer_terms=True, low_speed=LowSpeedSettings())


PRESETS = {
    "coarse": Preset(vehicle_grid((9, 9, 7, 5, 5, 5, 5)), SolverSettings(horizon=2.0, tol=1e-3),
                     "354,375 nodes, ENO2/RK2 to 2 s: the test suite's grid (under a minute)"),
    "medium": Preset(vehicle_grid((13, 13, 9, 7, 5, 7, 5)), SolverSettings(horizon=3.0, tol=1e-3),
                     "1,863,225 nodes, ENO2/RK2 to 3 s (a coarse reference grid; the paper's is 13x13x9x9x9x9x9)"),
    "paper": Preset(vehicle_grid((13, 13, 9, 9, 9, 9, 9)), SolverSettings(horizon=5.0, tol=1e-3),
                    "9,979,281 nodes (the paper's grid), ENO2/RK2 to convergence or 5 s (the paper: 3 to 5 s)"),
    "slew-coarse": Preset(slew_grid((9, 9, 7, 5, 5, 5, 5, 5)), SolverSettings(horizon=2.0, tol=1e-3),
                          "8-D slew game, the coarse 7-D axes plus 5 steering nodes (1,771,875 nodes), ENO2/RK2 to 2 s"),
    "slew-medium": Preset(slew_grid((13, 13, 9, 7, 5, 7, 5, 7)), SolverSettings(horizon=3.0, tol=1e-3),
                          "8-D slew game, the medium 7-D axes plus 7 steering nodes (13,042,575 nodes), ENO2/RK2 to 3 s"),
    "slew-medium-steer": Preset(slew_grid((13, 13, 9, 7, 5, 7, 5, 7)), SolverSettings(horizon=3.0, tol=1e-3),
                                "slew-medium with the cos/sin(delta) terms kept (the plant's bicycle; issue 14: 1 "
                                "collision in 65 safe adversarial starts against 5 in 70)",
                                steer_terms=True),
    "slew-medium-stop": _stop_preset((13, 13, 9, 7, 5, 7, 5, 7),
                                     "slew-medium-steer with Ux and v_H from 0 m/s and the plant's low-speed form of "
                                     "the robot (stopped and crawling cars on the grid, issue 14): the demo's V"),
    "slew-wide-stop": _stop_preset((13, 19, 9, 7, 5, 7, 5, 7),
                                   "slew-medium-stop with y_rel over +-7.5 m at the same 0.83 m spacing (19,062,225 "
                                   "nodes): a car one lane and a half away and turning in is on the grid (issue 14's "
                                   "acceptance sweep: 3 collisions in 204 safe starts against 2 on slew-medium-stop, "
                                   "so not the scenarios' V)", y_half=7.5),
    "slew-speed-stop": _stop_preset((13, 13, 9, 11, 5, 11, 5, 7),
                                    "slew-medium-stop with 11 nodes on Ux and v_H (1.2 m/s apart, 32,207,175 nodes): "
                                    "the merge scenarios' and the acceptance sweep's V (issue 14: 0 collisions in 198 "
                                    "safe starts, where slew-medium-stop's rear-end chases collided)"),
    "slew-paper": Preset(slew_grid((13, 13, 9, 9, 9, 9, 9, 7)), SolverSettings(horizon=5.0, tol=1e-3),
                         "8-D slew game, the paper's axes plus 7 steering nodes (69,854,967 nodes), ENO2/RK2 to 5 s"),
}

_SOURCES = ("reachability/solver.py", "reachability/schemes.py", "reachability/vehicle_game.py",
            "reachability/game.py", "reachability/grid.py", "reachability/relative_dynamics.py", "reachability/symmetry.py",
            "vehicles/bicycle.py", "vehicles/low_speed.py", "vehicles/tires.py", "vehicles/params.py", "geometry.py")
"""The sources that determine V of every game."""
_GAME_SOURCES = {"vehicle": (), "slew": ("reachability/slew_game.py",)}
"""The further sources of each game (``VehicleGame.name``)."""


def _code_only(source: str) -> str:
    """The module's syntax tree without its string statements (docstrings, attribute docs; comments are not
    in the tree): edits to prose keep the caches."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            kept = [s for s in body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)
                                            and isinstance(s.value.value, str))]
            node.body = kept or [ast.Pass()]
    return ast.dump(tree)


def code_hash(game_name: str = "vehicle") -> str:
    """SHA-256 (16 hex digits) of the code (not the docstrings or comments) of the sources that determine the
    V of the game named ``game_name``."""
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for rel in _SOURCES + _GAME_SOURCES[game_name]:
        digest.update(rel.encode())
        digest.update(_code_only((root / rel).read_text()).encode())
    return digest.hexdigest()[:16]


def resolve(preset_or_grid, settings: SolverSettings | None) -> tuple[str, Grid, SolverSettings]:
    """(name, grid, settings) from a preset name, a Grid or a 7- or 8-sequence of sizes."""
    if isinstance(preset_or_grid, str):
        if preset_or_grid not in PRESETS:
            raise ValueError(f"unknown grid preset {preset_or_grid!r}; choose one of {sorted(PRESETS)}")
        preset = PRESETS[preset_or_grid]
        return preset_or_grid, preset.grid, settings or preset.settings
    if isinstance(preset_or_grid, Grid):
        grid = preset_or_grid
    else:
        sizes = tuple(preset_or_grid)
        grid = slew_grid(sizes) if len(sizes) == 8 else vehicle_grid(sizes)
    return "custom", grid, settings or SolverSettings()


def default_game(ndim: int, steer_terms: bool = False, low_speed=None) -> VehicleGame:
    """The game of a ``ndim``-D grid: 7 ``VehicleGame``, 8 ``SlewGame`` (``low_speed`` only for the 8-D one)."""
    if ndim == 8:
        return SlewGame(steer_terms=steer_terms, low_speed=low_speed)
    return VehicleGame(steer_terms=steer_terms)


def game_for(grid: Grid, game: VehicleGame | None = None, preset: str | None = None) -> VehicleGame:
    """``game``, or the default game of the grid's dimension (``default_game``, with the ``steer_terms`` and
    ``low_speed`` of ``preset`` when that names one of ``PRESETS``), checked against the grid."""
    if game is None:
        spec = PRESETS.get(preset) if preset is not None else None
        game = default_game(grid.ndim, spec.steer_terms if spec is not None else False,
                            spec.low_speed if spec is not None else None)
    if not isinstance(game, VehicleGame):
        raise ValueError(f"game must be a VehicleGame or SlewGame, got {type(game).__name__}")
    if game.ndim != grid.ndim:
        raise ValueError(f"the {game.name} game ({type(game).__name__}) is {game.ndim}-D but the grid "
                         f"{grid.shape} has {grid.ndim} axes")
    return game


def cache_key(grid: Grid, game: VehicleGame, settings: SolverSettings) -> str:
    """Hash of every input of the build (see the module doc)."""
    spec = {"version": VERSION, "grid": grid.to_dict(), "dynamics": game.description(),
            "settings": settings.to_dict(), "boundary": list(game.boundary(grid)), "table_res": DIRECTION_RES,
            "folded": foldable(grid), "code": code_hash(game.name)}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def cache_path(preset_or_grid="paper", game: VehicleGame | None = None, settings: SolverSettings | None = None,
               cache_dir=None, name: str | None = None) -> Path:
    """The cache file of these inputs in ``cache_dir`` (None: the folder of ``weaving_cosim.cache_dir``), named
    ``<name>-<key>.npz`` (``name`` None: the preset's, or 'custom')."""
    resolved, grid, settings = resolve(preset_or_grid, settings)
    game = game_for(grid, game, resolved)
    return resolve_cache_dir(cache_dir) / f"{name or resolved}-{cache_key(grid, game, settings)}.npz"


def check_cached(path: Path, grid: Grid) -> Path:
    """``path`` after ``verify_value_file`` (format, checksum, finite values, a ``grid.ndim``-D grid); a
    ValueError naming the file and saying how to rebuild it otherwise."""
    try:
        verify_value_file(path, ndim=grid.ndim)
    except ValueError as exc:
        raise ValueError(f"cached {exc}; rebuild it: rerun `weaving-cosim hji build` with --force "
                         f"(force=True in Python), or delete the file") from None
    return path


def build_value_function(preset_or_grid="paper", game: VehicleGame | None = None,
                         settings: SolverSettings | None = None, cache_dir=None, progress: bool = True,
                         force: bool = False, name: str | None = None) -> Path:
    """Path of the cached value function for these inputs, solving and writing it first if needed.

    ``preset_or_grid``: a name of ``PRESETS``, a 7-D or 8-D ``Grid`` or 7 / 8 sizes over the paper's box
    (plus ``DELTA_RANGE``); ``game`` None: the grid's default game (``game_for``).  A cached file that
    fails verification raises, saying to delete it or pass ``force=True`` (``check_cached``); ``name`` names
    the file (``cache_path``)."""
    resolved, grid, settings = resolve(preset_or_grid, settings)
    name = name or resolved
    game = game_for(grid, game, resolved)
    path = cache_path(grid, game, settings, cache_dir, name)
    if path.exists() and not force:
        return check_cached(path, grid)
    code = code_hash(game.name)  # of the sources this build runs with
    start = time.perf_counter()
    table = game.table(grid)
    table_time = time.perf_counter() - start
    folded = foldable(grid)
    solve_grid = half_grid(grid) if folded else grid
    v0 = game.terminal_value(solve_grid)
    result = solve(solve_grid, game.dynamics(solve_grid, table), v0, settings, boundary=game.boundary(solve_grid),
                   reflection=mirror_reflection(grid.ndim) if folded else None, progress=progress)
    values = unfold(result.values, grid) if folded else result.values
    meta = {"grid": grid.to_dict(), "game": game.name, "dynamics": game.description(), "solver": settings.to_dict(),
            "boundary": list(game.boundary(grid)), "folded": folded, "convergence": result.record(),
            "robot_table": {"res": table.res, "certified": table.certified,
                            "gap_per_unit_gradient_max": float(np.max(table.gap)), "build_time_s": table_time},
            "terminal_min": float(v0.min()), "preset": name, "key": path.stem.split("-")[-1], "code": code,
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    return write_value_file(path, values, meta)


def load_value_function(preset_or_grid="paper", game: VehicleGame | None = None,
                        settings: SolverSettings | None = None, cache_dir=None, out_of_grid: str = "conservative",
                        progress: bool = True, interpolation: str = "multilinear") -> ValueFunction:
    """``open_value_function(build_value_function(...), game)``."""
    resolved, grid, settings = resolve(preset_or_grid, settings)
    game = game_for(grid, game, resolved)
    return open_value_function(build_value_function(preset_or_grid, game, settings, cache_dir, progress), game,
                               out_of_grid, interpolation)


def open_value_function(path, game: VehicleGame | None = None, out_of_grid: str = "conservative",
                        interpolation: str = "multilinear") -> ValueFunction:
    """``ValueFunction.load(path)`` checked against ``game`` (default ``VehicleGame()``): a 7-D file where the
    8-D ``SlewGame`` is expected, or the reverse, raises ValueError naming the file and both dimensions;
    then the model (``params``, ``human_limits``, ``steer_terms``, a slew game's ``low_speed``) must match the
    file's."""
    game = VehicleGame() if game is None else game
    if not isinstance(game, VehicleGame):
        raise ValueError(f"game must be a VehicleGame or SlewGame, got {type(game).__name__}")
    vf = ValueFunction.load(path, out_of_grid, ndim=game.ndim, params=game.params,
                            human_limits=game.human_limits, steer_terms=game.steer_terms,
                            interpolation=interpolation)
    have, want = vf.metadata.get("dynamics", {}).get("low_speed"), game.description().get("low_speed")
    if have != want:
        raise ValueError(f"value-function file {path} does not match the requested model: low_speed: file {have!r}, "
                         f"expected {want!r}")
    return vf
