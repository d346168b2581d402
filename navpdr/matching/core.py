"""The matching core that offline matching (:func:`navpdr.matching.match.match_track`) and the online session
(:class:`navpdr.matching.online.MatchSession`) share: the steps fed to the filter, a filter run, the rule that
picks the run to answer from, what a turn decision is, and the assembly of a :class:`MatchResult`.

Both matchers feed the same :class:`StepFeed` (a step's filter update waits until the ``n_ahead`` headings
its look-ahead averages have arrived, or the walk has ended) into :class:`FilterRun` objects, so run r's
particles are the same, row for row, offline and online; they differ only in the hindsight they decode
with (the whole walk offline, ``lag_steps`` online).

Frames and units: positions in the network's local frame (metres east/north); headings and bearings degrees
clockwise from north; times seconds (walk time base); evidence = mean over the steps of the log of the
weighted mean likelihood (dimensionless, ≤ 0 for a walk the graph explains, see :mod:`filter`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from navpdr.matching._path import Crossing, circular_mean_deg, path_segments, start_heading, turn_angle_deg
from navpdr.matching.config import MatchConfig
from navpdr.matching.filter import History, ParticleFilter, cadence_deviation_hz
from navpdr.matching.graph import MatchGraph
from navpdr.matching.network import MatchNetwork
from navpdr.matching.pauses import unseen_walk_m
from navpdr.matching.result import MatchResult, PathSegment, TurnDecision
from navpdr.matching.text import cardinal
from navpdr.navigation.turns import classify_turn
from navpdr.track import Track

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A step is "unexplained" when its log mean likelihood is below log(this × ``offgraph_floor``).
LOST_FLOOR_FACTOR = 3.0


# ------------------------------------------------------------------------------------------ the steps
@dataclass(frozen=True)
class StepInput:
    """What the filter update of one step needs: time (s), PDR length (m) and heading (degrees), the
    look-ahead heading (circular mean of this and the next headings, degrees) that chooses exits at nodes,
    an optional GNSS fix (network frame metres, standard deviation m; ``fix_xy`` None: none), whether
    the walker stood still after the step, and the metres (PDR scale) they may have walked unseen before it
    (a pause of the phone's sensors, :func:`navpdr.matching.pauses.unseen_walk_m`)."""

    t_s: float
    length_m: float
    heading_deg: float
    ahead_deg: float
    fix_xy: FloatArray | None
    fix_sigma_m: float
    pause: bool
    unseen_m: float = 0.0

    def step(self, pf: ParticleFilter) -> tuple[IntArray, float]:
        """Advance ``pf`` by this step: (parent indices, log mean likelihood), as :meth:`ParticleFilter.step`."""
        return pf.step(
            self.length_m, self.heading_deg, self.ahead_deg, self.fix_xy, self.fix_sigma_m, t_s=self.t_s,
            pause=self.pause, unseen_m=self.unseen_m,
        )  # fmt: skip


class StepFeed:
    """The PDR steps pushed so far, handed out as :class:`StepInput` once each one's look-ahead is complete.

    ``n_ahead`` headings (this step's and the next ones) make a step's look-ahead; at the end of the walk
    (``final``) the last steps use the fewer that exist. A pause after step k shows as step k + 1 arriving
    more than ``pause_min_s`` later (not counting a pause of the sensors before it, ``unseen_s``), so it is
    known when the next step is (or, for the last step, never).
    """

    def __init__(self, n_ahead: int, pause_min_s: float) -> None:
        self.n_ahead = int(n_ahead)
        self.pause_min_s = float(pause_min_s)
        self.t_s: list[float] = []
        self.length_m: list[float] = []
        self.heading_deg: list[float] = []
        self.fix: list[tuple[FloatArray, float] | None] = []
        self.unseen_s: list[float] = []
        self.unseen_m: list[float] = []
        self._sin: list[float] = [0.0]  # running sums of sin/cos of the headings (row k: steps before k)
        self._cos: list[float] = [0.0]
        self.handed = 0  # steps handed out so far

    def __len__(self) -> int:
        return len(self.t_s)

    def push(
        self,
        t_s: float,
        length_m: float,
        heading_deg: float,
        fix: tuple[FloatArray, float] | None,
        unseen_s: float = 0.0,
    ) -> None:
        """Add one step (heading wrapped to 0..360); ``fix`` (xy metres, sigma m) or None; ``unseen_s`` the
        seconds the phone's sensors paused since the step before (:func:`navpdr.matching.pauses.unseen_s`)."""
        h = float(heading_deg) % 360.0
        self.unseen_s.append(max(float(unseen_s), 0.0))
        self.unseen_m.append(unseen_walk_m(self.unseen_s[-1], self.t_s, self.length_m))
        self.t_s.append(float(t_s))
        self.length_m.append(float(length_m))
        self.heading_deg.append(h)
        self.fix.append(fix)
        r = math.radians(h)
        self._sin.append(self._sin[-1] + math.sin(r))
        self._cos.append(self._cos[-1] + math.cos(r))

    def ready(self, final: bool) -> bool:
        """Whether the next step can be handed out (its look-ahead has arrived, or the walk has ended)."""
        k = self.handed
        return k < len(self.t_s) and (final or k + self.n_ahead <= len(self.t_s))

    def next_input(self) -> StepInput:
        """The next step's :class:`StepInput` (call only when :meth:`ready`)."""
        k = self.handed
        j = min(k + self.n_ahead, len(self.t_s))
        ahead = float(
            circular_mean_deg(np.array([self._sin[j] - self._sin[k]]), np.array([self._cos[j] - self._cos[k]]))[0]
        )
        pause = k + 1 < len(self.t_s) and self.t_s[k + 1] - self.t_s[k] - self.unseen_s[k + 1] > self.pause_min_s
        fix = self.fix[k]
        self.handed += 1
        return StepInput(
            self.t_s[k],
            self.length_m[k],
            self.heading_deg[k],
            ahead,
            None if fix is None else fix[0],
            math.nan if fix is None else fix[1],
            bool(pause),
            self.unseen_m[k],
        )


# ------------------------------------------------------------------------------------------ a filter run
@dataclass(frozen=True)
class FilterStart:
    """Where every run starts: ``xy`` network frame metres, accuracy ``acc_m`` (nan: unknown) and the
    centre of the step-scale prior (true / PDR step length)."""

    xy: FloatArray
    acc_m: float
    scale_centre: float


class FilterRun:
    """One filter run (configuration ``config``, already :meth:`MatchConfig.for_run`) and the rows it keeps:
    all of them (``n_rows`` = steps + 1, offline) or a ring of the last ``n_rows`` (online; row k is at
    ``k % n_rows``). Row 0 is the initial state."""

    def __init__(self, g: MatchGraph, config: MatchConfig, start: FilterStart, n_rows: int, pooled: bool) -> None:
        self.config = config
        self.pf = ParticleFilter(g, config, start.xy, start.acc_m, start.scale_centre)
        self.hist = History.empty(n_rows, config.particles.n_particles, pooled=pooled)
        self.n_rows = n_rows
        self.rows = 1  # rows filled
        self.loglik_sum = 0.0  # sum of the log mean likelihood of the steps so far (summed in step order)
        self.pf.record(self.hist, 0, np.arange(config.particles.n_particles), 0.0)

    def step(self, s: StepInput) -> None:
        """Advance the filter by one step and record its row."""
        parent, ll = s.step(self.pf)
        self.pf.record(self.hist, self.rows % self.n_rows, parent, ll)
        self.rows += 1
        self.loglik_sum += ll

    @property
    def evidence(self) -> float:
        """Mean log-likelihood per step so far (0 before the first step)."""
        return self.loglik_sum / max(self.rows - 1, 1)


# ------------------------------------------------------------------------------------------ the run rule
def rerun_wanted(run: int, best_evidence: float, cfg: MatchConfig) -> bool:
    """Whether run ``run`` (>= 1) is made, given the best evidence of the runs before it: the first
    ``min_runs`` always, more while the best so far is below ``rerun_below_loglik`` (it lost the walk)."""
    return run < cfg.runs.min_runs or best_evidence < cfg.runs.rerun_below_loglik


def choose_run(evidence: Sequence[float], cfg: MatchConfig, rule: str = "rerun") -> int:
    """The run to answer from, given each run's evidence (the runs made or running side by side).

    ``rule`` "rerun": among the runs :func:`rerun_wanted` would have made (in order, while wanted), the
    highest evidence, the last of equal ones — offline matching's choice, and the online session's on the
    evidence so far; "best": the highest evidence of all runs, the last of equal ones."""
    ev = [float(e) for e in evidence]
    if rule == "best":
        top = max(ev)
        return max(r for r, e in enumerate(ev) if e == top)
    best, top = 0, ev[0]
    for r in range(1, len(ev)):
        if not rerun_wanted(r, top, cfg):
            break
        if ev[r] >= top + _wide_margin(r, best, cfg):
            best, top = r, ev[r]
    return best


def _wide_margin(run: int, best: int, cfg: MatchConfig) -> float:
    """How much more evidence (log-likelihood per step) run ``run`` needs to replace run ``best``:
    ``runs.rerun_wide_margin`` when it has the wide step-scale prior (odd runs, :meth:`MatchConfig.for_run`)
    and ``best`` has the default one, else 0."""
    return cfg.runs.rerun_wide_margin if run % 2 == 1 and best % 2 == 0 else 0.0


def lost_floor(cfg: MatchConfig) -> float:
    """The log mean likelihood below which a step is unexplained: log(:data:`LOST_FLOOR_FACTOR` ×
    ``offgraph_floor``)."""
    return math.log(cfg.heading.offgraph_floor * LOST_FLOOR_FACTOR)


def lost_steps(loglik: FloatArray, cfg: MatchConfig) -> int:
    """Steps whose log mean likelihood says no hypothesis explained them (below :func:`lost_floor`)."""
    return int(np.sum(np.asarray(loglik) < lost_floor(cfg)))


# ------------------------------------------------------------------------------------------ decisions
def is_decision(g: MatchGraph, node: int, walked_m: float, settle_m: float) -> bool:
    """A crossing of ``node`` after ``walked_m`` metres is a turn decision: an intersection (degree >= 3)
    passed once the walk has gone ``settle_m`` metres (``Decoding.start_settle_m``: the start is not yet
    certain before, and the walker made no choice there)."""
    return node >= 0 and int(g.degree[node]) >= 3 and walked_m >= settle_m


def turn_decision(
    network: MatchNetwork, g: MatchGraph, c: Crossing, t_s: float, step: int, confidence: float
) -> TurnDecision:
    """The :class:`TurnDecision` of crossing ``c`` (row, node, from edge, from dir, onto edge, onto dir) made
    at step ``step`` (1-based) at ``t_s`` seconds, with its ``confidence`` (0..1)."""
    _row, node, fe, fd, ne, nd = c
    angle = turn_angle_deg(g, node, fe, fd, ne, nd)
    lat, lon = network.to_latlon(g.node_xy[[node]])
    labels = network.edge_label
    return TurnDecision(
        t=float(t_s),
        step=int(step),
        node=int(network.node_ids[node]),
        lat=float(lat[0]),
        lon=float(lon[0]),
        turn=classify_turn(angle),
        angle_deg=round(float(angle), 1),
        from_street=labels[fe],
        onto_street=labels[ne],
        confidence=round(float(confidence), 3),
    )


# ------------------------------------------------------------------------------------------ the result
@dataclass(frozen=True)
class DecodedWalk:
    """A decoded walk, per row k = 0..K (row 0 the start): ``edge``, ``dir`` (±1), ``offset_m`` (metres from
    the edge's u end), ``lat_deg``/``lon_deg``, ``bias_deg`` (PDR − true heading), ``scale`` (true / PDR
    step length), ``support`` (share of particle weight on the edge and direction), ``walked_m`` (metres
    walked along the path since the start); ``loglik`` (K,) the answering run's log mean likelihood per
    step; ``crossings`` the node crossings (their first field the step) and ``decisions``."""

    edge: IntArray
    dir: IntArray
    offset_m: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    bias_deg: FloatArray
    scale: FloatArray
    support: FloatArray
    walked_m: FloatArray
    loglik: FloatArray
    crossings: list[Crossing]
    decisions: list[TurnDecision]


def gait_slope(t_s: npt.ArrayLike, step_scale: FloatArray, cfg: MatchConfig) -> float | None:
    """The gait slope (relative step-length change per Hz of cadence) the per-step scales of the steps at
    times ``t_s`` (seconds) imply: the fit scale_k = s (1 + γ (f_k − ``cadence_ref_hz``)), f_k the filter's
    causal cadence; None when the cadence hardly varied (standard deviation under 0.02 Hz), there are fewer
    than 10 steps or the model is off."""
    t = np.asarray(t_s, dtype=np.float64)
    if cfg.motion.gait_init_sigma <= 0 or t.size < 10:
        return None
    x = cadence_deviation_hz(t, cfg.motion.cadence_ref_hz, cfg.motion.cadence_window_steps)
    if float(np.std(x)) < 0.02:
        return None
    slope, intercept = np.polyfit(x, np.asarray(step_scale, dtype=np.float64), 1)
    return float(slope / intercept)


def _settled_path(path: list[PathSegment], walked_m: FloatArray, t0_s: float, settle_m: float) -> list[PathSegment]:
    """``path`` without the edges left within the first ``settle_m`` metres walked (artefacts of the start's
    uncertainty, not walked): the first segment then starts on the edge after them, at step 0."""
    out = list(path)
    last = walked_m.size - 1
    while len(out) > 1 and walked_m[out[0].step_to] < settle_m and out[0].step_to < last:
        nxt = out.pop(1)
        out[0] = replace(nxt, step_from=0, t_from_s=float(t0_s))
    return out


def assemble_result(
    network: MatchNetwork,
    g: MatchGraph,
    cfg: MatchConfig,
    walk: DecodedWalk,
    t_s: FloatArray,
    t0_s: float,
    raw: Track,
    info: dict[str, object],
) -> MatchResult:
    """The :class:`MatchResult` of a decoded walk of steps at ``t_s`` (seconds; row 0 at ``t0_s``), with the
    raw PDR positions of ``raw``; ``info`` is added to the keys every result has (steps, particles, seed,
    distance_m, unexplained_steps, start_cardinal, gait_slope_per_hz)."""
    k = int(t_s.size)
    e, d, off = walk.edge, walk.dir, walk.offset_m
    labels, ids = network.edge_label, np.asarray(network.node_ids, dtype=np.int64)
    t_rows = np.concatenate([[t0_s], t_s])
    path = path_segments(g, labels, ids, t_rows, int(e[0]), int(d[0]), walk.crossings, k)
    settle_m = cfg.decoding.start_settle_m
    path = _settled_path(path, walk.walked_m, t0_s, settle_m)
    r0, travel = start_heading(g, e, d, off, walk.walked_m, settle_m)
    raw_lat, raw_lon = raw.latlon()
    scale = walk.scale[1:]
    gs = gait_slope(t_s, scale, cfg)
    common: dict[str, object] = {
        "steps": k,
        "particles": cfg.particles.n_particles,
        "seed": cfg.seed,
        "distance_m": round(float(walk.walked_m[-1]), 1),
        "unexplained_steps": lost_steps(walk.loglik, cfg),
        "start_cardinal": cardinal(float(travel)),
        "gait_slope_per_hz": None if gs is None else round(gs, 3),
    }
    return MatchResult(
        decisions=list(walk.decisions),
        path=path,
        t_s=np.asarray(t_s, dtype=np.float64).copy(),
        lat_deg=walk.lat_deg[1:],
        lon_deg=walk.lon_deg[1:],
        edge=e[1:],
        offset_m=off[1:],
        street=[labels[i] for i in e[1:].tolist()],
        edge_nodes=np.column_stack([ids[g.edge_u[e[1:]]], ids[g.edge_v[e[1:]]]]),
        bias_deg=walk.bias_deg[1:],
        step_scale=scale,
        support=walk.support[1:],
        raw_lat_deg=raw_lat,
        raw_lon_deg=raw_lon,
        start_lat_deg=float(walk.lat_deg[0]),
        start_lon_deg=float(walk.lon_deg[0]),
        start_street=labels[int(e[r0])],
        start_heading_deg=float(travel % 360.0),
        heading_bias_deg=float(np.median(walk.bias_deg[1:])),
        scale=float(np.median(scale)),
        info={**common, **info},
        distance_m=walk.walked_m[1:],
    )
