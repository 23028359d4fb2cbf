"""Exact Jacobians of the path-frame bicycle model and of the HJI constraint against finite differences."""

import numpy as np
import pytest

from weaving_cosim.control.linearize import body_control_jacobian, low_speed_jacobian, path_dynamics_jacobian
from weaving_cosim.control.safety import hji_constraint
from weaving_cosim.reachability.relative_dynamics import relative_dynamics
from weaving_cosim.vehicles import X1, PathBicycle
from weaving_cosim.vehicles.low_speed import LowSpeedSettings, low_speed_accel


def _random_points(rng, n):
    # saturated front and rear tires (large slip), braking past the front friction limit
    yield np.array([0, 5.0, 2.0, 0.8, 0.1, 0]), np.array([-0.3, 3000.0]), np.array([5.0, 0.01])
    yield np.array([0, 6.0, -1.5, -0.9, 0, 0]), np.array([0.3, -16000.0]), np.array([6.0, 0.0])
    for _ in range(n):
        q = np.array([rng.normal(), rng.uniform(2, 30), rng.normal(0, 0.5), rng.normal(0, 0.3),
                      rng.normal(0, 0.1), rng.normal()])
        u = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-16000, 5600)])
        ref = np.array([rng.uniform(2, 30), rng.normal(0, 0.02)])
        yield q, u, ref


@pytest.mark.parametrize("steer_terms", [True, False])
def test_path_jacobian_matches_central_differences(steer_terms):
    """Random states cover linear and saturated tires, drive and brake (both force-split branches)."""
    model = PathBicycle(X1, steer_terms=steer_terms)
    rng = np.random.default_rng(1)
    for q, u, ref in _random_points(rng, 150):
        f, a_mat, b_mat = path_dynamics_jacobian(q, u, ref, X1, steer_terms)
        np.testing.assert_allclose(f, model.derivative(q, u, ref), rtol=1e-12, atol=1e-9)
        a_fd = np.empty((6, 6))
        for j in range(6):
            d = np.zeros(6)
            d[j] = 1e-6 * max(1.0, abs(q[j]))
            a_fd[:, j] = (model.derivative(q + d, u, ref) - model.derivative(q - d, u, ref)) / (2 * d[j])
        b_fd = np.empty((6, 2))
        for j, h in enumerate((1e-7, 1e-3)):
            d = np.zeros(2)
            d[j] = h
            b_fd[:, j] = (model.derivative(q, u + d, ref) - model.derivative(q, u - d, ref)) / (2 * h)
        np.testing.assert_allclose(a_mat, a_fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(a_mat).max()))
        np.testing.assert_allclose(b_mat, b_fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(b_mat).max()))


def test_fiala_jacobian_branches():
    """Linear region: dFy/dtan = -C (1 - rho)^2; saturated: 0 and Fy = -Fy_max sign(tan alpha)."""
    from weaving_cosim.control.linearize import fiala_jacobian
    from weaving_cosim.vehicles.tires import fiala_force_tan
    fz, fx, c, mu = 9000.0, 2000.0, 140e3, 0.92
    fy_max = np.sqrt((mu * fz) ** 2 - fx**2)
    for tan_a in (0.01, -0.03, 0.2, -1.0):
        fy, d_tan, d_fz, d_fx = fiala_jacobian(tan_a, fz, fx, c, mu)
        assert fy == pytest.approx(fiala_force_tan(tan_a, fz, fx, c, mu))
        rho = abs(tan_a) * c / (3 * fy_max)
        assert d_tan == pytest.approx(-c * (1 - rho) ** 2 if rho <= 1 else 0.0)
        h = 1e-3
        assert d_fz == pytest.approx((fiala_force_tan(tan_a, fz + h, fx, c, mu)
                                      - fiala_force_tan(tan_a, fz - h, fx, c, mu)) / (2 * h), rel=1e-6)
        assert d_fx == pytest.approx((fiala_force_tan(tan_a, fz, fx + h, c, mu)
                                      - fiala_force_tan(tan_a, fz, fx - h, c, mu)) / (2 * h), rel=1e-6)
    assert fiala_jacobian(0.1, fz, 9000.0, c, mu) == (0.0, 0.0, 0.0, 0.0)  # |Fx| >= mu Fz: no lateral force


