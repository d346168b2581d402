"""The GNSS fixes as the walker was: the receiver's lag and smoothing, learned by the PDR, undone before matching.

Phones report positions late (a reporting lag) and many low-pass them (a position filter): a walker's fixes
then trail the walker by the lag plus about the filter's time constant, metres to tens of metres at walking
pace, and cut corners. The PDR learns both from the calibration window, when they explain the GNSS path
against the steps much better than no lag does (:func:`navpdr.pdr.step_models.gnss_delay_s`, reported as
``gnss_delay`` in the PDR's collection table), and fits its step length on the fixes with them undone. The
matcher, given the raw fixes, learned a step scale from their trailing instead (docs/stress-set.md, class 1).

:func:`undo_receiver` gives the matcher the same fixes the PDR's step length saw
(:meth:`~navpdr.pdr.step_models.GnssDelay.undo`: moved earlier by the lag, unfiltered x = y + τ·dy/dt), but
only when the PDR's model is determined (``used``), has a low-pass, and gives a walker's fixes; otherwise the
fixes as recorded are matched (the fallback) and the note says why. A plain delay alone is not undone: the
slow wander of an ordinary GNSS error fits one as well (on 13 of 300 simulated walks without any receiver
lag, 1–9.5 s, against 1 of 300 for a low-pass), and moving good fixes by it cost those walks up to 7 m of p95.
An unfiltering amplifies the fixes' epoch-to-epoch noise by about τ, so when the undone fixes move faster than
:data:`MAX_UNDONE_SPEED_MPS` at the median the recorded ones are kept (two real IPIN 2023 walks whose fit
ran to the 25-s bound: 4.6 and 10.4 m/s).

Live, the same rule (:func:`judge_receiver`) judges the stream PDR's model at each of its refits, and the
stream PDR gives the later fixes out undone one by one (:func:`unfilter_fix`, the causal form of the
unfiltering: the derivative from the previous fix); a live fix cannot be moved earlier onto steps already
given to the matcher, so the delay is not undone live (:mod:`navpdr.pdr.stream`, item 7).
Units: seconds, metres, degrees (WGS-84).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from navpdr.geo import LocalFrame
from navpdr.walk import Positions

#: A walker's fixes move slower than this (m/s) at the median over the fixes; faster, the undone fixes are
#: noise amplified by the unfiltering, not a walk.
MAX_UNDONE_SPEED_MPS = 2.5


def undo_receiver(
    gnss: Positions | None, pdr_collection: dict[str, Any] | None, frame: LocalFrame
) -> tuple[Positions | None, dict[str, Any]]:
    """(fixes for the matcher, note): ``gnss`` with the PDR's learned receiver lag and smoothing undone when
    that model is determined and the result moves at walking speed, else ``gnss`` unchanged. The note
    (JSON-ready, ``MatchResult.info["gnss_receiver"]``) has ``delay_s``, ``smoothing_s`` and ``undone``, and
    ``reason`` when not undone."""
    undone, note = judge_receiver((pdr_collection or {}).get("gnss_delay"), gnss, frame)
    return (gnss if undone is None else undone), note


def judge_receiver(
    lag: dict[str, Any] | None, gnss: Positions | None, frame: LocalFrame
) -> tuple[Positions | None, dict[str, Any]]:
    """The rule of :func:`undo_receiver` on a learned model ``lag`` (``GnssDelay.to_json()``) and the fixes it
    was learned on: (``gnss`` undone, or None when the fixes are to be matched as recorded; the note). The
    stream PDR judges its model with it at every refit and undoes the later fixes one by one
    (:func:`unfilter_fix`)."""
    from navpdr.pdr.step_models import GnssDelay  # the PDR stage's model; the matcher works without the PDR

    lag = lag or {}
    delay, tau = float(lag.get("delay_s") or 0.0), float(lag.get("smoothing_s") or 0.0)
    note: dict[str, Any] = {"delay_s": delay, "smoothing_s": tau, "undone": False}
    if gnss is None or len(gnss) < 3:
        return None, note | {"reason": "fewer than 3 fixes"}
    if not lag.get("used") or (delay <= 0.0 and tau <= 0.0):
        return None, note | {"reason": "no receiver lag determined"}
    if tau <= 0.0:
        return None, note | {"reason": "a plain delay is not undone (the GNSS error's slow wander fits one)"}
    undone = GnssDelay(delay, math.nan, math.nan, True, tau).undo(gnss, frame)
    speed = _median_speed_mps(undone, frame)
    if not speed <= MAX_UNDONE_SPEED_MPS:
        return None, note | {"reason": f"the undone fixes move at {speed:.1f} m/s (median): noise, not a walk"}
    return undone, note | {"undone": True}


def unfilter_fix(
    en_m: tuple[float, float], t_s: float, prev: tuple[float, float, float], smoothing_s: float
) -> tuple[float, float]:
    """One fix ``en_m`` (east, north metres) at ``t_s`` (s) unfiltered causally from the previous recorded fix
    ``prev`` (t_s, east, north): x_k = y_k + τ·(y_k − y_{k−1})/Δt, the offline x = y + τ·dy/dt with the
    derivative taken backwards. It is the exact inverse of the first-order low-pass
    y_k = y_{k−1} + (Δt/τ)·(x_k − y_k) (a = τ/(τ + Δt) ≈ e^(−Δt/τ)) at any spacing. The delay does not enter:
    the undone fix describes the walker ``delay_s`` before ``t_s``."""
    dt = t_s - prev[0]
    if not dt > 0:
        return en_m
    k = smoothing_s / dt
    return en_m[0] + k * (en_m[0] - prev[1]), en_m[1] + k * (en_m[1] - prev[2])


def _median_speed_mps(fixes: Positions, frame: LocalFrame) -> float:
    """Median speed (m/s) between consecutive fixes, in the ``frame``'s east/north metres."""
    e, n = frame.to_enu(fixes.lat_deg, fixes.lon_deg)
    dt = np.diff(fixes.t_s)
    ok = dt > 0
    if not ok.any():
        return math.nan
    return float(np.median(np.hypot(np.diff(e), np.diff(n))[ok] / dt[ok]))
