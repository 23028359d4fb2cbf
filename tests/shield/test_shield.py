"""``SafetyShield`` on highway-env: support checks (version, environment id, action type, speeds against the
value function's range), the info it adds, and the careless-human cut-in: a car beside the ego steers into
its lane; the env's own ego (IDLE) is hit, the shielded ego is not.

Value functions: the analytic look-ahead stand-in (``reachability.analytic.AnalyticValueFunction``, paper's
box) where the behaviour in speed matters (the cut-in, the speed checks); the solver-built coarse preset
(``coarse`` fixture) for the checks against a real HJI grid's speed axes.
"""

from __future__ import annotations

import math
import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import highway_env  # noqa: E402
from highway_env.vehicle.kinematics import Vehicle  # noqa: E402

import weaving_cosim.shield as shield  # noqa: E402
from weaving_cosim.reachability import Grid, ValueFunction  # noqa: E402
from weaving_cosim.reachability.analytic import PAPER_BOUNDS, AnalyticValueFunction  # noqa: E402
from weaving_cosim.reachability.build import slew_grid  # noqa: E402
from weaving_cosim.shield.ego import ShieldedVehicle  # noqa: E402
from weaving_cosim.vehicles.params import X1, X1_HUMAN  # noqa: E402

VF = AnalyticValueFunction()


def make(config=None, env_id=shield.ENV_ID):
    return gym.make(env_id, config=config or {})


def test_unsupported_version_names_the_supported_ones(monkeypatch):
    monkeypatch.setattr(highway_env, "__version__", "1.8.2")
    with pytest.raises(ValueError, match=r"supports highway-env 1\.12\.x; found highway-env 1\.8\.2"):
        shield.SafetyShield(make(), VF)


@pytest.mark.parametrize("env_id", ["merge-v0", "intersection-v0"])
def test_unsupported_environment_names_the_supported_ones(env_id):
    with pytest.raises(ValueError, match=r"supports the environment ids weaving-cosim/slow-highway-v0, "
                                         r"highway-v0, highway-fast-v0; got '" + env_id):
        shield.SafetyShield(make(env_id=env_id), VF)


def test_stock_highway_speeds_are_outside_the_value_function():
    with pytest.raises(ValueError, match=r"outside the value function's range \[1, 12\] m/s: ego speed .* = 25"
                                         r".*traffic speed limit .* = 30.*target_speeds\[0\] = 20"):
        shield.SafetyShield(make(env_id="highway-v0"), VF)


def test_speed_checks_of_the_action_types():
    with pytest.raises(ValueError, match=r"target_speeds\[2\] = 14"):
        shield.SafetyShield(make({"action": {"type": "DiscreteMetaAction", "target_speeds": [6, 10, 14]}}), VF)
    with pytest.raises(ValueError, match="needs config\\['action'\\]\\['speed_range'\\]"):
        shield.SafetyShield(make({"action": {"type": "ContinuousAction"}}), VF)
    with pytest.raises(ValueError, match="action types DiscreteMetaAction, ContinuousAction"):
        shield.SafetyShield(make({"action": {"type": "DiscreteAction"}}), VF)
    narrow = AnalyticValueFunction(bounds=PAPER_BOUNDS[:5] + ((1.0, 9.0),) + PAPER_BOUNDS[6:])
    assert shield.speed_range(narrow) == (1.0, 9.0)  # min over the Ux and v_H axes
    with pytest.raises(ValueError, match=r"\[1, 9\] m/s: traffic speed limit"):
        shield.SafetyShield(make(), narrow)


