"""Route guidance: instructions announced before their node, off-route alarms, on shortest-route walks.

``python -m bench.guidance_eval [--walks 40] [--detours 20] [--seed 0] [--jobs 2] [--map M] [--pdr stream|batch]
[--tune] [--independent]``

The evaluation the issue asks for (issue 21): on every shipped map, walks simulated by ``navpdr.sim`` along
the *shortest* route between two random nodes (so the first planned route is the walked one), GNSS lost after
60 s as in the evaluation set, phone attitudes flat / tilted / pocket in turn, replayed in 1 s batches
through a :class:`navpdr.server.live.LiveSession` (stream PDR, online matcher, guide) with the destination at
the route's last node:

* ``--walks`` per map follow the route to the end (300-500 m): every ``off_route`` alarm is false;
* ``--detours`` per map follow a 400-700 m route to a decision node at least 120 m along, take another exit
  there (at least 30° off the route's) and go on for 80 m without touching the route again: the delay is
  the true steps from the first step past that node to the step whose answer raised ``off_route`` (and, with
  the 1 s batching, to the end of the batch that carried it); an alarm before the detour is false.

Announced: of the route's instructions whose node the walker reaches (true time), the share that some
answer named as ``next`` before that time (answers are dated by the PDR step that produced them). Nodes
reached before the first guidance answer (the first metres of the walk) are counted apart.

Late instructions are classified (a false re-plan before the node, the matcher lost, two instructions within
10 m, named only after the walker reached the node, never named). ``--pdr batch`` feeds the live session the
batch ``fusion`` PDR's steps instead of its stream PDR's, so the guide's own misses show apart from the
stream PDR's. ``--tune`` also replays the recorded answers through guides with other settings (off-route,
and the announcement's ``then_within_m`` / ``announce_ahead_s``).

Walk i of map m uses seed ``SEED_BASE[m] + 1000·seed + i`` (followed) and ``... + 500 + i`` (detours), so
``--seed 1`` is another set (the one the guide's constants were chosen on; ``--seed 0`` reports).
``--independent``: the old check on ``../shared/data/sim-independent`` (their routes are not shortest paths).
``--record DIR`` pickles each walk's answers for ``python -m bench.offroute_eval``; ``--report JSON`` reports
the walks of an earlier ``--json`` run that a run with the given ``--walks``/``--detours``/``--seed`` makes
(walk i of a map has the same seed in every run).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from navpdr.errors import NavpdrError
from navpdr.matching.config import MatchConfig
from navpdr.navigation.guidance import NO_HEADING_TEST, Guide, GuideConfig, PdrHeading, Posterior
from navpdr.navigation.route import Route
from navpdr.network.walknetwork import WalkNetwork
from navpdr.pdr.stream import StreamStep
from navpdr.server.live import HEADING_STEPS, LiveSession, parse_batch
from navpdr.server.replay import split_batches
from navpdr.walk import write_walk

ROOT = Path(__file__).resolve().parents[1]
MAPS = ("kusatsu", "kyoto-station", "hieizan")
SEED_BASE = {"kusatsu": 40_000, "kyoto-station": 50_000, "hieizan": 60_000}
ATTITUDES = ("flat", "tilted", "pocket")
GNSS_UNTIL_S = 60.0
#: A detour's exit differs from the route's by at least this much (degrees).
DETOUR_MIN_ANGLE_DEG = 30.0
DETOUR_AFTER_M = 120.0
DETOUR_OFF_M = 80.0
_NETS: dict[str, WalkNetwork] = {}


def _net(name: str) -> WalkNetwork:
    if name not in _NETS:
        _NETS[name] = WalkNetwork.load(ROOT / "maps" / f"{name}.graphml")
    return _NETS[name]


# ------------------------------------------------------------------------------------------------ routes
def _shortest(net: WalkNetwork, rng: np.random.Generator, lo_m: float, hi_m: float) -> list[int]:
    """Node indices of the shortest path between a random node and a random node lo_m..hi_m away from it."""
    g = net.nx_graph()
    deg = net.degree()
    for _ in range(200):
        a = int(rng.integers(net.n_nodes))
        if deg[a] < 1:
            continue
        dist = nx.single_source_dijkstra_path_length(g, a, cutoff=hi_m, weight="length")
        far = sorted(n for n, d in dist.items() if d >= lo_m)
        if far:
            b = int(far[int(rng.integers(len(far)))])
            return [int(x) for x in nx.dijkstra_path(g, a, b, weight="length")]
    raise NavpdrError("no route of that length found")


def _detour(net: WalkNetwork, path: list[int], rng: np.random.Generator) -> tuple[list[int], int] | None:
    """The path up to a decision node >= DETOUR_AFTER_M along, then another exit and DETOUR_OFF_M metres
    that never touch the path again; (nodes, index of the detour node) or None."""
    inter = net.intersections()
    edges = net.path_edges(path)
    along = np.r_[0.0, np.cumsum(net.edge_length_m[edges])]
    on = set(path)
    cands = [i for i in range(1, len(path) - 1) if path[i] in inter and DETOUR_AFTER_M <= along[i] <= along[-1] - 60]
    rng.shuffle(cands)
    for i in cands:
        n = path[i]
        out_b = net.outgoing_bearing_deg(edges[i], n)
        alts = [
            (k, b)
            for k, b in inter[n]
            if k not in (edges[i - 1], edges[i])
            and abs((b - out_b + 180) % 360 - 180) >= DETOUR_MIN_ANGLE_DEG
            and net.other_end(k, n) not in on
        ]
        if not alts:
            continue
        k, b = alts[int(rng.integers(len(alts)))]
        nodes, used, heading, walked = [*path[: i + 1]], {k}, b, 0.0
        cur = n
        while walked < DETOUR_OFF_M:
            nxt = net.other_end(k, cur)
            if nxt in on:
                break
            nodes.append(nxt)
            walked += float(net.edge_length_m[k])
            heading = (net.outgoing_bearing_deg(k, nxt) + 180.0) % 360.0
            opts = [(int(e), net.outgoing_bearing_deg(int(e), nxt)) for e in net.incident_edges(nxt)]
            opts = [(e, bb) for e, bb in opts if e not in used and net.other_end(e, nxt) not in on]
            if not opts:
                break
            k = min(opts, key=lambda o: abs((o[1] - heading + 180) % 360 - 180))[0]
            used.add(k)
            cur = nxt
        if walked >= DETOUR_OFF_M:
            return nodes, i
    return None


# ------------------------------------------------------------------------------------------------ replay
class _BatchPdr:
    """Stands in for a live session's stream PDR (``--pdr batch``): the batch ``fusion`` PDR of the whole walk
    (what ``navpdr match`` uses), each step given out with the first batch that reaches its time, with the
    GNSS fix the offline matcher pairs with it. It separates the guide's own misses from the stream PDR's."""

    def __init__(self, walk: Any, net: WalkNetwork, cfg: Any) -> None:
        from navpdr.matching import fixes_per_step
        from navpdr.matching.match import matching_pdr_config
        from navpdr.pdr import run

        track = run(walk, matching_pdr_config("fusion", None, None)).track
        fx = fixes_per_step(track, walk.gnss, net, cfg)
        self.frame = track.frame
        self.first_fix = (float(track.t0_s), track.frame.lat0_deg, track.frame.lon0_deg, float(track.start_acc_m))
        self.frozen = False
        self.warnings: list[str] = []
        self.t_s = -math.inf
        self._steps = [
            StreamStep(float(t), float(ln), float(h), float(t), False,
                       None if f < 0 else (float(fx.lat_deg[f]), float(fx.lon_deg[f]), float(fx.acc_m[f])))
            for t, ln, h, f in zip(track.t_s, track.step_length_m, track.heading_deg, fx.step, strict=True)
        ]  # fmt: skip
        self._next = 0

    def feed(self, batch: Any) -> list[StreamStep]:
        """The steps up to the batch's last sample."""
        self.t_s = float(batch.t_end_s)
        k = self._next
        while self._next < len(self._steps) and self._steps[self._next].t_s <= self.t_s:
            self._next += 1
        return self._steps[k : self._next]


