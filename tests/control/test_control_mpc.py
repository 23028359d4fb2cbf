"""Tracking MPC, MPC + HJI and the switching baseline in closed loop on the X1 bicycle model.

The safety tests use ``reachability.analytic.AnalyticValueFunction`` (exact gradient, the ValueFunction
interface); ``test_control_hji_coarse.py`` repeats the headline with the reachability cache.
"""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from weaving_cosim.control import (MPCSettings, NominalTrajectory, SafeMPC, SwitchingController, TrackingMPC,
                                   node_times, simulate_closed_loop)
from weaving_cosim.control.linearize import path_dynamics_jacobian
from weaving_cosim.control.qp import TrackingQP
from weaving_cosim.control.inputs import MODEL_UX_FLOOR
from weaving_cosim.control.safety import (best_rate_kernel, capped_rows_kernel, safety_rows_kernel, slew_step_rows,
                                          step_rows, worst_case_rows_kernel)
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.relative_dynamics import relative_state, terminal_value
from weaving_cosim.vehicles import X1, X1_HUMAN
from weaving_cosim.vehicles.low_speed import NO_BLEND, LowSpeedSettings

VF = AnalyticValueFunction()
LANE = 3.7


def swerve_policy(omega=0.3, t1=1.0, T=1.0):
    """Human in the left lane swerves right into the robot's lane and back (heading -omega T at most)."""
    def policy(t, humans):
        phase = (t - t1) / T
        w = -omega if 0 < phase < 1 or 3 < phase < 4 else omega if 1 < phase < 3 else 0.0
        return np.tile([w, 0.0], (humans.shape[0], 1))
    return policy


def run_swerve(controller, steer_slew=True, duration=6.0):
    """Closed loop on the swerve; rare QP faults (handled, with a RuntimeWarning) are allowed here."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return simulate_closed_loop(controller, [0, 0, 0, 8.0, 0, 0], [[0.0, LANE, 0.0, 8.0]], duration=duration,
                                    human_policy=swerve_policy(), steer_slew=steer_slew)


# ---------------------------------------------------------------------------------------- horizon, QP
def test_node_times_short_then_long_aligned_to_grid():
    s = MPCSettings()
    for t in (0.0, 0.13, 0.19, 12345.67):
        tau = node_times(t, s)
        assert tau.size == 16 and tau[0] == t
        np.testing.assert_allclose(np.diff(tau[:6]), 0.01, atol=1e-9)
        np.testing.assert_allclose(tau[6:] / 0.2, np.round(tau[6:] / 0.2), atol=1e-6)
        np.testing.assert_allclose(np.diff(tau[6:]), 0.2, atol=1e-9)
        assert 0.01 - 1e-9 <= tau[6] - tau[5] < 0.21


@pytest.mark.parametrize("crawl", [False, True])
def test_qp_dynamics_rows_are_the_trapezoid_of_the_nonlinear_model(crawl):
    """At z = (qbar, ubar) each dynamics row's residual equals the trapezoid defect of the exact model,
    q_{k+1} - q_k - h/2 (f(q_k, u_k) + f(q_{k+1}, u_{k or k+1})): the block map puts every block in place.
    ``crawl``: Ux in [0, 2.8] m/s, where the QP's model is the plant's low-speed form (``MPCSettings.low_speed``)."""
    s = MPCSettings()
    low = LowSpeedSettings()
    qp = TrackingQP(X1, s)
    tr = NominalTrajectory.arc(10.0, 0.01, 5.0)
    tau = node_times(0.3, s)
    ref = np.empty((16, 8))
    tr.sample_into(tau, ref)
    rng = np.random.default_rng(3)
    ux = rng.uniform(0.0, 2.8, 16) if crawl else 10 + rng.normal(0, 0.5, 16)
    ux[:3] = (0.0, 0.5, 1.0) if crawl else ux[:3]  # at a standstill, kinematic, at the blend's foot
    qbar = np.column_stack([rng.normal(0, 0.3, 16), ux, rng.normal(0, 0.1, 16),
                            rng.normal(0.1, 0.05, 16), rng.normal(0, 0.05, 16), rng.normal(0, 0.3, 16)])
    ubar = np.column_stack([rng.normal(0.03, 0.01, 16), rng.normal(500, 800, 16)])
    assert qp.assemble(tau, ref, qbar, ubar, qbar[0], ubar[0], np.zeros((12, 2)), np.full(12, -np.inf))
    lay = qp.layout
    rows, cols, vals = qp.triplets()
    a_mat = sp.coo_matrix((vals, (rows, cols)), shape=(lay.n_con, lay.n_var)).tocsr()
    z = np.zeros(lay.n_var)
    z[lay.var_q:lay.var_u] = qbar.reshape(-1)
    z[lay.var_u:lay.var_env_slack] = (ubar / [s.delta_scale, s.fx_scale]).reshape(-1)
    r0, r1 = lay.rows["dyn"]
    resid = a_mat[r0:r1] @ z - qp.bounds()[0][r0:r1]
    f, _, _ = path_dynamics_jacobian(qbar, ubar, ref[:, [2, 7]], X1, s.steer_terms, low)
    for k in range(15):
        h = tau[k + 1] - tau[k]
        u_next = ubar[k] if k < s.n_short else ubar[k + 1]
        f_next = path_dynamics_jacobian(qbar[k + 1], u_next, ref[k + 1, [2, 7]], X1, s.steer_terms, low)[0]
        defect = qbar[k + 1] - qbar[k] - 0.5 * h * (f[k] + f_next)
        if k < s.n_short:  # ZOH rows linearise node k+1 about ubar_{k+1}, evaluated at u_k: first order
            tol = 1e-6 * (1 + np.abs(ubar[k] - ubar[k + 1]).max())
            np.testing.assert_allclose(resid[6 * k:6 * k + 6], defect, atol=tol)
        else:
            np.testing.assert_allclose(resid[6 * k:6 * k + 6], defect, rtol=1e-9, atol=1e-9)


def test_osqp_is_set_up_once_and_updated_in_place():
    ctrl = SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 5.0))
    res = run_swerve(ctrl, duration=2.0)
    assert res.series("constrained").any() and not res.series("constrained").all()
    assert ctrl.qp.n_setups == 1 and ctrl.qp.n_updates == len(res.infos) - 1


def test_duality_gap_test_only_on_steps_without_hji_rows():
    """OSQP's check_dualgap follows MPCSettings.osqp_check_dualgap / osqp_check_dualgap_hji step by step."""
    ctrl = SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 5.0))
    seen = []
    for human in ([0.0, 40.0, 0.0, 8.0], [0.0, 3.0, 0.0, 8.0], [0.0, 40.0, 0.0, 8.0]):  # far, critical, far
        _, info = ctrl.step([0, 0, 0, 8.0, 0, 0], [human], 0.0)
        seen.append((bool(info.constrained.any()), ctrl.qp._solver.settings.check_dualgap))
    assert seen == [(False, 1), (True, 0), (False, 1)]


