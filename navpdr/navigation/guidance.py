"""Route guidance while walking: from each matched position, what comes next, off route, arrived.

:class:`Guide` follows a :class:`~navpdr.navigation.route.Route` with the matcher's answers (edge, offset
along it, support) one step at a time:

* progress along the route is the matched point's distance from the route start, on the first occurrence of
  its edge at or after the progress so far (so a route passing an edge twice is followed in order);
* ``next``: the first instruction beyond the walker's predicted progress (the matched progress plus
  ``lead_m``, what the walker has walked since the matched step: the matcher answers a few steps late), with
  the distance to it and its text (``in 40 m turn left onto 五条通``); past the last one, ``arrive`` at the
  destination. When the instruction after it follows within ``then_within_m`` metres, it is announced with
  it as ``then`` (``in 40 m turn left onto 五条通, then turn right onto 烏丸通``, or ``then in 15 m …``): a
  walker would reach it before the next answer had passed the first;
* ``off_route``: given the filter's posterior (:class:`Posterior`: every particle's edge, offset and weight,
  newer than the smoothed answer), at least ``off_route_mass`` of its weight lies off the route (on an edge
  not on it, farther than ``off_route_grace_m`` from a route node) for ``off_route_steps`` steps in a row; the
  guide then re-plans to the same destination from the heaviest off-route edge (its particles' weighted mean
  offset), ``reroutes`` counts it and ``off_route`` is true on that answer. Without a posterior: the matched
  edge itself is off the route with support at least ``min_support`` for ``off_route_steps`` steps in a row,
  re-planned from the matched position;
* ``arrived``: within ``arrive_radius_m`` (10 m) of the destination (its point on the graph), along the route
  or in a straight line; it stays true;
* ``remaining_m``: metres along the route still to walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import ConfigError
from navpdr.navigation.route import Route, RoutePoint, instruction_text, plan_route, say_distance
from navpdr.network.walknetwork import WalkNetwork


@dataclass(frozen=True)
class GuideConfig:
    """Guidance thresholds. ``off_route_steps`` consecutive confident off-route steps before re-routing;
    ``min_support`` the matcher support (0..1) that counts as confident; ``arrive_radius_m`` metres;
    ``off_route_grace_m`` metres past a route node on an edge off the route that still count as on it (the
    matcher's position runs a little past a node before it follows the turn); ``off_route_mass`` the share
    (0..1) of posterior weight off the route that counts as an off-route step when a posterior is given;
    ``off_route_settle_steps`` answers on the first route (not a re-planned one) before off-route is judged
    (the matcher's first placements, while the PDR heading is not yet calibrated, may take a wrong exit);
    ``then_within_m`` metres between two instructions within which the second is announced with the first
    (0: never); ``announce_ahead_s`` seconds of walking (at the walker's recent speed) added to the predicted
    progress that chooses ``next``, for the time an answer takes to reach the walker and stay on screen."""

    # off_route_steps, off_route_grace_m, off_route_mass and off_route_settle_steps: chosen with
    # ``python -m bench.guidance_eval --seed 1 --tune`` (simulated shortest-route and detour walks; reported on
    # the --seed 0 set, docs/server.md)
    off_route_steps: int = 4
    min_support: float = 0.6
    arrive_radius_m: float = 10.0
    off_route_grace_m: float = 1.0
    off_route_mass: float = 0.9
    off_route_settle_steps: int = 20
    # then_within_m and announce_ahead_s: chosen with ``python -m bench.guidance_eval --seed 1 --tune --pdr batch``
    # and ``--pdr stream`` (the most instructions announced before their node over both, docs/server.md)
    then_within_m: float = 30.0
    announce_ahead_s: float = 1.0

    def __post_init__(self) -> None:
        if not (isinstance(self.off_route_steps, int) and self.off_route_steps >= 1):
            raise ConfigError(f"off_route_steps must be a whole number >= 1, got {self.off_route_steps!r}")
        if not (isinstance(self.off_route_settle_steps, int) and self.off_route_settle_steps >= 0):
            raise ConfigError(
                f"off_route_settle_steps must be a whole number >= 0, got {self.off_route_settle_steps!r}"
            )
        for name in ("min_support", "off_route_mass"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be within 0..1, got {getattr(self, name)!r}")
        for name in ("arrive_radius_m", "off_route_grace_m", "then_within_m", "announce_ahead_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a number of metres >= 0, got {v!r}")


@dataclass(frozen=True)
class Posterior:
    """The matcher's particles at one filter step: ``edge`` (P,) WalkNetwork edge indices, ``offset_m`` (P,)
    metres from each edge's u end, ``weight`` (P,) normalised weights (see ``MatchSession.posterior``)."""

    edge: npt.NDArray[np.int64]
    offset_m: npt.NDArray[np.float64]
    weight: npt.NDArray[np.float64]


@dataclass(frozen=True)
class Guidance:
    """One answer: ``next`` (``{distance_m, turn, onto_street, text, lat, lon}``, turn ``arrive`` past the last
    instruction; None once arrived), ``off_route``, ``arrived``, ``remaining_m``, ``progress_m`` along the
    current route and ``reroutes`` so far."""

    next: dict[str, Any] | None
    off_route: bool
    arrived: bool
    remaining_m: float
    progress_m: float
    reroutes: int

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {
            "next": self.next,
            "off_route": self.off_route,
            "arrived": self.arrived,
            "remaining_m": round(self.remaining_m, 1),
            "progress_m": round(self.progress_m, 1),
            "reroutes": self.reroutes,
        }


class Guide:
    """Follow ``route`` on ``network`` with matched positions (see the module docstring)."""

    def __init__(self, network: WalkNetwork, route: Route, config: GuideConfig | None = None) -> None:
        self.network = network
        self.route = route
        self.cfg = config or GuideConfig()
        self.progress_m = 0.0
        self.off_steps = 0
        self.answers = 0  # updates so far
        self.reroutes = 0
        self.arrived = False
        dxy = network.interpolate([route.end.edge], [route.end.offset_m])[0]
        self._dest_xy = (float(dxy[0]), float(dxy[1]))
        self._masks: tuple[Route, npt.NDArray[np.bool_], npt.NDArray[np.bool_]] | None = None

    def _on_route(self, edge: int, offset_m: float) -> float | None:
        """Progress (metres) of the point on the route, or None off it (with the grace past route nodes)."""
        p = self.route.progress_m(edge, offset_m, self.progress_m)
        if p is not None:
            return p
        net = self.network
        ends = ((int(net.edge_u[edge]), offset_m), (int(net.edge_v[edge]), net.edge_length_m[edge] - offset_m))
        for end, dist in ends:
            if end in self.route.nodes and float(dist) <= self.cfg.off_route_grace_m:
                k = self.route.nodes.index(end)
                return max(self.progress_m, self.route.edge_start_m[k + 1])
        return None

    def off_route_share(self, post: Posterior) -> tuple[float, tuple[int, float] | None]:
        """Share of ``post``'s weight off the current route and, when any, the heaviest off-route edge with
        its particles' weighted mean offset (metres from u): where a re-plan starts."""
        on_edge, on_node = self._route_masks()
        net, grace = self.network, self.cfg.off_route_grace_m
        e = post.edge
        near_u = on_node[net.edge_u[e]] & (post.offset_m <= grace)
        near_v = on_node[net.edge_v[e]] & (net.edge_length_m[e] - post.offset_m <= grace)
        off = ~(on_edge[e] | near_u | near_v)
        share = float(post.weight[off].sum())
        if share <= 0.0:
            return 0.0, None
        mass = np.bincount(e[off], weights=post.weight[off], minlength=on_edge.size)
        top = int(np.argmax(mass))
        sel = off & (e == top)
        offset = float(np.dot(post.weight[sel], post.offset_m[sel]) / max(float(post.weight[sel].sum()), 1e-300))
        return share, (top, offset)

    def _route_masks(self) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """(edges on the current route, nodes on it) as boolean masks over the network; cached per route."""
        if self._masks is None or self._masks[0] is not self.route:
            net = self.network
            on_edge = np.zeros(len(net.edge_u), dtype=bool)
            on_edge[list(self.route.edges)] = True
            on_node = np.zeros(len(net.node_ids), dtype=bool)
            on_node[list(self.route.nodes)] = True
            self._masks = (self.route, on_edge, on_node)
        return self._masks[1], self._masks[2]

    def _off_step(self, edge: int, offset_m: float, support: float, post: Posterior | None) -> RoutePoint | None:
        """Count this step towards off-route; the point to re-plan from once ``off_route_steps`` in a row."""
        self.answers += 1
        if self.reroutes == 0 and self.answers <= self.cfg.off_route_settle_steps:
            return None
        if post is not None and post.edge.size:
            share, where = self.off_route_share(post)
            off = share >= self.cfg.off_route_mass and where is not None
        else:
            where = None if self._on_route(edge, offset_m) is not None else (edge, offset_m)
            off = where is not None and support >= self.cfg.min_support
        self.off_steps = self.off_steps + 1 if off else 0
        if self.off_steps < self.cfg.off_route_steps or self.arrived or where is None:
            return None
        return self._point(*where)

    def update(
        self,
        edge: int,
        offset_m: float,
        support: float = 1.0,
        posterior: Posterior | None = None,
        lead_m: float = 0.0,
        speed_mps: float = 0.0,
    ) -> Guidance:
        """The guidance at the matched point ``offset_m`` metres along ``edge`` (from its u end), which the
        matcher supports with ``support`` (0..1); ``posterior`` the filter's particles at its newest step
        (off-route is then judged on them, see the module docstring); ``lead_m`` metres the walker has walked
        since the matched step and ``speed_mps`` their recent walking speed (m/s), for ``next``."""
        rerouted = False
        here = self._off_step(edge, offset_m, support, posterior)
        if here is not None:
            self.route = plan_route(self.network, here, self.route.end)
            self.progress_m, self.off_steps = 0.0, 0
            self.reroutes += 1
            rerouted = True
        p = self._on_route(edge, offset_m)
        if p is not None:
            self.progress_m = max(self.progress_m, p)
        remaining = max(self.route.distance_m - self.progress_m, 0.0)
        xy = self.network.interpolate([edge], [offset_m])[0]
        straight = math.hypot(float(xy[0]) - self._dest_xy[0], float(xy[1]) - self._dest_xy[1])
        if remaining <= self.cfg.arrive_radius_m or straight <= self.cfg.arrive_radius_m:
            self.arrived = True
        if self.arrived:
            remaining = 0.0
        ahead = max(lead_m, 0.0) + self.cfg.announce_ahead_s * max(speed_mps, 0.0)
        return Guidance(
            next=None if self.arrived else self._next(ahead),
            off_route=rerouted,
            arrived=self.arrived,
            remaining_m=remaining,
            progress_m=self.progress_m,
            reroutes=self.reroutes,
        )

    def _point(self, edge: int, offset_m: float) -> RoutePoint:
        xy = self.network.interpolate([edge], [offset_m])
        lat, lon = self.network.to_latlon(xy)
        return RoutePoint(edge, float(offset_m), float(lat[0]), float(lon[0]), 0.0)

    def _next(self, ahead_m: float = 0.0) -> dict[str, Any]:
        """The first instruction beyond ``ahead_m`` metres past the progress (``then`` the one after it when
        within ``then_within_m``), or ``arrive``."""
        at = self.progress_m + ahead_m
        ins_all = self.route.instructions
        for k, ins in enumerate(ins_all):
            if ins.distance_m > at:
                d = max(ins.distance_m - self.progress_m - ahead_m, 0.0)
                text = instruction_text(d, ins.turn, ins.onto_street)
                then = None
                if k + 1 < len(ins_all) and ins_all[k + 1].distance_m - ins.distance_m <= self.cfg.then_within_m:
                    nx = ins_all[k + 1]
                    then = {"distance_m": round(nx.distance_m - ins.distance_m, 1), "turn": nx.turn,
                            "onto_street": nx.onto_street, "node": nx.node}  # fmt: skip
                    gap = nx.distance_m - ins.distance_m
                    text += f", then {instruction_text(gap, nx.turn, nx.onto_street).removeprefix('now ')}"
                return {
                    "distance_m": round(d, 1),
                    "turn": ins.turn,
                    "onto_street": ins.onto_street,
                    "text": text,
                    "node": ins.node,
                    "lat": round(ins.lat, 7),
                    "lon": round(ins.lon, 7),
                    "then": then,
                }
        d = max(self.route.distance_m - self.progress_m - ahead_m, 0.0)
        return {
            "distance_m": round(d, 1),
            "turn": "arrive",
            "onto_street": None,
            "text": f"{say_distance(d)} arrive at the destination",
            "node": None,
            "lat": round(self.route.end.lat, 7),
            "lon": round(self.route.end.lon, 7),
            "then": None,
        }
