"""Walking direction vs device heading: a constant offset learned against GNSS during calibration.

When the phone is not pointed where the walker goes (trouser pocket, bag, a recorder whose forward axis is x),
the device heading ψ_dev (the azimuth of a device axis, :mod:`navpdr.pdr.attitude`) differs from the walking
direction by a roughly constant angle δ for as long as the phone stays put. δ is the circular mean, over the
calibration window, of (GNSS course − ψ_dev), each sample weighted by the GNSS displacement it rests on; the
walking direction is then ψ_dev + δ. The GNSS course at time t is the bearing of the displacement between the
GNSS track (3-s moving average in ENU) at t − ``half_span_s`` and t + ``half_span_s``, used only where that
displacement exceeds ``min_disp_m``. A fit whose mean resultant length is below ``min_consistency`` (the
offset wanders: the phone moved in the pocket, or GNSS is poor) is refused with :class:`CalibrationError`.

δ stands for two things: where the phone points (attitude) and any constant heading error of the calibration
(on real walks calibrated while walking it is mostly the latter). :func:`walking_axis` gives independent
evidence on the first: the principal axis of the horizontal acceleration at the step frequencies (braking and
push-off act along the walking direction; 180° ambiguous) relative to the device's forward axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

from navpdr.errors import CalibrationError
from navpdr.geo import LocalFrame, bearing_deg
from navpdr.walk import Positions

FloatArray = npt.NDArray[np.float64]

MIN_CONSISTENCY = 0.5
#: GNSS course errors are correlated over about this long (seconds): samples closer than this are not independent.
COURSE_CORRELATION_S = 20.0
#: Course samples are taken every this many seconds (the calibration grid of :mod:`navpdr.pdr.fusion`).
COURSE_SAMPLE_S = 0.5
#: An offset whose standard error exceeds this (degrees) is not determined: it is reported, not applied.
MAX_OFFSET_SE_DEG = 15.0
#: Band of the horizontal acceleration whose principal axis is the walking axis, Hz (steps and harmonics).
AXIS_BAND_HZ = (0.6, 4.0)
#: A phone "points forward" when the walking axis is within this angle of its forward axis (mod 180°), degrees.
FORWARD_AXIS_TOL_DEG = 20.0
#: Smallest ratio of the principal variances for the axis to count (a round cloud has no direction).
MIN_AXIS_RATIO = 1.5


@dataclass
class HeadingOffset:
    """δ (degrees, add to the device heading to get the walking direction), its circular spread (degrees) and
    consistency R in [0, 1], from ``samples`` course samples."""

    offset_deg: float
    spread_deg: float
    consistency: float
    samples: int
    applied: bool = True

    @property
    def standard_error_deg(self) -> float:
        """Standard error of δ, degrees: the spread over √(independent samples), GNSS course errors being
        correlated over :data:`COURSE_CORRELATION_S`."""
        n_eff = max(1.0, self.samples * COURSE_SAMPLE_S / COURSE_CORRELATION_S)
        return self.spread_deg / math.sqrt(n_eff)

    @property
    def determined(self) -> bool:
        """δ is known well enough to apply: its standard error is within :data:`MAX_OFFSET_SE_DEG`."""
        return self.standard_error_deg <= MAX_OFFSET_SE_DEG

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary (``applied``: whether the walking direction used it)."""
        return {
            "offset_deg": round(self.offset_deg, 2),
            "spread_deg": round(self.spread_deg, 2),
            "consistency": round(self.consistency, 3),
            "samples": self.samples,
            "standard_error_deg": round(self.standard_error_deg, 2),
            "determined": self.determined,
            "applied": self.applied,
        }