def test_qp_sparsity_is_fixed_and_every_row_is_mapped():
    qp = TrackingQP(X1, MPCSettings())
    lay = qp.layout
    starts = sorted(lay.rows.values())
    assert starts[0][0] == 0 and starts[-1][1] == lay.n_con
    assert all(a[1] == b[0] for a, b in zip(starts, starts[1:]))  # contiguous, no gaps
    rows, cols, _ = qp.triplets()
    assert len(set(zip(rows.tolist(), cols.tolist()))) == rows.size  # no duplicate entries
    assert lay.n_var == 16 * 6 + 16 * 2 + 2 * 15 + 12


# ---------------------------------------------------------------------------------------- tracking
@pytest.mark.parametrize("speed", [8.0, 25.0])
@pytest.mark.parametrize("path", ["lane_change", "arc"])
def test_closed_loop_tracking_error_is_bounded(speed, path):
    """Bounds (measured in brackets): lane change |e| < 0.05 m (0.015), |dpsi| < 0.03 rad (0.014); arc at
    2.5 m/s^2 started without sideslip |e| < 0.1 m (0.068 at 8 m/s, 0.031 at 25 m/s) in the transient,
    < 0.01 m over the last second (0.002), |dpsi| < 0.06 rad (0.05: the steady sideslip); |ds| < 0.05 m."""
    if path == "lane_change":
        tr = NominalTrajectory.lane_change(speed, width=LANE, start=10.0)
        e_max, dpsi_max = 0.05, 0.03
    else:
        tr = NominalTrajectory.arc(speed, 2.5 / speed**2, 6.0)
        e_max, dpsi_max = 0.1, 0.06
    smp = tr.sample(0.0)
    robot0 = [smp.x, smp.y, smp.heading, speed, 0.0, speed * smp.curvature]
    res = simulate_closed_loop(TrackingMPC(tr), robot0, duration=min(4.0, tr.t_end - 0.5))
    err = res.series("tracking_errors")
    assert np.abs(err[:, 1]).max() < e_max
    if path == "arc":
        assert np.abs(err[-100:, 1]).max() < 0.01
    assert np.abs(err[:, 2]).max() < dpsi_max
    assert np.abs(err[:, 0]).max() < 0.05
    assert all(i.mode == "mpc" for i in res.infos)


