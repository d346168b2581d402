"""The HMM matcher: a beam Viterbi over (edge, direction, offset cell) states, selected by
``MatchConfig.hmm.method = "hmm"`` (the particle filter stays the default).

It takes what the particle filter takes — the PDR steps of :func:`navpdr.matching.match.offline_inputs`
(ENU step length in metres and heading in degrees from north, the usable GNSS fixes per step) and the start
of :func:`navpdr.matching.match.filter_start` — and decodes the most likely state sequence
(:func:`navpdr.matching._hmm_kernel.viterbi`; the model is documented there). The decoded rows (edge,
direction, offset, node crossed) then go through the decoding the filter's lineage goes through: the one
crossing builder (:func:`navpdr.matching.match.lineage_path`), the path-constrained alignment with the
decoded bias and scale per row, :func:`navpdr.matching.core.turn_decision` and
:func:`navpdr.matching.core.assemble_result`, so the :class:`MatchResult` has the filter's shape.

Step scale and heading bias: a grid of scales (each state keeps one) and a grid of initial biases (each
state then tracks its own); or one scale re-centred by outer passes (``hmm_refits``) on the decoded path.
GNSS: independent fixes, or (``hmm_gnss_share`` > 0) the particle filter's slow-error model with every state's
own estimate of the slow error (:func:`fix_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from navpdr.errors import MatchError
from navpdr.matching import _hmm_kernel
from navpdr.matching.config import MatchConfig
from navpdr.matching.core import FilterStart, StepInput, is_decision
from navpdr.matching.graph import MatchGraph
from navpdr.matching.match import (
    LineagePath,
    Placement,
    SpurEvidence,
    _aligned,
    filter_start,
    lineage_path,
    offline_inputs,
    placed_result,
)
from navpdr.matching.network import MatchNetwork, graph_of
from navpdr.matching.result import MatchResult
from navpdr.track import Track
from navpdr.walk import Positions

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class StepArrays:
    """The steps as arrays (K,): PDR length (m), heading (degrees from north), fix east/north (m, network
    frame), σ (m; NaN: no fix), the step's time (s) and the metres (PDR scale) the walker may have walked
    unseen before it (a pause of the phone's sensors, :func:`navpdr.matching.pauses.unseen_walk_m`; 0: none)."""

    length_m: FloatArray
    heading_deg: FloatArray
    fix_x: FloatArray
    fix_y: FloatArray
    fix_sigma_m: FloatArray
    t_s: FloatArray
    unseen_m: FloatArray

    @property
    def move_m(self) -> FloatArray:
        """Each step's walk (m, PDR scale): its length and the walk unseen before it."""
        return self.length_m + self.unseen_m

    @classmethod
    def of(cls, inputs: list[StepInput]) -> StepArrays:
        """The arrays of the filter's per-step inputs."""
        fx = np.array([s.fix_xy[0] if s.fix_xy is not None else np.nan for s in inputs], dtype=np.float64)
        fy = np.array([s.fix_xy[1] if s.fix_xy is not None else np.nan for s in inputs], dtype=np.float64)
        sig = np.array([s.fix_sigma_m if s.fix_xy is not None else np.nan for s in inputs], dtype=np.float64)
        length = np.array([s.length_m for s in inputs], dtype=np.float64)
        heading = np.array([s.heading_deg for s in inputs], dtype=np.float64)
        t_s = np.array([s.t_s for s in inputs], dtype=np.float64)
        unseen = np.array([s.unseen_m for s in inputs], dtype=np.float64)
        return cls(length, heading, fx, fy, sig, t_s, unseen)


def fix_model(steps: StepArrays, cfg: MatchConfig) -> FloatArray:
    """(K, 5) per step: fix east, north (m, network frame), the innovation variance S (m²; NaN: no fix), the
    Kalman gain K and the decay φ of the slow GNSS error (see :mod:`navpdr.matching._hmm_kernel`).

    With ``hmm_gnss_share`` > 0 the particle filter's slow-error model: that share of each fix's variance σ²
    (σ_b²; the rest σ_white²) is a first-order Gauss-Markov error (time constant ``gnss_bias_tau_s`` seconds)
    that every state estimates; between fixes Δt apart φ = exp(−Δt/τ), the common variance P becomes
    φ²P + (1 − φ²)σ_b² (from σ_b² at the first fix), S = P + σ_white² and K = P/S. With share 0 (and for a
    fix without a time) S = σ², K = φ = 0: independent fixes."""
    out = np.full((steps.fix_x.size, 5), np.nan)
    out[:, 0], out[:, 1], out[:, 3:] = steps.fix_x, steps.fix_y, 0.0
    has = np.flatnonzero(np.isfinite(steps.fix_sigma_m))
    out[has, 2] = steps.fix_sigma_m[has] * steps.fix_sigma_m[has]
    share, tau = cfg.hmm.hmm_gnss_share, cfg.gnss.gnss_bias_tau_s
    if share <= 0.0:
        return out
    var_p, t_prev = math.nan, math.nan
    for k in has.tolist():
        sig2, t_k = float(out[k, 2]), float(steps.t_s[k])
        if not math.isfinite(t_k):
            continue  # no time: an independent fix, the state left as it was
        var_slow, var_white = share * sig2, (1.0 - share) * sig2
        phi, prior = 0.0, var_slow
        if math.isfinite(var_p) and math.isfinite(t_prev):
            phi = math.exp(-max(t_k - t_prev, 0.0) / tau)
            prior = phi * phi * var_p + (1.0 - phi * phi) * var_slow
        s = prior + var_white
        out[k, 2:] = s, prior / s, phi
        var_p, t_prev = (1.0 - prior / s) * prior, t_k
    return out


@dataclass(frozen=True)
class InitStates:
    """The initial states (row 0): edge, direction, offset (m), scale and bias grid indices, log prior."""

    edge: IntArray
    dir: IntArray
    off_m: FloatArray
    scale_i: IntArray
    bias_i: IntArray
    log_prior: FloatArray


@dataclass(frozen=True)
class Decoded:
    """The Viterbi path, per row 0..K: edge, direction (±1), offset (m), node crossed (−1 none), tracked
    bias (degrees, PDR − true), scale (true / PDR step length), forward support of its edge and direction;
    the log mean likelihood per step (K,) and ``onto_share(row, edge)``'s inputs (the kept states' edges and
    forward weights per row)."""

    edge: IntArray
    dir: IntArray
    off_m: FloatArray
    via: IntArray
    bias_deg: FloatArray
    scale: FloatArray
    support: FloatArray
    loglik: FloatArray
    rows_edge: npt.NDArray[np.int32]
    rows_logw: npt.NDArray[np.float32]

    def onto_share(self, row: int, edge: int) -> float:
        """Forward weight share of the kept states on ``edge`` (either direction) at ``row`` (>= 1)."""
        w = np.exp(self.rows_logw[row].astype(np.float64))
        tot = float(w.sum())
        return float(w[self.rows_edge[row] == edge].sum() / tot) if tot > 0 else 0.0


def scale_grid(cfg: MatchConfig, centre: float) -> FloatArray:
    """The step-scale values of the states (true / PDR step length)."""
    h = cfg.hmm
    if h.hmm_scales == 1:
        return np.array([centre])
    return centre * np.linspace(h.hmm_scale_lo, h.hmm_scale_hi, h.hmm_scales)


def bias_grid(cfg: MatchConfig, centre_deg: float = 0.0) -> FloatArray:
    """The initial heading-bias values of the states (degrees, PDR − true)."""
    h = cfg.hmm
    if h.hmm_biases == 1:
        return np.array([centre_deg])
    return centre_deg + np.linspace(-h.hmm_bias_span_deg, h.hmm_bias_span_deg, h.hmm_biases)


def initial_states(g: MatchGraph, start: FilterStart, cfg: MatchConfig, scales: FloatArray,
                   biases: FloatArray, centre: float) -> InitStates:  # fmt: skip
    """Every cell within the start radius (max(``init_radius_min_m``, 3 σ)) of the start, both directions,
    every grid scale and bias; the log prior Gaussian in the distance (σ the start accuracy), the scale
    (σ ``scale_init_sigma`` × centre) and the bias (σ ``bias_init_sigma_deg``)."""
    acc = start.acc_m if math.isfinite(start.acc_m) else cfg.particles.start_sigma_m
    radius = max(cfg.particles.init_radius_min_m, 3.0 * acc)
    e, off, dist = g.sample_near(np.asarray(start.xy, dtype=np.float64), radius, cfg.hmm.hmm_cell_m)
    if e.size == 0:
        raise MatchError(f"no way of the map within {radius:.0f} m of the walk's start")
    n_p, n_s, n_b = e.size, scales.size, biases.size
    lp_pos = -0.5 * (dist / max(acc, 1.0)) ** 2
    lp_s = -0.5 * ((scales / centre - 1.0) / max(cfg.motion.scale_init_sigma, 1e-3)) ** 2
    lp_b = -0.5 * (biases / max(cfg.heading.bias_init_sigma_deg, 1e-3)) ** 2
    pos, d, si, bi = (a.ravel() for a in np.meshgrid(np.arange(n_p), [1, -1], np.arange(n_s), np.arange(n_b),
                                                     indexing="ij"))  # fmt: skip
    return InitStates(
        e[pos].astype(np.int64), d.astype(np.int64), off[pos], si.astype(np.int64), bi.astype(np.int64),
        lp_pos[pos] + lp_s[si] + lp_b[bi],
    )  # fmt: skip


def _params(cfg: MatchConfig, g: MatchGraph) -> tuple[FloatArray, IntArray]:
    """The kernel's float and int parameters (see :func:`~navpdr.matching._hmm_kernel.viterbi`)."""
    h = cfg.hmm
    par = np.array([
        1.0 / math.radians(cfg.heading.heading_sigma_deg) ** 2, cfg.heading.offgraph_floor, cfg.gnss.gnss_floor,
        h.hmm_bias_gain, cfg.heading.bias_max_deg, math.log(max(cfg.motion.uturn_prob, 1e-12)), h.hmm_slip_m,
        h.hmm_slip_p, h.hmm_cell_m, h.hmm_prune_nats, h.hmm_uturn_mid_p,
    ], dtype=np.float64)  # fmt: skip
    n_cells = math.ceil(float(g.edge_length_m.max()) / h.hmm_cell_m) + 1
    return par, np.array([h.hmm_beam, n_cells], dtype=np.int64)


@dataclass(frozen=True)
class KernelInput:
    """One Viterbi pass's kernel arguments (``viterbi(*args)``), its scale and bias grids (degrees) and its
    initial states."""

    args: tuple[object, ...]
    scales: FloatArray
    biases: FloatArray
    init: InitStates


def viterbi_args(g: MatchGraph, start: FilterStart, steps: StepArrays, cfg: MatchConfig, centre: float,
                 bias0_deg: float = 0.0) -> KernelInput:  # fmt: skip
    """The input of :func:`~navpdr.matching._hmm_kernel.viterbi` for one pass over ``steps`` with the scale
    grid around ``centre`` and the bias grid around ``bias0_deg`` (degrees)."""
    scales, biases = scale_grid(cfg, centre), bias_grid(cfg, bias0_deg)
    init = initial_states(g, start, cfg, scales, biases, centre)
    par, ipar = _params(cfg, g)
    gr = (g.cum_m, g.vx_m, g.vy_m, g.seg_bearing_deg, g.edge_base_m, g.edge_first_v, g.edge_nv)
    args = (
        gr, g.edge_length_m, g.edge_u, g.edge_v, g.adj_edge, g.adj_dir, g.degree,
        init.edge, init.dir, init.off_m, init.scale_i, init.bias_i, init.log_prior,
        scales, biases, steps.move_m, cfg.pauses.unseen_walk_sd * steps.unseen_m, steps.heading_deg,
        fix_model(steps, cfg), par, ipar,
        _hmm_kernel.heading_table(par[0], par[1]),
    )  # fmt: skip
    return KernelInput(args, scales, biases, init)


def decode(g: MatchGraph, start: FilterStart, steps: StepArrays, cfg: MatchConfig, centre: float,
           bias0_deg: float = 0.0) -> Decoded:  # fmt: skip
    """One Viterbi pass over ``steps`` with the scale grid around ``centre`` and the bias grid around
    ``bias0_deg``; the decoded rows."""
    kin = viterbi_args(g, start, steps, cfg, centre, bias0_deg)
    scales, biases, init = kin.scales, kin.biases, kin.init
    out = _hmm_kernel.viterbi(*kin.args)
    h_e, h_d, h_off, h_sc, h_b, h_par, h_via, h_fw, h_n, loglik, best = out
    idx, support = _hmm_kernel.backtrack(h_e, h_d, h_par, h_fw, h_n, best)
    rows = np.arange(1, h_e.shape[0])
    i0, j = int(idx[0]), idx[1:]
    on0 = (init.edge == init.edge[i0]) & (init.dir == init.dir[i0])
    w0 = np.exp(init.log_prior - init.log_prior.max())
    support[0] = float(w0[on0].sum() / w0.sum())
    cat = np.concatenate
    return Decoded(
        edge=cat([[init.edge[i0]], h_e[rows, j]]).astype(np.int64),
        dir=cat([[init.dir[i0]], h_d[rows, j]]).astype(np.int64),
        off_m=cat([[init.off_m[i0]], h_off[rows, j]]).astype(np.float64),
        via=cat([[-1], h_via[rows, j]]).astype(np.int64),
        bias_deg=cat([[biases[init.bias_i[i0]]], h_b[rows, j]]).astype(np.float64),
        scale=scales[cat([[init.scale_i[i0]], h_sc[rows, j]]).astype(np.int64)],
        support=support,
        loglik=np.asarray(loglik, dtype=np.float64),
        rows_edge=h_e,
        rows_logw=h_fw,
    )


def refit_scale(dec: Decoded, g: MatchGraph, steps: StepArrays, arc_m: FloatArray, turn_rows: IntArray) -> float:
    """The decoded path's own scale: its arc walked between the first and last turn rows over the PDR length
    walked there (× the pass's scale); the pass's scale when there are fewer than two turns."""
    if turn_rows.size < 2 or turn_rows[-1] - turn_rows[0] < 10:
        return float(np.median(dec.scale))
    a, b = int(turn_rows[0]), int(turn_rows[-1])
    pdr = float(np.sum(steps.move_m[a:b] * dec.scale[a + 1 : b + 1]))
    arc = float(arc_m[b] - arc_m[a])
    return float(np.median(dec.scale)) * arc / pdr if pdr > 0 else float(np.median(dec.scale))


def _placed(track: Track, network: MatchNetwork, g: MatchGraph, dec: Decoded, cfg: MatchConfig,
            gnss: Positions | None) -> tuple[LineagePath, FloatArray]:  # fmt: skip
    """The path of the decoded rows (the crossing builder's, with spur judgement) and each row's arc along
    it (the alignment's, when on)."""
    evidence = SpurEvidence.of(track, dec.bias_deg, cfg)
    walked = lineage_path(network, g, dec.edge, dec.dir, dec.off_m, dec.via, evidence, cfg.decoding)
    arc = walked.arc_m
    if cfg.alignment.align:
        arc = _aligned(track, network, g, walked.line, dec.bias_deg, dec.scale, arc, cfg, gnss)
    return walked, arc


def _result(track: Track, network: MatchNetwork, g: MatchGraph, dec: Decoded, cfg: MatchConfig,
            gnss: Positions | None) -> MatchResult:  # fmt: skip
    """The :class:`MatchResult` of the decoded rows (the same placement and decisions as the filter's)."""
    walked, arc = _placed(track, network, g, dec, cfg, gnss)
    k_steps, lag = len(track), cfg.runs.confidence_lag_steps
    row_of_step = np.clip(np.searchsorted(walked.arc_m, arc, side="right") - 1, 0, k_steps)
    support = dec.support[np.maximum.accumulate(row_of_step)]
    place = Placement(walked, arc, dec.bias_deg, dec.scale, support, dec.loglik)
    return placed_result(track, network, g, cfg, place,
                         lambda c: dec.onto_share(max(min(c.row + lag, k_steps), 1), c.onto_edge))  # fmt: skip


def match_track_hmm(
    track: Track, network: MatchNetwork, gnss: Positions | None = None, config: MatchConfig | None = None
) -> MatchResult:
    """Match ``track`` (with optional GNSS, used while good) onto ``network`` with the HMM matcher; the
    coverage checks are the caller's (:func:`navpdr.matching.match.match_track`)."""
    cfg = config or MatchConfig()
    g = graph_of(network)
    start = filter_start(track, network, cfg)
    steps = StepArrays.of(offline_inputs(track, network, gnss, cfg))
    centre, bias0 = start.scale_centre, 0.0
    dec = decode(g, start, steps, cfg, centre, bias0)
    unaligned = replace(cfg, alignment=replace(cfg.alignment, align=False))
    for _ in range(cfg.hmm.hmm_refits):
        walked, _arc = _placed(track, network, g, dec, unaligned, gnss)
        turns = np.array([c.row for c in walked.crossings if is_decision(g, c.node, 0.0, 0.0)], dtype=np.int64)
        centre = refit_scale(dec, g, steps, walked.arc_m, turns)
        bias0 = float(np.median(dec.bias_deg[1:]))
        dec = decode(g, start, steps, cfg, centre, bias0)
    res = _result(track, network, g, dec, cfg, gnss)
    res.info["method"] = "hmm"
    res.info["particles"] = 0  # no particle filter ran: the beam's size is hmm_beam_states
    res.info["hmm_beam_states"] = cfg.hmm.hmm_beam
    res.info["evidence_per_step"] = [round(float(dec.loglik.mean()), 4)]
    res.info["runs"] = 1 + cfg.hmm.hmm_refits
    res.info["run_kept"] = 0
    return res
