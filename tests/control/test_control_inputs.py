"""``control.inputs.model_states``: where the dynamic bicycle is read for a robot below V's lower Ux face (the HJI
rows, the avoidance input)."""

import math

import numpy as np

from weaving_cosim.control.inputs import MODEL_UX_FLOOR, model_states
from weaving_cosim.vehicles.bicycle import body_accel
from weaving_cosim.vehicles.params import X1


def kinematic_state(ux, delta):
    """x_rel (7,) of a robot rolling at ``ux`` on the kinematic bicycle's steady circle for steering ``delta``:
    r = Ux tan(delta) / L, Uy = b r (zero slip on both axles), a human 2 m ahead-left."""
    r = ux * math.tan(delta) / X1.wheelbase
    return np.array([2.3, 2.6, -0.5, ux, X1.b * r, 1.3, r])


def slips(x):
    """((Uy + a r) / Ux, (Uy - b r) / Ux, r / Ux): the tangents of the front (before steering) and rear slip
    angles and the path curvature of a state."""
    ux, uy, r = x[3], x[4], x[6]
    return np.array([(uy + X1.a * r) / ux, (uy - X1.b * r) / ux, r / ux])


def test_model_state_below_the_face_is_the_same_motion_at_the_face_speed():
    x = kinematic_state(0.92, -X1.delta_max)
    m = model_states(x)
    assert m[3] == MODEL_UX_FLOOR
    np.testing.assert_allclose(slips(m), slips(x), rtol=1e-12)  # slip angles and curvature kept
    np.testing.assert_array_equal(np.delete(m, [3, 4, 6]), np.delete(x, [3, 4, 6]))
    above = kinematic_state(3.0, 0.1)
    np.testing.assert_array_equal(model_states(above), above)  # in the box: unchanged
    still = kinematic_state(0.0, 0.2)
    np.testing.assert_array_equal(model_states(still)[[4, 6]], [0.0, 0.0])  # at rest: no motion to scale


def test_model_state_reads_no_spurious_yaw_from_the_dynamic_model():
    """The kinematic circle at 0.92 m/s, full lock, read by the dynamic bicycle at the face speed: with Uy, r
    scaled the slips are zero, so the tires give only the small centripetal mismatch (dr = a Fxf sin(delta)
    / Izz with Fx = 0: 0); raising Ux alone gave |dr| = 1.6 rad/s^2 (issue 14: counted by the HJI row as a
    gain in V the plant never had)."""
    x = kinematic_state(0.92, -X1.delta_max)
    p = X1.packed()
    m = model_states(x)
    _, duy, dr = body_accel(m[3], m[4], m[6], -X1.delta_max, 0.0, p, True)
    assert abs(dr) < 1e-9 and abs(duy + m[6] * m[3]) < 1e-9
    raised = x.copy()
    raised[3] = MODEL_UX_FLOOR
    _, _, dr_raised = body_accel(raised[3], raised[4], raised[6], -X1.delta_max, 0.0, p, True)
    assert abs(dr_raised) > 1.0