@dataclass
class WalkingAxis:
    """Principal axis of the horizontal step acceleration: ``angle_deg`` from the device forward axis projected
    on the horizontal (clockwise positive, in (−90, 90]: the axis has no sign), ``ratio`` of the principal
    variances, from ``samples`` samples."""

    angle_deg: float
    ratio: float
    samples: int

    @property
    def pointing_forward(self) -> bool:
        """The walking axis is determined and within :data:`FORWARD_AXIS_TOL_DEG` of the forward axis."""
        return self.ratio >= MIN_AXIS_RATIO and abs(self.angle_deg) <= FORWARD_AXIS_TOL_DEG

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"angle_deg": round(self.angle_deg, 2), "ratio": round(self.ratio, 2), "samples": self.samples,
                "pointing_forward": self.pointing_forward}  # fmt: skip


def walking_axis(acc_ms2: npt.ArrayLike, up: npt.ArrayLike, forward: npt.ArrayLike, rate_hz: float) -> WalkingAxis:
    """The walking axis relative to the device axis ``forward`` (3,) from uniformly sampled accelerometer
    readings ``acc_ms2`` (n, 3, m/s²) and unit gravity-up ``up`` (n, 3), both device axes, at ``rate_hz``:
    the horizontal acceleration expressed along (forward, right) — the forward axis projected on the
    horizontal, and right = forward × up — band-passed to :data:`AXIS_BAND_HZ`, and its principal axis."""
    a = np.asarray(acc_ms2, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    n = a.shape[0]
    if n < 4 * rate_hz:
        raise CalibrationError("fewer than 4 s of accelerometer samples; cannot find the walking axis")
    f = np.asarray(forward, dtype=np.float64)
    fh = f[None, :] - (u @ f)[:, None] * u
    fh /= np.maximum(np.linalg.norm(fh, axis=1, keepdims=True), 1e-9)
    right = np.cross(fh, u)
    x = np.stack([(a * fh).sum(axis=1), (a * right).sum(axis=1)])
    lo, hi = AXIS_BAND_HZ
    sos = signal.butter(2, [lo, min(hi, 0.45 * rate_hz)], btype="band", fs=rate_hz, output="sos")
    x = signal.sosfiltfilt(sos, x, axis=1)
    ev, vec = np.linalg.eigh(np.cov(x))
    v = vec[:, -1]
    angle = (math.degrees(math.atan2(v[1], v[0])) + 90.0) % 180.0 - 90.0
    return WalkingAxis(angle, float(ev[-1] / max(ev[0], 1e-12)), n)


def gnss_course_deg(
    gnss: Positions, t_s: npt.ArrayLike, frame: LocalFrame, half_span_s: float = 2.0
) -> tuple[FloatArray, FloatArray]:
    """(course in degrees from true north, displacement in metres) of the smoothed GNSS track around ``t_s``."""
    e, n = frame.to_enu(gnss.lat_deg, gnss.lon_deg)
    tg = np.arange(gnss.t_s[0], gnss.t_s[-1] + 1e-9, 0.5)
    eg, ng = np.interp(tg, gnss.t_s, e), np.interp(tg, gnss.t_s, n)
    if tg.size >= 6:
        k = np.ones(6) / 6  # 3 s at 0.5 s
        eg = np.convolve(np.pad(eg, 3, mode="edge"), k, mode="same")[3:-3]
        ng = np.convolve(np.pad(ng, 3, mode="edge"), k, mode="same")[3:-3]
    t = np.asarray(t_s, dtype=np.float64)
    de = np.interp(t + half_span_s, tg, eg) - np.interp(t - half_span_s, tg, eg)
    dn = np.interp(t + half_span_s, tg, ng) - np.interp(t - half_span_s, tg, ng)
    return bearing_deg(de, dn), np.asarray(np.hypot(de, dn), dtype=np.float64)


def learn_heading_offset(
    t_s: npt.ArrayLike,
    device_heading_deg: npt.ArrayLike,
    gnss: Positions,
    frame: LocalFrame,
    min_disp_m: float = 2.0,
    min_consistency: float = MIN_CONSISTENCY,
) -> HeadingOffset:
    """δ such that walking direction = device heading + δ, from samples at ``t_s`` inside the calibration window.

    ``device_heading_deg`` (degrees from true north) at ``t_s`` (seconds); ``gnss`` the fixes of that window.
    """
    if len(gnss) < 3:
        raise CalibrationError("fewer than three GNSS fixes in the calibration window; cannot learn walking direction")
    t = np.asarray(t_s, dtype=np.float64)
    course, disp = gnss_course_deg(gnss, t, frame)
    inside = (t > gnss.t_s[0] + 2.0) & (t < gnss.t_s[-1] - 2.0) & (disp >= min_disp_m)
    if inside.sum() < 5:
        raise CalibrationError("the GNSS track barely moves in the calibration window; cannot learn walking direction")
    d = np.radians(course[inside] - np.asarray(device_heading_deg, dtype=np.float64)[inside])
    w = disp[inside]
    c, s = float(np.sum(w * np.cos(d))), float(np.sum(w * np.sin(d)))
    r = math.hypot(c, s) / float(w.sum())
    offset = math.degrees(math.atan2(s, c))
    spread = math.degrees(math.sqrt(max(0.0, -2.0 * math.log(max(r, 1e-12)))))
    if r < min_consistency:
        raise CalibrationError(
            f"walking direction vs device heading is not consistent in the calibration window (R = {r:.2f}); "
            "the phone moved or GNSS is poor"
        )
    return HeadingOffset(offset, spread, r, int(inside.sum()))


#: Seconds of walking on each side of a posture change that the offset after it is carried across from.
POSTURE_SIDE_WALK_S = 5.0
#: Fewest steps on each side of a posture change for the carried offset to be determined.
POSTURE_MIN_STEPS = 4
#: Largest circular spread (degrees) of the headings on either side: a walker who turns through the change
#: (a corner while pocketing the phone) leaves the offset after it undetermined. A 30° turn halfway through
#: a side spreads it by about 15°; a straight walk's fused step headings spread 2–5° (simulated hand and
#: pocket walks).
POSTURE_MAX_SPREAD_DEG = 15.0


@dataclass(frozen=True)
class PostureOffset:
    """The walking offset after a posture change ``span_s`` (seconds): ``offset_deg`` applied from the span's
    end on (degrees, added to the device heading), learned by carrying the walking direction across the change
    (``determined``), or the offset before it kept (not determined: ``note`` says why). ``steps`` and
    ``spread_deg`` are those of the two sides (before, after)."""

    span_s: tuple[float, float]
    offset_deg: float
    determined: bool
    steps: tuple[int, int]
    spread_deg: tuple[float, float]
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "span_s": [round(self.span_s[0], 2), round(self.span_s[1], 2)],
            "offset_deg": round(self.offset_deg, 2),
            "determined": self.determined,
            "steps": list(self.steps),
            "spread_deg": [round(s, 2) for s in self.spread_deg],
            "note": self.note,
        }


