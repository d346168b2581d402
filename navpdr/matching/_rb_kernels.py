"""Compiled kernels of the marginal particle filter (``MatchConfig.particles.model = "marginal"``).

The sampled model (:mod:`navpdr.matching._kernels`) draws every particle's step scale, heading bias and
offset; this one keeps, per particle, Gaussians over them and updates those in closed form, so a particle
is a *discrete* hypothesis (the edges taken) carrying the posterior of the continuous errors given it
(Rao-Blackwellisation):

* along-edge offset o (metres from the edge's u end) and step scale s jointly, N(m, P) with P the 2 × 2
  (``POO``, ``POS``, ``PSS``). A step of PDR length L with gait factor g moves o ← o + dir·s·L·g: linear
  in s, so the prediction is exact (process noise: the relative step noise and the scale random walk);
* heading bias b (PDR − true, degrees), N(m_b, P_b) (``PB``); the heading residual ψ − b − bearing is
  linear in b. The von Mises likelihood is replaced by a Gaussian of variance R = σ_head² (the same
  σ) with the same off-graph floor f: l = f + (1 − f)·√(R/S)·exp(−r²/2S), S = R + P_b the predictive
  variance, r = ψ − m_b − bearing wrapped to ±180°; the bias update is the moment-matched mixture of the
  Kalman update (inlier, responsibility (1 − f)·g / l) and no update (outlier).

Node crossings: when the offset's Gaussian first reaches the node ahead (its mean within 3 σ) the particle
draws the exit it will take there from the prior (every way alike, turning back ``uturn_prob`` of that;
:func:`_prior_exit`): a discrete hypothesis, like its edge. An exit about straight on (within 2 σ_head of
the edge's bearing) is crossed when the offset's mean passes the node, with the heading likelihood
(1 − p)·l_edge + p·l_exit, p = P(o beyond the node): the headings cannot tell when, so the scale is left
as it was (on a straight it stays at its prior mean instead of being one particle's draw). For a turn the
crossing step is drawn from its posterior: the hazard h = (F_k − F_{k−1}) / (1 − F_{k−1}) of the
offset's unconditioned Gaussian (F = P(o beyond the node); exact while the step scale is constant) times
the exit's heading likelihood against (1 − h) times the edge's; on crossing, the offset is conditioned on
the node lying within the step (uniform over it) and the scale follows by its correlation with the offset
(:func:`condition_on_offset`) — the turn pins the scale. A crossing whose implied scale is out of bounds is
impossible. The mid-edge turn back is drawn from its posterior as well (prior ``uturn_mid_prob`` × the
reversed bearing's likelihood, with the proposal's correction in the weight). GNSS fixes update the
offset (and so the scale) by the fix's component along the edge (:func:`offset_fix_update`). Only the
discrete choices are sampled, so a few hundred particles do what thousands do when scale and bias are
drawn.

State: the sampled model's rows (``BIAS``, ``SCALE`` hold the means, ``OFF`` the offset's mean clipped to
the edge) plus ``POO``, ``POS``, ``PSS``, ``PB`` and ``MO`` (the offset's mean, which may lie past the node
ahead while a particle bound to turn there waits for the walker to turn); the int rows as the sampled
model's plus ``NXT``, the slot of the exit drawn at the node ahead (−1: none yet). The decoder smooths the
scale backwards after the run (:meth:`navpdr.matching.filter.ParticleFilter.smoothed_scale`): the rows
hold filtered means.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

from navpdr.matching import _kernels as _k

OFF, BIAS, SCALE, DIST, W, GAIT, EFF, GBX, GBY = range(9)
POO, POS, PSS, PB, MO = range(_k.N_FLOAT_ROWS, _k.N_FLOAT_ROWS + 5)
#: Float state rows of the marginal model.
N_FLOAT_ROWS = _k.N_FLOAT_ROWS + 5
#: An exit bending off the edge by more than this many heading sigmas is a turn (its crossing step drawn).
TURN_SD = 2.0
EDGE, DIR, VIA, PARENT, NXT = range(5)
#: Int state rows of the marginal model: the sampled model's and the slot of the exit drawn at the node ahead.
N_INT_ROWS = 5
#: A node ahead is considered while the offset's mean is within this many standard deviations of it.
NEAR_SD = 3.0
#: Crossing probabilities this close to 1 count as 1 (the hazard's denominator).
TINY_P = 1e-9
#: The likelihood of a hypothesis the model rules out (a crossing with an impossible scale), kept above 0 so
#: that a filter with nothing else left is still defined.
IMPOSSIBLE = 1e-12
#: Least offset variance (m²): keeps the 2 × 2 covariance positive definite after a sharp update.
MIN_VAR_M2 = 1e-4
_RAD2DEG2 = (180.0 / math.pi) ** 2
_SQRT2 = math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


# ------------------------------------------------------------------------------------------- Gaussians
@nb.njit(cache=True)
def _cdf(z: float) -> float:
    """Standard normal CDF."""
    return 0.5 * math.erfc(-z / _SQRT2)


@nb.njit(cache=True)
def _pdf(z: float) -> float:
    """Standard normal density."""
    return math.exp(-0.5 * z * z) * _INV_SQRT2PI


@nb.njit(cache=True)
def interval_moments(mu: float, sd: float, a: float, b: float) -> tuple[float, float, float]:
    """(mass, mean, second moment) of N(``mu``, ``sd``²) on [``a``, ``b``] (either may be infinite); the
    moments are of the normal restricted to the interval (its mean at the interval's middle when the mass
    underflows)."""
    al, be = (a - mu) / sd, (b - mu) / sd
    fa = 0.0 if a == -math.inf else _pdf(al)
    fb = 0.0 if b == math.inf else _pdf(be)
    z = _cdf(be) - _cdf(al)
    if z < 1e-300:
        m = 0.5 * (max(a, mu - 10.0 * sd) + min(b, mu + 10.0 * sd))
        return 0.0, m, m * m
    ta = al * fa if a != -math.inf else 0.0
    tb = be * fb if b != math.inf else 0.0
    r = (fa - fb) / z
    mean = mu + sd * r
    var = sd * sd * max(1.0 + (ta - tb) / z - r * r, 0.0)
    return z, mean, var + mean * mean


@nb.njit(cache=True)
def segment_posterior(
    cum: Any, base0: float, j_lo: int, j_hi: int, travel: Any, de: int, mu: float, var: float, psi_b: float,
    s_var: float, norm: float, floor: float,
) -> tuple[float, float, float]:  # fmt: skip
    """Moment-matched posterior of an along-edge offset N(``mu``, ``var``) (metres from the edge's u end,
    ``base0`` its global distance) given a heading whose likelihood depends on the polyline segment the
    offset falls on: segment j (``j_lo`` .. ``j_hi``, spanning global distances cum[j − 1] .. cum[j], the
    first and last extended to ±∞) has bearing ``travel[3j + de]`` (walked in direction ``de``) and
    likelihood f + (1 − f)·``norm``·exp(−r²/2·``s_var``), r = ``psi_b`` − bearing. Returns (the heading's
    marginal likelihood, posterior mean, variance)."""
    sd = math.sqrt(var)
    tot = m1 = m2 = 0.0
    for j in range(j_lo, j_hi + 1):
        a = -math.inf if j == j_lo else cum[j - 1] - base0
        b = math.inf if j == j_hi else cum[j] - base0
        z, mean, second = interval_moments(mu, sd, a, b)
        r = _wrap(psi_b - travel[3 * j + de])
        w = z * (floor + (1.0 - floor) * norm * math.exp(-0.5 * r * r / s_var))
        tot += w
        m1 += w * mean
        m2 += w * second
    if tot <= 0.0:
        return 0.0, mu, var
    mean = m1 / tot
    return tot, mean, max(m2 / tot - mean * mean, MIN_VAR_M2)


@nb.njit(cache=True)
def condition_on_offset(
    m_o: float, m_s: float, poo: float, pos: float, pss: float, new_m: float, new_v: float
) -> tuple[float, float, float, float, float]:
    """The joint N over (offset, scale) with the offset's marginal replaced by N(``new_m``, ``new_v``) and
    p(scale | offset) kept: (m_o, m_s, P_oo, P_os, P_ss)."""
    g = pos / poo
    r = new_v / poo
    return new_m, m_s + g * (new_m - m_o), new_v, pos * r, pss - g * pos * (1.0 - r)


@nb.njit(cache=True)
def offset_fix_update(
    m_o: float, m_s: float, poo: float, pos: float, pss: float, nu: float, var: float
) -> tuple[float, float, float, float, float]:
    """Kalman update of (offset, scale) by a measurement of the offset with innovation ``nu`` (metres) and
    noise variance ``var`` (m²): (m_o, m_s, P_oo, P_os, P_ss)."""
    s = poo + var
    ko, ks = poo / s, pos / s
    return m_o + ko * nu, m_s + ks * nu, poo - ko * poo, pos - ko * pos, pss - ks * pos


@nb.njit(cache=True)
def bias_update(m_b: float, p_b: float, r_deg: float, var_r: float, floor: float) -> tuple[float, float, float, float]:
    """Heading likelihood and robust Kalman update of the bias N(``m_b``, ``p_b``) by residual ``r_deg``
    (PDR heading − m_b − bearing, degrees) with heading noise variance ``var_r`` (deg²) and outlier floor
    ``floor``: (likelihood f + (1 − f)·√(R/S)·exp(−r²/2S), raw agreement g, new mean, new variance)."""
    s = var_r + p_b
    g = math.sqrt(var_r / s) * math.exp(-0.5 * r_deg * r_deg / s)
    lik = floor + (1.0 - floor) * g
    rho = (1.0 - floor) * g / lik  # the inlier's responsibility
    k = p_b / s
    mean = m_b + rho * k * r_deg
    var = rho * p_b * (1.0 - k) + (1.0 - rho) * p_b + rho * (1.0 - rho) * (k * r_deg) ** 2
    return lik, g, mean, var


@nb.njit(cache=True)
def smooth_back(x: Any, gain: float) -> Any:
    """Backward pass at a constant gain: y_K = x_K, y_k = x_k + ``gain``·(y_{k+1} − x_k) (a new array)."""
    y = x.copy()
    for k in range(x.size - 2, -1, -1):
        y[k] = x[k] + gain * (y[k + 1] - x[k])
    return y


@nb.njit(cache=True)
def _wrap(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


# ------------------------------------------------------------------------------------------ the step
@nb.njit(cache=True)
def _resample(fs: Any, st: Any, par: Any, rs: Any) -> None:
    """Resample (systematic) below ``par.ess_min``, as the sampled model; copies share their parent's
    Gaussians (nothing to roughen) but the sampled gait slope."""
    n = fs.shape[1]
    w, parent = fs[W], st[PARENT]
    s2 = 0.0
    for i in range(n):
        s2 += w[i] * w[i]
    if not 1.0 / s2 < par.ess_min:
        for i in range(n):
            parent[i] = i
        return
    acc = 0.0
    c = np.empty(n)
    for i in range(n):
        acc += w[i]
        c[i] = acc
    c[n - 1] = 1.0
    r = _k._uniform(rs)
    j = 0
    for i in range(n):
        u = (r + i) / n
        while j < n - 1 and c[j] < u:
            j += 1
        parent[i] = j
    f_old, i_old = fs.copy(), st.copy()
    rg = par.rough_gait
    rough = np.empty(n if rg > 0.0 else 0)
    _k.fill_normal(rs, rough)
    for i in range(n):
        p = parent[i]
        for row in range(fs.shape[0]):
            fs[row, i] = f_old[row, p]
        st[EDGE, i], st[DIR, i], st[NXT, i] = i_old[EDGE, p], i_old[DIR, p], i_old[NXT, p]
        if rg > 0.0:
            fs[GAIT, i] = min(max(f_old[GAIT, p] + rg * rough[i], -par.gait_max), par.gait_max)
        w[i] = 1.0 / n


@nb.njit(cache=True)
def _prior_exit(gv: Any, d: int, node: int, e: int, de: int, u01: float, par: Any) -> int:
    """Slot of the exit a particle arriving at ``node`` along ``e`` (direction ``de``) will take, drawn from
    the prior with the uniform ``u01``: every way on alike, turning back ``par.uturn`` of that (the only way
    at a dead end). Drawn when the offset's Gaussian first reaches the node, before the headings tell."""
    tot = 0.0
    for s in range(d):
        ce = gv.adj_e[node * d + s]
        if ce >= 0:
            tot += par.uturn if (ce == e and gv.adj_d[node * d + s] == -de) else 1.0
    u = u01 * tot
    acc = 0.0
    last = 0
    for s in range(d):
        ce = gv.adj_e[node * d + s]
        if ce >= 0:
            acc += par.uturn if (ce == e and gv.adj_d[node * d + s] == -de) else 1.0
            last = s
            if acc >= u:
                return s
    return last