def test_recovers_from_an_initial_offset():
    tr = NominalTrajectory.arc(15.0, 0.0, 8.0)
    res = simulate_closed_loop(TrackingMPC(tr), [0, 1.0, 0, 15.0, 0, 0], duration=5.0)
    e = res.series("tracking_errors")[:, 1]
    assert e[0] == pytest.approx(1.0) and abs(e[-1]) < 0.05
    assert np.abs(np.diff(np.abs(e[-100:]))).max() < 0.01


@pytest.mark.parametrize("lag", [-8.0, 8.0])
def test_a_retimed_reference_is_followed_at_its_speed_not_chased(lag):
    """The robot starts ``lag`` m behind (> 0) or ahead of where an 8 m/s plan is at t = 0, as after an
    avoidance.  Tracked in time, the MPC sprints after the plan's position or brakes back to it (measured: up to
    12.8 m/s behind, down to 2.2 m/s ahead); re-timed (``set_reference(retime=True)``), it drives on at the
    plan's speed from where it is: ds = 0, the reference time is the projection's (-lag / 8 s at the start),
    and Ux stays within 0.1 m/s of 8 (measured 0.0005)."""
    tr = NominalTrajectory.lane_change(8.0, width=LANE, start=30.0)
    start = [-lag, 0.0, 0.0, 8.0, 0.0, 0.0]
    timed = simulate_closed_loop(TrackingMPC(tr), start, duration=3.0)
    retimed_mpc = TrackingMPC()
    retimed_mpc.set_reference(tr, retime=True)
    retimed = simulate_closed_loop(retimed_mpc, start, duration=3.0)
    ux_timed, ux_retimed = timed.robot[:, 3], retimed.robot[:, 3]
    assert (ux_timed.max() > 10.0) if lag > 0 else (ux_timed.min() < 6.0)
    assert np.abs(ux_retimed - 8.0).max() < 0.1
    assert np.abs(retimed.series("tracking_errors")[:, 0]).max() == 0.0
    assert np.abs(retimed.series("tracking_errors")[:, 1]).max() < 0.05  # the lane change itself is tracked
    info0 = retimed.infos[0]
    assert info0.reference_time == pytest.approx(tr.project(-lag, 0.0).sample.t, abs=1e-9)
    assert info0.reference_time == pytest.approx(-lag / 8.0, abs=1e-6)
    assert timed.infos[0].reference_time == 0.0


def test_lane_change_at_a_crawl_needs_the_low_speed_model():
    """A 12 m lane change at 1.5 m/s, inside the plant's blend into the kinematic bicycle: the QP on the
    plant's low-speed form tracks it (measured |e| 0.065 m, every QP solved); the dynamic bicycle read at
    Ux >= 1 m/s (``low_speed=False``, the eighth session's QP) loses it (|e| 3.4 m, 587 steps not solved)."""
    tr = NominalTrajectory.lane_change(1.5, width=LANE, length=12.0, start=2.0)
    smp = tr.sample(0.0)
    errors = {}
    for low_speed in (True, False):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = simulate_closed_loop(TrackingMPC(tr, settings=MPCSettings(low_speed=low_speed)),
                                       [smp.x, smp.y, smp.heading, 1.5, 0, 0], duration=12.0)
        errors[low_speed] = np.abs(res.series("tracking_errors")[:, 1]).max()
        if low_speed:
            assert all(i.status == "solved" and i.mode == "mpc" for i in res.infos)
    assert errors[True] < 0.1 and errors[False] > 1.0


