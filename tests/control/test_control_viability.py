"""Viability (``control.viability``): SafeMPC keeps the robot's speed inside V's Ux box while a human is near."""

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, TrackingMPC, simulate_closed_loop
from weaving_cosim.control.viability import speed_cap, ux_face
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.off_grid import FAR, IN_GRID

VF = AnalyticValueFunction()


def test_speed_cap_ramps_from_the_robot_speed_to_the_face_less_the_margin():
    s = MPCSettings()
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
    ctrl = controller(*args, NominalTrajectory.arc(13.5, 0.0, 10.0), settings=MPCSettings(), **kw)
    res = simulate_closed_loop(ctrl, [0, 0, 0, 13.5, 0, 0], [[0.0, 4.9, 0.0, 13.5]], duration=3.0)
    late = res.robot[res.t >= 2.0, 3]
    if kept:
        assert late.max() <= 12.0 - MPCSettings().viability_margin + 0.1, late.max()
        assert not res.series("constrained").any()  # the cap, not the HJI row, did it
    else:
        assert late.min() > 13.0