@nb.njit(cache=True)
def _cross(fs: Any, st: Any, i: int, gv: Any, d: int, par: Any, rs: Any, slot: int, node: int, ahead_b: float) -> None:
    """Particle ``i`` (mean past the node ahead) takes exit ``slot`` of ``node``: new edge, direction and
    offset mean, the offset–scale covariance's sign with the direction; on through short edges by the
    sampled model's exit rule (look-ahead heading ``ahead_b``)."""
    e, de = st[EDGE, i], st[DIR, i]
    scratch = np.empty(d)
    hops = 0
    while True:
        ln = gv.length[e]
        rem = fs[MO, i] - ln if de > 0 else -fs[MO, i]
        if par.corner_r > 0.0:
            arrive = _k._arrival_deg(gv.cum, gv.base, gv.fv1, gv.ls1, gv.travel, e, de, ln)
            half = _k.CORNER_HALF_SHARE * min(ln, gv.length[gv.adj_e[node * d + slot]])
            cut = _k.corner_cut_m(gv.adj_brg[node * d + slot] - arrive, par.corner_r, half)
            rem += cut
            fs[DIST, i] += cut
        e2, de2 = gv.adj_e[node * d + slot], gv.adj_d[node * d + slot]
        fs[POS, i] *= de * de2  # o' = c + de'·de·(o − end)
        e, de = e2, de2
        ln = gv.length[e]
        fs[MO, i] = rem if de > 0 else ln - rem
        st[VIA, i] = node
        hops += 1
        if rem <= ln or hops >= _k.MAX_HOPS:
            break
        node = gv.ev[e] if de > 0 else gv.eu[e]
        slot = _k._exit_slot(gv.adj_e, gv.adj_d, gv.adj_brg, scratch, node, d, e, de, ahead_b, _k._uniform(rs), par)
    st[EDGE, i], st[DIR, i] = e, de
    fs[MO, i] = min(max(fs[MO, i], 0.0), gv.length[e])