# ---------------------------------------------------------------------------------------- safety
def test_constraint_exactly_inactive_when_v_above_eps():
    """Human one lane-and-a-bit to the left (V ~ 1.3 > eps): SafeMPC's controls are bit-identical."""
    tr = NominalTrajectory.lane_change(8.0, width=-LANE, start=8.0)
    humans = [[0.0, 4.5, 0.0, 8.0]]
    a = simulate_closed_loop(TrackingMPC(tr), [0, 0, 0, 8.0, 0, 0], humans, duration=3.0)
    b = simulate_closed_loop(SafeMPC(VF, tr), [0, 0, 0, 8.0, 0, 0], humans, duration=3.0)
    values = b.series("values")[:, 0]
    assert values.min() > MPCSettings().eps
    assert not b.series("constrained").any()
    assert np.array_equal(a.controls, b.controls)


def test_headline_safe_mpc_keeps_v_above_floor_tracking_does_not():
    """Scripted swerve into the robot's lane: TrackingMPC collides (V and the box distance < 0); SafeMPC
    keeps V >= -0.15 (measured about -0.05) and never touches the human (distance >= 0.5 m)."""
    track = run_swerve(TrackingMPC(NominalTrajectory.arc(8.0, 0.0, 10.0), value_function=VF))
    safe = run_swerve(SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 10.0)))
    v_track, v_safe = track.series("values")[:, 0], safe.series("values")[:, 0]
    d_track = terminal_value(relative_state(track.robot, track.humans[:, 0]))
    d_safe = terminal_value(relative_state(safe.robot, safe.humans[:, 0]))
    assert v_track.min() < -1.0 and d_track.min() < 0.0
    assert v_safe.min() >= -0.15 and d_safe.min() >= 0.5
    assert safe.series("constrained").any()
    assert sum(i.mode != "mpc" for i in safe.infos) <= 0.01 * len(safe.infos)  # rare QP faults, handled
    assert np.abs(safe.series("tracking_errors")[-1, 1]) < 0.1  # back on the plan after the human left


def test_headline_switching_deviates_more_than_safe_mpc_in_the_papers_simulation():
    """As in the paper's simulated comparison (the switching input applied without slew limiting):
    mean |e| of switching is more than twice SafeMPC's (measured 1.80 m vs 0.71 m), and its V falls
    lower (-0.34 vs -0.05).  With the slew-limited actuator the two deviate alike here (measured 0.64 m
    vs 0.71 m; with the coarse HJI cache switching deviates 2x more there, see test_control_hji_coarse.py)."""
    safe = run_swerve(SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 10.0)), steer_slew=False)
    switch = run_swerve(SwitchingController(VF, NominalTrajectory.arc(8.0, 0.0, 10.0), slew_limit=False),
                        steer_slew=False)
    e_safe = np.abs(safe.series("tracking_errors")[:, 1]).mean()
    e_switch = np.abs(switch.series("tracking_errors")[:, 1]).mean()
    assert e_switch > 2.0 * e_safe
    assert any(i.mode == "avoid" for i in switch.infos)
    assert switch.series("values")[:, 0].min() < safe.series("values")[:, 0].min()


def test_several_humans_get_one_row_set_each():
    tr = NominalTrajectory.arc(8.0, 0.0, 5.0)
    ctrl = SafeMPC(VF, tr)
    humans = [[0.0, 3.0, 0.0, 8.0], [0.0, -3.0, 0.0, 8.0], [0.0, 40.0, 0.0, 8.0]]  # two critical, one far
    u, info = ctrl.step([0, 0, 0, 8.0, 0, 0], humans, 0.0)
    assert info.constrained.tolist() == [True, True, False]
    assert info.n_constraint_rows == 2 * MPCSettings().n_hji_steps
    assert info.in_grid.tolist() == [True, True, False] and np.isinf(info.values[2])
    assert np.isfinite(u).all()


