"""Walking routes on a walk graph: the shortest walkable route and its turn-by-turn instructions.

A route runs from a point on an edge to a point on an edge (each end is the projection of the requested
position onto the nearest edge of the :class:`~navpdr.network.walknetwork.WalkNetwork`). It is found with
Dijkstra over the undirected edges by length (every parallel edge considered), starting from both ends of
the start edge at their distances from the start point.

An instruction is given at every *decision node* the route passes (a node of degree >= 3, as in the
matcher's turn decisions), ``straight`` included. Its turn class is :func:`navpdr.navigation.turns.classify_turn`
of the signed angle between the incoming and outgoing edges' bearings ``INTERSECTION_LOOKAHEAD_M`` (10 m)
out from the node — the same angle the matcher reports in its decisions. ``distance_m`` is measured along
the route from its start; ``text`` reads from the previous instruction (or the start), e.g.
``in 40 m turn left onto 五条通``.

Units: metres along the route, degrees (bearings clockwise from north; angles positive to the right),
positions WGS-84 degrees.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
import shapely.ops

from navpdr.errors import MapError
from navpdr.navigation.turns import classify_turn
from navpdr.network.walknetwork import INTERSECTION_LOOKAHEAD_M, WalkNetwork

FloatArray = npt.NDArray[np.float64]

#: A requested end farther than this (metres) from every edge of the map is refused.
MAX_SNAP_M = 200.0

#: An end this close to a node (metres along its edge) is at the node.
AT_NODE_M = 1e-3

#: How each turn class is said in an instruction's text.
TURN_PHRASES: dict[str, str] = {
    "straight": "continue straight",
    "slight_left": "bear left",
    "left": "turn left",
    "sharp_left": "turn sharp left",
    "slight_right": "bear right",
    "right": "turn right",
    "sharp_right": "turn sharp right",
    "u_turn": "make a U-turn",
}


def say_distance(distance_m: float) -> str:
    """A distance as said in an instruction: "in 40 m" (nearest 5 m below 100 m, nearest 10 m above),
    "now" below 3 m."""
    if distance_m < 3.0:
        return "now"
    step = 5.0 if distance_m < 100.0 else 10.0
    return f"in {max(int(step * round(distance_m / step)), 5)} m"


def instruction_text(distance_m: float, turn: str, onto_street: str) -> str:
    """``in 40 m turn left onto 五条通``."""
    return f"{say_distance(distance_m)} {TURN_PHRASES[turn]} onto {onto_street}"


@dataclass(frozen=True)
class RoutePoint:
    """A point on the graph: ``edge`` index, ``offset_m`` metres along it from its u end, and where it was
    asked (``lat``/``lon`` degrees) with its distance ``snap_m`` metres to that edge."""

    edge: int
    offset_m: float
    lat: float
    lon: float
    snap_m: float


@dataclass(frozen=True)
class Instruction:
    """What to do at a decision node: ``distance_m`` from the route start, the ``turn`` class and signed
    ``angle_deg`` (positive right), the street left (``from_street``) and taken (``onto_street``), ``text``,
    the node (``node`` OSM id, ``node_index`` into the network) and its position ``lat``/``lon`` degrees."""

    distance_m: float
    turn: str
    angle_deg: float
    from_street: str
    onto_street: str
    text: str
    node: int
    node_index: int
    lat: float
    lon: float

    def to_json(self) -> dict[str, Any]:
        """``{distance_m, turn, angle_deg, from_street, onto_street, text, node, lat, lon}`` (rounded)."""
        return {
            "distance_m": round(self.distance_m, 1),
            "turn": self.turn,
            "angle_deg": round(self.angle_deg, 1),
            "from_street": self.from_street,
            "onto_street": self.onto_street,
            "text": self.text,
            "node": self.node,
            "lat": round(self.lat, 7),
            "lon": round(self.lon, 7),
        }


@dataclass(frozen=True)
class Route:
    """A walking route.

    ``edges`` the edge indices walked in order, ``forward`` whether each is walked u -> v and
    ``entry_offset_m`` where the route enters each (metres from its u end); ``nodes`` the node indices passed
    between them (len(edges) − 1); ``edge_start_m`` the distance from the start (metres along the route) at
    which each edge is entered (so ``edge_start_m[k + 1]`` is the distance of ``nodes[k]``); ``start``/``end``
    the two ends; ``distance_m`` the length; ``xy`` the route line in the network frame (metres, (P, 2)) and
    ``path_latlon`` the same in degrees; ``instructions`` at the decision nodes, in order.
    """

    edges: tuple[int, ...]
    forward: tuple[bool, ...]
    entry_offset_m: tuple[float, ...]
    nodes: tuple[int, ...]
    edge_start_m: tuple[float, ...]
    start: RoutePoint
    end: RoutePoint
    distance_m: float
    instructions: tuple[Instruction, ...]
    xy: FloatArray = field(repr=False)
    path_latlon: tuple[tuple[float, float], ...] = field(repr=False)

    def to_json(self) -> dict[str, Any]:
        """``{distance_m, path: [[lat, lon], …], instructions: [...]}``, as ``GET /v1/route`` answers."""
        return {
            "distance_m": round(self.distance_m, 1),
            "path": [[round(a, 7), round(b, 7)] for a, b in self.path_latlon],
            "instructions": [i.to_json() for i in self.instructions],
        }

    def progress_m(self, edge: int, offset_m: float, after_m: float = 0.0) -> float | None:
        """Distance from the route start (metres along the route) of the point ``offset_m`` metres along
        ``edge`` from its u end, on the first occurrence of that edge on the route that ends at or after
        ``after_m`` metres, clamped to the part walked; None when the edge is not on the route there."""
        for k, e in enumerate(self.edges):
            if e != edge:
                continue
            lo = self.edge_start_m[k]
            hi = self.edge_start_m[k + 1] if k + 1 < len(self.edges) else self.distance_m
            if hi < after_m - 1e-6:
                continue
            entry = self.entry_offset_m[k]
            along = (offset_m - entry) if self.forward[k] else (entry - offset_m)
            return min(max(lo + along, lo), hi)
        return None


def snap(network: WalkNetwork, lat: float, lon: float, max_m: float = MAX_SNAP_M) -> RoutePoint:
    """The point of the nearest edge to (``lat``, ``lon``) degrees; MapError beyond ``max_m`` metres of every
    edge or for a position that is not one."""
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise MapError(f"not a position: {lat!r}, {lon!r} (want latitude, longitude in degrees)")
    xy = network.from_latlon([lat], [lon])
    edge, dist = network.nearest_edges(xy)
    if len(edge) == 0 or not float(dist[0]) <= max_m:
        s, w, n, e = network.bbox_latlon
        raise MapError(
            f"{lat:.6f}, {lon:.6f} is more than {max_m:g} m from every way of the map "
            f"(it covers {s:.4f}..{n:.4f} N, {w:.4f}..{e:.4f} E)"
        )
    off, _ = network.locate(xy, edge)
    return RoutePoint(int(edge[0]), float(off[0]), float(lat), float(lon), float(dist[0]))


def _dijkstra(
    network: WalkNetwork, sources: dict[int, float], targets: set[int]
) -> tuple[dict[int, float], dict[int, tuple[int, int]]]:
    """Shortest distances (metres) from several sources (node index -> initial metres) until every target
    is settled: (distance per settled node, predecessor (node, edge) of every node reached through an edge)."""
    dist: dict[int, float] = {}
    pred: dict[int, tuple[int, int]] = {}
    best = dict(sources)
    heap = [(d, n) for n, d in sources.items()]
    heapq.heapify(heap)
    left = set(targets)
    lengths = network.edge_length_m
    while heap and left:
        d, n = heapq.heappop(heap)
        if n in dist:
            continue
        dist[n] = d
        left.discard(n)
        for e in network.incident_edges(n).tolist():
            m = network.other_end(e, n)
            nd = d + float(lengths[e])
            if m not in dist and nd < best.get(m, math.inf):
                best[m] = nd
                pred[m] = (n, e)
                heapq.heappush(heap, (nd, m))
    return dist, pred


def plan_route(network: WalkNetwork, start: RoutePoint, end: RoutePoint) -> Route:
    """The shortest walkable route from ``start`` to ``end`` (points from :func:`snap`); MapError when the
    two are not connected."""
    u_s, v_s = int(network.edge_u[start.edge]), int(network.edge_v[start.edge])
    u_t, v_t = int(network.edge_u[end.edge]), int(network.edge_v[end.edge])
    len_s, len_t = float(network.edge_length_m[start.edge]), float(network.edge_length_m[end.edge])
    best = math.inf
    plan: tuple[list[int], list[bool], list[int]] | None = None
    if start.edge == end.edge:  # along the one edge
        best = abs(end.offset_m - start.offset_m)
        plan = ([start.edge], [end.offset_m >= start.offset_m], [])
    sources = {u_s: start.offset_m}
    sources[v_s] = min(sources.get(v_s, math.inf), len_s - start.offset_m)
    dist, pred = _dijkstra(network, sources, {u_t, v_t})
    for node, tail in ((u_t, end.offset_m), (v_t, len_t - end.offset_m)):
        if node not in dist or not dist[node] + tail < best - 1e-9:
            continue
        best = dist[node] + tail
        nodes, edges = [node], []
        while nodes[-1] in pred:
            prev, e = pred[nodes[-1]]
            edges.append(e)
            nodes.append(prev)
        nodes.reverse()
        edges.reverse()
        fwd = [nodes[0] == v_s if u_s != v_s else start.offset_m > len_s / 2]
        for e, a in zip(edges, nodes, strict=False):
            fwd.append(a == int(network.edge_u[e]))
        fwd.append(nodes[-1] == u_t)
        plan = ([start.edge, *edges, end.edge], fwd, nodes)
    if plan is None:
        raise MapError(
            f"no walkable route from {start.lat:.6f}, {start.lon:.6f} to {end.lat:.6f}, {end.lon:.6f} on this map"
        )
    edges, fwd, nodes = plan
    # an end at a node: drop the end edge, on which nothing is walked, so the node is no decision
    if len(edges) > 1 and abs(start.offset_m - (float(network.edge_length_m[edges[0]]) if fwd[0] else 0.0)) < AT_NODE_M:
        edges, fwd, nodes = edges[1:], fwd[1:], nodes[1:]
        start = RoutePoint(edges[0], 0.0 if fwd[0] else float(network.edge_length_m[edges[0]]), start.lat,
                           start.lon, start.snap_m)  # fmt: skip
    if len(edges) > 1 and abs(end.offset_m - (0.0 if fwd[-1] else float(network.edge_length_m[edges[-1]]))) < AT_NODE_M:
        edges, fwd, nodes = edges[:-1], fwd[:-1], nodes[:-1]
        end = RoutePoint(edges[-1], float(network.edge_length_m[edges[-1]]) if fwd[-1] else 0.0, end.lat,
                         end.lon, end.snap_m)  # fmt: skip
    return _assemble(network, start, end, edges, fwd, nodes)


def _assemble(
    network: WalkNetwork, start: RoutePoint, end: RoutePoint, edges: list[int], fwd: list[bool], nodes: list[int]
) -> Route:
    """Distances, geometry and instructions of a route given its edges, their directions and the nodes between."""
    lengths = network.edge_length_m
    parts: list[FloatArray] = []
    entry: list[float] = []
    edge_start = [0.0]
    last_k = len(edges) - 1
    for k, (e, f) in enumerate(zip(edges, fwd, strict=True)):
        length = float(lengths[e])
        a = start.offset_m if k == 0 else (0.0 if f else length)
        b = end.offset_m if k == last_k else (length if f else 0.0)
        entry.append(a)
        edge_start.append(edge_start[-1] + abs(b - a))
        lo, hi = min(a, b), max(a, b)
        if hi > lo:
            coords = np.asarray(shapely.get_coordinates(shapely.ops.substring(network.edge_geoms[e], lo, hi)))
        else:
            coords = network.interpolate([e], [lo])
        parts.append(coords if b >= a else coords[::-1])
    total = edge_start.pop()
    xy = np.vstack(parts).astype(float)
    xy = xy[np.r_[True, np.any(np.diff(xy, axis=0) != 0.0, axis=1)]]
    lat, lon = network.to_latlon(xy)
    instructions = _instructions(network, edges, nodes, edge_start[1:])
    return Route(
        edges=tuple(edges),
        forward=tuple(fwd),
        entry_offset_m=tuple(entry),
        nodes=tuple(nodes),
        edge_start_m=tuple(edge_start),
        start=start,
        end=end,
        distance_m=total,
        instructions=tuple(instructions),
        xy=xy,
        path_latlon=tuple(zip(lat.tolist(), lon.tolist(), strict=True)),
    )


def turn_at(network: WalkNetwork, node: int, from_edge: int, onto_edge: int) -> float:
    """Signed turn angle (degrees in [−180, 180), positive right) at node index ``node`` from ``from_edge``
    onto ``onto_edge``: the edges' bearings ``INTERSECTION_LOOKAHEAD_M`` out from the node."""
    b_in = (network.outgoing_bearing_deg(from_edge, node, INTERSECTION_LOOKAHEAD_M) + 180.0) % 360.0
    b_out = network.outgoing_bearing_deg(onto_edge, node, INTERSECTION_LOOKAHEAD_M)
    return ((b_out - b_in + 180.0) % 360.0) - 180.0