class _Recorder(LiveSession):
    """A live session that dates every answer by the PDR step that produced it (the bench's clock)."""

    def __init__(self, *a: Any, keep: bool = False, **k: Any) -> None:
        super().__init__(*a, **k)
        self.keep = keep
        self.first_route: Route | None = None
        #: (t, edge, offset, support, post, lead_m, speed_mps, heading mark) of every answer on the first route
        #: and after; the mark is (steps pushed so far, the answered step's time, the answer's heading bias):
        #: with ``steps`` it gives the answer's PdrHeading (:func:`heading_of`)
        self.kept: list[tuple[float, int, float, float, Posterior | None, float, float, tuple[int, float, float]]]
        self.kept = []
        #: (t_s, heading_deg, length_m) of every stream PDR step pushed to the matcher
        self.steps_pushed: list[tuple[float, float, float]] = []
        self.t_push = math.nan
        self.answers: list[tuple[float, dict[str, Any] | None, bool]] = []  # (t, next, off_route)
        self.where: list[tuple[float, float, float]] = []  # (t of the step answered, lat, lon)

    def _match_step(self, step: StreamStep) -> None:
        self.t_push = step.t_s
        if self.match is not None or (self.pdr is not None and self.pdr.first_fix is not None
                                      and step.t_s > self.pdr.first_fix[0]):  # fmt: skip
            self.steps_pushed.append((step.t_s, step.heading_deg, step.length_m))  # as LiveSession._recent
        super()._match_step(step)

    def _answer(self, a: Any, post: Any = None) -> None:
        had = self.guide is not None
        super()._answer(a, post)
        if not had and self.guide is not None:
            self.first_route = self.guide.route
        if self.keep and self.first_route is not None:
            mark = (len(self.steps_pushed), float(a.t_s), float(a.bias_deg))
            self.kept.append((self.t_push, a.edge, a.offset_m, a.support, post, *self._lead(a.t_s), mark))
        self.where.append((a.t_s, a.lat_deg, a.lon_deg))
        g = self.guidance
        if g is not None:
            self.answers.append((self.t_push, g.next, g.off_route))


