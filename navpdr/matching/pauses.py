"""The pause cue: a walker who stands still has mostly stopped at a crossing (a traffic light, a kerb, a look
before crossing), so a pause tells where along a street they are, as a turn does.

* :func:`pause_rows` which steps a pause follows (the next step came more than ``MatchConfig.pauses.pause_min_s``
  seconds later) — the one rule the filter (offline and online) and the alignment share;
* :func:`pause_floor` the odds of a pause anywhere else, from the prior share of pauses made at an
  intersection;
* :func:`pause_likelihood` the relative likelihood of standing at each arc of a path (the alignment's form;
  the filter's compiled kernel computes the same per particle).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Metres of street over which a pause not made at an intersection is spread (the floor of the pause cue).
PAUSE_SPREAD_M = 100.0


def pause_floor(share: float, sigma_m: float) -> float:
    """Floor of the pause likelihood floor + exp(−d²/2σ²): the mixture weight of a pause anywhere else,
    spread evenly over :data:`PAUSE_SPREAD_M` of street, against ``share`` of pauses at an intersection
    with spread σ (metres): (1 − share)·σ√(2π) / (share·spread); infinite (no cue) for ``share`` 0."""
    if share <= 0.0:
        return math.inf
    return (1.0 - share) * sigma_m * math.sqrt(2.0 * math.pi) / (share * PAUSE_SPREAD_M)


def pause_rows(t_s: npt.ArrayLike, min_gap_s: float) -> npt.NDArray[np.bool_]:
    """(K,) per step k: the walker stood still after it (the next step came more than ``min_gap_s`` seconds
    later); the last step never (a walk's end is no pause)."""
    t = np.asarray(t_s, dtype=np.float64)
    out = np.zeros(t.size, dtype=bool)
    if t.size > 1:
        out[:-1] = np.diff(t) > min_gap_s
    return out


def pause_likelihood(
    s_m: FloatArray, node_arcs_m: FloatArray, before_m: float, sigma_m: float, share: float
) -> FloatArray:
    """(n,) relative likelihood that a walker standing still is at arc ``s_m`` (metres along the path):
    (floor + exp(−d²/2σ²)) / (1 + floor), d the distance from the nearest of ``node_arcs_m`` − ``before_m``
    (the point before an intersection where pedestrians wait to cross), the floor that of
    :func:`pause_floor` for ``share`` of pauses made at an intersection. ``share`` 0
    (or no intersection on the path): all ones."""
    s = np.asarray(s_m, dtype=np.float64)
    floor = pause_floor(share, sigma_m)
    if not math.isfinite(floor) or node_arcs_m.size == 0:
        return np.ones_like(s)
    wait = np.sort(np.asarray(node_arcs_m, dtype=np.float64) - before_m)
    i = np.searchsorted(wait, s)
    d = np.minimum(np.abs(s - wait[np.maximum(i - 1, 0)]), np.abs(s - wait[np.minimum(i, wait.size - 1)]))
    out: FloatArray = (floor + np.exp(-0.5 * (d / sigma_m) ** 2)) / (1.0 + floor)
    return out