def _instructions(network: WalkNetwork, edges: list[int], nodes: list[int], node_m: list[float]) -> list[Instruction]:
    """One instruction per decision node (degree >= 3) passed."""
    degree = network.degree()
    labels = network.edge_label
    out: list[Instruction] = []
    last = 0.0
    for k, n in enumerate(nodes):
        if degree[n] < 3:
            continue
        angle = turn_at(network, n, edges[k], edges[k + 1])
        turn = classify_turn(angle)
        nlat, nlon = network.to_latlon(network.node_xy[[n]])
        out.append(
            Instruction(
                distance_m=node_m[k],
                turn=turn,
                angle_deg=angle,
                from_street=labels[edges[k]],
                onto_street=labels[edges[k + 1]],
                text=instruction_text(node_m[k] - last, turn, labels[edges[k + 1]]),
                node=int(network.node_ids[n]),
                node_index=int(n),
                lat=float(nlat[0]),
                lon=float(nlon[0]),
            )
        )
        last = node_m[k]
    return out


def route(network: WalkNetwork, from_latlon: tuple[float, float], to_latlon: tuple[float, float]) -> Route:
    """The shortest walkable route between two positions (degrees), each snapped to its nearest edge."""
    return plan_route(network, snap(network, *from_latlon), snap(network, *to_latlon))
