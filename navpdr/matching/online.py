"""Online map matching: a session fed one PDR step at a time, answering with a fixed lag of a few steps.

A live walker's phone (or a server serving many) cannot wait for the end of the walk. :class:`MatchSession`
runs the offline matcher's particle filter (:class:`~navpdr.matching.filter.ParticleFilter`) step by step
and reports each step once it is ``lag_steps`` steps old:

* the filter update of step k needs the mean PDR heading of steps k .. k+n−1 (``lookahead_steps`` n = 3:
  that is how exits are chosen at nodes), so it runs when step k+n−1 has arrived (a filter lag of n−1 = 2);
* the rest of the lag (``lag_steps`` − 2 = 1 by default) smooths: step j is reported from the lineage of
  the best particle ``s`` rows later, with the weighted mean offset, bias and scale over the ancestors that
  share its edge and direction (the offline genealogical smoother, with ``s`` rows of hindsight instead of
  the whole walk).

Several filter runs (``runs``, default ``MatchConfig.runs.max_runs`` within a latency budget of
:data:`ONLINE_PARTICLE_BUDGET` particles per push; seeds ``seed`` .. ``seed + runs − 1``)
run side by side from the start, and every answer comes from the run offline matching would keep, judged
on the evidence so far (mean log-likelihood per step): the best of the first ``min_runs`` runs while it
explains the walk (>= ``rerun_below_loglik``), else the best of the runs offline matching would have made
— so at the end of the walk the session reports from exactly the run ``match_track`` keeps, when it runs
as many (``choose="best"``: always the highest evidence so far). At the default 2000 particles the budget
allows three runs, the ``min_runs`` offline matching keeps the best of. With the same configuration and seed
run r's particles are identical, row for row, to the offline matcher's
(:func:`~navpdr.matching.match.run_filter` with seed ``seed + r``); only the hindsight differs. Only a
ring of the last ``s + confidence_window_steps + 2`` rows is kept per run, so memory does not grow with
the walk (besides a few floats per step for :meth:`MatchSession.result`).

Units: seconds (walk time base), metres, degrees clockwise from true north; positions WGS-84 degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import ConfigError, InputError
from navpdr.geo import LocalFrame
from navpdr.matching import _kernels as _k
from navpdr.matching import pauses
from navpdr.matching._path import Crossing, edge_head, exit_share, fixes_per_step, step_scale_centre
from navpdr.matching.confidence import (
    LOW_SUPPORT,
    PINS,
    Assessment,
    confidence_of,
    evidence_warnings,
    unheld_decision_warnings,
    unpinned_warnings,
)
from navpdr.matching.config import MatchConfig
from navpdr.matching.core import (
    DecodedWalk,
    FilterRun,
    FilterStart,
    StepFeed,
    assemble_result,
    choose_run,
    is_decision,
    lost_floor,
    turn_decision,
)
from navpdr.matching.crossings import CrossingBuilder, Stay
from navpdr.matching.filter import History
from navpdr.matching.graph import MatchGraph
from navpdr.matching.match import SpurEvidence, _spur_walked, check_coverage
from navpdr.matching.network import MatchNetwork, graph_of
from navpdr.matching.result import MatchResult, TurnDecision
from navpdr.track import Track
from navpdr.walk import Positions, Walk

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Default lag, in steps, between a step arriving and its answer (a longer one smooths over more rows, and the
#: ring of rows kept per run grows with it; a lag covering the whole walk answers everything at the end).
DEFAULT_LAG_STEPS = 3
#: Particles stepped per push, all runs together: :func:`default_runs` fits the session's runs into it (what a
#: push costs at this budget: ``bench.match_speed``, docs/benchmarks.md "Speed and the online matcher").
ONLINE_PARTICLE_BUDGET = 6000


@dataclass(frozen=True)
class OnlineStep:
    """The answer for one step, ``lag`` steps after it arrived.

    ``step`` 1-based step index and ``t_s`` its time (seconds); ``lat_deg``/``lon_deg`` matched position;
    ``edge`` WalkNetwork edge index, ``edge_nodes`` its (u, v) OSM node ids, ``offset_m`` metres from u;
    ``street`` the edge's label; ``heading_deg`` the matched walking direction (degrees from north) on the
    edge; ``support`` share of particle weight on this edge and direction; ``bias_deg``/``scale`` the
    estimated PDR heading bias (PDR − true) and step scale (true/PDR); ``decisions`` the turn decisions at
    the intersections passed during the step (usually none, sometimes one).
    """

    step: int
    t_s: float
    lat_deg: float
    lon_deg: float
    edge: int
    edge_nodes: tuple[int, int]
    offset_m: float
    street: str
    heading_deg: float
    support: float
    bias_deg: float
    scale: float
    decisions: tuple[TurnDecision, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        d = asdict(self)
        d["edge_nodes"] = list(self.edge_nodes)
        d["decisions"] = [x.to_json() for x in self.decisions]
        return d


@dataclass
class _Emitted:
    """Rows reported so far (row 0 = the start), for :meth:`MatchSession.result`."""

    edge: list[int] = field(default_factory=list)
    dir: list[int] = field(default_factory=list)
    off: list[float] = field(default_factory=list)
    bias: list[float] = field(default_factory=list)
    scale: list[float] = field(default_factory=list)
    support: list[float] = field(default_factory=list)
    lat: list[float] = field(default_factory=list)
    lon: list[float] = field(default_factory=list)
    loglik: list[float] = field(default_factory=list)
    run: list[int] = field(default_factory=list)  # the filter run each row was reported from


@dataclass(frozen=True)
class SessionPosterior:
    """A session's newest filter row (:meth:`MatchSession.posterior`): ``step``, the 1-based step of that row
    (0 before any filter step; it is ``lookahead_steps`` − 1 steps behind the last push, ahead of the
    smoothed answers), and per particle (P,) its WalkNetwork ``edge`` index, ``offset_m`` (metres from the
    edge's u end) and normalised ``weight`` (sums to 1). Arrays are copies: changing them changes nothing."""

    step: int
    edge: IntArray
    offset_m: FloatArray
    weight: FloatArray


@dataclass(frozen=True)
class OnlineReplay:
    """A track replayed through a session (:func:`match_track_online`): its ``result``, and the wall-clock
    (``latency_s``) and thread-CPU (``cpu_s``) time of every :meth:`MatchSession.push` (seconds, (K,) each)."""

    result: MatchResult
    latency_s: FloatArray
    cpu_s: FloatArray


def default_runs(cfg: MatchConfig) -> int:
    """Filter runs a session runs side by side by default: ``cfg.runs.max_runs``, fewer when that many runs of
    ``cfg.particles.n_particles`` exceed :data:`ONLINE_PARTICLE_BUDGET` particles per push (at least one)."""
    return max(1, min(cfg.runs.max_runs, ONLINE_PARTICLE_BUDGET // cfg.particles.n_particles))


class MatchSession:
    """Match a live PDR walk step by step on ``network`` (a WalkNetwork).

    ``start_lat_deg``/``start_lon_deg`` where the PDR track starts (its start fix, see
    ``PdrConfig.track_start``), reached at ``t0_s`` seconds, with accuracy ``start_acc_m`` (nan: unknown,
    ``config.particles.start_sigma_m`` is used);
    ``lag_steps`` (>= 0) steps between a step arriving and its answer (below 2 the exit choice sees fewer
    future headings than offline matching does); ``step_scale_centre`` the centre of the step-scale prior
    (None: from the median PDR step length of the first steps, as the offline matcher does over the walk);
    ``runs`` filter runs side by side (None: :func:`default_runs`: ``config.runs.max_runs`` within a latency
    budget of :data:`ONLINE_PARTICLE_BUDGET` particles per push); ``choose`` which answers: "rerun"
    (offline matching's re-run rule on the evidence so far) or "best" (the highest evidence so far).

    Feed steps with :meth:`push` (or :meth:`push_batch`); each call returns the steps that became
    ``lag_steps`` old. :meth:`finish` flushes the last ones; :meth:`result` gives everything reported as a
    :class:`MatchResult` (the same shape as offline matching).
    """

    def __init__(
        self,
        network: MatchNetwork,
        start_lat_deg: float,
        start_lon_deg: float,
        *,
        t0_s: float = 0.0,
        start_acc_m: float = float("nan"),
        config: MatchConfig | None = None,
        lag_steps: int = DEFAULT_LAG_STEPS,
        step_scale_centre: float | None = None,
        runs: int | None = None,
        choose: str = "rerun",
    ) -> None:
        if choose not in ("rerun", "best"):
            raise ConfigError(f"online choose must be 'rerun' or 'best', got {choose!r}")
        if not (isinstance(lag_steps, int) and lag_steps >= 0):
            raise ConfigError(f"online lag must be a whole number of steps >= 0, got {lag_steps!r}")
        if step_scale_centre is not None and not (math.isfinite(step_scale_centre) and step_scale_centre > 0):
            raise ConfigError(f"step_scale_centre must be a positive number, got {step_scale_centre!r}")
        self.network = network
        self.cfg = config or MatchConfig()
        n_runs = default_runs(self.cfg) if runs is None else runs
        if not (isinstance(n_runs, int) and n_runs >= 1):
            raise ConfigError(f"online runs must be a whole number >= 1, got {runs!r}")
        #: filter runs side by side (seeds ``seed`` .. ``seed + runs - 1``); each step is reported from the
        #: run with the highest evidence so far (the run offline matching keeps at the end of the walk)
        self.runs = n_runs
        #: which run answers: "rerun" applies offline matching's re-run rule to the evidence so far (the best
        #: of the first ``min_runs`` runs while its mean log-likelihood per step is >= ``rerun_below_loglik``,
        #: else the best of the runs offline would have made); "best" the highest evidence so far
        self.choose = choose
        self.g: MatchGraph = graph_of(network)
        self._packed = _k.pack_graph(self.g)  # the graph's flat arrays for the compiled kernels
        self.frame = LocalFrame(float(start_lat_deg), float(start_lon_deg))
        self.start_xy = network.from_latlon([float(start_lat_deg)], [float(start_lon_deg)])[0]
        self.t0_s = float(t0_s)
        self.start_acc_m = float(start_acc_m)
        self.lag_steps = lag_steps
        #: how many headings the exit choice averages (offline: ``lookahead_steps``), and the smoothing lag
        self.n_ahead = min(self.cfg.motion.lookahead_steps, lag_steps + 1)
        self.smooth_lag = lag_steps - (self.n_ahead - 1)
        self._scale_centre = step_scale_centre
        self._labels: list[str] = list(network.edge_label)
        self._ids = np.asarray(network.node_ids, dtype=np.int64)
        self._ring_rows = self.smooth_lag + self.cfg.runs.confidence_window_steps + 2
        self._runs: list[FilterRun] = []  # started once the first look-ahead is complete
        self._run = 0  # the run reported from (highest evidence at the last answer)
        self._feed = StepFeed(self.n_ahead, self.cfg.pauses.pause_min_s)  # every step pushed
        self._walked: list[float] = [0.0]  # cumulative PDR step length, metres (row k: after k steps)
        self._out = _Emitted()
        self._builder: CrossingBuilder | None = None  # the crossings of the reported rows (from row 0 on)
        self._dec: list[TurnDecision | None] = []  # per crossing of the builder: its decision, or None
        self._dec_of: list[Crossing] = []  # the crossings those are of
        self._finished = False
        self._lost_floor = lost_floor(self.cfg)
        #: reported rows (after row 0) with support under LOW_SUPPORT, and with a log mean likelihood that no
        #: hypothesis explains (as offline's ``unexplained_steps``), for :meth:`assessment`
        self._low_support = 0
        self._unexplained = 0
        self._support_sum = 0.0
        self._last_fix_step = 0  # the last step pushed with an accepted GNSS fix (0: none)

    # ------------------------------------------------------------------------------------- feeding
    def __len__(self) -> int:
        """Steps pushed so far."""
        return len(self._feed)

    @property
    def reported(self) -> int:
        """Steps answered so far."""
        return max(len(self._out.edge) - 1, 0)

    def push(
        self,
        t_s: float,
        step_length_m: float,
        heading_deg: float,
        fix_lat_deg: float | None = None,
        fix_lon_deg: float | None = None,
        fix_acc_m: float | None = None,
        unseen_s: float = 0.0,
    ) -> list[OnlineStep]:
        """Add one PDR step (time s, length m, heading degrees from north) and, optionally, the latest GNSS
        fix received since the previous step (degrees, accuracy m; used while the accuracy is good) and the
        seconds the phone's sensors paused since the previous step (the walker may have walked on unseen,
        :func:`navpdr.matching.pauses.unseen_s`); return the steps that became ``lag_steps`` old (usually one)."""
        if self._finished:
            raise InputError("this match session is finished; start a new MatchSession for a new walk")
        t, length, heading = float(t_s), float(step_length_m), float(heading_deg)
        times = self._feed.t_s
        if not (math.isfinite(t) and math.isfinite(length) and math.isfinite(heading)) or length < 0:
            raise InputError(f"step {len(times) + 1}: time, length and heading must be finite, length >= 0")
        if times and t <= times[-1]:
            raise InputError(f"step {len(times) + 1}: time {t!r} s is not after the previous step's {times[-1]!r} s")
        fix = self._accept_fix(t, fix_lat_deg, fix_lon_deg, fix_acc_m)
        self._feed.push(t, length, heading, fix, unseen_s)
        self._walked.append(self._walked[-1] + length)
        if fix is not None:
            self._last_fix_step = len(self._feed)
        return self._advance(final=False)

    def push_batch(
        self,
        t_s: Sequence[float] | FloatArray,
        step_length_m: Sequence[float] | FloatArray,
        heading_deg: Sequence[float] | FloatArray,
    ) -> list[OnlineStep]:
        """Add several steps at once (no GNSS); the steps answered meanwhile."""
        out: list[OnlineStep] = []
        for t, length, h in zip(t_s, step_length_m, heading_deg, strict=True):
            out.extend(self.push(float(t), float(length), float(h)))
        return out

    def finish(self) -> list[OnlineStep]:
        """The walk has ended: answer the remaining steps (with the hindsight that is left)."""
        if self._finished:
            return []
        if not len(self._feed):
            raise InputError("no steps were pushed: nothing to match (was walking detected?)")
        out = self._advance(final=True)
        self._finished = True
        return out

    # ------------------------------------------------------------------------------------- internals
    def _accept_fix(
        self, t_s: float, lat: float | None, lon: float | None, acc: float | None
    ) -> tuple[FloatArray, float] | None:
        if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
            return None
        a = float(acc) if acc is not None and math.isfinite(acc) else self.cfg.gnss.gnss_default_acc_m
        if a > self.cfg.gnss.gnss_max_acc_m or t_s <= self.t0_s:
            return None
        xy = np.asarray(self.network.from_latlon([float(lat)], [float(lon)])[0], dtype=np.float64)
        return xy, max(a, self.cfg.gnss.gnss_min_sigma_m)

    @property
    def _ring(self) -> History:
        """The ring of recent rows of the run being reported from."""
        return self._runs[self._run].hist

    @property
    def _rows(self) -> int:
        """Filter rows filled (row 0 = the initial state; 0 before the runs have started)."""
        return self._runs[0].rows if self._runs else 0

    def _start_runs(self) -> list[FilterRun]:
        centre = self._scale_centre
        if centre is None:  # as the offline matcher, over the steps known when the filter starts
            centre = step_scale_centre(self._feed.length_m, self.cfg)
        start = FilterStart(self.start_xy, self.start_acc_m, centre)
        return [FilterRun(self.g, self.cfg.for_run(r), start, self._ring_rows, pooled=False) for r in range(self.runs)]

    def _advance(self, final: bool) -> list[OnlineStep]:
        if not self._runs:
            if not final and len(self._feed) < self.n_ahead:
                return []
            self._runs = self._start_runs()
        out: list[OnlineStep] = []
        # filter updates whose look-ahead is complete (all of them at the end of the walk)
        while self._feed.ready(final):
            step = self._feed.next_input()
            for run in self._runs:
                run.step(step)
            # report the rows that now have their smoothing lag behind them
            while len(self._out.edge) + self.smooth_lag < self._rows:
                out.extend(self._emit(len(self._out.edge), self._rows - 1))
        if final:
            while len(self._out.edge) < self._rows:
                out.extend(self._emit(len(self._out.edge), self._rows - 1))
        return out

    def _row(self, k: int) -> int:
        return k % self._ring_rows

    def _emit(self, j: int, top: int) -> list[OnlineStep]:
        """Report row ``j`` from the particles at row ``top`` (>= j) of the run with the best evidence.

        The particle arithmetic (ancestors, the key to report, the heaviest particle of it and its edge's
        particles) is one compiled pass (:func:`navpdr.matching._kernels.answer_row`); the sums stay numpy's
        (``np.sum``'s pairwise order, ``np.dot``), so every value is what the numpy form gave."""
        self._run = self._choose_run()
        h, g, out = self._ring, self.g, self._out
        rj, rt = self._row(j), self._row(top)
        w = h.weight[rt].astype(np.float64)
        rows_up = np.array([self._row(k) for k in range(top, j, -1)], dtype=np.int64)
        last_e, last_d = (out.edge[-1], out.dir[-1]) if out.edge else (-1, 0)
        anc, same, ws, off_g, bias_g, scale_g, best, e, d, via = _k.answer_row(
            h.parent, h.edge, h.dir, h.via, h.off_m, h.bias_deg, h.scale, w, rows_up, rj, g.adj_edge, g.adj_dir,
            g.edge_u, g.edge_v, last_e, last_d, self.cfg.decoding.keep_share, 2 * g.n_edges,
        )  # fmt: skip
        tot = float(ws.sum())
        if tot <= 0:
            ws, tot = (anc == best).astype(np.float64), float(np.sum(anc == best))
        off = float(np.dot(ws, off_g)) / tot
        bias = float(np.dot(ws, bias_g)) / tot
        scale = float(np.dot(ws, scale_g)) / tot
        support = float(w[same].sum())
        x, y, seg = _k.point_seg(*self._packed, e, off)
        lat, lon = self.network.to_latlon(np.array([[x, y]]))
        decisions: list[TurnDecision] = []
        if j == 0:
            self._builder = CrossingBuilder(self.network, g, e, d, off, self._spur_walked, self.cfg.decoding)
        else:
            decisions = self._crossings(j, top, e, d, off, via)
        out.edge.append(e)
        out.dir.append(d)
        out.off.append(off)
        out.bias.append(bias)
        out.scale.append(scale)
        out.support.append(support)
        out.lat.append(float(lat[0]))
        out.lon.append(float(lon[0]))
        out.loglik.append(float(h.loglik[rj]))
        out.run.append(self._run)
        if j == 0:
            return []
        self._low_support += support < LOW_SUPPORT
        self._unexplained += out.loglik[-1] < self._lost_floor
        self._support_sum += support
        travel = float(g.seg_bearing_deg[seg]) + (180.0 if d < 0 else 0.0)  # g.bearing at (e, off)
        u, v = int(g.edge_u[e]), int(g.edge_v[e])
        return [
            OnlineStep(
                step=j,
                t_s=self._feed.t_s[j - 1],
                lat_deg=float(lat[0]),
                lon_deg=float(lon[0]),
                edge=e,
                edge_nodes=(int(self._ids[u]), int(self._ids[v])),
                offset_m=round(off, 3),
                street=self._labels[e],
                heading_deg=round(travel % 360.0, 1),
                support=round(support, 3),
                bias_deg=round(bias, 2),
                scale=round(scale, 4),
                decisions=tuple(decisions),
            )
        ]

    def _choose_run(self) -> int:
        """The run to answer from: offline matching's rule (:func:`choose_run`) on the evidence so far."""
        return choose_run([run.evidence for run in self._runs], self.cfg, self.choose)

    def _crossings(self, j: int, top: int, e: int, d: int, off: float, via: int) -> list[TurnDecision]:
        """Feed reported row ``j`` to the crossings builder (offline's, :mod:`~navpdr.matching.crossings`);
        the decisions among the crossings it added or revised. Those it revised away (a premature crossing
        undone, an exit revised, a spur cut) leave :meth:`result`'s decisions; a kept one keeps its own."""
        b = self._builder
        assert b is not None
        lo = b.feed(j, e, d, off, via)
        old = dict(zip(self._dec_of[lo:], self._dec[lo:], strict=True))
        fresh: list[TurnDecision] = []
        decs: list[TurnDecision | None] = []
        for c in b.crossings[lo:]:
            x = old[c] if c in old else self._decision(c, top)
            if x is not None and c not in old:
                fresh.append(x)
            decs.append(x)
        self._dec_of[lo:] = b.crossings[lo:]
        self._dec[lo:] = decs
        return fresh

    def _spur_walked(self, out_stay: Stay, back_stay: Stay, after: Stay) -> bool:
        """The crossings builder's judge of a short out-and-back to its edge's far node, as offline's
        (:func:`~navpdr.matching.match._spur_walked`: the PDR's headings explain it walked better than cut),
        on the rows reported so far (their edge, direction, offset in metres and heading bias in degrees) and
        the PDR headings of their steps (degrees from north; row 0, the start, has none)."""
        if back_stay.edge != out_stay.edge or back_stay.dir != -out_stay.dir:
            return False  # no out-and-back on one edge: the builder cuts nothing whatever this says
        b, out = self._builder, self._out
        assert b is not None
        n = len(out.edge)  # the rows fed so far: those of the out and back stays are complete
        rows = np.asarray(b.stay_of_row[:n], dtype=np.int64)
        legs = [np.flatnonzero(rows == s.sid) for s in (out_stay, back_stay)]
        heading = np.concatenate([[np.nan], np.asarray(self._feed.heading_deg[: n - 1], dtype=np.float64)])
        k = self.cfg.heading.kernel()
        ev = SpurEvidence(heading, np.asarray(out.bias, dtype=np.float64), k["k_head"], k["off_floor"])
        rows_at = (np.asarray(out.edge, dtype=np.int64), np.asarray(out.dir, dtype=np.int64), np.asarray(out.off))
        return _spur_walked(self.g, ev, legs, rows_at, after)

    def _decision(self, c: Crossing, top: int) -> TurnDecision | None:
        """The turn decision of crossing ``c`` (None when it is none; as offline: a node at the start is
        none), its confidence read at row ``top``."""
        scale = self._out.scale[-1] if self._out.scale else 1.0
        settle_m = self.cfg.decoding.start_settle_m
        if not is_decision(self.g, c.node, self._walked[c.row] * scale, settle_m) or not self._incident(
            c.from_edge, c.node
        ):
            return None
        conf = self._confidence(c.row, top, c.node, c.onto_edge)
        return turn_decision(self.network, self.g, c, self._feed.t_s[c.row - 1], c.row, conf)

    def _incident(self, edge: int, node: int) -> bool:
        return bool(int(self.g.edge_u[edge]) == node or int(self.g.edge_v[edge]) == node)

    def _confidence(self, row: int, top: int, node: int, onto_edge: int) -> float:
        """As the offline decision confidence, read at row ``top``: of the weight whose ancestry passed
        ``node`` in the kept rows, the share that left it along ``onto_edge``."""
        lo = max(row - self.cfg.runs.confidence_window_steps, 1, top - self._ring_rows + 1)
        rows_down = [self._row(k) for k in range(top, lo - 1, -1)]
        return exit_share(self._ring, rows_down, self._row(top), node, onto_edge)

    # ------------------------------------------------------------------------------------- posterior (hook)
    def posterior(self) -> SessionPosterior:
        """The newest filter row of the run answered from (:class:`SessionPosterior`, for guidance)."""
        if not self._runs:
            return SessionPosterior(0, np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        h = self._runs[self._choose_run()].hist
        r = self._row(self._rows - 1)
        return SessionPosterior(
            self._rows - 1, h.edge[r].astype(np.int64), h.off_m[r].astype(np.float64), h.weight[r].astype(np.float64)
        )

    def assessment(self) -> Assessment:
        """The match's own doubts over the steps reported so far, as :func:`~navpdr.matching.confidence.assess`
        gives them offline: ``confidence`` (mean support times the explained share), and warnings of evidence
        flat between hypotheses, steps the reported path leaves unexplained, the stretch now being walked
        without a GNSS fix and without a turn (offline: the longest one), and decisions the particles do not
        hold. Kept up as rows are reported: the cost grows with the decisions, not the steps."""
        n = self.reported
        warnings = evidence_warnings(self._low_support / n if n else 0.0, self._unexplained, n)
        warnings += unpinned_warnings(self._unpinned_m())
        warnings += unheld_decision_warnings(self.decisions())
        mean = self._support_sum / n if n else 0.0
        return Assessment(confidence_of(mean, self._unexplained, n), tuple(warnings))

    def _unpinned_m(self) -> float:
        """Metres (PDR step lengths times the newest step scale) walked from the later of the last step with a
        GNSS fix and the last turn decision that pins the walker along the path (any class but straight on) to
        the newest reported step (from the start without any fix); 0 while the walk is still on GNSS."""
        n = self.reported
        pin = next((d.step for d in reversed(self._dec) if d is not None and d.turn in PINS), 0)
        since = max(self._last_fix_step, min(pin, n))
        if since >= n:
            return 0.0
        return (self._walked[n] - self._walked[since]) * self._out.scale[-1]

    # ---------------------------------------------------------------------------------------- result
    def decisions(self) -> list[TurnDecision]:
        """The turn decisions of the steps reported so far, as :meth:`result` has them: one the matcher has
        revised away since an answer carried it (a premature crossing undone, an exit revised, a spur cut) is
        not among them, and a revised exit is there as revised. Answers' ``decisions`` are what was new then."""
        return [x for x in self._dec if x is not None]

    def result(self, raw: Track | None = None) -> MatchResult:
        """Everything reported so far as a :class:`MatchResult` (call after :meth:`finish` for the whole
        walk); ``raw`` the PDR track for the raw positions (default: the pushed steps dead-reckoned from
        the start)."""
        out, g = self._out, self.g
        k = len(out.edge) - 1
        if k < 1:
            raise InputError("no step has been answered yet: push more steps or call finish()")
        feed = self._feed
        scale = np.array(out.scale)
        if raw is None or len(raw) != k:
            raw = Track.from_steps(
                feed.t_s[:k], feed.length_m[:k], feed.heading_deg[:k], self.frame, self.t0_s, self.start_acc_m
            )
        walked = np.concatenate([[0.0], np.cumsum(np.asarray(feed.length_m[:k]) * scale[1:])])
        decoded = DecodedWalk(
            edge=np.array(out.edge, dtype=np.int64),
            dir=np.array(out.dir, dtype=np.int64),
            offset_m=np.array(out.off),
            lat_deg=np.array(out.lat),
            lon_deg=np.array(out.lon),
            bias_deg=np.array(out.bias),
            scale=scale,
            support=np.array(out.support),
            walked_m=walked,
            loglik=np.array(out.loglik[1:]),
            crossings=list(self._builder.crossings) if self._builder is not None else [],
            decisions=[x for x in self._dec if x is not None],
        )
        info: dict[str, object] = {
            "online": {"lag_steps": self.lag_steps, "smoothing_lag_steps": self.smooth_lag, "runs": self.runs},
            "run_reported_last": self._run,
            "evidence_per_step": [round(run.evidence, 4) for run in self._runs],
        }
        t_s = np.asarray(feed.t_s[:k], dtype=np.float64)
        return assemble_result(self.network, g, self.cfg, decoded, t_s, self.t0_s, raw, info)


def match_track_online(
    track: Track,
    network: MatchNetwork,
    gnss: Positions | None = None,
    config: MatchConfig | None = None,
    lag_steps: int = DEFAULT_LAG_STEPS,
    runs: int | None = None,
    choose: str = "rerun",
) -> OnlineReplay:
    """Replay ``track`` (and the GNSS fixes the offline matcher would use) through a :class:`MatchSession`
    one step at a time, as a live walker would feed it (``runs`` filter runs side by side, default
    :func:`default_runs`).

    Returns the online result with the wall-clock and thread-CPU latency of every push (:class:`OnlineReplay`);
    the result's ``info["online"]`` also holds the wall p50/p99/max in milliseconds.
    """
    cfg = config or MatchConfig()
    check_coverage(track, gnss, network, cfg)
    fixes = fixes_per_step(track, gnss, network, cfg)
    lat_fix, lon_fix, acc_fix = fixes.lat_deg, fixes.lon_deg, fixes.acc_m
    session = MatchSession(
        network,
        track.frame.lat0_deg,
        track.frame.lon0_deg,
        t0_s=track.t0_s,
        start_acc_m=track.start_acc_m,
        config=cfg,
        lag_steps=lag_steps,
        runs=runs,
        choose=choose,
    )
    k_steps = len(track)
    latency, cpu = np.zeros(k_steps), np.zeros(k_steps)
    t_s, length, head = track.t_s.tolist(), track.step_length_m.tolist(), track.heading_deg.tolist()
    paused = pauses.unseen_s(track.t_s, track.sensor_gaps_s).tolist()
    clock, cpu_clock = time.perf_counter, time.thread_time
    for k in range(k_steps):
        f = int(fixes.step[k])
        t0, c0 = clock(), cpu_clock()
        if f >= 0:
            session.push(t_s[k], length[k], head[k], float(lat_fix[f]), float(lon_fix[f]), float(acc_fix[f]),
                         unseen_s=paused[k])  # fmt: skip
        else:
            session.push(t_s[k], length[k], head[k], unseen_s=paused[k])
        cpu[k], latency[k] = cpu_clock() - c0, clock() - t0
    session.finish()
    res = session.result(track)
    ms = 1e3 * latency
    info = dict(res.info)
    info["online"] = {
        **info["online"],
        "latency_ms": {
            "p50": round(float(np.percentile(ms, 50)), 4),
            "p99": round(float(np.percentile(ms, 99)), 4),
            "max": round(float(ms.max()), 4),
        },
    }
    return OnlineReplay(replace(res, info=info), latency, cpu)


def match_walk_online(
    walk: Walk,
    network: MatchNetwork,
    config: MatchConfig | None = None,
    pdr_config: Any = None,
    lag_steps: int = DEFAULT_LAG_STEPS,
) -> tuple[MatchResult, Track]:
    """:func:`~navpdr.matching.match.match_walk` with the online matcher: the PDR
    (:func:`~navpdr.matching.match.matching_pdr_config`), then the steps fed one at a time to a
    :class:`MatchSession`; confidence, warnings and error vs ``ref_*`` rows as offline."""
    from navpdr.matching.match import match_walk_with

    def online(track: Track, gnss: Positions | None, cfg: MatchConfig) -> MatchResult:
        return match_track_online(track, network, gnss, cfg, lag_steps).result

    return match_walk_with(walk, config, pdr_config, online)


def reported_branch(
    g: MatchGraph, last: tuple[int, int] | None, key: IntArray, w: FloatArray, keep_share: float
) -> int:
    """The (edge, direction) key (edge·2 + [dir > 0]) an online answer reports, from the particles' ``key`` and
    weights ``w`` at its row: the posterior mode, unless a hypothesis that continues the ``last`` reported
    (edge, direction) along the graph (same edge, either direction, or an exit of the node ahead) holds at
    least ``keep_share`` (``Decoding.keep_share``) of the mode's weight — so the report walks the graph
    instead of flickering between hypotheses of similar weight. Ties go to the smallest key. The weight per
    key is one ``bincount`` over all keys (2 per edge), with no sort of the P particles' keys."""
    mass = np.bincount(key, weights=w, minlength=2 * g.n_edges)
    mode = int(np.argmax(mass))
    if last is None:
        return mode
    pe, pd = last
    head = edge_head(g, pe, pd)
    nxt = g.adj_edge[head]
    ok = nxt >= 0
    allowed = np.unique(np.concatenate([[pe * 2 + 1, pe * 2], nxt[ok] * 2 + (g.adj_dir[head][ok] > 0)]))
    if mode in allowed:
        return mode
    held = np.bincount(key, minlength=mass.size)[allowed] > 0  # continuations some particle holds
    if held.any():
        i = int(np.argmax(np.where(held, mass[allowed], -1.0)))
        if mass[allowed[i]] >= keep_share * float(mass[mode]):
            return int(allowed[i])
    return mode