def test_coarse_hji_grid_speed_range(coarse):
    _, vf = coarse
    assert shield.speed_range(vf) == (1.0, 12.0)
    env = shield.SafetyShield(make({"vehicles_count": 5, "duration": 2}), vf)
    obs, info = env.reset(seed=3)
    assert isinstance(env.unwrapped.vehicle, ShieldedVehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(4):
            obs, _, terminated, truncated, info = env.step(1)
    assert env.observation_space.contains(obs)
    assert set(info) >= {"shield_V", "shield_intervened", "shield_applied_action", "shield_agent_action",
                         "shield_clamped", "shield_unverified"}
    assert info["shield_agent_action"] == 1 and np.isfinite(info["shield_applied_action"]).all()


def test_an_8d_slew_game_value_function_is_accepted():
    """The slew game's V (steering angle the 8th axis; here a formula on its grid, not a solve) passes the
    speed check on its Ux and v_H axes, and the shielded ego drives with it: the rows carry the steering state."""
    grid = slew_grid((9, 9, 5, 5, 3, 5, 3, 5))
    x = grid.states().reshape(-1, 8)
    v = AnalyticValueFunction().evaluate(x[:, :7]).value.reshape(grid.shape).astype(np.float32)
    vf = ValueFunction(grid, v, X1, X1_HUMAN, False)
    assert shield.speed_range(vf) == (1.0, 12.0)
    env = shield.SafetyShield(make({"vehicles_count": 5, "duration": 2}), vf)
    env.reset(seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(4):
            *_, info = env.step(1)
    assert np.isfinite(info["shield_applied_action"]).all() and not math.isnan(info["shield_V"])
    bad = ValueFunction(Grid(grid.lo[:6], grid.hi[:6], grid.shape[:6], grid.periodic[:6], grid.names[:6]),
                        v[..., 0, 0], X1, X1_HUMAN, False)
    with pytest.raises(ValueError, match="needs a 7-D value function .* or the 8-D slew game's .* got 6 axes"):
        shield.speed_range(bad)


def cut_in(env, steer: float = 0.05):
    """A kinematic car beside the ego, same speed, steering into the ego's lane (a careless human)."""
    base = env.unwrapped
    ego = base.vehicle
    side = 4.0 if ego.position[1] < 4.0 else -4.0
    human = Vehicle(base.road, ego.position + [0.5, side], 0.0, ego.speed)
    human.act({"steering": -math.copysign(steer, side), "acceleration": 0.0})
    base.road.vehicles.append(human)
    return human


def drive(env, seed: int) -> tuple[bool, list[dict]]:
    env.reset(seed=seed)
    cut_in(env)
    infos = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        while True:
            _, _, terminated, truncated, info = env.step(1)  # IDLE: keep lane and speed
            infos.append(info)
            if terminated or truncated:
                return bool(info["crashed"]), infos


@pytest.mark.parametrize("seed", [0, 1])
def test_careless_cut_in_hits_the_plain_ego_not_the_shielded_one(seed):
    config = {"vehicles_count": 0, "duration": 8}
    crashed, _ = drive(make(config), seed)
    assert crashed
    env = shield.SafetyShield(make(config), VF)
    crashed, infos = drive(env, seed)
    assert not crashed and len(infos) == 16
    assert any(i["shield_intervened"] for i in infos)
    assert sum(i["shield_clamped"] + i["shield_unverified"] for i in infos) == 0
    assert min(i["shield_V"] for i in infos if not math.isnan(i["shield_V"])) > 0.0


def test_continuous_reference_is_highway_envs_kinematic_bicycle():
    """The reference of a continuous action retraces highway-env's own ``Vehicle.step`` under that action."""
    from highway_env.road.road import Road, RoadNetwork

    from weaving_cosim.shield.reference import SAMPLE_DT, bicycle_path

    road = Road(RoadNetwork.straight_road_network(3), np_random=np.random.default_rng(0))
    car = Vehicle(road, np.array([10.0, 4.0]), 0.1, 7.0)
    car.act({"acceleration": 1.5, "steering": 0.08})
    ref = bicycle_path(np.array([10.0, 4.0, 0.1, 7.0, 0.0, 0.0]), 2.0, 1.5, 0.08, Vehicle.LENGTH, (1.0, 12.0))
    for _ in range(40):  # 2 s
        car.step(SAMPLE_DT)
    sample = ref.sample(4.0)
    # from_path times each segment by its mean speed, Euler by its start speed: the reference runs ahead
    # by about a dt / 2 per second (0.075 m after 2 s)
    assert math.hypot(sample.x - car.position[0], sample.y - car.position[1]) < 1.5 * 0.5 * 1.5 * SAMPLE_DT * 2.0
    assert sample.v == pytest.approx(car.speed, abs=0.05)


def test_lane_reference_reaches_the_target_lane_and_speed():
    from weaving_cosim.shield.reference import lane_path

    ref = lane_path(np.array([0.0, 0.0, 0.0, 8.0, 0.0, 0.0]), 1.0, 4.0, 10.0, length=20.0, accel=2.0)
    assert ref.sample(1.0).y == pytest.approx(0.0) and ref.sample(1.0).v == pytest.approx(8.0)
    assert ref.sample(2.0).v == pytest.approx(10.0, abs=0.1)  # 1 s at 2 m/s^2
    end = ref.sample(6.0)
    assert end.y == pytest.approx(4.0) and end.v == pytest.approx(10.0) and end.heading == pytest.approx(0.0, abs=1e-6)


def test_shield_V_is_the_value_function_at_the_true_relative_state():
    """One control step of the core against a fixed car: the recorded V is V(x_rel) computed independently."""
    from weaving_cosim.reachability.relative_dynamics import relative_state

    env = shield.SafetyShield(make({"vehicles_count": 0}), VF)
    env.reset(seed=0)
    core = env.core
    other = np.array([[core.state[0] + 6.0, core.state[1] + 3.0, 0.05, 7.0]])
    state0 = core.state.copy()
    core.take_records()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        core.advance(other, core.period)  # exactly one control step
    _, values, off_grid, controls = core.take_records()
    assert len(values) == len(controls) == 1 and off_grid.sum() == 0
    assert values[0] == pytest.approx(float(VF.evaluate(relative_state(state0, other[0])).value), rel=1e-12)


@pytest.mark.parametrize("max_pairs", [1, 2])
def test_hji_rows_go_to_the_most_critical_pairs(max_pairs):
    """A slow car close ahead and a car close behind in the next lane, both below eps: the rows go to the
    ``max_pairs`` pairs of smallest V (with both rows, their L1 slacks can trade one pair for the other)."""
    env = shield.SafetyShield(make({"vehicles_count": 0}), VF, shield.ShieldSettings(max_pairs=max_pairs))
    env.reset(seed=0)
    core = env.core
    assert core.controller.settings.max_humans == max_pairs
    s = core.state
    others = np.array([[s[0] + 6.5, s[1], 0.0, 2.0], [s[0] - 4.5, s[1] - 2.6, 0.0, 11.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, info = core.controller.step(s.copy(), [tuple(o) for o in others], core.t)
    assert (info.values <= env.eps).all()
    assert info.constrained.sum() == max_pairs and info.constrained[int(np.argmin(info.values))]


def test_bad_max_pairs():
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="ShieldSettings.max_pairs must be an integer >= 1"):
            shield.ShieldSettings(max_pairs=bad)
