"""Unit checks of the co-simulation pieces: pose conversion, network cache and road geometry, compiled
integrators against the foundation's RK4, collision and road-departure checks, Kalman filter, humans."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from weaving_cosim.cosim.collision import box_corners, off_road, signed_distances
from weaving_cosim.vehicles.compiled import bicycle_rk4_step, unicycle_rk4_step
from weaving_cosim.cosim.humans import Careless, clip_human
from weaving_cosim.cosim.network import build_network, network_sources, sources_hash
from weaving_cosim.cosim.perception import PositionKalmanFilter
from weaving_cosim.cosim.road import load_network_map
from weaving_cosim.cosim.sumo_io import from_sumo_pose, to_sumo_pose
from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.vehicles import X1, Bicycle, Unicycle
from weaving_cosim.vehicles.integrate import rk4


def test_pose_conversion_known_values():
    # heading east: front bumper L/2 ahead in x, SUMO angle 90 deg (clockwise from north)
    assert to_sumo_pose(10.0, 2.0, 0.0, 4.0) == pytest.approx((12.0, 2.0, 90.0))
    # heading north: angle 0; heading west: 270; heading south: 180
    assert to_sumo_pose(0.0, 0.0, math.pi / 2, 4.0) == pytest.approx((0.0, 2.0, 0.0), abs=1e-12)
    assert to_sumo_pose(0.0, 0.0, math.pi, 4.0) == pytest.approx((-2.0, 0.0, 270.0), abs=1e-12)
    assert to_sumo_pose(0.0, 0.0, -math.pi / 2, 4.0) == pytest.approx((0.0, -2.0, 180.0), abs=1e-12)


@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-3.1, 3.1), st.floats(1.0, 20.0))
def test_pose_conversion_round_trip(x, y, psi, length):
    assert from_sumo_pose(*to_sumo_pose(x, y, psi, length), length) == pytest.approx((x, y, psi), abs=1e-9)


def test_network_cache_and_hash(tmp_path):
    first = build_network("weave")
    mtime = first.stat().st_mtime_ns
    assert build_network("weave") == first and first.stat().st_mtime_ns == mtime  # cached, not rebuilt
    sources = network_sources("weave")
    copies = []
    for src in sources:
        dst = tmp_path / src.name
        dst.write_bytes(src.read_bytes())
        copies.append(dst)
    assert sources_hash(copies) == sources_hash(sources)
    copies[1].write_text(copies[1].read_text().replace('speed="11.0"', 'speed="12.0"', 1))
    assert sources_hash(copies) != sources_hash(sources)
    with pytest.raises(ValueError, match="unknown network 'nope'.*available: highway, merge, weave"):
        build_network("nope")


def test_weaving_road_geometry():
    weave = load_network_map(build_network("weave")).road
    assert weave.lane_width == 3.7 and weave.n_lanes == 3
    assert weave.lane_y == pytest.approx((-9.25, -5.55, -1.85))
    assert 300.0 <= weave.length <= 600.0
    assert weave.y_min == pytest.approx(-11.1) and weave.y_max == pytest.approx(0.0)
    assert weave.lane_at(-8.0) == 0 and weave.lane_at(-1.0) == 2
    merge = load_network_map(build_network("merge")).road
    assert merge.n_lanes == 2 and merge.length == pytest.approx(135.0, abs=5.0)
    assert np.diff(merge.lane_y) == pytest.approx([3.7])


def test_lane_pose_and_errors():
    m = load_network_map(build_network("weave"))
    x, y, heading = m.lane_pose("main_in", 1, 100.0, "robot")
    assert (x, y, heading) == pytest.approx((100.0, -1.85, 0.0))
    x, y, heading = m.lane_pose("ramp_in", 0, 10.0, "robot")
    assert heading == pytest.approx(math.atan2(52.55, 219.79), abs=1e-3) and y < -50
    with pytest.raises(ValueError, match="r0: edge 'x' is not in network"):
        m.lane_pose("x", 0, 1.0, "r0")
    with pytest.raises(ValueError, match="lane 2 does not exist on edge 'main_in'"):
        m.lane_pose("main_in", 2, 1.0, "r0")
    with pytest.raises(ValueError, match="position 600.0 m is off lane main_in_0"):
        m.lane_pose("main_in", 0, 600.0, "r0")


def test_drivable_area_and_off_road():
    m = load_network_map(build_network("weave"))
    assert m.area.contains([[700.0, -10.9], [700.0, -0.1], [250.0, -3.7]]).all()
    assert not m.area.contains([[700.0, 0.3], [250.0, -7.6], [700.0, -11.3]]).any()
    assert not off_road(m.area, (700.0, -1.85, 0.0), X1.length, X1.width)
    # y = -0.5: the left side of the box (y + 0.935) is beyond the road edge y = 0
    assert off_road(m.area, (700.0, -0.5, 0.0), X1.length, X1.width)
    # the junction between main_in and the weave edge is covered by the internal lanes
    assert not off_road(m.area, (500.0, -5.55, 0.0), X1.length, X1.width)


def test_box_corners_and_signed_distances():
    c = box_corners(1.0, 2.0, math.pi / 2, 4.0, 2.0)
    assert sorted(map(tuple, np.round(c, 9))) == [(0.0, 0.0), (0.0, 4.0), (2.0, 0.0), (2.0, 4.0)]
    rng = np.random.default_rng(0)
    others = np.column_stack([rng.uniform(-10, 10, 50), rng.uniform(-5, 5, 50), rng.uniform(-3, 3, 50),
                              np.full(50, 4.5), np.full(50, 1.8)])
    robot = (1.0, -2.0, 0.4)
    c, s = math.cos(0.4), math.sin(0.4)
    dx, dy = others[:, 0] - 1.0, others[:, 1] + 2.0
    rel = np.column_stack([c * dx + s * dy, -s * dx + c * dy, others[:, 2] - 0.4])
    want = box_signed_distance(rel, X1.length, X1.width, 4.5, 1.8)
    assert signed_distances(robot, X1.length, X1.width, others) == pytest.approx(want, abs=1e-12)
    # side by side, 3.7 m apart: gap 3.7 - 1.87
    assert signed_distances((0, 0, 0), X1.length, X1.width, [[0, 3.7, 0, X1.length, X1.width]])[0] == \
        pytest.approx(3.7 - X1.width)


@settings(max_examples=30, deadline=None)
@given(st.floats(3.0, 15.0), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
       st.floats(-8000.0, 5000.0))
def test_compiled_bicycle_step_matches_foundation_rk4(ux, uy, r, delta, fx):
    x0 = np.array([3.0, -1.0, 0.2, ux, uy, r])
    want = rk4(Bicycle(X1).derivative, x0, 0.01, np.array([delta, fx]))
    got = bicycle_rk4_step(x0, delta, fx, 0.01, X1.packed(), True)
    assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_compiled_unicycle_step_matches_foundation_rk4():
    x0 = np.array([0.0, 1.0, 0.3, 8.0])
    want = rk4(Unicycle().derivative, x0, 0.01, np.array([0.2, -1.0]))
    assert unicycle_rk4_step(x0, 0.2, -1.0, 0.01) == pytest.approx(want, rel=1e-13)


def test_kalman_filter_tracks_constant_velocity_better_than_measurements():
    rng = np.random.default_rng(1)
    truth = np.array([0.0, 0.0, 0.1, 8.0])
    kf = PositionKalmanFilter(truth + [0.3, -0.3, 0.0, 0.0], noise_std=0.3, process_noise=0.5)
    meas_err, est_err = [], []
    for k in range(200):
        truth[0] += 0.1 * truth[3] * math.cos(truth[2])
        truth[1] += 0.1 * truth[3] * math.sin(truth[2])
        kf.predict(0.1)
        z = truth[:2] + rng.normal(0, 0.3, 2)
        kf.update(z)
        if k > 50:
            meas_err.append(np.hypot(*(z - truth[:2])))
            est_err.append(np.hypot(*(np.array(kf.estimate()[:2]) - truth[:2])))
    x, y, psi, v = kf.estimate()
    assert np.mean(est_err) < 0.6 * np.mean(meas_err)
    assert psi == pytest.approx(0.1, abs=0.03) and v == pytest.approx(8.0, abs=0.2)
    with pytest.raises(ValueError, match="noise_std"):
        PositionKalmanFilter(truth, 0.0, 1.0)


def test_careless_human_drifts_at_the_scripted_lateral_speed():
    """Before drift_time it holds its lane; then it moves to the robot's lane at ~lateral_speed."""
    road = load_network_map(build_network("merge")).road
    policy = Careless(drift_time=2.0, lateral_speed=1.0, target_lane=-1, own_lane=1, speed=8.0)
    human = np.array([0.0, road.centre_y(1), 0.0, 8.0])
    robot = np.array([0.0, road.centre_y(0), 0.0, 8.0, 0.0, 0.0])
    memory, ys = {}, []
    for k in range(800):
        t = 0.01 * k
        u = clip_human(policy.control(t, human, robot, road, memory), human[3])
        human = unicycle_rk4_step(human, float(u[0]), float(u[1]), 0.01)
        ys.append(human[1])
    ys = np.array(ys)
    assert np.abs(ys[:200] - road.centre_y(1)).max() < 1e-9
    vy = np.diff(ys) / 0.01
    assert vy.min() == pytest.approx(-1.0, abs=0.05)  # the scripted lateral speed, toward the robot
    assert ys[-1] == pytest.approx(road.centre_y(0), abs=0.15)