def heading_of(steps: np.ndarray | None, mark: tuple[int, float, float] | None) -> PdrHeading | None:
    """The PdrHeading a live session gave the guide with a recorded answer: ``steps`` (N, 3) the walk's pushed
    stream PDR steps (t_s, heading_deg, length_m), ``mark`` the answer's (steps pushed, answered t_s, heading
    bias in degrees); None for a recording without them (made before the heading test)."""
    if steps is None or mark is None:
        return None
    n, t_answered, bias = mark
    rows = steps[max(n - HEADING_STEPS, 0) : n]
    return PdrHeading(rows[:, 0], (rows[:, 1] - bias) % 360.0, rows[:, 2], t_answered)


@dataclass
class Outcome:
    """One walk: instructions reached / announced before (and reached before any answer), false alarms,
    reroutes, and for a detour the steps from leaving the route to the alarm (pipeline, and to the end of
    the batch); None when no alarm came."""

    kind: str
    map: str
    seed: int
    reached: int = 0
    early: int = 0
    before_guidance: int = 0
    false_alarms: int = 0
    reroutes: int = 0
    delay_steps: int | None = None
    delay_batch_steps: int | None = None
    late_nodes: list[int] = field(default_factory=list)
    #: every late instruction: node, time, kind (see _classify), gap to the previous one, answer's distance
    misses: list[dict[str, Any]] = field(default_factory=list)
    #: --tune: "then_within_m/announce_ahead_s/lag" -> (instructions reached, announced before)
    tune_announce: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: --tune: "grace/steps/mass/settle" -> the first alarm: "false", the delay in steps, or "none"
    tune: dict[str, str] = field(default_factory=dict)
    attitude: str = ""
    #: the matcher's answers against the truth before any detour: p50 / p95 error (m), share within 10 m
    err_p50_m: float = math.nan
    err_p95_m: float = math.nan
    within_10m: float = math.nan


#: --tune: the guide settings tried (grace metres, streak, posterior share off the route, settle steps; the
#: departure test as GuideConfig's defaults; ``python -m bench.offroute_eval --grid`` tries those too).
TUNE_GRID = [(g, n, m, w) for g in (1.0, 2.0, 3.0) for n in (3, 4, 5) for m in (0.5, 0.7, 0.9) for w in (0, 20)]


def _tune(o: Outcome, live: _Recorder, net: WalkNetwork, steps: Any, t_leave: float) -> None:
    """For each TUNE_GRID setting, the first alarm a guide with it raises on the recorded answers."""
    if live.first_route is None or not live.keep:
        return
    for grace, n, mass, settle in TUNE_GRID:
        cfg = GuideConfig(
            off_route_streak=n, off_route_grace_m=grace, off_route_mass=mass, off_route_settle_steps=settle
        )
        guide = Guide(net, live.first_route, cfg)
        res = "none"
        for t, e, off, sup, post, *_ in live.kept:
            if guide.update(e, off, sup, post).off_route:
                res = "false" if t < t_leave else str(sum(1 for s in steps if t_leave <= float(s.t) <= t + 1e-9))
                break
        o.tune[f"{grace:g}/{n}/{mass:g}/{settle}"] = res


