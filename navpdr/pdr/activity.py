"""What is not walking: phone handling (calibration waving, raising, turning, pocketing the phone).

Walking keeps the phone's attitude steady: whether it is held flat, in a pocket or swinging in a hand, the
direction of gravity in device axes, low-passed below the step frequency, stays within a few degrees of its
mean over a couple of seconds. Handling the phone tilts it through tens of degrees in that time: a figure-eight
for magnetometer calibration rolls and pitches it by ±50–70°, raising it from a pocket turns it upright.

The rule: on a uniform grid, gravity-up (accelerometer low-passed at :data:`TILT_CUTOFF_HZ`) is compared with its
mean direction over windows of :data:`WINDOW_S` seconds every :data:`HOP_S` seconds; a window whose RMS
deviation exceeds :data:`HANDLING_TILT_DEG` is handling. Overlapping handling windows merge into spans. Only the
accelerometer is needed, so the rule holds for phones without a gyroscope too.

A handling span that sweeps the phone through many directions (:func:`rotation_window`) is also what a
magnetometer calibration wants: it is offered to the fit when the walk declares no window of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

from navpdr.pdr.attitude import gravity_up, uniform_grid
from navpdr.walk import Stream

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Grid rate of the tilt test, Hz.
RATE_HZ = 25.0
#: Gravity low-pass cutoff, Hz: below the step frequency, so leg and arm swing average out.
TILT_CUTOFF_HZ = 0.8
#: Window length and hop of the tilt test, seconds.
WINDOW_S = 2.0
HOP_S = 0.5
#: RMS deviation of gravity-up from its window mean above which a window is handling, degrees. On the shared
#: real walks (hand, pocket, armband, neck pouch, purse, swinging arm) walking windows stay below ~10°; a
#: calibration figure-eight gives 35–45°.
HANDLING_TILT_DEG = 15.0
#: Handling spans closer than this are merged, seconds.
MERGE_GAP_S = 1.0
#: A handling span is offered to the magnetometer fit when it lasts at least this long (seconds) and gravity
#: covers a cone of at least :data:`MIN_ROTATION_SPREAD_DEG` (RMS angle from the mean direction).
MIN_ROTATION_S = 4.0
MIN_ROTATION_SPREAD_DEG = 25.0
#: Steps inside a handling span at least this long (seconds) are dropped: a sustained handling is not walked
#: (the robust detector finds about one "step" a second in a figure-eight). Shorter tilts mid-walk (a purse
#: bumping, a glance at the screen) keep their steps.
SUSTAINED_HANDLING_S = 3.0


#: A handling span after which gravity sits this far (degrees) from where it sat before it changed the phone's
#: posture (hand to pocket, say): a walking offset learned before it may not hold after it.
POSTURE_CHANGE_DEG = 30.0
#: Seconds of steady phone on either side of a handling span that its posture change is judged on.
POSTURE_SIDE_S = 3.0


@dataclass(frozen=True)
class Activity:
    """Handling spans of a recording: ``handling_s`` ((start, end), …) in seconds on the walk's time base,
    ``rotation_s`` the longest span fit for a magnetometer calibration (or None), and ``posture_changes_s`` the
    handling spans that left the phone in another posture (gravity moved by :data:`POSTURE_CHANGE_DEG`)."""

    handling_s: tuple[tuple[float, float], ...]
    rotation_s: tuple[float, float] | None
    posture_changes_s: tuple[tuple[float, float], ...] = ()

    def handling(self, t_s: npt.ArrayLike) -> BoolArray:
        """True where ``t_s`` (seconds) falls inside a handling span."""
        t = np.asarray(t_s, dtype=np.float64)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.handling_s:
            out |= (t >= a) & (t <= b)
        return out

    def sustained(self, t_s: npt.ArrayLike) -> BoolArray:
        """True where ``t_s`` falls inside a handling span of at least :data:`SUSTAINED_HANDLING_S`."""
        t = np.asarray(t_s, dtype=np.float64)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.handling_s:
            if b - a >= SUSTAINED_HANDLING_S:
                out |= (t >= a) & (t <= b)
        return out

    @property
    def handling_total_s(self) -> float:
        """Seconds of handling in all."""
        return float(sum(b - a for a, b in self.handling_s))

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "handling_s": [[round(a, 2), round(b, 2)] for a, b in self.handling_s],
            "handling_total_s": round(self.handling_total_s, 2),
            "rotation_s": None if self.rotation_s is None else [round(x, 2) for x in self.rotation_s],
            "posture_changes_s": [[round(a, 2), round(b, 2)] for a, b in self.posture_changes_s],
        }


def tilt_deviation_deg(acc: Stream) -> tuple[FloatArray, FloatArray]:
    """(window start times s, RMS deviation of low-passed gravity-up from its window mean, degrees)."""
    t0, t1 = float(acc.t_s[0]), float(acc.t_s[-1])
    n_win = round(WINDOW_S * RATE_HZ)
    if t1 - t0 < WINDOW_S:
        return np.zeros(0), np.zeros(0)
    t = uniform_grid(t0, t1, RATE_HZ)
    up = gravity_up(acc, t, TILT_CUTOFF_HZ)
    hop = round(HOP_S * RATE_HZ)
    starts = np.arange(0, t.size - n_win + 1, hop)
    idx = starts[:, None] + np.arange(n_win)[None, :]
    win = up[idx]  # (windows, n_win, 3)
    mean = win.mean(axis=1)
    mean /= np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-12)
    cos = np.clip(np.einsum("wkj,wj->wk", win, mean), -1.0, 1.0)
    dev = np.degrees(np.arccos(cos))
    return t[starts], np.sqrt((dev**2).mean(axis=1))


def _merge(spans: list[tuple[float, float]], gap_s: float) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for a, b in sorted(spans):
        if out and a - out[-1][1] <= gap_s:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _spread_deg(acc: Stream, span: tuple[float, float]) -> float:
    """RMS angle (degrees) of gravity-up from its mean direction over ``span``: how far the phone was turned."""
    t = uniform_grid(span[0], span[1], RATE_HZ)
    if t.size < 3:
        return 0.0
    return cone_spread_deg(gravity_up(acc, t, TILT_CUTOFF_HZ))


def cone_spread_deg(up: FloatArray) -> float:
    """RMS angle (degrees) of unit vectors ``up`` (n, 3) from their mean direction."""
    m = up.mean(axis=0)
    m /= max(float(np.linalg.norm(m)), 1e-12)
    return float(np.sqrt((np.degrees(np.arccos(np.clip(up @ m, -1.0, 1.0))) ** 2).mean()))


def posture_sides(
    acc: Stream, span: tuple[float, float], after_s: float = POSTURE_SIDE_S
) -> tuple[FloatArray, FloatArray] | None:
    """Mean gravity-up (device axes, not normalised) over the :data:`POSTURE_SIDE_S` before ``span`` (seconds)
    and the ``after_s`` after it (:data:`POSTURE_SIDE_S`; a causal caller judges on less), or None when either
    side is off the recording."""
    a, b = span
    if a - POSTURE_SIDE_S < acc.t_s[0] or b + after_s > acc.t_s[-1]:
        return None
    before = gravity_up(acc, uniform_grid(a - POSTURE_SIDE_S, a, RATE_HZ), TILT_CUTOFF_HZ).mean(axis=0)
    after = gravity_up(acc, uniform_grid(b, b + after_s, RATE_HZ), TILT_CUTOFF_HZ).mean(axis=0)
    return before, after


def posture_change_deg(before: FloatArray, after: FloatArray) -> float:
    """Angle (degrees) between the mean gravity-up vectors ``before`` and ``after`` a handling span
    (:func:`posture_sides`); the span changed the phone's posture when it is :data:`POSTURE_CHANGE_DEG` or more."""
    cos = float(before @ after) / max(float(np.linalg.norm(before) * np.linalg.norm(after)), 1e-12)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _posture_changed(acc: Stream, span: tuple[float, float]) -> bool:
    """Whether gravity-up sits :data:`POSTURE_CHANGE_DEG` apart on the two sides of ``span``
    (:func:`posture_sides`); False when either side is off the recording."""
    sides = posture_sides(acc, span)
    return sides is not None and posture_change_deg(*sides) >= POSTURE_CHANGE_DEG


