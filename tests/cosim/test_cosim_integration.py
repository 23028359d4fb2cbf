"""Integration tests against the real SUMO (libsumo): pose coupling, SUMO traffic reacting to the robot,
collisions seen by our check and by SUMO, bad input rejected before any step, SUMO always closed.

The controllers here are test doubles (a lateral/heading P controller on the reference, with scripted
speed), not the product's MPCs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from weaving_cosim.cosim import run_scenario, to_sumo_pose
from weaving_cosim.cosim import sumo_io
from weaving_cosim.cosim.network import build_network
from weaving_cosim.cosim.sumo_io import SumoOptions, SumoStartError, close_sumo, start_sumo
from weaving_cosim.scenario import scenario_from_dict
from weaving_cosim.vehicles.params import X1


class PathFollower:
    """Test double: steers onto the reference (e, dpsi, r feedback); speed target ``speed(t)`` by a force
    proportional to the speed error plus the drag."""

    def __init__(self, speed=None, brake_from=math.inf, brake_force=-8000.0):
        self.speed, self.brake_from, self.brake_force = speed, brake_from, brake_force

    def set_reference(self, traj, retime=False):
        self.ref = traj  # tracked in time whatever ``retime`` says: the runs here start on the plan

    def step(self, s, humans, t, n_designated=None):
        ref = self.ref.sample(t)
        e = -math.sin(ref.heading) * (s[0] - ref.x) + math.cos(ref.heading) * (s[1] - ref.y)
        delta = -0.05 * e - 0.5 * (s[2] - ref.heading) - 0.05 * s[5]
        v = ref.v if self.speed is None else self.speed
        fx = self.brake_force if t >= self.brake_from else 2000.0 * (v - s[3]) + X1.drag_0 + X1.drag_1 * s[3]
        return np.array([delta, fx]), {"status": 1, "constraint_active": False}


def weave_dict(**robot):
    d = {"name": "it_weave", "duration": 20.0, "seed": 3,
         "sumo": {"network": "weave", "demand": "medium", "warmup": 150.0},
         "robot": {"edge": "ramp_in", "lane": 0, "position": 240.0, "speed": 9.0, "goal_lane": 1,
                   "controller": "tracking", "lane_change_start": 30.0},
         "humans": [{"id": "follower", "edge": "main_in", "lane": 0, "position": 420.0, "speed": 9.0,
                     "behaviour": "sumo", "route": ["main_in", "weave", "main_out"]}]}
    d["robot"].update(robot)
    return d


@pytest.fixture(scope="module")
def weave_run():
    return run_scenario(scenario_from_dict(weave_dict(), "weave_it.toml"), controller=PathFollower())


def test_weave_with_traffic_pose_matches_sumo(weave_run):
    log, s = weave_run.log, weave_run.summary
    assert s["sim_time"] == pytest.approx(20.0) and s["ended"] == "duration"
    assert s["max_vehicles"] >= 5  # surrounding traffic was in the context range
    steps = log["pose_error"].dropna()
    assert len(steps) == 200 and steps.max() < 0.05
    assert s["weave_completed"] and not s["collided"] and not s["off_road"]
    assert log["x"].iloc[-1] - log["x"].iloc[0] == pytest.approx(9.0 * 20.0, rel=0.02)


def test_front_bumper_and_angle_conversion_in_sumo():
    """Place a vehicle with moveToXY from a box-centre pose; SUMO must report the front bumper and the
    clockwise-from-north angle computed by hand."""
    conn = start_sumo(SumoOptions(build_network("weave"), None, 0.1, 0.8, 1))
    try:
        conn.route.add("r", ["main_in", "weave", "main_out"])
        conn.vehicle.add("v", "r", typeID="robot", depart="now")
        x, y, psi = 200.0, -4.0, 0.1
        conn.vehicle.moveToXY("v", "", -1, *to_sumo_pose(x, y, psi, X1.length), keepRoute=2)
        conn.simulationStep()
        fx, fy = conn.vehicle.getPosition("v")
        assert fx == pytest.approx(x + 0.5 * 3.797 * math.cos(psi), abs=1e-6)
        assert fy == pytest.approx(y + 0.5 * 3.797 * math.sin(psi), abs=1e-6)
        assert conn.vehicle.getAngle("v") == pytest.approx(90.0 - math.degrees(psi), abs=1e-6)
        assert conn.vehicle.getLength("v") == pytest.approx(X1.length)
    finally:
        close_sumo(conn)


def test_sumo_vehicle_brakes_for_the_robot():
    """A SUMO-driven car follows the robot in the left lane (SUMO does not overtake on the right); the robot
    brakes hard at t = 4 s and SUMO's car slows down behind it without hitting it."""
    d = weave_dict(edge="main_in", lane=1, position=300.0, goal_lane=2, speed=9.0)
    d["sumo"]["demand"] = "none"
    d["duration"] = 12.0
    d["humans"][0].update(lane=1, position=285.0)
    sc = scenario_from_dict(d, "brake.toml")
    braking = run_scenario(sc, controller=PathFollower(brake_from=4.0, brake_force=-6000.0))
    control = run_scenario(sc, controller=PathFollower())  # same run, the robot does not brake
    log, ref = braking.log, control.log
    window = (log["t"] > 4.0) & (log["t"] < 8.0)
    assert log.loc[log["t"] < 4.0, "follower_v"].min() > 7.0
    assert log["ux"].iloc[-1] < 1.0  # the robot has stopped (held at 0.1 m/s)
    assert log.loc[window, "follower_v"].min() < 5.0  # SUMO's car braked for it ...
    assert ref.loc[window, "follower_v"].min() > 7.5  # ... and does not without the robot braking
    assert not braking.summary["collided"] and braking.summary["min_distance"] > 0


