"""The robot's actuator limits at any speed (``vehicles.actuators``)."""

import math

import pytest

from weaving_cosim.vehicles.actuators import clip_plant_input, drive_force_limit
from weaving_cosim.vehicles.low_speed import POWER_SPEED_FLOOR
from weaving_cosim.vehicles.params import X1


@pytest.mark.parametrize("ux", [0.0, 0.5 * POWER_SPEED_FLOOR, POWER_SPEED_FLOOR])
def test_a_standstill_reads_the_power_limit_at_the_floor(ux):
    """At or below the floor Fx <= min(fx_max, P_max / floor): finite, no division by zero."""
    limit = drive_force_limit(X1, ux)
    assert math.isfinite(limit) and limit == min(X1.fx_max, X1.p_max / POWER_SPEED_FLOOR)


@pytest.mark.parametrize("ux", [2.0, 8.0, 25.0, 40.0])
def test_above_the_floor_the_limit_is_the_power_limit(ux):
    assert drive_force_limit(X1, ux) == min(X1.fx_max, X1.p_max / ux)


def test_the_clip_is_the_steering_box_and_the_force_range():
    delta, fx = clip_plant_input(X1, 2.0, 1e9, 25.0)
    assert delta == X1.delta_max and fx == X1.p_max / 25.0
    delta, fx = clip_plant_input(X1, -2.0, -1e9, 0.0)
    assert delta == -X1.delta_max and fx == X1.fx_min
    assert clip_plant_input(X1, 0.01, 100.0, 0.0) == (0.01, 100.0)