def test_a_designated_humans_row_outranks_a_traffic_cars():
    """Squeezed: the human 7.5 m ahead is slower (its row asks to brake), a traffic car 7.5 m behind faster
    (its row asks to speed up).  At equal weights the QP splits the difference and drives on at the human
    (Fx > 0, the human's row violated by 2.5); with the car marked traffic (``n_designated`` = 1, its rows at
    ``traffic_hji_weight``) the human's row holds (full braking) and the car's gives (SUMO's followers brake);
    without the human's rows, or with the traffic car ahead, the car's weigh in full."""
    tr = NominalTrajectory.arc(6.0, 0.0, 10.0)
    humans = [[7.5, 0.0, 0.0, 3.0], [-7.5, 0.0, 0.0, 9.0]]
    out = {}
    for n_designated in (None, 1):
        ctrl = SafeMPC(VF, tr, settings=MPCSettings(eps=0.3))
        for k in range(3):
            u, info = ctrl.step([0, 0, 0, 6.0, 0, 0], humans, 0.01 * k, n_designated=n_designated)
        assert info.constrained.all() and info.status == "solved"
        out[n_designated] = u, info.hji_slack
    (u_equal, slack_equal), (u_ranked, slack_ranked) = out[None], out[1]
    assert u_equal[1] > 0 and slack_equal[0] > 1.0
    assert u_ranked[1] < 0.95 * X1.fx_min and abs(slack_ranked[0]) < 0.01 and slack_ranked[1] > 1.0
    # full weight, as a human's: the follower's rows alone (the human far away), and a traffic car ahead
    for pair in ([[0.0, 40.0, 0.0, 8.0], humans[1]], [humans[1], humans[0]]):
        u = [SafeMPC(VF, tr, settings=MPCSettings(eps=0.3)).step([0, 0, 0, 6.0, 0, 0], pair, 0.0, n)[0]
             for n in (None, 1)]
        np.testing.assert_array_equal(u[0], u[1])
    with pytest.raises(ValueError, match="n_designated must be an integer in \\[0, 2\\]"):
        ctrl.step([0, 0, 0, 6.0, 0, 0], humans, 0.03, n_designated=3)


def test_hji_row_cap_is_the_reach_fraction_of_the_best_reachable_value():
    """lower_j = min(-b, M u_r + f (best_j - M u_r)), best_j = max of M u over the corners of the input box
    reachable by step j; shortfall = max_j (-b - lower_j)."""
    rng = np.random.default_rng(5)
    m, b = rng.normal(0.0, [3.0, 2e-5], (4, 2)), rng.normal(0.0, 0.5, 4)  # per rad, per N
    u_r, reach = np.array([0.05, -2000.0]), 0.6 * (0.01 + 0.01 * np.arange(3))
    d_max, fx_min, fx_hi, frac = 0.4, -16000.0, 5000.0, 0.9
    m_rows, lower, short = np.zeros((12, 2)), np.full(12, -np.inf), np.empty(4)
    capped_rows_kernel(*step_rows(m, b, 3), u_r, reach, d_max, fx_min, fx_hi, frac, m_rows, lower, short)
    for i in range(4):
        now = m[i] @ u_r
        for j in range(3):
            deltas = (max(-d_max, u_r[0] - reach[j]), min(d_max, u_r[0] + reach[j]))
            best = max(m[i] @ [d, f] for d in deltas for f in (fx_min, fx_hi))
            assert lower[3 * i + j] == pytest.approx(min(-b[i], now + frac * (best - now)), rel=1e-12, abs=1e-12)
            assert m_rows[3 * i + j].tolist() == m[i].tolist()
        assert short[i] == pytest.approx(max(0.0, (-b[i] - lower[3 * i:3 * i + 3]).max()), abs=1e-12)
    assert (short > 0).any() and (short == 0).any()  # both capped and uncapped rows were exercised


def _random_pairs(rng, k):
    """k random 8-D relative states (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r, delta) and value gradients."""
    x = np.column_stack([rng.uniform(-10, 10, k), rng.uniform(-4, 4, k), rng.uniform(-0.5, 0.5, k),
                         rng.uniform(2, 11, k), rng.uniform(-0.5, 0.5, k), rng.uniform(2, 11, k),
                         rng.uniform(-0.3, 0.3, k), rng.uniform(-0.2, 0.2, k)])
    return x, rng.normal(0.0, 1.0, (k, 8))


