"""Scenario files: one co-simulation experiment as a TOML file, validated into a frozen ``Scenario``.

The schema is a nested dict of plain values (tables ``sumo``, ``robot``, ``value_function``, ``perception``
and arrays of tables ``humans`` and ``traffic``); ``Scenario.to_dict()`` returns it with every default filled in and
``scenario_from_dict(s.to_dict(), s.source) == s``.  Batch sweeps override dotted keys (``robot.speed``,
``humans.0.params.drift_time``) of that dict before validation.  Every validation error names the source
file, the dotted key and what was expected.  Checks that need the built network (edges, lanes, a start on
the road, start poses that overlap, a careless ``target_lane`` on the road) are done by
``weaving_cosim.cosim.setup`` before SUMO starts.  The scenario seed seeds SUMO, the perception noise and
the planner (``PlannerSettings.seed``); the duration is at least one SUMO step.

Example::

    name = "careless"
    duration = 20.0                # s
    seed = 1
    backend = "sumo"               # sumo | highway-env (the same network's lanes, cosim.highway_backend)
    end_on_collision = false       # end the run at the first contact (ended = "collision")
    [sumo]
    network = "merge"              # sumo_scenarios/networks/<network>/
    demand = "none"                # none | low | medium | high  (sumo_scenarios/demand/<network>_<demand>.rou.xml)
    [robot]
    edge = "in_right"
    lane = 0
    position = 250.0               # m along the lane, of the car's centre (on a ramp's bend: setup.entry_path)
    speed = 8.0                    # m/s (0: from a standstill; then reference_speed > 0, the plan's speed)
    goal_lane = 1                  # lane index on the weaving edge (0 = rightmost)
    controller = "safe"            # tracking | safe | switching (registry: cosim.components.CONTROLLERS)
    retime_plan = true             # the fixed plan's clock follows the robot (false: the plan is tracked in time)
    [robot.planner]                # or planner = "fixed" | "interaction" (the default: "fixed")
    kind = "interaction"           # and any PlannerSettings field but seed, goal_lane, length, width
    n_samples = 16
    [robot.planner.reward]         # any RewardWeights field (planning.reward); the speed band v_min..v_max
    v_max = 12.0                   # m/s (default [6, 12], or [0.8 L, L] on a section whose limit L > 12)
    [value_function]
    path = "auto:coarse"           # '' | 'auto' | 'auto:<preset>' | 'auto:<band set>' | 'analytic' | a cache file
    eps = 0.05                     # m
    out_of_grid = "conservative"   # conservative | inf | clamp (reachability.off_grid)
    interpolation = "multilinear"  # multilinear | conservative | residual (reachability.interpolation)
    [robot.mpc]                    # any MPCSettings field but period (= control_dt) and eps
    w_hji = 500.0
    [[humans]]
    id = "human"                   # no '_', not a word the run log reserves (runlog.schema)
    edge = "in_left"
    lane = 0
    position = 250.0
    speed = 8.0
    behaviour = "careless"         # sumo | careless | aggressive | adversarial (registry: cosim.humans)
    max_speed = 12.0               # m/s, never exceeded (0, the default: the top of V's v_H axis; not for 'sumo')
    params = { drift_time = 3.0, lateral_speed = 1.0 }
    [[traffic]]                    # scripted SUMO traffic (cosim.scripted): SUMO drives it, the safety
    id = "cutter"                  # layer sees it only through the context subscription
    edge = "in_left"
    lane = 0
    position = 256.0
    speed = 8.0
    max_speed = 6.0                # m/s (0: the vehicle type's)
    lane_change_time = 4.0         # s after the start: changeLane to lane_change_to (-1: never)
    lane_change_to = 0             # lane index on the edge the car is on then
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from .cosim.components import CONTROLLERS
from .cosim.humans import BEHAVIOURS
from .reachability.bands import TOP_SPEED
from .reachability.interpolation import INTERPOLATIONS
from .reachability.off_grid import POLICIES as OUT_OF_GRID
from .runlog.schema import human_id_problem
from .spec import (REQUIRED, Bool, Num, Str, StrList, dataclass_specs, parse_table, settings_from_table,
                   spec_error)

PLANNERS = ("fixed", "interaction")
BACKENDS = ("sumo", "highway-env")
"""World simulators: SUMO (``cosim.loop``), or highway-env on the same network (``cosim.highway_backend``)."""
DEMANDS = ("none", "low", "medium", "high")
SPEED_UNIT = f"m/s (the value-function speed bands cover up to {TOP_SPEED:g} m/s)"
"""Unit text of the speed keys: a speed above the top band is an error naming the key and this range."""

SCHEMA: dict[str, Any] = {
    "name": Str(""),
    "duration": Num(REQUIRED, 0.0, 3600.0, "s", open_lo=True),
    "seed": Num(0, 0, 2**31 - 1, integer=True),
    "backend": Str("sumo", BACKENDS),
    "end_on_collision": Bool(False),
    "sumo": {
        "network": Str(REQUIRED),
        "demand": Str("none", DEMANDS),
        "warmup": Num(0.0, 0.0, 3600.0, "s"),
        "step_length": Num(0.1, 0.01, 1.0, "s"),
        "lateral_resolution": Num(0.8, 0.1, 3.7, "m"),
        "context_range": Num(100.0, 5.0, 1000.0, "m"),
        "gui": Bool(False),
    },
    "robot": {
        "edge": Str(REQUIRED),
        "lane": Num(REQUIRED, 0, 16, integer=True),
        "position": Num(REQUIRED, 0.0, 1e5, "m"),
        "speed": Num(REQUIRED, 0.0, TOP_SPEED, SPEED_UNIT),
        "goal_lane": Num(REQUIRED, 0, 16, integer=True),
        "controller": Str("safe", CONTROLLERS),
        "control_dt": Num(0.01, 0.001, 0.1, "s"),
        "reference_speed": Num(0.0, 0.0, TOP_SPEED, SPEED_UNIT + "; 0: the start speed"),
        "lane_change_start": Num(20.0, 0.0, 1e4, "m after the weave start"),
        "lane_change_length": Num(60.0, 5.0, 1e4, "m"),
        "retime_plan": Bool(True),
    },
    "value_function": {
        "path": Str(""),
        "eps": Num(0.05, 0.0, 10.0, "m"),
        "out_of_grid": Str("conservative", OUT_OF_GRID),
        "interpolation": Str("multilinear", INTERPOLATIONS),
    },
    "perception": {
        "noise_std": Num(0.0, 0.0, 10.0, "m"),
        "process_noise": Num(2.0, 0.0, 100.0, "m/s^2", open_lo=True),
    },
}

START_SCHEMA: dict[str, Any] = {
    "id": Str(REQUIRED),
    "edge": Str(REQUIRED),
    "lane": Num(REQUIRED, 0, 16, integer=True),
    "position": Num(REQUIRED, 0.0, 1e5, "m"),
    "speed": Num(REQUIRED, 0.0, TOP_SPEED, SPEED_UNIT),
    "route": StrList(),
}
"""The keys of a human's and a scripted traffic car's start (``[[humans]]``, ``[[traffic]]``)."""

HUMAN_SCHEMA: dict[str, Any] = {
    **START_SCHEMA,
    "behaviour": Str("sumo", BEHAVIOURS),
    "max_speed": Num(0.0, 0.0, TOP_SPEED, "m/s (0: the top of the value function's v_H axis, cosim.humans)"),
}

TRAFFIC_SCHEMA: dict[str, Any] = {
    **START_SCHEMA,
    "max_speed": Num(0.0, 0.0, TOP_SPEED, "m/s (0: the vehicle type's)"),
    "lane_change_time": Num(0.0, 0.0, 3600.0, "s"),
    "lane_change_to": Num(-1, -1, 16, integer=True),
}

BEHAVIOUR_PARAMS: dict[str, dict[str, Any]] = {name: cls.params for name, cls in BEHAVIOURS.items()}
"""Per-behaviour ``humans.N.params`` specs (a snapshot for ``batch.sweep``; validation reads the registry,
whose choices the ``controller`` and ``behaviour`` specs hold live)."""


@dataclass(frozen=True)
class SumoConfig:
    network: str
    demand: str
    warmup: float
    step_length: float
    lateral_resolution: float
    context_range: float
    gui: bool


@dataclass(frozen=True)
class RobotConfig:
    edge: str
    lane: int
    position: float
    speed: float
    goal_lane: int
    controller: str
    control_dt: float
    reference_speed: float
    lane_change_start: float
    lane_change_length: float
    retime_plan: bool = True
    """The fixed plan (no planner) is followed as a path with its speed profile, its clock re-anchored at the
    robot's projection every step (``TrackingMPC.set_reference(retime=True)``): after an avoidance the MPC
    neither sprints after the plan's position nor brakes back to it.  False: the plan is tracked in time."""
    planner: str = "fixed"
    planner_settings: tuple[tuple[str, Any], ...] = ()
    """``[robot.planner]`` settings as sorted (name, value) pairs: the ``PlannerSettings`` scalar fields, and
    ``reward``, the ``[robot.planner.reward]`` keys given (``RewardWeights`` fields) as sorted pairs."""
    mpc: tuple[tuple[str, Any], ...] = ()
    """``[robot.mpc]`` keys given (``MPCSettings`` fields), as sorted (name, value) pairs."""


