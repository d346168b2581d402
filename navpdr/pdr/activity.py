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

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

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
    up = gravity_up(acc, t, TILT_CUTOFF_HZ)
    m = up.mean(axis=0)
    m /= max(float(np.linalg.norm(m)), 1e-12)
    return float(np.sqrt((np.degrees(np.arccos(np.clip(up @ m, -1.0, 1.0))) ** 2).mean()))


def _posture_changed(acc: Stream, span: tuple[float, float]) -> bool:
    """Whether gravity-up sits :data:`POSTURE_CHANGE_DEG` apart in the :data:`POSTURE_SIDE_S` before and after
    ``span`` (seconds); False when either side is off the recording."""
    a, b = span
    if a - POSTURE_SIDE_S < acc.t_s[0] or b + POSTURE_SIDE_S > acc.t_s[-1]:
        return False
    before = gravity_up(acc, uniform_grid(a - POSTURE_SIDE_S, a, RATE_HZ), TILT_CUTOFF_HZ).mean(axis=0)
    after = gravity_up(acc, uniform_grid(b, b + POSTURE_SIDE_S, RATE_HZ), TILT_CUTOFF_HZ).mean(axis=0)
    cos = float(before @ after) / max(float(np.linalg.norm(before) * np.linalg.norm(after)), 1e-12)
    return bool(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) >= POSTURE_CHANGE_DEG)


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
