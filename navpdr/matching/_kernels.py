"""Compiled (numba) per-step kernels of the particle filter: one loop over particles per step.

These kernels fuse the whole update of :mod:`navpdr.matching.filter` (resampling, drift, move, node exits,
heading, GNSS and pause likelihood) into one loop over particles; its model parameters come as one
:class:`KernelParams` built by :func:`params`, each part of the :class:`~navpdr.matching.config.MatchConfig`
giving its own entries.

Randomness: every filter owns a xoshiro256++ generator (four uint64 words in a small array it holds;
normals by the ziggurat method); nothing is shared between filters, so two filters with the same seed
and inputs are bit-identical whatever runs beside them.

Flat inputs (built once per :class:`MatchGraph` by :func:`pack_graph`):

* ``gf`` float64: edge length (E), edge base distance (E), vertex cumulative distance (V), vertex east
  (V), north (V) metres, travel bearing table (3V + 2, degrees), departure bearings (N·D, degrees);
* ``gi`` int64: edge u (E), v (E), first vertex + 1 (E), last segment's first vertex + 1 (E), incident
  edge (N·D, −1 padding), leaving direction (N·D);
* ``dims`` int64: E, V, N, D.

State ``fs`` (11, P) float64 rows: offset m, bias deg, step-length scale, distance walked m, normalised
weight, gait slope (relative change of step length per Hz of cadence), the step's effective scale
(scale × (1 + slope × cadence deviation), what the history records as the particle's scale), the mean
of the particle's GNSS error estimate east, north (metres; Rao-Blackwellised, see
:meth:`navpdr.matching.filter.ParticleFilter.step`), and the turn in progress (:func:`_turning`): steps
spent turning round (0: not turning) and the side it turns to (+1 clockwise, −1 anticlockwise, 0 not yet
known);
``st`` (4, P) int64 rows: edge, direction (±1), node crossed this step (−1), resampling parent.
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING, Any, NamedTuple

import numba as nb
import numpy as np
import numpy.typing as npt

from navpdr.network import polyline

if TYPE_CHECKING:
    from navpdr.matching.config import MatchConfig

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

MAX_HOPS = 64
#: Bends sharper than this (degrees) are rounded as this one (a walker cuts a hairpin no more than a corner).
CORNER_MAX_DEG = 120.0
#: A change of direction beyond this (degrees) is a turn back, rounded by nobody.
CORNER_BACK_DEG = 160.0
#: A rounded bend's tangent points lie at most this share of the shorter of its two ways from the node.
CORNER_HALF_SHARE = 0.45

# rows of the state arrays
OFF, BIAS, SCALE, DIST, W, GAIT, EFF, GBX, GBY, TURN, TSIDE, THEAD, TCALM, TAGREE, THEAD2 = range(15)
N_FLOAT_ROWS = 15
#: The turn state rows (steps, side, last corrected heading, calm steps, agreeing steps, the heading before).
TURN_ROWS = 6
EDGE, DIR, VIA, PARENT = range(4)


class KernelParams(NamedTuple):
    """The filter kernels' model parameters, by name (numba takes a NamedTuple of floats as one argument).

    ``k_head``/``k_turn`` von Mises concentrations of the heading likelihood and the exit choice (1/rad²);
    ``ess_min`` resample below this effective sample size (particles); ``rough_scale``, ``rough_bias``
    (degrees), ``rough_off`` (metres), ``rough_gait`` (per Hz) roughening standard deviations after resampling;
    ``bias_walk`` (degrees) and ``scale_walk`` random-walk steps; ``bias_max`` (degrees), ``scale_lo``,
    ``scale_hi``, ``gait_max`` (per Hz) bounds; ``step_noise`` relative noise of each step length;
    ``uturn_mid`` per-step probability of turning back mid-edge, ``uturn`` prior of turning back at a node,
    ``turn_floor`` least share of any exit; ``relock_lik``, ``relock_steps``, ``relock_share`` the re-lock
    (see :class:`~navpdr.matching.config.Heading`); ``off_floor``, ``gnss_floor`` likelihood floors;
    ``pause_sigma`` and ``pause_before`` (metres), ``pause_floor`` of the pause likelihood (nan: cue off);
    ``unseen_sd`` the relative spread of the distance walked unseen over a pause of the phone's sensors;
    ``corner_r`` (metres) the radius walkers round bends on (0: corners as drawn); ``adapt_min`` the adaptive
    particle count's least count (0: every step steps all particles) and ``adapt_near`` (metres) how near the
    node ahead a particle brings the full count back (see :func:`target_count`); the turn in progress
    (:func:`_turning`): ``tr_steps`` its longest duration (steps; 0: off), ``tr_height`` the height of its
    heading likelihood (:func:`sweep_agree`), ``tr_adv`` the share of a step a turning particle advances,
    ``tr_tol`` (degrees) how near the reverse bearing the heading ends it, ``tr_mid`` the heading-driven
    per-step probability of starting one mid-edge, not within ``tr_mid_clear`` (metres) of the node ahead;
    ``tr_settle`` (steps; 0: off) how many steps the heading must turn less than ``tr_rate`` (degrees per
    step) before the turn ends by the exit it agrees with (:func:`_settled_turning`), that rate taken over
    one stride (two steps) when ``tr_stride`` > 0;
    ``tr_quick`` (steps; 0: off) a turn whose heading is at the reverse bearing within that many steps of
    its start ends at once, reversed (a quick turn back does not wait for the heading to settle);
    ``tr_give_up`` > 0: a heading settled on no way ends the turn as the particle arrived, and with
    ``tr_give_up_walk`` > 0 it walks on the steps it spent turning (it was walking on, not turning round).
    """

    k_head: float
    k_turn: float
    ess_min: float
    rough_scale: float
    rough_bias: float
    rough_off: float
    bias_walk: float
    bias_max: float
    scale_walk: float
    scale_lo: float
    scale_hi: float
    step_noise: float
    uturn_mid: float
    uturn: float
    uturn_mid_q: float
    uturn_q: float
    turn_floor: float
    relock_lik: float
    relock_steps: float
    relock_share: float
    off_floor: float
    gnss_floor: float
    rough_gait: float
    gait_max: float
    pause_sigma: float
    pause_before: float
    pause_floor: float
    unseen_sd: float
    corner_r: float
    adapt_min: float
    adapt_near: float
    tr_steps: float
    tr_height: float
    tr_adv: float
    tr_tol: float
    tr_mid: float
    tr_mid_clear: float
    tr_settle: float
    tr_rate: float
    tr_stride: float
    tr_quick: float
    tr_give_up: float
    tr_give_up_walk: float


def params(cfg: MatchConfig, n_particles: int, scale_lo: float, scale_hi: float) -> KernelParams:
    """The kernels' parameters: each part of ``cfg`` gives its own entries (:meth:`Part.kernel
    <navpdr.matching.config.Part.kernel>`; κ in 1/rad², the rest as configured), plus this filter's
    resampling threshold ``ess_min`` (particles) and step-scale bounds."""
    entries: dict[str, float] = {}
    for part in cfg.parts().values():
        entries.update(part.kernel())
    ess_min = cfg.particles.resample_ess * n_particles
    return KernelParams(ess_min=ess_min, scale_lo=float(scale_lo), scale_hi=float(scale_hi), **entries)


_PACKS: weakref.WeakKeyDictionary[Any, tuple[FloatArray, IntArray, IntArray]] = weakref.WeakKeyDictionary()


def pack_graph(g: Any) -> tuple[FloatArray, IntArray, IntArray]:
    """(gf, gi, dims) flat arrays of a :class:`MatchGraph` for the kernels (cached per graph object)."""
    got = _PACKS.get(g)
    if got is not None:
        return got
    n_e, n_v = int(g.edge_u.size), int(g.cum_m.size)
    n_n, d = (int(x) for x in g.adj_edge.shape)
    gf = np.concatenate(
        [g.edge_length_m, g.edge_base_m, g.cum_m, g.vx_m, g.vy_m, g.travel_deg, g.adj_bearing_deg.ravel()]
    ).astype(np.float64)
    gi = np.concatenate(
        [g.edge_u, g.edge_v, g.edge_first_v + 1, g.edge_last_seg + 1, g.adj_edge.ravel(), g.adj_dir.ravel()]
    ).astype(np.int64)
    out = (gf, gi, np.array([n_e, n_v, n_n, d], dtype=np.int64))
    _PACKS[g] = out
    return out


def seed_state(seed: int) -> npt.NDArray[np.uint64]:
    """Initial xoshiro256++ state (4 uint64, never all zero) for ``seed``."""
    s = np.asarray(np.random.SeedSequence(int(seed)).generate_state(4, np.uint64), dtype=np.uint64)
    if not s.any():
        s[0] = 1
    return s


# --------------------------------------------------------------------------------------------- random
# Ziggurat tables for the standard normal (Marsaglia & Tsang 2000, 128 layers, in Doornik's 2005 "ZIGNOR"
# form: a uniform on (−1, 1) and a 7-bit layer index per try, exact by rejection)
_ZIG_C = 128
_ZIG_R = 3.442619855899
_ZIG_V = 9.91256303526217e-3


def _zig_tables() -> tuple[FloatArray, FloatArray]:
    x = np.zeros(_ZIG_C + 1)
    f = math.exp(-0.5 * _ZIG_R * _ZIG_R)
    x[0] = _ZIG_V / f
    x[1] = _ZIG_R
    for i in range(2, _ZIG_C):
        x[i] = math.sqrt(-2.0 * math.log(_ZIG_V / x[i - 1] + f))
        f = math.exp(-0.5 * x[i] * x[i])
    x[_ZIG_C] = 0.0
    return x, x[1:] / x[:-1]


_ZIG_X, _ZIG_RATIO = _zig_tables()


@nb.njit(cache=True)
def _nx(s0: Any, s1: Any, s2: Any, s3: Any) -> Any:
    """One xoshiro256++ output (Blackman & Vigna 2018) and the next state (kept in registers by callers)."""
    r = ((s0 + s3) << np.uint64(23)) | ((s0 + s3) >> np.uint64(41))
    r += s0
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    return r, s0, s1, s2, s3


@nb.njit(cache=True)
def _u53(r: Any) -> float:
    """Uniform on [0, 1) from the top 53 bits of a 64-bit output."""
    return float(np.int64(r >> np.uint64(11))) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True)
def fill_uniform(s: Any, out: Any) -> None:
    """Fill ``out`` with uniforms on [0, 1) from generator state ``s`` (4 uint64, updated)."""
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    for i in range(out.size):
        r, s0, s1, s2, s3 = _nx(s0, s1, s2, s3)
        out[i] = _u53(r)
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3


@nb.njit(cache=True)
def fill_normal(s: Any, out: Any) -> None:
    """Fill ``out`` with standard normals (ziggurat) from generator state ``s`` (updated)."""
    zx, zr = _ZIG_X, _ZIG_RATIO
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    for k in range(out.size):
        while True:
            r, s0, s1, s2, s3 = _nx(s0, s1, s2, s3)
            u = 2.0 * _u53(r) - 1.0
            i = np.int64(r & np.uint64(127))
            if abs(u) < zr[i]:
                z = u * zx[i]
                break
            if i == 0:  # the tail beyond R (Marsaglia 1964)
                while True:
                    r, s0, s1, s2, s3 = _nx(s0, s1, s2, s3)
                    a = math.log(1.0 - _u53(r)) / _ZIG_R
                    r, s0, s1, s2, s3 = _nx(s0, s1, s2, s3)
                    b = math.log(1.0 - _u53(r))
                    if -2.0 * b >= a * a:
                        break
                z = a - _ZIG_R if u < 0 else _ZIG_R - a
                break
            x = u * zx[i]
            f0 = math.exp(-0.5 * (zx[i] * zx[i] - x * x))
            f1 = math.exp(-0.5 * (zx[i + 1] * zx[i + 1] - x * x))
            r, s0, s1, s2, s3 = _nx(s0, s1, s2, s3)
            if f1 + _u53(r) * (f0 - f1) < 1.0:
                z = x
                break
        out[k] = z
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3


@nb.njit(cache=True, inline="always")
def _uniform(s: Any) -> float:
    """One uniform on [0, 1) (the same stream as :func:`fill_uniform`; no array allocated: it is drawn inside
    the move's loop over particles, at a node crossing's second hop)."""
    r, s0, s1, s2, s3 = _nx(s[0], s[1], s[2], s[3])
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3
    return _u53(r)


@nb.njit(cache=True)
def _normal(s: Any) -> float:
    """One standard normal (the same stream as :func:`fill_normal`)."""
    out = np.empty(1)
    fill_normal(s, out)
    return float(out[0])


@nb.njit(cache=True)
def draw(s: Any, n: int, normal: bool) -> Any:
    """``n`` single draws (uniform [0, 1) or standard normal) from a generator state (for tests)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = _normal(s) if normal else _uniform(s)
    return out


# ------------------------------------------------------------------------------------------- geometry
@nb.njit(cache=True)
def _agree(diff_deg: float, kappa: float) -> float:
    """von Mises agreement exp(κ(cos Δ − 1)), Δ in degrees (any range: cos is periodic)."""
    return math.exp(kappa * (math.cos(diff_deg * (math.pi / 180.0)) - 1.0))


@nb.njit(cache=True)
def corner_cut_m(turn_deg: float, radius_m: float, half_m: float) -> float:
    """Metres a walker saves on the graph's path by rounding a bend of ``turn_deg`` (degrees, any sign) on an
    arc of ``radius_m``: r (2 tan(θ/2) − θ), θ capped at :data:`CORNER_MAX_DEG`, r no wider than an arc
    whose tangent points lie ``half_m`` metres either side of the node (half the shorter way); 0 for a
    turn back (|θ| > :data:`CORNER_BACK_DEG`: the walker turns round where they stand)."""
    a = abs((turn_deg + 180.0) % 360.0 - 180.0)
    if radius_m <= 0.0 or a > CORNER_BACK_DEG or a <= 0.0:
        return 0.0
    t = min(a, CORNER_MAX_DEG) * (math.pi / 180.0)
    tan_half = math.tan(0.5 * t)
    r = min(radius_m, max(half_m, 0.0) / tan_half)
    return r * (2.0 * tan_half - t)


@nb.njit(cache=True)
def _arrival_deg(cum: Any, base: Any, fv1: Any, ls1: Any, travel: Any, e: int, de: int, ln: float) -> float:
    """Travel bearing (degrees) at the end of edge ``e`` (length ``ln``) walked in direction ``de``."""
    j, _g = _seg1(cum, base, fv1, ls1, e, ln if de > 0 else 0.0)
    return float(travel[3 * j + de])


# The helpers the per-particle loops call with arrays (here and below: ``_seg1``, ``_xy``, ``_exit_slot``,
# ``_cross_nodes``, ``_mid_turn_back``, ``_pause_lik``, ``_degree``) are inlined into their callers at numba's
# IR level (``inline="always"``): as separate functions each call paid the arrays' reference counting and
# ``_cross_nodes`` rebuilt the graph views, 0.57–0.76 µs per particle crossing a node against 0.23–0.26 µs inlined
# (i22o, docs/matcher.md "The online p99"). The same operations in the same order: results bit-identical.
_after_one = nb.njit(cache=True, inline="always")(polyline.after_one)
_lerp_one = nb.njit(cache=True, inline="always")(polyline.lerp_one)


@nb.njit(cache=True, inline="always")
def _seg1(cum: Any, base: Any, fv1: Any, ls1: Any, e: int, off: float) -> tuple[int, float]:
    """(j, g): g = global distance (metres) of offset ``off`` on edge ``e``; j = 1 + the segment start vertex,
    :func:`navpdr.network.polyline.after_one` within the edge's own vertices ``fv1[e] .. ls1[e]``."""
    g = base[e] + off
    return _after_one(cum, fv1[e], ls1[e], g), g


@nb.njit(cache=True, inline="always")
def _xy(cum: Any, vx: Any, vy: Any, j: int, g: float) -> tuple[float, float]:
    """Point (metres) at global distance ``g`` on the segment starting at vertex ``j - 1``
    (:func:`navpdr.network.polyline.lerp_one`)."""
    return _lerp_one(cum, vx, vy, j - 1, g)


class GraphViews(NamedTuple):
    """Named views into the packed graph of :func:`pack_graph` (what :func:`_views` returns; numba builds it
    as a tuple of array views): edge ``length`` and ``base`` distance (E, metres), vertex cumulative distance
    ``cum``, east ``vx`` and north ``vy`` (V, metres), the ``travel`` bearing table (3V + 2, degrees), the
    departure bearings ``adj_brg`` (N·D, degrees); edge ends ``eu``, ``ev``, first vertex + 1 ``fv1`` and last
    segment + 1 ``ls1`` (E), incident edge ``adj_e`` (N·D, −1 padding) and leaving direction ``adj_d``."""

    length: Any
    base: Any
    cum: Any
    vx: Any
    vy: Any
    travel: Any
    adj_brg: Any
    eu: Any
    ev: Any
    fv1: Any
    ls1: Any
    adj_e: Any
    adj_d: Any


@nb.njit(cache=True)
def _views(gf: Any, gi: Any, dims: Any) -> GraphViews:
    """The :class:`GraphViews` of the packed graph ``gf``, ``gi``, ``dims`` (no copies)."""
    n_e, n_v, n_n, d = dims[0], dims[1], dims[2], dims[3]
    a = 0
    length = gf[a : a + n_e]
    a += n_e
    base = gf[a : a + n_e]
    a += n_e
    cum = gf[a : a + n_v]
    a += n_v
    vx = gf[a : a + n_v]
    a += n_v
    vy = gf[a : a + n_v]
    a += n_v
    travel = gf[a : a + 3 * n_v + 2]
    a += 3 * n_v + 2
    adj_brg = gf[a : a + n_n * d]
    b = 0
    eu = gi[b : b + n_e]
    b += n_e
    ev = gi[b : b + n_e]
    b += n_e
    fv1 = gi[b : b + n_e]
    b += n_e
    ls1 = gi[b : b + n_e]
    b += n_e
    adj_e = gi[b : b + n_n * d]
    b += n_n * d
    adj_d = gi[b : b + n_n * d]
    return GraphViews(length, base, cum, vx, vy, travel, adj_brg, eu, ev, fv1, ls1, adj_e, adj_d)


@nb.njit(cache=True)
def travel_bearing(gf: Any, gi: Any, dims: Any, edge: Any, off: Any, direction: Any) -> Any:
    """(m,) travel bearing, degrees, as :meth:`MatchGraph.travel_bearing` (offsets within their edge)."""
    v = _views(gf, gi, dims)
    base, cum, travel, fv1, ls1 = v.base, v.cum, v.travel, v.fv1, v.ls1
    out = np.empty(edge.size)
    for i in range(edge.size):
        j, _g = _seg1(cum, base, fv1, ls1, edge[i], off[i])
        out[i] = travel[3 * j + direction[i]]
    return out


@nb.njit(cache=True)
def point(gf: Any, gi: Any, dims: Any, edge: Any, off: Any) -> Any:
    """(m, 2) east/north metres, as :meth:`MatchGraph.point` (offsets clipped to their edge first)."""
    v = _views(gf, gi, dims)
    length, base, cum, vx, vy, fv1, ls1 = v.length, v.base, v.cum, v.vx, v.vy, v.fv1, v.ls1
    out = np.empty((edge.size, 2))
    for i in range(edge.size):
        e = edge[i]
        o = min(max(off[i], 0.0), length[e])
        j, g = _seg1(cum, base, fv1, ls1, e, o)
        out[i, 0], out[i, 1] = _xy(cum, vx, vy, j, g)
    return out


@nb.njit(cache=True, inline="always")
def _exit_slot(
    adj_e: Any, adj_d: Any, adj_brg: Any, cum: Any, node: int, d: int, e: int, de: int, h: float, u01: float, par: Any
) -> tuple[int, float]:
    """(slot, prior / proposal) of the exit taken at ``node`` by a particle arriving along ``e`` in direction
    ``de``. The model's exit probability is ∝ prior · (floor + von Mises agreement of the exit bearing with the
    corrected look-ahead heading ``h``), the prior of turning back ``uturn_prob``; the exit is drawn from the
    same rule with the turn-back prior ``uturn_q`` (the proposal; ``uturn_q`` ≤ 0: the model itself, ratio 1)
    and the ratio of the two probabilities of the exit drawn is the weight correction. ``u01`` the uniform
    draw; ``cum`` scratch of length d."""
    base = node * d
    uq = par.uturn_q if par.uturn_q > 0.0 else par.uturn
    tot = 0.0
    tot_p = 0.0
    back = -1
    for s in range(d):
        ce = adj_e[base + s]
        wt = 0.0
        if ce >= 0:
            agree = par.turn_floor + _agree(adj_brg[base + s] - h, par.k_turn)
            if ce == e and adj_d[base + s] == -de:
                back = s
                if par.tr_steps > 0.0:  # turning round: the walker heads sideways first
                    agree = par.turn_floor + _agree(_off_half_deg(h - adj_brg[base + s]), par.k_turn)
                wt = uq * agree
                tot_p += par.uturn * agree
            else:
                wt = agree
                tot_p += agree
        tot += wt
        cum[s] = tot
    u = u01 * tot
    slot = 0
    for s in range(d):
        if cum[s] < u:
            slot += 1
    slot = min(slot, d - 1)
    if uq == par.uturn or tot_p <= 0.0:
        return slot, 1.0
    ratio = tot / tot_p  # p_s / q_s for an exit whose prior is the same in both
    if slot == back:
        ratio *= par.uturn / uq
    return slot, ratio


@nb.njit(cache=True)
def cross_with(gf: Any, gi: Any, dims: Any, par: Any, edge: Any, off: Any, direction: Any, h: Any, u01: Any) -> Any:
    """Node crossings of particles (edge, off past an end or not, direction) with look-ahead headings
    ``h`` (ahead − bias, degrees) and given uniforms ``u01`` (P, MAX_HOPS): (edge, off, dir, via) — the
    filter's crossing rule with its draws supplied (for tests against a reference)."""
    v = _views(gf, gi, dims)
    length, base, cum, travel = v.length, v.base, v.cum, v.travel
    adj_brg, eu, ev, fv1, ls1, adj_e, adj_d = v.adj_brg, v.eu, v.ev, v.fv1, v.ls1, v.adj_e, v.adj_d
    n, d = edge.size, dims[3]
    radius = par.corner_r
    scratch = np.empty(d)
    e_out, o_out, d_out, v_out = edge.copy(), off.copy(), direction.copy(), np.full(n, -1, np.int64)
    for i in range(n):
        e, o, de, via = e_out[i], o_out[i], d_out[i], -1
        ln = length[e]
        hops = 0
        while (o > ln or o < 0.0) and hops < MAX_HOPS:
            if de > 0:
                node, rem = ev[e], o - ln
            else:
                node, rem = eu[e], -o
            slot, _ratio = _exit_slot(adj_e, adj_d, adj_brg, scratch, node, d, e, de, h[i], u01[i, hops], par)
            if radius > 0.0:
                arrive = _arrival_deg(cum, base, fv1, ls1, travel, e, de, ln)
                half = CORNER_HALF_SHARE * min(ln, length[adj_e[node * d + slot]])
                rem += corner_cut_m(adj_brg[node * d + slot] - arrive, radius, half)
            e, de = adj_e[node * d + slot], adj_d[node * d + slot]
            ln = length[e]
            o = rem if de > 0 else ln - rem
            via = node
            hops += 1
        if o > ln or o < 0.0:
            o = min(max(o, 0.0), ln)
        e_out[i], o_out[i], d_out[i], v_out[i] = e, o, de, via
    return e_out, o_out, d_out, v_out


# ---------------------------------------------------------------------------------------------- step
@nb.njit(cache=True, inline="always")
def _degree(adj_e: Any, node: int, d: int) -> int:
    """Number of edges incident to ``node`` (the adjacency table's row, −1 padding)."""
    k = 0
    for j in range(d):
        if adj_e[node * d + j] >= 0:
            k += 1
    return k


@nb.njit(cache=True, inline="always")
def _pause_lik(ln: float, off: float, direction: int, u: int, v: int, adj_e: Any, d: int, par: Any) -> float:
    """Relative likelihood that a walker standing at offset ``off`` (metres from u) of an edge of length
    ``ln``, facing ``direction``, paused there: (floor + exp(−x²/2σ²)) / (1 + floor), x the distance from the
    point ``PAUSE_BEFORE`` metres before the edge's end node ahead (or past the one behind) when that node
    is an intersection (degree >= 3); the floor alone when neither is."""
    sig, before, fl = par.pause_sigma, par.pause_before, par.pause_floor
    if direction > 0:
        ahead, behind, n_ahead, n_behind = ln - off, off, v, u
    else:
        ahead, behind, n_ahead, n_behind = off, ln - off, u, v
    x = math.inf
    if _degree(adj_e, n_ahead, d) >= 3:
        x = abs(ahead - before)
    if _degree(adj_e, n_behind, d) >= 3:
        x = min(x, behind + before)
    near = math.exp(-0.5 * (x / sig) ** 2) if x < math.inf else 0.0
    out: float = (fl + near) / (1.0 + fl)
    return out


@nb.njit(cache=True)
def _wrap(x_deg: float) -> float:
    """``x_deg`` wrapped to [−180, 180) degrees."""
    return (x_deg + 180.0) % 360.0 - 180.0


@nb.njit(cache=True)
def _off_half_deg(diff_deg: float) -> float:
    """Degrees by which a heading ``diff_deg`` off the reverse bearing is more than 90° off it: 0 for any
    heading turned at least 90° from the arrival bearing, up to 90 for one straight on."""
    return max(abs(_wrap(diff_deg)) - 90.0, 0.0)


@nb.njit(cache=True)
def sweep_agree(heading_deg: float, arrive_deg: float, side: float, kappa: float, height: float) -> float:
    """Heading agreement of a particle turning round (:func:`_turning`): ``height`` × the von Mises
    agreement (κ ``kappa``, 1/rad²) of the corrected heading with the nearest bearing of the sweep from the
    arrival bearing ``arrive_deg`` round to the reverse one, clockwise for ``side`` +1, anticlockwise for −1;
    ``height`` / 2 for ``side`` 0 (the sweep's side not yet known: every heading is on one of the two).
    ``height`` is the density of a heading spread evenly over a half circle relative to the peak of the
    heading likelihood's (σ √(2/π), σ its spread in radians), so a sweep explains a heading
    on it less well than a way pointing that way does, as a broad density must."""
    if side == 0.0:
        return 0.5 * height
    x = side * _wrap(heading_deg - arrive_deg)
    if x >= 0.0:
        return height
    return height * _agree(min(-x, 180.0 + x), kappa)


@nb.njit(cache=True)
def _turning(
    par: Any,
    length: Any,
    adj_e: Any,
    d: int,
    eu: Any,
    ev: Any,
    e: int,
    o: float,
    de: int,
    arrive: float,
    hh: float,
    dd: float,
    steps: float,
    side: float,
) -> tuple[float, int, int, float, float, float, bool]:
    """One step of a particle turning round at offset ``o`` of edge ``e`` (arrival direction ``de``, bearing
    ``arrive`` degrees; ``steps`` spent turning, ``side`` of the sweep), corrected PDR heading ``hh``, step
    length ``dd`` (metres). While it turns it advances ``par.tr_adv`` × ``dd`` along ``de`` (not past the
    edge's end) and the side is fixed once ``hh`` is 45° off the arrival bearing. It stops turning when ``hh``
    is within ``par.tr_tol`` of the reverse bearing (reversed), or after ``par.tr_steps`` steps (as it
    arrived; reversed at a dead end). Returns (offset, dir, node to record as crossed or −1, steps, side,
    metres walked, still turning)."""
    reverse = abs(_wrap(hh - arrive - 180.0)) <= par.tr_tol
    ln = length[e]
    at_node = o >= ln if de > 0 else o <= 0.0
    node = (ev[e] if de > 0 else eu[e]) if at_node else -1
    if reverse or steps >= par.tr_steps:
        if reverse or (at_node and _degree(adj_e, node, d) == 1):
            return o, -de, node, 0.0, 0.0, 0.0, False
        return o, de, -1, 0.0, 0.0, 0.0, False
    if side == 0.0 and abs(_wrap(hh - arrive)) >= 45.0:
        side = 1.0 if _wrap(hh - arrive) > 0.0 else -1.0
    o2 = min(max(o + de * par.tr_adv * dd, 0.0), ln)
    return o2, de, -1, steps + 1.0, side, abs(o2 - o), True


@nb.njit(cache=True)
def _resample(fs: Any, st: Any, length: Any, par: Any, rs: Any, n_from: int, n: int) -> None:
    """1. Resample (systematic) ``n`` particles from the ``n_from`` active ones when the effective sample size
    of their weights is below ``par.ess_min`` (scaled to ``n_from`` of all the columns) or the count changes,
    roughening the copies; else every particle is its own parent. Columns ``n``.. (inactive) get weight 0
    and parent 0, so they are nobody's ancestor and weigh nothing."""
    off, bias, scale, dist, w = fs[OFF], fs[BIAS], fs[SCALE], fs[DIST], fs[W]
    gait, gbx, gby = fs[GAIT], fs[GBX], fs[GBY]
    edge, dr, parent = st[EDGE], st[DIR], st[PARENT]
    s2 = 0.0
    for i in range(n_from):
        s2 += w[i] * w[i]
    ess_min = par.ess_min if n_from == fs.shape[1] else par.ess_min * n_from / fs.shape[1]
    if n == n_from and not 1.0 / s2 < ess_min:
        for i in range(n):
            parent[i] = i
        return
    c = np.empty(n_from)
    acc = 0.0
    for i in range(n_from):
        acc += w[i]
        c[i] = acc
    c[n_from - 1] = 1.0
    r = _uniform(rs)
    j = 0
    for i in range(n):
        u = (r + i) / n
        while j < n_from - 1 and c[j] < u:
            j += 1
        parent[i] = j
    for i in range(n, n_from):
        parent[i] = 0
    f_old = fs[: DIST + 1].copy()
    tr_on = par.tr_steps > 0.0
    t_old = fs[TURN : TURN + TURN_ROWS].copy() if tr_on else fs[TURN:TURN]
    g_old = gait.copy()
    bx_old, by_old = gbx.copy(), gby.copy()
    i_old = st[: DIR + 1].copy()
    rsc, rb, ro, rg = par.rough_scale, par.rough_bias, par.rough_off, par.rough_gait
    gmax = par.gait_max
    rough = np.empty(3 * n if ro > 0.0 else 2 * n)
    fill_normal(rs, rough)
    rough_g = np.empty(n if rg > 0.0 else 0)
    fill_normal(rs, rough_g)
    if n > n_from:  # growing: regularise (kernel bandwidth of the smaller cloud's scale and bias spread)
        rsc, rb = _regrow_rough(f_old, w, n_from, rsc, rb)
    for i in range(n):
        p = parent[i]
        e = i_old[EDGE, p]
        edge[i] = e
        dr[i] = i_old[DIR, p]
        dist[i] = f_old[DIST, p]
        scale[i] = f_old[SCALE, p] + rsc * rough[i]
        bias[i] = f_old[BIAS, p] + rb * rough[n + i]
        gi_ = g_old[p] + rg * rough_g[i] if rg > 0.0 else g_old[p]
        gait[i] = min(max(gi_, -gmax), gmax)
        gbx[i], gby[i] = bx_old[p], by_old[p]
        if tr_on:
            for r in range(TURN_ROWS):
                fs[TURN + r, i] = t_old[r, p]
        o = f_old[OFF, p]
        if ro > 0.0:
            o += ro * rough[2 * n + i]
        off[i] = min(max(o, 0.0), length[e])
        w[i] = 1.0 / n
    for i in range(n, n_from):
        w[i] = 0.0


@nb.njit(cache=True)
def _regrow_rough(f_old: Any, w: Any, n_from: int, rsc: float, rb: float) -> tuple[float, float]:
    """Roughening (scale, bias degrees) of the copies when the count grows from ``n_from`` particles: the
    usual ``rsc``, ``rb`` combined with a regularised filter's Gaussian kernel, bandwidth h·sd of the
    cloud's weighted scale and bias, h = n_from^(−1/6) (Silverman's rule in two dimensions), so the many
    copies of few particles spread over the posterior they sample instead of stacking on their parents."""
    ms = mb = 0.0
    for i in range(n_from):
        ms += w[i] * f_old[SCALE, i]
        mb += w[i] * f_old[BIAS, i]
    vs = vb = 0.0
    for i in range(n_from):
        vs += w[i] * (f_old[SCALE, i] - ms) ** 2
        vb += w[i] * (f_old[BIAS, i] - mb) ** 2
    h2 = float(n_from) ** (-1.0 / 3.0)
    return math.sqrt(rsc * rsc + h2 * vs), math.sqrt(rb * rb + h2 * vb)


@nb.njit(cache=True)
def target_count(fs: Any, st: Any, length: Any, par: Any, n: int) -> int:
    """The adaptive particle count for the next step, from the ``n`` active particles: ``par.adapt_min`` when
    the walk is simple — at least 99 % of the weight on the heaviest particle's edge and direction, none of
    those particles within ``par.adapt_near`` metres of the node ahead — else every column (a junction
    ahead, or the hypotheses spread over edges: ambiguity)."""
    n_all = fs.shape[1]
    if par.adapt_min <= 0.0 or par.adapt_min >= n_all:
        return int(n_all)
    off, w = fs[OFF], fs[W]
    edge, dr = st[EDGE], st[DIR]
    best = 0
    for i in range(n):
        if w[i] > w[best]:
            best = i
    e0, d0 = edge[best], dr[best]
    ln = length[e0]
    share = 0.0
    for i in range(n):
        if edge[i] == e0 and dr[i] == d0:
            ahead = ln - off[i] if d0 > 0 else off[i]
            if ahead < par.adapt_near:
                return int(n_all)
            share += w[i]
    return int(par.adapt_min) if share >= 0.99 else int(n_all)


@nb.njit(cache=True, inline="always")
def _cross_nodes(
    gv: Any,
    d: int,
    par: Any,
    rs: Any,
    scratch: Any,
    e: int,
    de: int,
    o: float,
    h: float,
    u0: float,
    dist: float,
) -> tuple[int, int, float, int, float, float, bool]:
    """Carry a particle at offset ``o`` past an end of edge ``e`` (walked ``de``) on through the nodes: at each
    the exit rule (:func:`_exit_slot`, look-ahead heading ``h`` = ahead − bias) with the uniform ``u0`` for the
    first node and fresh draws after it; with ``par.corner_r`` > 0 the walker rounds each bend, so moves on
    by its cut (added to ``dist``, metres walked). With the turn in progress on (``par.tr_steps`` > 0) a turn
    back chosen at a node stops the particle there, at the end of its arrival edge (what it would have walked
    on is taken off ``dist``). Returns (edge, dir, offset, last node crossed, dist, the product of the exits'
    prior / proposal ratios (1 without a turn-back proposal), whether a turn round starts at the node)."""
    length, base, cum, travel, adj_brg = gv.length, gv.base, gv.cum, gv.travel, gv.adj_brg
    eu, ev, fv1, ls1, adj_e, adj_d = gv.eu, gv.ev, gv.fv1, gv.ls1, gv.adj_e, gv.adj_d
    radius = par.corner_r
    ln = length[e]
    v = -1
    hops = 0
    ratio = 1.0
    while (o > ln or o < 0.0) and hops < MAX_HOPS:
        if de > 0:
            node, rem = ev[e], o - ln
        else:
            node, rem = eu[e], -o
        u01 = u0 if hops == 0 else _uniform(rs)
        slot, r = _exit_slot(adj_e, adj_d, adj_brg, scratch, node, d, e, de, h, u01, par)
        ratio *= r
        if par.tr_steps > 0.0 and adj_e[node * d + slot] == e and adj_d[node * d + slot] == -de:
            # a turn round starts at the node: the particle waits there (it has not walked the rest)
            return e, de, ln if de > 0 else 0.0, v, dist - rem, ratio, True
        if radius > 0.0:  # the walker rounds the bend: on the graph they are that much further on
            arrive = _arrival_deg(cum, base, fv1, ls1, travel, e, de, ln)
            half = CORNER_HALF_SHARE * min(ln, length[adj_e[node * d + slot]])
            cut = corner_cut_m(adj_brg[node * d + slot] - arrive, radius, half)
            rem += cut
            dist += cut
        e, de = adj_e[node * d + slot], adj_d[node * d + slot]
        ln = length[e]
        o = rem if de > 0 else ln - rem
        v = node
        hops += 1
    if o > ln or o < 0.0:  # pathological (zero-length loops): clamp onto the edge
        o = min(max(o, 0.0), ln)
    return e, de, o, v, dist, ratio, False


@nb.njit(cache=True)
def _mid_proposal(
    travel: Any, cum: Any, base: Any, fv1: Any, ls1: Any, e: int, off: float, de: int, h: float, par: Any
) -> float:
    """Per-step probability (in [``uturn_mid``, ``uturn_mid_q``]) with which a particle at ``off`` on edge ``e``
    walking ``de`` is proposed to turn back mid-edge: the prior ``uturn_mid`` plus (``uturn_mid_q`` − it) × the
    von Mises agreement (κ of the exit choice) of the corrected look-ahead heading ``h`` (degrees) with the
    bearing back along the edge, so the proposal is near the prior unless the coming steps head back."""
    jj, _g = _seg1(cum, base, fv1, ls1, e, off)
    back = travel[3 * jj - de]
    return float(par.uturn_mid + (par.uturn_mid_q - par.uturn_mid) * _agree(h - back, par.k_turn))


@nb.njit(cache=True)
def _bearing_at(cum: Any, base: Any, fv1: Any, ls1: Any, travel: Any, e: int, off: float, de: int) -> float:
    """Travel bearing (degrees) at offset ``off`` of edge ``e`` walked in direction ``de``."""
    jj, _g = _seg1(cum, base, fv1, ls1, e, off)
    return float(travel[3 * jj + de])


@nb.njit(cache=True)
def _mid_turn_round(
    travel: Any, cum: Any, base: Any, fv1: Any, ls1: Any, e: int, off: float, de: int, h: float, par: Any
) -> float:
    """Per-step probability that a particle at ``off`` on edge ``e`` walking ``de`` starts turning round
    mid-edge, besides the prior ``uturn_mid``: ``tr_mid`` × the von Mises agreement (κ of the exit choice)
    of the corrected look-ahead heading ``h`` (degrees) with the nearest bearing turned at least 90° off
    the edge's (:func:`_off_half_deg`)."""
    back = _bearing_at(cum, base, fv1, ls1, travel, e, off, -de)
    return float(par.tr_mid * _agree(_off_half_deg(h - back), par.k_turn))


@nb.njit(cache=True, inline="always")
def _mid_turn_back(
    travel: Any,
    cum: Any,
    base: Any,
    fv1: Any,
    ls1: Any,
    e: int,
    o: float,
    de: int,
    ahead_m: float,
    h: float,
    u: float,
    par: Any,
) -> tuple[int, float, float]:
    """The mid-edge turn back of a particle at ``o`` on edge ``e`` walking ``de``, ``ahead_m`` metres short of
    the node ahead (corrected look-ahead heading ``h``, degrees; ``u`` its uniform draw): drawn with the prior
    ``uturn_mid`` or its proposal (:func:`_mid_proposal`), and with the turn in progress on also started by
    :func:`_mid_turn_round` unless within ``par.tr_mid_clear`` metres of that node (its exit rule, reading the
    same look-ahead heading, takes the turn back there). Returns (direction, −1 when a turn round starts now
    else 0, the weight's prior / proposal factor)."""
    p_mid = par.uturn_mid
    q = p_mid
    if par.uturn_mid_q > p_mid:  # the heading-informed proposal of the turn back (prior / proposal in the weight)
        q = _mid_proposal(travel, cum, base, fv1, ls1, e, o, de, h, par)
    tr_on = par.tr_steps > 0.0
    q_tr = 0.0
    if tr_on and par.tr_mid > 0.0 and ahead_m >= par.tr_mid_clear:
        q_tr = _mid_turn_round(travel, cum, base, fv1, ls1, e, o, de, h, par)
    if u < q:
        if tr_on:
            return de, -1.0, p_mid / q
        return -de, 0.0, p_mid / q
    if u < q + q_tr:
        return de, -1.0, 1.0
    if q > p_mid:
        return de, 0.0, (1.0 - p_mid) / (1.0 - q)
    return de, 0.0, 1.0


@nb.njit(cache=True)
def _agreeing_exit(
    gv: Any, d: int, e: int, o: float, de: int, arrive: float, hh: float, tol: float
) -> tuple[int, int, float, int]:
    """The exit a particle turning at offset ``o`` of edge ``e`` (arrival direction ``de``, bearing ``arrive``
    degrees) leaves by when its corrected heading ``hh`` has settled: at the node it waits at, the way whose
    bearing is nearest ``hh`` (the way back included); mid-edge, back or on. Returns (edge, dir, offset at
    the exit's start, node crossed or −1); edge −1 when no way is within ``tol`` degrees of ``hh``."""
    ln = gv.length[e]
    at_node = o >= ln if de > 0 else o <= 0.0
    if not at_node:
        back = abs(_wrap(hh - arrive - 180.0))
        on = abs(_wrap(hh - arrive))
        if min(back, on) > tol:
            return -1, de, o, -1
        return e, (-de if back <= on else de), o, -1
    node = gv.ev[e] if de > 0 else gv.eu[e]
    best, best_diff = -1, tol
    for s in range(d):
        ce = gv.adj_e[node * d + s]
        if ce >= 0:
            diff = abs(_wrap(hh - gv.adj_brg[node * d + s]))
            if diff <= best_diff:
                best, best_diff = s, diff
    if best < 0:
        return -1, de, o, -1
    ce, cd = gv.adj_e[node * d + best], gv.adj_d[node * d + best]
    return ce, cd, (0.0 if cd > 0 else gv.length[ce]), node


@nb.njit(cache=True)
def _calm(par: Any, hh: float, tr: Any) -> bool:
    """Whether the corrected heading ``hh`` (degrees) of a turning particle's step is calm: turned at most
    ``par.tr_rate`` degrees since the last step's (``tr[2]``); with ``par.tr_stride`` > 0 and two headings
    held, at most 2 × ``par.tr_rate`` since the one before it (``tr[5]``, one stride back), so the sway of the
    step-by-step heading from one foot to the other is not a turn. Never calm on a turn's first step."""
    steps = tr[0]
    if par.tr_stride > 0.0 and steps >= 2.0:
        stride: bool = abs(_wrap(hh - tr[5])) <= 2.0 * par.tr_rate
        return stride
    step: bool = steps > 0.0 and abs(_wrap(hh - tr[2])) <= par.tr_rate
    return step


@nb.njit(cache=True)
def _settled_turning(
    par: Any, gv: Any, d: int, e: int, o: float, de: int, arrive: float, hh: float, dd: float, tr: Any
) -> tuple[int, float, int, int, float, bool]:
    """One step of a particle turning with the settling end (``par.tr_settle`` > 0), its turn state
    ``tr`` = (steps, side, last corrected heading degrees, calm steps, agreeing steps, the heading before the
    last), updated in place. The side is fixed once ``hh`` is 45° off ``arrive``; a step is calm by
    :func:`_calm`, agreeing when ``hh`` is within ``par.tr_tol`` of a way (:func:`_agreeing_exit`).
    Once the side is known and ``par.tr_settle`` steps were calm (or after ``par.tr_steps`` steps, or at once
    when ``hh`` is within ``par.tr_tol`` of the reverse bearing in the turn's first ``par.tr_quick`` steps: a
    quick turn back, the walker already walking back) the particle leaves by the way its heading agrees
    with, walking on the agreeing steps but the first (the walker left once the heading pointed that way); no
    way agreeing: it goes on turning (with ``par.tr_give_up`` > 0 it goes on as it arrived once settled, walking
    on the steps it turned with ``par.tr_give_up_walk`` > 0), and
    after ``par.tr_steps`` steps on as it arrived (reversed at a dead end). Returns (edge, offset, dir,
    node crossed or −1, metres to walk on beyond this step (leaving) or walked (turning), still turning)."""
    steps, side = tr[0], tr[1]
    calm = tr[3] + 1.0 if _calm(par, hh, tr) else 0.0
    if side == 0.0 and abs(_wrap(hh - arrive)) >= 45.0:
        side = 1.0 if _wrap(hh - arrive) > 0.0 else -1.0
    e2, de2, o2, v = _agreeing_exit(gv, d, e, o, de, arrive, hh, par.tr_tol)
    agree = tr[4] + 1.0 if e2 >= 0 else 0.0
    timeout = steps >= par.tr_steps
    quick = steps < par.tr_quick and abs(_wrap(hh - arrive - 180.0)) <= par.tr_tol
    if timeout or quick or (side != 0.0 and calm >= par.tr_settle):
        if e2 >= 0:
            tr[:] = 0.0
            return e2, o2, de2, v, max(agree - 1.0, 0.0) * dd, False
        if timeout or par.tr_give_up > 0.0:  # (with tr_give_up: settled on no way, so no turn round here)
            tr[:] = 0.0
            ln = gv.length[e]
            at_node = o >= ln if de > 0 else o <= 0.0
            node = (gv.ev[e] if de > 0 else gv.eu[e]) if at_node else -1
            if at_node and _degree(gv.adj_e, node, d) == 1:
                return e, o, -de, node, 0.0, False
            if par.tr_give_up_walk > 0.0 and not timeout:  # walked on while taken for turning
                return e, o, de, -1, steps * (1.0 - par.tr_adv) * dd, False
            return e, o, de, -1, 0.0, False
    ln = gv.length[e]
    o2 = min(max(o + de * par.tr_adv * dd, 0.0), ln)
    tr[0], tr[1], tr[5], tr[2], tr[3], tr[4] = steps + 1.0, side, tr[2], hh, calm, agree
    return e, o2, de, -1, abs(o2 - o), True


@nb.njit(cache=True)
def _turn_step(
    par: Any, gv: Any, d: int, e: int, o: float, de: int, hh: float, dd: float, tr: Any
) -> tuple[int, float, int, int, float, bool, float, float]:
    """:func:`_turning` (or :func:`_settled_turning` with ``par.tr_settle`` > 0) for a particle at ``o`` on
    edge ``e`` (views ``gv``), its arrival bearing taken where it is, its turn state ``tr`` (steps, side, last
    corrected heading, calm steps, agreeing steps, the heading before the last) updated in place: (edge,
    offset, dir, node crossed or −1, metres walked while turning or to walk on beyond the step when leaving,
    still turning, arrival bearing, heading agreement by the sweep (:func:`sweep_agree`; 0 when it stopped
    turning))."""
    arrive = _bearing_at(gv.cum, gv.base, gv.fv1, gv.ls1, gv.travel, e, o, de)
    if par.tr_settle > 0.0:
        e, o, de, v, walked, still = _settled_turning(par, gv, d, e, o, de, arrive, hh, dd, tr)
    else:
        o, de, v, steps, side, walked, still = _turning(
            par, gv.length, gv.adj_e, d, gv.eu, gv.ev, e, o, de, arrive, hh, dd, tr[0], tr[1]
        )
        tr[0], tr[1] = steps, side
        if not still:
            walked = 0.0
    a = sweep_agree(hh, arrive, tr[1], par.k_head, par.tr_height) if still else 0.0
    return e, o, de, v, walked, still, arrive, a


@nb.njit(cache=True)
def _move(
    fs: Any,
    st: Any,
    gf: Any,
    gi: Any,
    dims: Any,
    par: Any,
    rs: Any,
    length_m: float,
    heading_deg: float,
    ahead_deg: float,
    cadence_dev_hz: float,
    trav: Any,
    vm: Any,
    unseen_m: float = 0.0,
) -> float:
    """2–3. Drift bias and scale, move every particle along the graph (crossing nodes by the exit rule) and
    store its travel bearing in ``trav`` and its heading agreement in ``vm``; returns the weighted mean
    agreement (how well the particles explain the PDR heading). ``unseen_m`` > 0 (metres, PDR scale): the
    walker may have walked that far unseen before this step (a pause of the phone's sensors), which each
    particle adds to its step as ``unseen_m`` × its scale × (1 + ``par.unseen_sd`` · z), at least 0, z drawn
    after the step's other draws (none are drawn without it, so other steps draw as before)."""
    v_ = _views(gf, gi, dims)
    length, base, cum, travel, fv1, ls1 = v_.length, v_.base, v_.cum, v_.travel, v_.fv1, v_.ls1
    n, d = fs.shape[1], dims[3]
    off, bias, scale, dist, w = fs[OFF], fs[BIAS], fs[SCALE], fs[DIST], fs[W]
    gait, eff = fs[GAIT], fs[EFF]
    edge, dr, via = st[EDGE], st[DIR], st[VIA]
    sb = par.bias_walk
    bmax, slo, shi = par.bias_max, par.scale_lo, par.scale_hi
    s_walk, s_noise = par.scale_walk, par.step_noise
    p_mid = par.uturn_mid
    k_head = par.k_head
    nrm = np.empty(3 * n)
    fill_normal(rs, nrm)
    tr_on = par.tr_steps > 0.0
    tr_mid = tr_on and par.tr_mid > 0.0
    mid_on = p_mid > 0.0 or tr_mid
    turn = fs[TURN]
    uni = np.empty(2 * n if mid_on else n)
    fill_uniform(rs, uni)
    unseen = np.empty(n if unseen_m > 0.0 else 0)
    fill_normal(rs, unseen)
    scratch = np.empty(d)
    tr = np.zeros(TURN_ROWS)
    poor = 0.0
    for i in range(n):
        b = min(max(bias[i] + sb * nrm[i], -bmax), bmax)
        bias[i] = b
        sc = min(max(scale[i] + s_walk * nrm[n + i], slo), shi)
        scale[i] = sc
        sc *= min(max(1.0 + gait[i] * cadence_dev_hz, 0.5), 1.5)
        eff[i] = sc
        dd = (1.0 + s_noise * nrm[2 * n + i]) * (length_m * sc)
        de = dr[i]
        e = edge[i]
        o = off[i]
        steps = turn[i] if tr_on else 0.0  # > 0: turning round; −1: a turn round starts now (mid-edge)
        if steps == 0.0 and mid_on:
            ahead_m = length[e] - o if de > 0 else o
            de, steps, f = _mid_turn_back(
                travel, cum, base, fv1, ls1, e, o, de, ahead_m, ahead_deg - b, uni[n + i], par
            )
            w[i] *= f
        if dd < 0.0:
            dd = 0.0
        if unseen_m > 0.0:
            dd += max(unseen_m * sc * (1.0 + par.unseen_sd * unseen[i]), 0.0)
        v = -1
        hh = heading_deg - b
        still = False
        t = a = 0.0
        extra = 0.0
        if steps != 0.0:  # turning round (or starting to, mid-edge)
            if steps < 0.0:
                tr[:] = 0.0
            else:
                tr[:] = fs[TURN : TURN + TURN_ROWS, i]
            e, o, de, v, walked, still, t, a = _turn_step(par, v_, d, e, o, de, hh, dd, tr)
            fs[TURN : TURN + TURN_ROWS, i] = tr
            if still:
                dist[i] += walked
            else:
                extra = walked
        if not still:
            o = o + de * (dd + extra)
            dist[i] += dd + extra
            ln = length[e]
            if o > ln or o < 0.0:
                h = ahead_deg - b
                e, de, o, v2, walked, ratio, starts = _cross_nodes(
                    v_, d, par, rs, scratch, e, de, o, h, uni[i], dist[i]
                )
                dist[i] = walked
                w[i] *= ratio
                v = v2 if v2 >= 0 or not tr_on else v
                if starts:  # a turn round starts at the node the particle reached
                    tr[:] = 0.0
                    e, o, de, v3, _w, still, t, a = _turn_step(par, v_, d, e, o, de, hh, 0.0, tr)
                    fs[TURN : TURN + TURN_ROWS, i] = tr
                    if not still:
                        v = v3  # reversed at once: the heading already points back
        if not still:
            jj, _g = _seg1(cum, base, fv1, ls1, e, o)
            t = travel[3 * jj + de]
            a = _agree(heading_deg - b - t, k_head)
        edge[i], dr[i], off[i], via[i] = e, de, o, v
        trav[i] = t
        vm[i] = a
        poor += a * w[i]
    return poor


@nb.njit(cache=True)
def _relock(fs: Any, par: Any, rs: Any, heading_deg: float, trav: Any, vm: Any) -> None:
    """Re-lock: nothing has explained the heading for ``par.relock_steps`` steps, so a share
    ``par.relock_share`` of the particles redraw their bias to agree with their own edge (updating ``vm``);
    not those turning round (their heading is judged by the sweep, not by their edge)."""
    n = fs.shape[1]
    bias, turn = fs[BIAS], fs[TURN]
    bmax, k_head = par.bias_max, par.k_head
    sr = 3.0 * par.bias_walk + 2.0
    pick = np.empty(n)
    fill_uniform(rs, pick)
    for i in range(n):
        if pick[i] < par.relock_share and turn[i] == 0.0:
            x = heading_deg - trav[i] + sr * _normal(rs)
            x = (x + 180.0) % 360.0 - 180.0
            b = min(max(x, -bmax), bmax)
            bias[i] = b
            vm[i] = _agree(heading_deg - b - trav[i], k_head)


@nb.njit(cache=True)
def _fix_lik(i: int, nx: float, ny: float, gbx: Any, gby: Any, par: Any, fix_decay: float, aniso: Any) -> float:
    """A fix's likelihood floor + exp(−½ νᵀ S⁻¹ ν) of particle ``i`` with innovation ν = (``nx``, ``ny``)
    (metres) from the anisotropic terms ``aniso`` (S⁻¹ xx, xy, yy; gain xx, xy, yy:
    :meth:`navpdr.matching.gnss_along.AlongTrackGnss.update`), updating its error mean b ← φ b + K ν."""
    q = 0.5 * (aniso[0] * nx * nx + 2.0 * aniso[1] * nx * ny + aniso[2] * ny * ny)
    gbx[i] = fix_decay * gbx[i] + aniso[3] * nx + aniso[4] * ny
    gby[i] = fix_decay * gby[i] + aniso[4] * nx + aniso[5] * ny
    lik: float = par.gnss_floor + math.exp(-q)
    return lik


@nb.njit(cache=True)
def _weigh(
    fs: Any,
    st: Any,
    gf: Any,
    gi: Any,
    dims: Any,
    par: Any,
    vm: Any,
    fix_x: float,
    fix_y: float,
    fix_var_m2: float,
    fix_gain: float,
    fix_decay: float,
    aniso: Any,
    pause: bool,
) -> float:
    """4. Weigh every particle by its heading agreement ``vm`` (with the off-graph floor), the GNSS fix and
    the pause cue; normalise the weights; returns the log of the weighted mean likelihood. ``aniso`` empty:
    the fix's innovation variance ``fix_var_m2`` and gain ``fix_gain`` are per axis; else its six terms
    (:func:`_fix_lik`) replace them."""
    use_fix = math.isfinite(fix_var_m2)
    gv = _views(gf, gi, dims)
    length, base, cum, vx, vy = gv.length, gv.base, gv.cum, gv.vx, gv.vy
    eu, ev, fv1, ls1, adj_e = gv.eu, gv.ev, gv.fv1, gv.ls1, gv.adj_e
    n, d = fs.shape[1], dims[3]
    off, w, gbx, gby = fs[OFF], fs[W], fs[GBX], fs[GBY]
    edge, dr = st[EDGE], st[DIR]
    floor = par.off_floor
    inv2s2 = 0.5 / fix_var_m2 if use_fix else 0.0
    use_pause = pause and math.isfinite(par.pause_floor)
    iso = aniso.size == 0
    tot = 0.0
    for i in range(n):
        lik = vm[i] * (1.0 - floor) + floor
        if use_fix:
            jj, g = _seg1(cum, base, fv1, ls1, edge[i], off[i])
            px, py = _xy(cum, vx, vy, jj, g)
            nx = fix_x - px - fix_decay * gbx[i]
            ny = fix_y - py - fix_decay * gby[i]
            if iso:
                lik *= par.gnss_floor + math.exp(-(nx * nx + ny * ny) * inv2s2)
                gbx[i] = fix_decay * gbx[i] + fix_gain * nx
                gby[i] = fix_decay * gby[i] + fix_gain * ny
            else:
                lik *= _fix_lik(i, nx, ny, gbx, gby, par, fix_decay, aniso)
        if use_pause:
            lik *= _pause_lik(length[edge[i]], off[i], dr[i], eu[edge[i]], ev[edge[i]], adj_e, d, par)
        x = w[i] * lik
        w[i] = x
        tot += x
    inv = 1.0 / tot
    for i in range(n):
        w[i] *= inv
    return math.log(tot)


@nb.njit(cache=True)
def step(
    fs: Any,
    st: Any,
    ctr: Any,
    gf: Any,
    gi: Any,
    dims: Any,
    par: Any,
    rs: Any,
    length_m: float,
    heading_deg: float,
    ahead_deg: float,
    fix_x: float,
    fix_y: float,
    fix_var_m2: float,
    fix_gain: float,
    fix_decay: float,
    fix_aniso: Any,
    cadence_dev_hz: float,
    pause: bool,
    unseen_m: float = 0.0,
) -> float:
    """One filter update in place (see :mod:`navpdr.matching.filter`); returns the step's log mean
    likelihood. ``cadence_dev_hz`` is the step's cadence minus the reference cadence (Hz): each particle's
    step length is ``length_m`` × scale × (1 + gait slope × it). ``ctr[0]`` counts consecutive poorly
    explained steps and ``ctr[1]``, when there, the particles active (the adaptive count,
    :func:`target_count`: the columns from it on have weight 0 and are not stepped). A GNSS fix (x, y) is
    used when ``fix_var_m2`` is finite: each particle's GNSS error mean b is first decayed (b ← ``fix_decay``·b),
    the innovation ν = fix − position − b weighs it by floor + exp(−|ν|²/2·``fix_var_m2``) (the per-axis
    innovation variance) and b ← b + ``fix_gain``·ν (the Kalman gain, the same for every particle); a non-empty
    ``fix_aniso`` replaces both by a 2 × 2 innovation covariance and gain (:func:`_fix_lik`). ``pause``:
    the walker stood still after this step, which weighs each particle by :func:`_pause_lik`; ``unseen_m``
    metres the walker may have walked unseen before it (see :func:`_move`). Weights are
    updated multiplicatively (w ← w·lik / Σ w·lik, = exp(log w + log lik) normalised). The random draws are
    taken in the order of the phases
    (resample, move, re-lock), so a seed gives one sequence of states."""
    n_all = fs.shape[1]
    n_from = ctr[1] if ctr.size > 1 else n_all
    n = target_count(fs, st, gf[: dims[0]], par, n_from)
    if ctr.size > 1:
        ctr[1] = n
    _resample(fs, st, gf[: dims[0]], par, rs, n_from, n)
    trav = np.empty(n)
    vm = np.empty(n)
    if n == n_all:
        poor = _move(
            fs, st, gf, gi, dims, par, rs, length_m, heading_deg, ahead_deg, cadence_dev_hz, trav, vm, unseen_m
        )
    else:  # the active columns only (views)
        fa, sa = fs[:, :n], st[:, :n]
        poor = _move(
            fa, sa, gf, gi, dims, par, rs, length_m, heading_deg, ahead_deg, cadence_dev_hz, trav, vm, unseen_m
        )
    ctr[0] = ctr[0] + 1 if poor < par.relock_lik else 0
    if ctr[0] >= par.relock_steps and par.relock_share > 0.0:
        if n == n_all:
            _relock(fs, par, rs, heading_deg, trav, vm)
        else:
            _relock(fs[:, :n], par, rs, heading_deg, trav, vm)
        ctr[0] = 0
    if n == n_all:
        return _weigh(fs, st, gf, gi, dims, par, vm, fix_x, fix_y, fix_var_m2, fix_gain, fix_decay, fix_aniso, pause)
    fa, sa = fs[:, :n], st[:, :n]
    return _weigh(fa, sa, gf, gi, dims, par, vm, fix_x, fix_y, fix_var_m2, fix_gain, fix_decay, fix_aniso, pause)


@nb.njit(cache=True)
def record(
    fs: Any,
    st: Any,
    row: int,
    h_edge: Any,
    h_off: Any,
    h_dir: Any,
    h_via: Any,
    h_bias: Any,
    h_scale: Any,
    h_dist: Any,
    h_weight: Any,
    h_parent: Any,
    parent: Any,
    n: int,
) -> None:
    """Copy the state into row ``row`` of the history arrays (float32/int32/int8 where they are): the ``n``
    active particles whole; of the inactive columns (the adaptive count) only what readers of any particle
    read — weight 0, no node crossed, parent and particle 0's edge and direction (the rest is left stale)."""
    for i in range(n):
        h_edge[row, i] = st[EDGE, i]
        h_off[row, i] = fs[OFF, i]
        h_dir[row, i] = st[DIR, i]
        h_via[row, i] = st[VIA, i]
        h_bias[row, i] = fs[BIAS, i]
        h_scale[row, i] = fs[EFF, i]
        h_dist[row, i] = fs[DIST, i]
        h_weight[row, i] = fs[W, i]
        h_parent[row, i] = parent[i]
    for i in range(n, fs.shape[1]):
        h_edge[row, i] = st[EDGE, 0]
        h_dir[row, i] = st[DIR, 0]
        h_via[row, i] = -1
        h_weight[row, i] = 0.0
        h_parent[row, i] = parent[i]


# ------------------------------------------------------------------------------------ ancestry (extract)
@nb.njit(cache=True)
def ancestry(parent: Any) -> Any:
    """(K+1, P) index at every row of the ancestor of each final particle (row K = arange(P))."""
    n_rows, n_p = parent.shape
    anc = np.empty((n_rows, n_p), np.int64)
    for i in range(n_p):
        anc[n_rows - 1, i] = i
    for k in range(n_rows - 2, -1, -1):
        for i in range(n_p):
            anc[k, i] = parent[k + 1, anc[k + 1, i]]
    return anc


@nb.njit(cache=True)
def support(parent: Any, edge: Any, direction: Any, weight: Any, lin: Any, lag: int) -> Any:
    """Per row k: weight share (float64 sum of the float32 weights), ``lag`` rows later, of the particles
    whose ancestor at k shares the edge and direction of particle ``lin[k]`` (``match._support``)."""
    n_rows, n_p = edge.shape
    out = np.zeros(n_rows)
    a = np.empty(n_p, np.int64)
    for k in range(n_rows):
        r = min(k + lag, n_rows - 1)
        for i in range(n_p):
            a[i] = i
        for q in range(r, k, -1):
            for i in range(n_p):
                a[i] = parent[q, a[i]]
        e0, d0 = edge[k, lin[k]], direction[k, lin[k]]
        s = 0.0
        for i in range(n_p):
            if edge[k, a[i]] == e0 and direction[k, a[i]] == d0:
                s += weight[r, i]
        out[k] = s
    return out


@nb.njit(cache=True)
def ancestry_means(anc: Any, ws: Any, dist_m: Any, bias_deg: Any, scale: Any, start: Any) -> Any:
    """Per row k: Σ_i ws_i·(dist_m[k, anc[k, i]] + start_i), Σ ws_i·bias_deg[k, anc[k, i]] and
    Σ ws_i·scale[k, anc[k, i]] (float64; the weighted means of ``match._smooth``), three (K+1,) arrays."""
    n_rows, n_p = anc.shape
    arc, bias, sc = np.zeros(n_rows), np.zeros(n_rows), np.zeros(n_rows)
    for k in range(n_rows):
        a = b = c = 0.0
        for i in range(n_p):
            wi = ws[i]
            if wi != 0.0:
                j = anc[k, i]
                a += wi * (dist_m[k, j] + start[i])
                b += wi * np.float64(bias_deg[k, j])
                c += wi * np.float64(scale[k, j])
        arc[k], bias[k], sc[k] = a, b, c
    return arc, bias, sc


@nb.njit(cache=True)
def exit_share(
    via: Any, edge: Any, parent: Any, weight: Any, rows_down: Any, weight_row: int, node: int, onto_edge: int
) -> float:
    """Of the weight at ``weight_row`` of particles whose ancestry passed ``node`` in history rows
    ``rows_down`` (int64, going back from ``weight_row``), the share whose latest pass left along
    ``onto_edge`` (``match._decision_confidence``; float64 sums)."""
    n_p = edge.shape[1]
    p = np.arange(n_p)
    passed = np.zeros(n_p, np.bool_)
    took = np.zeros(n_p, np.bool_)
    # only the lineages that have not passed the node yet are traced on (a passed one's flags are final), in a
    # list compacted as they pass: the same flags as tracing every particle through every row
    todo = np.arange(n_p)
    n_todo = n_p
    for rk in rows_down:
        m = 0
        for t in range(n_todo):
            i = todo[t]
            j = p[i]
            if via[rk, j] == node:
                took[i] = edge[rk, j] == onto_edge
                passed[i] = True
            else:
                p[i] = parent[rk, j]
                todo[m] = i
                m += 1
        n_todo = m
        if n_todo == 0:
            break
    tot = 0.0
    got = 0.0
    for i in range(n_p):
        if passed[i]:
            w = np.float64(weight[weight_row, i])
            tot += w
            if took[i]:
                got += w
    return got / tot if tot > 0 else 0.0


# ------------------------------------------------------------------------------------ the online answer
@nb.njit(cache=True, inline="always")
def _argmax_first(x: Any) -> int:
    """``np.argmax(x)``: the first index of the largest value (the first NaN, if any)."""
    best = 0
    for i in range(x.size):
        if x[i] != x[i]:
            return i
        if x[i] > x[best]:
            best = i
    return best


@nb.njit(cache=True)
def answer_row(
    parent: Any, edge: Any, direction: Any, via: Any, off: Any, bias: Any, scale: Any, w: Any, rows_up: Any,
    rj: int, adj_e: Any, adj_d: Any, edge_u: Any, edge_v: Any, last_e: int, last_d: int, keep_share: float,
    n_keys: int,
) -> Any:  # fmt: skip
    """The online session's answer for ring row ``rj`` from the weights ``w`` (float64, (P,)) of a later row, in
    one pass (what ``MatchSession._emit`` computed with numpy, value for value): each particle's ancestor at
    ``rj`` (``parent`` rows ``rows_up``, newest first), the key (edge·2 + [dir > 0]) to report
    (:func:`navpdr.matching.online.reported_branch` after the last reported edge ``last_e`` walked ``last_d``,
    ``last_e`` −1: none; the mass per key a sequential sum in particle order, as ``np.bincount``), the
    heaviest ancestor in it, and its edge and direction's particles. Returns (ancestors, same edge and
    direction (bool), their weights else 0 (float64), the ancestors' offset, bias, scale (float32), best
    particle, its edge, direction, node crossed)."""
    n_p = w.size
    anc = np.arange(n_p)
    for q in range(rows_up.size):
        r = rows_up[q]
        for i in range(n_p):
            anc[i] = parent[r, anc[i]]
    key = np.empty(n_p, np.int64)
    mass = np.zeros(n_keys)
    for i in range(n_p):
        a = anc[i]
        k = 2 * np.int64(edge[rj, a]) + (1 if direction[rj, a] > 0 else 0)
        key[i] = k
        mass[k] += w[i]
    # np.argmax(mass) over the keys held: the largest mass > 0 is held, and the first of equal ones is the
    # smallest key (a NaN: the smallest key with one); else (no mass > 0) the whole array
    mode, top = key[0], mass[key[0]]
    for i in range(1, n_p):
        k = key[i]
        v = mass[k]
        if top != top:
            if v != v and k < mode:
                mode = k
        elif v != v or v > top or (v == top and k < mode):
            mode, top = k, v
    if top == top and not top > 0.0:
        mode = _argmax_first(mass)
    chosen = mode
    if last_e >= 0:
        head = edge_v[last_e] if last_d > 0 else edge_u[last_e]
        d = adj_e.shape[1]
        cand = np.empty(2 + d, np.int64)
        cand[0], cand[1] = 2 * last_e + 1, 2 * last_e
        m = 2
        for s in range(d):
            if adj_e[head, s] >= 0:
                cand[m] = 2 * adj_e[head, s] + (1 if adj_d[head, s] > 0 else 0)
                m += 1
        allowed = np.unique(cand[:m])
        inside = False
        for k in allowed:
            if k == mode:
                inside = True
        if not inside:
            held = np.zeros(allowed.size, np.bool_)
            for i in range(n_p):
                for t in range(allowed.size):
                    if key[i] == allowed[t]:
                        held[t] = True
            vals = np.empty(allowed.size)
            anyheld = False
            for t in range(allowed.size):
                if held[t]:
                    vals[t] = mass[allowed[t]]
                    anyheld = True
                else:
                    vals[t] = -1.0
            if anyheld:
                t = _argmax_first(vals)
                if mass[allowed[t]] >= keep_share * mass[mode]:
                    chosen = allowed[t]
    best_i = 0
    best_v = -1.0 if key[0] != chosen else w[0]
    if best_v == best_v:
        for i in range(1, n_p):
            v = w[i] if key[i] == chosen else -1.0
            if v != v:
                best_i = i
                break
            if v > best_v:
                best_i, best_v = i, v
    best = anc[best_i]
    e, de, vi = edge[rj, best], direction[rj, best], via[rj, best]
    same = np.empty(n_p, np.bool_)
    ws = np.empty(n_p)
    off_g = np.empty(n_p, np.float32)
    bias_g = np.empty(n_p, np.float32)
    scale_g = np.empty(n_p, np.float32)
    for i in range(n_p):
        a = anc[i]
        s_ = edge[rj, a] == e and direction[rj, a] == de
        same[i] = s_
        ws[i] = w[i] if s_ else 0.0
        off_g[i], bias_g[i], scale_g[i] = off[rj, a], bias[rj, a], scale[rj, a]
    return anc, same, ws, off_g, bias_g, scale_g, int(best), int(e), int(de), int(vi)


@nb.njit(cache=True)
def point_seg(gf: Any, gi: Any, dims: Any, e: int, off: float) -> tuple[float, float, int]:
    """One point: (east, north metres, segment start vertex) at ``off`` metres (clipped to the edge) from u
    along edge ``e`` — :meth:`MatchGraph.point` and the vertex whose bearing :meth:`MatchGraph.bearing` reads,
    the same floats (:func:`point`)."""
    v = _views(gf, gi, dims)
    o = min(max(off, 0.0), v.length[e])
    j, g = _seg1(v.cum, v.base, v.fv1, v.ls1, e, o)
    x, y = _xy(v.cum, v.vx, v.vy, j, g)
    return x, y, j - 1