def _compact(post: Posterior | None) -> Posterior | None:
    """``post`` with its particles pooled per (edge, 0.25 m of offset): the weighted mean offset of each pool
    (what ``--record`` keeps: a few hundred rows instead of the filter's thousands)."""
    if post is None or not post.edge.size:
        return post
    key = post.edge * 100_000 + np.floor(post.offset_m / 0.25).astype(np.int64)
    uk, inv = np.unique(key, return_inverse=True)
    w = np.asarray(np.bincount(inv, weights=post.weight, minlength=uk.size), dtype=np.float64)
    off = np.bincount(inv, weights=post.weight * post.offset_m, minlength=uk.size) / np.maximum(w, 1e-300)
    return Posterior((uk // 100_000).astype(np.int64), np.asarray(off, dtype=np.float64), w)


def _record(path: Path, o: Outcome, live: _Recorder, truth: Any, leave_i: int | None, walked_edges: list[int],
            net: WalkNetwork) -> None:  # fmt: skip
    """Pickle what a guide replay needs (``--record``): the answers on the first route with compacted
    posteriors, the true steps (t, edge, x, y) and where the walk leaves the route."""
    import pickle

    steps = truth.steps
    txy = net.from_latlon([float(s.lat) for s in steps], [float(s.lon) for s in steps])
    seen: dict[int, Posterior | None] = {}
    kept = []
    for t, e, off, sup, post, *rest in live.kept:
        if id(post) not in seen:
            seen[id(post)] = _compact(post)
        kept.append((t, e, off, sup, seen[id(post)], *rest))
    rec = {
        "outcome": asdict(o), "first_route": live.first_route, "kept": kept, "where": live.where,
        "steps_t": np.array([float(s.t) for s in steps]), "steps_edge": np.array([int(s.edge) for s in steps]),
        "steps_xy": txy, "leave_i": leave_i, "walked_edges": walked_edges,
        "pdr_steps": np.array(live.steps_pushed, dtype=np.float64).reshape(-1, 3), "guide_config": live.guide_cfg,
    }  # fmt: skip
    path.mkdir(parents=True, exist_ok=True)
    with (path / f"{o.kind}-{o.map}-{o.seed}.pkl").open("wb") as f:
        pickle.dump(rec, f)


def replay(live: Any, walk: Any) -> list[float]:
    """Feed ``walk`` to the live session ``live`` in 1 s batches of the walk format, as a phone would; for each
    answer ``live`` recorded, the ``t_s`` (s) of the batch that produced it."""
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".csv") as f:
        write_walk(walk, f.name)
        text = Path(f.name).read_text()
    batch_end: list[float] = []
    for seq, body in enumerate(split_batches(text)):
        n0 = len(live.answers)
        st = live.feed(seq, parse_batch(body))
        batch_end += [float(st["t_s"])] * (len(live.answers) - n0)
    return batch_end


def run_walk(
    job: tuple[str, str, int, bool, str]
    | tuple[str, str, int, bool, str, str, bool, float, float]
    | tuple[str, str, int, bool, str, str, bool, float, float, str],
) -> Outcome:
    """Simulate and replay one walk (``kind`` "follow" or "detour"; ``pdr`` "stream" or "batch"; optionally
    a directory to ``--record`` the walk's answers in ("" for none), whether the guide runs the heading
    test, ``--heading-test``, its gate on the metres walked past the node, ``--heading-past-m``, its
    newest-metres window, ``--heading-recent-m``, and the matcher's ``--config`` overrides, key=value,...)."""
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    kind, name, seed, tune, pdr = job[:5]
    record = Path(job[5]) if len(job) > 5 and job[5] else None
    past_m = float(job[7]) if len(job) > 7 else 0.0
    recent_m = float(job[8]) if len(job) > 8 else 0.0
    on = len(job) > 6 and bool(job[6])
    overrides = tuple(job)[9:]
    match_cfg = _match_config(str(overrides[0])) if overrides else None
    guide_cfg = _guide_config(on, past_m, recent_m)
    net = _net(name)
    rng = np.random.default_rng([seed, 0x6775_6964])
    if kind == "follow":
        planned = _shortest(net, rng, 300.0, 500.0)
        walked, leave_i = planned, None
    else:
        for _ in range(50):
            planned = _shortest(net, rng, 400.0, 700.0)
            got = _detour(net, planned, rng)
            if got is not None:
                break
        else:
            raise NavpdrError(f"no detour found for seed {seed}")
        walked, leave_i = got
    cfg = SimConfig(seed=seed, attitude=ATTITUDES[seed % 3], gnss_until_s=GNSS_UNTIL_S)  # type: ignore[arg-type]
    sim = simulate(net, cfg, route=route_from_nodes(net, walked), map_name=name)
    dest = planned[-1]
    la, lo = net.to_latlon(net.node_xy[[dest]])
    live = _Recorder("eval", net, (float(la[0]), float(lo[0])), keep=tune or record is not None,
                     config=match_cfg, guide_config=guide_cfg)  # fmt: skip
    if pdr == "batch":
        live.pdr = _BatchPdr(sim.walk, net, live.cfg)  # type: ignore[assignment]
    batch_end = replay(live, sim.walk)
    out = Outcome(kind, name, seed, attitude=cfg.attitude)
    walked_edges = [int(e) for e in sim.route.edges]
    out = _score(out, live, batch_end, sim.truth, net, walked_edges, leave_i, tune)
    if record is not None:
        _record(record, out, live, sim.truth, leave_i, walked_edges, net)
    return out


def _guide_config(heading_test: bool, past_m: float, recent_m: float) -> GuideConfig | None:
    """The live session's GuideConfig: the heading test with its gate ``past_m`` and window ``recent_m`` when
    ``heading_test``, else the guide without it; None for the default guide."""
    fields: dict[str, Any] = dict(NO_HEADING_TEST)
    if heading_test:
        fields.update(off_route_heading_test=True, off_route_heading_past_m=past_m,
                      off_route_heading_recent_m=recent_m)  # fmt: skip
    cfg = GuideConfig(**fields)
    return None if cfg == GuideConfig() else cfg


def _match_config(overrides: str) -> MatchConfig | None:
    """The live session's MatchConfig with ``--config`` overrides (key=value,...); None for "" (its default)."""
    from bench._config import parse_config

    return MatchConfig().updated(**parse_config(overrides)) if overrides else None


def _score(o: Outcome, live: _Recorder, batch_end: list[float], truth: Any, net: WalkNetwork,
           walked_edges: list[int], leave_i: int | None, tune: bool = True) -> Outcome:  # fmt: skip
    steps = truth.steps
    t_leave = math.inf
    if leave_i is not None:  # the first true step on an edge the route to the detour node did not walk
        on = {int(e) for e in walked_edges[:leave_i]}
        t_leave = next(float(s.t) for s in steps if int(s.edge) not in on)
    alarms = [(t, b) for (t, _, off), b in zip(live.answers, batch_end, strict=True) if off]
    o.false_alarms = sum(1 for t, _ in alarms if t < t_leave)
    _errors(o, live, steps, net, t_leave)
    if tune:
        _tune(o, live, net, steps, t_leave)
    o.reroutes = live.guide.reroutes if live.guide is not None else 0
    later = [(t, b) for t, b in alarms if t >= t_leave]
    if leave_i is not None and later:
        t_a, t_b = later[0]
        o.delay_steps = sum(1 for s in steps if t_leave <= float(s.t) <= t_a + 1e-9)
        o.delay_batch_steps = sum(1 for s in steps if t_leave <= float(s.t) <= t_b + 1e-9)
    if live.guide is None:
        return o
    route_nodes = set(live.guide.route.nodes) if o.reroutes == 0 else None
    o.reached, o.early, o.before_guidance, misses = _announced(live.answers, route_nodes, truth, net, t_leave)
    o.late_nodes = [m["node"] for m in misses]
    if live.first_route is not None:
        o.misses = [_classify(m, live, live.first_route, alarms, net) for m in misses]
    if tune:
        _tune_announce(o, live, truth, net, t_leave)
    return o


def _announced(answers: list[tuple[float, dict[str, Any] | None, bool]], route_nodes: set[int] | None, truth: Any,
               net: WalkNetwork, t_leave: float) -> tuple[int, int, int, list[dict[str, Any]]]:  # fmt: skip
    """(instructions reached, of them named by an answer before the walker reached the node, reached before the
    first answer, the misses: ``{node, index, t}``). An instruction is named by ``next`` or by its ``then``."""
    first = answers[0][0] if answers else math.inf
    named: dict[int, float] = {}
    for t, nxt, _ in answers:
        if nxt is not None and nxt.get("node") is not None:
            named.setdefault(int(nxt["node"]), t)
            then = nxt.get("then")
            if then is not None:
                named.setdefault(int(then["node"]), t)
    ids = net.node_ids
    reached = early = before = 0
    misses: list[dict[str, Any]] = []
    for d in truth.decisions:
        if float(d.t) >= t_leave:
            break
        idx = int(np.flatnonzero(ids == int(d.node))[0])
        if route_nodes is not None and idx not in route_nodes:
            continue
        if float(d.t) < first:
            before += 1
            continue
        reached += 1
        if named.get(int(d.node), math.inf) < float(d.t):
            early += 1
        else:
            misses.append({"node": int(d.node), "index": idx, "t": float(d.t),
                           "named_after_s": named.get(int(d.node), math.inf) - float(d.t)})  # fmt: skip
    return reached, early, before, misses


#: A missed instruction this close (metres along the route) to the one before it counts as "close".
CLOSE_M = 10.0


def _classify(miss: dict[str, Any], live: _Recorder, route: Route, alarms: list[tuple[float, float]],
              net: WalkNetwork) -> dict[str, Any]:  # fmt: skip
    """Why an instruction was announced late: ``replan`` (an off_route re-plan before the node), ``lost`` (the
    answers were > 10 m off the node when the walker reached it), ``close`` (within CLOSE_M of the previous
    instruction), ``lag`` (named, but only after the walker reached the node), ``never``. With the gap to the
    previous instruction (m), the answer's distance from the node (m) and how late it was named (s)."""
    t = miss["t"]
    gap = math.nan
    dist = {ins.node: ins.distance_m for ins in route.instructions}
    if miss["node"] in dist:
        prev = [ins.distance_m for ins in route.instructions if ins.distance_m < dist[miss["node"]]]
        gap = dist[miss["node"]] - (prev[-1] if prev else 0.0)
    near = [(abs(tt - t), la, lo) for tt, la, lo in live.where if tt <= t + 1e-9]
    off_m = math.nan
    if near:
        _, la, lo = min(near)
        xy = net.from_latlon([la], [lo])[0]
        off_m = float(np.hypot(*(xy - net.node_xy[miss["index"]])))
    if any(ta < t for ta, _ in alarms):
        kind = "replan"
    elif off_m > 10.0:
        kind = "lost"
    elif gap <= CLOSE_M:
        kind = "close"
    elif math.isfinite(miss["named_after_s"]):
        kind = "lag"
    else:
        kind = "never"
    return {**miss, "kind": kind, "gap_m": round(gap, 1), "answer_off_m": round(off_m, 1)}


#: --tune-announce: (then_within_m, announce_ahead_s, the matcher's lag counted) tried on the recorded answers.
ANNOUNCE_GRID = [(w, a, lag) for lag in (False, True) for w in (0.0, 10.0, 20.0, 30.0) for a in (0.0, 1.0, 2.0)]


def _tune_announce(o: Outcome, live: _Recorder, truth: Any, net: WalkNetwork, t_leave: float) -> None:
    """For each ANNOUNCE_GRID setting, (reached, announced before) from a guide replaying the recorded answers."""
    if live.first_route is None or not live.keep:
        return
    for within, ahead, lag in ANNOUNCE_GRID:
        guide = Guide(net, live.first_route, replace(live.guide_cfg, then_within_m=within, announce_ahead_s=ahead))
        answers = []
        steps = np.array(live.steps_pushed, dtype=np.float64).reshape(-1, 3)
        for t, e, off, sup, post, lead, speed, mark in live.kept:
            g = guide.update(e, off, sup, post, lead if lag else 0.0, speed, heading_of(steps, mark))
            answers.append((t, g.next, g.off_route))
        nodes = set(guide.route.nodes) if guide.reroutes == 0 else None
        reached, early, _, _ = _announced(answers, nodes, truth, net, t_leave)
        o.tune_announce[f"{within:g}/{ahead:g}/{int(lag)}"] = (reached, early)


def _errors(o: Outcome, live: _Recorder, steps: Any, net: WalkNetwork, t_leave: float) -> None:
    """The matcher's position error at each answer (against the true step nearest in time), before t_leave."""
    rows = [(t, la, lo) for t, la, lo in live.where if t < t_leave]
    if not rows:
        return
    ts = np.array([float(s.t) for s in steps])
    txy = net.from_latlon([float(s.lat) for s in steps], [float(s.lon) for s in steps])
    t, la, lo = (np.array(c) for c in zip(*rows, strict=True))
    k = np.clip(np.searchsorted(ts, t), 0, len(ts) - 1)
    err = np.hypot(*(net.from_latlon(la, lo) - txy[k]).T)
    o.err_p50_m, o.err_p95_m = float(np.percentile(err, 50)), float(np.percentile(err, 95))
    o.within_10m = float(np.mean(err <= 10.0))


# ------------------------------------------------------------------------------------------------ report
def _pct(a: int, b: int) -> str:
    return f"{100 * a / b:.1f} %" if b else "-"


def report(rows: list[Outcome]) -> None:
    """The totals per kind, and overall."""
    fol = [o for o in rows if o.kind == "follow"]
    det = [o for o in rows if o.kind == "detour"]
    reached = sum(o.reached for o in rows)
    early = sum(o.early for o in rows)
    print(f"announced before the node: {early} of {reached} instructions reached ({_pct(early, reached)}); "
          f"{sum(o.before_guidance for o in rows)} more reached before the first guidance answer")  # fmt: skip
    tracked = [o for o in fol if o.err_p95_m <= 10.0]
    tclean = sum(1 for o in tracked if o.false_alarms == 0)
    clean = sum(1 for o in fol if o.false_alarms == 0)
    print(f"followed walks: {len(fol)}, no false off_route on {clean} ({_pct(clean, len(fol))}); "
          f"false alarms {sum(o.false_alarms for o in fol)}")  # fmt: skip
    print(
        f"  of them, walks the live matcher tracked (answers' p95 error <= 10 m): {len(tracked)}, no false "
        f"off_route on {tclean} ({_pct(tclean, len(tracked))})"
    )
    d = sorted(o.delay_steps for o in det if o.delay_steps is not None)
    db = sorted(o.delay_batch_steps for o in det if o.delay_batch_steps is not None)
    pre = sum(1 for o in det if o.false_alarms)
    dt = [o for o in det if o.err_p95_m <= 10.0]
    dtd = [o.delay_steps for o in dt if o.delay_steps is not None and not o.false_alarms]
    print(f"detour walks: {len(det)}, alarm raised on {len(d)}, within 10 steps on {sum(1 for x in d if x <= 10)} "
          f"({_pct(sum(1 for x in d if x <= 10), len(det))}); a false alarm before the detour on {pre}")  # fmt: skip
    print(
        f"  of them, tracked by the live matcher to the detour: {len(dt)}, alarmed within 10 steps (and no false "
        f"alarm before) on {sum(1 for x in dtd if x <= 10)} (delays {sorted(dtd)})"
    )
    for att in ATTITUDES:
        sub = [o for o in rows if o.attitude == att and math.isfinite(o.err_p50_m)]
        if sub:
            print(f"  matcher vs truth before any detour, {att} ({len(sub)} walks): median walk p50 "
                  f"{np.median([o.err_p50_m for o in sub]):.1f} m, p95 {np.median([o.err_p95_m for o in sub]):.1f} m; "
                  f"walks with every answer within 10 m {sum(1 for o in sub if o.within_10m == 1.0)}")  # fmt: skip
    if d:
        q = np.percentile(d, [50, 90, 100])
        qb = np.percentile(db, [50, 90, 100])
        print(f"  delay in true steps from leaving to the alarm: p50 {q[0]:.0f}, p90 {q[1]:.0f}, max {q[2]:.0f} "
              f"(to the end of its 1 s batch: p50 {qb[0]:.0f}, p90 {qb[1]:.0f}, max {qb[2]:.0f}); "
              f"all: {d}")  # fmt: skip


def report_maps(rows: list[Outcome], maps: Sequence[str]) -> None:
    """Print the report of each map of ``maps``, then of all of ``rows``, then the late instructions by kind."""
    for m in maps:
        print(f"-- {m}")
        report([o for o in rows if o.map == m])
    print("-- all maps")
    report(rows)
    report_misses(rows)


def report_misses(rows: list[Outcome]) -> None:
    """The late instructions by kind (see _classify)."""
    ms = [m for o in rows for m in o.misses]
    kinds = ("replan", "lost", "close", "lag", "never")
    counts = {k: sum(1 for m in ms if m["kind"] == k) for k in kinds}
    print(f"  late instructions by kind: {', '.join(f'{k} {v}' for k, v in counts.items())} "
          f"(replan: a false off_route re-plan before; lost: the answer > 10 m from the node; close: within "
          f"{CLOSE_M:g} m of the previous instruction; lag: named only after the walker reached it)")  # fmt: skip
    lag = sorted(round(m["named_after_s"], 1) for m in ms if m["kind"] == "lag")
    if lag:
        print(f"  lag: named this many seconds after the walker reached the node: p50 {np.median(lag):.1f}, all {lag}")


def report_tune_announce(rows: list[Outcome]) -> None:
    """Per ANNOUNCE_GRID setting: instructions announced before their node, on the recorded answers."""
    print("then_within_m / announce_ahead_s / matcher lag counted: announced before the node (recorded answers)")
    for key in rows[0].tune_announce if rows else []:
        reached = sum(o.tune_announce[key][0] for o in rows if key in o.tune_announce)
        early = sum(o.tune_announce[key][1] for o in rows if key in o.tune_announce)
        print(f"  {key:<10} {early}/{reached} ({_pct(early, reached)})")


def report_tune(rows: list[Outcome]) -> None:
    """Per TUNE_GRID setting: followed walks without a false alarm, detours caught within 10 steps."""
    fol = [o for o in rows if o.kind == "follow"]
    det = [o for o in rows if o.kind == "detour"]
    print(
        "grace m / steps / mass / settle steps: followed walks without a false alarm; detours alarmed within "
        "10 steps, median delay"
    )
    for key in rows[0].tune if rows else []:
        clean = sum(1 for o in fol if o.tune.get(key) == "none")
        d = [int(o.tune[key]) for o in det if o.tune.get(key, "none") not in ("none", "false")]
        med = f"{np.median(d):.0f}" if d else "-"
        print(f"  {key:<12} {clean}/{len(fol)}  {sum(1 for x in d if x <= 10)}/{len(det)}  {med}")


def _independent(data: Path, heading_test: bool = True) -> None:
    """The old check on the independent simulator's walks (their routes are not shortest paths): the default guide,
    or without the heading test when not ``heading_test``."""
    for w in sorted((data / "sim-independent").glob("*.csv")):
        tj = w.with_name(w.name.removesuffix(".csv") + ".truth.json")
        truth = json.loads(tj.read_text())
        net = _net(Path(str(truth["map"])).stem)
        last = truth["steps"][-1]
        cfg = None if heading_test else GuideConfig(**NO_HEADING_TEST)
        live = _Recorder("eval", net, (float(last["lat"]), float(last["lon"])), guide_config=cfg)
        for seq, body in enumerate(split_batches(w.read_text())):
            live.feed(seq, parse_batch(body))
        alarms = [t for t, _, off in live.answers if off]
        print(f"{w.name:<26} off_route alarms {len(alarms):2d}, first at {alarms[0] if alarms else '-'} s")


def _report_json(path: Path, walks: int, detours: int, seed: int) -> None:
    """The reports of the walks in ``path`` (a --json file) that a run with ``walks``, ``detours`` and ``seed``
    would have made (walk i < walks, detour i < detours on every map)."""
    rows = []
    for d in json.loads(path.read_text()):
        o = Outcome(**d)
        i = o.seed - SEED_BASE[o.map] - 1000 * seed - (500 if o.kind == "detour" else 0)
        if 0 <= i < (walks if o.kind == "follow" else detours):
            rows.append(o)
    print(
        f"from {path}: {len(rows)} walks (the first {walks} followed + {detours} detour walks per map of --seed {seed})"
    )
    report_maps(rows, MAPS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, default=40, help="followed walks per map")
    ap.add_argument("--detours", type=int, default=20, help="detour walks per map")
    ap.add_argument("--seed", type=int, default=0, help="which set (0 reports; 1 chose the constants)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--map", action="append", choices=MAPS, help="only these maps (default: all three)")
    ap.add_argument("--tune", action="store_true", help="also try TUNE_GRID's guide settings (to the first alarm)")
    ap.add_argument("--json", type=Path, help="write every walk's outcome here")
    ap.add_argument("--record", type=Path, help="pickle each walk's answers and truth into this directory "
                    "(for bench.offroute_eval)")  # fmt: skip
    ap.add_argument("--pdr", choices=("stream", "batch"), default="stream",
                    help="the live session's PDR: its stream PDR, or the batch fusion PDR's steps")  # fmt: skip
    ap.add_argument("--heading-test", action=argparse.BooleanOptionalAction, default=True,
                    help="the guide runs the PDR heading test (GuideConfig.off_route_heading_test; on by default "
                    "since i21n; --no-heading-test: the off-route hypothesis test alone)")  # fmt: skip
    ap.add_argument("--heading-past-m", type=float, default=GuideConfig().off_route_heading_past_m, metavar="M",
                    help="with the heading test: its gate on the metres walked past the route node "
                    "(GuideConfig.off_route_heading_past_m; 0: none)")  # fmt: skip
    ap.add_argument("--heading-recent-m", type=float, default=GuideConfig().off_route_heading_recent_m, metavar="M",
                    help="with the heading test: the mean heading over the newest M metres of steps only "
                    "(GuideConfig.off_route_heading_recent_m; 0: all since the mark)")  # fmt: skip
    ap.add_argument("--config", default="", help="MatchConfig overrides of the live matcher: key=value,key=value")
    ap.add_argument("--independent", action="store_true", help="the old check on ../shared/data/sim-independent")
    ap.add_argument("--report", type=Path, help="only report the walks of a --json file (no simulation), e.g. "
                    "the first --walks / --detours per map of a larger run: the walks a smaller run makes")  # fmt: skip
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    args = ap.parse_args()
    if args.independent:
        _independent(args.data, args.heading_test)
        return
    if args.report is not None:
        _report_json(args.report, args.walks, args.detours, args.seed)
        return
    if not (0 <= args.walks <= 500 and 0 <= args.detours <= 500 and 1 <= args.jobs <= 8):
        raise SystemExit("bench.guidance_eval: keep it bounded: walks, detours 0..500 per map, jobs 1..8")
    maps = args.map or list(MAPS)
    rec = ("" if args.record is None else str(args.record), args.heading_test, args.heading_past_m,
           args.heading_recent_m, args.config)  # fmt: skip
    jobs = [(k, m, SEED_BASE[m] + 1000 * args.seed + off + i, args.tune, args.pdr, *rec) for m in maps
            for k, n, off in (("follow", args.walks, 0), ("detour", args.detours, 500)) for i in range(n)]  # fmt: skip
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()  # fmt: skip
    print(f"guidance on simulated shortest-route walks: maps {', '.join(maps)}, {args.walks} followed + "
          f"{args.detours} detour walks per map, set --seed {args.seed}, --pdr {args.pdr}, "
          f"heading test {'on' if args.heading_test else 'off'}"
          f"{f', past_m {args.heading_past_m:g}' if args.heading_test and args.heading_past_m else ''}"
          f"{f', recent_m {args.heading_recent_m:g}' if args.heading_test and args.heading_recent_m else ''}, "
          f"{f'matcher --config {args.config}, ' if args.config else ''}commit {commit}")  # fmt: skip
    with ProcessPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(run_walk, jobs))
    report_maps(rows, maps)
    if args.tune:
        report_tune(rows)
        report_tune_announce(rows)
    if args.json:
        args.json.write_text(json.dumps([asdict(o) for o in rows], indent=1))


if __name__ == "__main__":
    main()