def test_forced_collision_detected_by_us_and_sumo():
    """The robot drives at 10 m/s into a slow plugin-driven car (4 m/s) ahead in its lane."""
    d = weave_dict(edge="main_in", lane=0, position=300.0, goal_lane=1, speed=10.0)
    d["sumo"]["demand"] = "none"
    d["duration"] = 8.0
    d["humans"] = [{"id": "slow", "edge": "main_in", "lane": 0, "position": 330.0, "speed": 4.0,
                    "behaviour": "careless", "params": {"drift_time": 1000.0}}]
    res = run_scenario(scenario_from_dict(d, "crash.toml"), controller=PathFollower(speed=10.0))
    s = res.summary
    assert s["collided"] and s["collision_with"] == "slow"
    # gap 30 m - 3.797 m closed at 6 m/s: contact after about 4.4 s
    assert s["collision_time"] == pytest.approx((30.0 - X1.length) / 6.0, abs=0.15)
    assert s["sumo_collision"]
    first_sumo = res.log.loc[res.log["sumo_collision"], "t"].iloc[0]
    assert abs(first_sumo - s["collision_time"]) <= 0.25


def test_end_on_collision_stops_the_run_at_the_first_contact():
    """The same crash with ``end_on_collision``: the log ends at the first step with a negative distance
    (the contact step logged), ``ended = "collision"``, the same contact time as the full run's."""
    d = weave_dict(edge="main_in", lane=0, position=300.0, goal_lane=1, speed=10.0)
    d["sumo"]["demand"] = "none"
    d.update(duration=8.0, end_on_collision=True)
    d["humans"] = [{"id": "slow", "edge": "main_in", "lane": 0, "position": 330.0, "speed": 4.0,
                    "behaviour": "careless", "params": {"drift_time": 1000.0}}]
    res = run_scenario(scenario_from_dict(d, "crash.toml"), controller=PathFollower(speed=10.0))
    s, log = res.summary, res.log
    assert s["ended"] == "collision" and s["collided"] and s["collision_with"] == "slow"
    assert s["collision_time"] == pytest.approx((30.0 - X1.length) / 6.0, abs=0.15)
    assert log["t"].iloc[-1] == s["collision_time"] and s["sim_time"] < 5.0
    assert (log["slow_dist"].iloc[:-1] >= 0.0).all() and log["slow_dist"].iloc[-1] < 0.0


@pytest.mark.parametrize("change, message", [
    (lambda d: d["sumo"].update(network="ring"), "key 'sumo.network' must be one of 'highway', 'merge', 'weave', got 'ring'"),
    (lambda d: d["robot"].update(edge="nowhere"), "edge 'nowhere' is not in network"),
    (lambda d: d["robot"].update(lane=3), "lane 3 does not exist on edge 'ramp_in'"),
    (lambda d: d["robot"].update(position=5000.0), "is off lane ramp_in_0"),
    (lambda d: d["robot"].update(goal_lane=7), "robot.goal_lane"),
    (lambda d: d["humans"][0].update(route=["main_in", "ramp_out"]), "are not connected"),
    (lambda d: d.update(value_function={"path": "missing_vf.npz"}), "does not exist"),
    (lambda d: d["robot"].update(controller="safe"), "value_function.path' is empty"),
    (lambda d: d.update(value_function={"path": "auto:nope"}), "unknown HJI grid preset 'nope'"),
])
def test_bad_input_rejected_before_sumo_starts(monkeypatch, change, message):
    started = []
    monkeypatch.setattr("weaving_cosim.cosim.loop.start_sumo", lambda *a: started.append(1))
    d = weave_dict()
    change(d)
    with pytest.raises(ValueError, match=message) as info:
        run_scenario(scenario_from_dict(d, "bad.toml"), controller=PathFollower())
    assert str(info.value).startswith("bad.toml: ")  # names the scenario file
    assert not started


