"""Match a PDR track onto a walk network: the per-step particle filter, then back-tracking its best lineage.

Entry points: :func:`match_track` (a :class:`~navpdr.track.Track` plus optional GNSS) and :func:`match_walk`
(runs the PDR of :func:`matching_pdr_config` on a walk first); the shared pieces (the steps fed to the
filter, a filter run, the run rule, decisions and the result) are :mod:`navpdr.matching.core`. Frames: the
track's positions are converted through lat/lon into the network's frame (both are conformal local frames,
so headings carry over unchanged).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from navpdr.errors import MatchError
from navpdr.geo import haversine_m
from navpdr.matching._path import Crossing, exit_share, fixes_per_step, step_scale_centre
from navpdr.matching.align import AlignParams, PathLine, align
from navpdr.matching.config import Decoding, MatchConfig
from navpdr.matching.core import (
    DecodedWalk,
    FilterRun,
    FilterStart,
    StepFeed,
    StepInput,
    assemble_result,
    choose_run,
    is_decision,
    rerun_wanted,
    turn_decision,
)
from navpdr.matching.core import gait_slope as gait_slope
from navpdr.matching.crossings import CrossingBuilder, Stay
from navpdr.matching.filter import History, cadence_deviation_hz
from navpdr.matching.graph import MatchGraph
from navpdr.matching.history import PrunedHistory, PrunedRun
from navpdr.matching.network import MatchNetwork, graph_of
from navpdr.matching.pauses import pause_rows, unseen_s, unseen_walk_per_step
from navpdr.matching.result import MatchResult
from navpdr.network.polyline import after_many
from navpdr.track import Track
from navpdr.walk import Positions, Walk

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A walk counts as on the map when its start (and every good GNSS fix) is within this many metres of a way.
COVER_MARGIN_M = 100.0
#: Raw PDR positions may drift off the map by this share of the distance walked before being called "off".
PDR_DRIFT_ALLOWANCE = 0.35
#: A walk is refused as "leaving the map" when more than this share of its PDR steps or good fixes is off.
OFF_MAP_SHARE = 0.2


def check_coverage(track: Track, gnss: Positions | None, network: MatchNetwork, cfg: MatchConfig) -> None:
    """Raise :class:`MatchError` when the walk has no steps, starts off the map or leaves it."""
    if len(track) == 0:
        raise MatchError(
            "the walk has no steps to match (no walking was detected); check that the recording contains "
            "walking and that the accelerometer is sampled while walking"
        )
    lat0, lon0 = track.frame.lat0_deg, track.frame.lon0_deg
    s, w, n, e = network.bbox_latlon
    where = f"the map covers {s:.4f}..{n:.4f} N, {w:.4f}..{e:.4f} E"
    _, d0 = network.nearest_edges(network.from_latlon([lat0], [lon0]))
    start_acc = track.start_acc_m if math.isfinite(track.start_acc_m) else cfg.particles.start_sigma_m
    if float(d0[0]) > COVER_MARGIN_M + 3.0 * start_acc:
        dist = float(d0[0])
        far = f"{dist / 1000:.1f} km" if dist >= 2000 else f"{dist:.0f} m"
        raise MatchError(
            f"the walk starts at {lat0:.6f}, {lon0:.6f}, {far} from the nearest way of the map; {where} — "
            "use a map of the walk's area (`navpdr map build`)"
        )
    fixes = fixes_per_step(track, gnss, network, cfg)
    if fixes.xy.shape[0]:
        _, df = network.nearest_edges(fixes.xy)
        off = df > COVER_MARGIN_M + 3.0 * fixes.sigma_m
        if off.mean() > OFF_MAP_SHARE:
            raise MatchError(
                f"{int(off.sum())} of {off.size} good GNSS fixes lie more than {COVER_MARGIN_M:g} m from any way "
                f"of the map: the walk leaves the map ({where}); use a map that covers the whole walk"
            )
    lat, lon = track.latlon()
    _, dp = network.nearest_edges(network.from_latlon(lat, lon))
    walked = np.cumsum(track.step_length_m)
    off = dp > COVER_MARGIN_M + PDR_DRIFT_ALLOWANCE * walked
    if off.mean() > OFF_MAP_SHARE:
        k = int(np.argmax(off)) + 1
        raise MatchError(
            f"{int(off.sum())} of {off.size} PDR steps (from step {k}) are far from any way of the map "
            f"(more than {COVER_MARGIN_M:g} m + {PDR_DRIFT_ALLOWANCE:g} × distance walked): the walk leaves "
            f"the map ({where}); use a map that covers the whole walk"
        )


def scale_centre(track: Track, cfg: MatchConfig) -> float:
    """Centre of the step-scale prior: 1, or what brings the PDR's median step length into the human range."""
    return step_scale_centre(track.step_length_m, cfg)


