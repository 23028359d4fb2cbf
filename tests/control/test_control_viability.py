"""Viability (``control.viability``): SafeMPC keeps the robot's speed inside V's Ux box while a human is near."""

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, TrackingMPC, simulate_closed_loop
from weaving_cosim.control.switching import SwitchingController
from weaving_cosim.control.viability import next_speed_cap, speed_cap, ux_face
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.off_grid import FAR, IN_GRID

VF = AnalyticValueFunction()


def test_speed_cap_ramps_from_the_robot_speed_to_the_face_less_the_margin():
    s = MPCSettings(viability_margin=0.5)
    tau = np.array([0.0, 0.5, 1.0, 2.0])
    assert ux_face(VF) == 12.0
    cap = speed_cap(12.0, s, tau, 13.0, 13.0, [IN_GRID])
    np.testing.assert_allclose(cap, [13.0 - 2.0 * 0.5, 11.5, 11.5])
    assert speed_cap(12.0, s, tau, 13.0, 13.0, [FAR]) is None  # nobody near: no cap
    assert speed_cap(12.0, s, tau, 9.0, 11.0, [IN_GRID]) is None  # inside the margin: the tracking QP as is
    assert speed_cap(None, s, tau, 13.0, 13.0, [IN_GRID]) is None


@pytest.mark.parametrize("controller, kept", [(SafeMPC, True), (TrackingMPC, False)])
def test_safe_mpc_brings_the_robot_back_inside_the_speed_box(controller, kept):
    """Reference 13.5 m/s (beyond V's 12 m/s face) with a human two lanes over within the grid's extent:
    SafeMPC slows to <= face - margin + 0.1 within 2 s and stays there; tracking-only holds 13.5."""
    kw = dict(value_function=VF) if controller is TrackingMPC else {}
    args = () if controller is TrackingMPC else (VF,)
    ctrl = controller(*args, NominalTrajectory.arc(13.5, 0.0, 10.0), settings=MPCSettings(viability_margin=0.5),
                      **kw)
    res = simulate_closed_loop(ctrl, [0, 0, 0, 13.5, 0, 0], [[0.0, 4.9, 0.0, 13.5]], duration=3.0)
    late = res.robot[res.t >= 2.0, 3]
    if kept:
        assert late.max() <= 12.0 - 0.5 + 0.1, late.max()
        assert not res.series("constrained").any()  # the cap, not the HJI row, did it
    else:
        assert late.min() > 13.0


def test_the_speed_cap_leaves_the_robot_the_face_speed_a_chasing_human_has():
    """A human behind in the robot's lane at V's v_H face (12 m/s, the adversary's default top speed), the
    robot's reference at the Ux face: with the default margin (0) the robot holds the face and the gap, no
    HJI row needed; a 0.5 m/s margin (the old default) slows it to 11.5 m/s and the human closes at 0.5 m/s
    (the rear-end chase of issue 14; past 2 s the robot is driven to swerve out of its lane)."""
    from weaving_cosim.geometry import box_signed_distance

    def run(margin):
        ctrl = SafeMPC(VF, NominalTrajectory.arc(12.0, 0.0, 10.0), settings=MPCSettings(viability_margin=margin))
        res = simulate_closed_loop(ctrl, [0, 0, 0, 12.0, 0, 0], [[-6.5, 0.0, 0.0, 12.0]], duration=2.0)
        d = res.humans[:, 0, :2] - res.robot[:, :2]
        gap = box_signed_distance(np.c_[d, res.humans[:, 0, 2] - res.robot[:, 2]], 3.797, 1.87, 3.797, 1.87)
        return gap, res

    assert MPCSettings().viability_margin == 0.0
    held, res = run(0.0)
    assert held.min() >= held[0] - 0.05 and res.robot[:, 3].min() >= 11.95, (held.min(), res.robot[:, 3].min())
    assert not res.series("constrained").any()
    lost, res = run(0.5)
    assert lost.min() < lost[0] - 0.5, (lost[0], lost.min())
    assert res.robot[-1, 3] < 11.6


def test_next_speed_cap_is_the_speed_cap_one_period_ahead():
    s = MPCSettings()
    assert next_speed_cap(12.0, s, 11.0, [IN_GRID]) == 12.0  # below the face: the face
    assert next_speed_cap(12.0, s, 13.0, [IN_GRID]) == pytest.approx(13.0 - s.viability_decel * s.period)
    assert next_speed_cap(12.0, s, 13.0, [FAR]) is None
    assert next_speed_cap(None, s, 13.0, [IN_GRID]) is None


def test_the_switching_controllers_avoidance_input_stays_inside_the_speed_box():
    """A human closing from 6 m behind in the robot's lane at 13 m/s and speeding up at 2 m/s^2: the avoidance
    input is full drive force, which took the robot to 18.3 m/s in these 3 s before the cap (V's face: 12 m/s)."""
    ctrl = SwitchingController(VF, NominalTrajectory.arc(11.8, 0.0, 10.0))
    res = simulate_closed_loop(ctrl, [0, 0, 0, 11.8, 0, 0], [[-6.0, 0.0, 0.0, 13.0]], duration=3.0,
                               human_policy=lambda t, h: np.tile([0.0, 2.0], (len(h), 1)))
    avoiding = np.asarray(res.series("mode")) == "avoid"
    assert avoiding.sum() > 150
    assert res.robot[:, 3].max() <= ux_face(VF) + 0.01, res.robot[:, 3].max()
