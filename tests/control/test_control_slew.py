"""SafeMPC and SwitchingController on an 8-D (slew game) value function: the rows act through the steering
rate and Fx (``safety.slew_step_rows``), checked against grad V . f8 of the relative dynamics; switching
applies the slew game's bang-bang input; a scenario may name a 7-D or an 8-D preset.

The 8-D V here is a formula on the slew grid (the analytic stand-in plus a steering term), not a
reachability result: these tests check the mapping, not safety (that is the slow slew-medium test)."""

import numpy as np
import pytest

from weaving_cosim.control import MPCSettings, NominalTrajectory, SafeMPC, SwitchingController
from weaving_cosim.control.inputs import query_states, value_dim
from weaving_cosim.control.safety import hji_constraint, slew_step_rows
from weaving_cosim.reachability import ValueFunction, relative_dynamics, relative_state, worst_case_human_input
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.build import slew_grid
from weaving_cosim.vehicles.params import X1, X1_HUMAN

STEER_GAIN = 4.0
"""dV/d delta per m of y_rel [1/rad]: steering away from the human (delta < 0 with y_rel > 0) lowers V here,
so the rate rows have a definite sign."""


@pytest.fixture(scope="module")
def vf8():
    grid = slew_grid((9, 9, 5, 5, 3, 5, 3, 5))
    x = grid.states().reshape(-1, 8)
    v = AnalyticValueFunction().evaluate(x[:, :7]).value + STEER_GAIN * x[:, 7] * x[:, 1] / 5.0
    return ValueFunction(grid, v.reshape(grid.shape).astype(np.float32), X1, X1_HUMAN, False)


ROBOT = np.array([0.0, 0.0, 0.0, 8.0, 0.0, 0.0])
HUMAN = np.array([[2.0, 3.0, -0.1, 8.0]])


def test_query_states_append_the_steering_angle(vf8):
    assert value_dim(vf8) == 8 and value_dim(AnalyticValueFunction()) == 7
    x = query_states(vf8, ROBOT, HUMAN, 0.05)
    np.testing.assert_array_equal(x[:, :7], relative_state(ROBOT, HUMAN))
    assert x.shape == (1, 8) and x[0, 7] == 0.05
    assert query_states(AnalyticValueFunction(), ROBOT, HUMAN, 0.05).shape == (1, 7)


def test_slew_rows_are_the_rate_form_of_grad_v_dot_f8(vf8):
    """Row j at u = (delta, Fx): M_j u - need_j = g_7 (delta - delta_0) / tau_j + g . f(x, delta_0, Fx_0, u_H*)
    + M_Fx (Fx - Fx_0), with M_Fx = d(g . f)/dFx at Fx_0 (finite difference), i.e. the linearised grad V . f8."""
    delta0, fx0 = 0.03, -1500.0
    x8 = query_states(vf8, ROBOT, HUMAN, delta0)
    q = vf8.evaluate(x8)
    g, x7 = q.gradient[0], x8[0, :7]
    u_h = worst_case_human_input(g[:7], x7)
    m, b = hji_constraint(x7, g[:7], [delta0, fx0], u_h, X1, False)
    tau = np.array([0.01, 0.02, 0.03])
    mj, need = slew_step_rows(m, b, g[7:8], delta0, tau)

    def gf(fx):
        return float(g[:7] @ relative_dynamics(x7, [delta0, fx], u_h, X1, steer_terms=False))

    m_fx = (gf(fx0 + 1.0) - gf(fx0 - 1.0)) / 2.0
    for j, t in enumerate(tau):
        for delta, fx in ((delta0, fx0), (delta0 + 0.002, fx0), (delta0 - 0.003, fx0 + 400.0)):
            lhs = mj[0, j] @ [delta, fx] - need[0, j]
            expect = g[7] * (delta - delta0) / t + gf(fx0) + m_fx * (fx - fx0)
            assert lhs == pytest.approx(expect, rel=1e-6, abs=1e-6)
    assert mj[0, :, 0] == pytest.approx(g[7] / tau) and abs(g[7]) > 1.0


def test_safe_mpc_on_8d_fills_the_rate_rows_and_steers_the_way_v_asks(vf8):
    """A human close on the left: the 8-D rows are in the QP (steering coefficients g_7 / tau_j per row), and
    with their bound beyond reach (capped, shortfall > 0) the controller slews the steering up (dV/d delta
    > 0 here) at the full rate and brakes, as the rows ask."""
    settings = MPCSettings(eps=2.0)
    ctrl = SafeMPC(vf8, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings)
    ctrl.reset([0.0, 300.0])
    for k in range(5):
        u, info = ctrl.step(ROBOT, HUMAN, 0.01 * k)
        assert info.constrained.tolist() == [True] and info.values[0] <= settings.eps
        x8, q = ctrl.last_evaluation
        assert x8.shape == (1, 8)
        g7 = q.gradient[0, 7]
        tau = settings.period + settings.dt_short * np.arange(settings.n_hji_steps)
        np.testing.assert_allclose(ctrl._hji_m[: settings.n_hji_steps, 0], g7 / tau)
    assert g7 > 0 and info.hji_shortfall[0] > 0 and info.mode == "mpc"
    rate = X1.delta_rate_max * settings.period  # per step; the first step may hold (ADMM at its cap)
    assert 3.5 * rate <= u[0] <= 5 * rate + 1e-12 and u[1] < 0  # measured 3.95 rate, Fx -15 kN


