"""Positions along concatenated polylines: the one definition every layer uses.

A walk network's edges are stored edge after edge in one table of cumulative distances ``cum`` (metres,
non-decreasing): an edge ``e`` owns the entries ``lo[e] .. hi[e] - 1``, and a position on it is its global
distance g = the edge's base + the offset from its u end (metres). The entry a position falls in is

    j = clip(searchsorted(cum, g, side="right"), lo, hi)

the first entry past g, kept on the edge's own entries (its last vertex and the next edge's first share a
distance). :class:`~navpdr.network.walknetwork.WalkNetwork` (``cum`` = each segment's end distance, j the
segment), :class:`~navpdr.matching.graph.MatchGraph` (``cum`` = each vertex's distance, j − 1 the segment's
start vertex), the filter's compiled kernels (the same, per particle) and the alignment's
:class:`~navpdr.matching.align.PathLine` (``cum`` = each stay's start arc, j − 1 the stay) all place positions
with it, and the point at a position is the linear interpolation :func:`lerp_many` / :func:`lerp_one`.

Each rule has a vectorised numpy form (``*_many``) and a scalar form (``*_one``, plain Python that
:mod:`navpdr.matching._kernels` compiles with numba); the two give the same integers and the same floats
(tests/network/test_polyline.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def after_many(cum: FloatArray, g: npt.ArrayLike, lo: npt.ArrayLike, hi: npt.ArrayLike) -> IntArray:
    """``clip(searchsorted(cum, g, 'right'), lo, hi)`` per position: the first entry of ``cum`` beyond each
    global distance ``g`` (metres), within ``lo .. hi`` (a NaN distance gives ``hi``)."""
    j = np.asarray(np.searchsorted(cum, g, side="right"))
    np.maximum(j, lo, out=j)
    np.minimum(j, hi, out=j)
    return j


def after_one(cum: Any, lo: int, hi: int, g: float) -> int:
    """:func:`after_many` for one position (scalar; compiled by the kernels): bisection, then a short linear
    finish."""
    if g != g:  # NaN sorts last
        return hi
    while hi - lo > 8:
        mid = (lo + hi) // 2
        if cum[mid] <= g:
            lo = mid + 1
        else:
            hi = mid
    j = lo
    while j < hi and cum[j] <= g:
        j += 1
    return j


def lerp_many(cum: FloatArray, vx: FloatArray, vy: FloatArray, i: IntArray, g: FloatArray) -> FloatArray:
    """(m, 2) points (metres) at global distances ``g`` on the segments starting at vertices ``i``: linear
    between vertex ``i`` and the next, the fraction clipped to 0..1 (0 on a zero-length segment)."""
    nxt = np.minimum(i + 1, cum.size - 1)
    span = cum[nxt] - cum[i]
    f = np.where(span > 0, (g - cum[i]) / np.where(span > 0, span, 1.0), 0.0)
    f = np.clip(f, 0.0, 1.0)
    x = vx[i] + f * (vx[nxt] - vx[i])
    y = vy[i] + f * (vy[nxt] - vy[i])
    return np.column_stack([x, y])


def lerp_one(cum: Any, vx: Any, vy: Any, i: int, g: float) -> tuple[float, float]:
    """:func:`lerp_many` for one position (scalar; compiled by the kernels): (east, north) metres."""
    nxt = min(i + 1, cum.size - 1)
    span = cum[nxt] - cum[i]
    f = (g - cum[i]) / span if span > 0 else 0.0
    f = min(max(f, 0.0), 1.0)
    return vx[i] + f * (vx[nxt] - vx[i]), vy[i] + f * (vy[nxt] - vy[i])
