"""The objects a scenario names: value function, controller, planner, and the adversarial human's policy.

Each is built (or its absence reported) before SUMO starts, with an error naming the scenario file and key.
"""

from __future__ import annotations

from pathlib import Path

from ..reachability.relative_dynamics import relative_state
from ..scenario import Scenario
from ..vehicles.params import X1_HUMAN

NEEDS_VALUE_FUNCTION = ("safe", "switching")
HJI_CACHE = Path(__file__).resolve().parents[2] / "hji_cache"
"""The repository's value-function cache folder (``weaving-cosim hji build`` writes there)."""


def resolve_path(scenario: Scenario, path: str) -> Path:
    """``path`` as given, else relative to the scenario file's folder."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p
    return Path(scenario.source).parent / p


def make_value_function(scenario: Scenario):
    """The scenario's ``ValueFunction`` (None when ``value_function.path`` is '' and nothing needs one).

    ``path``: a cache file (absolute, or relative to the working directory or the scenario file), 'auto'
    (the HJI value function on the paper's grid, ``reachability.load_value_function``: built on first use
    into ``hji_cache/``, which can take long), 'auto:<preset>' (another grid preset, e.g. 'auto:coarse'),
    or 'analytic' (``control.testing.AnalyticValueFunction``: a look-ahead clearance stand-in, not a
    reachability result).
    """
    from ..reachability.value_function import ValueFunction

    src, path = scenario.source, scenario.value_function.path
    needs = [f"robot.controller = {scenario.robot.controller!r}"] if scenario.robot.controller in NEEDS_VALUE_FUNCTION else []
    needs += [f"humans.{i}.behaviour = 'adversarial'" for i, h in enumerate(scenario.humans)
              if h.behaviour == "adversarial"]
    if not path:
        if needs:
            raise ValueError(f"{src}: key 'value_function.path' is empty but {', '.join(needs)} needs a value "
                             "function (a cache file path, or 'auto')")
        return None
    if path == "analytic":
        from ..control.testing import AnalyticValueFunction

        return AnalyticValueFunction()
    if path == "auto" or path.startswith("auto:"):
        from ..reachability import PRESETS, load_value_function

        preset = path.partition(":")[2] or "paper"
        if preset not in PRESETS:
            raise ValueError(f"{src}: key 'value_function.path' = {path!r}: unknown HJI grid preset {preset!r} "
                             f"(choose 'auto' or one of {', '.join('auto:' + p for p in sorted(PRESETS))})")
        return load_value_function(preset, cache_dir=HJI_CACHE)
    file = resolve_path(scenario, path)
    if not file.is_file():
        raise ValueError(f"{src}: key 'value_function.path': value-function file {file} does not exist")
    return ValueFunction.load(file)


def make_controller(scenario: Scenario, value_function):
    """The controller named by ``robot.controller`` (``weaving_cosim.control``), at the scenario's control
    period and safety buffer eps; the tracking-only MPC still monitors V when a value function is given."""
    from ..control import MPCSettings, SafeMPC, SwitchingController, TrackingMPC

    settings = MPCSettings(period=scenario.robot.control_dt, eps=scenario.value_function.eps)
    name = scenario.robot.controller
    if name == "tracking":
        return TrackingMPC(settings=settings, value_function=value_function)
    cls = SafeMPC if name == "safe" else SwitchingController
    return cls(value_function, settings=settings)


def make_planner(scenario: Scenario, road):
    """The interaction-aware planner (``weaving_cosim.planning``) for ``robot.planner = 'interaction'``."""
    from ..planning import InteractionPlanner

    return InteractionPlanner(road=road, goal_lane=scenario.robot.goal_lane)


def worst_case_policy(value_function):
    """(robot (6,), human (4,)) -> u_H* = argmin_uH grad V . f (``reachability.game.worst_case_human_input``),
    or None outside the value function's grid."""
    from ..reachability.game import worst_case_human_input

    limits = value_function.human_limits or X1_HUMAN

    def policy(robot, human):
        x_rel = relative_state(robot, human)
        q = value_function.evaluate(x_rel)
        if not bool(q.in_grid):
            return None
        return worst_case_human_input(q.gradient, x_rel, limits)

    return policy
