"""Sweep files: a base scenario expanded over lists of values into cases.

A sweep is a TOML file::

    name = "demo"
    base = "../scenarios/careless_merge.toml"   # relative to the sweep file
    mode = "product"                             # product (cartesian) | zip
    seeds = [1, 2, 3]                            # or { start = 1, count = 3 }
    [parameters]
    "robot.controller" = ["tracking", "safe", "switching"]
    "humans.0.behaviour" = ["careless", "aggressive"]
    [random]                                     # drawn per seed (``weaving_cosim.batch.draws``)
    "humans.0.params.drift_time" = { dist = "uniform", low = 3.0, high = 10.0 }

Every parameter is a dotted key of the base scenario's dict (``Scenario.to_dict()``, defaults filled in;
list items by index).  Each case is (overrides, seed); its id is a hash of both, so it is the same
wherever and whenever the sweep is expanded.  Override values are canonical: each is the value the
validated scenario holds (``2`` for a number in metres becomes ``2.0``), so two spellings of one value
are one case, and a list naming a value twice is refused.  Seeds are set by ``seeds`` only (a
``"seed"`` parameter is refused: the runner sets each case's seed).  When an override changes
``humans.N.behaviour``, that human's behaviour parameters not defined for the new behaviour are dropped
(explicit overrides of them still apply and are validated).  A ``[random]`` key takes its value from its distribution for each case's
seed (the same seed gives the same draw in every cell of the grid, so cells pair on the seed); a drawn
behaviour parameter that the case's behaviour does not have is dropped.  A key may be in ``[parameters]``
or in ``[random]``, not both.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..scenario import BEHAVIOUR_PARAMS, Scenario, load_scenario, read_toml, scenario_from_dict
from .draws import Draw, draws_for, parse_draw

MODES = ("product", "zip")


@dataclass(frozen=True)
class Case:
    """One run of a sweep: the base scenario with ``overrides`` and the seed's ``draws`` applied and ``seed``
    set."""

    case_id: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    draws: tuple[tuple[str, Any], ...] = ()

    def label(self) -> str:
        parts = [f"{k.split('.')[-1]}={v}" for k, v in self.overrides]
        return ", ".join(parts + [f"seed={self.seed}"])

    def to_json(self) -> dict:
        return {"case_id": self.case_id, "overrides": [list(kv) for kv in self.overrides], "seed": self.seed,
                "draws": [list(kv) for kv in self.draws]}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: base scenario dict, the cases, and where it came from."""

    name: str
    source: str
    base: dict
    cases: tuple[Case, ...]

    def fingerprint(self) -> str:
        """Hash of the base scenario and every case: two sweeps with the same one write the same results."""
        blob = json.dumps({"base": self.base, "cases": [c.to_json() for c in self.cases]}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def scenario(self, case: Case) -> Scenario:
        """The validated scenario of ``case`` (errors name the sweep file and the case)."""
        return case_scenario(self.base, case, f"{self.source} [case {case.case_id}: {case.label()}]")


def case_id(overrides: tuple[tuple[str, Any], ...], seed: int, draws: tuple[tuple[str, Any], ...] = ()) -> str:
    spec: dict[str, Any] = {"overrides": [list(kv) for kv in overrides], "seed": seed}
    if draws:  # sweeps without [random] keep the ids they always had
        spec["draws"] = [list(kv) for kv in draws]
    blob = json.dumps(spec, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


BEHAVIOUR_PARAM_NAMES = frozenset(name for params in BEHAVIOUR_PARAMS.values() for name in params)


@functools.cache
def mpc_keys() -> frozenset[str]:
    """The keys a ``[robot.mpc]`` table may hold: ``MPCSettings`` fields but those the scenario sets."""
    from dataclasses import fields

    from ..control.settings import MPCSettings
    from ..scenario import MPC_FROM_SCENARIO

    return frozenset(f.name for f in fields(MPCSettings)) - set(MPC_FROM_SCENARIO)


def planner_keys() -> tuple[frozenset[str], frozenset[str]]:
    """The keys a ``[robot.planner]`` table may hold and those of its ``[robot.planner.reward]`` table: the
    scenario parser's (``spec.dataclass_specs`` of ``PlannerSettings`` but the fields the scenario sets, and of
    ``RewardWeights``)."""
    from ..planning.planner import PlannerSettings
    from ..planning.reward import RewardWeights
    from ..scenario import PLANNER_FROM_SCENARIO
    from ..spec import dataclass_specs

    return (frozenset(dataclass_specs(PlannerSettings, PLANNER_FROM_SCENARIO)),
            frozenset(dataclass_specs(RewardWeights)))


def _planner_table(robot: dict) -> dict:
    """``robot["planner"]`` as a table (a plain 'fixed' / 'interaction' becomes its ``kind``)."""
    if not isinstance(robot.get("planner"), dict):
        robot["planner"] = {"kind": robot.get("planner", "fixed")}
    return robot["planner"]


def _lookup(d: Any, key: str) -> tuple[Any, str | int]:
    """(container, last part) of dotted ``key`` in nested dict/list ``d``; KeyError if absent.

    ``humans.N.params.NAME`` may be absent when NAME is a parameter of some behaviour (a sweep may switch
    the behaviour and set its parameters; the scenario validation then checks the pair), ``robot.mpc.NAME``
    when NAME is a ``[robot.mpc]`` key (``mpc_keys``; the table is created), and ``robot.planner.NAME`` /
    ``robot.planner.reward.NAME`` when NAME is a planner / reward key (``planner_keys``; a plain
    ``robot.planner`` becomes the table's ``kind``)."""
    parts = key.split(".")
    if len(parts) == 3 and parts[:2] == ["robot", "mpc"] and parts[2] in mpc_keys():
        return d["robot"].setdefault("mpc", {}), parts[2]
    if parts[:2] == ["robot", "planner"] and len(parts) > 2:
        planner, reward = planner_keys()
        if len(parts) == 3 and parts[2] in planner | {"kind"}:
            return _planner_table(d["robot"]), parts[2]
        if len(parts) == 4 and parts[2] == "reward" and parts[3] in reward:
            return _planner_table(d["robot"]).setdefault("reward", {}), parts[3]
    node = d
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node[part]
    last: str | int = int(parts[-1]) if isinstance(node, list) else parts[-1]
    is_param = len(parts) == 4 and parts[0] == "humans" and parts[2] == "params"
    if not (is_param and last in BEHAVIOUR_PARAM_NAMES):
        node[last]  # noqa: B018 - raises KeyError/IndexError when the key does not exist
    return node, last


def apply_overrides(base: dict, overrides: tuple[tuple[str, Any], ...],
                    draws: tuple[tuple[str, Any], ...] = ()) -> dict:
    """Copy of ``base`` with each dotted key set, ``draws`` after ``overrides`` (see the module docstring for
    behaviour changes)."""
    d = copy.deepcopy(base)
    explicit = {k for k, _ in overrides}
    for key, value in (*overrides, *draws):
        node, last = _lookup(d, key)
        if key == "robot.planner" and isinstance(value, str) and isinstance(node.get("planner"), dict):
            node["planner"]["kind"] = value  # a table the robot.planner.NAME keys made keeps them
        else:
            node[last] = value
    for i, human in enumerate(d.get("humans", [])):
        allowed = BEHAVIOUR_PARAMS.get(human.get("behaviour"), {})
        human["params"] = {k: v for k, v in human.get("params", {}).items()
                           if k in allowed or f"humans.{i}.params.{k}" in explicit}
    return d


def case_dict(base: dict, case: Case) -> dict:
    """The scenario dict of ``case``: ``base`` with its overrides applied and its seed set."""
    d = apply_overrides(base, case.overrides, case.draws)
    d["seed"] = case.seed
    return d


def case_scenario(base: dict, case: Case, source: str) -> Scenario:
    return scenario_from_dict(case_dict(base, case), source)


def _seeds(value: Any, source: str) -> list[int]:
    if isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                 for s in value):
        if len(set(value)) != len(value):
            raise ValueError(f"{source}: key 'seeds' has duplicate seeds: {value}")
        return value
    if isinstance(value, dict) and set(value) == {"start", "count"} and all(
            isinstance(value[k], int) and not isinstance(value[k], bool) for k in value) \
            and value["start"] >= 0 and value["count"] >= 1:
        return list(range(value["start"], value["start"] + value["count"]))
    raise ValueError(f"{source}: key 'seeds' must be a non-empty list of non-negative integers or "
                     f"{{ start = N, count = M }} with count >= 1, got {value!r}")


def sweep_from_dict(d: dict, source: str, base_dir: Path) -> Sweep:
    """Validate a sweep dict (``base`` resolved against ``base_dir``) and expand its cases."""
    allowed = {"name", "base", "mode", "seeds", "parameters", "random"}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ValueError(f"{source}: unknown key '{unknown[0]}' (allowed: {', '.join(sorted(allowed))})")
    if not isinstance(d.get("base"), str):
        raise ValueError(f"{source}: key 'base' must be the path of a scenario TOML file, got {d.get('base')!r}")
    base_path = (base_dir / d["base"]).resolve()
    if not base_path.is_file():
        raise ValueError(f"{source}: key 'base': scenario file {base_path} does not exist")
    base = load_scenario(base_path).to_dict()
    mode = d.get("mode", "product")
    if mode not in MODES:
        raise ValueError(f"{source}: key 'mode' must be one of {', '.join(MODES)}, got {mode!r}")
    seeds = _seeds(d.get("seeds", [base["seed"]]), source)
    params = d.get("parameters", {})
    if not isinstance(params, dict):
        raise ValueError(f"{source}: key 'parameters' must be a table of dotted keys -> lists, got {params!r}")
    for key, values in params.items():
        if key == "seed":
            raise ValueError(f"{source}: key 'parameters.\"seed\"': seeds are set by the top-level key 'seeds' "
                             f"(e.g. seeds = [1, 2, 3] or {{ start = 1, count = 3 }}), not in [parameters]")
        try:
            _lookup(base, key)
        except (KeyError, IndexError, ValueError, TypeError):
            raise ValueError(f"{source}: key 'parameters.\"{key}\"' is not a key of the scenario schema "
                             f"(base {base_path.name}); use dotted keys like 'robot.controller' or "
                             f"'humans.0.behaviour'") from None
        if not isinstance(values, list) or not values:
            raise ValueError(f"{source}: key 'parameters.\"{key}\"' must be a non-empty list of values, got {values!r}")
    if mode == "zip":
        lengths = {k: len(v) for k, v in params.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"{source}: mode 'zip' needs lists of equal length, got {lengths}")
        rows = [(i,) * len(params) for i in range(next(iter(lengths.values()), 1))]
    else:
        rows = list(itertools.product(*(range(len(v)) for v in params.values())))
    combos = _canonical_combos(base, params, rows, mode == "zip", source)
    draws = _draws(base, d.get("random", {}), params, source)
    drawn = {seed: draws_for(draws, seed) for seed in seeds}
    cases = tuple(Case(case_id(overrides, seed, drawn[seed]), overrides, seed, drawn[seed])
                  for overrides in combos for seed in seeds)
    if not cases:
        raise ValueError(f"{source}: the sweep expands to no cases")
    sweep = Sweep(name=str(d.get("name") or Path(source).stem), source=source, base=base, cases=cases)
    if draws:  # drawn values differ per seed: every case must validate before anything runs
        for case in cases:
            sweep.scenario(case)
    return sweep


def _draws(base: dict, spec: Any, params: dict, source: str) -> tuple[Draw, ...]:
    """The validated ``[random]`` table: schema keys, not also in ``[parameters]``."""
    if not isinstance(spec, dict):
        raise ValueError(f"{source}: key 'random' must be a table of dotted keys -> distributions, got {spec!r}")
    for key in spec:
        if key in params or key == "seed":
            raise ValueError(f"{source}: key 'random.\"{key}\"' is also " + (
                "the seed (set by 'seeds')" if key == "seed" else "in [parameters]; give it one or the other"))
        try:
            _lookup(base, key)
        except (KeyError, IndexError, ValueError, TypeError):
            raise ValueError(f"{source}: key 'random.\"{key}\"' is not a key of the scenario schema; use dotted "
                             f"keys like 'humans.0.params.drift_time'") from None
    return tuple(parse_draw(key, value, source) for key, value in spec.items())


def _blob(value: Any) -> str:
    """Comparable form of a canonical value (values may be lists or tables)."""
    return json.dumps(value, sort_keys=True)


def _canonical_combos(base: dict, params: dict, rows: list[tuple[int, ...]], zipped: bool, source: str) -> list[tuple]:
    """The overrides of each row (one index into each parameter list) with every value in its canonical
    form (the validated scenario's, see the module docstring); every combination is validated here, before
    anything runs.  ValueError naming the key if a list holds one value twice (product mode), or naming the
    entries if two rows of the lists are one case (zip mode)."""
    keys = list(params)
    canonical: dict[tuple[str, int], Any] = {}
    combos = []
    for row in rows:
        overrides = tuple((k, params[k][i]) for k, i in zip(keys, row))
        where = f"{source} [{', '.join(f'{k}={v!r}' for k, v in overrides) or 'base scenario'}]"
        validated = scenario_from_dict(apply_overrides(base, overrides), where).to_dict()
        for k, i in zip(keys, row):
            node, last = _lookup(validated, k)
            value = node[last]
            if k == "robot.planner" and isinstance(params[k][i], str) and isinstance(value, dict):
                value = value["kind"]  # the kind; the table's other keys are their own parameters
            canonical.setdefault((k, i), value)
        combos.append(tuple((k, canonical[(k, i)]) for k, i in zip(keys, row)))
    if not zipped:
        for k in keys:
            seen: dict[str, int] = {}
            for i, raw in enumerate(params[k]):
                j = seen.setdefault(_blob(canonical[(k, i)]), i)
                if j != i:
                    raise ValueError(f"{source}: key 'parameters.\"{k}\"' lists the value {canonical[(k, i)]!r} twice "
                                     f"(entries {j + 1} and {i + 1}: {params[k][j]!r} and {raw!r}); each value may "
                                     f"appear once")
    seen_rows: dict[str, int] = {}
    for i, combo in enumerate(combos):
        j = seen_rows.setdefault(_blob(combo), i)
        if j != i:
            raise ValueError(f"{source}: mode 'zip': entries {j + 1} and {i + 1} of the parameter lists are the "
                             f"same case ({', '.join(f'{k} = {v!r}' for k, v in combo)}); each may appear once")
    return combos


def load_sweep(path: str | Path) -> Sweep:
    """Read, validate and expand a sweep TOML file."""
    path = Path(path)
    return sweep_from_dict(read_toml(path, "sweep"), str(path), path.parent)
