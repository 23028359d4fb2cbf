"""Randomised sweep parameters: a dotted scenario key whose value is drawn per seed from a distribution.

In a sweep file, beside ``[parameters]`` (lists of values crossed into cases)::

    [random]
    "humans.0.params.drift_time" = { dist = "uniform", low = 3.0, high = 10.0 }
    "humans.0.params.lateral_speed" = { dist = "normal", mean = 1.5, std = 0.5, low = 0.5, high = 2.5 }
    "humans.0.behaviour" = { dist = "choice", values = ["careless", "aggressive"] }
    "robot.lane" = { dist = "integers", low = 0, high = 1 }       # both ends included

``normal`` is clipped to ``[low, high]`` when they are given.  The draw of key K for seed S comes from its own
generator, ``numpy.random.default_rng([S, crc32(K)])``: the same (K, S) always gives the same value, two seeds
give independent draws, and adding or removing another random key leaves the others' draws unchanged.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

DRAWN_PREFIX = "drawn:"
"""Summary columns of drawn values are ``drawn:<dotted key>`` (not sweep factors: they vary per seed)."""

KINDS = {
    "uniform": ({"low", "high"}, set()),
    "normal": ({"mean", "std"}, {"low", "high"}),
    "choice": ({"values"}, {"weights"}),
    "integers": ({"low", "high"}, set()),
}
"""dist -> (required fields, optional fields)."""


def _number(spec: dict, name: str, where: str, integer: bool = False) -> float:
    value = spec[name]
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(value):
        kind = "an integer" if integer else "a finite number"
        raise ValueError(f"{where}: field '{name}' must be {kind}, got {value!r}")
    return value


@dataclass(frozen=True)
class Draw:
    """A validated distribution for one dotted key."""

    key: str
    dist: str
    spec: tuple[tuple[str, Any], ...]

    def sample(self, seed: int) -> Any:
        """The value of this key for ``seed`` (a plain int, float or the chosen list item)."""
        rng = np.random.default_rng([seed, zlib.crc32(self.key.encode())])
        s = dict(self.spec)
        if self.dist == "uniform":
            return float(rng.uniform(s["low"], s["high"]))
        if self.dist == "normal":
            value = float(rng.normal(s["mean"], s["std"]))
            return float(min(max(value, s.get("low", -math.inf)), s.get("high", math.inf)))
        if self.dist == "integers":
            return int(rng.integers(s["low"], s["high"], endpoint=True))
        weights = s.get("weights")
        p = None if weights is None else np.asarray(weights, float) / sum(weights)
        return s["values"][int(rng.choice(len(s["values"]), p=p))]


def parse_draw(key: str, spec: Any, where: str) -> Draw:
    """Validate ``spec`` (a table with ``dist`` and its fields); errors name ``where`` and the sweep key."""
    where = f"{where}: key 'random.\"{key}\"'"
    if not isinstance(spec, dict) or "dist" not in spec:
        raise ValueError(f"{where} must be a table with a 'dist' field ({', '.join(KINDS)}), got {spec!r}")
    dist = spec["dist"]
    if dist not in KINDS:
        raise ValueError(f"{where}: unknown dist {dist!r}; choose one of {', '.join(KINDS)}")
    required, optional = KINDS[dist]
    fields = set(spec) - {"dist"}
    if required - fields:
        raise ValueError(f"{where}: dist {dist!r} needs the fields {', '.join(sorted(required))}; "
                         f"missing {', '.join(sorted(required - fields))}")
    if fields - required - optional:
        raise ValueError(f"{where}: dist {dist!r} has no field {sorted(fields - required - optional)[0]!r} "
                         f"(fields: {', '.join(sorted(required | optional))})")
    if dist == "choice":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: field 'values' must be a non-empty list, got {values!r}")
        weights = spec.get("weights")
        if weights is not None and (not isinstance(weights, list) or len(weights) != len(values) or any(
                isinstance(w, bool) or not isinstance(w, (int, float)) or not w >= 0 for w in weights)
                or not sum(weights) > 0):
            raise ValueError(f"{where}: field 'weights' must be {len(values)} non-negative numbers with a "
                             f"positive sum, got {weights!r}")
    else:
        integer = dist == "integers"
        for name in fields:
            _number(spec, name, where, integer)
        if "low" in spec and "high" in spec and not spec["low"] <= spec["high"]:
            raise ValueError(f"{where}: needs low <= high, got low = {spec['low']!r}, high = {spec['high']!r}")
        if dist == "uniform" and not spec["low"] < spec["high"]:
            raise ValueError(f"{where}: uniform needs low < high, got {spec['low']!r} and {spec['high']!r}")
        if dist == "normal":
            if not spec["std"] > 0:
                raise ValueError(f"{where}: field 'std' must be > 0, got {spec['std']!r}")
            if not spec.get("low", -math.inf) <= spec["mean"] <= spec.get("high", math.inf):
                raise ValueError(f"{where}: the mean {spec['mean']!r} lies outside [low, high]")
    return Draw(key, dist, tuple(sorted((k, v) for k, v in spec.items() if k != "dist")))


def draws_for(draws: tuple[Draw, ...], seed: int) -> tuple[tuple[str, Any], ...]:
    """((key, value), ...) of every random key for ``seed``, in the sweep file's order."""
    return tuple((d.key, d.sample(seed)) for d in draws)
