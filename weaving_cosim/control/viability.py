"""Viability: SafeMPC keeps the robot inside the part of the value function's box where V is valid.

While some human is within V's position extent (not ``reachability.off_grid.FAR``) and the robot's speed or
the reference's over the horizon exceeds hi = (V's upper Ux face) - ``MPCSettings.viability_margin``, the
QP caps

    Ux_k <= max(hi, Ux_0 - viability_decel (tau_k - tau_0)),   k = 1..N,

so the robot is brought back below the face as fast as that braking (reachable: the brakes give about
8.5 m/s^2) allows, and the cap never makes the QP infeasible.  It is a row on the QP's existing Ux bounds
(``qp.TrackingQP.cap_speed``), not a penalised slack: extra slack columns changed OSQP's equilibration and
ADMM path on every step (the unmerged draft, branch ``safety-viability``: iteration-cap hold steps that
violated the HJI row in the worst-case-ahead closed-loop test), and with every state inside the margin the
QP here is the tracking QP unchanged.  No lower margin: the robot may brake to a stop (``vehicles.low_speed``); on a
grid whose Ux axis starts at 0 (``slew-medium-stop``) V covers it, on the paper's box (from 1 m/s)
``off_grid``'s conservative clamp reads V below the face.  The human's speed v_H is not
the robot's to keep in the box: off that axis ``off_grid`` applies.  The switching controller's avoidance
input is capped the same way, one period ahead (``next_speed_cap``): without it the bang-bang Fx drove past
the face (a chase from behind in the tests: 18.3 m/s after 3 s).
"""

from __future__ import annotations

import numpy as np

from ..reachability.off_grid import FAR


def ux_face(value_function) -> float | None:
    """The upper face [m/s] of the value function's Ux axis (its grid's ``ux`` axis, or the analytic stand-in's
    box), None if it has neither."""
    grid = getattr(value_function, "grid", None)
    if grid is not None and "ux" in grid.names:
        return float(grid.hi[grid.names.index("ux")])
    bounds = getattr(value_function, "bounds", None)
    return None if bounds is None else float(bounds[3][1])


def speed_cap(face: float | None, settings, tau: np.ndarray, ux_now: float, v_ref_max: float,
              status) -> np.ndarray | None:
    """The cap (N,) on Ux_1..Ux_N of the module docstring, or None where it does not apply (no face, every
    human ``FAR``, or the robot's speed and the reference's within the margin)."""
    if face is None or (np.asarray(status) == FAR).all():
        return None
    hi = face - settings.viability_margin
    if max(ux_now, v_ref_max) <= hi:
        return None
    return np.maximum(hi, ux_now - settings.viability_decel * (tau[1:] - tau[0]))


def next_speed_cap(face: float | None, settings, ux_now: float, status) -> float | None:
    """The cap [m/s] on the speed one period on, for an input that is not the QP's (the switching controller's
    avoidance input, which has no reference to stay within the margin): ``speed_cap`` over one period, None
    where it does not apply."""
    cap = speed_cap(face, settings, np.array([0.0, settings.period]), ux_now, np.inf, status)
    return None if cap is None else float(cap[0])