@dataclass(frozen=True)
class ValueFunctionConfig:
    path: str
    """'' for none, 'auto' for the default value function (built on first use), else a file path."""
    eps: float
    out_of_grid: str
    """Out-of-grid policy of a grid value function (``reachability.off_grid``: conservative | inf | clamp;
    the analytic stand-in has its own closed-form extension and ignores it)."""
    interpolation: str = "multilinear"
    """Interpolation of a grid value function (every band of a band set alike) between its nodes
    (``ValueFunction.interpolation``: multilinear | conservative | residual; BENCHMARKS.md "HJI interpolation
    error" for the eps each needs; the analytic stand-in is exact and ignores it)."""


@dataclass(frozen=True)
class PerceptionConfig:
    noise_std: float
    """Std of the measured human position [m]; 0: the robot sees the true state."""
    process_noise: float
    """Kalman filter white-acceleration spectral density [m/s^2]."""


@dataclass(frozen=True)
class HumanConfig:
    id: str
    edge: str
    lane: int
    position: float
    speed: float
    behaviour: str
    route: tuple[str, ...]
    params: tuple[tuple[str, float], ...]
    """Behaviour parameters as sorted (name, value) pairs (``param(name)`` reads one)."""
    max_speed: float = 0.0
    """Top speed [m/s] of a plugin-driven human (``cosim.humans.TopSpeed``); 0: the top of the value
    function's v_H axis (``cosim.setup.human_max_speed``)."""

    def param(self, name: str) -> float:
        return dict(self.params)[name]


