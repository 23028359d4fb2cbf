"""Viability: SafeMPC keeps the robot inside the part of the value function's box where V is valid.

Upper face.  While some human is within V's position extent (not ``reachability.off_grid.FAR``) and the
robot's speed or the reference's over the horizon exceeds hi = (V's upper Ux face) -
``MPCSettings.viability_margin``, the QP caps

    Ux_k <= max(hi, Ux_0 - viability_decel (tau_k - tau_0)),   k = 1..N,

so the robot is brought back below the face as fast as that braking (reachable: the brakes give about
8.5 m/s^2) allows, and the cap never makes the QP infeasible.

Lower face.  The games' speed faces are Neumann (``VehicleGame.boundary``: the speed saturates at the box),
so in the game the robot is never slower than the lower face lo_face (1 m/s): V(x) > 0 promises an escape
among strategies that keep moving.  Braking below the face leaves the model: there V is the clamped value
less the Lipschitz correction (``off_grid``), which falls as the robot slows, while the HJI row, read at
the face, still asks for braking; the robot crawls, cornered (issue 14: against the adversarial human the
robot braked to 0.9 m/s and was hit there at 3.8 s).  So while some human with a usable V has V <= eps,
and the robot is closing in (``closing_in``) on none of those, the QP floors

    Ux_k >= min(lo, Ux_0 + viability_decel (tau_k - tau_0)),   lo = lo_face + viability_margin,

(a robot already below lo is brought back up at that rate, reachable with the drive's ~2.7 m/s^2 at low
speed).  Where the robot closes in on a critical human (a car stopped or slower ahead: the robot's own
motion shrinks the gap; a car that does not reverse cannot reach a robot at rest behind it) stopping is the
escape, and it takes precedence over a human beside or behind: no floor applies, the robot may brake to a
stop (``vehicles.low_speed``), and below the face ``off_grid``'s conservative clamp reads V.

Both are rows on the QP's existing Ux bounds (``qp.TrackingQP.cap_speed`` / ``floor_speed``), not penalised
slacks: extra slack columns changed OSQP's equilibration and ADMM path on every step (the unmerged draft,
branch ``safety-viability``: iteration-cap hold steps that violated the HJI row in the worst-case-ahead
closed-loop test), and with every state inside the margins the QP here is the tracking QP unchanged.  The
human's speed v_H is not the robot's to keep in the box: off that axis ``off_grid`` applies.
"""

from __future__ import annotations

import numpy as np

from ..reachability.off_grid import FAR


def ux_box(value_function) -> tuple[float, float] | None:
    """(lower, upper) faces [m/s] of the value function's Ux axis (its grid's ``ux`` axis, or the analytic
    stand-in's box), None if it has neither."""
    grid = getattr(value_function, "grid", None)
    if grid is not None and "ux" in grid.names:
        i = grid.names.index("ux")
        return float(grid.lo[i]), float(grid.hi[i])
    bounds = getattr(value_function, "bounds", None)
    return None if bounds is None else (float(bounds[3][0]), float(bounds[3][1]))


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


def closing_in(x_rel) -> np.ndarray:
    """Per pair (x_rel (k, >= 7)): the robot is the one closing in, the human ahead (x_rel > 0) and slower
    along the robot's heading than the robot (v_H cos psi_rel < Ux)."""
    x = np.asarray(x_rel, dtype=float).reshape(-1, np.shape(x_rel)[-1])
    return (x[:, 0] > 0.0) & (x[:, 5] * np.cos(x[:, 2]) < x[:, 3])


def speed_floor(face: float | None, settings, tau: np.ndarray, ux_now: float, x_rel, critical) -> np.ndarray | None:
    """The floor (N,) on Ux_1..Ux_N of the module docstring, or None where it does not apply (no face, no
    ``critical`` human (mask (k,): usable V <= eps), or the robot closing in on a critical one)."""
    critical = np.asarray(critical, dtype=bool)
    if face is None or not critical.any() or closing_in(x_rel)[critical].any():
        return None
    lo = face + settings.viability_margin
    return np.minimum(lo, ux_now + settings.viability_decel * (tau[1:] - tau[0]))
