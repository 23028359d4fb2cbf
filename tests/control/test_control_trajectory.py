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


def test_rounded_polyline_is_lines_and_tangent_arcs():
    """A right-angle corner of radius 3 m: length 2 (10 - 3) + 3 pi / 2, the arc's mid-point R (sqrt 2 - 1)
    inside the corner, curvature 1 / R on the arc only, heading and position continuous."""
    traj = NominalTrajectory.rounded_polyline([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], [3.0], speed=5.0, dt=0.01)
    assert traj.s[-1] == pytest.approx(14.0 + 1.5 * math.pi, abs=1e-9)
    assert (traj.x[-1], traj.y[-1], traj.heading[-1]) == pytest.approx((10.0, 10.0, 0.5 * math.pi), abs=1e-9)
    on_arc = (traj.s > 7.0 + 1e-6) & (traj.s < 7.0 + 1.5 * math.pi - 1e-6)
    lines = (traj.s < 7.0 - 1e-6) | (traj.s > 7.0 + 1.5 * math.pi + 1e-6)
    assert np.allclose(traj.curvature[on_arc], 1 / 3) and (traj.curvature[lines] == 0.0).all()
    centre = np.array([7.0, 3.0])
    assert np.allclose(np.hypot(traj.x[on_arc] - centre[0], traj.y[on_arc] - centre[1]), 3.0, atol=1e-9)
    assert np.hypot(traj.x - 10.0, traj.y).min() == pytest.approx(3.0 * (math.sqrt(2) - 1), abs=2e-3)
    step = np.hypot(np.diff(traj.x), np.diff(traj.y))
    assert step.max() <= 5.0 * 0.01 + 1e-9 and np.allclose(step, np.diff(traj.s), atol=1e-6)
    assert np.abs(np.diff(traj.heading)).max() <= 0.05 / 3 + 1e-9
    assert np.allclose(traj.t, traj.s / 5.0)
    with pytest.raises(ValueError, match="tangents overlap on segment 1"):
        NominalTrajectory.rounded_polyline([[0.0, 0.0], [10.0, 0.0], [10.0, 2.0]], [3.0], speed=5.0)


def test_then_continues_time_and_arc_length_from_the_first_ones_end():
    first = NominalTrajectory.arc(speed=4.0, curvature=0.1, duration=2.0, t0=1.0)
    end = first.sample(first.t_end)
    second = NominalTrajectory.lane_change(speed=4.0, width=3.0, start=5.0, length=20.0, x0=end.x, y0=end.y,
                                           heading0=end.heading)
    both = first.then(second)
    assert len(both) == len(first) + len(second) - 1
    assert both.t[len(first):] == pytest.approx(second.t[1:] + first.t_end)
    assert both.s[len(first):] == pytest.approx(second.s[1:] + first.s[-1])
    assert both.x[len(first):] == pytest.approx(second.x[1:]) and both.heading[-1] == pytest.approx(end.heading)
    with pytest.raises(ValueError, match=r"NominalTrajectory\.then: the second trajectory starts"):
        first.then(NominalTrajectory.lane_change(speed=4.0))