@dataclass(frozen=True)
class TrafficConfig:
    """A scripted traffic vehicle (``cosim.scripted``): an ordinary SUMO car of type ``car``."""

    id: str
    edge: str
    lane: int
    position: float
    speed: float
    route: tuple[str, ...]
    max_speed: float
    lane_change_time: float
    lane_change_to: int
    """-1: no scripted lane change."""


@dataclass(frozen=True)
class Scenario:
    """One validated experiment (see the module docstring for the file format)."""

    name: str
    duration: float
    seed: int
    sumo: SumoConfig
    robot: RobotConfig
    value_function: ValueFunctionConfig
    perception: PerceptionConfig
    humans: tuple[HumanConfig, ...]
    backend: str = "sumo"
    traffic: tuple[TrafficConfig, ...] = ()
    end_on_collision: bool = False
    """End the run at the first contact of the robot's box with any car's (``ended = "collision"``): neither
    SUMO nor the plugin models a crash, so what follows a contact is boxes passing through each other."""
    source: str = field(default="<dict>", compare=False)

    @property
    def substeps(self) -> int:
        """Controller steps per SUMO step."""
        return round(self.sumo.step_length / self.robot.control_dt)

    def to_dict(self) -> dict:
        """Nested dict of plain values (lists, not tuples); ``scenario_from_dict`` round-trips it."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("source", "humans", "traffic")}
        for key in ("sumo", "robot", "value_function", "perception"):
            d[key] = asdict(d[key])
        robot = d["robot"]
        settings, mpc = dict(robot.pop("planner_settings")), dict(robot.pop("mpc"))
        if "reward" in settings:
            settings["reward"] = dict(settings["reward"])
        if settings:
            robot["planner"] = {"kind": robot["planner"], **settings}
        if mpc:
            robot["mpc"] = mpc
        d["humans"] = [{**{k: v for k, v in asdict(h).items() if k != "params"},
                        "route": list(h.route), "params": dict(h.params)} for h in self.humans]
        if self.traffic:
            d["traffic"] = [{**asdict(c), "route": list(c.route)} for c in self.traffic]
        return d


def _parse_human(d: Any, source: str, index: int) -> HumanConfig:
    prefix = f"humans.{index}."
    if not isinstance(d, dict):
        raise ValueError(f"{source}: key 'humans.{index}' must be a table, got {d!r}")
    base = parse_table({k: v for k, v in d.items() if k != "params"}, HUMAN_SCHEMA, source, prefix)
    params = parse_table(d.get("params", {}), BEHAVIOURS[base["behaviour"]].params, source, prefix + "params.")
    if base["max_speed"] > 0 and base["behaviour"] == "sumo":
        raise ValueError(f"{source}: key '{prefix}max_speed' applies to the plugin-driven behaviours; a 'sumo' "
                         "human keeps SUMO's speeds (lane speed limit x speedFactor): remove the key")
    if base["max_speed"] > 0 and base["speed"] > base["max_speed"]:
        raise ValueError(f"{source}: key '{prefix}speed' = {base['speed']:g} m/s lies above key '{prefix}max_speed' "
                         f"= {base['max_speed']:g} m/s (the human's top speed)")
    return HumanConfig(**base, params=tuple(sorted(params.items())))


MPC_FROM_SCENARIO = ("period", "eps")
"""``MPCSettings`` fields set by ``robot.control_dt`` and ``value_function.eps``, not by ``[robot.mpc]``."""
PLANNER_FROM_SCENARIO = ("seed", "goal_lane", "length", "width")
"""``PlannerSettings`` fields set by the scenario seed, ``robot.goal_lane`` and the robot's box."""


