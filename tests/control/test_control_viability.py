"""Viability (``control.viability``): SafeMPC keeps the robot's speed inside V's Ux box while a human is near."""

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, TrackingMPC, simulate_closed_loop
from weaving_cosim.control.viability import closing_in, speed_cap, speed_floor, ux_box
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.off_grid import FAR, IN_GRID

VF = AnalyticValueFunction()


def test_speed_cap_ramps_from_the_robot_speed_to_the_face_less_the_margin():
    s = MPCSettings()
    tau = np.array([0.0, 0.5, 1.0, 2.0])
    assert ux_box(VF) == (1.0, 12.0)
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
    ctrl = controller(*args, NominalTrajectory.arc(13.5, 0.0, 10.0), settings=MPCSettings(), **kw)
    res = simulate_closed_loop(ctrl, [0, 0, 0, 13.5, 0, 0], [[0.0, 4.9, 0.0, 13.5]], duration=3.0)
    late = res.robot[res.t >= 2.0, 3]
    if kept:
        assert late.max() <= 12.0 - MPCSettings().viability_margin + 0.1, late.max()
        assert not res.series("constrained").any()  # the cap, not the HJI row, did it
    else:
        assert late.min() > 13.0


def pair(x, y, psi, ux, vh):
    """x_rel (7,) with Uy = r = 0."""
    return [x, y, psi, ux, 0.0, vh, 0.0]


def test_closing_in_is_the_robot_faster_than_a_human_ahead():
    x = np.array([pair(6.0, 0.0, 0.0, 8.0, 0.0),      # stopped car ahead: the robot closes in
                  pair(6.0, 3.7, 0.0, 8.0, 9.0),      # faster car ahead: it pulls away
                  pair(-6.0, 0.0, 0.0, 8.0, 2.0),     # slower car behind: the gap grows
                  pair(-6.0, 0.0, 0.0, 1.0, 9.0),     # faster car behind closes in, not the robot
                  pair(2.3, 2.6, -0.5, 0.9, 1.3)])    # issue 14's cut-in (v_H cos psi = 1.14 > 0.9)
    assert closing_in(x).tolist() == [True, False, False, False, False]
    assert closing_in(x[0]).tolist() == [True]


def test_speed_floor_holds_the_robot_above_the_lower_face_unless_it_closes_in():
    s = MPCSettings()
    tau = np.array([0.0, 0.01, 0.5, 2.0])
    lo = 1.0 + s.viability_margin
    beside = [pair(2.3, 2.6, -0.5, 3.0, 4.0)]
    np.testing.assert_allclose(speed_floor(1.0, s, tau, 3.0, beside, [True]), [lo, lo, lo])
    # already below: brought back up at viability_decel from the robot's speed
    np.testing.assert_allclose(speed_floor(1.0, s, tau, 0.5, beside, [True]),
                               [0.5 + s.viability_decel * 0.01, lo, lo])
    assert speed_floor(1.0, s, tau, 3.0, beside, [False]) is None  # V > eps: the tracking QP as is
    assert speed_floor(None, s, tau, 3.0, beside, [True]) is None  # no Ux face
    stopped_ahead = pair(8.0, 0.0, 0.0, 3.0, 0.0)
    assert speed_floor(1.0, s, tau, 3.0, [stopped_ahead], [True]) is None  # stopping is the escape
    # a car stopped ahead takes precedence over one beside; a non-critical one does not count
    assert speed_floor(1.0, s, tau, 3.0, [stopped_ahead, beside[0]], [True, True]) is None
    assert speed_floor(1.0, s, tau, 3.0, [stopped_ahead, beside[0]], [False, True]) is not None