def test_path_jacobian_batch_shapes_and_validation():
    f, a_mat, b_mat = path_dynamics_jacobian(np.tile([0, 10, 0, 0, 0, 0.0], (3, 1)), [0.01, 100.0], [10, 0.0])
    assert f.shape == (3, 6) and a_mat.shape == (3, 6, 6) and b_mat.shape == (3, 6, 2)
    with pytest.raises(ValueError, match="Ux"):
        path_dynamics_jacobian([0, 0, 0, 0, 0, 0.0], [0, 0.0], [10, 0.0])


def test_hji_constraint_is_the_exact_linearisation_of_grad_v_dot_f():
    """M u + b = grad . f(x, u, u_H) to first order in u, with M from the exact body Jacobian."""
    rng = np.random.default_rng(2)
    for steer_terms in (False, True):
        for _ in range(40):
            x = np.array([rng.uniform(-10, 10), rng.uniform(-4, 4), rng.uniform(-1, 1), rng.uniform(3, 12),
                          rng.uniform(-1, 1), rng.uniform(3, 12), rng.uniform(-0.5, 0.5)])
            g = rng.normal(size=7)
            ur = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-15000, 5000)])
            uh = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-3, 2)])
            m, b = hji_constraint(x[None], g[None], ur, uh[None], X1, steer_terms)
            gf = lambda u: g @ relative_dynamics(x, u, uh, X1, steer_terms)  # noqa: E731
            assert m[0] @ ur + b[0] == pytest.approx(gf(ur), rel=1e-12, abs=1e-9)
            for j, h in enumerate((1e-7, 1e-3)):
                d = np.zeros(2)
                d[j] = h
                assert m[0, j] == pytest.approx((gf(ur + d) - gf(ur - d)) / (2 * h), rel=1e-5, abs=1e-9)
            jac = body_control_jacobian(x[3], x[4], x[6], ur, X1, steer_terms)
            np.testing.assert_allclose(m[0], g[[3, 4, 6]] @ jac, rtol=1e-12, atol=1e-15)


def test_worst_case_rows_kernel_uses_the_games_worst_case_human():
    from weaving_cosim.control.safety import worst_case_rows_kernel
    from weaving_cosim.reachability.game import worst_case_human_input
    from weaving_cosim.vehicles import X1_HUMAN
    rng = np.random.default_rng(4)
    x = np.column_stack([rng.uniform(-10, 10, 30), rng.uniform(-4, 4, 30), rng.uniform(-1, 1, 30),
                         rng.uniform(3, 12, 30), rng.uniform(-1, 1, 30), rng.uniform(3, 12, 30),
                         rng.uniform(-0.5, 0.5, 30)])
    g = rng.normal(size=(30, 7))
    ur = np.array([0.05, -2000.0])
    m, b = np.empty((30, 2)), np.empty(30)
    worst_case_rows_kernel(x, g, ur, X1.packed(), X1_HUMAN.packed(), False, m, b)
    m_ref, b_ref = hji_constraint(x, g, ur, worst_case_human_input(g, x, X1_HUMAN), X1, False)
    np.testing.assert_array_equal(m, m_ref)
    np.testing.assert_array_equal(b, b_ref)


def _low_speed_path_accel(q, u, ref, p, ls):
    """The path-frame model with the low-speed accelerations, written out (the QP's model): f (6,)."""
    ds, ux, uy, r, dpsi, e = q
    dux, duy, dr = low_speed_accel(ux, uy, r, u[0], u[1], p, True, ls)
    along = ux * np.cos(dpsi) - uy * np.sin(dpsi)
    return np.array([along - ref[0], dux, duy, dr, r - ref[1] * along, ux * np.sin(dpsi) + uy * np.cos(dpsi)])


