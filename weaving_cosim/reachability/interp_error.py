"""Interpolation error of a value function between its nodes, measured against a refined solve.

A *refined pair* is two grids over the same box, the fine one with the coarse spacing divided by an integer
on some axes (the refined axes) and the same nodes on the others, solved for the same game and horizon.
At the fine nodes that are not coarse nodes, the coarse value function's interpolant is compared with the
fine solve's nodal value: ``interpolant - fine`` > 0 is an overstatement (the sign that matters: a state
read safer than it is).  The difference holds the interpolation error and the coarse grid's own
discretisation error at those points; ``compare`` also reports the difference at the shared nodes (the
discretisation part alone) and, to separate the two, the interpolation error alone: the fine solve's own
values at the coarse nodes, interpolated on the coarse grid, against the fine values between them.

Without a refined solve, ``play`` samples the game itself: from each state the robot's optimal input and
the human's worst-case input of V's gradient (the grid's own saddle point), held for ``dt``, RK4 on the
relative dynamics of the solve (no steer terms, both speeds saturated at the box's speed faces as the
game's Neumann faces have it); the smallest box distance over the horizon is what that play realises.  A
state that the interpolant reads above eps but whose play ends in contact is a state eps does not cover.

Regions (``REGIONS``), from the fine value and the coarse cell of the point on the refined axes:
``boundary``: |V| < 1 m in a cell away from the box faces; ``faces``: a cell on a face of a refined axis;
``interior``: |V| >= 1 m away from the faces.  ``eps_needed`` is the largest interpolated value at a point
whose fine value is <= 0: with eps at least that, no such point reads V > eps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vehicles.integrate import rk4
from .game import optimal_robot_input, worst_case_human_input
from .relative_dynamics import relative_dynamics, terminal_value
from .value_function import ValueFunction

REGIONS = ("boundary", "faces", "interior")
EPS_LEVELS = (0.05, 0.1, 0.2, 0.4)
"""eps values at which ``stats`` counts the points with V <= 0 read above eps."""


@dataclass(frozen=True)
class Comparison:
    """Fine nodes off the coarse grid: their states, fine values, region codes, and per interpolation mode
    ``interpolant - fine``; ``shared`` is ``coarse - fine`` at the nodes the grids share."""

    states: np.ndarray
    fine: np.ndarray
    region: np.ndarray
    """(k,) index into ``REGIONS``."""
    error: dict
    """mode -> (k,) the coarse solve's interpolant minus the fine value [m]."""
    interpolation: dict
    """mode -> (k,) the interpolant of the fine solve's values at the coarse nodes minus the fine value: the
    interpolation error of the coarse spacing alone (no discretisation error of the coarse solve)."""
    shared: tuple
    """(coarse - fine, region codes, fine values) at the nodes the grids share."""


def refinement(coarse, fine) -> np.ndarray:
    """Per axis the integer k with fine spacing = coarse spacing / k (1 on the axes not refined); ValueError
    if the grids do not form a refined pair."""
    if coarse.lo != fine.lo or coarse.hi != fine.hi or coarse.periodic != fine.periodic:
        raise ValueError(f"a refined pair needs the same box: {coarse.to_dict()} vs {fine.to_dict()}")
    k = (np.asarray(fine.shape) - 1) / (np.asarray(coarse.shape) - 1)
    if any(coarse.periodic) or not np.allclose(k, np.round(k)) or (k < 1).any():
        raise ValueError(f"fine shape {fine.shape} does not refine {coarse.shape} by integer factors per axis")
    return np.round(k).astype(int)


def compare(coarse: ValueFunction, fine: ValueFunction, modes=("multilinear", "conservative"), n: int | None = None,
            seed: int = 0) -> Comparison:
    """The comparison of the module doc at ``n`` random fine nodes off the coarse grid (all if None)."""
    k = refinement(coarse.grid, fine.grid)
    shape = fine.grid.shape
    on_coarse = np.ones(shape, dtype=bool)
    for i in range(len(shape)):
        on_coarse &= (np.arange(shape[i]) % k[i] == 0).reshape((-1,) + (1,) * (len(shape) - 1 - i))
    off = np.flatnonzero(~on_coarse)
    if n is not None and n < off.size:
        off = np.sort(np.random.default_rng(seed).choice(off, n, replace=False))
    idx = np.stack(np.unravel_index(off, shape), axis=-1)
    states = np.asarray(fine.grid.lo) + idx * fine.grid.spacing
    values = fine.values.reshape(-1)[off].astype(float)
    error = errors_at(coarse, states, values, modes)
    sub = ValueFunction(coarse.grid, fine.values[tuple(slice(None, None, j) for j in k)], coarse.params,
                        coarse.human_limits, coarse.steer_terms, metadata=coarse.metadata)
    pure = errors_at(sub, states, values, modes)
    on = np.flatnonzero(on_coarse)
    shared_fine = fine.values.reshape(-1)[on].astype(float)
    shared = (coarse.values.reshape(-1).astype(float) - shared_fine,
              region_codes(coarse.grid, k, np.stack(np.unravel_index(on, shape), axis=-1), shared_fine), shared_fine)
    return Comparison(states, values, region_codes(coarse.grid, k, idx, values), error, pure, shared)


