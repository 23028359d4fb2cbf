"""Action library and robot rollouts: sizes, ordering, exact longitudinal kinematics, and the lateral
triple-integrator profile against its closed-form step response and an independent fine integration."""

import math

import numpy as np
import pytest

from weaving_cosim.planning.actions import ActionLibrary, candidate_commands, lateral_transition, rollout
from weaving_cosim.vehicles.integrate import simulate


def test_library_is_4096_lexicographic_sequences():
    lib = ActionLibrary()
    seq = lib.sequences()
    assert lib.n_actions == 8 and seq.shape == (4096, 4)
    assert len({tuple(r) for r in seq}) == 4096
    # lexicographic: index = sum digit * 8^(3 - ply)
    assert (seq @ 8 ** np.arange(3, -1, -1) == np.arange(4096)).all()
    assert lib.n_steps == 15 and lib.steps_per_ply == 3
    assert lib.action(5) == (4.0, 1) and lib.action(2) == (-3.0, 0)


def test_lateral_step_response_matches_closed_form():
    lam, dt = 2.0, 0.1
    ad, bd = lateral_transition(lam, dt)
    z = np.zeros(3)
    for k in range(1, 60):
        z = ad @ z + bd * 3.7
        tau = lam * k * dt
        exact = 3.7 * (1 - math.exp(-tau) * (1 + tau + tau ** 2 / 2))
        assert z[0] == pytest.approx(exact, abs=1e-9)
        assert z[1] >= -1e-12  # monotone: no overshoot for a triple real pole
        assert z[0] <= 3.7 + 1e-12


def test_rollout_matches_fine_integration_through_target_switch():
    lib = ActionLibrary()
    lam = lib.lateral_bandwidth
    accel = np.array([[4.0] * 3 + [-3.0] * 6 + [0.0] * 6])
    ytgt = np.array([[3.7] * 6 + [0.0] * 3 + [3.7] * 6])
    tr = rollout(lib, (5.0, 0.2, 8.0, 0.1, -0.2), accel, ytgt)

    def f(z, target):
        y, vy, ay = z
        return np.array([vy, ay, -lam ** 3 * (y - target) - 3 * lam ** 2 * vy - 3 * lam * ay])

    z = np.array([0.2, 0.1, -0.2])
    for k in range(15):
        z = simulate(f, z, lib.dt, 1, ytgt[0, k], substeps=50)[-1]
        assert tr.y[0, k + 1] == pytest.approx(z[0], abs=1e-7)
        assert tr.vy[0, k + 1] == pytest.approx(z[1], abs=1e-6)
        assert tr.ay[0, k + 1] == pytest.approx(z[2], abs=1e-5)
    t = np.arange(16) * lib.dt
    # constant-acceleration kinematics, exact
    v_exp = 8.0 + np.concatenate([[0], np.cumsum(accel[0] * lib.dt)])
    assert np.allclose(tr.v[0], v_exp)
    assert tr.s[0, 3] == pytest.approx(5.0 + 8.0 * 0.3 + 0.5 * 4.0 * 0.09)
    assert np.allclose(tr.a, accel)
    assert t[-1] == pytest.approx(1.5)


def test_speed_never_negative_and_applied_acceleration_reports_stop():
    lib = ActionLibrary()
    tr = rollout(lib, (0.0, 0.0, 1.0, 0.0, 0.0), np.full((1, 15), -6.0), np.zeros((1, 15)))
    assert (tr.v >= 0).all() and tr.v[0, -1] == 0.0
    assert tr.a[0, 0] == pytest.approx(-6.0) and tr.a[0, -1] == 0.0
    assert (np.diff(tr.s[0]) >= 0).all()


def test_candidate_commands_prepend_committed_and_extend():
    lib = ActionLibrary()
    seq, acc, yt = candidate_commands(lib, (-3.0, 1.5), (0.0, 3.7), extra_steps=7)
    assert acc.shape == yt.shape == (4096, 22)
    assert (acc[:, :3] == -3.0).all() and (yt[:, :3] == 1.5).all()
    c = 8 ** 3 * 6 + 8 ** 2 * 1 + 8 * 2 + 7  # plies 6, 1, 2, 7
    assert list(acc[c, 3:15:3]) == [-6.0, 0.0, -3.0, -6.0]
    assert list(yt[c, 3:15:3]) == [0.0, 3.7, 0.0, 3.7]
    assert (acc[:, 15:] == 0.0).all() and (yt[c, 15:] == 3.7).all()


@pytest.mark.parametrize("kwargs", [dict(accelerations=()), dict(n_plies=0), dict(ply_dt=0.25),
                                    dict(dt=-0.1), dict(lateral_bandwidth=float("nan"))])
def test_library_validation(kwargs):
    with pytest.raises(ValueError, match="ActionLibrary"):
        ActionLibrary(**kwargs)