def offline_inputs(track: Track, network: MatchNetwork, gnss: Positions | None, cfg: MatchConfig) -> list[StepInput]:
    """Every step of ``track`` as the filter update takes it (the whole walk known: the look-ahead of the last
    steps uses the headings that exist), with the GNSS fixes :func:`fixes_per_step` assigns."""
    fixes = fixes_per_step(track, gnss, network, cfg)
    feed = StepFeed(cfg.motion.lookahead_steps, cfg.pauses.pause_min_s)
    steps = zip(
        track.t_s.tolist(), track.step_length_m.tolist(), track.heading_deg.tolist(), fixes.step.tolist(),
        unseen_s(track.t_s, track.sensor_gaps_s).tolist(), strict=True,
    )  # fmt: skip
    for t, length, heading, f, pause_s in steps:
        feed.push(t, length, heading, (fixes.xy[f], float(fixes.sigma_m[f])) if f >= 0 else None, pause_s)
    return [feed.next_input() for _ in range(len(feed))]


def filter_start(track: Track, network: MatchNetwork, cfg: MatchConfig) -> FilterStart:
    """Where the runs on ``track`` start: its start fix, accuracy and the step-scale prior's centre."""
    xy = network.from_latlon([track.frame.lat0_deg], [track.frame.lon0_deg])[0]
    return FilterStart(xy, track.start_acc_m, scale_centre(track, cfg))


def _run(g: MatchGraph, start: FilterStart, inputs: list[StepInput], cfg: MatchConfig) -> FilterRun:
    run = FilterRun(g, cfg, start, len(inputs) + 1, pooled=True)
    for s in inputs:
        run.step(s)
    return run


def run_filter(
    track: Track, network: MatchNetwork, gnss: Positions | None = None, config: MatchConfig | None = None
) -> tuple[History, MatchGraph]:
    """Run the particle filter over every step of ``track``; the full per-step history (rows 0..K)."""
    cfg = config or MatchConfig()
    g = graph_of(network)
    run = _run(g, filter_start(track, network, cfg), offline_inputs(track, network, gnss, cfg), cfg)
    return run.hist, g


def _support(hist: History, lin: IntArray, lag: int) -> FloatArray:
    """Per row k: weight share, ``lag`` rows later, of particles whose ancestor at k shares the lineage's
    edge and direction (a fixed-lag smoothed probability of the matched edge)."""
    from navpdr.matching import _kernels  # compiled ancestry walk (same values, float64 sums)

    out: FloatArray = _kernels.support(hist.parent, hist.edge, hist.dir, hist.weight, np.asarray(lin, np.int64), lag)
    return out


def _decision_confidence(hist: History, row: int, node: int, onto_edge: int, lag: int, window: int) -> float:
    """Of the particle weight, ``lag`` rows after ``row``, whose ancestry passed ``node`` (within ``window``
    rows before), the share that left it along ``onto_edge``: how sure the filter is of the branch taken,
    whatever its along-street uncertainty."""
    r = min(row + lag, hist.edge.shape[0] - 1)
    lo = max(row - window, 1)
    return exit_share(hist, range(r, lo - 1, -1), r, node, onto_edge)


@dataclass(frozen=True)
class _Smoothed:
    """The genealogical smoother's answer per row 0..K: position along the lineage's path (``dist_m``,
    distance walked in metres, non-decreasing), heading bias (``bias_deg``, degrees, PDR − true) and step
    ``scale``."""

    dist_m: FloatArray
    bias_deg: FloatArray
    scale: FloatArray


def _arc_of(dist_m: FloatArray, dist_l: FloatArray, arc_l: FloatArray, total_m: float) -> FloatArray:
    """Arc positions (metres along the path) of distances walked ``dist_m`` in the lineage's coordinate:
    through the lineage's rows (distance walked ``dist_l``, arc ``arc_l``, both non-decreasing) within their
    range, metre for metre beyond it (a mean ahead of or behind the lineage's own particle), within the path
    (0..``total_m``)."""
    arc = np.interp(dist_m, dist_l, arc_l)
    arc = np.where(dist_m > dist_l[-1], arc_l[-1] + (dist_m - dist_l[-1]), arc)
    arc = np.where(dist_m < dist_l[0], arc_l[0] + (dist_m - dist_l[0]), arc)
    return np.clip(arc, 0.0, total_m)


