"""What ``SafetyShield`` supports, checked before it touches an environment: the highway-env version, the
environment (straight parallel lanes along +x, one ego vehicle, a meta-action or continuous action space)
and its speeds, which must lie inside the value function's Ux and v_H axes (HJI values are only known
there; paper's box 1-12 m/s, reference facts section 3).
"""

from __future__ import annotations

import numpy as np

from ..highway_version import check_version

SUPPORTED_ENVS = ("weaving-cosim/slow-highway-v0", "highway-v0", "highway-fast-v0")
"""Environment ids the shield runs on (highway-v0 and highway-fast-v0 place the ego at 25 m/s and the
traffic near their 30 m/s speed limit, outside every shipped value function: use the first, a
highway-v0 whose ``speed_limit`` and ``ego_speed`` are config keys)."""
SUPPORTED_ACTIONS = ("DiscreteMetaAction", "ContinuousAction")
HIGHWAY_V0_SPEEDS = (25.0, 30.0)
"""highway-v0's fixed ego speed and lane speed limit [m/s] (not config keys there)."""
UX_AXIS, VH_AXIS = 3, 5
"""Axes of Ux and v_H in x_rel = (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r[, delta]) (the 7-D game and the 8-D
slew game alike)."""


def grid_box(value_function) -> np.ndarray:
    """(7 or 8, 2) lo/hi of the value function's state box (``grid.lo/hi``, or ``bounds`` of the analytic one)."""
    grid = getattr(value_function, "grid", None)
    if grid is not None:
        return np.stack([np.asarray(grid.lo, dtype=float), np.asarray(grid.hi, dtype=float)], axis=1)
    bounds = getattr(value_function, "bounds", None)
    if bounds is None:
        raise ValueError(f"value function {type(value_function).__name__} has neither .grid nor .bounds: "
                         "cannot tell its speed range")
    return np.asarray(bounds, dtype=float)


def speed_range(value_function) -> tuple[float, float]:
    """Speeds [m/s] inside both the Ux and the v_H axis of the value function."""
    box = grid_box(value_function)
    if box.shape[0] not in (7, 8):
        raise ValueError(f"SafetyShield needs a 7-D value function over (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r) or "
                         f"the 8-D slew game's (steering angle last), got {box.shape[0]} axes")
    return float(max(box[UX_AXIS, 0], box[VH_AXIS, 0])), float(min(box[UX_AXIS, 1], box[VH_AXIS, 1]))


def env_id(env) -> str | None:
    spec = getattr(env.unwrapped, "spec", None) or getattr(env, "spec", None)
    return None if spec is None else spec.id


def check_env(env, value_function) -> tuple[float, float]:
    """ValueError naming what is supported unless ``env`` is a supported highway-env environment configured
    to speeds inside the value function's range; returns that range (lo, hi) [m/s]."""
    check_version("SafetyShield")
    eid = env_id(env)
    if eid not in SUPPORTED_ENVS:
        raise ValueError(f"SafetyShield supports the environment ids {', '.join(SUPPORTED_ENVS)}; got {eid!r}")
    base = env.unwrapped
    action = type(base.action_type).__name__
    if action not in SUPPORTED_ACTIONS:
        raise ValueError(f"SafetyShield supports the action types {', '.join(SUPPORTED_ACTIONS)}; "
                         f"{eid} is configured with {action}")
    if base.config.get("controlled_vehicles", 1) != 1:
        raise ValueError(f"SafetyShield supports one controlled vehicle; {eid} has config controlled_vehicles = "
                         f"{base.config['controlled_vehicles']}")
    lo, hi = speed_range(value_function)
    speeds = {"ego speed (config 'ego_speed')": base.config.get("ego_speed", HIGHWAY_V0_SPEEDS[0]),
              "traffic speed limit (config 'speed_limit')": base.config.get("speed_limit", HIGHWAY_V0_SPEEDS[1])}
    if action == "DiscreteMetaAction":
        targets = base.action_type.target_speeds
        speeds.update({f"action target_speeds[{i}]": float(v) for i, v in enumerate(targets)})
    else:
        rng = base.action_type.speed_range
        if not rng:
            raise ValueError(f"{eid}: a ContinuousAction needs config['action']['speed_range'] inside [{lo:g}, "
                             f"{hi:g}] m/s (the value function's speed range) for the shield")
        speeds.update({"action speed_range[0]": float(rng[0]), "action speed_range[1]": float(rng[1])})
    bad = {k: v for k, v in speeds.items() if not lo <= float(v) <= hi}
    if bad:
        raise ValueError(f"{eid}: speeds outside the value function's range [{lo:g}, {hi:g}] m/s: "
                         + ", ".join(f"{k} = {v:g}" for k, v in bad.items())
                         + " (configure them inside it; highway-v0 fixes 25 and 30 m/s: use "
                           f"{SUPPORTED_ENVS[0]})")
    return lo, hi


def lane_centres(road) -> np.ndarray:
    """Centre y [m] of the lanes of a straight highway-env road along +x (ValueError otherwise)."""
    from highway_env.road.lane import StraightLane

    ys = []
    for _from, tos in road.network.graph.items():
        for _to, lanes in tos.items():
            for lane in lanes:
                if not isinstance(lane, StraightLane) or abs(lane.direction[1]) > 1e-9 or lane.direction[0] <= 0:
                    raise ValueError(f"SafetyShield supports straight lanes along +x; lane {(_from, _to)} is "
                                     f"{type(lane).__name__} with direction {tuple(lane.direction)}")
                ys.append(float(lane.start[1]))
    return np.array(sorted(set(ys)))
