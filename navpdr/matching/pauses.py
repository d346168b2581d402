"""The pause cue: a walker who stands still has mostly stopped at a crossing (a traffic light, a kerb, a look
before crossing), so a pause tells where along a street they are, as a turn does.

* :func:`pause_rows` which steps a pause follows (the next step came more than ``MatchConfig.pauses.pause_min_s``
  seconds later) — the one rule the filter (offline and online) and the alignment share;
* :func:`unseen_s` and :func:`unseen_walk_m` a pause of the phone's sensors, which is no standing pause: the
  seconds of it before each step, and how far the walker may have walked unseen over it;
* :func:`pause_floor` the odds of a pause anywhere else, from the prior share of pauses made at an
  intersection;
* :func:`pause_likelihood` the relative likelihood of standing at each arc of a path (the alignment's form;
  the filter's compiled kernel computes the same per particle).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Metres of street over which a pause not made at an intersection is spread (the floor of the pause cue).
PAUSE_SPREAD_M = 100.0
#: Steps before a pause of the sensors whose cadence and step length the walker is taken to keep over it.
UNSEEN_STEPS = 10
#: Cadence (Hz) taken over a pause of the sensors when the steps before it show none (a usual walking cadence).
UNSEEN_CADENCE_HZ = 1.8
#: Step intervals (seconds) that look like walking, for the cadence before a pause of the sensors.
WALKING_INTERVAL_S = (0.25, 1.2)


def unseen_s(t_s: npt.ArrayLike, gaps_s: Sequence[tuple[float, float]]) -> FloatArray:
    """(K,) per step k the seconds of the sensor pauses ``gaps_s`` (last sample before, first after) that end
    after step k − 1 and by step k: the walker may have walked on unseen over them. The first step has
    none (a pause before it is before the walk)."""
    t = np.asarray(t_s, dtype=np.float64)
    out = np.zeros(t.size)
    for a, b in gaps_s:  # a walk has a few pauses at most
        k = int(np.searchsorted(t, b, side="left"))
        if 0 < k < t.size:
            out[k] += b - a
    return out


def unseen_walk_m(pause_s: float, t_before_s: npt.ArrayLike, length_before_m: npt.ArrayLike) -> float:
    """Metres the walker may have walked over ``pause_s`` seconds of sensor pause, at the cadence and PDR step
    length of the last :data:`UNSEEN_STEPS` steps before it (``t_before_s``, ``length_before_m``: the steps so
    far, in order): the median of their intervals that look like walking (:data:`WALKING_INTERVAL_S`; none:
    :data:`UNSEEN_CADENCE_HZ`) and their median length; 0 without a pause or a step before it."""
    t = np.asarray(t_before_s, dtype=np.float64)[-UNSEEN_STEPS - 1 :]
    length = np.asarray(length_before_m, dtype=np.float64)[-UNSEEN_STEPS:]
    if pause_s <= 0.0 or length.size == 0:
        return 0.0
    dt = np.diff(t)
    walking = dt[(dt >= WALKING_INTERVAL_S[0]) & (dt <= WALKING_INTERVAL_S[1])]
    cadence = 1.0 / float(np.median(walking)) if walking.size else UNSEEN_CADENCE_HZ
    return float(pause_s * cadence * np.median(length))


def pause_floor(share: float, sigma_m: float) -> float:
    """Floor of the pause likelihood floor + exp(−d²/2σ²): the mixture weight of a pause anywhere else,
    spread evenly over :data:`PAUSE_SPREAD_M` of street, against ``share`` of pauses at an intersection
    with spread σ (metres): (1 − share)·σ√(2π) / (share·spread); infinite (no cue) for ``share`` 0."""
    if share <= 0.0:
        return math.inf
    return (1.0 - share) * sigma_m * math.sqrt(2.0 * math.pi) / (share * PAUSE_SPREAD_M)


def unseen_walk_per_step(t_s: npt.ArrayLike, length_m: npt.ArrayLike, pause_s: npt.ArrayLike) -> FloatArray:
    """(K,) :func:`unseen_walk_m` of each step (``pause_s`` (K,) from :func:`unseen_s`) from the steps before it."""
    t = np.asarray(t_s, dtype=np.float64)
    length = np.asarray(length_m, dtype=np.float64)
    pause = np.asarray(pause_s, dtype=np.float64)
    out = np.zeros(t.size)
    for k in np.flatnonzero(pause > 0).tolist():  # a walk has a few pauses at most
        out[k] = unseen_walk_m(float(pause[k]), t[:k], length[:k])
    return out


def pause_rows(t_s: npt.ArrayLike, min_gap_s: float, unseen: npt.ArrayLike | None = None) -> npt.NDArray[np.bool_]:
    """(K,) per step k: the walker stood still after it (the next step came more than ``min_gap_s`` seconds
    later, not counting ``unseen`` (K,), the seconds of sensor pause before each step, :func:`unseen_s`); the
    last step never (a walk's end is no pause)."""
    t = np.asarray(t_s, dtype=np.float64)
    out = np.zeros(t.size, dtype=bool)
    if t.size > 1:
        gap = np.diff(t) if unseen is None else np.diff(t) - np.asarray(unseen, dtype=np.float64)[1:]
        out[:-1] = gap > min_gap_s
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