def circular_mean_spread(deg: FloatArray) -> tuple[float, float]:
    """(circular mean, circular standard deviation) of angles ``deg``, degrees."""
    z = np.exp(1j * np.radians(deg)).mean()
    r = max(float(abs(z)), 1e-12)
    return math.degrees(math.atan2(z.imag, z.real)) % 360.0, math.degrees(math.sqrt(-2.0 * math.log(min(r, 1.0))))


def _angle_deg(u: FloatArray, v: FloatArray) -> float:
    """Angle between vectors ``u`` and ``v``, degrees."""
    c = float(u @ v) / max(float(np.linalg.norm(u) * np.linalg.norm(v)), 1e-12)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def carried_offset(span: tuple[float, float], t: FloatArray, dev: FloatArray, current: float) -> PostureOffset:
    """The offset after ``span`` (seconds) carried across it, from steps at ``t`` (seconds) with device headings
    ``dev`` (degrees, true north): the walking direction over the side before (device heading + ``current``)
    less the device heading over the side after (see :func:`posture_offsets`; a causal caller passes the steps
    so far)."""
    a, b = span
    before = (t >= a - POSTURE_SIDE_WALK_S) & (t < a)
    after = (t > b) & (t <= b + POSTURE_SIDE_WALK_S)
    n = (int(before.sum()), int(after.sum()))
    if min(n) < POSTURE_MIN_STEPS:
        return PostureOffset(span, current, False, n, (math.nan, math.nan),
                             f"fewer than {POSTURE_MIN_STEPS} steps within {POSTURE_SIDE_WALK_S:g} s on a side: "
                             "the offset before is kept")  # fmt: skip
    walked, s0 = circular_mean_spread(dev[before] + current)
    pointed, s1 = circular_mean_spread(dev[after])
    if max(s0, s1) > POSTURE_MAX_SPREAD_DEG:
        return PostureOffset(span, current, False, n, (s0, s1),
                             f"the headings beside it spread {max(s0, s1):.0f}° (> {POSTURE_MAX_SPREAD_DEG:g}°: a "
                             "turn through the change): the offset before is kept")  # fmt: skip
    return PostureOffset(span, (walked - pointed + 180.0) % 360.0 - 180.0, True, n, (s0, s1), "carried across")


