"""Nominal (planned) trajectory: time-stamped samples (t, s, V, A, x, y, heading, curvature).

Linear interpolation in time; beyond the last sample the trajectory is extended by holding the last
speed and heading and driving straight at that speed (s, x, y extrapolated, A = curvature = 0),
flagged ``extended``; before the first sample the same is done backwards.  Projection of a global
pose onto the sample polyline gives the path-frame tracking errors of the MPC (Brown et al. 2017):

    ds = s_proj - s(t),   e = signed lateral offset (left of the path > 0),   dpsi = psi - heading(s_proj).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit

from ..geometry import wrap_angle, wrap_angle_scalar
from ..validation import as_finite_array

FIELDS = ("t", "s", "v", "a", "x", "y", "heading", "curvature")
(I_T, I_S, I_V, I_A, I_X, I_Y, I_HEADING, I_CURVATURE) = range(8)


@njit(cache=True)
def interpolate_kernel(data, times, out):
    """Rows of ``data`` (N, 8) (columns ``FIELDS``) interpolated at ``times`` into ``out`` (n, 8).

    Returns the number of times outside [t_0, t_N-1] (straight constant-speed extension there).
    """
    n_s = data.shape[0]
    t0 = data[0, 0]
    t1 = data[n_s - 1, 0]
    n_ext = 0
    j = 0
    for k in range(times.shape[0]):
        tq = times[k]
        if tq > t1 or tq < t0 or n_s == 1:
            row = n_s - 1 if tq >= t1 else 0
            dt = tq - data[row, 0]
            if dt != 0.0:
                n_ext += 1
            v = data[row, 2]
            h = data[row, 6]
            out[k, 0] = tq
            out[k, 1] = data[row, 1] + v * dt
            out[k, 2] = v
            out[k, 3] = 0.0 if dt != 0.0 else data[row, 3]
            out[k, 4] = data[row, 4] + v * dt * math.cos(h)
            out[k, 5] = data[row, 5] + v * dt * math.sin(h)
            out[k, 6] = h
            out[k, 7] = 0.0 if dt != 0.0 else data[row, 7]
            continue
        if tq < data[j, 0]:
            j = 0
        while j < n_s - 2 and data[j + 1, 0] <= tq:
            j += 1
        span = data[j + 1, 0] - data[j, 0]
        w = (tq - data[j, 0]) / span if span > 0.0 else 0.0
        for c in range(8):
            out[k, c] = data[j, c] + w * (data[j + 1, c] - data[j, c])
        out[k, 0] = tq
    return n_ext


@njit(cache=True)
def project_kernel(data, px, py):
    """Closest point of the sample polyline to (px, py); first/last segments extend as rays.

    Returns (segment index, fraction u along it (may be < 0 or > 1 at the ends), signed offset e).
    """
    n_s = data.shape[0]
    best_d2 = math.inf
    best_i = 0
    best_u = 0.0
    best_e = 0.0
    for i in range(n_s - 1):
        x0 = data[i, 4]
        y0 = data[i, 5]
        dx = data[i + 1, 4] - x0
        dy = data[i + 1, 5] - y0
        l2 = dx * dx + dy * dy
        if l2 <= 1e-18:
            continue
        u = ((px - x0) * dx + (py - y0) * dy) / l2
        if u < 0.0 and i > 0:
            u = 0.0
        if u > 1.0 and i < n_s - 2:
            u = 1.0
        qx = x0 + u * dx
        qy = y0 + u * dy
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best_i = i
            best_u = u
            best_e = (dx * (py - qy) - dy * (px - qx)) / math.sqrt(l2)
    return best_i, best_u, best_e


@njit(cache=True)
def projected_row_kernel(data, px, py, row):
    """Sample row (8,) at the closest point of the polyline to (px, py) into ``row``: interpolated along
    its segment, or beyond an end the straight extension of the end segment with the end sample held
    (s, x, y, t advanced, A = curvature = 0).  Returns (signed offset e, extended)."""
    i, u, e = project_kernel(data, px, py)
    w = min(max(u, 0.0), 1.0)
    for c in range(8):
        row[c] = data[i, c] + w * (data[i + 1, c] - data[i, c])
    extended = u < 0.0 or u > 1.0
    if extended:
        sx, sy = data[i + 1, I_X] - data[i, I_X], data[i + 1, I_Y] - data[i, I_Y]
        length = math.hypot(sx, sy)
        along = (u if u < 0.0 else u - 1.0) * length
        end = 0 if u < 0.0 else data.shape[0] - 1
        for c in range(8):
            row[c] = data[end, c]
        row[I_S] += along
        row[I_X] += along * sx / length
        row[I_Y] += along * sy / length
        row[I_T] += along / row[I_V] if row[I_V] > 0 else 0.0
        row[I_A] = 0.0
        row[I_CURVATURE] = 0.0
    return e, extended


@njit(cache=True)
def tracking_errors_kernel(data, px, py, psi, t):
    """(ds, e, dpsi) = (s_proj - s(t), e, wrap(psi - heading(s_proj))) of the pose (px, py, psi) at t."""
    row = np.empty(8)
    e, _ = projected_row_kernel(data, px, py, row)
    ref = np.empty((1, 8))
    interpolate_kernel(data, np.array([t]), ref)
    return row[I_S] - ref[0, I_S], e, wrap_angle_scalar(psi - row[I_HEADING])


@njit(cache=True)
def retimed_errors_kernel(data, px, py, psi):
    """(t_proj, e, dpsi) of the pose (px, py, psi) against the path's sample at the closest point, whose
    time t_proj becomes the reference time (a re-timed reference: ds = 0 by construction)."""
    row = np.empty(8)
    e, _ = projected_row_kernel(data, px, py, row)
    return row[I_T], e, wrap_angle_scalar(psi - row[I_HEADING])


@dataclass(frozen=True)
class TrajectorySample:
    """Nominal state at time ``t`` [s] (floats, or arrays for an array of times).

    ``extended`` is True where ``t`` lies outside the sampled time span (held last sample).
    """

    t: float
    s: float
    """Arc length [m]."""
    v: float
    """Speed [m/s]."""
    a: float
    """Longitudinal acceleration [m/s^2]."""
    x: float
    y: float
    heading: float
    """[rad], CCW from east (continuous, not wrapped)."""
    curvature: float
    """[1/m], > 0 turning left."""
    extended: bool

    @classmethod
    def from_row(cls, row: np.ndarray, extended) -> "TrajectorySample":
        return cls(*(float(v) for v in row), extended=bool(extended))


class Projection(NamedTuple):
    """Closest point of the path to a global position."""

    s: float
    """Arc length of the closest point [m] (extrapolated beyond the ends)."""
    e: float
    """Signed lateral offset [m], > 0 when the position is left of the path."""
    sample: TrajectorySample
    """Nominal sample at the closest point (dpsi = wrap(psi - sample.heading))."""


@dataclass(frozen=True, eq=False)
class NominalTrajectory:
    """Time-stamped nominal trajectory; all arrays 1-D, equal length >= 2, SI units, t increasing."""

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray

    def __post_init__(self) -> None:
        arrays = {}
        for f in fields(self):
            arr = as_finite_array(getattr(self, f.name), f"NominalTrajectory.{f.name}")
            if arr.ndim != 1:
                raise ValueError(f"NominalTrajectory.{f.name} must be 1-D, got shape {arr.shape}")
            arrays[f.name] = arr
        n = arrays["t"].size
        for name, arr in arrays.items():
            if arr.size != n:
                raise ValueError(f"NominalTrajectory.{name} has {arr.size} samples, t has {n}")
        if n < 2:
            raise ValueError(f"NominalTrajectory needs at least 2 samples, got {n}")
        if not (np.diff(arrays["t"]) > 0).all():
            i = int(np.flatnonzero(np.diff(arrays["t"]) <= 0)[0])
            raise ValueError(f"NominalTrajectory.t must be strictly increasing; t[{i}]={arrays['t'][i]!r} "
                             f">= t[{i + 1}]={arrays['t'][i + 1]!r}")
        if (arrays["v"] < 0).any():
            raise ValueError("NominalTrajectory.v must be >= 0 m/s")
        if (np.diff(arrays["s"]) < -1e-9).any():
            raise ValueError("NominalTrajectory.s must be non-decreasing (forward driving)")
        arrays["heading"] = np.unwrap(arrays["heading"])
        data = np.ascontiguousarray(np.stack([arrays[name] for name in FIELDS], axis=1))
        data.setflags(write=False)
        for name in FIELDS:
            view = data[:, FIELDS.index(name)]
            object.__setattr__(self, name, view)
        object.__setattr__(self, "_data", data)

    # ------------------------------------------------------------------ access
    @property
    def data(self) -> np.ndarray:
        """Read-only (N, 8) array with columns ``FIELDS`` (for compiled consumers)."""
        return self._data

    @property
    def t_start(self) -> float:
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def __len__(self) -> int:
        return self.t.size

    def sample(self, t):
        """Nominal sample at time ``t`` [s] (scalar -> floats; array -> arrays of that shape)."""
        tq = as_finite_array(t, "t")
        flat = np.ascontiguousarray(tq.reshape(-1))
        out = np.empty((flat.size, 8))
        interpolate_kernel(self._data, flat, out)
        ext = (flat > self.t[-1]) | (flat < self.t[0])
        if tq.ndim == 0:
            return TrajectorySample.from_row(out[0], ext[0])
        cols = [out[:, c].reshape(tq.shape) for c in range(8)]
        return TrajectorySample(*cols, extended=ext.reshape(tq.shape))

    def sample_into(self, times: np.ndarray, out: np.ndarray) -> bool:
        """Fast path for controllers: interpolate float64 ``times`` (n,) into ``out`` (n, 8), columns
        ``FIELDS``; returns True if any time needed the extension."""
        return interpolate_kernel(self._data, times, out) > 0

    def project(self, x: float, y: float) -> Projection:
        """Closest point of the sample polyline to the global position (x, y) [m]."""
        row = np.empty(8)
        e, ext = projected_row_kernel(self._data, float(as_finite_array(x, "x")), float(as_finite_array(y, "y")),
                                      row)
        return Projection(float(row[I_S]), float(e), TrajectorySample.from_row(row, ext))

    def tracking_errors(self, x: float, y: float, psi: float, t: float) -> tuple[float, float, float]:
        """(ds [m], e [m], dpsi [rad]) of the global pose (x, y, psi) against the nominal sample at t."""
        ds, e, dpsi = tracking_errors_kernel(self._data, float(as_finite_array(x, "x")),
                                             float(as_finite_array(y, "y")), float(as_finite_array(psi, "psi")),
                                             float(as_finite_array(t, "t")))
        return float(ds), float(e), float(dpsi)

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_path(cls, x, y, v, t0: float = 0.0) -> "NominalTrajectory":
        """From a polyline (x, y) [m] and speed profile ``v`` [m/s] (scalar or one per vertex, > 0).

        s = cumulative chord length; t from ds / mean speed per segment (constant acceleration);
        heading and curvature from centred differences of (x(s), y(s)).
        """
        x = as_finite_array(x, "x").reshape(-1)
        y = as_finite_array(y, "y").reshape(-1)
        if x.size != y.size or x.size < 3:
            raise ValueError(f"from_path: x and y must have equal length >= 3, got {x.size} and {y.size}")
        v = np.broadcast_to(as_finite_array(v, "v"), x.shape).astype(float)
        if (v <= 0).any():
            raise ValueError("from_path: v must be > 0 m/s at every vertex")
        ds = np.hypot(np.diff(x), np.diff(y))
        if (ds <= 0).any():
            raise ValueError("from_path: consecutive polyline vertices must be distinct")
        s = np.concatenate([[0.0], np.cumsum(ds)])
        t = float(t0) + np.concatenate([[0.0], np.cumsum(2.0 * ds / (v[:-1] + v[1:]))])
        xs, ys = np.gradient(x, s), np.gradient(y, s)
        xss, yss = np.gradient(xs, s), np.gradient(ys, s)
        heading = np.unwrap(np.arctan2(ys, xs))
        curvature = (xs * yss - ys * xss) / np.hypot(xs, ys) ** 3
        a = np.gradient(v, t)
        return cls(t=t, s=s, v=v, a=a, x=x, y=y, heading=heading, curvature=curvature)

    @classmethod
    def lane_change(cls, speed: float, width: float = 3.7, length: float | None = None,
                    start: float = 20.0, total: float | None = None, dt: float = 0.05,
                    x0: float = 0.0, y0: float = 0.0, heading0: float = 0.0,
                    t0: float = 0.0) -> "NominalTrajectory":
        """Constant-speed lane change: y(xi) = width (10 tau^3 - 15 tau^4 + 6 tau^5), tau = (xi - start) / length.

        xi is the distance along the initial heading from (x0, y0); ``width`` > 0 moves left.  Defaults:
        length = max(40, 3 speed) m and total = start + length + 40 m of road.  Samples every ``dt`` s;
        heading = heading0 + atan(y'), curvature = y'' / (1 + y'^2)^1.5 (exact for the quintic).
        """
        for name, val in (("speed", speed), ("dt", dt)):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"lane_change: {name} must be > 0, got {val!r}")
        length = max(40.0, 3.0 * speed) if length is None else float(length)
        total = start + length + 40.0 if total is None else float(total)
        if not (length > 0 and start >= 0 and total > start + length):
            raise ValueError(f"lane_change: need length > 0, start >= 0, total > start + length; got "
                             f"length={length!r}, start={start!r}, total={total!r}")
        xi = np.linspace(0.0, total, int(math.ceil(total / (0.05 * speed * dt) + 1)))
        tau = np.clip((xi - start) / length, 0.0, 1.0)
        d1 = width * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / length
        arc = np.concatenate([[0.0], np.cumsum(0.5 * (np.hypot(1, d1[1:]) + np.hypot(1, d1[:-1])) * np.diff(xi))])
        n = int(math.floor(arc[-1] / (speed * dt))) + 1
        s = np.arange(n) * speed * dt
        xi_s = np.interp(s, arc, xi)
        return cls._from_local(xi_s, s, speed, width, start, length, x0, y0, heading0, t0)

    @classmethod
    def _from_local(cls, xi, s, speed, width, start, length, x0, y0, heading0, t0):
        tau = np.clip((xi - start) / length, 0.0, 1.0)
        lat = width * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        d1 = width * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / length
        d2 = width * (60 * tau - 180 * tau**2 + 120 * tau**3) / length**2
        c, sn = math.cos(heading0), math.sin(heading0)
        return cls(t=t0 + s / speed, s=s, v=np.full_like(s, speed), a=np.zeros_like(s),
                   x=x0 + c * xi - sn * lat, y=y0 + sn * xi + c * lat, heading=heading0 + np.arctan(d1),
                   curvature=d2 / (1.0 + d1**2) ** 1.5)

    @classmethod
    def rounded_polyline(cls, vertices, radii, speed: float, dt: float = 0.05,
                         t0: float = 0.0) -> "NominalTrajectory":
        """Constant-speed path along the polyline ``vertices`` (k + 1, 2) [m] from its first vertex to its last,
        each interior vertex i replaced by the circular arc of radius ``radii[i - 1]`` [m] tangent to both of
        its segments (tangent length R tan(|theta| / 2), theta the turn there; curvature sign(theta) / R on the
        arc, 0 on the lines).  Samples every ``dt`` s, and the last vertex."""
        p = as_finite_array(vertices, "vertices")
        r = as_finite_array(radii, "radii").reshape(-1)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2 or r.size != p.shape[0] - 2:
            raise ValueError(f"rounded_polyline: need vertices (k + 1, 2), k >= 1, and k - 1 radii; got "
                             f"{p.shape} and {r.size}")
        seg = np.diff(p, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if not (seg_len > 0).all() or not (r > 0).all():
            raise ValueError("rounded_polyline: consecutive vertices must be distinct and radii > 0")
        head = np.arctan2(seg[:, 1], seg[:, 0])
        turn = wrap_angle(np.diff(head))
        tangent = r * np.tan(0.5 * np.abs(turn))
        room = seg_len - np.concatenate([[0.0], tangent]) - np.concatenate([tangent, [0.0]])
        if (room < -1e-9).any():
            i = int(np.argmin(room))
            raise ValueError(f"rounded_polyline: the arcs' tangents overlap on segment {i} ({seg_len[i]:.3f} m)")
        # pieces (length, x, y, heading, curvature at their start): line, arc, line, ..., line
        pieces, pos = [], p[0].astype(float)
        for i in range(seg_len.size):
            line = max(room[i], 0.0)
            pieces.append((line, pos[0], pos[1], head[i], 0.0))
            pos = pos + line * seg[i] / seg_len[i]
            if i < turn.size:
                k = math.copysign(1.0 / r[i], turn[i]) if turn[i] != 0 else 0.0
                pieces.append((r[i] * abs(turn[i]), pos[0], pos[1], head[i], k))
                pos = p[i + 1] + tangent[i] * seg[i + 1] / seg_len[i + 1]
        lengths = np.array([q[0] for q in pieces])
        ends = np.cumsum(lengths)
        total = float(ends[-1])
        s = np.append(np.arange(0.0, total, speed * dt), total)
        s = s[np.concatenate([np.diff(s) > 1e-9, [True]])]
        idx = np.minimum(np.searchsorted(ends, s, side="right"), len(pieces) - 1)
        x, y, heading, curv = (np.empty_like(s) for _ in range(4))
        for j, (length, px, py, h0, k) in enumerate(pieces):
            m = idx == j
            u = s[m] - (ends[j] - length)
            heading[m], curv[m] = h0 + k * u, k
            if k == 0.0:
                x[m], y[m] = px + u * math.cos(h0), py + u * math.sin(h0)
            else:
                x[m] = px + (np.sin(h0 + k * u) - math.sin(h0)) / k
                y[m] = py - (np.cos(h0 + k * u) - math.cos(h0)) / k
        return cls(t=t0 + s / speed, s=s, v=np.full_like(s, speed), a=np.zeros_like(s), x=x, y=y,
                   heading=heading, curvature=curv)

    def then(self, other: "NominalTrajectory", tol: float = 1e-6) -> "NominalTrajectory":
        """This trajectory followed by ``other``, which must start at this one's end pose (within ``tol``
        [m, rad]); ``other``'s t and s are shifted to continue this one's."""
        end = self._data[-1]
        gap = (abs(other.x[0] - end[I_X]), abs(other.y[0] - end[I_Y]),
               abs(wrap_angle_scalar(float(other.heading[0] - end[I_HEADING]))))
        if max(gap) > tol:
            raise ValueError(f"NominalTrajectory.then: the second trajectory starts {gap} (x, y, heading) "
                             f"from the first one's end")
        rest = other.data[1:]
        cols = {name: np.concatenate([self._data[:, c], rest[:, c] + (
            end[c] - other.data[0, c] if name in ("t", "s") else 0.0)]) for c, name in enumerate(FIELDS)}
        cols["heading"][len(self):] += end[I_HEADING] - other.heading[0]
        return type(self)(**cols)

    @classmethod
    def arc(cls, speed: float, curvature: float, duration: float, dt: float = 0.05, x0: float = 0.0,
            y0: float = 0.0, heading0: float = 0.0, t0: float = 0.0) -> "NominalTrajectory":
        """Constant-speed, constant-curvature path (a circular arc, or a line for curvature 0)."""
        for name, val in (("speed", speed), ("duration", duration), ("dt", dt)):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"arc: {name} must be > 0, got {val!r}")
        if not math.isfinite(curvature):
            raise ValueError(f"arc: curvature must be finite, got {curvature!r}")
        t = np.arange(int(math.floor(duration / dt + 1e-9)) + 1) * dt
        s = speed * t
        heading = heading0 + curvature * s
        if abs(curvature) > 1e-12:
            x = x0 + (np.sin(heading) - math.sin(heading0)) / curvature
            y = y0 - (np.cos(heading) - math.cos(heading0)) / curvature
        else:
            x, y = x0 + s * math.cos(heading0), y0 + s * math.sin(heading0)
        return cls(t=t0 + t, s=s, v=np.full_like(s, speed), a=np.zeros_like(s), x=x, y=y, heading=heading,
                   curvature=np.full_like(s, curvature))
