"""Road geometry read from a built SUMO network: the straight weaving section (``weaving_cosim.road.
WeavingRoad``), the drivable area for road-departure checks (``DrivableArea``) and lane look-ups
(``NetworkMap``).  SUMO lane index 0 is the rightmost lane (smallest y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from ..road import WeavingRoad


@dataclass(frozen=True, eq=False)
class DrivableArea:
    """Union of the lanes (internal junction lanes included), each the set of points within half its width
    of its centre polyline: segment starts/ends (n, 2) [m] and half widths (n,) [m]."""

    starts: np.ndarray
    ends: np.ndarray
    half_width: np.ndarray

    def contains(self, points) -> np.ndarray:
        """Whether each point (..., 2) lies on some lane (distance to a centre segment <= half width)."""
        p = points if isinstance(points, np.ndarray) and points.dtype == np.float64 else np.asarray(points, float)
        flat = p.reshape(-1, 2) if p.flags.c_contiguous else np.ascontiguousarray(p.reshape(-1, 2))
        out = np.empty(flat.shape[0], dtype=np.bool_)
        _contains_kernel(self.starts, self.ends, self.half_width, flat, out)
        return out.reshape(p.shape[:-1])


@njit(cache=True)
def _contains_kernel(starts, ends, half_width, points, out):
    for k in range(points.shape[0]):
        px, py = points[k, 0], points[k, 1]
        out[k] = False
        for i in range(starts.shape[0]):
            dx = ends[i, 0] - starts[i, 0]
            dy = ends[i, 1] - starts[i, 1]
            l2 = max(dx * dx + dy * dy, 1e-12)
            u = min(max(((px - starts[i, 0]) * dx + (py - starts[i, 1]) * dy) / l2, 0.0), 1.0)
            gx = px - starts[i, 0] - u * dx
            gy = py - starts[i, 1] - u * dy
            if gx * gx + gy * gy <= half_width[i] ** 2 + 1e-9:
                out[k] = True
                break


@dataclass(frozen=True, eq=False)
class NetworkMap:
    """Lanes of a network: ``lanes[edge]`` is the list of (centre polyline (k, 2), width) per lane index;
    ``net`` the sumolib network (connections, for routes)."""

    path: Path
    lanes: dict[str, list[tuple[np.ndarray, float]]]
    road: WeavingRoad
    area: DrivableArea
    net: object

    def _route_lanes(self, edge: str, lane: int) -> list:
        """The sumolib lanes followed from lane ``lane`` of ``edge`` by each lane's first connection (at most 50)."""
        lanes = [self.net.getEdge(edge).getLane(lane)]
        while lanes[-1].getOutgoing() and len(lanes) < 50:
            lanes.append(lanes[-1].getOutgoing()[0].getToLane())
        return lanes

    def default_route(self, edge: str, lane: int) -> list[str]:
        """Edges followed from ``edge`` by its lane ``lane``'s first connection at every junction."""
        return [edge] + [ln.getEdge().getID() for ln in self._route_lanes(edge, lane)[1:]]

    def route_end(self, route: list[str]) -> tuple[tuple[float, float], tuple[float, float]]:
        """End point (x, y) [m] of the last edge of ``route`` (its lane 0) and the unit direction there: a
        car whose centre is past the line through that point (along the direction) has left the route."""
        shape = self.lanes[route[-1]][0][0]
        d = shape[-1] - shape[-2]
        n = float(np.hypot(d[0], d[1]))
        return (float(shape[-1, 0]), float(shape[-1, 1])), (float(d[0]) / n, float(d[1]) / n)

    def check_route(self, route: list[str], where: str) -> None:
        """ValueError naming ``where`` unless every edge exists and consecutive edges are connected."""
        for e in route:
            if e not in self.lanes:
                raise ValueError(f"{where}: route edge {e!r} is not in network {self.path.name}")
        for a, b in zip(route, route[1:]):
            if self.net.getEdge(b) not in self.net.getEdge(a).getOutgoing():
                raise ValueError(f"{where}: route edges {a!r} -> {b!r} are not connected")

    def check_lane(self, edge: str, lane: int, where: str) -> None:
        """Raise ValueError naming ``where`` if ``edge``/``lane`` is not in the network."""
        if edge not in self.lanes:
            raise ValueError(f"{where}: edge {edge!r} is not in network {self.path.name} "
                             f"(edges: {', '.join(sorted(self.lanes))})")
        if not 0 <= lane < len(self.lanes[edge]):
            raise ValueError(f"{where}: lane {lane!r} does not exist on edge {edge!r} "
                             f"(lanes 0..{len(self.lanes[edge]) - 1})")

    def lane_length(self, edge: str, lane: int) -> float:
        shape = self.lanes[edge][lane][0]
        return float(np.hypot(*np.diff(shape, axis=0).T).sum())

    def lane_ahead(self, edge: str, lane: int, pos: float) -> np.ndarray:
        """Vertices (k, 2) [m] of the lane centre from ``pos`` [m] along lane ``lane`` of ``edge`` to the end of
        its route (each lane's first connection, as ``default_route``), junctions bridged by straight segments."""
        x, y, _ = self.lane_pose(edge, lane, pos, f"lane {edge}_{lane}")
        shape = self.lanes[edge][lane][0]
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(shape, axis=0).T))])
        parts = [np.array([[x, y]]), shape[cum > pos + 1e-9]]
        parts += [np.asarray(ln.getShape(), dtype=float)[:, :2] for ln in self._route_lanes(edge, lane)[1:]]
        pts = np.concatenate(parts)
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        return pts[keep]

    def lane_pose(self, edge: str, lane: int, pos: float, where: str) -> tuple[float, float, float]:
        """(x, y, heading) [m, m, rad] of the point ``pos`` [m] along the lane centre."""
        self.check_lane(edge, lane, where)
        length = self.lane_length(edge, lane)
        if not 0.0 <= pos <= length:
            raise ValueError(f"{where}: position {pos!r} m is off lane {edge}_{lane} (length {length:.2f} m)")
        shape = self.lanes[edge][lane][0]
        seg = np.diff(shape, axis=0)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        i = min(int(np.searchsorted(cum, pos, side="right")) - 1, len(seg) - 1)
        u = (pos - cum[i]) / max(cum[i + 1] - cum[i], 1e-12)
        x, y = shape[i] + u * seg[i]
        return float(x), float(y), math.atan2(seg[i, 1], seg[i, 0])


