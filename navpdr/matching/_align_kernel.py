"""Compiled (numba) forward–backward of the along-track alignment (:mod:`navpdr.matching.align`), banded.

The hidden Markov model over arc-position cells is the one :mod:`navpdr.matching.align` documents. Each
row's forward distribution is kept only over its *band*, the cells whose probability is at least
:data:`BAND_EPS` of the row's largest: a walk's position is known to within metres once the filter has
placed it, so a 1 km path (4 000 cells at 0.25 m) typically needs a few hundred per row. The backward pass
runs over the same bands (the posterior is the forward beam's), so time and memory grow with the band
width, not with the path length: a one-hour walk is as cheap per step as a ten-minute one.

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
def _emission(
    i: int,
    k: int,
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
) -> float:
    """Likelihood of cell ``i`` at step ``k`` (0-based): heading agreement, leash, GNSS fix."""
    c = math.exp(kappa * (cos_b[i] * cw[k] + sin_b[i] * sw[k] - 1.0)) * (1.0 - floor) + floor
    if guide_sig > 0.0:
        z = (s_m[i] - guide[k]) / guide_sig
        c *= floor + math.exp(-0.5 * z * z)
    sg = fix_sig[k]
    if sg == sg:  # a fix at this step (NaN: none)
        dx = xy[i, 0] - fix_x[k]
        dy = xy[i, 1] - fix_y[k]
        c *= gnss_floor + math.exp(-0.5 * (dx * dx + dy * dy) / (sg * sg))
    return c


@nb.njit(cache=True)
def _moments(buf: Any, o: int, lo: int, hi: int, s_m: Any, beta: Any, use_beta: bool) -> tuple[float, float, float]:
    """Sum, first and second arc moments of row cells ``lo..hi-1`` stored at ``buf[o:]``, times ``beta``
    where ``use_beta``."""
    tot, m1, m2 = 0.0, 0.0, 0.0
    for i in range(lo, hi):
        p = buf[o + i - lo] * beta[i] if use_beta else buf[o + i - lo]
        tot += p
        m1 += p * s_m[i]
        m2 += p * s_m[i] * s_m[i]
    return tot, m1, m2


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
) -> tuple[Any, Any, float]:
    """Posterior mean and second moment of the arc (metres) of rows 0..K, and the evidence (log)."""
    n = s_m.size
    k_steps = want_rad.size
    w_len = kern.shape[1]
    cw = np.cos(want_rad)
    sw = np.sin(want_rad)
    lo = np.zeros(k_steps + 1, np.int64)
    hi = np.zeros(k_steps + 1, np.int64)  # band of row k: cells lo[k] .. hi[k] - 1
    start = np.zeros(k_steps + 2, np.int64)  # row k's band at buf[start[k] : start[k + 1]]
    cap = max(4 * n, 1024)
    buf = np.empty(cap, np.float64)
    # row 0: the start prior, trimmed to its band
    mx = alpha0.max()
    a, b = 0, n
    while a < n - 1 and alpha0[a] < BAND_EPS * mx:
        a += 1
    while b > a + 1 and alpha0[b - 1] < BAND_EPS * mx:
        b -= 1
    tot = 0.0
    for i in range(a, b):
        tot += alpha0[i]
    for i in range(a, b):
        buf[i - a] = alpha0[i] / tot
    lo[0], hi[0], start[1] = a, b, b - a
    pred = np.zeros(n)
    evidence = 0.0
    for k in range(1, k_steps + 1):
        a, b = lo[k - 1], hi[k - 1]
        o = start[k - 1]
        c_hi = min(b + w_len - 1, n)
        for i in range(a, c_hi):
            pred[i] = 0.0
        for i in range(a, b):
            p = buf[o + i - a]
            if p == 0.0:
                continue
            for j in range(w_len):
                wj = kern[k - 1, j]
                if wj > 0.0:
                    t = i + j
                    if t > n - 1:
                        t = n - 1  # moves past the end stay at the end
                    pred[t] += wj * p
        tot = 0.0
        mx = 0.0
        for i in range(a, c_hi):
            v = pred[i] * _emission(
                i, k - 1, s_m, cos_b, sin_b, xy, cw, sw, kappa, floor, fix_x, fix_y, fix_sig, gnss_floor, guide,
                guide_sig,
            )  # fmt: skip
            pred[i] = v
            tot += v
            if v > mx:
                mx = v
        if tot > 0.0 and math.isfinite(tot):
            evidence += math.log(tot)
            na, nb_ = a, c_hi
            while na < nb_ - 1 and pred[na] < BAND_EPS * mx:
                na += 1
            while nb_ > na + 1 and pred[nb_ - 1] < BAND_EPS * mx:
                nb_ -= 1
            scale = 1.0 / tot
        else:  # nothing explains this step: a uniform row (as the unbanded form)
            evidence += math.log(1e-300)
            na, nb_ = 0, n
            for i in range(n):
                pred[i] = 1.0
            scale = 1.0 / n
        o = start[k]
        need = o + (nb_ - na)
        if need > cap:
            while cap < need:
                cap *= 2
            grown = np.empty(cap, np.float64)
            grown[:o] = buf[:o]
            buf = grown
        for i in range(na, nb_):
            buf[o + i - na] = pred[i] * scale
        lo[k], hi[k], start[k + 1] = na, nb_, need
    # backward pass over the bands: beta_{k-1}(i) = sum_j w_j e_k(i + j) beta_k(i + j) (absorbing end)
    arc = np.zeros(k_steps + 1)
    sq = np.zeros(k_steps + 1)
    beta = np.ones(n)
    eb = np.zeros(n)
    a, b, o = lo[k_steps], hi[k_steps], start[k_steps]
    tot, m1, m2 = _moments(buf, o, a, b, s_m, beta, False)
    arc[k_steps], sq[k_steps] = m1 / tot, m2 / tot
    for k in range(k_steps, 0, -1):
        a, b = lo[k], hi[k]
        for i in range(a, b):
            eb[i] = (
                _emission(
                    i, k - 1, s_m, cos_b, sin_b, xy, cw, sw, kappa, floor, fix_x, fix_y, fix_sig, gnss_floor, guide,
                    guide_sig,
                )
                * beta[i]
            )  # fmt: skip
        pa, pb, po = lo[k - 1], hi[k - 1], start[k - 1]
        mx = 0.0
        for i in range(pa, pb):
            v = 0.0
            for j in range(w_len):
                wj = kern[k - 1, j]
                if wj > 0.0:
                    t = i + j
                    if t > n - 1:
                        t = n - 1
                    if a <= t < b:
                        v += wj * eb[t]
            beta[i] = v
            if v > mx:
                mx = v
        ok = mx > 0.0 and math.isfinite(mx)
        for i in range(pa, pb):
            beta[i] = beta[i] / mx if ok else 1.0
        tot, m1, m2 = _moments(buf, po, pa, pb, s_m, beta, True)
        if not tot > 0.0:  # the beam lost the backward evidence: the forward row alone
            tot, m1, m2 = _moments(buf, po, pa, pb, s_m, beta, False)
        arc[k - 1], sq[k - 1] = m1 / tot, m2 / tot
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
    out = np.zeros((k, width))
    rows = np.broadcast_to(np.arange(k)[:, None], low.shape)
    main = 1.0 - 2.0 * slip
    np.add.at(out, (rows, low), main * gh_w[None, :] * (1.0 - frac))
    np.add.at(out, (rows, low + 1), main * gh_w[None, :] * frac)
    if slip > 0:
        out[:, 0] += slip
        cols = np.arange(width)[None, :]
        out += np.where(cols <= hi_free[:, None], slip / (hi_free[:, None] + 1.0), 0.0)
    return out
