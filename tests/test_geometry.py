"""Box signed distance against shapely (separated), known values, and penetration invariants."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.reachability import terminal_value
from weaving_cosim.vehicles import X1


def rectangle(x, y, psi, length, width):
    c, s = math.cos(psi), math.sin(psi)
    corners = [(sx * length / 2, sy * width / 2) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    return Polygon([(x + c * px - s * py, y + s * px + c * py) for px, py in corners])


sizes = st.tuples(st.floats(0.5, 6.0), st.floats(0.5, 3.0), st.floats(0.5, 6.0), st.floats(0.5, 3.0))


@settings(max_examples=300, deadline=None)
@given(pose=st.tuples(st.floats(-12, 12), st.floats(-8, 8), st.floats(-math.pi, math.pi)), size=sizes)
def test_matches_shapely_distance_when_separated_and_sign_matches_overlap(pose, size):
    la, wa, lb, wb = size
    a, b = rectangle(0, 0, 0, la, wa), rectangle(*pose, lb, wb)
    d = float(box_signed_distance(np.array(pose), la, wa, lb, wb))
    if a.intersects(b):
        # Penetration depth = min over directions of the shortest shift separating the two projections;
        # brute force over 3600 directions (on shapely's vertices) bounds it from above, within 1e-2 m.
        theta = np.linspace(0, np.pi, 3600, endpoint=False)
        n = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        pa, pb = np.array(a.exterior.coords) @ n.T, np.array(b.exterior.coords) @ n.T
        overlap = np.minimum(pa.max(0) - pb.min(0), pb.max(0) - pa.min(0))
        assert overlap.min() - 1e-2 <= -d <= overlap.min() + 1e-9
    else:
        assert d == pytest.approx(a.distance(b), abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(pose=st.tuples(st.floats(-8, 8), st.floats(-5, 5), st.floats(-math.pi, math.pi)), size=sizes)
def test_symmetric_when_swapping_the_boxes(pose, size):
    la, wa, lb, wb = size
    x, y, psi = pose
    c, s = math.cos(psi), math.sin(psi)
    inverse = (-(c * x + s * y), s * x - c * y, -psi)
    assert float(box_signed_distance(np.array(pose), la, wa, lb, wb)) == pytest.approx(
        float(box_signed_distance(np.array(inverse), lb, wb, la, wa)), abs=1e-9)


def test_known_values_for_two_x1_boxes():
    x = np.zeros((3, 7))
    x[:, 3] = x[:, 5] = 8.0
    x[1, 0] = 15.0
    x[2, 1] = 3.7
    np.testing.assert_allclose(terminal_value(x), [-1.87, 11.203, 3.7 - 1.87], atol=1e-12)
    assert terminal_value(x).shape == (3,)


def test_penetration_depth_of_axis_aligned_overlap():
    # Shift 0.5 m sideways: overlap in y is 1.87 - 0.5, in x the full length: depth 1.37.
    assert float(box_signed_distance(np.array([0.0, 0.5, 0.0]), 3.797, 1.87, 3.797, 1.87)) == pytest.approx(-1.37)
    # Rotating by pi leaves a centred box unchanged.
    assert float(box_signed_distance(np.array([0.0, 0.0, math.pi]), 4, 2, 4, 2)) == pytest.approx(-2.0)
    # Continuous through contact.
    eps = 1e-7
    d = box_signed_distance(np.array([[X1.length + eps, 0, 0], [X1.length - eps, 0, 0]]),
                            X1.length, X1.width, X1.length, X1.width)
    np.testing.assert_allclose(d, [eps, -eps], atol=1e-12)


def test_bad_sizes_and_shapes():
    with pytest.raises(ValueError, match="> 0"):
        box_signed_distance(np.zeros(3), 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        box_signed_distance(np.zeros(2), 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        box_signed_distance(np.array([np.nan, 0, 0]), 1.0, 1.0, 1.0, 1.0)