def errors_at(vf: ValueFunction, states: np.ndarray, values: np.ndarray, modes=("multilinear", "conservative")) -> dict:
    """mode -> ``vf``'s interpolant at ``states`` minus the reference ``values`` (the box's faces clamped)."""
    return {m: vf.with_interpolation(m).with_out_of_grid("clamp").value(states) - values for m in modes}


def region_codes(coarse, k: np.ndarray, fine_idx: np.ndarray, fine_values: np.ndarray) -> np.ndarray:
    """``REGIONS`` index per fine node (indices ``fine_idx``)."""
    cell = fine_idx // k
    refined = k > 1
    last = np.asarray(coarse.shape) - 2
    at_face = ((cell == 0) | (cell >= last))[:, refined].any(axis=1)
    return np.where(at_face, 1, np.where(np.abs(fine_values) < 1.0, 0, 2))


def stats(error: np.ndarray, fine: np.ndarray, interpolated: np.ndarray | None = None) -> dict:
    """n, median / p99 / max of ``error`` [m] (interpolant - fine), fraction overstated by > 0.05 m,
    ``eps_needed`` (module doc; ``interpolated`` = fine + error) and, of the n_unsafe points with fine V <= 0,
    how many read above each of ``EPS_LEVELS``."""
    if error.size == 0:
        return {"n": 0}
    interpolated = fine + error if interpolated is None else interpolated
    unsafe = fine <= 0.0
    return {"n": int(error.size), "median": float(np.median(error)), "p99": float(np.percentile(error, 99)),
            "max": float(error.max()), "min": float(error.min()), "over_0.05": float(np.mean(error > 0.05)),
            "eps_needed": float(interpolated[unsafe].max()) if unsafe.any() else None, "n_unsafe": int(unsafe.sum()),
            "unsafe_read_above": {str(e): int((interpolated[unsafe] > e).sum()) for e in EPS_LEVELS}}


def by_region(error: dict, fine: np.ndarray, region: np.ndarray) -> dict:
    """mode -> region (and ``all``) -> ``stats``."""
    out = {}
    for mode, err in error.items():
        out[mode] = {"all": stats(err, fine)}
        for i, name in enumerate(REGIONS):
            m = region == i
            out[mode][name] = stats(err[m], fine[m])
    return out


def report(comparison: Comparison) -> dict:
    """``by_region`` of the comparison (``total``: the coarse solve; ``interpolation``: alone), and
    ``shared`` (coarse - fine at the shared nodes), by region."""
    out = {"total": by_region(comparison.error, comparison.fine, comparison.region),
           "interpolation": by_region(comparison.interpolation, comparison.fine, comparison.region)}
    diff, region, fine = comparison.shared
    out["shared"] = by_region({"coarse": diff}, fine, region)["coarse"]
    return out


def play(vf: ValueFunction, x0: np.ndarray, horizon: float, dt: float = 0.01) -> np.ndarray:
    """Smallest box distance over ``horizon`` [s] of the grid's saddle-point play from each state of ``x0``
    (k, 7) (module doc); states leaving the position extent stop counting (the cars are far apart)."""
    grid = vf.grid
    strategies = vf.with_interpolation("multilinear").with_out_of_grid("clamp")
    speed = [grid.names.index(a) for a in ("ux", "v_h")]
    x = np.array(x0, dtype=float)
    low = terminal_value(x)
    live = np.ones(len(x), dtype=bool)
    for _ in range(int(round(horizon / dt))):
        q = strategies.evaluate(x[live])
        u_r = optimal_robot_input(q.gradient, x[live], vf.params, vf.human_limits, steer_terms=vf.steer_terms)
        u_h = worst_case_human_input(q.gradient, x[live], vf.human_limits)
        nxt = rk4(lambda s: relative_dynamics(s, u_r, u_h, vf.params, steer_terms=vf.steer_terms), x[live], dt)
        for i in speed:
            nxt[:, i] = np.clip(nxt[:, i], grid.lo[i], grid.hi[i])
        x[live] = nxt
        low[live] = np.minimum(low[live], terminal_value(nxt))
        live &= ((x[:, :2] >= np.asarray(grid.lo[:2])) & (x[:, :2] <= np.asarray(grid.hi[:2]))).all(axis=1)
        if not live.any():
            break
    return low