@pytest.mark.parametrize("slew", [False, True])
def test_best_rate_is_the_first_rows_best_reachable_value(slew):
    """best_rate_kernel = max of M u + b over the inputs reachable by the first row (``capped_rows_kernel``'s
    box at reach_0), M, b from the worst-case rows kernel; on the 8-D rows through the steering rate
    (``slew_step_rows``, the row's need in place of -b)."""
    k = 40
    x, g = _random_pairs(np.random.default_rng(11), k)
    u_r, tau0, p, lim = np.array([0.04, -1500.0]), 0.01, X1.packed(), X1_HUMAN.packed()
    reach0, fx_hi = X1.delta_rate_max * tau0, X1.fx_upper(x[0, 3])
    rate = np.empty(k)
    best_rate_kernel(x, g, np.arange(k), u_r, p, lim, True, slew, tau0, reach0, X1.delta_max, X1.fx_min, fx_hi,
                     MODEL_UX_FLOOR, NO_BLEND, rate)
    m, b = np.empty((k, 2)), np.empty(k)
    worst_case_rows_kernel(np.ascontiguousarray(x[:, :7]), np.ascontiguousarray(g[:, :7]), u_r, p, lim, True, m, b)
    if slew:
        mj, need = slew_step_rows(m, b, g[:, 7], u_r[0], [tau0])
        m, need = mj[:, 0], need[:, 0]
    else:
        need = -b
    deltas = (max(-X1.delta_max, u_r[0] - reach0), min(X1.delta_max, u_r[0] + reach0))
    best = np.array([max(m[i] @ [d, f] for d in deltas for f in (X1.fx_min, fx_hi)) for i in range(k)])
    np.testing.assert_allclose(rate, best - need, rtol=1e-12, atol=1e-9)
    assert (rate < 0).any() and (rate > 0).any()


@pytest.mark.parametrize("slew", [False, True])
def test_force_only_rows_hold_the_steering_and_cap_over_the_force(slew):
    """MPCSettings.traffic_force_only: a force-only slot's row is the full row read with the steering held at
    delta_r (M_delta = 0, need - M_delta delta_r) and capped over the Fx range only; the other slots are as
    without it."""
    k = 30
    x, g = _random_pairs(np.random.default_rng(5), k)
    u_r, tau, p, lim = np.array([0.04, -1500.0]), np.array([0.01, 0.02, 0.03]), X1.packed(), X1_HUMAN.packed()
    reach, fx_hi, frac = X1.delta_rate_max * tau, X1.fx_upper(x[0, 3]), 0.9
    force = np.arange(k) % 2 == 1
    out = {}
    for flags in (np.zeros(k, dtype=bool), force):
        m_rows, lower, short = np.empty((3 * k, 2)), np.empty(3 * k), np.empty(k)
        safety_rows_kernel(x, g, np.arange(k), u_r, p, lim, True, slew, tau, reach, X1.delta_max, X1.fx_min, fx_hi,
                           frac, MODEL_UX_FLOOR, NO_BLEND, flags, m_rows, lower, short)
        out[flags.any()] = m_rows.reshape(k, 3, 2), lower.reshape(k, 3)
    (m_all, low_all), (m_f, low_f) = out[False], out[True]
    np.testing.assert_array_equal(m_f[~force], m_all[~force])
    np.testing.assert_array_equal(low_f[~force], low_all[~force])
    assert (m_f[force, :, 0] == 0).all() and np.array_equal(m_f[force, :, 1], m_all[force, :, 1])
    m, b = np.empty((k, 2)), np.empty(k)
    worst_case_rows_kernel(np.ascontiguousarray(x[:, :7]), np.ascontiguousarray(g[:, :7]), u_r, p, lim, True, m, b)
    need = slew_step_rows(m, b, g[:, 7], u_r[0], tau)[1] if slew else np.repeat(-b[:, None], 3, axis=1)
    need_held = need - m_all[:, :, 0] * u_r[0]
    mf = m_all[:, :, 1]
    now = mf * u_r[1]
    best = np.maximum(mf * X1.fx_min, mf * fx_hi)
    np.testing.assert_allclose(low_f[force], np.minimum(need_held, now + frac * (best - now))[force], rtol=1e-12,
                               atol=1e-9)