@pytest.mark.parametrize("ux", [0.0, 0.6, 1.0, 1.8, 2.5, 3.5])
def test_low_speed_jacobian_matches_central_differences(ux):
    """d(dUx, dUy, dr)/d(Ux, Uy, r, delta, Fx) of the plant's low-speed form (kinematic below 1 m/s, blended to
    3 m/s, the dw/dUx term included): the HJI rows of a V solved in that form (standstill hold) and the QP's
    model (``path_jacobian``, no hold); at a standstill braking moves nothing, so the held Jacobian is 0."""
    p, ls = X1.packed(), LowSpeedSettings().packed()
    rng = np.random.default_rng(int(10 * ux))
    for _ in range(20):
        uy, r = (rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2)) if ux > 0 else (0.0, 0.0)
        delta, fx = rng.uniform(-0.25, 0.25), rng.choice([rng.uniform(600.0, 4000.0), rng.uniform(-6000.0, -600.0)])
        x0 = np.array([ux, uy, r, delta, fx])
        jac, work = np.empty((3, 5)), np.empty((3, 5))
        val = low_speed_jacobian(ux, uy, r, delta, fx, p, True, ls, True, jac, work)
        np.testing.assert_array_equal(val, low_speed_accel(ux, uy, r, delta, fx, p, True, ls))
        cols = range(5) if ux > 0 else range(3, 5)  # Ux = 0: one-sided in Ux (no reversing)
        for col in cols:
            h = np.zeros(5)
            h[col] = 1e-3 if col == 4 else 1e-6
            hi = np.array(low_speed_accel(*(x0 + h), p, True, ls))
            lo = np.array(low_speed_accel(*(x0 - h), p, True, ls))
            # (at Ux = v_kin the central difference errs by ~h (f_dyn - f_kin) in the Ux column: w ~ s^2 there)
            np.testing.assert_allclose(jac[:, col], (hi - lo) / (2 * h[col]), rtol=1e-5,
                                       atol=1e-5 if col == 0 else 1e-6)
        if ux == 0.0 and fx < 0:  # braking at a standstill: held, and no input moves the car
            np.testing.assert_array_equal(jac[:, 3:5], 0.0)
        q = np.array([0.3, ux, uy, r, rng.uniform(-0.1, 0.1), 0.2])
        ref = np.array([ux + 1.0, 0.01])
        f, a_mat, b_mat = path_dynamics_jacobian(q, np.array([delta, fx]), ref, X1, True, LowSpeedSettings())
        jac_qp = np.empty((3, 5))
        low_speed_jacobian(ux, uy, r, delta, fx, p, True, ls, False, jac_qp, work)
        np.testing.assert_array_equal(a_mat[1:4, 1:4], jac_qp[:, :3])
        np.testing.assert_array_equal(b_mat[1:4], jac_qp[:, 3:5])
        if ux > 0 or fx > 0:  # the QP's model is the plant's where the hold does not act
            np.testing.assert_array_equal(jac_qp, jac)
            np.testing.assert_allclose(f, _low_speed_path_accel(q, [delta, fx], ref, p, ls), rtol=1e-12, atol=1e-12)
        else:  # ... and without the hold at a standstill dUx = F / m, which the QP's Ux >= 0 row bounds
            assert f[1] == pytest.approx((fx - X1.drag_0) / X1.mass) and b_mat[1, 1] == pytest.approx(1 / X1.mass)


def test_low_speed_path_jacobian_is_the_dynamic_one_above_the_blend():
    """Above v_dyn the QP's low-speed model is bit-identical to the dynamic bicycle's."""
    rng = np.random.default_rng(3)
    for q, u, ref in _random_points(rng, 40):
        q = q.copy()
        q[1] = max(q[1], 3.0)
        dyn = path_dynamics_jacobian(q, u, ref, X1, True)
        low = path_dynamics_jacobian(q, u, ref, X1, True, LowSpeedSettings())
        for a, b in zip(dyn, low):
            np.testing.assert_array_equal(a, b)
