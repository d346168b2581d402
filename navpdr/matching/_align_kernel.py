"""Compiled (numba) forward–backward of the along-track alignment (:mod:`navpdr.matching.align`), banded.

The hidden Markov model over arc-position cells is the one :mod:`navpdr.matching.align` documents. Each
row's forward distribution is kept only over its *band*, the cells whose probability is at least
:data:`BAND_EPS` of the row's largest: a walk's position is known to within metres once the filter has
placed it, so a 1 km path (4 000 cells at 0.25 m) typically needs a few hundred per row. The backward pass
runs over the same bands (the posterior is the forward beam's), so time and memory grow with the band
width, not with the path length: a one-hour walk is as cheap per step as a ten-minute one.

The loops are arranged for speed without changing a single sum (the result is bit-identical to the plain
cell-by-cell banded recursion; tests/matching/test_align.py pins it and a dense textbook reference): the
move is applied one kernel offset at a time over the whole band, in 0-based loops over array views (no
negative-index wraparound, so they vectorise); each row's emissions are computed once, in the forward
pass, and kept beside the forward band for the backward pass; the heading term, which depends on a cell
only through its path bearing, once per run of cells of equal bearing.

Inputs per step k = 1..K (0-based arrays of length K): ``want_rad`` PDR heading minus bias (radians from
north), the move's discretised kernel ``kern[k, :]`` (probability of moving j cells, j = 0..W−1); optional
GNSS fix position/σ per step (NaN σ: none) and guide arc/σ. Per cell: arc ``s_m``, path bearing cosine and
sine, east/north metres.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Cells below this share of a row's largest forward probability leave its band (1e-14 was too tight: a mode
#: that far behind can still win after a stretch walked off the path; a float32 table drops below ~1e-38).
BAND_EPS = 1e-60


@nb.njit(cache=True)
def _moments(buf: Any, o: int, lo: int, hi: int, s_m: Any, beta: Any, use_beta: bool) -> tuple[float, float, float]:
    """Sum, first and second arc moments of row cells ``lo..hi-1`` stored at ``buf[o:]``, times ``beta``
    where ``use_beta``."""
    tot, m1, m2 = 0.0, 0.0, 0.0
    bv, btv, sv = buf[o:], beta[lo:], s_m[lo:]  # views and 0-based loops: no negative-index wraparound
    for i in range(hi - lo):
        p = bv[i] * btv[i] if use_beta else bv[i]
        tot += p
        m1 += p * sv[i]
        m2 += p * sv[i] * sv[i]
    return tot, m1, m2


@nb.njit(cache=True)
def _grow(buf: Any, used: int, need: int) -> Any:
    """``buf`` (its first ``used`` values kept) with room for at least ``need`` values (doubling)."""
    cap = buf.size
    if need <= cap:
        return buf
    while cap < need:
        cap *= 2
    grown = np.empty(cap, np.float64)
    grown[:used] = buf[:used]
    return grown


@nb.njit(cache=True)
def _step_emissions(
    lo_c: int,
    hi_c: int,
    k: int,
    out: Any,
    run_of: Any,
    s_m: Any,
    cos_b: Any,
    sin_b: Any,
    xy: Any,
    cw: Any,
    sw: Any,
    kappa: float,
    floor: float,
    fix_x: Any,
    fix_y: Any,
    fix_sig: Any,
    gnss_floor: float,
    guide: Any,
    guide_sig: float,
    pause_lik: Any,
    pause_row: Any,
) -> None:
    """``out[i]`` = likelihood of cell i at step ``k`` (0-based) for cells ``lo_c..hi_c-1``: heading agreement
    floor + (1 − floor)·exp(κ(cos Δ − 1)), times the leash floor + exp(−z²/2) (z = (s − guide)/σ, if σ > 0),
    times gnss_floor + exp(−d²/2σ²) for a fix at this step (NaN σ: none), times ``pause_lik[i]`` where the
    walker stood still after this step (``pause_row[k]``). The heading term depends on the cell
    only through its path bearing, so it is computed once per run of equal bearings (``run_of[i]``: the run
    of cell i) — the same value as per cell."""
    m = hi_c - lo_c
    ov, rv, cv, snv, sv = out[lo_c:], run_of[lo_c:], cos_b[lo_c:], sin_b[lo_c:], s_m[lo_c:]
    run = -1
    h = 0.0
    ck, sk = cw[k], sw[k]
    for i in range(m):
        if rv[i] != run:
            run = rv[i]
            h = math.exp(kappa * (cv[i] * ck + snv[i] * sk - 1.0)) * (1.0 - floor) + floor
        ov[i] = h
    if guide_sig > 0.0:
        gk = guide[k]
        for i in range(m):
            z = (sv[i] - gk) / guide_sig
            ov[i] *= floor + math.exp(-0.5 * z * z)
    sg = fix_sig[k]
    if sg == sg:  # a fix at this step (NaN: none)
        fx, fy = fix_x[k], fix_y[k]
        xv = xy[lo_c:]
        for i in range(m):
            dx = xv[i, 0] - fx
            dy = xv[i, 1] - fy
            ov[i] *= gnss_floor + math.exp(-0.5 * (dx * dx + dy * dy) / (sg * sg))
    if pause_row[k]:
        pv = pause_lik[lo_c:]
        for i in range(m):
            ov[i] *= pv[i]


@nb.njit(cache=True)
def _bearing_runs(cos_b: Any, sin_b: Any) -> Any:
    """(n,) int: the run of equal path bearing each cell is in (0, 1, … along the path), the input of the
    heading term."""
    n = cos_b.size
    run_of = np.zeros(n, np.int64)
    for i in range(1, n):
        same = cos_b[i] == cos_b[i - 1] and sin_b[i] == sin_b[i - 1]
        run_of[i] = run_of[i - 1] if same else run_of[i - 1] + 1
    return run_of


@nb.njit(cache=True)
def _trim(row: Any, a: int, b: int, mx: float) -> tuple[int, int]:
    """Cells ``a..b-1`` of ``row`` without the ends below ``BAND_EPS · mx`` (at least one cell kept)."""
    while a < b - 1 and row[a] < BAND_EPS * mx:
        a += 1
    while b > a + 1 and row[b - 1] < BAND_EPS * mx:
        b -= 1
    return a, b


@nb.njit(cache=True)
def _start_row(alpha0: Any, buf: Any) -> tuple[int, int]:
    """Row 0: the start prior ``alpha0`` trimmed to its band ``a..b-1`` and normalised into ``buf[0 : b - a]``."""
    a, b = _trim(alpha0, 0, alpha0.size, alpha0.max())
    tot = 0.0
    for i in range(a, b):
        tot += alpha0[i]
    for i in range(a, b):
        buf[i - a] = alpha0[i] / tot
    return a, b


@nb.njit(cache=True)
def _predict(pred: Any, buf: Any, o: int, a: int, b: int, kern_k: Any) -> int:
    """The move of one step: ``pred[t]`` = Σ_i ``kern_k[t − i]`` p_i over the previous row's band (cells
    ``a..b-1``, probabilities at ``buf[o:]``), moves past the last cell absorbed onto it; returns the end
    ``c_hi`` of the cells written (``pred[a:c_hi]``)."""
    n = pred.size
    w_len = kern_k.size
    last = n - 1
    c_hi: int = min(b + w_len - 1, n)
    for i in range(a, c_hi):
        pred[i] = 0.0
    # pred[t] = sum over i ascending of w_(t-i) p_i: offsets in descending order keep that order per cell
    for j in range(w_len - 1, -1, -1):
        wj = kern_k[j]
        if wj > 0.0:
            pv = pred[a + j :]  # views and 0-based loops: no negative-index wraparound, vectorised
            bv = buf[o:]
            for i in range(min(b, last - j) - a):  # targets before the last cell
                pv[i] += wj * bv[i]
    if b + w_len - 2 >= last:  # the last cell: moves onto and past it, (i, j) in the textbook order
        v = 0.0
        for i in range(max(a, last - w_len + 1), b):
            p = buf[o + i - a]
            if p == 0.0:
                continue
            for j in range(last - i, w_len):
                wj = kern_k[j]
                if wj > 0.0:
                    v += wj * p
        pred[last] = v
    return c_hi


@nb.njit(cache=True)
def _weigh(pred: Any, em: Any, a: int, c_hi: int) -> tuple[float, float]:
    """``pred[a:c_hi]`` *= ``em[a:c_hi]`` in place; returns their sum and largest value."""
    tot = 0.0
    mx = 0.0
    pv = pred[a:]
    ev = em[a:]
    for i in range(c_hi - a):
        v = pv[i] * ev[i]
        pv[i] = v
        tot += v
        if v > mx:
            mx = v
    return tot, mx


@nb.njit(cache=True)
def _store_row(buf: Any, ebuf: Any, o: int, pred: Any, em: Any, na: int, nb_: int, scale: float) -> tuple[Any, Any]:
    """Row cells ``na..nb_-1`` (``pred`` times ``scale``, and their emissions ``em``) written at ``buf[o:]`` and
    ``ebuf[o:]``, both grown as needed; returns the (possibly new) buffers."""
    need = o + (nb_ - na)
    buf = _grow(buf, o, need)
    ebuf = _grow(ebuf, o, need)
    bv, ebv, pv, ev = buf[o:], ebuf[o:], pred[na:], em[na:]
    for i in range(nb_ - na):
        bv[i] = pv[i] * scale
        ebv[i] = ev[i]
    return buf, ebuf


@nb.njit(cache=True)
def _forward(
    s_m: Any,
    cos_b: Any,
    sin_b: Any,
    xy: Any,
    want_rad: Any,
    kern: Any,
    alpha0: Any,
    kappa: float,
    floor: float,
    fix_x: Any,
    fix_y: Any,
    fix_sig: Any,
    gnss_floor: float,
    guide: Any,
    guide_sig: float,
    pause_lik: Any,
    pause_row: Any,
) -> tuple[Any, Any, Any, Any, Any, float]:
    """The forward pass of :func:`forward_backward`: the normalised forward probabilities of every row's band
    (``buf``, row k at ``start[k] : start[k + 1]``, cells ``lo[k] .. hi[k] - 1``), the emissions in the same
    layout (``ebuf``) and the evidence (log). Per step: move (:func:`_predict`), weigh by the emissions
    (:func:`_step_emissions`, :func:`_weigh`), trim to the band and normalise (:func:`_trim`,
    :func:`_store_row`); a step nothing explains gives a uniform row, as the unbanded form would."""
    n = s_m.size
    k_steps = want_rad.size
    cw = np.cos(want_rad)
    sw = np.sin(want_rad)
    run_of = _bearing_runs(cos_b, sin_b)
    lo = np.zeros(k_steps + 1, np.int64)
    hi = np.zeros(k_steps + 1, np.int64)  # band of row k: cells lo[k] .. hi[k] - 1
    start = np.zeros(k_steps + 2, np.int64)  # row k's band at buf[start[k] : start[k + 1]] (and its emissions)
    buf = np.empty(max(4 * n, 1024), np.float64)  # forward probabilities, row by row over the bands
    ebuf = np.empty(buf.size, np.float64)  # emissions, same layout (row 0: unused)
    a, b = _start_row(alpha0, buf)
    lo[0], hi[0], start[1] = a, b, b - a
    pred = np.zeros(n)
    em = np.zeros(n)
    evidence = 0.0
    for k in range(1, k_steps + 1):
        a = lo[k - 1]
        c_hi = _predict(pred, buf, start[k - 1], a, hi[k - 1], kern[k - 1])
        _step_emissions(
            a, c_hi, k - 1, em, run_of, s_m, cos_b, sin_b, xy, cw, sw, kappa, floor, fix_x, fix_y, fix_sig,
            gnss_floor, guide, guide_sig, pause_lik, pause_row,
        )  # fmt: skip
        tot, mx = _weigh(pred, em, a, c_hi)
        if tot > 0.0 and math.isfinite(tot):
            evidence += math.log(tot)
            na, nb_ = _trim(pred, a, c_hi, mx)
            scale = 1.0 / tot
        else:  # nothing explains this step: a uniform row (as the unbanded form)
            evidence += math.log(1e-300)
            na, nb_ = 0, n
            pred[:] = 1.0
            scale = 1.0 / n
            _step_emissions(
                0, n, k - 1, em, run_of, s_m, cos_b, sin_b, xy, cw, sw, kappa, floor, fix_x, fix_y, fix_sig,
                gnss_floor, guide, guide_sig, pause_lik, pause_row,
            )  # fmt: skip
        buf, ebuf = _store_row(buf, ebuf, start[k], pred, em, na, nb_, scale)
        lo[k], hi[k], start[k + 1] = na, nb_, start[k] + (nb_ - na)
    return buf, ebuf, lo, hi, start, evidence


@nb.njit(cache=True)
def _backward(s_m: Any, kern: Any, buf: Any, ebuf: Any, lo: Any, hi: Any, start: Any) -> tuple[Any, Any]:
    """The backward pass of :func:`forward_backward` over the forward bands: the posterior mean and second
    moment of the arc (metres) of rows 0..K."""
    n = s_m.size
    k_steps = lo.size - 1
    w_len = kern.shape[1]
    last = n - 1
    # backward pass over the bands: beta_{k-1}(i) = sum_j w_j e_k(i + j) beta_k(i + j) (absorbing end)
    arc = np.zeros(k_steps + 1)
    sq = np.zeros(k_steps + 1)
    beta = np.ones(n)
    eb = np.zeros(n)  # e_k * beta_k over row k's band, zero elsewhere where the next row reads it
    a, b, o = lo[k_steps], hi[k_steps], start[k_steps]
    tot, m1, m2 = _moments(buf, o, a, b, s_m, beta, False)
    arc[k_steps], sq[k_steps] = m1 / tot, m2 / tot
    for k in range(k_steps, 0, -1):
        a, b, o = lo[k], hi[k], start[k]
        pa, pb, po = lo[k - 1], hi[k - 1], start[k - 1]
        r_hi = min(pb + w_len - 1, n)  # cells row k - 1's sums read
        eb[min(pa, a) : max(r_hi, b)] = 0.0
        ev, ebv, btv = eb[a:], ebuf[o:], beta[a:]
        for i in range(b - a):
            ev[i] = ebv[i] * btv[i]
        beta[pa:pb] = 0.0
        # per cell the offsets in ascending order, as the textbook sum; the cells whose moves reach the last
        # cell (clipped onto it) apart
        i_mid = max(min(pb, last - w_len + 1), pa)
        for j in range(w_len):
            wj = kern[k - 1, j]
            if wj > 0.0:
                btv, ev = beta[pa:], eb[pa + j :]
                for i in range(i_mid - pa):
                    btv[i] += wj * ev[i]
        for i in range(i_mid, pb):
            v = 0.0
            for j in range(w_len):
                wj = kern[k - 1, j]
                if wj > 0.0:
                    v += wj * eb[min(i + j, last)]
            beta[i] = v
        btv = beta[pa:]
        mx = 0.0
        for i in range(pb - pa):
            if btv[i] > mx:
                mx = btv[i]
        if mx > 0.0 and math.isfinite(mx):
            for i in range(pb - pa):
                btv[i] = btv[i] / mx
        else:
            btv[: pb - pa] = 1.0
        tot, m1, m2 = _moments(buf, po, pa, pb, s_m, beta, True)
        if not tot > 0.0:  # the beam lost the backward evidence: the forward row alone
            tot, m1, m2 = _moments(buf, po, pa, pb, s_m, beta, False)
        arc[k - 1], sq[k - 1] = m1 / tot, m2 / tot
    return arc, sq


@nb.njit(cache=True)
def forward_backward(
    s_m: Any,
    cos_b: Any,
    sin_b: Any,
    xy: Any,
    want_rad: Any,
    kern: Any,
    alpha0: Any,
    kappa: float,
    floor: float,
    fix_x: Any,
    fix_y: Any,
    fix_sig: Any,
    gnss_floor: float,
    guide: Any,
    guide_sig: float,
    pause_lik: Any,
    pause_row: Any,
) -> tuple[Any, Any, float]:
    """Posterior mean and second moment of the arc (metres) of rows 0..K, and the evidence (log).

    The same arithmetic, operation for operation, as the textbook banded recursion (each cell's sums taken
    in the same order, so the result is bit-identical to it), arranged for speed: the move is applied one
    kernel offset at a time over the whole band (contiguous, vectorisable loops; the cell at the end of the
    path, where moves past it are absorbed, in the textbook order), each row's emissions are computed once
    per step (the heading term once per run of equal path bearing) and kept with the forward band for the
    backward pass."""
    buf, ebuf, lo, hi, start, evidence = _forward(
        s_m,
        cos_b,
        sin_b,
        xy,
        want_rad,
        kern,
        alpha0,
        kappa,
        floor,
        fix_x,
        fix_y,
        fix_sig,
        gnss_floor,
        guide,
        guide_sig,
        pause_lik,
        pause_row,
    )
    arc, sq = _backward(s_m, kern, buf, ebuf, lo, hi, start)
    return arc, sq, evidence


def move_kernels(
    mu_m: FloatArray, sig_m: FloatArray, grid_m: float, slip: float, gh_z: FloatArray, gh_w: FloatArray
) -> FloatArray:
    """(K, W) probability of moving j cells at each step: a Gaussian move N(μ, σ) (metres) discretised at
    Gauss–Hermite nodes, each split linearly between its two neighbouring cells, mixed with ``slip`` of not
    moving and ``slip`` spread evenly over 0..3 μ."""
    x = np.maximum(mu_m[:, None] + sig_m[:, None] * gh_z[None, :], 0.0) / grid_m  # (K, H) cells
    low = np.floor(x).astype(np.int64)
    frac = x - low
    hi_free = np.ceil(3.0 * mu_m / grid_m).astype(np.int64) if slip > 0 else np.zeros(mu_m.size, np.int64)
    width = int(max(int(low.max(initial=0)) + 2, int(hi_free.max(initial=0)) + 1))
    k = mu_m.size
    flat = np.arange(k)[:, None] * width + low  # (K, H) flat index of each node's lower cell
    main = 1.0 - 2.0 * slip
    # one bincount over the lower then the upper shares sums each cell in the order np.add.at would
    weights = np.concatenate([(main * gh_w[None, :] * (1.0 - frac)).ravel(), (main * gh_w[None, :] * frac).ravel()])
    sums = np.bincount(np.concatenate([flat.ravel(), flat.ravel() + 1]), weights, k * width)
    out = np.asarray(sums, dtype=np.float64).reshape(k, width)
    if slip > 0:
        out[:, 0] += slip
        cols = np.arange(width)[None, :]
        out += np.where(cols <= hi_free[:, None], slip / (hi_free[:, None] + 1.0), 0.0)
    return out