def _parse_mpc(table: Any, source: str) -> tuple:
    """``[robot.mpc]``: keys and types from ``MPCSettings``, values checked by it."""
    from .control.settings import MPCSettings

    values = parse_table(table, dataclass_specs(MPCSettings, MPC_FROM_SCENARIO), source, "robot.mpc.")
    settings_from_table(MPCSettings, values, source, "robot.mpc")
    return tuple(sorted((k, values[k]) for k in table))


def _parse_planner(value: Any, source: str) -> tuple[str, tuple]:
    """``robot.planner``: 'fixed' | 'interaction', or a ``[robot.planner]`` table of ``kind`` (default
    'interaction') and ``PlannerSettings`` fields."""
    table = dict(value) if isinstance(value, dict) else {}
    kind = table.pop("kind", "interaction") if isinstance(value, dict) else value
    spec = Str("fixed", PLANNERS)
    if spec.parse(kind) is None:
        raise spec_error(source, "robot.planner" + (".kind" if isinstance(value, dict) else ""), spec, kind)
    if not table:
        return kind, ()
    if kind != "interaction":
        raise ValueError(f"{source}: key 'robot.planner': settings {sorted(table)} need kind = 'interaction'")
    from .planning.planner import PlannerSettings
    from .planning.reward import RewardWeights

    reward = table.pop("reward", {})
    values = parse_table(table, dataclass_specs(PlannerSettings, PLANNER_FROM_SCENARIO), source, "robot.planner.")
    settings_from_table(PlannerSettings, values, source, "robot.planner")
    if reward:
        given = parse_table(reward, dataclass_specs(RewardWeights), source, "robot.planner.reward.")
        settings_from_table(RewardWeights, given, source, "robot.planner.reward")
        values["reward"] = tuple(sorted((k, given[k]) for k in reward))
    return kind, tuple(sorted(values.items()))