def test_sumo_start_failure_is_a_clear_error(tmp_path, monkeypatch):
    bad = tmp_path / "bad.rou.xml"
    bad.write_text('<routes><route id="r" edges="nope"/><vehicle id="v" route="r" depart="0"/></routes>\n')
    monkeypatch.setattr("weaving_cosim.cosim.setup.demand_file", lambda *a: bad)
    controller = PathFollower()
    with pytest.raises(SumoStartError, match="SUMO failed to start.*'nope'"):
        run_scenario(scenario_from_dict(weave_dict(), "x.toml"), controller=controller)


class Boom(PathFollower):
    def __init__(self, exc):
        super().__init__()
        self.exc, self.n = exc, 0

    def step(self, s, humans, t, n_designated=None):
        self.n += 1
        if self.n == 50:
            raise self.exc
        return super().step(s, humans, t)


@pytest.mark.parametrize("exc", [RuntimeError("controller failed"), KeyboardInterrupt()])
def test_sumo_closed_on_exception_and_interrupt(exc):
    libsumo = sumo_io.libsumo_module()
    d = weave_dict()
    d["sumo"]["demand"] = "none"
    with pytest.raises(type(exc)):
        run_scenario(scenario_from_dict(d, "boom.toml"), controller=Boom(exc))
    assert not libsumo.simulation.isLoaded()
    # and a new run starts cleanly
    d["duration"] = 1.0
    assert run_scenario(scenario_from_dict(d, "again.toml"), controller=PathFollower()).summary["steps"] == 100


def test_sumo_traffic_reacts_to_a_plugin_driven_human():
    """A plugin-driven human (careless, never drifting) crawls at 4 m/s in the left lane; a SUMO-driven car
    behind it in that lane slows down toward its speed, never closing the gap, before it changes lanes."""
    d = weave_dict(edge="main_in", lane=0, position=100.0, goal_lane=1, speed=9.0)
    d["sumo"]["demand"] = "none"
    d["duration"] = 12.0
    d["humans"] = [{"id": "slow", "edge": "main_in", "lane": 1, "position": 330.0, "speed": 4.0,
                    "behaviour": "careless", "params": {"drift_time": 1000.0}},
                   {"id": "car", "edge": "main_in", "lane": 1, "position": 300.0, "speed": 9.0, "behaviour": "sumo",
                    "route": ["main_in", "weave", "main_out"]}]
    log = run_scenario(scenario_from_dict(d, "react.toml"), controller=PathFollower()).log
    assert log["slow_v"].to_numpy() == pytest.approx(4.0, abs=1e-6)
    same_lane = np.abs(log["car_y"] - log["slow_y"]) < 1.0
    behind = log[same_lane]
    assert len(behind) > 300 and behind["car_v"].min() < 5.0  # it braked for the plugin's car
    assert (behind["slow_x"] - behind["car_x"] - X1.length).min() > 0.5  # without closing the gap
    assert log.loc[log["t"] < 1.0, "car_v"].min() > 8.5


def test_traci_path_used_for_gui(monkeypatch):
    """``gui=True`` goes through TraCI (socket) instead of libsumo; run it with the plain sumo binary."""
    real = sumo_io.sumo_binary
    monkeypatch.setattr(sumo_io, "sumo_binary", lambda name: real("sumo" if name == "sumo-gui" else name))
    monkeypatch.setenv("DISPLAY", ":99")  # checked for sumo-gui; the plain binary does not use it
    d = weave_dict()
    d["duration"] = 2.0
    res = run_scenario(scenario_from_dict(d, "gui.toml"), controller=PathFollower(), gui=True)
    assert res.summary["steps"] == 200 and res.summary["max_pose_error"] < 0.05
    import traci
    with pytest.raises(traci.exceptions.FatalTraCIError):
        traci.simulation.getTime()  # closed


