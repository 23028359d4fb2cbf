"""The objects a scenario names: value function, controller (registry ``CONTROLLERS``), planner, and the
adversarial human's policy.

Each is built (or its absence reported) before SUMO starts, with an error naming the scenario file and key.
A controller is one class in ``CONTROLLERS`` (``@controller``, a ``Controller``) declaring its ``name``,
whether it ``needs_value_function`` and the control class it builds; its parameters are the ``MPCSettings``
fields, set by the scenario's ``[robot.mpc]`` table (``scenario``).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

from ..spec import registrar

CONTROLLERS: dict[str, type] = {}
"""Controller name -> class (``name``, ``needs_value_function``, ``build``)."""


controller = registrar(CONTROLLERS)
"""Class decorator: register a controller class under its ``name``."""


class Controller:
    """A registry entry: ``name``, ``needs_value_function`` and ``target``, the class of ``weaving_cosim.control``
    built as ``target(value_function, settings=...)`` (or ``target(settings=..., value_function=...)`` when
    the value function is optional)."""

    name: ClassVar[str]
    needs_value_function: ClassVar[bool]
    target: ClassVar[str]

    @classmethod
    def build(cls, value_function, settings):
        from .. import control

        target = getattr(control, cls.target)
        if cls.needs_value_function:
            return target(value_function, settings=settings)
        return target(settings=settings, value_function=value_function)


@controller
class Tracking(Controller):
    """Tracking-only MPC; it still monitors V when a value function is given."""
    name, needs_value_function, target = "tracking", False, "TrackingMPC"


@controller
class Safe(Controller):
    """MPC with the linearised HJI constraint."""
    name, needs_value_function, target = "safe", True, "SafeMPC"


@controller
class Switching(Controller):
    """Tracking MPC switching to the optimal avoidance input."""
    name, needs_value_function, target = "switching", True, "SwitchingController"


def resolve_path(scenario, path: str) -> Path:
    """``path`` as given, else relative to the scenario file's folder."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p
    return Path(scenario.source).parent / p


def _needs_value_function(scenario) -> list[str]:
    from .humans import BEHAVIOURS

    rc = scenario.robot
    needs = [f"robot.controller = {rc.controller!r}"] if CONTROLLERS[rc.controller].needs_value_function else []
    return needs + [f"humans.{i}.behaviour = {h.behaviour!r}" for i, h in enumerate(scenario.humans)
                    if getattr(BEHAVIOURS[h.behaviour], "needs_value_function", False)]


def make_value_function(scenario, cache_dir=None):
    """The scenario's value function (None when ``value_function.path`` is '' and nothing needs one).

    ``path``: a cache file (absolute, or relative to the working directory or the scenario file), 'auto'
    (the HJI value function on the paper's grid, ``reachability.load_value_function``: built on first use
    into the cache folder of ``weaving_cosim.cache_dir``, which can take long), 'auto:<preset>' (another
    grid preset, e.g. 'auto:coarse', or an 8-D slew-game preset, 'auto:slew-medium'), 'auto:<band set>' (a
    speed-band set, ``reachability.bands``: a ``BandedValueFunction``, its bands built on first use), or
    'analytic' (``reachability.analytic.AnalyticValueFunction``: a look-ahead clearance stand-in, not a
    reachability result).
    """
    src, path = scenario.source, scenario.value_function.path
    needs = _needs_value_function(scenario)
    if not path:
        if needs:
            raise ValueError(f"{src}: key 'value_function.path' is empty but {', '.join(needs)} needs a value "
                             "function (a cache file path, or 'auto')")
        return None
    if path == "analytic":
        from ..reachability.analytic import AnalyticValueFunction

        return AnalyticValueFunction()
    if path == "auto" or path.startswith("auto:"):
        from ..cache_dir import cache_dir as resolve_cache_dir
        from ..control.inputs import VALUE_DIMS as STATE_DIMS
        from ..reachability import PRESETS, load_value_function
        from ..reachability.bands import BAND_SETS

        preset = path.partition(":")[2] or "paper"
        dims = {**{p: g.grid.ndim for p, g in PRESETS.items()}, **{b: s.bands[0].grid.ndim for b, s in BAND_SETS.items()}}
        usable = sorted(p for p, n in dims.items() if n in STATE_DIMS)
        if preset not in usable:
            raise ValueError(f"{src}: key 'value_function.path' = {path!r}: "
                             + (f"preset {preset!r} is {dims[preset]}-D; the controllers use a 7-D or 8-D value "
                                "function" if preset in dims else f"unknown HJI grid preset {preset!r}")
                             + f" (choose 'auto' or one of {', '.join('auto:' + p for p in usable)})")
        if preset in BAND_SETS:
            from ..reachability.band_build import load_band_set

            return load_band_set(preset, resolve_cache_dir(cache_dir), scenario.value_function.out_of_grid,
                                 interpolation=scenario.value_function.interpolation)
        return load_value_function(preset, cache_dir=resolve_cache_dir(cache_dir),
                                   out_of_grid=scenario.value_function.out_of_grid,
                                   interpolation=scenario.value_function.interpolation)
    from ..control.inputs import VALUE_DIMS as STATE_DIMS
    from ..reachability.value_function import ValueFunction

    file = resolve_path(scenario, path)
    if not file.is_file():
        raise ValueError(f"{src}: key 'value_function.path': value-function file {file} does not exist")
    vf = ValueFunction.load(file, scenario.value_function.out_of_grid,
                            interpolation=scenario.value_function.interpolation)
    if vf.grid.ndim not in STATE_DIMS:
        raise ValueError(f"{src}: key 'value_function.path': value-function file {file} holds a {vf.grid.ndim}-D "
                         f"value function; the controllers take a 7-D or 8-D one (the slew game's)")
    return vf


