"""Scenario files: one co-simulation experiment as a TOML file, validated into a frozen ``Scenario``.

The schema is a nested dict of plain values (tables ``sumo``, ``robot``, ``value_function``, ``perception``
and an array of tables ``humans``); ``Scenario.to_dict()`` returns it with every default filled in and
``scenario_from_dict(s.to_dict(), s.source) == s``.  Batch sweeps override dotted keys (``robot.speed``,
``humans.0.params.drift_time``) of that dict before validation.  Every validation error names the source
file, the dotted key and what was expected.  Checks that need the built network (edges, lanes, a start on
the road) are done by ``weaving_cosim.cosim`` before SUMO starts.

Example::

    name = "careless"
    duration = 20.0                # s
    seed = 1
    [sumo]
    network = "merge"              # sumo_scenarios/networks/<network>/
    demand = "none"                # none | low | medium | high  (sumo_scenarios/demand/<network>_<demand>.rou.xml)
    [robot]
    edge = "in_right"
    lane = 0
    position = 250.0               # m along the lane, of the car's centre
    speed = 8.0                    # m/s
    goal_lane = 1                  # lane index on the weaving edge (0 = rightmost)
    controller = "safe"            # tracking | safe | switching
    [[humans]]
    id = "human"
    edge = "in_left"
    lane = 0
    position = 250.0
    speed = 8.0
    behaviour = "careless"         # sumo | careless | aggressive | adversarial
    params = { drift_time = 3.0, lateral_speed = 1.0 }
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

CONTROLLERS = ("tracking", "safe", "switching")
PLANNERS = ("fixed", "interaction")
DEMANDS = ("none", "low", "medium", "high")
BEHAVIOURS = ("sumo", "careless", "aggressive", "adversarial")


class _Num:
    """Spec of a number in [lo, hi] (``open_lo``: lo excluded); ``integer`` for ints; ``unit`` for messages."""

    def __init__(self, default, lo=-math.inf, hi=math.inf, unit="", integer=False, open_lo=False):
        self.default, self.lo, self.hi, self.unit, self.integer, self.open_lo = default, lo, hi, unit, integer, open_lo

    def expected(self) -> str:
        kind = "an integer" if self.integer else "a number"
        lo = "(" if self.open_lo else "["
        rng = f" in {lo}{self.lo:g}, {self.hi:g}]" if math.isfinite(self.lo) or math.isfinite(self.hi) else ""
        return f"{kind}{rng}{' ' + self.unit if self.unit else ''}"

    def parse(self, value):
        ok_type = isinstance(value, int) if self.integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok_type:
            return None
        value = int(value) if self.integer else float(value)
        if not math.isfinite(value) or value > self.hi or value < self.lo or (self.open_lo and value == self.lo):
            return None
        return value


class _Str:
    def __init__(self, default, choices=None):
        self.default, self.choices = default, choices

    def expected(self) -> str:
        return f"one of {', '.join(repr(c) for c in self.choices)}" if self.choices else "a string"

    def parse(self, value):
        if not isinstance(value, str) or (self.choices and value not in self.choices):
            return None
        return value


class _Bool:
    def __init__(self, default):
        self.default = default

    def expected(self) -> str:
        return "true or false"

    def parse(self, value):
        return value if isinstance(value, bool) else None


class _StrList:
    def __init__(self, default=()):
        self.default = tuple(default)

    def expected(self) -> str:
        return "a list of strings"

    def parse(self, value):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            return None
        return tuple(value)


REQUIRED = object()

SCHEMA: dict[str, Any] = {
    "name": _Str(""),
    "duration": _Num(REQUIRED, 0.0, 3600.0, "s", open_lo=True),
    "seed": _Num(0, 0, 2**31 - 1, integer=True),
    "sumo": {
        "network": _Str(REQUIRED),
        "demand": _Str("none", DEMANDS),
        "warmup": _Num(0.0, 0.0, 3600.0, "s"),
        "step_length": _Num(0.1, 0.01, 1.0, "s"),
        "lateral_resolution": _Num(0.8, 0.1, 3.7, "m"),
        "context_range": _Num(100.0, 5.0, 1000.0, "m"),
        "gui": _Bool(False),
    },
    "robot": {
        "edge": _Str(REQUIRED),
        "lane": _Num(REQUIRED, 0, 16, integer=True),
        "position": _Num(REQUIRED, 0.0, 1e5, "m"),
        "speed": _Num(REQUIRED, 1.0, 15.0, "m/s"),
        "goal_lane": _Num(REQUIRED, 0, 16, integer=True),
        "controller": _Str("safe", CONTROLLERS),
        "control_dt": _Num(0.01, 0.001, 0.1, "s"),
        "planner": _Str("fixed", PLANNERS),
        "reference_speed": _Num(0.0, 0.0, 15.0, "m/s (0: the start speed)"),
        "lane_change_start": _Num(20.0, 0.0, 1e4, "m after the weave start"),
        "lane_change_length": _Num(60.0, 5.0, 1e4, "m"),
    },
    "value_function": {
        "path": _Str(""),
        "eps": _Num(0.05, 0.0, 10.0, "m"),
    },
    "perception": {
        "noise_std": _Num(0.0, 0.0, 10.0, "m"),
        "process_noise": _Num(2.0, 0.0, 100.0, "m/s^2", open_lo=True),
    },
}

HUMAN_SCHEMA: dict[str, Any] = {
    "id": _Str(REQUIRED),
    "edge": _Str(REQUIRED),
    "lane": _Num(REQUIRED, 0, 16, integer=True),
    "position": _Num(REQUIRED, 0.0, 1e5, "m"),
    "speed": _Num(REQUIRED, 0.0, 15.0, "m/s"),
    "behaviour": _Str("sumo", BEHAVIOURS),
    "route": _StrList(),
}

BEHAVIOUR_PARAMS: dict[str, dict[str, Any]] = {
    "sumo": {},
    "careless": {
        "drift_time": _Num(3.0, 0.0, 3600.0, "s"),
        "lateral_speed": _Num(1.0, 0.05, 5.0, "m/s", open_lo=True),
        "target_lane": _Num(-1, -1, 16, integer=True),
    },
    "aggressive": {
        "period": _Num(4.0, 0.5, 60.0, "s"),
        "lateral_speed": _Num(1.5, 0.05, 5.0, "m/s"),
        "gain_speed": _Num(0.5, 0.0, 10.0, "1/s"),
    },
    "adversarial": {
        "engage_distance": _Num(15.0, 0.0, 200.0, "m"),
    },
}
"""Per-behaviour ``humans.N.params`` keys (see ``weaving_cosim.cosim.humans`` for their meaning)."""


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
    planner: str
    reference_speed: float
    lane_change_start: float
    lane_change_length: float


@dataclass(frozen=True)
class ValueFunctionConfig:
    path: str
    """'' for none, 'auto' for the default value function (built on first use), else a file path."""
    eps: float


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

    def param(self, name: str) -> float:
        return dict(self.params)[name]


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
    source: str = field(default="<dict>", compare=False)

    @property
    def substeps(self) -> int:
        """Controller steps per SUMO step."""
        return round(self.sumo.step_length / self.robot.control_dt)

    def to_dict(self) -> dict:
        """Nested dict of plain values (lists, not tuples); ``scenario_from_dict`` round-trips it."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("source", "humans")}
        for key in ("sumo", "robot", "value_function", "perception"):
            d[key] = asdict(d[key])
        d["humans"] = [{**{k: v for k, v in asdict(h).items() if k != "params"},
                        "route": list(h.route), "params": dict(h.params)} for h in self.humans]
        return d


