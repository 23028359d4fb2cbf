"""NominalTrajectory: validation, interpolation, extension, projection, constructors."""

import math

import numpy as np
import pytest

from weaving_cosim.control import NominalTrajectory


def _arrays(n=5):
    t = np.arange(n, dtype=float)
    return dict(t=t, s=2 * t, v=np.full(n, 2.0), a=np.zeros(n), x=2 * t, y=np.zeros(n),
                heading=np.zeros(n), curvature=np.zeros(n))


@pytest.mark.parametrize("field,value,match", [
    ("t", np.array([0, 1, 1, 2, 3.0]), "strictly increasing"),
    ("x", np.array([0, 1, np.nan, 2, 3.0]), "finite"),
    ("y", np.zeros(4), "4 samples"),
    ("v", -np.ones(5), "v must be >= 0"),
    ("s", np.array([0, 2, 1, 3, 4.0]), "non-decreasing"),
])
def test_validation_names_field(field, value, match):
    kw = _arrays()
    kw[field] = value
    with pytest.raises(ValueError, match=match):
        NominalTrajectory(**kw)


def test_interpolation_is_linear_and_scalar_or_array():
    kw = _arrays()
    kw["v"] = np.array([1.0, 2, 3, 4, 5])
    tr = NominalTrajectory(**kw)
    smp = tr.sample(1.25)
    assert smp.v == pytest.approx(2.25) and not smp.extended and isinstance(smp.v, float)
    arr = tr.sample(np.array([[0.5, 3.5]]))
    np.testing.assert_allclose(arr.v, [[1.5, 4.5]])
    assert arr.v.shape == (1, 2) and not arr.extended.any()


def test_extension_holds_last_sample_at_constant_speed():
    tr = NominalTrajectory.arc(8.0, 0.01, 2.0, heading0=0.3)
    end = tr.sample(tr.t_end)
    late = tr.sample(tr.t_end + 1.5)
    assert late.extended and not end.extended
    assert late.v == end.v and late.heading == pytest.approx(end.heading) and late.curvature == 0.0
    assert late.s == pytest.approx(end.s + 12.0)
    assert math.hypot(late.x - end.x, late.y - end.y) == pytest.approx(12.0)
    assert math.atan2(late.y - end.y, late.x - end.x) == pytest.approx(end.heading)


def test_arc_geometry_matches_circle():
    kappa = 0.02
    tr = NominalTrajectory.arc(10.0, kappa, 10.0)
    centre = np.array([0.0, 1 / kappa])
    np.testing.assert_allclose(np.hypot(tr.x - centre[0], tr.y - centre[1]), 1 / kappa, rtol=1e-12)
    # a point 1 m outside the circle at angle 40 deg along: e = -1 (to the right), s = R * angle
    ang = math.radians(40)
    p = centre + (1 / kappa + 1.0) * np.array([math.sin(ang), -math.cos(ang)])
    proj = tr.project(*p)
    assert proj.e == pytest.approx(-1.0, abs=2e-3)
    assert proj.s == pytest.approx(ang / kappa, rel=1e-3)
    assert proj.sample.heading == pytest.approx(ang, abs=1e-3)


def test_tracking_errors_sign_conventions():
    tr = NominalTrajectory.from_path(np.linspace(0, 100, 201), np.zeros(201), 10.0)
    ds, e, dpsi = tr.tracking_errors(35.0, 0.4, 0.1, t=3.0)
    assert (ds, e, dpsi) == pytest.approx((5.0, 0.4, 0.1))
    ds, e, dpsi = tr.tracking_errors(-5.0, -0.2, 2 * math.pi - 0.05, t=0.0)  # before the start: ray
    assert (ds, e, dpsi) == pytest.approx((-5.0, -0.2, -0.05))


def test_lane_change_shape_and_curvature():
    tr = NominalTrajectory.lane_change(25.0, width=3.7)
    assert tr.y[0] == 0.0 and tr.y[-1] == pytest.approx(3.7)
    np.testing.assert_allclose(np.diff(tr.s) / np.diff(tr.t), 25.0)
    # curvature = d heading / ds (independent finite-difference check)
    dh = np.gradient(tr.heading, tr.s)
    np.testing.assert_allclose(dh, tr.curvature, atol=2e-4)
    # arc length consistent with the polyline
    chord = np.concatenate([[0], np.cumsum(np.hypot(np.diff(tr.x), np.diff(tr.y)))])
    np.testing.assert_allclose(chord, tr.s, atol=1e-3)


def test_from_path_recovers_circle_curvature_and_time():
    ang = np.linspace(0, 1.0, 400)
    x, y = 50 * np.sin(ang), 50 * (1 - np.cos(ang))
    v = np.linspace(5, 10, 400)
    tr = NominalTrajectory.from_path(x, y, v, t0=2.0)
    np.testing.assert_allclose(tr.curvature[2:-2], 0.02, rtol=1e-3)
    assert tr.t[0] == 2.0
    # v linear in s: a = dv/dt = v dv/ds
    np.testing.assert_allclose(tr.a[1:-1], tr.v[1:-1] * 5.0 / tr.s[-1], rtol=1e-3)
    with pytest.raises(ValueError, match="v must be > 0"):
        NominalTrajectory.from_path(x, y, 0.0)