@nb.njit(cache=True)
def _predict(fs: Any, i: int, de: int, a: float, par: Any) -> None:
    """Move particle ``i``'s (offset, scale) Gaussian by a step of ``a`` metres × scale in direction ``de``;
    add the bias random walk."""
    ms, pos, pss = fs[SCALE, i], fs[POS, i], fs[PSS, i]
    q_o = (par.step_noise * a * ms) ** 2
    fs[MO, i] += de * a * ms
    fs[POO, i] += 2.0 * de * a * pos + a * a * pss + q_o
    fs[POS, i] = pos + de * a * pss
    fs[PSS, i] = pss + par.scale_walk * par.scale_walk
    fs[DIST, i] += a * ms
    fs[PB, i] += par.bias_walk * par.bias_walk


@nb.njit(cache=True)
def _along_edge(fs: Any, i: int, gv: Any, e: int, de: int, psi_b: float, var_r: float, floor: float, par: Any) -> float:
    """Where particle ``i``'s offset Gaussian (±4 σ, within its edge) spans polyline segments of different
    bearings, update it (and the scale by correlation) by the heading (:func:`segment_posterior`) and
    return the heading's likelihood; −1 on a single segment (nothing to learn along the edge)."""
    if gv.fv1[e] == gv.ls1[e]:
        return -1.0  # one segment
    ln, mo, poo = gv.length[e], fs[MO, i], fs[POO, i]
    sd = math.sqrt(poo)
    lo, hi = max(mo - 4.0 * sd, 0.0), min(mo + 4.0 * sd, ln)
    if hi <= lo:
        return -1.0
    j_lo, _g0 = _k._seg1(gv.cum, gv.base, gv.fv1, gv.ls1, e, lo)
    j_hi, _g1 = _k._seg1(gv.cum, gv.base, gv.fv1, gv.ls1, e, hi)
    if j_lo == j_hi:
        return -1.0
    s_var = var_r + fs[PB, i]
    lik, m, v = segment_posterior(
        gv.cum, gv.base[e], j_lo, j_hi, gv.travel, de, mo, poo, psi_b, s_var, math.sqrt(var_r / s_var), floor
    )
    if lik <= 0.0:
        return -1.0
    mo2, ms, poo2, pos, pss = condition_on_offset(mo, fs[SCALE, i], poo, fs[POS, i], fs[PSS, i], m, v)
    fs[DIST, i] += de * (mo2 - mo)
    fs[MO, i], fs[POO, i], fs[POS, i], fs[PSS, i] = mo2, poo2, pos, pss
    fs[SCALE, i] = min(max(ms, par.scale_lo), par.scale_hi)
    return lik