def _error(source: str, key: str, spec, value) -> ValueError:
    return ValueError(f"{source}: key '{key}' must be {spec.expected()}, got {value!r}")


def _parse_table(d: Any, schema: dict, source: str, prefix: str) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"{source}: key '{prefix.rstrip('.') or '<root>'}' must be a table, got {d!r}")
    unknown = sorted(set(d) - set(schema) - ({"humans"} if not prefix else set()))
    if unknown:
        raise ValueError(f"{source}: unknown key '{prefix}{unknown[0]}' (allowed: {', '.join(sorted(schema))})")
    out = {}
    for name, spec in schema.items():
        key = prefix + name
        if isinstance(spec, dict):
            out[name] = _parse_table(d.get(name, {}), spec, source, key + ".")
            continue
        if name not in d:
            if spec.default is REQUIRED:
                raise ValueError(f"{source}: missing key '{key}' ({spec.expected()})")
            out[name] = spec.default
            continue
        value = spec.parse(d[name])
        if value is None:
            raise _error(source, key, spec, d[name])
        out[name] = value
    return out


def _parse_human(d: Any, source: str, index: int) -> HumanConfig:
    prefix = f"humans.{index}."
    if not isinstance(d, dict):
        raise ValueError(f"{source}: key 'humans.{index}' must be a table, got {d!r}")
    base = _parse_table({k: v for k, v in d.items() if k != "params"}, HUMAN_SCHEMA, source, prefix)
    params = _parse_table(d.get("params", {}), BEHAVIOUR_PARAMS[base["behaviour"]], source, prefix + "params.")
    return HumanConfig(**base, params=tuple(sorted(params.items())))


def scenario_from_dict(d: dict, source: str = "<dict>") -> Scenario:
    """Validate the nested dict ``d`` (as read from a TOML file named ``source``) into a ``Scenario``."""
    top = _parse_table(d, SCHEMA, source, "")
    humans_raw = d.get("humans", [])
    if not isinstance(humans_raw, list):
        raise ValueError(f"{source}: key 'humans' must be an array of tables ([[humans]]), got {humans_raw!r}")
    humans = tuple(_parse_human(h, source, i) for i, h in enumerate(humans_raw))
    ids = [h.id for h in humans]
    if len(set(ids)) != len(ids) or "robot" in ids:
        raise ValueError(f"{source}: key 'humans.N.id' must be unique and not 'robot', got {ids}")
    sumo, robot = SumoConfig(**top["sumo"]), RobotConfig(**top["robot"])
    ratio = sumo.step_length / robot.control_dt
    if abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(f"{source}: key 'sumo.step_length' ({sumo.step_length:g} s) must be an integer multiple "
                         f"of key 'robot.control_dt' ({robot.control_dt:g} s)")
    return Scenario(name=top["name"] or Path(source).stem, duration=top["duration"], seed=top["seed"], sumo=sumo,
                    robot=robot, value_function=ValueFunctionConfig(**top["value_function"]),
                    perception=PerceptionConfig(**top["perception"]), humans=humans, source=source)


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
