"""Compiled (numba) beam Viterbi of the HMM matcher (:mod:`navpdr.matching.hmm`).

A state is a hypothesis (edge, direction, offset from the edge's u end in metres, step-scale grid index,
heading-bias grid index, tracked heading bias in degrees). States that land in the same *cell* — same edge,
direction, ``cell_m``-long offset cell and grid indices — are merged after every step: the Viterbi score
keeps the best of them (its offset and tracked bias with it), the forward score sums them. Only the ``beam``
best states by Viterbi score (and none more than ``prune_nats`` below the best) are kept.

The move of a step: the PDR length × the state's scale (plus, with ``slip_p`` > 0, the same ± ``slip_m``
metres with probability ``slip_p`` each; with ``mid_p`` > 0, a turn back on the spot with that probability)
along the edge; a step after a pause of the phone's sensors has its walk unseen in its length, and its
spread σ (m) > 0 takes the place of the slips: 0, ±√3 σ with probabilities 2/3, 1/6, 1/6 (the three-point
Gauss–Hermite rule of N(0, σ²)); past its end node into every exit of the node, a
turn back with prior ``uturn_p`` and the other exits evenly (a dead end: the turn back for certain), through
as many nodes as the step reaches (at most :data:`MAX_HOPS`). The emission: the von Mises heading
likelihood floor + (1 − floor) exp(κ (cos(ψ − b − β) − 1)) of the PDR heading ψ against the travel bearing β
at the new position (b the state's bias), times, with a GNSS fix z, floor + (1 − floor) exp(−|ν|²/2S) of the
innovation ν = z − p − φ g against the state's point p and its own estimate g (east/north metres) of the slow
GNSS error, decayed by φ since the last fix; then g ← φ g + K ν. S, K and φ are the same for every state
(the slow error's Kalman variance is common, as in the particle filter's Rao-Blackwellised GNSS model) and
are the caller's per step; K = φ = 0 and S = σ² give independent fixes (g stays 0). The tracked bias follows
the heading residual with gain ``bias_gain`` (within ±``bias_max``).

Graph arrays are the :class:`~navpdr.matching.graph.MatchGraph`'s (metres, network frame; bearings degrees
from north). Per-step inputs (0-based, K steps): PDR length (m), the spread of the walk unseen before it (m; 0: none),
heading (degrees), fix east/north (m), the fix's
innovation variance S (m²; NaN: no fix), Kalman gain K and decay φ of the slow GNSS error.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

#: The most nodes one step may cross (a step longer than the edges it crosses).
MAX_HOPS = 6
_STACK = 512
_NEG = -1e300


@nb.njit(cache=True, inline="always")
def _segment(cum: Any, first_v: Any, nv: Any, base: Any, e: int, off: float) -> Any:
    """Index of the first vertex of the segment of edge ``e`` holding offset ``off`` (binary search)."""
    x = base[e] + off
    lo = first_v[e]
    hi = first_v[e] + nv[e] - 2  # the last segment's first vertex
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if cum[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@nb.njit(cache=True)
def _point(gr: Any, e: int, off: float) -> tuple[float, float]:
    """East/north metres of offset ``off`` along edge ``e``."""
    cum, vx, vy = gr[0], gr[1], gr[2]
    i = _segment(cum, gr[5], gr[6], gr[4], e, off)
    span = cum[i + 1] - cum[i]
    t = (gr[4][e] + off - cum[i]) / span if span > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    return vx[i] + t * (vx[i + 1] - vx[i]), vy[i] + t * (vy[i + 1] - vy[i])


@nb.njit(cache=True)
def _travel_deg(gr: Any, e: int, off: float, d: int) -> Any:
    """Bearing of travel (degrees) along edge ``e`` at ``off`` in direction ``d``."""
    i = _segment(gr[0], gr[5], gr[6], gr[4], e, off)
    b = gr[3][i]
    return b if d > 0 else b + 180.0


@nb.njit(cache=True)
def _wrap_deg(x: float) -> float:
    """``x`` degrees wrapped to [−180, 180)."""
    return x - 360.0 * math.floor((x + 180.0) / 360.0)


#: Resolution of the heading log-likelihood table (entries per degree of residual).
TABLE_PER_DEG = 20


def heading_table(k_head: float, floor: float) -> Any:
    """(2, n): the log of, and, floor + (1 − floor) exp(κ (cos r − 1)) for residuals r from −180° to 180°
    every 1/:data:`TABLE_PER_DEG` degree (κ in 1/rad²)."""
    r = np.radians(np.arange(-180 * TABLE_PER_DEG, 180 * TABLE_PER_DEG + 1) / TABLE_PER_DEG)
    lik = floor + (1.0 - floor) * np.exp(k_head * (np.cos(r) - 1.0))
    return np.stack([np.log(lik), lik])


@nb.njit(cache=True)
def _moves(
    e0: int, d0: int, off0: float, dist: float, lengths: Any, eu: Any, ev: Any,
    adj_e: Any, adj_d: Any, deg: Any, log_uturn: float, out_e: Any, out_d: Any, out_off: Any, out_lp: Any,
    out_via: Any, stack_i: Any, stack_f: Any,
) -> int:  # fmt: skip
    """Every place ``dist`` metres of travel from (e0, d0, off0) reaches, with its log prior and the last node
    crossed (−1 none), written into the ``out_*`` buffers; returns how many. ``stack_i`` (3, n) and
    ``stack_f`` (2, n) are scratch."""
    n = 0
    s_e, s_d, s_h = stack_i[0], stack_i[1], stack_i[2]
    s_r, s_lp = stack_f[0], stack_f[1]
    # entries: on edge s_e, direction s_d, past its head node with s_r metres still to go
    length = lengths[e0]
    to_end = length - off0 if d0 > 0 else off0
    if dist <= to_end:
        out_e[0], out_d[0], out_off[0], out_lp[0], out_via[0] = e0, d0, off0 + d0 * dist, 0.0, -1
        return 1
    s_e[0], s_d[0], s_r[0], s_lp[0], s_h[0] = e0, d0, dist - to_end, 0.0, 0
    top = 1
    while top > 0:
        top -= 1
        e, d, r, lp, hops = s_e[top], s_d[top], s_r[top], s_lp[top], s_h[top]
        node = ev[e] if d > 0 else eu[e]
        k = deg[node]
        for j in range(k):
            ne, nd = adj_e[node, j], adj_d[node, j]
            back = ne == e and nd == -d
            if k == 1:
                lpj = 0.0
            elif back:
                lpj = log_uturn
            else:
                lpj = math.log((1.0 - math.exp(log_uturn)) / (k - 1))
            ln = lengths[ne]
            if r <= ln or hops + 1 >= MAX_HOPS or top >= s_e.size - 1:
                if n < out_e.size:
                    rr = min(r, ln)
                    out_e[n], out_d[n] = ne, nd
                    out_off[n] = rr if nd > 0 else ln - rr
                    out_lp[n], out_via[n] = lp + lpj, node
                    n += 1
            else:
                s_e[top], s_d[top], s_r[top], s_lp[top], s_h[top] = ne, nd, r - ln, lp + lpj, hops + 1
                top += 1
    return n


@nb.njit(cache=True)
def _logsumexp(x: Any, n: int) -> float:
    m = _NEG
    for i in range(n):
        m = max(m, x[i])
    if m <= _NEG:
        return _NEG
    s = 0.0
    for i in range(n):
        s += math.exp(x[i] - m)
    return m + math.log(s)


@nb.njit(cache=True)
def _emit(gr: Any, e: int, d: int, off: float, bias: float, gx: float, gy: float, heading: float, fix: Any,
          par: Any, table: Any) -> tuple[float, float, float, float, float]:  # fmt: skip
    """(log emission, emission, updated tracked bias, updated slow GNSS error east, north) of a state at
    (e, d, off) with bias ``bias`` and GNSS error estimate (gx, gy) for one step (the heading term read from
    ``table``, :func:`heading_table`; ``fix`` the step's fix east, north (m), S (m²; NaN: none), K, φ)."""
    gnss_floor, gain, bias_max = par[2], par[3], par[4]
    res = _wrap_deg(heading - bias - _travel_deg(gr, e, off, d))
    j = int((res + 180.0) * TABLE_PER_DEG + 0.5)
    out, lin = table[0, j], table[1, j]
    var = fix[2]
    if var == var:  # a fix
        px, py = _point(gr, e, off)
        decay, k_gain = fix[4], fix[3]
        nx = fix[0] - px - decay * gx
        ny = fix[1] - py - decay * gy
        lik = gnss_floor + (1.0 - gnss_floor) * math.exp(-0.5 * (nx * nx + ny * ny) / var)
        out += math.log(lik)
        lin *= lik
        gx = decay * gx + k_gain * nx
        gy = decay * gy + k_gain * ny
    if abs(res) < 45.0:
        bias = min(max(bias + gain * res, -bias_max), bias_max)
    return out, lin, bias, gx, gy


@nb.njit(cache=True)
def _merge_prune(keys: Any, score: Any, fw: Any, n_c: int, beam: int, prune: float, tbl: Any) -> Any:
    """Indices of the kept candidates: per key the best by ``score`` (its ``fw`` replaced by the key's
    largest: a max-product forward weight), then the ``beam`` best, none more than ``prune`` below the
    best. ``tbl``: an open-addressing table (a power of two at least twice ``n_c`` long, all −1; left so)."""
    mask = tbl.size - 1
    keep = np.empty(n_c, np.int64)
    n_k = 0
    top = _NEG
    for c in range(n_c):
        h = (keys[c] * 0x9E3779B1) & mask
        while True:
            r = tbl[h]
            if r < 0:
                tbl[h] = n_k
                keep[n_k] = c
                n_k += 1
                break
            b = keep[r]
            if keys[b] == keys[c]:
                f = max(fw[b], fw[c])
                if score[c] > score[b]:
                    keep[r] = c
                    b = c
                fw[b] = f
                break
            h = (h + 1) & mask
        top = max(top, score[c])
    for c in range(n_c):  # reset the table
        h = (keys[c] * 0x9E3779B1) & mask
        while tbl[h] >= 0:
            tbl[h] = -1
            h = (h + 1) & mask
    keep = keep[:n_k]
    sel = keep[score[keep] >= top - prune]
    if sel.size > beam:
        neg = -score[sel]
        thr = -np.partition(neg, beam - 1)[beam - 1]
        sel = sel[score[sel] >= thr][:beam]
    return sel


@nb.njit(cache=True)
def _history(rows: int, width: int) -> Any:
    """The per-row state arrays (rows, width): edge, dir, offset, scale index, bias, parent, node crossed,
    log forward weight."""
    return (
        np.full((rows, width), -1, np.int32), np.zeros((rows, width), np.int8),
        np.zeros((rows, width), np.float32), np.zeros((rows, width), np.int16),
        np.zeros((rows, width), np.float32), np.full((rows, width), -1, np.int32),
        np.full((rows, width), -1, np.int32), np.full((rows, width), -np.inf, np.float32),
    )  # fmt: skip


@nb.njit(cache=True)
def _branches(slip_m: float, slip_p: float, mid_p: float) -> Any:
    """The branches of a state's move: extra distance (m), direction sign (−1: a turn back mid-edge) and log
    prior of each (on: 0; with ``slip_p`` > 0 also −``slip_m``, +``slip_m``; with ``mid_p`` > 0 the turn back)."""
    slips = np.array([0.0, -slip_m, slip_m]) if slip_p > 0 else np.array([0.0])
    n_br = slips.size + (1 if mid_p > 0 else 0)
    br_add = np.zeros(n_br)
    br_sign = np.ones(n_br, np.int64)
    br_lp = np.zeros(n_br)
    stay = math.log(1.0 - mid_p)
    for j in range(slips.size):
        br_add[j] = slips[j]
        br_lp[j] = stay + (math.log(1.0 - 2.0 * slip_p) if j == 0 else math.log(max(slip_p, 1e-300)))
    if mid_p > 0:
        br_sign[n_br - 1] = -1
        br_lp[n_br - 1] = math.log(mid_p)
    return br_add, br_sign, br_lp


@nb.njit(cache=True)
def _unseen_branches(sigma_m: float, mid_p: float) -> Any:
    """The branches of a move after a pause of the phone's sensors whose unseen walk has spread ``sigma_m``
    (m): extra distance 0, −√3 σ, +√3 σ with log prior log 2/3, log 1/6, log 1/6 (then the turn back, as
    :func:`_branches`)."""
    d = math.sqrt(3.0) * sigma_m
    br_add, br_sign, br_lp = _branches(d, 1.0 / 6.0, mid_p)
    return br_add, br_sign, br_lp


@nb.njit(cache=True)
def viterbi(
    gr: Any, lengths: Any, eu: Any, ev: Any, adj_e: Any, adj_d: Any, deg: Any,
    init_e: Any, init_d: Any, init_off: Any, init_sc: Any, init_bi: Any, init_lp: Any,
    scales: Any, biases: Any, step_m: Any, spread_m: Any, heading: Any, fixes: Any, par: Any, ipar: Any,
    table: Any,
) -> Any:  # fmt: skip
    """The beam Viterbi over all K steps from the initial states ``init_*`` (row 0, log prior ``init_lp``).

    ``par``: κ (1/rad²), heading floor, GNSS floor, bias gain, bias max (degrees), log u-turn prior at a
    node, slip (metres), slip probability, cell (metres), prune (nats), turn-back probability per step
    mid-edge (0: none); ``ipar``: beam, cells per edge (the longest edge's); ``table`` the heading
    likelihood (:func:`heading_table`); ``fixes`` (K, 5) each step's fix east, north (m), S (m²; NaN: no
    fix), K and φ (see the module docstring); ``spread_m`` (K,) the spread of each step's unseen walk (m, 0:
    none; see the module docstring); every state's slow GNSS error estimate starts at 0. Returns
    per row 1..K the kept states, padded to the beam (edge, dir, offset, scale index, tracked bias, parent
    index in the previous row, node crossed, normalised log forward weight; row 0 is unused: the initial
    states are the caller's), the number kept per row, the log mean likelihood of every step (K,) and the
    best final state's index."""
    beam, n_cells = ipar[0], ipar[1]
    log_uturn, slip_m, slip_p, cell_m, prune = par[5], par[6], par[7], par[8], par[9]
    n_b = biases.size
    k_steps = step_m.size
    width = beam
    h_e, h_d, h_off, h_sc, h_b, h_par, h_via, h_fw = _history(k_steps + 1, width)
    h_n = np.zeros(k_steps + 1, np.int64)
    loglik = np.zeros(k_steps)
    # the current states (row 0: the initial ones, any number; the caller keeps them)
    n = init_e.size
    c_e, c_d, c_off = init_e.astype(np.int64), init_d.astype(np.int64), init_off.astype(np.float64)
    c_sc, c_bi = init_sc.astype(np.int64), init_bi.astype(np.int64)
    c_b = biases[c_bi].astype(np.float64)
    c_gx, c_gy = np.zeros(n), np.zeros(n)
    c_s = init_lp.astype(np.float64)
    c_fw = c_s - _logsumexp(c_s, n)
    plain_add, plain_sign, plain_lp = _branches(slip_m, slip_p, par[10])
    plain_p = np.exp(plain_lp)
    cap = max(width, n) * max(plain_add.size, 3 + (1 if par[10] > 0 else 0)) * 8
    o_e, o_d, o_via = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64, np.int64)
    o_off, o_lp = np.empty(64, np.float64), np.empty(64, np.float64)
    stack_i, stack_f = np.empty((3, _STACK), np.int64), np.empty((2, _STACK), np.float64)
    ints, floats = np.empty((7, cap), np.int64), np.empty((6, cap), np.float64)
    k_e, k_d, k_sc, k_bi, k_par, k_via, keys = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], ints[6]
    k_off, k_b, k_s, k_fw, k_gx, k_gy = floats[0], floats[1], floats[2], floats[3], floats[4], floats[5]
    tbl = np.full(1 << math.ceil(math.log2(2 * cap + 2)), -1, np.int64)
    for k in range(k_steps):
        br_add, br_sign, br_lp, br_p = plain_add, plain_sign, plain_lp, plain_p
        if spread_m[k] > 0.0:
            br_add, br_sign, br_lp = _unseen_branches(spread_m[k], par[10])
            br_p = np.exp(br_lp)
        n_br = br_add.size
        n_c = 0
        mass = 0.0  # sum over candidates of parent weight x move prior x emission
        for i in range(n):
            w_i = math.exp(c_fw[i])
            dist0 = step_m[k] * scales[c_sc[i]]
            for j in range(n_br):
                m = _moves(c_e[i], br_sign[j] * c_d[i], c_off[i], max(dist0 + br_add[j], 0.0), lengths, eu, ev, adj_e,
                           adj_d, deg, log_uturn, o_e, o_d, o_off, o_lp, o_via, stack_i, stack_f)  # fmt: skip
                for q in range(m):
                    if n_c >= cap:
                        break
                    le, lin, nb_, gx, gy = _emit(gr, o_e[q], o_d[q], o_off[q], c_b[i], c_gx[i], c_gy[i], heading[k],
                                                 fixes[k], par, table)  # fmt: skip
                    step_lp = o_lp[q] + br_lp[j] + le
                    mass += w_i * br_p[j] * lin * (1.0 if o_lp[q] == 0.0 else math.exp(o_lp[q]))
                    k_e[n_c], k_d[n_c], k_off[n_c], k_sc[n_c], k_bi[n_c] = o_e[q], o_d[q], o_off[q], c_sc[i], c_bi[i]
                    k_b[n_c], k_s[n_c], k_fw[n_c] = nb_, c_s[i] + step_lp, c_fw[i] + step_lp
                    k_gx[n_c], k_gy[n_c] = gx, gy
                    k_par[n_c], k_via[n_c] = i, o_via[q]
                    cell = min(int(o_off[q] / cell_m), n_cells - 1)
                    side = o_e[q] * 2 + (1 if o_d[q] > 0 else 0)
                    keys[n_c] = ((side * n_cells + cell) * scales.size + c_sc[i]) * n_b + c_bi[i]
                    n_c += 1
        if n_c == 0:
            raise ValueError("the HMM has no state left")
        loglik[k] = math.log(max(mass, 1e-300))
        sel = _merge_prune(keys, k_s, k_fw, n_c, beam, prune, tbl)
        n = sel.size
        c_e, c_d, c_off, c_sc, c_bi = k_e[sel], k_d[sel], k_off[sel], k_sc[sel], k_bi[sel]
        c_b, c_s = k_b[sel], k_s[sel]
        c_gx, c_gy = k_gx[sel], k_gy[sel]
        c_fw = k_fw[sel]
        c_fw = c_fw - _logsumexp(c_fw, n)
        row = k + 1
        for i in range(n):
            h_e[row, i], h_d[row, i], h_off[row, i] = c_e[i], c_d[i], c_off[i]
            h_sc[row, i], h_b[row, i] = c_sc[i], c_b[i]
            h_par[row, i], h_via[row, i], h_fw[row, i] = k_par[sel[i]], k_via[sel[i]], c_fw[i]
        h_n[row] = n
    best = int(np.argmax(c_s))
    return h_e, h_d, h_off, h_sc, h_b, h_par, h_via, h_fw, h_n, loglik, best


@nb.njit(cache=True)
def backtrack(h_e: Any, h_d: Any, h_par: Any, h_fw: Any, h_n: Any, best: int) -> Any:
    """The decoded state's index in every row 1..K (from ``best`` in the last row back through the parents;
    entry 0 the initial state's) and per row 1..K the forward weight share of the kept states on the decoded
    state's edge and direction (entry 0 left 0)."""
    rows = h_e.shape[0]
    idx = np.empty(rows, np.int64)
    support = np.zeros(rows)
    i = best
    for r in range(rows - 1, 0, -1):
        idx[r] = i
        tot = 0.0
        on = 0.0
        for j in range(h_n[r]):
            w = math.exp(h_fw[r, j])
            tot += w
            if h_e[r, j] == h_e[r, i] and h_d[r, j] == h_d[r, i]:
                on += w
        support[r] = on / tot if tot > 0 else 0.0
        i = h_par[r, i]
    idx[0] = i
    return idx, support