def load_network_map(net_path: str | Path, weave_edge: str = "weave") -> NetworkMap:
    """Read lanes (with sumolib) and derive the weaving section from the straight edge ``weave_edge``."""
    import sumolib

    net_path = Path(net_path)
    net = sumolib.net.readNet(str(net_path), withInternal=True)
    lanes: dict[str, list[tuple[np.ndarray, float]]] = {}
    starts, ends, half = [], [], []
    for edge in net.getEdges(withInternal=True):
        per_lane = []
        for lane in edge.getLanes():
            shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
            per_lane.append((shape, float(lane.getWidth())))
            starts.append(shape[:-1])
            ends.append(shape[1:])
            half.append(np.full(len(shape) - 1, 0.5 * lane.getWidth()))
        if not edge.getID().startswith(":"):
            lanes[edge.getID()] = per_lane
    if weave_edge not in lanes:
        raise ValueError(f"network {net_path.name} has no weaving edge {weave_edge!r}")
    shapes = [s for s, _ in lanes[weave_edge]]
    if any(len(s) != 2 or abs(s[1, 1] - s[0, 1]) > 1e-6 or s[1, 0] <= s[0, 0] for s in shapes):
        raise ValueError(f"weaving edge {weave_edge!r} of {net_path.name} must be straight along +x")
    widths = {w for _, w in lanes[weave_edge]}
    if len(widths) != 1:
        raise ValueError(f"weaving edge {weave_edge!r} of {net_path.name} has unequal lane widths {widths}")
    road = WeavingRoad(edge=weave_edge, lane_y=tuple(float(s[0, 1]) for s in shapes), lane_width=widths.pop(),
                       weave_start_x=float(shapes[0][0, 0]), weave_end_x=float(shapes[0][1, 0]),
                       speed_limit=float(net.getEdge(weave_edge).getSpeed()))
    area = DrivableArea(np.concatenate(starts), np.concatenate(ends), np.concatenate(half))
    return NetworkMap(path=net_path, lanes=lanes, road=road, area=area, net=net)
