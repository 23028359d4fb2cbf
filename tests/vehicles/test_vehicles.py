"""Vehicle models against physics: Fiala tire properties, steady-state cornering, drag, limits, RK4."""

import math

import numpy as np
import pytest

from weaving_cosim.vehicles import X1, X1_HUMAN, Bicycle, PathBicycle, Unicycle, fiala_lateral_force, rk4, simulate
from weaving_cosim.vehicles.params import VehicleParams

C, MU, FZ = X1.c_alpha_f, X1.mu, 9000.0


def fy(alpha, fx=0.0, fz=FZ):
    return fiala_lateral_force(alpha, fz, fx, C, MU)


def sliding_angle(fx=0.0, fz=FZ):
    return math.atan(3.0 * math.sqrt((MU * fz) ** 2 - fx**2) / C)


@pytest.mark.parametrize("fx", [0.0, 3000.0, -6000.0])
def test_fiala_continuous_at_sliding_limit(fx):
    a_sl = sliding_angle(fx)
    fy_max = math.sqrt((MU * FZ) ** 2 - fx**2)
    below, above = fy(a_sl * (1 - 1e-9), fx), fy(a_sl * (1 + 1e-9), fx)
    assert abs(below - above) < 1e-3
    assert above == pytest.approx(-fy_max)


def test_fiala_odd_saturating_and_linear_at_small_slip():
    alpha = np.linspace(-0.6, 0.6, 2001)
    for fx in (0.0, 4000.0):
        f = fy(alpha, fx)
        np.testing.assert_allclose(fy(-alpha, fx), -f, atol=1e-9)
        fy_max = math.sqrt((MU * FZ) ** 2 - fx**2)
        assert np.all(np.abs(f) <= fy_max * (1 + 1e-12))
        beyond = np.abs(alpha) > sliding_angle(fx)
        np.testing.assert_allclose(np.abs(f[beyond]), fy_max)
        assert np.all(np.diff(f) <= 1e-9)  # monotone non-increasing in alpha
    # Cornering stiffness is the slope at the origin: Fy ~ -C alpha.
    assert fy(1e-6) / 1e-6 == pytest.approx(-C, rel=1e-4)


def test_fiala_zero_when_longitudinal_force_uses_all_friction():
    for fx in (MU * FZ, -MU * FZ, 1.5 * MU * FZ):
        np.testing.assert_array_equal(fy(np.array([-0.2, 0.01, 0.3]), fx), 0.0)


def test_normal_loads_sum_to_weight_and_transfer_rearward_under_drive():
    from weaving_cosim.vehicles.tires import normal_loads

    p = X1.packed()
    for fx in (-16000.0, 0.0, 5000.0):
        fzf, fzr = normal_loads(fx, p)
        assert fzf + fzr == pytest.approx(X1.mass * X1.g)
    assert normal_loads(5000.0, p)[1] > normal_loads(0.0, p)[1]


@pytest.mark.parametrize("speed", [8.0, 20.0])
def test_steady_state_cornering_matches_understeer_gradient(speed):
    """Small steering: r_ss = Ux delta / (L + K Ux^2), K = (m/L)(b/C_f - a/C_r)."""
    model = Bicycle(X1, steer_terms=True)
    delta = 0.01
    x = np.array([0.0, 0.0, 0.0, speed, 0.0, 0.0])
    for _ in range(800):  # 8 s at 100 Hz with a speed-holding force
        fx = X1.drag_0 + X1.drag_1 * x[3] + 2000.0 * (speed - x[3])
        x = rk4(model.derivative, x, 0.01, np.array([delta, fx]))
    r_linear = x[3] * delta / (X1.wheelbase + X1.understeer_gradient() * x[3] ** 2)
    assert x[3] == pytest.approx(speed, rel=1e-3)
    assert x[5] == pytest.approx(r_linear, rel=0.02)
    # Steady state: the derivatives of (Uy, r) vanish.
    d = model.derivative(x, [delta, X1.drag_0 + X1.drag_1 * x[3]])
    assert abs(d[4]) < 1e-3 and abs(d[5]) < 1e-3


def test_coasting_decelerates_by_drag_exactly():
    d = Bicycle(X1).derivative([0.0, 0.0, 0.3, 15.0, 0.0, 0.0], [0.0, 0.0])
    assert d[3] == pytest.approx(-(X1.drag_0 + X1.drag_1 * 15.0) / X1.mass)
    assert d[0] == pytest.approx(15.0 * math.cos(0.3)) and d[1] == pytest.approx(15.0 * math.sin(0.3))