def _parse_traffic(raw: Any, source: str) -> tuple[TrafficConfig, ...]:
    if not isinstance(raw, list):
        raise ValueError(f"{source}: key 'traffic' must be an array of tables ([[traffic]]), got {raw!r}")
    out = []
    for i, d in enumerate(raw):
        if not isinstance(d, dict):
            raise ValueError(f"{source}: key 'traffic.{i}' must be a table, got {d!r}")
        out.append(TrafficConfig(**parse_table(d, TRAFFIC_SCHEMA, source, f"traffic.{i}.")))
    return tuple(out)


def _check_human_ids(humans, source: str, traffic=()) -> None:
    ids = [h.id for h in humans]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{source}: key 'humans.N.id' must be unique, got {ids}")
    taken = set(ids) | {"robot"}
    for i, c in enumerate(traffic):
        if c.id in taken:
            raise ValueError(f"{source}: key 'traffic.{i}.id' = {c.id!r} is already used (by the robot, a human or "
                             "another traffic vehicle)")
        taken.add(c.id)
    for i, hid in enumerate(ids):
        problem = human_id_problem(hid)
        if problem:
            raise ValueError(f"{source}: key 'humans.{i}.id' = {hid!r} {problem}")


def scenario_from_dict(d: dict, source: str = "<dict>") -> Scenario:
    """Validate the nested dict ``d`` (as read from a TOML file named ``source``) into a ``Scenario``."""
    top = parse_table(d, {k: v for k, v in SCHEMA.items() if k != "robot"}, source, "",
                      extra=("robot", "humans", "traffic"))
    robot_raw = d.get("robot", {})
    if not isinstance(robot_raw, dict):
        raise ValueError(f"{source}: key 'robot' must be a table, got {robot_raw!r}")
    top["robot"] = parse_table({k: v for k, v in robot_raw.items() if k not in ("planner", "mpc")},
                               SCHEMA["robot"], source, "robot.")
    planner, planner_settings = _parse_planner(robot_raw.get("planner", "fixed"), source)
    mpc = _parse_mpc(robot_raw.get("mpc", {}), source)
    humans_raw = d.get("humans", [])
    if not isinstance(humans_raw, list):
        raise ValueError(f"{source}: key 'humans' must be an array of tables ([[humans]]), got {humans_raw!r}")
    humans = tuple(_parse_human(h, source, i) for i, h in enumerate(humans_raw))
    traffic = _parse_traffic(d.get("traffic", []), source)
    _check_human_ids(humans, source, traffic)
    sumo = SumoConfig(**top["sumo"])
    robot = RobotConfig(**top["robot"], planner=planner, planner_settings=planner_settings, mpc=mpc)
    if robot.speed == 0.0 and robot.reference_speed == 0.0:
        raise ValueError(f"{source}: key 'robot.reference_speed' must be > 0 when key 'robot.speed' = 0 (a robot that "
                         f"starts at a standstill needs the fixed plan's speed; 0 means the start speed)")
    ratio = sumo.step_length / robot.control_dt
    if abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(f"{source}: key 'sumo.step_length' ({sumo.step_length:g} s) must be an integer multiple "
                         f"of key 'robot.control_dt' ({robot.control_dt:g} s)")
    if top["duration"] < sumo.step_length:
        raise ValueError(f"{source}: key 'duration' ({top['duration']:g} s) must be at least one SUMO step "
                         f"(key 'sumo.step_length' = {sumo.step_length:g} s)")
    return Scenario(name=top["name"] or Path(source).stem, duration=top["duration"], seed=top["seed"], sumo=sumo,
                    robot=robot, value_function=ValueFunctionConfig(**top["value_function"]),
                    perception=PerceptionConfig(**top["perception"]), humans=humans, backend=top["backend"],
                    traffic=traffic, end_on_collision=top["end_on_collision"], source=source)


def read_toml(path: str | Path, what: str) -> dict:
    """The TOML file ``path`` as a dict; FileNotFoundError / ValueError naming the ``what`` file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} file {path} does not exist")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (errors name the file and the key)."""
    return scenario_from_dict(read_toml(path, "scenario"), str(path))