def test_noisy_perception_through_kalman_filter():
    d = weave_dict()
    d["sumo"]["demand"] = "none"
    d["duration"] = 10.0
    d["perception"] = {"noise_std": 0.3, "process_noise": 1.0}
    log = run_scenario(scenario_from_dict(d, "kf.toml"), controller=PathFollower()).log
    err = np.hypot(log["follower_seen_x"] - log["follower_x"], log["follower_seen_y"] - log["follower_y"])
    assert err.iloc[200:].mean() < 0.3  # smoother than one measurement (mean |noise| 0.38 m)
    assert err.max() > 0.0 and np.isfinite(err).all()


def test_adversarial_human_closes_in_on_the_robot():
    """Side by side 3.7 m apart, the adversarial human (HJI worst case on the analytic stand-in V) drives
    into the robot, which only tracks its lane."""
    d = weave_dict(edge="main_in", lane=0, position=300.0, goal_lane=1, speed=8.0)
    d["sumo"]["demand"] = "none"
    d["duration"] = 6.0
    d["value_function"] = {"path": "analytic"}
    d["humans"] = [{"id": "adv", "edge": "main_in", "lane": 1, "position": 300.0, "speed": 8.0,
                    "behaviour": "adversarial"}]
    res = run_scenario(scenario_from_dict(d, "adv.toml"), controller=PathFollower())
    log = res.log
    assert log["adv_dist"].iloc[0] == pytest.approx(3.7 - X1.width, abs=1e-6)
    assert log["adv_V"].iloc[-1] < log["adv_V"].iloc[0] and res.summary["min_distance"] < 0.5


def test_gui_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SumoStartError, match="sumo-gui needs a display"):
        run_scenario(scenario_from_dict(weave_dict(), "gui.toml"), controller=PathFollower(), gui=True)


class PlanSpy:
    """The real planner, recording the robot's x [m] at each replan."""

    def __init__(self, planner):
        self.planner, self.xs = planner, []

    def plan(self, t, robot, *args):
        self.xs.append(float(robot[0]))
        return self.planner.plan(t, robot, *args)

    def __getattr__(self, name):
        return getattr(self.planner, name)


def test_a_robot_on_the_ramps_bend_follows_it_and_the_planner_takes_over_on_the_road_along_x():
    """From 200 m along the weave network's on-ramp (26 m before its bend onto the x axis) the tracking MPC
    follows the entry of the fixed plan round the bend without leaving the lane; the interaction planner plans
    only from ``plan_from_x`` on."""
    from weaving_cosim.cosim.components import make_planner
    from weaving_cosim.cosim.setup import prepare

    d = weave_dict(position=200.0, planner="interaction")
    d.update(duration=6.0, humans=[])
    d["sumo"].update(demand="none", warmup=0.0)
    sc = scenario_from_dict(d, "ramp_it.toml")
    spy = PlanSpy(make_planner(sc, prepare(sc).road))
    run = run_scenario(sc, planner=spy)
    log, s = run.log, run.summary
    plan_from_x = prepare(sc).plan_from_x
    assert 420.22 < plan_from_x < 440.0 and log["x"].iloc[0] < plan_from_x - 30.0
    assert spy.xs and min(spy.xs) >= plan_from_x and s["ended"] == "duration"
    assert not s["off_road"] and log["psi"].iloc[0] == pytest.approx(0.2347, abs=1e-3)
    entry = log[log["x"] < plan_from_x]
    assert np.hypot(entry["x"] - entry["ref_x"], entry["y"] - entry["ref_y"]).max() < 0.05
    assert abs(log["psi"].iloc[-1]) < 0.05 and log["y"].iloc[-1] == pytest.approx(-9.25, abs=0.3)


def test_a_robot_starting_at_a_standstill_drives_off_to_its_reference_speed():
    """robot.speed = 0 with robot.reference_speed = 9 m/s: the tracking MPC (the QP in the plant's low-speed
    form) pulls away at the force limit and settles at the plan's speed in its lane, in SUMO."""
    d = weave_dict(speed=0.0, reference_speed=9.0)
    d.update(duration=6.0, humans=[])
    d["sumo"].update(demand="none", warmup=0.0)
    run = run_scenario(scenario_from_dict(d, "standstill_it.toml"))
    log, s = run.log, run.summary
    assert log["ux"].iloc[0] == 0.0 and log["ux"].iloc[-1] == pytest.approx(9.0, abs=0.2)
    modes = log["ctrl_mode"].value_counts()  # a QP at its iteration cap is held for a step, never a fallback
    assert set(modes.index) <= {"mpc", "hold"} and modes.get("hold", 0) <= 3
    assert not s["off_road"] and s["max_lateral_deviation"] < 0.05
    assert np.diff(log["ux"].to_numpy()[:100]).min() >= 0.0  # no stalling or reversing while it pulls away
