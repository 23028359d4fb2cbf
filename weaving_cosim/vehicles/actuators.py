"""The robot's actuator limits at any forward speed, a standstill included: ``VehicleParams.clip_input`` and
``fx_upper`` with the power limit Fx <= P_max / Ux read at max(Ux, ``low_speed.POWER_SPEED_FLOOR``), as the
plant's low-speed form reads it.  The plant, the MPC's applied input and the HJI rows' force range take them
from here.  (Not methods of ``VehicleParams``: ``params`` is hashed into every value function's cache key,
``reachability.build``.)"""

from __future__ import annotations

from .low_speed import POWER_SPEED_FLOOR
from .params import VehicleParams


def drive_force_limit(params: VehicleParams, ux: float) -> float:
    """Largest Fx [N] at forward speed ``ux`` >= 0 [m/s]: min(fx_max, P_max / max(Ux, floor))."""
    return params.fx_upper(max(ux, POWER_SPEED_FLOOR))


def clip_plant_input(params: VehicleParams, delta: float, fx: float, ux: float) -> tuple[float, float]:
    """(delta, Fx) within |delta| <= delta_max and fx_min <= Fx <= ``drive_force_limit(params, ux)``."""
    return params.clip_input(delta, fx, max(ux, POWER_SPEED_FLOOR))
