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
  newer than the smoothed answer), a test between "on the route" and "departed from it"
  (:func:`off_route_alarm`): at least ``off_route_mass`` of its weight lies off the route (farther than
  ``off_route_grace_m`` from it along the graph) for ``off_route_streak`` answers in a row, *and* just before
  that streak the filter held the walker on the route (at most ``off_route_onset_share`` off it on one of
  the ``off_route_onset_answers`` answers before): the weight moved off the route at once, as it does when a
  walker takes another exit, not by the slow creep of a filter losing the walker. When the weight left at a
  route node near the walker onto another edge, the departure can be judged with settings of its own
  (``off_route_node_*``; by default the same as any departure's). With the PDR's heading since the walker
  was matched at a route intersection (:class:`PdrHeading`, ``off_route_heading_test``), a departure there
  is confirmed sooner when that heading agrees with the way the off-route weight went and not with the
  route's next leg, and held back (a junction lag: the filter has not yet followed the walker's turn) when
  it agrees with the route's leg (:func:`heading_verdict`). The guide then re-plans
  to the same destination from the heaviest off-route edge (its particles' weighted mean offset),
  ``reroutes`` counts it and ``off_route`` is true on that answer. Without a posterior: the matched edge
  itself is off the route with support at least ``min_support`` for ``off_route_steps`` steps in a row,
  re-planned from the matched position;
* ``arrived``: within ``arrive_radius_m`` (10 m) of the destination (its point on the graph), along the route
  or in a straight line; it stays true;
* ``remaining_m``: metres along the route still to walk.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import ConfigError
from navpdr.geo import angle_diff_deg
from navpdr.navigation.route import Route, RoutePoint, instruction_text, plan_route, say_distance
from navpdr.network.walknetwork import WalkNetwork

#: Graph distances from the route beyond this (metres) are not worked out: they count as infinitely far.
ROUTE_DIST_LIMIT_M = 200.0

#: The ``GuideConfig`` fields that turn the PDR heading test off: the off-route hypothesis test alone (i21e), the
#: default guide before i21n. ``GuideConfig(**NO_HEADING_TEST)`` is that guide.
NO_HEADING_TEST: dict[str, Any] = {
    "off_route_heading_test": False,
    "off_route_heading_past_m": 0.0,
    "off_route_heading_recent_m": 0.0,
}

_CSGRAPHS: weakref.WeakKeyDictionary[WalkNetwork, Any] = weakref.WeakKeyDictionary()


def _csgraph(net: WalkNetwork) -> Any:
    """The network as an upper-triangular scipy sparse matrix of edge lengths (metres; the shortest of parallel
    edges; self-loops left out), for undirected Dijkstra; built once per network."""
    g = _CSGRAPHS.get(net)
    if g is None:
        from scipy.sparse import csr_matrix

        n = net.n_nodes
        u, v = np.minimum(net.edge_u, net.edge_v), np.maximum(net.edge_u, net.edge_v)
        keep = u != v
        key, length = u[keep] * n + v[keep], net.edge_length_m[keep]
        order = np.lexsort((length, key))
        uk, first = np.unique(key[order], return_index=True)
        w = np.maximum(length[order][first], 1e-6)  # an explicit 0 would read as no edge
        g = csr_matrix((w, (uk // n, uk % n)), shape=(n, n))
        _CSGRAPHS[net] = g
    return g


@dataclass(frozen=True)
class GuideConfig:
    """Guidance thresholds. The off-route test on the posterior (:func:`off_route_alarm`): ``off_route_mass``
    the share (0..1) of posterior weight off the route that counts as an off-route answer, ``off_route_streak``
    such answers in a row, ``off_route_onset_answers`` and ``off_route_onset_share`` the departure (one of
    that many answers before the streak with at most that share off the route; 0 answers: not asked),
    ``off_route_persist_steps`` a streak that fires without a departure (0: none); ``off_route_grace_m`` metres
    from the route (along the graph) that still count as on it (the matcher's position runs a little past a
    node before it follows the turn). Without a posterior: ``off_route_steps`` consecutive off-route answers
    whose matcher support (0..1) is at least ``min_support``. ``arrive_radius_m`` metres;
    ``off_route_settle_steps`` answers on the first route (not a re-planned one) before off-route is judged
    (the matcher's first placements, while the PDR heading is not yet calibrated, may take a wrong exit);
    ``then_within_m`` metres between two instructions within which the second is announced with the first
    (0: never); ``announce_ahead_s`` seconds of walking (at the walker's recent speed) added to the predicted
    progress that chooses ``next``, for the time an answer takes to reach the walker and stay on screen;
    ``unnamed_within_m`` metres behind the predicted progress within which an instruction that no answer has
    named yet is still announced (0: never).
    The departure at a route node (:func:`off_route_alarm`'s ``at_node``): ``off_route_node_m`` metres (along
    the route from the progress to the node, and along the other edge from the node), ``off_route_node_share``
    the share (0..1) of the off-route weight there, ``off_route_node_mass``, ``off_route_node_streak``,
    ``off_route_node_onset_answers`` and ``off_route_node_onset_share`` the test's settings for such a
    departure (0 answers: as for any departure).
    The heading test (:func:`heading_verdict`, on when ``off_route_heading_test``): the PDR steps since the
    answer that last placed the walker on the route within ``off_route_heading_node_m`` metres (along the
    route) of a route intersection, from ``off_route_heading_skip_m`` metres past that node (past that answer
    when not ``off_route_heading_count_ahead``: the answer may lag the walker), at least
    ``off_route_heading_min_m`` metres of them and at most ``off_route_heading_window_m`` metres walked past
    the node; their mean heading *agrees* with a bearing within ``off_route_heading_agree_deg`` degrees when it
    is also nearer to it than to the other by ``off_route_heading_margin_deg`` degrees. Agreeing with the
    off-route weight's way: ``off_route_heading_streak`` answers in a row with ``off_route_heading_mass`` off
    the route fire, without the onset (0: no such confirmation); agreeing with the route's next leg and
    ``off_route_heading_hold``: only the ``off_route_persist_steps`` streak fires. ``off_route_heading_past_m``
    (0: no gate) gates the agreement with the off-route weight's way on the distance walked past the node: it
    counts only once the PDR steps since the marked answer add up to that many metres past the node (their
    summed lengths minus the metres of route the answer was short of it), since the filter's weight can run past
    a turning node ahead of a walker whose heading is still the straight-in approach.
    ``off_route_heading_recent_m`` (0: all of them) takes the mean heading over only the newest that many metres
    of those steps (the step straddling the window's start counts with its part inside), so the straight-in
    steps walked before the node do not outweigh a turn after it."""

    # off_route_steps, off_route_settle_steps: chosen with ``python -m bench.guidance_eval --seed 1 --tune`` (at
    # i21b); off_route_grace_m, off_route_mass, off_route_streak, off_route_onset_* and off_route_persist_steps
    # with ``python -m bench.offroute_eval --grid`` on the --seed 1 walks recorded with --pdr stream and --pdr
    # batch (i21e: the most followed walks without a false alarm + detours within 10 steps - detours never
    # alarmed; the middle of three tied onset shares; reported on the --seed 0 set, docs/server.md)
    off_route_steps: int = 4
    min_support: float = 0.6
    arrive_radius_m: float = 10.0
    off_route_grace_m: float = 1.0
    off_route_mass: float = 0.95
    off_route_streak: int = 3
    off_route_onset_answers: int = 4
    off_route_onset_share: float = 0.1
    off_route_persist_steps: int = 30
    # the departure at a route node (i21g): the defaults make it the same test as any departure (i21e). The settings
    # chosen with ``python -m bench.offroute_eval --grid-node`` on the --seed 1 and 3 walks (node_mass 0.9,
    # node_onset_share 0.4: more detours within 10 steps there at no cost) raised more false alarms on the held-out
    # --seed 0 walks (junction lag), so they are not the default (docs/server.md, i21g)
    off_route_node_m: float = 15.0
    off_route_node_share: float = 0.9
    off_route_node_mass: float = 0.95
    off_route_node_streak: int = 0
    off_route_node_onset_answers: int = 0
    off_route_node_onset_share: float = 0.1
    off_route_settle_steps: int = 20
    # the heading test (i21i): skip_m, min_m, count_ahead, streak, mass and hold chosen with ``python -m
    # bench.offroute_eval --grid-heading`` on the --seed 1 and 3 walks (the most followed walks without a false
    # alarm + detours within 10 steps - never alarmed; skip 0 and 1 m tie); node_m, window_m, agree_deg and
    # margin_deg set by hand, not tuned. On by default since i21n, with i21j's gate and i21k's window below: over the
    # guidance seeds 0-3 it alarms 9 more of 96 detours within 10 steps and raises 1 more false alarm on 144
    # followed walks (seeds 1 and 3 chose it; docs/server.md, i21n). Alone (no gate, no window) it raised more false
    # alarms on the held-out --seed 0 walks (the filter's weight past a turning node ahead of a walker still
    # coming straight in; docs/server.md, i21i)
    off_route_heading_test: bool = True
    off_route_heading_node_m: float = 15.0
    off_route_heading_skip_m: float = 1.0
    off_route_heading_min_m: float = 1.5
    off_route_heading_window_m: float = 30.0
    off_route_heading_agree_deg: float = 30.0
    off_route_heading_margin_deg: float = 20.0
    off_route_heading_mass: float = 0.95
    off_route_heading_streak: int = 2
    off_route_heading_hold: bool = True
    off_route_heading_count_ahead: bool = False
    # the gate on the distance walked past the node (i21j; 0 = no gate) and the newest-metres heading window (i21k;
    # 0 = every step since the mark): 3 m with a 4 m gate was chosen with ``python -m bench.offroute_eval
    # --grid-recent`` on the --seed 1 and 3 walks (every window ties there; docs/server.md, i21k)
    off_route_heading_past_m: float = 4.0
    off_route_heading_recent_m: float = 3.0
    # then_within_m and announce_ahead_s: chosen with ``python -m bench.guidance_eval --seed 1 --tune --pdr batch``
    # and ``--pdr stream`` (the most instructions announced before their node over both, docs/server.md)
    then_within_m: float = 30.0
    announce_ahead_s: float = 1.0
    # unnamed_within_m: what say_distance calls "now" (i21i: the instructions a route planned just before them
    # passed over, docs/server.md)
    unnamed_within_m: float = 3.0

    def __post_init__(self) -> None:
        if not (isinstance(self.off_route_steps, int) and self.off_route_steps >= 1):
            raise ConfigError(f"off_route_steps must be a whole number >= 1, got {self.off_route_steps!r}")
        if not (isinstance(self.off_route_streak, int) and self.off_route_streak >= 1):
            raise ConfigError(f"off_route_streak must be a whole number >= 1, got {self.off_route_streak!r}")
        for name in ("off_route_settle_steps", "off_route_onset_answers", "off_route_persist_steps",
                     "off_route_node_streak", "off_route_node_onset_answers", "off_route_heading_streak"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ConfigError(f"{name} must be a whole number >= 0, got {v!r}")
        for name in ("min_support", "off_route_mass", "off_route_onset_share", "off_route_node_share",
                     "off_route_node_mass", "off_route_node_onset_share", "off_route_heading_mass"):  # fmt: skip
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be within 0..1, got {getattr(self, name)!r}")
        for name in ("arrive_radius_m", "off_route_grace_m", "then_within_m", "announce_ahead_s", "off_route_node_m",
                     "off_route_heading_node_m", "off_route_heading_skip_m", "off_route_heading_min_m",
                     "off_route_heading_window_m", "off_route_heading_past_m", "off_route_heading_recent_m",
                     "unnamed_within_m"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a number of metres >= 0, got {v!r}")
        for name in ("off_route_heading_agree_deg", "off_route_heading_margin_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v <= 180):
                raise ConfigError(f"{name} must be a number of degrees within 0..180, got {v!r}")


#: :func:`heading_verdict`'s answers: the PDR heading since the route node agrees with the off-route weight's
#: way (a departure), with the route's next leg (the walker is on the route), or with neither.
HEADING_DEPARTED, HEADING_ON_ROUTE, HEADING_UNDECIDED = 1, -1, 0


def heading_verdict(heading_deg: float, route_deg: float, off_deg: float, cfg: GuideConfig) -> int:
    """Which way the walker went from a route node: ``heading_deg`` their mean PDR heading since the node,
    ``route_deg`` the bearing of the route's next leg from it and ``off_deg`` the bearing from it to the
    off-route weight (degrees clockwise from true north, ENU frame). HEADING_DEPARTED when the heading is within
    ``off_route_heading_agree_deg`` of ``off_deg`` and nearer to it than to ``route_deg`` by at least
    ``off_route_heading_margin_deg``; HEADING_ON_ROUTE the same the other way round; else HEADING_UNDECIDED."""
    d_route = abs(float(angle_diff_deg(heading_deg, route_deg)))
    d_off = abs(float(angle_diff_deg(heading_deg, off_deg)))
    agree, margin = cfg.off_route_heading_agree_deg, cfg.off_route_heading_margin_deg
    if d_off <= agree and d_route - d_off >= margin:
        return HEADING_DEPARTED
    if d_route <= agree and d_off - d_route >= margin:
        return HEADING_ON_ROUTE
    return HEADING_UNDECIDED


def _streak(shares: Sequence[float], mass: float) -> int:
    """How many of the newest ``shares`` in a row are at least ``mass``."""
    n = 0
    for s in reversed(shares):
        if s < mass:
            break
        n += 1
    return n


def off_route_alarm(
    shares: Sequence[float],
    cfg: GuideConfig,
    first: int = 0,
    at_node: Sequence[float] | None = None,
    heading: int = HEADING_UNDECIDED,
) -> bool:
    """Whether the off-route test fires on the newest of ``shares`` (the posterior's off-route share at each
    answer on the current route, oldest first): the share has been at least ``off_route_mass`` for the last
    ``off_route_streak`` answers or more (a *streak*), and the walker departed: among the
    ``off_route_onset_answers`` answers before the streak, one had at most ``off_route_onset_share`` off the
    route (the weight moved off a route the filter held, as at a real departure, not by a slow creep of a
    filter that is losing the walker). A streak of ``off_route_persist_steps`` fires without a departure
    (0: never). ``off_route_onset_answers`` 0: the streak alone fires. The streak counts only answers from
    index ``first`` on (the first route's settling answers are evidence for the onset, not for the streak).

    ``at_node`` (aligned with ``shares``): per answer, the share (0..1) of the off-route weight that left the
    route at a route node near the walker onto another edge (:meth:`Guide.node_departure_share`). When it is
    at least ``off_route_node_share`` on each of the last ``off_route_node_streak`` answers (a *departure at
    a node*), the streak is counted with ``off_route_node_mass`` and needs ``off_route_node_streak`` answers,
    and the onset is an answer with at most ``off_route_node_onset_share`` off the route among the
    ``off_route_node_onset_answers`` before the streak (0: as many as for any departure).

    ``heading``: :func:`heading_verdict` on the newest answer. HEADING_DEPARTED: a streak of
    ``off_route_heading_streak`` answers with at least ``off_route_heading_mass`` off the route fires without
    an onset (0: not asked); HEADING_ON_ROUTE with ``off_route_heading_hold``: only the
    ``off_route_persist_steps`` streak fires."""
    live = shares[first:]
    if heading == HEADING_DEPARTED and cfg.off_route_heading_streak:
        if _streak(live, cfg.off_route_heading_mass) >= cfg.off_route_heading_streak:
            return True
    if heading == HEADING_ON_ROUTE and cfg.off_route_heading_hold:
        persist = cfg.off_route_persist_steps
        return bool(persist) and _streak(live, cfg.off_route_mass) >= max(persist, cfg.off_route_streak)
    need, mass, onset = cfg.off_route_streak, cfg.off_route_mass, cfg.off_route_onset_answers
    held = cfg.off_route_onset_share
    k = cfg.off_route_node_streak or need
    if at_node is not None and len(at_node) >= k and all(a >= cfg.off_route_node_share for a in at_node[-k:]):
        need, mass, onset = k, cfg.off_route_node_mass, cfg.off_route_node_onset_answers or onset
        held = cfg.off_route_node_onset_share
    n = _streak(live, mass)
    if n < need:
        return False
    if onset == 0 or (cfg.off_route_persist_steps and n >= cfg.off_route_persist_steps):
        return True
    end = len(shares) - n
    return any(s <= held for s in shares[max(end - onset, 0) : end])


@dataclass(frozen=True)
class Posterior:
    """The matcher's particles at one filter step: ``edge`` (P,) WalkNetwork edge indices, ``offset_m`` (P,)
    metres from each edge's u end, ``weight`` (P,) normalised weights (see ``MatchSession.posterior``)."""

    edge: npt.NDArray[np.int64]
    offset_m: npt.NDArray[np.float64]
    weight: npt.NDArray[np.float64]


def recent_weight_m(length_m: npt.NDArray[np.float64], recent_m: float) -> npt.NDArray[np.float64]:
    """Per step (oldest first, ``length_m`` metres each), the metres of it within the newest ``recent_m`` metres
    walked: whole steps near the end, the part inside for the step straddling the window's start, 0 before it."""
    from_end = np.cumsum(length_m[::-1])[::-1]  # metres from each step's start to the newest step's end
    return np.clip(recent_m - (from_end - length_m), 0.0, length_m)


@dataclass(frozen=True)
class PdrHeading:
    """The stream PDR's newest steps, oldest first, for the heading test (``GuideConfig.off_route_heading_*``):
    ``t_s`` (S,) step times (seconds, the walk's time base), ``heading_deg`` (S,) each step's walking direction
    in the ENU frame (degrees clockwise from true north) with the matcher's heading bias taken off (the PDR
    heading minus the answer's ``bias_deg``), ``length_m`` (S,) step lengths (metres); ``answered_t_s`` the time
    of the step the answer places (the steps after it are what the walker walked since)."""

    t_s: npt.NDArray[np.float64]
    heading_deg: npt.NDArray[np.float64]
    length_m: npt.NDArray[np.float64]
    answered_t_s: float


@dataclass(frozen=True)
class _NodeMark:
    """The latest answer that placed the walker on the route near a route intersection: ``k`` its index in
    ``Route.nodes``, ``t_s`` the answered step's time (seconds), ``ahead_m`` metres of route from the answer to
    the node (negative: past it)."""

    k: int
    t_s: float
    ahead_m: float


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
        self._node_dist: tuple[Route, npt.NDArray[np.float64]] | None = None
        #: the posterior's off-route share at the latest answers on the current route (the test's evidence)
        self.shares: list[float] = []
        #: per answer in ``shares``, the share of its off-route weight that left at a route node near the walker
        self.node_shares: list[float] = []
        self._first = self.cfg.off_route_settle_steps  # the index in shares from which a streak counts
        self._mark: _NodeMark | None = None  # where the heading test's steps start
        self._junctions: tuple[Route, npt.NDArray[np.int64], npt.NDArray[np.float64]] | None = None
        #: the heading test's verdict at each answer in ``shares`` (HEADING_*; for replays and tests)
        self.headings: list[int] = []
        self._named: set[int] = set()  # indices of the route's instructions some answer named (next or then)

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
        its particles' weighted mean offset (metres from u): where a re-plan starts. A particle is off the route
        when it is farther than ``off_route_grace_m`` from it along the graph (:meth:`route_distance_m`)."""
        return self._off_route_share(post, self.route_distance_m(post) > self.cfg.off_route_grace_m)

    def node_departure_share(self, post: Posterior, off: npt.NDArray[np.bool_] | None = None) -> float:
        """Of ``post``'s off-route weight (``off``: the off-route particles, default as in
        :meth:`off_route_share`), the share (0..1; 0 without any) on an edge off the route that ends at a route
        node within ``off_route_node_m`` metres (along the route) of the progress, at most ``off_route_node_m``
        metres from that node along the edge: the weight left the route at the node the walker is at, onto
        another edge."""
        if off is None:
            off = self.route_distance_m(post) > self.cfg.off_route_grace_m
        total = float(post.weight[off].sum())
        if total <= 0.0:
            return 0.0
        near = self._near_nodes()
        net, e, lim = self.network, post.edge, self.cfg.off_route_node_m
        at_u = near[net.edge_u[e]] & (post.offset_m <= lim)
        at_v = near[net.edge_v[e]] & (net.edge_length_m[e] - post.offset_m <= lim)
        return float(post.weight[off & (at_u | at_v)].sum()) / total

    def _near_nodes(self) -> npt.NDArray[np.bool_]:
        """Mask over the network's nodes: the route nodes within ``off_route_node_m`` metres (along the route)
        of the progress."""
        nodes = np.asarray(self.route.nodes, dtype=np.int64)
        along = np.asarray(self.route.edge_start_m[1 : len(nodes) + 1], dtype=np.float64)
        near = np.zeros(len(self.network.node_ids), dtype=bool)
        near[nodes[np.abs(along - self.progress_m) <= self.cfg.off_route_node_m]] = True
        return near

    def _off_route_share(self, post: Posterior, off: npt.NDArray[np.bool_]) -> tuple[float, tuple[int, float] | None]:
        """:meth:`off_route_share` with the off-route particles ``off`` given."""
        share = float(post.weight[off].sum())
        if share <= 0.0:
            return 0.0, None
        e = post.edge
        mass = np.bincount(e[off], weights=post.weight[off], minlength=len(self.network.edge_u))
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

    def route_distance_m(self, post: Posterior) -> npt.NDArray[np.float64]:
        """Per particle of ``post``, its distance from the current route along the graph (metres): 0 on a
        route edge, else the walk from its point to the nearest route node (beyond ROUTE_DIST_LIMIT_M: inf)."""
        on_edge, _ = self._route_masks()
        dn = self._route_node_distance()
        net, e = self.network, post.edge
        d = np.minimum(dn[net.edge_u[e]] + post.offset_m, dn[net.edge_v[e]] + net.edge_length_m[e] - post.offset_m)
        return np.where(on_edge[e], 0.0, d)

    def _route_node_distance(self) -> npt.NDArray[np.float64]:
        """Per network node, its graph distance (metres) to the nearest node on the current route's edges (inf
        beyond ROUTE_DIST_LIMIT_M); cached per route."""
        if self._node_dist is None or self._node_dist[0] is not self.route:
            from scipy.sparse.csgraph import dijkstra

            net = self.network
            src = np.unique(np.r_[net.edge_u[list(self.route.edges)], net.edge_v[list(self.route.edges)]])
            d = dijkstra(_csgraph(net), directed=False, indices=src, min_only=True, limit=ROUTE_DIST_LIMIT_M)
            self._node_dist = (self.route, np.asarray(d, dtype=np.float64))
        return self._node_dist[1]

    def _route_junctions(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(indices into ``route.nodes`` of the route's intersections, their distance along the route in
        metres); cached per route. The route's last node has no next leg and is left out."""
        if self._junctions is None or self._junctions[0] is not self.route:
            nodes = np.asarray(self.route.nodes, dtype=np.int64)
            k = np.flatnonzero(self.network.degree()[nodes] >= 3) if nodes.size else np.zeros(0, np.int64)
            k = k[k + 1 < len(self.route.edges)]
            along = np.asarray(self.route.edge_start_m, dtype=np.float64)[k + 1]
            self._junctions = (self.route, k.astype(np.int64), along)
        return self._junctions[1], self._junctions[2]

    def _note_node(self, progress_m: float, t_s: float) -> None:
        """Keep where the heading test's steps start: the answer at ``progress_m`` (metres along the route) of
        the step at ``t_s`` (s), when it is within ``off_route_heading_node_m`` of a route intersection: the
        latest answer before the nearest one ahead, or the first past one behind."""
        k, along = self._route_junctions()
        ahead = along - progress_m
        lim = self.cfg.off_route_heading_node_m
        before = np.flatnonzero((ahead >= 0.0) & (ahead <= lim))
        if before.size:
            i = int(before[np.argmin(ahead[before])])
            self._mark = _NodeMark(int(k[i]), t_s, float(ahead[i]))
            return
        past = np.flatnonzero((ahead < 0.0) & (ahead >= -lim))
        if past.size:
            i = int(past[np.argmax(ahead[past])])
            if self._mark is None or self._mark.k != int(k[i]):
                self._mark = _NodeMark(int(k[i]), t_s, float(ahead[i]))

    def _steps_since_mark(self, heading: PdrHeading) -> tuple[npt.NDArray[np.float64], ...] | None:
        """(lengths in metres, headings in radians, cumulative walked metres) of the PDR steps after the marked
        answer, or None: no node marked or ``heading`` not reaching back to the mark."""
        m = self._mark
        if m is None or heading.t_s.size == 0 or heading.t_s[0] > m.t_s + 1e-9:
            return None
        sel = heading.t_s > m.t_s + 1e-9
        length = np.asarray(heading.length_m[sel], dtype=np.float64)
        return length, np.radians(heading.heading_deg[sel]), np.cumsum(length)

    def walked_past_node_m(self, heading: PdrHeading) -> float | None:
        """Metres the walker has walked past the marked route node by the PDR: the summed step lengths since the
        marked answer minus the metres of route that answer was short of the node (negative: not there yet), or
        None: no node marked or ``heading`` not reaching back to the mark."""
        got = self._steps_since_mark(heading)
        if got is None or self._mark is None:
            return None
        end = got[2]
        return (float(end[-1]) if end.size else 0.0) - max(self._mark.ahead_m, 0.0)

    def heading_since_node(self, heading: PdrHeading) -> float | None:
        """The length-weighted mean PDR heading (degrees clockwise from true north) of the steps walked past the
        marked route node (from ``off_route_heading_skip_m`` metres past it), or None: no node marked, fewer
        than ``off_route_heading_min_m`` metres of such steps, more than ``off_route_heading_window_m`` metres
        walked past the node, or ``heading`` not reaching back to the mark."""
        got, m, cfg = self._steps_since_mark(heading), self._mark, self.cfg
        if got is None or m is None:
            return None
        length, h, end = got
        if end.size == 0 or end[-1] - max(m.ahead_m, 0.0) > cfg.off_route_heading_window_m:
            return None
        ahead = m.ahead_m if cfg.off_route_heading_count_ahead else min(m.ahead_m, 0.0)
        use = end - 0.5 * length >= max(ahead + cfg.off_route_heading_skip_m, 0.0)
        if float(length[use].sum()) < max(cfg.off_route_heading_min_m, 1e-9):
            return None
        length, h = length[use], h[use]
        if cfg.off_route_heading_recent_m > 0.0:
            length = recent_weight_m(length, cfg.off_route_heading_recent_m)
        e, n = float(np.dot(length, np.sin(h))), float(np.dot(length, np.cos(h)))
        return math.degrees(math.atan2(e, n)) % 360.0

    def _heading_test(self, heading: PdrHeading | None, where: tuple[int, float]) -> int:
        """:func:`heading_verdict` at the marked route node: the PDR heading since it against the route's next
        leg and the bearing from the node to ``where`` (the heaviest off-route edge and offset, see
        :meth:`off_route_share`); HEADING_UNDECIDED without the evidence, and instead of HEADING_DEPARTED while
        the walker has walked less than ``off_route_heading_past_m`` past the node (:meth:`walked_past_node_m`)."""
        if heading is None or self._mark is None:
            return HEADING_UNDECIDED
        h = self.heading_since_node(heading)
        if h is None:
            return HEADING_UNDECIDED
        net, k = self.network, self._mark.k
        node = int(self.route.nodes[k])
        route_deg = net.outgoing_bearing_deg(int(self.route.edges[k + 1]), node)
        xy = net.interpolate([where[0]], [where[1]])[0] - net.node_xy[node]
        if math.hypot(float(xy[0]), float(xy[1])) >= 2.0:
            off_deg = math.degrees(math.atan2(float(xy[0]), float(xy[1]))) % 360.0
        elif node in (int(net.edge_u[where[0]]), int(net.edge_v[where[0]])):
            off_deg = net.outgoing_bearing_deg(where[0], node)
        else:
            return HEADING_UNDECIDED
        verdict = heading_verdict(h, route_deg, off_deg, self.cfg)
        if verdict == HEADING_DEPARTED and self.cfg.off_route_heading_past_m > 0.0:
            past = self.walked_past_node_m(heading)
            if past is None or past < self.cfg.off_route_heading_past_m:
                return HEADING_UNDECIDED
        return verdict

    def _keep_share(self, share: float, node_share: float = 0.0) -> None:
        """Append ``share`` (and ``node_share``, see :meth:`node_departure_share`) to the test's evidence,
        keeping only the answers the test can still look at."""
        cfg = self.cfg
        self.shares.append(share)
        self.node_shares.append(node_share)
        self.headings.append(HEADING_UNDECIDED)
        onset = max(cfg.off_route_onset_answers, cfg.off_route_node_onset_answers)
        excess = len(self.shares) - (max(cfg.off_route_persist_steps, cfg.off_route_streak) + onset + 1)
        if excess > 0:
            del self.shares[:excess]
            del self.node_shares[:excess]
            del self.headings[:excess]
            self._first = max(self._first - excess, 0)

    def _off_step(
        self, edge: int, offset_m: float, support: float, post: Posterior | None, heading: PdrHeading | None = None
    ) -> RoutePoint | None:
        """Judge this answer; the point to re-plan from when the off-route test fires (with a posterior) or after
        ``off_route_steps`` confident off-route answers in a row (without)."""
        self.answers += 1
        cfg = self.cfg
        settling = self.reroutes == 0 and self.answers <= cfg.off_route_settle_steps
        if post is not None and post.edge.size:
            off_mask = self.route_distance_m(post) > cfg.off_route_grace_m
            share, where = self._off_route_share(post, off_mask)
            self._keep_share(share, self.node_departure_share(post, off_mask))
            if settling or self.arrived or where is None:
                return None
            verdict = HEADING_UNDECIDED
            if cfg.off_route_heading_test and share >= min(cfg.off_route_mass, cfg.off_route_heading_mass):
                verdict = self._heading_test(heading, where)
                self.headings[-1] = verdict
            if not off_route_alarm(self.shares, cfg, self._first, self.node_shares, verdict):
                return None
            return self._point(*where)
        if settling:
            return None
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
        heading: PdrHeading | None = None,
    ) -> Guidance:
        """The guidance at the matched point ``offset_m`` metres along ``edge`` (from its u end), which the
        matcher supports with ``support`` (0..1); ``posterior`` the filter's particles at its newest step
        (off-route is then judged on them, see the module docstring); ``lead_m`` metres the walker has walked
        since the matched step and ``speed_mps`` their recent walking speed (m/s), for ``next``; ``heading``
        the PDR's newest steps, for the heading test (``GuideConfig.off_route_heading_test``)."""
        rerouted = False
        here = self._off_step(edge, offset_m, support, posterior, heading)
        if here is not None:
            self.route = plan_route(self.network, here, self.route.end)
            self.progress_m, self.off_steps, self.shares, self.node_shares, self._first = 0.0, 0, [], [], 0
            self.headings, self._mark, self._named = [], None, set()
            self.reroutes += 1
            rerouted = True
        p = self._on_route(edge, offset_m)
        if p is not None:
            self.progress_m = max(self.progress_m, p)
            if self.cfg.off_route_heading_test and heading is not None:
                self._note_node(p, heading.answered_t_s)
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
        within ``then_within_m``), or ``arrive``. An instruction beyond the progress itself and at most
        ``unnamed_within_m`` behind the predicted progress that no answer on this route has named yet is not
        passed over (a route planned a metre or two before a turn: it is announced, as ``now``, once)."""
        at = self.progress_m + ahead_m
        ins_all = self.route.instructions
        for k, ins in enumerate(ins_all):
            unnamed = k not in self._named and ins.distance_m > max(self.progress_m, at - self.cfg.unnamed_within_m)
            if ins.distance_m > at or unnamed:
                self._named.add(k)
                d = max(ins.distance_m - self.progress_m - ahead_m, 0.0)
                text = instruction_text(d, ins.turn, ins.onto_street)
                then = None
                if k + 1 < len(ins_all) and ins_all[k + 1].distance_m - ins.distance_m <= self.cfg.then_within_m:
                    self._named.add(k + 1)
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