def _check_rows(e_lin: IntArray, d_lin: IntArray, posterior_mean: bool) -> IntArray:
    """The rows at which a final particle's ancestor must be on the lineage's edge and direction to count in
    the smoother: the last row and the middle of every stay of the lineage on an edge, and (unless
    ``posterior_mean``) row 0."""
    n_rows = e_lin.size
    change = np.flatnonzero((e_lin[1:] != e_lin[:-1]) | (d_lin[1:] != d_lin[:-1])) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [n_rows]])
    check = np.unique(np.concatenate([[0, n_rows - 1], (starts + ends - 1) // 2]))
    return check[check > 0] if posterior_mean and n_rows > 1 else check


def _joined_start(
    off_r: FloatArray, dist_r: FloatArray, row: int, lineage: tuple[FloatArray, FloatArray, IntArray]
) -> FloatArray:
    """Each final particle's start in the lineage's coordinate (metres: the lineage's distance walked), from
    its ancestor at ``row``, on the lineage's edge and direction there at offset ``off_r`` (metres from u)
    having walked ``dist_r`` metres: where it is along the lineage's edge then, less what it walked.
    ``lineage``: the lineage's offset, distance walked and direction per row."""
    off_l, dist_l, d_l = lineage
    return float(dist_l[row]) + (off_r - float(off_l[row])) * float(d_l[row]) - dist_r


def _smooth(
    hist: History | PrunedHistory,
    lin: IntArray | None,
    e_lin: IntArray,
    d_lin: IntArray,
    lin0: tuple[float, float],
    lineage: tuple[FloatArray, FloatArray, IntArray] | None = None,
) -> _Smoothed:
    """Genealogical smoother: per row, the final-weighted mean, over the ancestors of the final particles that
    walked the lineage's path (its edge ``e_lin`` and direction ``d_lin`` at the rows :func:`_check_rows`
    gives), of the position along the path (distance walked plus the start's offset from the lineage's start),
    of the bias and of the scale. ``lin``: the lineage's particle per row (a full history; None for a
    :class:`PrunedHistory`); ``lin0`` its offset (metres) and direction at row 0.

    ``lineage`` None (``Decoding.scale_estimate`` "draw"): the particles are checked at row 0 too and start
    at their row-0 ancestor's offset. Where nothing constrains the walk (no turn, no fix) weights stay
    even, resampling is rare and many ancestors survive, so the estimate is a mean instead of one random
    particle's guess; but the row-0 check keeps only the descendants of the ancestors that started on the
    lineage's edge, where the ancestry has collapsed onto one or a few families: one draw of the posterior.
    ``lineage`` given (the lineage's offset, distance walked and direction per row; "mean"): no row-0 check,
    and each particle starts where its ancestor at the first check row puts it along the lineage's path
    (:func:`_joined_start`), so the mean is over every hypothesis that walked the lineage's path.
    """
    from navpdr.matching import _kernels

    check = _check_rows(e_lin, d_lin, lineage is not None)
    if isinstance(hist, PrunedHistory):
        w = hist.final_weights().astype(np.float64)
        sweeps = hist.ancestry_sweeps()
        same, off0 = sweeps.on_path(check, e_lin, d_lin)
        best = int(np.argmax(hist.final_weights()))
        if lineage is not None:
            off_r, dist_r = sweeps.at_row(int(check[0]))
    else:
        assert lin is not None
        w = hist.weight[-1].astype(np.float64)
        anc = _kernels.ancestry(hist.parent)  # (rows, P): ancestor at each row of every final particle
        on_path = (hist.edge[check[:, None], anc[check]] == e_lin[check][:, None]) & (
            hist.dir[check[:, None], anc[check]] == d_lin[check][:, None]
        )
        same = on_path.all(axis=0)
        off0 = hist.off_m[0, anc[0]]
        best = int(np.flatnonzero(anc[-1] == lin[-1])[0])
        if lineage is not None:
            r = int(check[0])
            off_r, dist_r = (np.asarray(a[r, anc[r]], np.float64) for a in (hist.off_m, hist.dist_m))
    n_p = w.size
    ws = np.where(same, w, 0.0)
    if ws.sum() <= 0:
        ws = (np.arange(n_p) == best).astype(np.float64)
    ws = ws / ws.sum()
    if lineage is None:
        start = (off0.astype(np.float64) - lin0[0]) * lin0[1]
    else:
        start = np.where(ws > 0, _joined_start(off_r, dist_r, int(check[0]), lineage), 0.0)
    if isinstance(hist, PrunedHistory):
        arc, bias, scale = sweeps.means(ws, start)
    else:
        arc, bias, scale = _kernels.ancestry_means(anc, ws, hist.dist_m, hist.bias_deg, hist.scale, start)
    return _Smoothed(np.maximum.accumulate(arc), bias, scale)


class SpurEvidence(NamedTuple):
    """What judges an out-and-back of a lineage: the PDR heading of each lineage row (degrees from north; row 0,
    the start, nan), the lineage's heading bias per row (degrees, PDR − true) and the filter's heading
    likelihood, floor + (1 − floor)·exp(κ (cos Δ − 1)) (``kappa`` 1/rad², ``floor`` 0..1)."""

    heading_deg: FloatArray
    bias_deg: FloatArray
    kappa: float
    floor: float

    @classmethod
    def of(cls, track: Track, bias_deg: FloatArray, cfg: MatchConfig) -> SpurEvidence:
        """The evidence of a lineage of ``track`` (rows 0..K) with the lineage's ``bias_deg`` per row."""
        heading = np.concatenate([[np.nan], np.asarray(track.heading_deg, dtype=np.float64)])
        kappa = 1.0 / math.radians(cfg.heading.heading_sigma_deg) ** 2
        return cls(heading, np.asarray(bias_deg, dtype=np.float64), kappa, cfg.heading.offgraph_floor)


def _spur_walked(
    g: MatchGraph, ev: SpurEvidence, legs: list[IntArray], rows_at: tuple[IntArray, IntArray, FloatArray], after: Stay
) -> bool:
    """Whether the PDR's headings show an out-and-back of a lineage walked, under the filter's heading
    likelihood: its rows out (``legs[0]``) better explained by walking out (each row's own travel bearing)
    than by the path with it cut, which places them at the start of stay ``after`` (so judges them by its
    bearing there), and its rows back (``legs[1]``) better explained by walking back than by going on out —
    the PDR's own turn into it and its own reversal. A hypothesis wiggling at a node fails the first, one a
    lost match lays over a turn the walker made elsewhere the second. ``rows_at``: edge, dir and offset of
    every lineage row; a leg without rows is not judged, but one must be."""
    cut = g.travel_bearing(np.array([after.edge]), np.array([after.off_from]), np.array([after.dir]))
    seen = False
    for k, rows in enumerate(legs):
        rows = rows[np.isfinite(ev.heading_deg[rows])]
        if rows.size == 0:
            continue
        seen = True
        own = g.travel_bearing(rows_at[0][rows], rows_at[2][rows], rows_at[1][rows])
        alt = cut if k == 0 else own + 180.0
        h = ev.heading_deg[rows] - ev.bias_deg[rows]
        lik_own, lik_alt = (
            ev.floor + (1.0 - ev.floor) * np.exp(ev.kappa * (np.cos(np.radians(h - b)) - 1.0)) for b in (own, alt)
        )
        if float(np.log(lik_own).sum()) <= float(np.log(lik_alt).sum()):
            return False
    return seen


@dataclass(frozen=True)
class LineagePath:
    """The path a lineage walked: ``line``, its :class:`PathLine` (the first stay extended back to its edge's
    tail, the last one on to its head); ``crossings`` between consecutive stays (crossing j starts stay
    j + 1; its ``row`` is the lineage row); ``arc_m``, each row's arc position along the line (metres,
    non-decreasing)."""

    line: PathLine
    crossings: list[Crossing]
    arc_m: FloatArray


def lineage_path(
    network: MatchNetwork | None,
    g: MatchGraph,
    e_l: IntArray,
    d_l: IntArray,
    off_l: FloatArray,
    via: IntArray,
    evidence: SpurEvidence | None = None,
    decoding: Decoding | None = None,
) -> LineagePath:
    """The path walked by a lineage (per-row edge, direction, offset in metres, node crossed), as a
    :class:`LineagePath`. The stays and crossings are the
    :class:`~navpdr.matching.crossings.CrossingBuilder`'s, fed every row (the online session feeds it the
    rows it reports), short out-and-back excursions cut; but with ``evidence`` not those to a node and back
    the PDR's headings show walked (:func:`_spur_walked`)."""
    ev = evidence

    def walked(s0: Stay, s1: Stay, after: Stay) -> bool:
        assert ev is not None
        rows = np.asarray(b.stay_of_row, dtype=np.int64)  # the rows fed so far: s0's and s1's are complete
        legs = [np.flatnonzero(rows == s.sid) for s in (s0, s1)]
        return _spur_walked(g, ev, legs, (e_l, d_l, off_l), after)

    judge = walked if ev is not None else None
    b = CrossingBuilder(network, g, int(e_l[0]), int(d_l[0]), float(off_l[0]), judge, decoding)
    b.feed_many(e_l, d_l, off_l, via)
    stays = b.flush()
    path = PathLine.from_stays(
        [t.edge for t in stays], [t.dir for t in stays], [t.off_from for t in stays], [t.off_to for t in stays]
    )
    index = {t.sid: j for j, t in enumerate(stays)}
    placed = b.row_stays()
    j = np.array([index[s] for s in placed[:, 0].tolist()], dtype=np.int64)
    rel = np.where(placed[:, 1] > 0, 0.0, path.dir[j] * (off_l - path.off0_m[j]))
    arc = path.arc0_m[j] + np.clip(rel, 0.0, path.length_m[j])
    return LineagePath(path, b.crossings, np.maximum.accumulate(arc))


def _aligned(
    track: Track,
    network: MatchNetwork,
    g: MatchGraph,
    pline: PathLine,
    bias: FloatArray,
    scale: FloatArray,
    guide_arc: FloatArray,
    cfg: MatchConfig,
    gnss: Positions | None,
) -> FloatArray:
    """Each row's arc position along ``pline`` (metres) by the path-constrained alignment, with the filter's
    smoothed bias and scale per row and its placement ``guide_arc`` as the leash (:func:`align`)."""
    fixes = fixes_per_step(track, gnss, network, cfg) if gnss is not None else None
    pause_s = unseen_s(track.t_s, track.sensor_gaps_s)
    return align(
        g,
        pline,
        track.step_length_m,
        track.heading_deg,
        bias[1:],
        scale[1:],
        float(guide_arc[0]),
        max(track.start_acc_m if math.isfinite(track.start_acc_m) else cfg.particles.start_sigma_m, 3.0),
        AlignParams.from_config(cfg),
        fix_step=None if fixes is None else fixes.step,
        fix_xy=None if fixes is None else fixes.xy,
        fix_sigma_m=None if fixes is None else fixes.sigma_m,
        guide_arc_m=guide_arc,
        cadence_dev_hz=cadence_deviation_hz(track.t_s, cfg.motion.cadence_ref_hz, cfg.motion.cadence_window_steps)
        if cfg.alignment.align_refit
        else None,
        pause_row=pause_rows(track.t_s, cfg.pauses.pause_min_s, pause_s),
        unseen_m=unseen_walk_per_step(track.t_s, track.step_length_m, pause_s),
    )


@dataclass(frozen=True)
class _Lineage:
    """The kept run's best final particle traced back, one entry per row 0..K: edge, dir (±1), offset (m from
    u), node crossed (``via``), distance walked (m), heading bias (°), support of its edge; the history the
    smoother reads (``rows_of``, ``lin`` the full history's particle per row or None for a pruned run), the
    per-row log-likelihood and ``confidence(row, node, onto_edge)`` of a decision crossed at ``row``."""

    edge: IntArray
    dir: IntArray
    off_m: FloatArray
    via: IntArray
    dist_m: FloatArray
    bias_deg: FloatArray
    support: FloatArray
    rows_of: History | PrunedHistory
    lin: IntArray | None
    loglik: FloatArray
    confidence: Callable[[int, int, int], float]


def _kept_lineage(hist: History | PrunedRun, k_steps: int, lag: int, window: int) -> _Lineage:
    """The lineage of the heaviest final particle of ``hist`` (a full history, or a pruned run's rows); its
    decisions' confidence read ``lag`` rows after them, over the ``window`` rows before."""
    if isinstance(hist, PrunedRun):
        run = hist
        lf = run.hist.lineage(int(np.argmax(run.hist.final_weights())))

        def exit_share(row: int, node: int, onto_edge: int) -> float:
            r = min(row + lag, k_steps)
            return run.exit_share(r, max(row - window, 1), node, onto_edge)

        edge, dir_, via = (lf[k].astype(np.int64) for k in ("edge", "dir", "via"))
        off, dist, bias = (lf[k].astype(np.float64) for k in ("off_m", "dist_m", "bias_deg"))
        return _Lineage(edge, dir_, off, via, dist, bias, lf["support"], run.hist, None, np.asarray(run.hist.loglik),
                        exit_share)  # fmt: skip
    full = hist
    lin = full.lineage(int(np.argmax(full.weight[-1])))
    rows = np.arange(k_steps + 1)

    def confidence(row: int, node: int, onto_edge: int) -> float:
        return _decision_confidence(full, row, node, onto_edge, lag, window)

    return _Lineage(
        full.edge[rows, lin].astype(np.int64), full.dir[rows, lin].astype(np.int64),
        full.off_m[rows, lin].astype(np.float64), full.via[rows, lin].astype(np.int64),
        full.dist_m[rows, lin].astype(np.float64), full.bias_deg[rows, lin].astype(np.float64),
        _support(full, lin, lag), full, lin, full.loglik, confidence,
    )  # fmt: skip


def extract(
    track: Track,
    network: MatchNetwork,
    hist: History | PrunedRun,
    g: MatchGraph,
    config: MatchConfig | None = None,
    gnss: Positions | None = None,
) -> MatchResult:
    """Back-track the best final particle into the path walked; place every step along it (the alignment of
    :mod:`navpdr.matching.align`, or the smoothed distance walked); positions and turn decisions. ``hist``: a
    run's full :class:`History`, or a :class:`PrunedRun` (the same result from its pruned rows)."""
    cfg = config or MatchConfig()
    k_steps = len(track)
    kept = _kept_lineage(hist, k_steps, cfg.runs.confidence_lag_steps, cfg.runs.confidence_window_steps)
    e_l, d_l, off_l, via, dist_l = kept.edge, kept.dir, kept.off_m, kept.via, kept.dist_m
    rows_of, lin, support_rows, loglik, confidence = kept.rows_of, kept.lin, kept.support, kept.loglik, kept.confidence
    evidence = SpurEvidence.of(track, kept.bias_deg, cfg)
    walked_path = lineage_path(network, g, e_l, d_l, off_l, via, evidence, cfg.decoding)
    pline, arc_l = walked_path.line, walked_path.arc_m
    # the path is the lineage's; where along it the walker is at each step: the smoother's distance walked,
    # mapped onto the path's arc through the lineage's rows, then (align) the path-constrained alignment
    lin0 = (float(np.float32(off_l[0])), float(d_l[0]))
    mean_over = (off_l, dist_l, d_l) if cfg.decoding.scale_estimate == "mean" else None
    smoothed = _smooth(rows_of, lin, e_l, d_l, lin0, mean_over)
    dist_s, bias, scale = smoothed.dist_m, smoothed.bias_deg, smoothed.scale
    arc = _arc_of(dist_s, dist_l, arc_l, pline.total_m) if mean_over is not None else np.interp(dist_s, dist_l, arc_l)
    if cfg.alignment.align:
        arc = _aligned(track, network, g, pline, bias, scale, arc, cfg, gnss)
    # the lineage row nearest along the path to each step (for the support of its edge)
    r = after_many(arc_l, arc, 1, k_steps + 1) - 1
    r1 = np.minimum(r + 1, k_steps)
    rstar = np.maximum.accumulate(np.where(np.abs(arc_l[r1] - arc) < np.abs(arc - arc_l[r]), r1, r))
    place = Placement(walked_path, arc, bias, scale, support_rows[rstar], loglik[1:])
    return placed_result(track, network, g, cfg, place, lambda c: confidence(c.row, c.node, c.onto_edge))


@dataclass(frozen=True)
class Placement:
    """A decoded walk placed along its path: the path (line and crossings at decoder rows), each row's arc
    along it (K + 1, metres), per row the heading bias (degrees, PDR − true), step scale and support of its
    edge, and the log mean likelihood per step (K,)."""

    walked: LineagePath
    arc_m: FloatArray
    bias_deg: FloatArray
    scale: FloatArray
    support: FloatArray
    loglik: FloatArray


def placed_result(
    track: Track, network: MatchNetwork, g: MatchGraph, cfg: MatchConfig, place: Placement,
    confidence: Callable[[Crossing], float],
) -> MatchResult:  # fmt: skip
    """The :class:`MatchResult` of a placed walk (the filter's and the HMM matcher's): positions, and each
    crossing at the first step placed at or past its point of the path, a turn decision when it is one, its
    confidence ``confidence(crossing)`` read at the decoder's row of the crossing."""
    pline, crossings, arc, k_steps = place.walked.line, place.walked.crossings, place.arc_m, len(track)
    at = pline.locate(g, arc)
    lat, lon = network.to_latlon(g.point(at.edge, at.offset_m))
    t_rows = np.concatenate([[track.t0_s], track.t_s])
    walked = arc - arc[0]
    at_step = np.minimum(np.searchsorted(arc, pline.arc0_m[1:], side="left"), k_steps)
    placed = [c._replace(row=int(k)) for k, c in zip(at_step.tolist(), crossings, strict=True)]
    decisions = [
        turn_decision(network, g, c, float(t_rows[c.row]), c.row, confidence(at_decoder))
        for c, at_decoder in zip(placed, crossings, strict=True)
        if is_decision(g, c.node, float(walked[c.row]), cfg.decoding.start_settle_m)
    ]  # fmt: skip
    decoded = DecodedWalk(
        edge=at.edge, dir=at.dir, offset_m=at.offset_m, lat_deg=lat, lon_deg=lon, bias_deg=place.bias_deg,
        scale=place.scale, support=place.support, walked_m=walked, loglik=place.loglik, crossings=placed,
        decisions=decisions,
    )  # fmt: skip
    return assemble_result(network, g, cfg, decoded, track.t_s, track.t0_s, track, {})


def match_track(
    track: Track, network: MatchNetwork, gnss: Positions | None = None, config: MatchConfig | None = None
) -> MatchResult:
    """Match a PDR ``track`` (with optional GNSS fixes, used while ``acc_m`` is good) onto ``network``.

    The filter runs ``MatchConfig.runs.min_runs`` times (runs :meth:`MatchConfig.for_run`), then again while the
    best evidence (mean log-likelihood per step) says it lost the walk, up to ``max_runs``; the run
    :func:`~navpdr.matching.core.choose_run` picks (the highest evidence, the last of equal ones) is
    decoded with the whole walk's hindsight."""
    cfg = config or MatchConfig()
    check_coverage(track, gnss, network, cfg)
    if cfg.hmm.method == "hmm":  # the HMM matcher (navpdr.matching.hmm), opt-in
        from navpdr.matching.hmm import match_track_hmm

        return match_track_hmm(track, network, gnss, cfg)
    g = graph_of(network)
    start = filter_start(track, network, cfg)
    inputs = offline_inputs(track, network, gnss, cfg)
    kept: PrunedRun | None = None
    evidence: list[float] = []
    for r in range(cfg.runs.max_runs):
        if r > 0 and not rerun_wanted(r, max(evidence), cfg):
            break
        run = PrunedRun(g, cfg.for_run(r), start, inputs).run()  # rows pruned to the reachable ancestry
        evidence.append(run.evidence)
        drop = kept if choose_run(evidence, cfg) == r else run
        kept = run if drop is kept else kept
        if drop is not None:
            drop.release()  # the run not kept
        del run, drop  # at most two runs' rows alive at once
    assert kept is not None
    res = extract(track, network, kept, g, cfg, gnss)
    kept.release()
    res.info["runs"] = len(evidence)
    res.info["evidence_per_step"] = [round(e, 4) for e in evidence]
    res.info["run_kept"] = choose_run(evidence, cfg)
    return res


def error_vs_ref(result: MatchResult, ref: Positions, since_s: float | None = None) -> dict[str, Any] | None:
    """Matched and raw PDR position error (metres) against reference positions interpolated at step times
    (only steps at or after ``since_s`` seconds when given)."""
    if ref is None or len(ref) < 2:
        return None
    t = result.t_s
    ok = (t >= ref.t_s[0]) & (t <= ref.t_s[-1])
    if since_s is not None:
        ok &= t >= since_s
    if not ok.any():
        return None
    rl = np.interp(t[ok], ref.t_s, ref.lat_deg)
    ro = np.interp(t[ok], ref.t_s, ref.lon_deg)
    m = haversine_m(result.lat_deg[ok], result.lon_deg[ok], rl, ro)
    r = haversine_m(result.raw_lat_deg[ok], result.raw_lon_deg[ok], rl, ro)

    def stats(x: FloatArray) -> dict[str, float]:
        return {
            "p50": round(float(np.percentile(x, 50)), 2),
            "p95": round(float(np.percentile(x, 95)), 2),
            "max": round(float(x.max()), 2),
        }

    return {"steps": int(ok.sum()), "matched": stats(m), "raw_pdr": stats(r)}


def matching_pdr_config(
    method: str = "fusion", calibrate_until_s: float | None = None, track_start: str | None = None
) -> Any:
    """The PDR configuration (:class:`navpdr.pdr.PdrConfig`) the matcher runs on a walk by default.

    ``fusion`` (the default) with one fixed step length per walk (fusion option ``step_model="constant"``):
    the matcher learns how step length follows cadence from the turns (its gait slope, see
    :class:`MatchConfig`), which on the simulator's evaluation set beats a cadence model fitted on the
    calibration window's GNSS; ``paper`` is the study's method as it stands.

    ``track_start`` None: fusion's track starts where walking starts (``"walk_start"``), so the matcher
    places the walk with the calibration window's GNSS fixes and turns before GNSS is lost; the paper
    method's at the end of its calibration window (``"calibration_end"``, the study's model: its step
    detector's misses and doubles in the window cost the matcher more than the window's fixes give, as
    measured in README.md, "navpdr match")."""
    from navpdr.pdr import PdrConfig  # the PDR stage; imported late so the matcher works without it

    options = {"step_model": "constant"} if method == "fusion" else {}
    start = track_start or ("walk_start" if method == "fusion" else "calibration_end")
    return PdrConfig(method=method, calibrate_until_s=calibrate_until_s, track_start=start, options=options)


def match_walk(
    walk: Walk, network: MatchNetwork, config: MatchConfig | None = None, pdr_config: Any = None
) -> tuple[MatchResult, Track]:
    """Run the PDR (``navpdr.pdr.run``; default :func:`matching_pdr_config`) on ``walk`` and match its track;
    error vs ``ref_*`` if present. When the PDR's heading check failed the heading prior is widened; the result
    carries its confidence and warnings (:mod:`navpdr.matching.confidence`)."""
    return match_walk_with(walk, config, pdr_config, lambda tr, gnss, cfg: match_track(tr, network, gnss, cfg))


def match_walk_with(
    walk: Walk,
    config: MatchConfig | None,
    pdr_config: Any,
    matcher: Callable[[Track, Positions | None, MatchConfig], MatchResult],
) -> tuple[MatchResult, Track]:
    """The walk-level steps every matcher shares: PDR, the heading prior widened when the PDR's self-check
    failed, the fixes with the receiver's learned lag and smoothing undone (:func:`matcher_gnss`),
    ``matcher(track, fixes, config)``, then its confidence and warnings and the error vs ``ref_*``."""
    from navpdr.matching.confidence import assess, widen_for_pdr
    from navpdr.pdr import run  # the PDR stage; imported late so the matcher works without it

    pdr = run(walk, pdr_config if pdr_config is not None else matching_pdr_config())
    cfg, _widened = widen_for_pdr(config or MatchConfig(), pdr.collection)
    gnss, receiver = matcher_gnss(walk.gnss, pdr.collection, pdr.track, cfg)
    res = matcher(pdr.track, gnss, cfg)
    res = replace(res, info={**res.info, "gnss_receiver": receiver})
    gnss_until = float(walk.gnss.t_s[-1]) if walk.gnss is not None and len(walk.gnss) else None
    verdict = assess(res, pdr.collection, gnss_until)
    res = replace(res, confidence=verdict.confidence, warnings=verdict.warnings)
    if walk.ref is not None:
        res = replace(res, error_m=error_vs_ref(res, walk.ref))
    return res, pdr.track


def matcher_gnss(
    gnss: Positions | None, pdr_collection: dict[str, Any] | None, track: Track, config: MatchConfig
) -> tuple[Positions | None, dict[str, Any]]:
    """(fixes, note): the fixes the matcher uses — ``gnss`` with the receiver lag and smoothing the PDR learned
    undone (:func:`navpdr.matching.receiver.undo_receiver`, in ``track``'s frame) unless
    ``config.gnss.gnss_undo_receiver`` is off — and the note for ``MatchResult.info["gnss_receiver"]``."""
    from navpdr.matching.receiver import undo_receiver

    if not config.gnss.gnss_undo_receiver:
        return gnss, {"undone": False, "reason": "gnss_undo_receiver is off"}
    return undo_receiver(gnss, pdr_collection, track.frame)
