"""The paper's headline with the reachability cache (coarse preset) instead of the analytic stand-in.

Slow: building the coarse value function takes about 100 s on 2 cores the first time (cached after).
"""

import warnings

import numpy as np
import pytest

from weaving_cosim.control import NominalTrajectory, SafeMPC, SwitchingController, TrackingMPC, simulate_closed_loop
from weaving_cosim.reachability.relative_dynamics import relative_state, terminal_value

pytestmark = pytest.mark.slow
LANE = 3.7


def _swerve(t, humans, omega=0.3):
    w = -omega if 1.0 < t < 2.0 else omega if 2.0 < t < 4.0 else -omega if 4.0 < t < 5.0 else 0.0
    return np.tile([w, 0.0], (humans.shape[0], 1))


def _run(controller):
    res = simulate_closed_loop(controller, [0, 0, 0, 8.0, 0, 0], [[0.0, LANE, 0.0, 8.0]], duration=7.0,
                               human_policy=_swerve)
    values = res.series("values")[:, 0]
    dist = terminal_value(relative_state(res.robot, res.humans[:, 0]))
    return res, values, dist, np.abs(res.series("tracking_errors")[:, 1]).mean()


@pytest.fixture(scope="module")
def coarse_vf():
    from weaving_cosim.reachability import load_value_function
    return load_value_function("coarse", progress=False)


def test_headline_with_the_coarse_value_function(coarse_vf):
    """Slew-limited X1 actuator.  Measured: V min -1.54 / -0.34 / -0.34 (tracking / MPC+HJI / switching),
    box distance min -0.59 / +0.97 / -0.31 m (switching collides too), mean |e| 0 / 1.52 / 2.65 m."""
    ref = lambda: NominalTrajectory.arc(8.0, 0.0, 15.0)  # noqa: E731
    _, v_track, d_track, _ = _run(TrackingMPC(ref(), value_function=coarse_vf))
    safe, v_safe, d_safe, e_safe = _run(SafeMPC(coarse_vf, ref()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        switch, _, _, e_switch = _run(SwitchingController(coarse_vf, ref()))
    assert v_track.min() < 0.0 and d_track.min() < 0.0
    assert v_safe.min() >= -0.5 and d_safe.min() > 0.5
    assert safe.series("constrained").any()
    assert e_switch > 1.5 * e_safe
    assert any(i.mode == "avoid" for i in switch.infos)