def held_before(
    span: tuple[float, float], up_after: FloatArray, known: list[tuple[FloatArray, float]], same_posture_deg: float
) -> PostureOffset | None:
    """The record of a change ``span`` (seconds) back into a posture held before: the nearest of ``known``
    (gravity-up in device axes, its offset in degrees) when gravity-up after the change, ``up_after``, is within
    ``same_posture_deg`` of it; None when the posture is new."""
    angles = [_angle_deg(up_after, up) for up, _ in known]
    if not angles:
        return None
    j = int(np.argmin(angles))
    if angles[j] >= same_posture_deg:
        return None
    return PostureOffset(span, known[j][1], True, (0, 0), (math.nan, math.nan),
                         f"back in a posture held before (gravity {angles[j]:.0f}° from it)")  # fmt: skip


def posture_offsets(
    t_s: npt.ArrayLike,
    device_heading_deg: npt.ArrayLike,
    offset_deg: float,
    changes_s: tuple[tuple[float, float], ...],
    up_sides: list[tuple[FloatArray, FloatArray]],
    same_posture_deg: float,
) -> tuple[FloatArray, list[PostureOffset]]:
    """Per-step walking offset (degrees, add to ``device_heading_deg`` at steps ``t_s``, seconds) when the phone
    changes posture mid-walk (``changes_s``: handling spans after which gravity sits elsewhere, in time order;
    ``up_sides`` the mean gravity-up in device axes before and after each).

    A phone moved from hand to pocket points elsewhere, so the offset learned before no longer holds after.
    * Back in a posture it held before (gravity-up within ``same_posture_deg`` of that posture's), the phone
      points as it pointed then: that posture's offset again (the offset of the calibration window for the
      posture it was learned in).
    * In a new posture: people mostly do not turn while they pocket a phone, so the walking direction over the
      :data:`POSTURE_SIDE_WALK_S` before the span (device heading + the offset so far) is carried to the same
      length of walking after it: the new offset is that direction less the device heading after. It is
      determined when each side has :data:`POSTURE_MIN_STEPS` steps and a spread within
      :data:`POSTURE_MAX_SPREAD_DEG`; otherwise the offset so far is kept, and the record says why."""
    t = np.asarray(t_s, dtype=np.float64)
    dev = np.asarray(device_heading_deg, dtype=np.float64)
    offsets = np.full(t.size, float(offset_deg))
    records: list[PostureOffset] = []
    known: list[tuple[FloatArray, float]] = []  # (gravity-up of a posture, its determined offset)
    for span, (up_before, up_after) in zip(changes_s, up_sides, strict=True):
        k = int(np.searchsorted(t, span[0]))
        current = float(offsets[k - 1]) if k > 0 else float(offset_deg)
        if not known:
            known.append((up_before, current))
        held = held_before(span, up_after, known, same_posture_deg)
        if held is not None:
            rec = held
        else:
            rec = carried_offset(span, t, dev, current)
            if rec.determined:
                known.append((up_after, rec.offset_deg))
        offsets[t > span[1]] = rec.offset_deg
        records.append(rec)
    return offsets, records