def test_switching_on_8d_applies_the_bang_bang_slew_input(vf8):
    settings = MPCSettings(eps=2.0)
    ctrl = SwitchingController(vf8, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings)
    ctrl.reset([0.01, 0.0])
    u, info = ctrl.step(ROBOT, HUMAN, 0.0)
    assert info.mode == "avoid"
    rate = X1.delta_rate_max * settings.period
    assert u[0] == pytest.approx(0.01 + rate, abs=1e-12)  # full slew towards dV/d delta > 0


@pytest.mark.slow
@pytest.mark.parametrize("start", ["side", "ahead"])
def test_safe_mpc_against_the_worst_case_human_on_the_slew_medium_value_function(start):
    """The closed-loop case that the 7-D game loses (``test_control_hji_closed_loop``'s strict xfail
    worst_case-side: it steers instantly), on the 8-D slew-medium V (cached in the shared hji_cache; about 25
    minutes of build on the loaded 2-core machine): the worst-case human of the 8-D V at the robot's
    steering angle, SafeMPC with eps = 0.4 (the shipped scenarios' buffer): V(x0) > eps and no contact
    (measured: both pass; the 7-D test's side start, 4.5 m, reads V(x0) = 0.24 < eps on this V, so the side
    start here is 4.9 m)."""
    from weaving_cosim.control import simulate_closed_loop
    from weaving_cosim.reachability import build_value_function, terminal_value

    vf = ValueFunction.load(build_value_function("slew-medium", progress=False))
    settings = MPCSettings(eps=0.4)
    ctrl = SafeMPC(vf, NominalTrajectory.arc(8.0, 0.0, 10.0), settings=settings)
    human0 = {"side": [0.0, 4.9, 0.0, 8.0], "ahead": [6.0, 3.7, 0.0, 7.0]}[start]  # V(x0) > 0.4 (4.5 m: 0.24)
    seen = {}

    def observed_step(robot, humans, t, step=ctrl.step):
        seen["robot"], seen["delta"] = np.asarray(robot, float).copy(), ctrl.applied_control
        return step(robot, humans, t)

    def worst(t, h):
        x = query_states(vf, seen["robot"], h, 0.0 if seen["delta"] is None else seen["delta"][0])
        q = vf.evaluate(x)
        return worst_case_human_input(q.gradient[:, :7], x[:, :7]) if q.in_grid.all() else np.zeros((1, 2))

    ctrl.step = observed_step
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = simulate_closed_loop(ctrl, ROBOT, [human0], duration=1.5, human_policy=worst)
    dist = terminal_value(relative_state(res.robot, res.humans[:, 0]))
    values = res.series("values")[:, 0]
    assert values[0] > settings.eps
    assert res.series("constrained")[:, 0].any()
    assert dist.min() > 0.0, (dist.min(), values.min())


@pytest.mark.slow
def test_safe_mpc_survives_the_adversarial_cut_in_that_cornered_it_at_the_speed_floor():
    """Issue 14, acceptance seed 1 without SUMO: the human 2.66 m ahead and 3.7 m left at 6.99 m/s plays the
    adversarial behaviour's policy (``cosim.components.worst_case_policy``: the worst case of the 8-D
    slew-medium V at the robot's steering angle), the robot at 7.76 m/s, eps = 0.4.  With the HJI rows on
    the game's model (no steering terms, the dynamic bicycle read at Ux >= 1 m/s) the robot braked to
    0.9 m/s at full lock while V fell at 0.2-0.3 m/s under a satisfied row, and was hit (measured: box
    distance -0.79 m by 6 s); on the robot's own model it stops and the cars stay apart (measured: 0.80 m)."""
    from weaving_cosim.control import simulate_closed_loop
    from weaving_cosim.cosim.components import worst_case_policy
    from weaving_cosim.reachability import build_value_function, terminal_value

    vf = ValueFunction.load(build_value_function("slew-medium", progress=False))
    settings = MPCSettings(eps=0.4)
    robot0 = [0.0, 0.0, 0.0, 7.756, 0.0, 0.0]
    ctrl = SafeMPC(vf, NominalTrajectory.arc(robot0[3], 0.0, 12.0), settings=settings)
    policy, seen = worst_case_policy(vf), {}

    def observed_step(robot, humans, t, step=ctrl.step):
        seen["robot"], seen["delta"] = np.asarray(robot, float).copy(), ctrl.applied_control
        return step(robot, humans, t)

    def adversarial(t, h):
        u = policy(seen["robot"], h[0], 0.0 if seen["delta"] is None else seen["delta"][0])
        return np.zeros((1, 2)) if u is None else np.asarray(u, dtype=float).reshape(1, 2)

    ctrl.step = observed_step
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = simulate_closed_loop(ctrl, robot0, [[2.662, 3.7, 0.0, 6.989]], duration=6.0, human_policy=adversarial)
    dist = terminal_value(relative_state(res.robot, res.humans[:, 0]))
    assert res.series("values")[0, 0] > settings.eps
    assert res.series("constrained")[:, 0].any()
    assert dist.min() > 0.0, dist.min()