@nb.njit(cache=True)
def _particle(
    fs: Any, st: Any, i: int, gv: Any, d: int, par: Any, rs: Any,
    length_m: float, psi: float, ahead: float, cad: float, u: Any, var_r: float,
) -> tuple[float, float]:  # fmt: skip
    """One step of particle ``i``: predict; near the node ahead, its exit (drawn once) and the crossing;
    update the bias. ``u`` three uniforms (mid-edge turn back, exit, crossing). Returns (raw heading
    agreement of the particle's mixture, travel bearing on its edge before any crossing)."""
    e, de = st[EDGE, i], st[DIR, i]
    turn_back = 1.0  # proposal correction of the mid-edge turn back
    jj, _g = _k._seg1(gv.cum, gv.base, gv.fv1, gv.ls1, e, min(max(fs[MO, i], 0.0), gv.length[e]))
    r_f = _wrap(psi - fs[BIAS, i] - gv.travel[3 * jj + de])
    if par.uturn_mid > 0.0:  # drawn from its posterior given this step's heading (prior × likelihood)
        l_f = bias_update(fs[BIAS, i], fs[PB, i], r_f, var_r, 0.0)[0]
        l_r = bias_update(fs[BIAS, i], fs[PB, i], _wrap(psi - fs[BIAS, i] - gv.travel[3 * jj - de]), var_r, 0.0)[0]
        l_f, l_r = l_f + par.off_floor, l_r + par.off_floor
        mix = (1.0 - par.uturn_mid) * l_f + par.uturn_mid * l_r
        if u[0] * mix < par.uturn_mid * l_r:
            de = -de
            st[DIR, i] = de
            st[NXT, i] = -1
            turn_back = mix / l_r
        else:
            turn_back = mix / l_f
    g = min(max(1.0 + fs[GAIT, i] * cad, 0.5), 1.5)
    fs[EFF, i] = fs[SCALE, i] * g
    ln = gv.length[e]
    end = ln if de > 0 else 0.0
    x0, sd0 = de * (fs[MO, i] - end), math.sqrt(fs[POO, i])
    step_m = length_m * g * fs[SCALE, i]
    _predict(fs, i, de, length_m * g, par)
    m_b, p_b, floor = fs[BIAS, i], fs[PB, i], par.off_floor
    l_seg = _along_edge(fs, i, gv, e, de, psi - m_b, var_r, floor, par)
    x, sd = de * (fs[MO, i] - end), math.sqrt(fs[POO, i])
    jj, _g = _k._seg1(gv.cum, gv.base, gv.fv1, gv.ls1, e, min(max(fs[MO, i], 0.0), ln))
    tb = gv.travel[3 * jj + de]
    node = gv.ev[e] if de > 0 else gv.eu[e]
    l_b, _g_b, mb_new, pb_new = bias_update(m_b, p_b, _wrap(psi - m_b - tb), var_r, floor)
    if l_seg >= 0.0:  # a bent edge: the heading's likelihood over the segments the offset may be on
        l_b = l_seg
    lik, crossed = l_b, False
    if x > -NEAR_SD * sd:  # the node ahead is within reach
        if st[NXT, i] < 0:
            st[NXT, i] = _prior_exit(gv, d, node, e, de, u[1], par)
        brg = gv.adj_brg[node * d + st[NXT, i]]
        l_a, _g_a, mb_x, pb_x = bias_update(m_b, p_b, _wrap(psi - m_b - brg), var_r, floor)
        back = gv.adj_e[node * d + st[NXT, i]] == e and gv.adj_d[node * d + st[NXT, i]] == -de
        if back or abs(_wrap(brg - tb)) <= TURN_SD * math.sqrt(var_r):  # on about straight (or back): at the mean
            pa = _cdf(x / sd)
            lik = (1.0 - pa) * l_b + pa * l_a
            crossed = x > 0.0
        else:  # a turn: the crossing step is drawn from its posterior (hazard × heading)
            f0, f1 = _cdf(x0 / sd0), _cdf(x / sd)
            h = 1.0 if f0 > 1.0 - TINY_P else max(f1 - f0, 0.0) / (1.0 - f0)
            # crossing now means the node was passed during this step: x in (0, step), about uniform
            half = 0.5 * max(step_m, 0.0)
            mo, ms, poo, pos, pss = condition_on_offset(
                fs[MO, i], fs[SCALE, i], fs[POO, i], fs[POS, i], fs[PSS, i],
                end + de * half, half * half / 3.0 + MIN_VAR_M2,
            )  # fmt: skip
            # a scale out of bounds cannot have brought the walker there now (nor kept them before it)
            l_x = l_a if par.scale_lo <= ms <= par.scale_hi else 0.0
            lik = (1.0 - h) * l_b + h * l_x
            crossed = u[2] * lik < h * l_x
            if crossed:
                fs[DIST, i] += de * (mo - fs[MO, i])
                fs[MO, i], fs[SCALE, i], fs[POO, i], fs[POS, i], fs[PSS, i] = mo, ms, poo, pos, pss
    else:
        st[NXT, i] = -1
    st[VIA, i] = -1
    if crossed:
        fs[BIAS, i], fs[PB, i] = min(max(mb_x, -par.bias_max), par.bias_max), pb_x
        _cross(fs, st, i, gv, d, par, rs, st[NXT, i], node, ahead - fs[BIAS, i])
        st[NXT, i] = -1
    else:
        fs[BIAS, i], fs[PB, i] = min(max(mb_new, -par.bias_max), par.bias_max), pb_new
    fs[OFF, i] = min(max(fs[MO, i], 0.0), gv.length[st[EDGE, i]])
    fs[EFF, i] = fs[SCALE, i] * g
    lik = max(lik * turn_back, IMPOSSIBLE)
    return (lik - floor) / (1.0 - floor), tb