def test_steer_terms_flag_changes_only_the_steering_projection():
    x = np.array([0.0, 0.0, 0.0, 10.0, 0.3, 0.1])
    u = np.array([0.2, -8000.0])
    with_terms = Bicycle(X1, steer_terms=True).derivative(x, u)
    without = Bicycle(X1, steer_terms=False).derivative(x, u)
    np.testing.assert_allclose(with_terms[:3], without[:3])
    assert not np.allclose(with_terms[3:], without[3:])
    np.testing.assert_allclose(Bicycle(X1, True).derivative(x, [0.0, -8000.0]),
                               Bicycle(X1, False).derivative(x, [0.0, -8000.0]))


def test_path_model_matches_global_model_on_a_straight_reference():
    """On the x axis with kappa = 0: e = y, dpsi = psi, d(ds)/dt = dx/dt - V."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        psi, ux, uy, r = rng.uniform(-0.4, 0.4), rng.uniform(3, 25), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)
        y, ds, v_ref = rng.uniform(-2, 2), rng.uniform(-3, 3), rng.uniform(3, 25)
        u = [rng.uniform(-0.3, 0.3), rng.uniform(-10000, 5000)]
        g = Bicycle(X1).derivative([0.0, y, psi, ux, uy, r], u)
        q = PathBicycle(X1).derivative([ds, ux, uy, r, psi, y], u, [v_ref, 0.0])
        np.testing.assert_allclose(q, [g[0] - v_ref, g[3], g[4], g[5], g[2], g[1]], rtol=1e-12, atol=1e-12)
    q = PathBicycle(X1).derivative([0.0, 10.0, 0.0, 0.2, 0.0, 0.0], [0.0, 0.0], [10.0, 0.01])
    assert q[4] == pytest.approx(0.2 - 0.01 * 10.0)


def test_robot_control_clipping_respects_power_and_steering_limits():
    model = Bicycle(X1)
    u = model.clip_control([[1.0, 1e5], [-1.0, -1e5]], [20.0, 20.0])
    np.testing.assert_allclose(u[0], [X1.delta_max, min(X1.fx_max, X1.p_max / 20.0)])
    np.testing.assert_allclose(u[1], [-X1.delta_max, X1.fx_min])


def test_human_clip_is_feasible_and_idempotent():
    model = Unicycle(X1_HUMAN)
    rng = np.random.default_rng(1)
    u = rng.uniform([-2.0, -15.0], [2.0, 15.0], size=(500, 2))
    v = rng.uniform(1.0, 30.0, size=500)
    clipped = model.clip_control(u, v)
    assert model.is_feasible(clipped, v).all()
    np.testing.assert_allclose(model.clip_control(clipped, v), clipped, atol=1e-12)
    assert X1_HUMAN.kappa_max == pytest.approx(0.1132, abs=1e-4)


def test_rk4_is_fourth_order_on_a_unicycle_circle():
    """Constant (omega, a = 0): an exact circle of radius v / omega."""
    model = Unicycle()
    v, omega, T = 10.0, 0.5, 2.0
    exact = np.array([v / omega * math.sin(omega * T), v / omega * (1 - math.cos(omega * T))])
    errors = []
    for n in (10, 20):
        traj = simulate(model.derivative, [0.0, 0.0, 0.0, v], T / n, n, [omega, 0.0])
        errors.append(np.linalg.norm(traj[-1, :2] - exact))
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.1)


def test_bad_inputs_raise_clear_errors():
    model = Bicycle(X1)
    with pytest.raises(ValueError, match="finite"):
        model.derivative([0, 0, 0, np.nan, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="Ux must be > 0"):
        model.derivative([0, 0, 0, 0.0, 0, 0], [0, 0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 6\)"):
        model.derivative([0, 0, 0, 5.0], [0, 0])
    with pytest.raises(ValueError, match="do not broadcast"):
        model.derivative(np.ones((3, 6)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        model.derivative([0, 0, 0, 5.0, 0, 0], [np.inf, 0])
    with pytest.raises(ValueError, match="dt"):
        rk4(model.derivative, [0, 0, 0, 5.0, 0, 0], -0.1, [0, 0])
    with pytest.raises(ValueError, match="mass"):
        VehicleParams(**{**X1.to_dict(), "mass": -1.0})
    with pytest.raises(ValueError, match="fx_min"):
        VehicleParams(**{**X1.to_dict(), "fx_min": 100.0})