def test_look_ahead_trigger_adds_rows_where_v_falls_whatever_the_robot_does():
    """MPCSettings.hji_lead: a human closing fast from behind in the robot's lane (V 1.3 > eps, but V falls
    at > 1 m/s at the robot's best input) gets rows with a 1 s look-ahead, none with the paper's rule (and
    then the control is the tracking MPC's); a human falling back behind (V rising) gets none either way.  The
    switching baseline switches to its avoidance input on the same rule.  Traffic (not designated) keeps the
    paper's trigger."""
    tr = NominalTrajectory.arc(8.0, 0.0, 5.0)
    robot, closing, receding = [0, 0, 0, 8.0, 0, 0], [[-12.0, 0.0, 0.0, 14.0]], [[-9.0, 0.0, 0.0, 5.0]]
    info = {}
    for lead in (0.0, 1.0):
        for name, human in (("closing", closing), ("receding", receding)):
            ctrl = SafeMPC(VF, tr, settings=MPCSettings(eps=0.05, hji_lead=lead))
            info[lead, name] = ctrl.step(robot, human, 0.0)
    u_track, _ = TrackingMPC(tr).step(robot, closing, 0.0)
    v_close, rate_close = info[1.0, "closing"][1].values[0], info[1.0, "closing"][1].hji_rate[0]
    assert v_close > 0.05 and rate_close < -1.0 and v_close + 1.0 * rate_close <= 0.05
    assert info[1.0, "closing"][1].constrained.tolist() == [True]
    assert info[0.0, "closing"][1].constrained.tolist() == [False] and np.isnan(info[0.0, "closing"][1].hji_rate[0])
    np.testing.assert_array_equal(info[0.0, "closing"][0], u_track)
    assert info[1.0, "receding"][1].hji_rate[0] > 0 and not info[1.0, "receding"][1].constrained.any()
    assert info[1.0, "closing"][0][1] > u_track[1]  # the rows ask for more drive force, away from the human
    # the switching baseline's trigger is the same: avoidance with the look-ahead, tracking without
    for lead, mode in ((0.0, "mpc"), (1.0, "avoid")):
        _, sw = SwitchingController(VF, tr, settings=MPCSettings(eps=0.05, hji_lead=lead)).step(robot, closing, 0.0)
        assert sw.mode == mode
        assert (sw.hji_rate[0] == pytest.approx(rate_close, abs=1e-9)) if lead else np.isnan(sw.hji_rate[0])
    # the same car as traffic (n_designated = 0) keeps the paper's trigger in both controllers
    settings = MPCSettings(eps=0.05, hji_lead=1.0)
    u, traffic = SafeMPC(VF, tr, settings=settings).step(robot, closing, 0.0, n_designated=0)
    assert not traffic.constrained.any() and np.isnan(traffic.hji_rate[0])
    np.testing.assert_array_equal(u, u_track)
    _, sw = SwitchingController(VF, tr, settings=settings).step(robot, closing, 0.0, n_designated=0)
    assert sw.mode == "mpc" and np.isnan(sw.hji_rate[0])


# ---------------------------------------------------------------------------------------- bad input, faults
def test_bad_inputs_raise_clear_errors():
    ctrl = TrackingMPC(NominalTrajectory.arc(8.0, 0.0, 5.0))
    with pytest.raises(ValueError, match="robot_state must be finite"):
        ctrl.step([0, np.nan, 0, 8, 0, 0], (), 0.0)
    with pytest.raises(ValueError, match="Ux must be >= 0"):
        ctrl.step([0, 0, 0, -1.0, 0, 0], (), 0.0)
    with pytest.raises(ValueError, match="human 1 state must be finite"):
        ctrl.step([0, 0, 0, 8, 0, 0], [[0, 3, 0, 8], [0, np.inf, 0, 8]], 0.0)
    with pytest.raises(ValueError, match="shape"):
        ctrl.step([0, 0, 0, 8, 0, 0], [[0, 3, 0]], 0.0)
    with pytest.raises(ValueError, match="no reference"):
        TrackingMPC().step([0, 0, 0, 8, 0, 0], (), 0.0)
    with pytest.raises(ValueError, match="value_function needs"):
        SafeMPC(object())


def test_short_reference_is_extended_and_flagged():
    tr = NominalTrajectory.arc(8.0, 0.0, 1.0)  # ends 1 s in: the 2 s horizon runs past it
    ctrl = TrackingMPC(tr)
    res = simulate_closed_loop(ctrl, [0, 0, 0, 8.0, 0, 0], duration=1.5)
    ext = res.series("reference_extended")
    assert ext.all()
    assert np.abs(res.series("tracking_errors")[:, 1]).max() < 0.01
    assert res.robot[-1, 3] == pytest.approx(8.0, abs=0.05)  # kept driving at the held speed


def test_human_far_outside_grid_gives_no_constraint_and_is_flagged():
    ctrl = SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 5.0))
    u, info = ctrl.step([0, 0, 0, 8.0, 0, 0], [[200.0, 0.0, 0.0, 8.0]], 0.0)
    assert info.out_of_grid.tolist() == [True] and not info.constrained.any()
    u_ref, _ = TrackingMPC(NominalTrajectory.arc(8.0, 0.0, 5.0)).step([0, 0, 0, 8.0, 0, 0], (), 0.0)
    assert np.array_equal(u, u_ref)