def mpc_settings(scenario):
    """``MPCSettings`` at the scenario's control period and eps, with its ``[robot.mpc]`` keys."""
    from ..control import MPCSettings

    return MPCSettings(period=scenario.robot.control_dt, eps=scenario.value_function.eps, **dict(scenario.robot.mpc))


def make_controller(scenario, value_function):
    """The controller named by ``robot.controller`` (registry ``CONTROLLERS``) with ``mpc_settings``; a
    banded value function reaches it as its ``tracked()`` view (per-pair band hysteresis, rows = humans)."""
    if hasattr(value_function, "tracked"):
        value_function = value_function.tracked()
    return CONTROLLERS[scenario.robot.controller].build(value_function, mpc_settings(scenario))


FAST_ROAD_BAND = 0.8
"""On a section faster than the reward's default band, the planner's speed band is [this x L, L] for the limit L."""


def planner_settings(scenario, road=None):
    """``PlannerSettings`` with the scenario seed (its RNG draws the human samples), ``[robot.planner]`` and
    ``[robot.planner.reward]``.  The reward's speed band follows the road where the scenario sets neither end of
    it: on a section whose speed limit L (``road.speed_limit``) lies above the default v_max (12 m/s, the paper's
    scale), v_min = ``FAST_ROAD_BAND`` L and v_max = L (the highway network: 24-30 m/s).  The default band held a
    25 m/s robot to 12 m/s in 30 m/s traffic; a band down to L / 2 let it merge at 15-20 m/s, where the passing
    traffic's pairs span two speed bands of the value function, are unverified and take the fallback (README,
    "Highway speeds": 13 of 20 MPC+HJI runs off the road at L / 2, 3 of 20 at 0.8 L)."""
    from ..planning import PlannerSettings
    from ..planning.reward import RewardWeights

    settings = dict(scenario.robot.planner_settings)
    reward = dict(settings.pop("reward", ()))
    limit = getattr(road, "speed_limit", None)
    if "v_min" not in reward and "v_max" not in reward and limit is not None and limit > RewardWeights.v_max:
        reward.update(v_min=FAST_ROAD_BAND * limit, v_max=limit)
    return PlannerSettings(seed=scenario.seed, reward=RewardWeights(**reward), **settings)


def make_planner(scenario, road):
    """The interaction-aware planner (``weaving_cosim.planning``) for ``robot.planner = 'interaction'``; the
    scenario's humans are its designated humans, the other observed vehicles traffic."""
    from ..planning import InteractionPlanner

    return InteractionPlanner(planner_settings(scenario, road), road=road, goal_lane=scenario.robot.goal_lane,
                              designated=[h.id for h in scenario.humans])


def worst_case_policy(value_function):
    """(robot (6,), human (4,), robot steering angle) -> u_H* = argmin_uH grad V . f
    (``reachability.game.worst_case_human_input``; on an 8-D V at the robot's steering angle), or None for a
    pair beyond the position extent or unverified (``reachability.off_grid``: FAR, which the controllers may
    use, or not ``usable``); the adversarial behaviour then pursues."""
    import numpy as np

    from ..control.inputs import query_states
    from ..reachability.game import worst_case_human_input
    from ..reachability.off_grid import FAR, usable
    from ..vehicles.params import X1_HUMAN

    limits = value_function.human_limits or X1_HUMAN

    def policy(robot, human, delta=0.0):
        x = query_states(value_function, np.asarray(robot, dtype=float), np.asarray(human, dtype=float)[None], delta)
        q = value_function.evaluate(x[0])
        if int(q.status) == FAR or not bool(usable(q.status)):
            return None
        return worst_case_human_input(q.gradient[:7], x[0, :7], limits)

    return policy