def test_aggressive_human_alternates_cut_in_and_return():
    from weaving_cosim.cosim.humans import Aggressive

    road = load_network_map(build_network("merge")).road
    policy = Aggressive(period=2.0, lateral_speed=1.5, gain_speed=0.5, own_lane=1)
    human = np.array([0.0, road.centre_y(1), 0.0, 8.0])
    robot = np.array([5.0, road.centre_y(0), 0.0, 8.0, 0.0, 0.0])
    omega_in, a_in = policy.control(0.5, human, robot, road, {})
    assert omega_in < 0  # turning right, toward the robot's lane
    assert a_in == pytest.approx(0.8 * (8.0 + 0.5 * 5.0 - 8.0))  # closing the gap to the robot
    shifted = human + [0.0, -2.0, 0.0, 0.0]
    omega_out, _ = policy.control(2.5, shifted, robot, road, {})
    assert omega_out > 0  # second half-period: back to its own lane


def test_adversarial_human_plays_the_worst_case_input():
    """u_H* minimises grad V . f over the human's input set: no feasible sampled input does lower."""
    from weaving_cosim.reachability.analytic import AnalyticValueFunction
    from weaving_cosim.cosim.components import worst_case_policy
    from weaving_cosim.reachability import relative_dynamics, relative_state

    vf = AnalyticValueFunction()
    policy = worst_case_policy(vf)
    robot = np.array([0.0, 0.0, 0.0, 8.0, 0.1, 0.02])
    human = np.array([2.0, 3.0, -0.05, 8.5])
    u_star = policy(robot, human)
    x_rel = relative_state(robot, human)
    grad = vf.evaluate(x_rel).gradient
    rng = np.random.default_rng(2)
    samples = np.column_stack([rng.uniform(-1, 1, 400), rng.uniform(-9, 4, 400)])
    feasible = samples[Unicycle().is_feasible(samples, human[3])]
    u_r = np.array([0.01, 500.0])
    h_star = grad @ relative_dynamics(x_rel, u_r, u_star)
    h_all = relative_dynamics(np.broadcast_to(x_rel, (len(feasible), 7)), u_r, feasible) @ grad
    assert len(feasible) > 50 and h_star <= h_all.min() + 1e-9
    assert policy(robot, human + [40.0, 0.0, 0.0, 0.0]) is None  # outside the grid box: no gradient