@nb.njit(cache=True)
def _weigh(
    fs: Any, st: Any, gv: Any, d: int, par: Any, vm: Any,
    fix_x: float, fix_y: float, fix_var_m2: float, fix_gain: float, fix_decay: float, pause: bool,
) -> float:  # fmt: skip
    """Weigh by the heading mixture ``vm`` (floor applied), the GNSS fix (which also updates each
    particle's offset and scale by its component along the edge, :func:`offset_fix_update`) and the pause
    cue; normalise; returns the log of the weighted mean likelihood."""
    n = fs.shape[1]
    w = fs[W]
    floor = par.off_floor
    use_fix = math.isfinite(fix_var_m2)
    use_pause = pause and math.isfinite(par.pause_floor)
    tot = 0.0
    for i in range(n):
        lik = vm[i] * (1.0 - floor) + floor
        e = st[EDGE, i]
        if use_fix:
            jj, g = _k._seg1(gv.cum, gv.base, gv.fv1, gv.ls1, e, fs[OFF, i])  # the mean, on its edge
            px, py = _k._xy(gv.cum, gv.vx, gv.vy, jj, g)
            t = gv.travel[3 * jj + 1] * (math.pi / 180.0)  # the edge's u -> v direction here
            tx, ty = math.sin(t), math.cos(t)
            nx = fix_x - px - fix_decay * fs[GBX, i]
            ny = fix_y - py - fix_decay * fs[GBY, i]
            nt = tx * nx + ty * ny
            poo = fs[POO, i]
            q = (nx * nx + ny * ny - poo / (fix_var_m2 + poo) * nt * nt) / fix_var_m2
            lik *= par.gnss_floor + math.sqrt(fix_var_m2 / (fix_var_m2 + poo)) * math.exp(-0.5 * q)
            o0 = fs[MO, i]
            mo, ms, poo2, pos, pss = offset_fix_update(o0, fs[SCALE, i], poo, fs[POS, i], fs[PSS, i], nt, fix_var_m2)
            fs[DIST, i] += st[DIR, i] * (mo - o0)
            fs[MO, i], fs[POO, i], fs[POS, i], fs[PSS, i] = mo, max(poo2, MIN_VAR_M2), pos, pss
            fs[OFF, i] = min(max(mo, 0.0), gv.length[e])
            fs[SCALE, i] = min(max(ms, par.scale_lo), par.scale_hi)
            nx -= tx * (mo - o0)
            ny -= ty * (mo - o0)
            fs[GBX, i] = fix_decay * fs[GBX, i] + fix_gain * nx
            fs[GBY, i] = fix_decay * fs[GBY, i] + fix_gain * ny
        if use_pause:
            lik *= _k._pause_lik(gv.length[e], fs[OFF, i], st[DIR, i], gv.eu[e], gv.ev[e], gv.adj_e, d, par)
        x = w[i] * lik
        w[i] = x
        tot += x
    inv = 1.0 / tot
    for i in range(n):
        w[i] *= inv
    return math.log(tot)