def detect_activity(acc: Stream) -> Activity:
    """Handling spans of ``acc`` (accelerometer incl. gravity, m/s², device axes) and a rotation fit for a
    magnetometer calibration; see the module docstring for the rule."""
    if len(acc) < 4:
        return Activity((), None)
    t_w, dev = tilt_deviation_deg(acc)
    hot = dev > HANDLING_TILT_DEG
    raw = [(float(t), float(t) + WINDOW_S) for t in t_w[hot]]
    spans = _merge(raw, MERGE_GAP_S)
    spans = [(max(a, float(acc.t_s[0])), min(b, float(acc.t_s[-1]))) for a, b in spans]
    rotation = None
    fit = [s for s in spans if s[1] - s[0] >= MIN_ROTATION_S and _spread_deg(acc, s) >= MIN_ROTATION_SPREAD_DEG]
    if fit:
        rotation = max(fit, key=lambda s: s[1] - s[0])
    changes = tuple(s for s in spans if _posture_changed(acc, s))
    return Activity(tuple(spans), rotation, changes)


class HandlingMonitor:
    """The handling rule of :func:`detect_activity` fed causally, in time order, in batches of any size.

    Gravity-up is the accelerometer through a *causal* 2nd-order Butterworth low-pass at :data:`TILT_CUTOFF_HZ`
    on a :data:`RATE_HZ` grid (the batch rule's filter is zero-phase); every :data:`HOP_S` a window of the last
    :data:`WINDOW_S` seconds is judged with the same threshold (:data:`HANDLING_TILT_DEG`), and hot windows
    closer than :data:`MERGE_GAP_S` merge into spans. A span is open while its windows stay hot; it closes
    once a window clear of it has ended :data:`MERGE_GAP_S` later. ``spans`` are the closed spans (seconds,
    with their :func:`cone_spread_deg`), :meth:`handling_at` whether a time was handling as judged by a given
    time. The grid is indexed from the first sample, so the spans do
    not depend on the batching."""

    def __init__(self) -> None:
        self._t0 = math.nan
        self._k = 0  # index of the next RATE_HZ grid sample
        self._judged = 0  # windows ending at grid indices up to here were judged
        self._sos = signal.butter(2, TILT_CUTOFF_HZ / (RATE_HZ / 2), output="sos")
        self._zi: FloatArray | None = None
        self._n_win, self._hop = round(WINDOW_S * RATE_HZ), round(HOP_S * RATE_HZ)
        self._t = np.zeros(0)  # the tail of the grid kept for the windows: times s, unit up (n, 3)
        self._up = np.zeros((0, 3))
        self._open: list[float] | None = None  # [start, end] of the span being built
        self._open_up: list[FloatArray] = []
        self.spans: list[tuple[float, float, float]] = []  # closed (start s, end s, spread deg)
        self.latest_s = -math.inf  # end of the latest judged window
        self._hot = False  # whether that window was hot
        self._recent: list[tuple[float, float, bool]] = []  # the latest windows judged: start s, end s, hot

    def feed(self, t_s: FloatArray, acc_ms2: FloatArray) -> list[tuple[float, float, float]]:
        """Take accelerometer samples (uniformly spaced or not, m/s², device axes) interpolated at the grid
        (``t_s`` increasing, ``acc_ms2`` (n, 3)); return the spans closed meanwhile."""
        if t_s.size == 0:
            return []
        if math.isnan(self._t0):
            self._t0 = float(t_s[0])
        k_end = math.floor((float(t_s[-1]) - self._t0) * RATE_HZ + 1e-9) + 1
        if k_end <= self._k:
            return []
        tg = self._t0 + np.arange(self._k, k_end) / RATE_HZ
        self._k = k_end
        a = np.stack([np.interp(tg, t_s, acc_ms2[:, j]) for j in range(3)], axis=1)
        if self._zi is None:
            self._zi = np.stack([signal.sosfilt_zi(self._sos) * a[0, j] for j in range(3)], axis=-1)
        g, self._zi = signal.sosfilt(self._sos, a, axis=0, zi=self._zi)
        up = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
        first = self._k - tg.size - self._t.size  # grid index of the kept tail's first sample
        self._t, self._up = np.r_[self._t, tg], np.vstack([self._up, up])
        closed: list[tuple[float, float, float]] = []
        lo = max(first + self._n_win, self._judged + 1)
        ends = [e for e in range(lo, self._k + 1) if (e - self._n_win) % self._hop == 0]
        self._judged = self._k
        for e in ends:  # windows [e - n_win, e) in grid indices, starting on the hop grid as the batch rule's
            win = self._up[e - self._n_win - first : e - first]
            closed += self._judge(self._t[e - self._n_win - first : e - first], win)
        keep = max(0, self._t.size - self._n_win)
        self._t, self._up = self._t[keep:], self._up[keep:]
        return closed

    def _judge(self, tw: FloatArray, win: FloatArray) -> list[tuple[float, float, float]]:
        """Judge the window of grid times ``tw`` and up vectors ``win``; return the span it closes, if any."""
        t_a, t_b = float(tw[0]), float(tw[-1])
        hot = cone_spread_deg(win) > HANDLING_TILT_DEG
        self.latest_s, self._hot = t_b, hot
        self._recent.append((t_a, t_b, hot))
        del self._recent[:-40]
        out: list[tuple[float, float, float]] = []
        if self._open is not None and t_a - self._open[1] > MERGE_GAP_S:  # no later window can merge with it
            out.append((self._open[0], self._open[1], cone_spread_deg(np.vstack(self._open_up))))
            self.spans.append(out[-1])
            self._open, self._open_up = None, []
        if hot:
            if self._open is None:
                self._open, self._open_up = [t_a, t_b], [win]
            else:
                self._open_up.append(win[tw > self._open[1]])
                self._open[1] = t_b
        return out

    def handling_at(self, t_s: float, by_s: float) -> bool:
        """Whether ``t_s`` (seconds) is handling as judged by ``by_s`` (the windows ended by then): it falls in a
        hot window, or the latest window is hot (the phone is being handled). Independent of the batching."""
        known = [w for w in self._recent if w[1] <= by_s]
        if known and known[-1][2]:
            return True
        return any(hot and a <= t_s <= b for a, b, hot in known)

    @property
    def ended_span(self) -> tuple[float, float] | None:
        """The open span (start, end seconds) whose handling has ended for now: its latest window is clear (a
        later hot window within :data:`MERGE_GAP_S` may still extend it); None while the phone is handled or no
        span is open."""
        return None if self._open is None or self._hot else (self._open[0], self._open[1])

    @property
    def handling_now(self) -> bool:
        """The latest window was hot (a span is open)."""
        return self._open is not None

    def rotation(self) -> tuple[float, float] | None:
        """The longest closed span fit for a magnetometer calibration (as :attr:`Activity.rotation_s`)."""
        fit = [(a, b) for a, b, sp in self.spans if b - a >= MIN_ROTATION_S and sp >= MIN_ROTATION_SPREAD_DEG]
        return max(fit, key=lambda s: s[1] - s[0]) if fit else None
