"""Parameter specs: a plain value read from a scenario file, checked against its expected type and range.

Each spec has a ``default`` (``REQUIRED``: no default), ``parse(value) -> value | None`` (None: invalid) and
``expected()`` (the message).  ``parse_table`` validates a table against a dict of specs, with errors that
name the file and the dotted key.  Used by ``scenario`` and by the behaviour and controller registries.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from typing import Any

REQUIRED = object()


class Num:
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


class Str:
    """A string, one of ``choices`` if given (any container: a registry dict is read live)."""

    def __init__(self, default, choices=None):
        self.default, self.choices = default, choices

    def expected(self) -> str:
        return f"one of {', '.join(repr(c) for c in self.choices)}" if self.choices else "a string"

    def parse(self, value):
        if not isinstance(value, str) or (self.choices and value not in self.choices):
            return None
        return value


class Bool:
    def __init__(self, default):
        self.default = default

    def expected(self) -> str:
        return "true or false"

    def parse(self, value):
        return value if isinstance(value, bool) else None


class StrList:
    def __init__(self, default=()):
        self.default = tuple(default)

    def expected(self) -> str:
        return "a list of strings"

    def parse(self, value):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            return None
        return tuple(value)



def spec_error(source: str, key: str, spec, value) -> ValueError:
    return ValueError(f"{source}: key '{key}' must be {spec.expected()}, got {value!r}")


def parse_table(d: Any, schema: dict, source: str, prefix: str, extra: tuple[str, ...] = ()) -> dict:
    """Validate the table ``d`` against ``schema`` (name -> spec or nested schema); ``extra``: keys allowed
    but left to the caller."""
    if not isinstance(d, dict):
        raise ValueError(f"{source}: key '{prefix.rstrip('.') or '<root>'}' must be a table, got {d!r}")
    unknown = sorted(set(d) - set(schema) - set(extra))
    if unknown:
        raise ValueError(f"{source}: unknown key '{prefix}{unknown[0]}' (allowed: {', '.join(sorted(schema))})")
    out = {}
    for name, spec in schema.items():
        key = prefix + name
        if isinstance(spec, dict):
            out[name] = parse_table(d.get(name, {}), spec, source, key + ".")
            continue
        if name not in d:
            if spec.default is REQUIRED:
                raise ValueError(f"{source}: missing key '{key}' ({spec.expected()})")
            out[name] = spec.default
            continue
        value = spec.parse(d[name])
        if value is None:
            raise spec_error(source, key, spec, d[name])
        out[name] = value
    return out


def dataclass_specs(cls, skip: tuple[str, ...] = ()) -> dict:
    """Specs of the scalar fields (bool, int, float) of a settings dataclass, defaults from the class; its
    own ``__post_init__`` checks the ranges."""
    out = {}
    for f in fields(cls):
        default = f.default
        if f.name in skip or default is MISSING or isinstance(default, str) or default is None:
            continue
        if isinstance(default, bool):
            out[f.name] = Bool(default)
        elif isinstance(default, int):
            out[f.name] = Num(default, integer=True)
        elif isinstance(default, float):
            out[f.name] = Num(default)
    return out


def settings_from_table(cls, values: dict, source: str, key: str, **fixed):
    """``cls(**fixed, **values)``; its ValueError re-raised naming the file and the key."""
    try:
        return cls(**fixed, **values)
    except ValueError as exc:
        raise ValueError(f"{source}: key '{key}': {exc}") from None


def registrar(table: dict):
    """Class decorator that registers a class in ``table`` under its ``name`` (behaviours, controllers)."""
    def register(cls):
        table[cls.name] = cls
        return cls
    return register