@nb.njit(cache=True)
def _relock(fs: Any, par: Any, rs: Any, heading_deg: float, trav: Any, vm: Any, var_r: float) -> None:
    """The sampled model's re-lock: a share of the particles re-centre their bias on their own edge."""
    n = fs.shape[1]
    sr = 3.0 * par.bias_walk + 2.0
    pick = np.empty(n)
    _k.fill_uniform(rs, pick)
    for i in range(n):
        if pick[i] < par.relock_share:
            x = _wrap(heading_deg - trav[i] + sr * _k._normal(rs))
            fs[BIAS, i] = min(max(x, -par.bias_max), par.bias_max)
            fs[PB, i] = sr * sr
            r = _wrap(heading_deg - fs[BIAS, i] - trav[i])
            s = var_r + sr * sr
            vm[i] = math.sqrt(var_r / s) * math.exp(-0.5 * r * r / s)


@nb.njit(cache=True)
def step(
    fs: Any, st: Any, ctr: Any, gf: Any, gi: Any, dims: Any, par: Any, rs: Any,
    length_m: float, heading_deg: float, ahead_deg: float, fix_x: float, fix_y: float,
    fix_var_m2: float, fix_gain: float, fix_decay: float, cadence_dev_hz: float, pause: bool,
) -> float:  # fmt: skip
    """One update of the marginal model in place (the arguments of :func:`navpdr.matching._kernels.step`);
    returns the step's log mean likelihood. Draws, in order: resampling, then per particle its mid-edge
    turn-back and exit uniforms (and any short-edge exits), then the re-lock."""
    n = fs.shape[1]
    gv = _k._views(gf, gi, dims)
    d = dims[3]
    _resample(fs, st, par, rs)
    uni = np.empty(3 * n)
    _k.fill_uniform(rs, uni)
    var_r = _RAD2DEG2 / par.k_head
    trav, vm = np.empty(n), np.empty(n)
    poor = 0.0
    for i in range(n):
        a, t = _particle(
            fs, st, i, gv, d, par, rs, length_m, heading_deg, ahead_deg, cadence_dev_hz,
            uni[3 * i : 3 * i + 3], var_r,
        )  # fmt: skip
        vm[i], trav[i] = a, t
        poor += a * fs[W, i]
    ctr[0] = ctr[0] + 1 if poor < par.relock_lik else 0
    if ctr[0] >= par.relock_steps and par.relock_share > 0.0:
        _relock(fs, par, rs, heading_deg, trav, vm, var_r)
        ctr[0] = 0
    return _weigh(fs, st, gv, d, par, vm, fix_x, fix_y, fix_var_m2, fix_gain, fix_decay, pause)
