"""Path-constrained along-track alignment: where along the chosen path each PDR step lies.

The particle filter chooses the path (the edge sequence walked); where along it a step is placed is then a
one-dimensional problem. The path is unrolled into arc length s (metres from its start) and a hidden Markov
model over a grid of s (spacing ``MatchConfig.alignment.align_grid_m``) is solved by forward–backward:

* transition s_k = s_{k−1} + c_k·L_k·(1 + ε), c_k the filter's smoothed step scale, L_k the PDR step
  length (metres), ε ~ N(0, ``align_step_noise``) plus ``align_step_sigma_m`` of absolute noise (never
  backwards); each Gaussian move is split linearly between the two neighbouring grid cells, so the grid
  does not bias the mean move; mixed with a small probability ``align_slip`` of not moving along the path
  and the same of any move up to three steps' length, so that a stretch walked off the path (a spur the
  filter did not take, a square) or a path longer than the walk does not shift every other step;
* emission floor + (1 − floor)·exp(κ(cos Δ − 1)), Δ = (ψ_k − b_k) − the travel bearing of the path at s,
  ψ_k the PDR heading and b_k the smoothed heading bias (degrees), κ = 1/σ² for
  ``align_heading_sigma_deg``; times floor + exp(−d²/2σ²) for a GNSS fix at d metres from the path
  point (σ its accuracy);
* optionally (``align_guide_sigma_m`` > 0) times floor + exp(−(s − g_k)²/2σ²), g_k the filter's own
  smoothed arc position of step k: a loose leash that keeps the alignment near the filter where the
  headings say nothing (a path that misses a stretch the walker did, a long straight);
* optionally, where the walker stood still after step k (``pause_row``), times the pause likelihood
  floor + exp(−d²/2σ²), d the distance from the point ``pause_before_m`` before the nearest intersection
  along the path (pedestrians mostly stop at crossings; see :func:`navpdr.matching.pauses.pause_likelihood`);
* prior on s_0 a Gaussian around the filter's smoothed start.

With ``MatchConfig.corners.corner_radius_m`` > 0 the walker rounds the path's bends, so the grid and the moves are
in the distance walked w, each bend's cut shed between its tangent points (:func:`walked_arc_knots`), and
the emissions are read at the path's arc s(w).

The posterior mean of s_k is the step's arc position. The turns of the PDR heading pin it at every node
where the path bends (and the start's uncertainty and a step-scale error no longer shift whole stretches),
while the Gaussian moves spread a scale error evenly over the steps between two pins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from navpdr.geo import angle_diff_deg
from navpdr.matching import _align_kernel
from navpdr.matching.config import MatchConfig
from navpdr.matching.graph import MatchGraph
from navpdr.matching.pauses import pause_likelihood
from navpdr.network.polyline import after_many

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Gauss–Hermite (probabilists') nodes and weights used to discretise each step's Gaussian move.
_GH_Z, _GH_W = np.polynomial.hermite_e.hermegauss(9)
_GH_W = _GH_W / _GH_W.sum()
#: Largest full grid (rows × grid cells: the bound of the forward bands) of one pass; beyond it the grid is
#: coarsened (a long walk on a long path: 6 000 steps over 5 km would otherwise be 120 M cells at 0.25 m).
MAX_CELLS = 20_000_000
#: Rows placed within this many metres of either end of the path are no pins for the second pass.
_END_MARGIN_M = 5.0
#: Variance (m²) of a pin beyond the first pass's own: a walker cuts or widens a corner by about a metre.
_PIN_VAR_M2 = 1.0


@dataclass(frozen=True)
class PathLine:
    """A walked path as a chain of stays on edges, parameterised by arc length s (metres from its start).

    Stay i lies on ``edge[i]`` walked in ``dir[i]`` (+1 u → v, −1 v → u) from offset ``off0_m[i]`` (metres
    from u) for ``length_m[i]`` metres, and spans s in [``arc0_m[i]``, ``arc0_m[i] + length_m[i]``]."""

    edge: IntArray
    dir: IntArray
    off0_m: FloatArray
    length_m: FloatArray
    arc0_m: FloatArray

    @classmethod
    def from_stays(
        cls, edge: npt.ArrayLike, direction: npt.ArrayLike, off_from_m: npt.ArrayLike, off_to_m: npt.ArrayLike
    ) -> PathLine:
        """Stays given by edge, direction and the offsets (metres from u) they start and end at."""
        e = np.asarray(edge, dtype=np.int64)
        d = np.asarray(direction, dtype=np.int64)
        a = np.asarray(off_from_m, dtype=np.float64)
        b = np.asarray(off_to_m, dtype=np.float64)
        length = np.maximum(d * (b - a), 0.0)
        arc0 = np.concatenate([[0.0], np.cumsum(length)[:-1]]) if e.size else np.zeros(0)
        return cls(e, d, a, length, arc0)

    @property
    def total_m(self) -> float:
        """Arc length of the whole path (metres)."""
        return float(self.arc0_m[-1] + self.length_m[-1]) if self.edge.size else 0.0

    def stay_of(self, arc_m: npt.ArrayLike) -> IntArray:
        """Index of the stay holding each arc position (at a boundary: the later stay)."""
        s = np.asarray(arc_m, dtype=np.float64)
        return (after_many(self.arc0_m, s, 1, self.edge.size) - 1).astype(np.int64)

    def locate(self, g: MatchGraph, arc_m: npt.ArrayLike) -> PathPlace:
        """Where arc positions ``arc_m`` (metres, clipped to the path) lie on the graph (:class:`PathPlace`)."""
        s = np.clip(np.asarray(arc_m, dtype=np.float64), 0.0, self.total_m)
        i = self.stay_of(s)
        e = self.edge[i]
        d = self.dir[i]
        off = np.clip(self.off0_m[i] + d * (s - self.arc0_m[i]), 0.0, g.edge_length_m[e])
        return PathPlace(i, e, d, off)


@dataclass(frozen=True)
class PathPlace:
    """Arc positions of a :class:`PathLine` placed on the graph, one entry per position: the ``stay`` index
    holding it, its ``edge``, the direction ``dir`` walked (+1 u → v, −1 v → u) and ``offset_m`` (metres from
    the edge's u end)."""

    stay: IntArray
    edge: IntArray
    dir: IntArray
    offset_m: FloatArray


def walked_arc_knots(g: MatchGraph, path: PathLine, radius_m: float) -> tuple[FloatArray, FloatArray] | None:
    """Knots (s, w) of the piecewise-linear map between arc length along ``path`` (s, metres) and the
    distance a walker who rounds its bends covers (w, metres): each bend of θ between consecutive stays
    is rounded as the filter rounds it (:func:`navpdr.matching._kernels.corner_cut_m`, radius
    ``radius_m``), the cut taken off evenly over the arc's tangent points either side of the node. None
    when no bend is rounded."""
    from navpdr.matching._kernels import CORNER_HALF_SHARE, CORNER_MAX_DEG, corner_cut_m

    n = path.edge.size
    if radius_m <= 0.0 or n < 2:
        return None
    e, d = path.edge, path.dir
    end_off = path.off0_m + d * path.length_m
    arrive = g.travel_bearing(e[:-1], end_off[:-1], d[:-1])
    leave = g.travel_bearing(e[1:], path.off0_m[1:], d[1:])
    edge_len = g.edge_length_m[e]
    half_edge = CORNER_HALF_SHARE * np.minimum(edge_len[:-1], edge_len[1:])
    bend_deg = angle_diff_deg(leave, arrive)
    # one bend per stay boundary (a path has tens to hundreds): the filter's own scalar rule, for the same cut
    cut = np.array([corner_cut_m(float(b), radius_m, float(h)) for b, h in zip(bend_deg, half_edge, strict=True)])
    turn = np.radians(np.minimum(np.abs(bend_deg), CORNER_MAX_DEG))
    stay_half = CORNER_HALF_SHARE * np.minimum(path.length_m[:-1], path.length_m[1:])
    reach = np.minimum(radius_m * np.tan(0.5 * turn), stay_half)
    cut = np.minimum(cut, 1.8 * reach)  # a window squeezed by a short stay cannot shed more than it holds
    keep = cut > 1e-9
    if not keep.any():
        return None
    node_s = path.arc0_m[1:][keep]
    a, c = reach[keep], cut[keep]
    shed = np.cumsum(c)
    s_k = np.concatenate([[0.0], np.ravel(np.c_[node_s - a, node_s + a]), [path.total_m]])
    w_k = s_k - np.concatenate([[0.0], np.ravel(np.c_[shed - c, shed]), [shed[-1]]])
    return s_k, w_k


@dataclass(frozen=True)
class AlignParams:
    """The alignment's model (see the module docstring), as :meth:`from_config` reads it from a
    :class:`MatchConfig`: ``grid_m`` cell spacing (m); ``step_noise`` relative and ``step_sigma_m``
    absolute (m) step-length noise; ``heading_sigma_deg``; ``floor`` heading and leash likelihood floor;
    ``gnss_floor``; ``slip`` probability of not moving (and of any move up to three steps); ``guide_sigma_m``
    the leash to the filter's placement (0: none); ``refit`` and ``gait_prior`` (mean, sd per Hz) the
    step-scale refit; ``pause`` (metres before the node, σ m, share of pauses at intersections; share 0:
    off); ``corner_radius_m`` (0: corners as drawn); ``pin_sigma_m`` the posterior spread (m) under which a
    row counts as pinned for the refit; ``unseen_sd`` the relative spread of a distance walked unseen."""

    grid_m: float
    step_noise: float
    step_sigma_m: float
    heading_sigma_deg: float
    floor: float
    gnss_floor: float
    slip: float
    guide_sigma_m: float
    refit: bool
    gait_prior: tuple[float, float]
    pause: tuple[float, float, float]
    corner_radius_m: float
    pin_sigma_m: float
    unseen_sd: float = 0.5

    @classmethod
    def from_config(cls, cfg: MatchConfig) -> AlignParams:
        """The alignment parameters of ``cfg`` (its ``align_*``, ``offgraph_floor``, ``gnss_floor``,
        ``pause_*``, ``corner_radius_m`` and ``align_pin_sigma_m``)."""
        return cls(
            grid_m=cfg.alignment.align_grid_m,
            step_noise=cfg.alignment.align_step_noise,
            step_sigma_m=cfg.alignment.align_step_sigma_m,
            heading_sigma_deg=cfg.alignment.align_heading_sigma_deg,
            floor=cfg.heading.offgraph_floor,
            gnss_floor=cfg.gnss.gnss_floor,
            slip=cfg.alignment.align_slip,
            guide_sigma_m=cfg.alignment.align_guide_sigma_m,
            refit=cfg.alignment.align_refit,
            gait_prior=(cfg.alignment.align_gait_mean, cfg.alignment.align_gait_sigma),
            pause=(cfg.pauses.pause_before_m, cfg.pauses.pause_sigma_m, cfg.pauses.pause_node_share),
            corner_radius_m=cfg.corners.corner_radius_m,
            pin_sigma_m=cfg.alignment.align_pin_sigma_m,
            unseen_sd=cfg.pauses.unseen_walk_sd,
        )


def align(
    g: MatchGraph,
    path: PathLine,
    length_m: FloatArray,
    heading_deg: FloatArray,
    bias_deg: FloatArray,
    scale: FloatArray,
    start_arc_m: float,
    start_sigma_m: float,
    params: AlignParams,
    *,
    fix_step: IntArray | None = None,
    fix_xy: FloatArray | None = None,
    fix_sigma_m: FloatArray | None = None,
    guide_arc_m: FloatArray | None = None,
    cadence_dev_hz: FloatArray | None = None,
    pause_row: npt.ArrayLike | None = None,
    unseen_m: npt.ArrayLike | None = None,
) -> FloatArray:
    """Posterior mean arc position (metres along ``path``) of rows 0..K: the start and every step, under the
    model ``params`` (:class:`AlignParams`).

    ``length_m``, ``heading_deg`` (degrees from north), ``bias_deg`` and ``scale`` are per step (K,);
    ``start_arc_m`` ± ``start_sigma_m`` the prior of the start's arc position. GNSS (optional):
    ``fix_step`` (K,) index into ``fix_xy`` (F, 2, network frame metres) / ``fix_sigma_m`` (F,) of the fix
    at each step, −1 none. Non-decreasing by construction (no step moves backwards along the path).

    ``params.refit``: a second pass whose step scale before the first and after the last pin is refitted from all
    pins (see :func:`_refitted`; ``cadence_dev_hz`` (K,) the cadence deviation of each step, Hz,
    ``gait_prior`` (mean, sd) of the gait slope per Hz). The leash to ``guide_arc_m`` moves with the new
    scale there. Fewer than two pins: the first pass stands.

    ``pause_row`` (K,) bool: the walker stood still after that step, weighed by ``params.pause`` through
    :func:`navpdr.matching.pauses.pause_likelihood`. ``unseen_m`` (K,) metres (PDR scale) the walker may have
    walked unseen before each step, over a pause of the phone's sensors: added to that step's move with a
    relative spread ``params.unseen_sd``.

    ``params.corner_radius_m`` > 0: the walker rounds the path's bends (:func:`walked_arc_knots`), so the steps
    move along the distance walked w and each row is placed at the path's arc s(w); ``start_arc_m`` and
    ``guide_arc_m`` are arc positions s, as is the result."""
    p = params
    grid_m, step_noise, step_sigma_m, heading_sigma_deg = p.grid_m, p.step_noise, p.step_sigma_m, p.heading_sigma_deg
    floor, gnss_floor, slip, guide_sigma_m = p.floor, p.gnss_floor, p.slip, p.guide_sigma_m
    cue = _PauseCue(np.asarray(pause_row, dtype=np.bool_), *p.pause) if pause_row is not None else None
    unseen = None if unseen_m is None else (np.asarray(unseen_m, dtype=np.float64), p.unseen_sd)
    knots = walked_arc_knots(g, path, p.corner_radius_m)
    if knots is not None:
        start_arc_m = float(np.interp(start_arc_m, *knots))
        if guide_arc_m is not None:
            guide_arc_m = np.interp(guide_arc_m, *knots)
    mean, std, _ = _posterior(
        g, path, length_m, heading_deg, bias_deg, scale, start_arc_m, start_sigma_m, grid_m, step_noise,
        step_sigma_m, heading_sigma_deg, floor, fix_step, fix_xy, fix_sigma_m, gnss_floor, slip, guide_arc_m,
        guide_sigma_m, cue, knots, unseen,
    )  # fmt: skip
    if not p.refit:
        return _to_arc(mean, knots)
    length = np.asarray(length_m, dtype=np.float64)
    old = np.asarray(scale, dtype=np.float64)
    x = np.zeros_like(length) if cadence_dev_hz is None else np.asarray(cadence_dev_hz, dtype=np.float64)
    total_w = path.total_m if knots is None else float(knots[1][-1])
    pins = _pins(mean, std, p.pin_sigma_m, total_w, grid_m)
    walked = length if unseen is None else length + unseen[0]  # the unseen walk is walked at the same scale
    spread = None if unseen is None else unseen[1] * unseen[0]
    new = _refitted(mean, std, walked, old, x, p.gait_prior, pins, step_noise, spread)
    if new is None:
        return _to_arc(mean, knots)
    guide = None
    if guide_arc_m is not None:
        guide = np.asarray(guide_arc_m, dtype=np.float64) + _extra_distance(new, old, walked, pins)
    mean2, _, _ = _posterior(
        g, path, length, heading_deg, bias_deg, new, start_arc_m, start_sigma_m, grid_m, step_noise,
        step_sigma_m, heading_sigma_deg, floor, fix_step, fix_xy, fix_sigma_m, gnss_floor, slip, guide,
        guide_sigma_m, cue, knots, unseen,
    )  # fmt: skip
    return _to_arc(mean2, knots)


def _to_arc(walked_m: FloatArray, knots: tuple[FloatArray, FloatArray] | None) -> FloatArray:
    """Arc positions s (metres along the path) of distances walked w (metres; the identity without knots)."""
    if knots is None:
        return walked_m
    s_k, w_k = knots
    out: FloatArray = np.interp(walked_m, w_k, s_k)
    return out


class _PauseCue(NamedTuple):
    """Where the walker stood still (``row`` (K,) bool, per step) and the pause model of :func:`align`."""

    row: npt.NDArray[np.bool_]
    before_m: float
    sigma_m: float
    share: float


def _pins(mean: FloatArray, std: FloatArray, pin_sigma_m: float, total_m: float, grid_m: float) -> IntArray:
    """Rows 0..K that the first pass pins: in each run of consecutive rows with posterior sd <=
    ``pin_sigma_m`` the one with the least sd (a row near either end of the path may be certain only
    because the path ends there, so those are left out)."""
    margin = max(grid_m, _END_MARGIN_M)
    tight = np.flatnonzero((std <= pin_sigma_m) & (mean > margin) & (mean < total_m - margin))
    if tight.size == 0:
        return tight
    runs = np.split(tight, np.flatnonzero(np.diff(tight) > 1) + 1)
    return np.array([int(r[np.argmin(std[r])]) for r in runs], dtype=np.int64)


def _refitted(
    mean: FloatArray,
    std: FloatArray,
    length_m: FloatArray,
    scale: FloatArray,
    x: FloatArray,
    gait_prior: tuple[float, float],
    pins: IntArray,
    step_noise: float,
    spread_m: FloatArray | None = None,
) -> FloatArray | None:
    """Per-step scale (K,) for the second pass of :func:`align`, or None (fewer than two ``pins``, rows of
    :func:`_pins`, or a fit outside 0.5–2).

    Between the first and the last pin the scale stays the filter's (the pins there already place the
    steps). Before the first and after the last — where nothing but the scale places them — it is
    a + b·x_k, x_k the step's cadence deviation (Hz), fitted by weighted least squares to the aligned
    distances between consecutive pins, d = a·ΣL + b·Σx·L (each with variance: the pins' own, plus
    :data:`_PIN_VAR_M2` each, plus the steps' ``step_noise``, plus ``spread_m`` (K,) squared: the spread of
    a walk unseen over a sensor pause, metres, whose distance ``length_m`` includes), with the prior b/a ~
    N(``gait_prior``) (a single walk hardly tells the gait slope: its cadence varies too little)."""
    if pins.size < 2:
        return None
    cum_l = np.concatenate([[0.0], np.cumsum(length_m)])
    cum_xl = np.concatenate([[0.0], np.cumsum(x * length_m)])
    cum_l2 = np.concatenate([[0.0], np.cumsum(length_m**2)])
    i, j = pins[:-1], pins[1:]
    var = std[i] ** 2 + std[j] ** 2 + 2.0 * _PIN_VAR_M2 + step_noise**2 * (cum_l2[j] - cum_l2[i])
    if spread_m is not None and spread_m.any():
        cum_s2 = np.concatenate([[0.0], np.cumsum(spread_m**2)])
        var = var + cum_s2[j] - cum_s2[i]
    w = 1.0 / np.sqrt(var)
    g_mean, g_sd = gait_prior
    design = np.vstack([np.c_[cum_l[j] - cum_l[i], cum_xl[j] - cum_xl[i]] * w[:, None], [-g_mean / g_sd, 1.0 / g_sd]])
    target = np.concatenate([(mean[j] - mean[i]) * w, [0.0]])
    a, b = np.linalg.lstsq(design, target, rcond=None)[0]
    if not 0.5 < a < 2.0:
        return None
    out = scale.copy()
    rows = np.arange(1, length_m.size + 1)  # row of each step
    outside = (rows <= pins[0]) | (rows > pins[-1])
    out[outside] = a + b * x[outside]
    return out


def _extra_distance(new: FloatArray, old: FloatArray, length_m: FloatArray, pins: IntArray) -> FloatArray:
    """(K + 1,) metres the per-step scale ``new`` adds to ``old`` (times ``length_m``) per row: summed forwards
    from the last of ``pins`` (rows) and backwards from the first, 0 between them."""
    extra: FloatArray = np.concatenate([[0.0], np.cumsum((new - old) * length_m)])
    first, last = int(pins[0]), int(pins[-1])
    out = np.zeros_like(extra)
    out[last:] = extra[last:] - extra[last]
    out[:first] = extra[:first] - extra[first]
    return out


def _posterior(
    g: MatchGraph,
    path: PathLine,
    length_m: FloatArray,
    heading_deg: FloatArray,
    bias_deg: FloatArray,
    scale: FloatArray,
    start_arc_m: float,
    start_sigma_m: float,
    grid_m: float,
    step_noise: float,
    step_sigma_m: float,
    heading_sigma_deg: float,
    floor: float,
    fix_step: IntArray | None,
    fix_xy: FloatArray | None,
    fix_sigma_m: FloatArray | None,
    gnss_floor: float,
    slip: float,
    guide_arc_m: FloatArray | None,
    guide_sigma_m: float,
    cue: _PauseCue | None = None,
    knots: tuple[FloatArray, FloatArray] | None = None,
    unseen: tuple[FloatArray, float] | None = None,
) -> tuple[FloatArray, FloatArray, float]:
    """Forward–backward over the grid of distance walked w (the path's arc s, or with ``knots`` (s, w) of
    :func:`walked_arc_knots` the walker's distance round its bends): posterior mean and standard deviation
    (metres of w) of rows 0..K and the evidence (log-likelihood of all emissions), by the compiled banded
    kernel (:mod:`navpdr.matching._align_kernel`). ``start_arc_m`` and ``guide_arc_m`` are in w. The grid
    is coarsened to keep the full grid within :data:`MAX_CELLS`. ``unseen`` (metres per step, relative
    spread): a distance walked unseen before a step, added to its move (see :func:`align`)."""
    k_steps = int(np.asarray(length_m).size)
    total = path.total_m if knots is None else float(knots[1][-1])
    grid_m = max(grid_m, total / max(MAX_CELLS // (k_steps + 1) - 1, 1))
    n = max(math.ceil(total / grid_m) + 1, 1)
    w_grid = np.minimum(np.arange(n) * grid_m, total)
    s = w_grid if knots is None else np.interp(w_grid, knots[1], knots[0])
    if n == 1 or k_steps == 0:
        return np.full(k_steps + 1, float(w_grid[0])), np.zeros(k_steps + 1), 0.0
    at = path.locate(g, s)
    e, d, off = at.edge, at.dir, at.offset_m
    travel = np.radians(g.travel_bearing(e, off, d))
    kappa = 1.0 / math.radians(heading_sigma_deg) ** 2
    want = np.radians(np.asarray(heading_deg, dtype=np.float64) - np.asarray(bias_deg, dtype=np.float64))
    mu_m = np.maximum(np.asarray(scale, dtype=np.float64) * np.asarray(length_m, dtype=np.float64), 0.0)
    sig_m = np.hypot(step_noise * mu_m, step_sigma_m)
    if unseen is not None and unseen[0].any():
        extra = np.maximum(np.asarray(scale, dtype=np.float64) * unseen[0], 0.0)
        mu_m, sig_m = mu_m + extra, np.hypot(sig_m, unseen[1] * extra)
    kern = _align_kernel.move_kernels(mu_m, sig_m, grid_m, slip, _GH_Z, _GH_W)
    sig0 = max(float(start_sigma_m), grid_m)
    alpha0 = np.exp(-0.5 * ((w_grid - float(start_arc_m)) / sig0) ** 2) + 1e-300
    alpha0 /= alpha0.sum()
    fx, fy, fs = np.full(k_steps, np.nan), np.full(k_steps, np.nan), np.full(k_steps, np.nan)
    if fix_step is not None and fix_xy is not None and fix_sigma_m is not None and fix_xy.shape[0]:
        has = fix_step >= 0
        fx[has], fy[has], fs[has] = fix_xy[fix_step[has], 0], fix_xy[fix_step[has], 1], fix_sigma_m[fix_step[has]]
    use_guide = guide_arc_m is not None and guide_sigma_m > 0
    guide = np.asarray(guide_arc_m[1:], dtype=np.float64) if guide_arc_m is not None else np.zeros(k_steps)
    if cue is not None and cue.share > 0 and cue.row.any():
        node_arcs = intersection_arcs_m(g, path)
        p_row, p_lik = cue.row, pause_likelihood(s, node_arcs, cue.before_m, cue.sigma_m, cue.share)
    else:
        p_row, p_lik = np.zeros(k_steps, dtype=np.bool_), np.ones(n)
    arc, sq, evidence = _align_kernel.forward_backward(
        w_grid, np.cos(travel), np.sin(travel), g.point(e, off), want, kern, alpha0, kappa, floor, fx, fy, fs,
        gnss_floor, guide, guide_sigma_m if use_guide else 0.0, p_lik, p_row,
    )  # fmt: skip
    std = np.sqrt(np.maximum(sq - arc * arc, 0.0))
    return np.minimum.accumulate(arc[::-1])[::-1], std, float(evidence)


def intersection_arcs_m(g: MatchGraph, path: PathLine, min_degree: int = 3) -> FloatArray:
    """Sorted arc positions (metres along ``path``) where it passes a node of degree >= ``min_degree``.

    A stay that starts (ends) at an end of its edge starts (ends) at that end's node; stays that start or
    end mid-edge (the walk's start and end, a turn back) add no node there."""
    if path.edge.size == 0:
        return np.zeros(0)
    e, d = path.edge, path.dir
    length = g.edge_length_m[e]
    end_off = path.off0_m + d * path.length_m
    tol = 1e-6 + 1e-9 * length
    first = np.where(d > 0, g.edge_u[e], g.edge_v[e])  # node a stay walking from its edge's start meets
    last = np.where(d > 0, g.edge_v[e], g.edge_u[e])
    starts_at_node = np.where(d > 0, path.off0_m <= tol, path.off0_m >= length - tol)
    ends_at_node = np.where(d > 0, end_off >= length - tol, end_off <= tol)
    arcs = np.concatenate(
        [path.arc0_m[starts_at_node & (g.degree[first] >= min_degree)],
         (path.arc0_m + path.length_m)[ends_at_node & (g.degree[last] >= min_degree)]]
    )  # fmt: skip
    return np.unique(arcs)