def test_solver_failure_holds_then_falls_back_then_recovers():
    """Ux above ux_max cannot be undone within one short step: the QP is infeasible.  First fault: hold
    the previous control; second: brake (warning); once the speed is back under the bound: MPC again."""
    s = MPCSettings(ux_max=15.0)
    ctrl = TrackingMPC(NominalTrajectory.arc(15.0, 0.0, 6.0), settings=s)
    ctrl.reset(control=[0.0, 500.0])
    with pytest.warns(RuntimeWarning, match="consecutive QP failures"):
        res = simulate_closed_loop(ctrl, [0, 0, 0, 15.4, 0, 0], duration=1.0)
    modes = [i.mode for i in res.infos]
    assert modes[0] == "hold" and modes[1] == "fallback-brake"
    np.testing.assert_array_equal(res.controls[0], [0.0, 500.0])
    assert res.controls[1, 1] == s.brake_fx
    first_ok = modes.index("mpc")
    assert all(m == "mpc" for m in modes[first_ok:])
    assert res.infos[-1].failure_count == first_ok and res.infos[-1].fallback_count == first_ok - 1
    assert res.infos[first_ok].failures == 0


def test_analytic_value_function_gradient_is_exact():
    rng = np.random.default_rng(5)
    lo, hi = [-10, -4, -1, 2, -1, 2, -0.8], [10, 4, 1, 11, 1, 11, 0.8]
    x = rng.uniform(lo, hi, size=(20, 7))
    q = VF.evaluate(x)
    for j in range(7):
        d = np.zeros(7)
        d[j] = 1e-6
        fd = (VF.evaluate(x + d).value - VF.evaluate(x - d).value) / 2e-6
        np.testing.assert_allclose(q.gradient[:, j], fd, rtol=1e-5, atol=1e-6)
    assert VF.evaluate([0, LANE, 0, 8, 0, 8, 0]).value == pytest.approx(0.5)


def test_each_step_solves_its_qp():
    """Against an exact solve (OSQP to 1e-7) of the same QP, without the preconditioning (``qp``): the first
    input of every step of a swerve, whose steps change between with and without HJI rows, is within
    1 mrad of the QP's optimum (0.2 mrad at most on this loop), and Fx within 0.4 kN on the steps without rows
    (0.19 kN) and 3 kN with them (2.2 kN, median 31 N).  Fx is the loose direction where the L1 HJI slack
    is active: the cost is nearly flat along it, within OSQP's tolerances (eps_abs = eps_rel = 1e-3)."""
    import osqp

    ctrl = SafeMPC(VF, NominalTrajectory.arc(8.0, 0.0, 5.0))
    qp, errors, kinds = ctrl.qp, [], []
    solve = qp.solve

    def checked(q_warm, u_warm, reset_dual=False):
        sol = solve(q_warm, u_warm, reset_dual)
        lay = qp.layout
        rows, cols, vals = qp.triplets()
        p_rows, p_cols, p_vals, q_lin = qp.cost()
        l, u = qp.bounds()
        exact = osqp.OSQP()
        exact.setup(sp.csc_matrix((p_vals, (p_rows, p_cols)), shape=(lay.n_var, lay.n_var)), q_lin,
                    sp.csc_matrix((vals, (rows, cols)), shape=(lay.n_con, lay.n_var)), np.maximum(l, -1e30),
                    np.minimum(u, 1e30), verbose=False, eps_abs=1e-7, eps_rel=1e-7, max_iter=100000, polishing=True)
        res = exact.solve(raise_error=False)
        assert res.info.status == "solved"
        u0 = res.x[lay.var_u:lay.var_u + 2] * [ctrl.settings.delta_scale, ctrl.settings.fx_scale]
        errors.append(np.abs(sol.u[0] - u0))
        kinds.append(bool(np.isfinite(l[slice(*lay.rows["hji"])]).any()))
        return sol

    qp.solve = checked
    run_swerve(ctrl, duration=3.0)
    errors, kinds = np.array(errors), np.array(kinds)
    assert kinds.any() and (np.diff(kinds.astype(int)) != 0).sum() >= 2  # both kinds, changing back and forth
    assert errors[:, 0].max() < 1e-3
    assert errors[~kinds, 1].max() < 400.0 and errors[kinds, 1].max() < 3000.0
