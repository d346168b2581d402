"""A causal (streaming) PDR: raw sensor rows in, in time order and in batches of any size; steps out.

It runs the batch ``fusion`` PDR's own stages (:mod:`navpdr.pdr.fusion`) on the samples received so far,
each in a causal form kept beside its batch form (one rule, two feeds):

1. the accelerometer is linearly interpolated onto a ``rate_hz`` (50 Hz) grid as samples arrive;
2. gravity: a causal 2nd-order Butterworth low-pass (``gravity_cutoff_hz``) of the three axes → unit "up";
3. steps: |a| through a causal band-pass (``band_hz``); a step is a sample that is the largest within
   ``peak_window_s`` on both sides, above max(``min_peak_ms2``, ``rel_peak`` × the running RMS of the band
   signal over ``rms_window_s``), at least ``min_step_interval_s`` after the previous step. It is decided
   ``peak_window_s`` (0.2 s) after the peak, so every step is out within 0.5 s of its footfall;
4. phone handling (:class:`navpdr.pdr.activity.HandlingMonitor`, the tilt rule of
   :func:`~navpdr.pdr.activity.detect_activity` fed causally): a step that falls in a handling window judged
   by its decision time, or is decided while the phone is being handled, is not a step (a figure-eight, taking
   the phone out of a pocket). A closed handling span of at least
   :data:`~navpdr.pdr.activity.SUSTAINED_HANDLING_S` restarts the heading filter, as in ``fusion``;
5. heading: the tilt-compensated magnetic azimuth of the device's forward axis
   (:func:`~navpdr.pdr.attitude.azimuth_of_axis_deg`, :func:`~navpdr.pdr.attitude.forward_axis`), calibrated,
   fused with the gyro's yaw rate less its still-spell bias (:func:`~navpdr.pdr.attitude.gyro_bias_rad_s`)
   by fusion's complementary filter fed causally (:class:`~navpdr.pdr.attitude.HeadingFuser`, τ =
   ``gyro_time_constant_s``, 60 s as ``fusion``), averaged over the step (circular mean), plus the WMM
   declination (east positive) and the walking offset when it is applied;
6. the heading check (:func:`navpdr.pdr.checks.heading_check`) on the fused and magnetic headings of the last
   ``check_span_s`` of walking, every ``refit_every_s``: when it fails, with the magnetometer undisturbed
   (:func:`~navpdr.pdr.gating.magnetic_gate`, share ≤ fusion's ``fallback_max_disturbed``) or the failure
   persistent, the filter falls back on :data:`~navpdr.pdr.fusion.FALLBACK_TIME_CONSTANT_S` from then on;
7. calibration while GNSS is good (fixes with accuracy ≤ ``gnss_good_acc_m``), refitted every
   ``refit_every_s`` on the material since the start: the magnetometer as ``fusion`` chains it — a rotation
   found by the handling monitor (the undeclared figure-eight) first
   (:func:`~navpdr.pdr.magcal.fit_magnetometer`), else the hard iron referenced to the GNSS course
   (:func:`~navpdr.pdr.magcal.fit_hard_iron_heading`), else the WMM/ellipsoid fit on everything so far; the
   still-spell gyro bias; the walking offset against the GNSS course
   (:func:`~navpdr.pdr.walking_direction.learn_heading_offset`), applied by fusion's rule
   (:func:`navpdr.pdr.fusion.judge_offset`: not when not determined, nor weak evidence for a phone calibrated on
   a rotation that points along its walking axis); one step length, fusion's fit of the matcher's
   ``constant`` model (GNSS delay, 10-s segments), kept only within :data:`~navpdr.pdr.fusion.PLAUSIBLE_STEP_M`
   and reported (:meth:`StreamPdr.to_json`); the steps carry it only with ``fit_step_length``, else every step
   is ``default_step_length_m`` long: the live matcher learns one step scale per walk against GNSS (a slow
   random walk), and a length that changed under it at every refit is what lost it after GNSS ended
   (docs/server.md, "The stream PDR's one step length"). The receiver's lag and smoothing behind the steps
   (:func:`~navpdr.pdr.step_models.gnss_delay_s`, the same fit as the batch PDR's) are kept with the
   calibration (frozen with it) and reported as ``gnss_delay``; each refit judges them by the offline matcher's
   rule (:func:`navpdr.matching.receiver.judge_receiver`: only a determined low-pass, and not when the undone
   fixes move faster than 2.5 m/s at the median; live also only once the refit before found about the same τ,
   :func:`_confirmed`), and from then on **the good fixes given out with the steps
   (``StreamStep.fix``) have the smoothing undone**, one by one as they arrive
   (:func:`~navpdr.matching.receiver.unfilter_fix`: x_k = y_k + τ·(y_k − y_{k−1})/Δt from the previous good
   fix): the live matcher downstream then learns its step scale and position from fixes as the walker was,
   as the offline matcher does. The undo lives here because the stream PDR sees every good fix (a step
   carries only the latest) and owns the model and its frame. Before the first judgement, with
   ``undo_receiver`` off, and for the first fix after a gap of more than ``gnss_lost_s``, the fixes go out as
   recorded; the calibration material keeps them as recorded. The delay is not undone live: an undone fix
   describes the walker ``delay_s`` before it arrived, but the steps of that time are already out, so it goes
   with the next step as before (``to_json()["gnss_receiver"]`` says what is used); the live session re-matches
   its past with the fixes so far (:meth:`StreamPdr.good_fixes`) undone, delay included, when the model changes
   (:mod:`navpdr.server.live`).
   When no good fix has come for ``gnss_lost_s`` the calibration is **frozen**; with ``settle_on_gnss`` (the
   default) a refit whose result would arrive after the last good fix is dropped (a matcher downstream never
   sees the change against GNSS), else the calibration is refitted a last time. A good fix after that (the
   end of a dropout) starts the learning again.
   A refit runs in a background thread on a copy of the material and is used from ``fit_delay_s`` (2 s) of
   samples later on (waiting for it if need be), so its cost stays off the feeding and the result does not
   depend on timing or the machine's load. Memory per session is bounded: the 50 Hz material of the gyro
   bias, the rotation fit and the walking axis is kept for the last ``buffer_s`` seconds, the calibration
   material (5 Hz magnetometer and gravity, good fixes, step times) for the last ``cal_span_s`` (600 s), the
   heading check's for ``check_span_s``: a walk longer than that calibrates on its latest part.
   Before the first fit the magnetometer is used as recorded.

The steps do not depend on the batching (the grids are indexed from the first sample); the calibration is
refitted at batch ends, so headings may differ slightly. Steps already given out are never revised. Units:
seconds (the walk's time base), metres, µT, degrees clockwise from true north.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage, signal

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.activity import (
    HOP_S,
    MIN_ROTATION_S,
    MIN_ROTATION_SPREAD_DEG,
    SUSTAINED_HANDLING_S,
    HandlingMonitor,
    detect_activity,
)
from navpdr.pdr.attitude import (
    FUSION_TIME_CONSTANT_S,
    HeadingFuser,
    azimuth_of_axis_deg,
    forward_axis,
    gravity_up,
    spell_biases,
    still_spells,
    yaw_rate_rad_s,
)
from navpdr.pdr.checks import heading_check
from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field
from navpdr.pdr.fusion import DEFAULT_OPTIONS, FALLBACK_TIME_CONSTANT_S, PLAUSIBLE_STEP_M, judge_offset
from navpdr.pdr.gating import magnetic_gate
from navpdr.pdr.magcal import MagFit, decimate_index, fit_hard_iron_heading, fit_magnetometer
from navpdr.pdr.step_models import GnssDelay, StepFeatures, fit_step_length, gnss_delay_s
from navpdr.pdr.stream_posture import CausalPosture
from navpdr.pdr.walking_direction import (
    COURSE_SAMPLE_S,
    WalkingAxis,
    gnss_course_deg,
    learn_heading_offset,
    walking_axis,
)
from navpdr.walk import SENSOR_GAP_S, Positions, Stream, Walk, join_spans

FloatArray = npt.NDArray[np.float64]


class _TangentFrame(LocalFrame):
    """A :class:`~navpdr.geo.LocalFrame` on the tangent plane (equirectangular about the origin): enough for the
    calibration's GNSS course and path length over a few km (relative error ~1e-4), and about a thousand times
    cheaper to make than the transverse Mercator one, which a server pays for on every session."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fwd", None)
        object.__setattr__(self, "_inv", None)

    def to_enu(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        k = math.cos(math.radians(self.lat0_deg))
        lat, lon = np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float)
        return (np.radians(lon - self.lon0_deg) * k * EARTH_RADIUS_M, np.radians(lat - self.lat0_deg) * EARTH_RADIUS_M)

    def to_latlon(self, e_m: npt.ArrayLike, n_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        k = math.cos(math.radians(self.lat0_deg))
        e, n = np.asarray(e_m, dtype=float), np.asarray(n_m, dtype=float)
        return (self.lat0_deg + np.degrees(n / EARTH_RADIUS_M), self.lon0_deg + np.degrees(e / (k * EARTH_RADIUS_M)))


#: Mean Earth radius (metres) of the tangent-plane frame.
EARTH_RADIUS_M = 6_371_008.8
#: Most samples a hard-iron fit is given (evenly spaced over the calibration so far): bounds its cost.
MAX_FIT_SAMPLES = 150


@dataclass(frozen=True)
class StreamPdrConfig:
    """Parameters of :class:`StreamPdr` (see the module docstring; seconds, Hz, m/s², metres)."""

    rate_hz: float = 50.0
    gravity_cutoff_hz: float = 0.3
    band_hz: tuple[float, float] = (0.7, 3.0)
    peak_window_s: float = 0.2
    min_step_interval_s: float = 0.3
    min_peak_ms2: float = 0.5
    rel_peak: float = 0.6
    rms_window_s: float = 3.0
    gnss_good_acc_m: float = 20.0
    gnss_lost_s: float = 5.0
    refit_every_s: float = 10.0
    default_step_length_m: float = 0.7
    cal_rate_hz: float = 5.0
    fit_delay_s: float = 2.0
    gyro_time_constant_s: float = FUSION_TIME_CONSTANT_S
    check_span_s: float = 600.0
    track_bias: bool = True
    buffer_s: float = 30.0
    cal_span_s: float = 600.0
    settle_on_gnss: bool = False
    fit_step_length: bool = False
    undo_receiver: bool = True

    def __post_init__(self) -> None:
        lo, hi = self.band_hz
        if not (self.rate_hz > 0 and 0 < lo < hi < self.rate_hz / 2 and 0 < self.gravity_cutoff_hz < lo):
            raise ConfigError("stream PDR: need 0 < gravity_cutoff_hz < band_hz[0] < band_hz[1] < rate_hz / 2")
        if not (0 < self.peak_window_s <= 0.3 and 0 < self.min_step_interval_s):
            raise ConfigError(
                "stream PDR: need 0 < peak_window_s <= 0.3 s (steps out within 0.5 s) and an interval > 0"
            )
        for name in ("min_peak_ms2", "rel_peak", "rms_window_s", "gnss_good_acc_m", "gnss_lost_s", "refit_every_s",
                     "default_step_length_m", "cal_rate_hz", "check_span_s", "buffer_s", "cal_span_s"):  # fmt: skip
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"stream PDR: {name} must be a positive number, got {getattr(self, name)!r}")
        if not (math.isfinite(self.gyro_time_constant_s) and self.gyro_time_constant_s >= 0):
            raise ConfigError(
                f"stream PDR: gyro_time_constant_s must be >= 0 (0: no gyro), got {self.gyro_time_constant_s!r}"
            )
        if self.cal_span_s < 60.0:
            raise ConfigError(f"stream PDR: cal_span_s must be at least 60 s, got {self.cal_span_s!r}")
        if not (math.isfinite(self.fit_delay_s) and 0 <= self.fit_delay_s <= 10):
            raise ConfigError(f"stream PDR: fit_delay_s must be within 0..10 s, got {self.fit_delay_s!r}")


@dataclass(frozen=True)
class StreamStep:
    """One step: ``t_s`` (the peak, seconds), ``length_m``, ``heading_deg`` (walking direction, true north),
    ``decided_s`` the sample time at which it was decided, ``frozen`` whether the calibration was frozen,
    ``fix`` the latest good GNSS fix (lat, lon, acc_m) received since the previous step, if any, and
    ``unseen_s`` the seconds the phone's sensors paused since the previous step (the walker may have walked
    on unseen, see :func:`navpdr.matching.pauses.unseen_s`)."""

    t_s: float
    length_m: float
    heading_deg: float
    decided_s: float
    frozen: bool
    fix: tuple[float, float, float] | None = None
    unseen_s: float = 0.0


#: Samples of up (at ``cal_rate_hz``) while walking from which the phone's forward axis is learned (4 s at 5 Hz).
MIN_WALKING_UP = 20


@dataclass
class _Calibration:
    """What the refits learned: the magnetometer fit (and the rotation span it came from), the walking offset
    applied (0 when not) and as learned, the step length, refits made, notes; the receiver's lag and smoothing
    (``gnss_delay``) and the judgement whether the fixes are given out with it undone (``receiver``, the note
    of :func:`navpdr.matching.receiver.judge_receiver`)."""

    fit: MagFit | None = None
    offset_deg: float = 0.0
    step_length_m: float = math.nan
    fits: int = 0
    notes: list[str] = field(default_factory=list)
    rotation: tuple[float, float] | None = None
    offset_learned_deg: float | None = None
    gnss_delay: GnssDelay | None = None
    receiver: dict[str, Any] | None = None
    #: the forward axis came from walking (at least :data:`MIN_WALKING_UP` samples of up after the rotation, if
    #: any), not from the device's y axis or the up of a phone not yet walked with
    forward_learned: bool = False


class _Buffer:
    """The 50 Hz material of the last ``limit_s`` seconds: grid times, raw acc, up, gyro and raw mag (NaN where
    a stream has not started), appended batch by batch."""

    def __init__(self, limit_s: float) -> None:
        self.limit_s = limit_s
        self.parts: list[FloatArray] = []  # (n, 13): t, acc, up, gyro, mag

    def add(self, tg: FloatArray, a: FloatArray, up: FloatArray, gyro: FloatArray | None,
            mag: FloatArray | None) -> None:  # fmt: skip
        """Append a batch's grid samples and forget those older than ``limit_s``."""
        if tg.size == 0:
            return
        nan = np.full((tg.size, 3), np.nan)
        self.parts.append(np.column_stack([tg, a, up, nan if gyro is None else gyro, nan if mag is None else mag]))
        while len(self.parts) > 1 and self.parts[0][-1, 0] < tg[-1] - self.limit_s:
            del self.parts[0]

    def rows(self, since_s: float = -math.inf) -> FloatArray:
        """The rows at or after ``since_s`` (seconds), (n, 13)."""
        r = np.vstack(self.parts) if self.parts else np.zeros((0, 13))
        return r[r[:, 0] >= since_s]


class StreamPdr:
    """Feed walk batches with :meth:`feed` (a :class:`~navpdr.walk.Walk` per batch, in time order); each call
    returns the steps decided with those samples. ``start_time`` dates the walk for the WMM; an undated walk
    is taken at :data:`~navpdr.pdr.declination.UNDATED_EPOCH`, as the batch PDR takes it (not today's date,
    which would make the same samples give other headings on another day, or after a restart)."""

    def __init__(self, config: StreamPdrConfig | None = None, start_time: datetime | None = None) -> None:
        self.cfg = c = config or StreamPdrConfig()
        self.start_time = start_time or UNDATED_EPOCH
        self._dt = 1.0 / c.rate_hz
        self._sos_g = signal.butter(2, c.gravity_cutoff_hz / (c.rate_hz / 2), output="sos")
        self._sos_b = signal.butter(2, [c.band_hz[0] / (c.rate_hz / 2), c.band_hz[1] / (c.rate_hz / 2)], "band",
                                    output="sos")  # fmt: skip
        self._zi_g: FloatArray | None = None
        self._zi_b: FloatArray | None = None
        self._w = max(1, round(c.peak_window_s * c.rate_hz))
        self._rms_alpha = 1.0 / (c.rms_window_s * c.rate_hz)
        self._ms = 0.0  # running mean square of the band signal
        self._t0 = math.nan  # grid time 0 (the first accelerometer sample)
        self._k_next = 0  # index of the next grid sample
        self._last_acc: tuple[float, FloatArray] | None = None
        self._last_mag: tuple[float, FloatArray] | None = None
        self._last_gyro: tuple[float, FloatArray] | None = None
        self._mag_last: tuple[FloatArray, FloatArray] | None = None  # the latest grid (raw mag, up)
        self._fuser: HeadingFuser | None = None
        self._fwd_old = np.array([0.0, 1.0, 0.0])
        self._up = np.array([0.0, 0.0, 1.0])
        self._fwd = np.array([0.0, 1.0, 0.0])
        self.handling = HandlingMonitor()
        self._buf = _Buffer(c.buffer_s)
        #: the walking offset across posture changes while the calibration is frozen (stream_posture)
        self.posture = CausalPosture(self._buf.rows)
        self._posture_restart_s = math.inf  # grid time of the latest restart for a posture change
        self._rot: tuple[tuple[float, float], FloatArray] | None = None  # the rotation span and its 50 Hz rows
        # the still-spell gyro bias: length-weighted sum of the spells' biases, their samples, counted up to
        self._bias_sum, self._bias_n, self._bias_upto = np.zeros(3), 0.0, -math.inf
        self._next_bias = math.nan
        #: the still-spell gyro bias removed (rad/s, device axes)
        self.gyro_bias = np.zeros(3)
        # the tail of the band signal kept for the peak test: grid times, values, thresholds, heading sin/cos
        self._bt = np.zeros(0)
        self._bv = np.zeros(0)
        self._thr = np.zeros(0)
        self._hs = np.zeros(0)
        self._hc = np.zeros(0)
        self._scanned = -math.inf  # grid times up to here were tested for peaks
        self._last_step = -math.inf
        self._last_peak = -math.inf  # the latest peak, kept or not (the interval rule)
        # calibration material while not frozen: 5 Hz (t, raw mag, up), good fixes, step times
        self._cal_t: list[float] = []
        self._cal_m: list[FloatArray] = []
        self._cal_up: list[FloatArray] = []
        self._cal_next = -math.inf
        # the heading check's material (5 Hz, the last check_span_s): t, fused and magnetic device heading, a
        # step in the last 2 s, calibrated mag, up
        self._chk: list[FloatArray] = []
        self._chk_next = -math.inf
        self._next_check = math.nan
        self.check: dict[str, Any] | None = None  # the latest heading check and whether it fell back
        self._fix_t: list[float] = []
        self._fix_lat: list[float] = []
        self._fix_lon: list[float] = []
        self._fix_acc: list[float] = []
        self._pending_fix: tuple[float, float, float] | None = None
        self._prev_fix: tuple[float, float, float] | None = None  # the previous good fix: t_s, east, north (m)
        self._step_t: list[float] = []
        self._next_trim = -math.inf
        self.cal = _Calibration()
        self.frozen = False
        self._next_fit = math.nan
        self._job: Future[tuple[_Calibration, FloatArray]] | None = None  # a refit under way
        self._job_apply_s = math.inf  # the sample time from which its result is used
        self._job_start_s = -math.inf  # the sample time it was started at
        #: the local frame at the first good fix, and that fix (t_s, lat, lon, acc_m); None before it
        self.frame: LocalFrame | None = None
        self.first_fix: tuple[float, float, float, float] | None = None
        #: degrees between the forward axis the steps used before it was first learned from walking and the
        #: learned one (device axes; None until learned): a phone in a pocket can have its axis reversed until then
        self.axis_turn_deg: float | None = None
        self._decl_east = 0.0
        self._field: tuple[float, float] | None = None  # WMM intensity µT, inclination deg
        self.steps_out = 0
        self.dropped_handling = 0  # peaks dropped as phone handling
        self.t_s = -math.inf  # the latest sample time fed
        #: the pauses of the accelerometer or the gyro over SENSOR_GAP_S so far (seconds: last sample before,
        #: first after; overlapping ones joined), as :meth:`navpdr.walk.Walk.sensor_gaps`
        self.sensor_gaps: list[tuple[float, float]] = []
        self._step_prev_s = -math.inf  # the previous step given out (for its unseen seconds)

    # ------------------------------------------------------------------------------------------ feeding
    def feed(self, batch: Walk) -> list[StreamStep]:
        """Take the rows of ``batch`` (a walk of the next samples, none before the previous batch's last
        sample) and return the steps decided meanwhile."""
        if batch.gnss is not None and len(batch.gnss):
            self._take_fixes(batch.gnss)
        if batch.mag is not None and len(batch.mag) and self._last_mag is None:
            self._last_mag = (float(batch.mag.t_s[0]), batch.mag.xyz[0].copy())
        out = self._grid(batch)
        self.t_s = max(self.t_s, batch.t_end_s)
        if self.t_s >= self._next_trim:
            self._trim()
        self._maybe_calibrate()
        self._maybe_bias()
        self._maybe_check()
        return out

    def _trim(self) -> None:
        """Forget the calibration material (5 Hz samples, fixes, step times) and the heading check's older than
        ``cal_span_s`` / ``check_span_s`` before the latest sample: memory and the refits' cost stay bounded
        however long the walk (the latest fix is always kept: it tells whether GNSS is lost)."""
        self._next_trim = self.t_s + self.cfg.refit_every_s
        since = self.t_s - self.cfg.cal_span_s
        k = bisect.bisect_left(self._cal_t, since)
        del self._cal_t[:k], self._cal_m[:k], self._cal_up[:k]
        k = min(bisect.bisect_left(self._fix_t, since), len(self._fix_t) - 1)
        if k > 0:
            del self._fix_t[:k], self._fix_lat[:k], self._fix_lon[:k], self._fix_acc[:k]
        del self._step_t[: bisect.bisect_left(self._step_t, since)]
        if len(self._chk) > 1:
            rows = np.vstack(self._chk)
            self._chk = [rows[rows[:, 0] >= self.t_s - self.cfg.check_span_s]]

    def good_fixes(self) -> Positions:
        """The good fixes of the calibration material (the last ``cal_span_s``), as recorded."""
        return Positions(np.array(self._fix_t), np.array(self._fix_lat), np.array(self._fix_lon),
                         np.array(self._fix_acc), "gnss")  # fmt: skip

    @property
    def warnings(self) -> list[str]:
        """What the session should warn of: posture changes whose walking offset after them was not determined."""
        return list(self.posture.warnings)

    def buffer_sizes(self) -> dict[str, int]:
        """How much material the session holds: 5 Hz calibration samples, good fixes, step times, heading-check
        rows (5 Hz), 50 Hz rows of the last ``buffer_s`` and of the rotation span."""
        return {
            "cal_samples": len(self._cal_t),
            "fixes": len(self._fix_t),
            "step_times": len(self._step_t),
            "check_rows": sum(len(r) for r in self._chk),
            "rows_50hz": sum(len(r) for r in self._buf.parts) + (0 if self._rot is None else len(self._rot[1])),
        }

    def _keep_rotation(self, closed: list[tuple[float, float, float]]) -> None:
        """Keep the rows of the longest closed handling span fit for a magnetometer calibration (as
        :attr:`~navpdr.pdr.activity.Activity.rotation_s`), widened by a hop of the tilt rule on each side: the
        causal low-pass judges the span ~0.3-0.5 s late."""
        for a, b, spread in closed:
            long = b - a >= MIN_ROTATION_S and spread >= MIN_ROTATION_SPREAD_DEG
            if long and (self._rot is None or b - a > self._rot[0][1] - self._rot[0][0]) and not self.frozen:
                rows = self._buf.rows(a - HOP_S)
                self._rot = ((a, b), rows[rows[:, 0] <= b + HOP_S])

    def _maybe_bias(self) -> None:
        """Every ``refit_every_s`` (GNSS or not): the still spells completed in the buffer since the last look
        (:func:`~navpdr.pdr.attitude.still_spells`) add their gyro bias (:func:`~navpdr.pdr.attitude.spell_biases`,
        against the calibrated field) to the length-weighted mean that the heading filter removes."""
        if math.isnan(self._next_bias):
            self._next_bias = self.t_s + self.cfg.refit_every_s
        if self.t_s < self._next_bias or self.cal.fit is None:
            return
        self._next_bias = self.t_s + self.cfg.refit_every_s
        rows = self._buf.rows(self._bias_upto)
        if rows.shape[0] < 2 * self.cfg.rate_hz or not np.isfinite(rows[:, 7:13]).all():
            return
        seen = np.ones(rows.shape[0], dtype=bool)  # a pause of the sensors, only bridged on the grid, is no still phone
        for a, b in self.sensor_gaps:
            seen &= (rows[:, 0] <= a) | (rows[:, 0] >= b)
        spells = [
            (i0, i1)
            for i0, i1 in still_spells(rows[:, 0], rows[:, 7:10], rows[:, 1:4], seen=seen)
            if i0 > 0 and rows[i1 - 1, 0] < rows[-1, 0] - 1.0
        ]  # fmt: skip  (whole spells only)
        if not spells:
            return
        est, n = spell_biases(rows[:, 0], rows[:, 7:10], rows[:, 1:4], self.cal.fit.apply(rows[:, 10:13]), spells)
        self._bias_sum = self._bias_sum + (n[:, None] * est).sum(axis=0)
        self._bias_n += float(n.sum())
        self._bias_upto = float(rows[spells[-1][1], 0])
        self.gyro_bias = np.round(self._bias_sum / self._bias_n, 6)

    def _take_fixes(self, g: Positions) -> None:
        assert g.acc_m is not None
        for t, la, lo, a in zip(g.t_s.tolist(), g.lat_deg.tolist(), g.lon_deg.tolist(), g.acc_m.tolist(), strict=True):
            good = not math.isfinite(a) or a <= self.cfg.gnss_good_acc_m
            if not good:
                continue
            if self.frozen:  # GNSS is back: learn again (a dropout of a few seconds must not end the learning)
                self.frozen = False
                self._next_fit = t + self.cfg.refit_every_s
            if self.frame is None:
                self.frame = _TangentFrame(la, lo)
                self.first_fix = (t, la, lo, a)
                decl_east, incl, field_ut, _ = wmm_field(la, lo, self.start_time)
                self._decl_east, self._field = float(decl_east), (float(field_ut), float(incl))
                self._next_fit = t + self.cfg.refit_every_s
            self._fix_t.append(t)
            self._fix_lat.append(la)
            self._fix_lon.append(lo)
            self._fix_acc.append(a if math.isfinite(a) else math.nan)
            self._pending_fix = self._undone(t, la, lo, a)

    def _undone(self, t: float, lat: float, lon: float, acc: float) -> tuple[float, float, float]:
        """The good fix (t_s, degrees, accuracy m) as given out with the steps: unfiltered by the receiver's
        smoothing when the latest refit judged it undone (:func:`navpdr.matching.receiver.unfilter_fix`, from the
        previous good fix when it is at most ``gnss_lost_s`` old), else as recorded."""
        from navpdr.matching.receiver import unfilter_fix  # the matcher's rule, shared with the offline undo

        assert self.frame is not None
        e, n = self.frame.to_enu(lat, lon)
        prev, self._prev_fix = self._prev_fix, (t, float(e), float(n))
        rec = self.cal.receiver
        if not (rec and rec["undone"]) or prev is None or not 0.0 < t - prev[0] <= self.cfg.gnss_lost_s:
            return lat, lon, acc
        ue, un = unfilter_fix((float(e), float(n)), t, prev, float(rec["smoothing_s"]))
        ulat, ulon = self.frame.to_latlon(ue, un)
        return float(ulat), float(ulon), acc

    def _grid(self, batch: Walk) -> list[StreamStep]:
        acc = batch.acc
        if not len(acc):  # a part with fixes only (a gap in the accelerometer stream): no grid sample to add
            return []
        ta, xa = acc.t_s, acc.xyz
        if self._last_acc is not None:
            ta = np.r_[self._last_acc[0], ta]
            xa = np.vstack([self._last_acc[1], xa])
        gyro_pauses = _pauses(self._last_gyro, batch.gyro)
        self.sensor_gaps = join_spans([*self.sensor_gaps, *_pauses(self._last_acc, acc), *gyro_pauses])
        self._last_acc = (float(ta[-1]), xa[-1].copy())
        if math.isnan(self._t0):
            self._t0 = float(ta[0])
        k_end = math.floor((ta[-1] - self._t0) / self._dt + 1e-9) + 1  # grid samples up to the last one
        n = k_end - self._k_next
        if n <= 0:
            return []
        tg = self._t0 + self._dt * np.arange(self._k_next, k_end)  # exact whatever the batching
        self._k_next = k_end
        a = np.stack([np.interp(tg, ta, xa[:, k]) for k in range(3)], axis=1)
        if self._zi_g is None:
            self._zi_g = np.stack([signal.sosfilt_zi(self._sos_g) * a[0, k] for k in range(3)], axis=-1)
            self._zi_b = signal.sosfilt_zi(self._sos_b) * 0.0
        g, self._zi_g = signal.sosfilt(self._sos_g, a, axis=0, zi=self._zi_g)
        up = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
        self._up = up[-1]
        closed = self.handling.feed(tg, a)
        mag = self._mag_at(batch, tg)
        b, self._zi_b = signal.sosfilt(self._sos_b, np.linalg.norm(a, axis=1), zi=self._zi_b)
        # running mean square (an exponential window) → threshold per sample
        msq, _ = signal.lfilter(
            [self._rms_alpha], [1.0, self._rms_alpha - 1.0], b * b, zi=[self._ms * (1 - self._rms_alpha)]
        )
        self._ms = float(msq[-1])
        thr = np.maximum(self.cfg.min_peak_ms2, self.cfg.rel_peak * np.sqrt(msq))
        gyro = self._gyro_at(batch, tg)
        self._buf.add(tg, a, up, gyro, mag)
        self._keep_rotation(closed)
        restart_s = self.posture.on_batch(self.handling.ended_span, self.cal.offset_deg) if self.frozen else None
        if mag is not None:
            m_cal = mag if self.cal.fit is None else self.cal.fit.apply(mag)
            az = azimuth_of_axis_deg(up, m_cal, self._fwd)
            self._mag_last = (mag[-1].copy(), up[-1].copy())
            psi = az
            if gyro is not None and self.cfg.gyro_time_constant_s > 0:
                rate = yaw_rate_rad_s(gyro - self.gyro_bias, up)
                assert self._last_gyro is not None
                paused = tg > self._last_gyro[0] + SENSOR_GAP_S  # the gyro pauses now
                for a0, b0 in gyro_pauses:  # or paused before this batch's samples
                    paused |= (tg > a0) & (tg < b0)
                rate[paused] = 0.0  # nothing was read: no rotation is integrated over a pause of the gyro
                psi = self._fuse(tg, az, rate, closed, restart_s, [b0 for _, b0 in gyro_pauses])
            self._collect(tg, mag, up)
            self._collect_check(tg, psi, az, m_cal, up)
            hs, hc = np.sin(np.radians(psi)), np.cos(np.radians(psi))
        else:
            hs, hc = np.zeros(n), np.zeros(n)
        self._bt, self._bv = np.r_[self._bt, tg], np.r_[self._bv, b]
        self._thr, self._hs, self._hc = np.r_[self._thr, thr], np.r_[self._hs, hs], np.r_[self._hc, hc]
        return self._peaks()

    def _fuse(self, tg: FloatArray, az: FloatArray, yaw_rate: FloatArray, closed: list[tuple[float, float, float]],
              restart_s: float | None = None, pause_ends_s: Sequence[float] = ()) -> FloatArray:  # fmt: skip
        """The fused device heading (degrees) at the grid samples ``tg``: fusion's filter fed causally,
        restarted at the first sample after each sustained handling span closed in this batch, at
        ``restart_s`` (seconds: a posture change, known then) and at the first sample from each of
        ``pause_ends_s`` (the end of a gyro pause: the walker may have turned over it), as ``fusion``."""
        if self._fuser is None:
            self._fuser = HeadingFuser(self.cfg.gyro_time_constant_s, self._dt, self.cfg.track_bias)
        restart = np.zeros(tg.size, dtype=bool)
        for a, b, _ in closed:
            if b - a >= SUSTAINED_HANDLING_S:
                restart[min(int(np.searchsorted(tg, self.handling.latest_s)), tg.size - 1)] = True
        if restart_s is not None:
            k = min(int(np.searchsorted(tg, restart_s - 1e-9)), tg.size - 1)
            restart[k] = True
            self._posture_restart_s = float(tg[k])
        for b in pause_ends_s:
            k = int(np.searchsorted(tg, b))
            if k < tg.size:
                restart[k] = True
        return self._fuser.feed(az, yaw_rate, restart)

    def _recalibrated(self, old: MagFit | None) -> None:
        """A new magnetometer calibration moves the azimuth, by an amount that depends on the heading: the filter
        restarts (a running mean of azimuth − gyro under the new calibration) instead of crawling there over τ."""
        if self._fuser is not None and (old is not self.cal.fit or self._fwd is not self._fwd_old):
            self._fuser.restart()

    def _gyro_at(self, batch: Walk, tg: FloatArray) -> FloatArray | None:
        out, self._last_gyro = _carried(self._last_gyro, batch.gyro, tg)
        return out

    def _mag_at(self, batch: Walk, tg: FloatArray) -> FloatArray | None:
        out, self._last_mag = _carried(self._last_mag, batch.mag, tg)
        return out

    def _peaks(self) -> list[StreamStep]:
        w, bt, bv = self._w, self._bt, self._bv
        out: list[StreamStep] = []
        if bt.size < 2 * w + 1:
            return out
        local_max = ndimage.maximum_filter1d(bv, size=2 * w + 1, mode="nearest")
        idx = np.arange(w, bt.size - w)
        cand = idx[(bt[idx] > self._scanned) & (bv[idx] >= local_max[idx]) & (bv[idx] > self._thr[idx])]
        for i in cand.tolist():
            t = float(bt[i])
            if t - self._last_peak < self.cfg.min_step_interval_s:
                continue
            self._last_peak = t
            decided = float(bt[i + w])
            if self.handling.handling_at(t, decided):  # waving or pocketing the phone is not walking
                self.dropped_handling += 1
                continue
            j = int(np.searchsorted(bt, self._last_step, side="right")) if math.isfinite(self._last_step) else 0
            j = max(j, i - int(2.0 * self.cfg.rate_hz))  # the step's heading: samples since the last step, ≤ 2 s
            if self._posture_restart_s <= t:  # and since a posture change restarted the filter
                j = max(j, int(np.searchsorted(bt, self._posture_restart_s)))
            s, c = float(self._hs[j : i + 1].sum()), float(self._hc[j : i + 1].sum())
            out.append(self._step(t, s, c, decided))
            self._last_step = t
        self._scanned = float(bt[bt.size - w - 1])
        keep = max(0, bt.size - int(2.5 * self.cfg.rate_hz))  # enough for the window and a step's heading
        self._bt, self._bv, self._thr = bt[keep:], bv[keep:], self._thr[keep:]
        self._hs, self._hc = self._hs[keep:], self._hc[keep:]
        return out

    def _step(self, t: float, s: float, c: float, decided: float) -> StreamStep:
        device = math.degrees(math.atan2(s, c)) if (s or c) else 0.0
        heading = self.posture.heading(t, decided, device + self._decl_east, self.cal.offset_deg)
        self._step_t.append(t)  # all of them: a GNSS gap's steps count in the path across it
        fitted = self.cfg.fit_step_length and math.isfinite(self.cal.step_length_m)
        length = self.cal.step_length_m if fitted else self.cfg.default_step_length_m
        fix, self._pending_fix = self._pending_fix, None
        self.steps_out += 1
        unseen = sum(b - a for a, b in self.sensor_gaps if self._step_prev_s < b <= t)
        self._step_prev_s = t
        return StreamStep(t, length, heading, decided, self.frozen, fix, float(unseen))

    # -------------------------------------------------------------------------------------- heading check
    def _collect_check(self, tg: FloatArray, psi: FloatArray, az: FloatArray, m: FloatArray, up: FloatArray) -> None:
        """Keep the heading check's 5 Hz material (grid-indexed, so independent of the batching)."""
        step = max(1, round(self.cfg.rate_hz / self.cfg.cal_rate_hz))
        k0 = self._k_next - tg.size
        sel = np.flatnonzero((np.arange(k0, self._k_next) % step) == 0)
        if sel.size == 0:
            return
        walking = np.asarray([t - self._last_step < 2.0 for t in tg[sel]], dtype=np.float64)
        self._chk.append(np.column_stack([tg[sel], psi[sel], az[sel], walking, m[sel], up[sel]]))
        if math.isnan(self._next_check):
            self._next_check = float(tg[0]) + self.cfg.refit_every_s

    def _maybe_check(self) -> None:
        """Every ``refit_every_s``: fusion's heading check on the last ``check_span_s``; when it fails on an
        undisturbed magnetometer (or persistently), the filter falls back on FALLBACK_TIME_CONSTANT_S."""
        fz = self._fuser
        if fz is None or not self._chk or self.t_s < self._next_check or self._field is None or self.cal.fit is None:
            return
        self._next_check = self.t_s + self.cfg.refit_every_s
        rows = np.vstack(self._chk)
        rows = rows[rows[:, 0] >= self.t_s - self.cfg.check_span_s]
        self._chk = [rows]
        t, walking = rows[:, 0], rows[:, 3] > 0.5
        if t.size < 3:
            return
        clean = magnetic_gate(t, rows[:, 4:7], rows[:, 7:10], *self._field).trusted
        chk = heading_check(t, rows[:, 1], rows[:, 2], walking, clean)
        disturbed = float(1.0 - clean[walking].mean()) if walking.any() else 1.0
        fell = (
            chk.failed and (disturbed <= float(DEFAULT_OPTIONS["fallback_max_disturbed"]) or chk.persistent)
            and fz.time_constant_s > FALLBACK_TIME_CONSTANT_S
        )  # fmt: skip
        if fell:
            fz.time_constant_s = FALLBACK_TIME_CONSTANT_S
        self.check = {**chk.to_json(), "disturbed_share": round(disturbed, 3), "time_constant_s": fz.time_constant_s}

    # -------------------------------------------------------------------------------------- calibration
    def _collect(self, tg: FloatArray, mag: FloatArray, up: FloatArray) -> None:
        """Keep the calibration material at ``cal_rate_hz``: raw mag and up."""
        if self.frozen:
            return
        for k in range(tg.size):
            if tg[k] >= self._cal_next:
                self._cal_t.append(float(tg[k]))
                self._cal_m.append(mag[k].copy())
                self._cal_up.append(up[k].copy())
                self._cal_next = float(tg[k]) + 1.0 / self.cfg.cal_rate_hz

    def _unseen(self) -> bool:
        """Whether a calibration change now would come after the GNSS: no good fix since the refit under way was
        started (or, without one, for ``gnss_lost_s``). A matcher downstream learns the PDR's heading bias and
        step scale against GNSS; a change it never sees against a fix stays in its answers (``settle_on_gnss``)."""
        if not self.cfg.settle_on_gnss or self.cal.fit is None:
            return False
        return self._fix_t[-1] <= self._job_start_s if self._job is not None else (
            self.t_s - self._fix_t[-1] >= self.cfg.gnss_lost_s)  # fmt: skip

    def _maybe_calibrate(self) -> None:
        if self._job is not None and self.t_s >= self._job_apply_s:
            cal, fwd = self._job.result()  # waits when the fit is not done yet
            if self._unseen():
                note = f"refit of {self._job_start_s:.0f} s not applied: no GNSS after it"
                self.cal.notes = [*self.cal.notes[-4:], note]
            else:
                old, self._fwd_old = self.cal.fit, self._fwd
                if cal.forward_learned and not self.cal.forward_learned:
                    norms = float(np.linalg.norm(self._fwd) * np.linalg.norm(fwd))
                    self.axis_turn_deg = math.degrees(math.acos(float(np.clip(np.dot(self._fwd, fwd) / norms, -1, 1))))
                self.cal, self._fwd = cal, fwd
                self._recalibrated(old)
                self.posture.reset()  # a calibration learned against GNSS supersedes the posture offsets
            self._job = None
        if self.frozen or self.frame is None:
            return
        lost = self.t_s - self._fix_t[-1] >= self.cfg.gnss_lost_s
        if self._job is not None:
            return
        if lost and self._unseen():
            self.frozen = True
            return
        if lost or self.t_s >= self._next_fit:
            self._trim()
            snap = _Snapshot(
                self.frame, self._field or (math.nan, math.nan), self._decl_east, self._fwd,
                Positions(np.array(self._fix_t), np.array(self._fix_lat), np.array(self._fix_lon),
                          np.array(self._fix_acc)),
                list(self._step_t), np.array(self._cal_t), np.array(self._cal_m).reshape(-1, 3),
                np.array(self._cal_up).reshape(-1, 3), self.cfg, self._rot, self._buf.rows(),
            )  # fmt: skip
            self._job = _POOL.submit(_fit, snap, self.cal)
            self._job_start_s = self.t_s
            self._job_apply_s = self.t_s + self.cfg.fit_delay_s
            self._next_fit = self.t_s + self.cfg.refit_every_s
            if self.cfg.fit_delay_s == 0.0:
                self._maybe_calibrate()
        if lost:
            self.frozen = True

    def to_json(self) -> dict[str, Any]:
        """The calibration state: ``frozen``, ``fits`` made, the magnetometer fit, walking offset, step length, the
        receiver's lag and smoothing (``gnss_delay``, as the batch PDR's collection table) and whether the fixes
        given out with the steps have it undone (``gnss_receiver``: ``delay_s``, ``smoothing_s``, ``undone``,
        ``reason`` when not); ``forward_axis_learned``: the phone's forward axis came from walking."""
        c = self.cal
        return {
            "frozen": self.frozen,
            "fits": c.fits,
            "magnetometer": None if c.fit is None else c.fit.kind,
            "walking_offset_deg": round(c.offset_deg, 2),
            "walking_offset_learned_deg": None if c.offset_learned_deg is None else round(c.offset_learned_deg, 2),
            "walking_offset_posture_deg": None if (po := self.posture.offset_deg) is None else round(po, 2),
            "rotation_s": None if c.rotation is None else [round(v, 2) for v in c.rotation],
            "forward_axis_learned": c.forward_learned,
            "gyro_bias_deg_s": [round(math.degrees(float(v)), 4) for v in self.gyro_bias],
            "step_length_m": None if not math.isfinite(c.step_length_m) else round(c.step_length_m, 3),
            "gnss_delay": None if c.gnss_delay is None else c.gnss_delay.to_json(),
            "gnss_receiver": c.receiver or {"undone": False, "reason": "no refit with steps and fixes yet"},
            "steps": self.steps_out,
            "dropped_handling": self.dropped_handling,
            "heading_check": self.check,
            "posture_offsets": [p.to_json() for p in self.posture.records],
            "sensor_gaps_s": [[round(a, 2), round(b, 2)] for a, b in self.sensor_gaps],
            "notes": list(c.notes),
        }


@dataclass(frozen=True)
class _Snapshot:
    """What a refit sees: copies of the calibration material at the moment it was started."""

    frame: LocalFrame
    field: tuple[float, float]  # WMM intensity µT, inclination degrees
    decl_east: float
    fwd: FloatArray
    fixes: Positions
    step_t: list[float]
    t: FloatArray
    mag: FloatArray
    up: FloatArray
    cfg: StreamPdrConfig
    rotation: tuple[tuple[float, float], FloatArray] | None  # a span fit for a magnetometer calibration, its rows
    rows: FloatArray  # the 50 Hz buffer: t, acc, up, gyro, mag (see _Buffer)


#: Refits run here, beside the feeding (two at a time for all the PDRs of a process).
_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="navpdr-stream-fit")


def _pauses(last: tuple[float, FloatArray] | None, stream: Stream | None) -> list[tuple[float, float]]:
    """The pauses over :data:`~navpdr.walk.SENSOR_GAP_S` (last sample before, first after, seconds) from the
    ``last`` sample of the batches before through the samples of ``stream`` in this batch."""
    if stream is None or not len(stream):
        return []
    t = stream.t_s if last is None else np.r_[last[0], stream.t_s]
    i = np.flatnonzero(np.diff(t) > SENSOR_GAP_S)
    return [(float(t[k]), float(t[k + 1])) for k in i]


def _carried(
    last: tuple[float, FloatArray] | None, stream: Stream | None, tg: FloatArray
) -> tuple[FloatArray | None, tuple[float, FloatArray] | None]:
    """(n, 3) samples of ``stream`` (device axes) interpolated at the grid times ``tg`` (seconds), continuing from
    ``last`` (time, sample) of the batches before, and the new last sample; None until a first sample came."""
    if last is None and stream is not None and len(stream):
        last = (float(stream.t_s[0]), stream.xyz[0].copy())
    if last is None:
        return None, None
    tm, xm = np.r_[last[0]], last[1][None, :]
    if stream is not None and len(stream):
        tm, xm = np.r_[tm, stream.t_s], np.vstack([xm, stream.xyz])
        last = (float(tm[-1]), xm[-1].copy())
    return np.stack([np.interp(tg, tm, xm[:, k]) for k in range(3)], axis=1), last


def _gnss_lag(fixes: Positions, frame: LocalFrame, steps: FloatArray) -> GnssDelay:
    """The receiver's lag and smoothing behind the steps (:func:`~navpdr.pdr.step_models.gnss_delay_s`) over
    the window from the first step to the last fix."""
    return gnss_delay_s(steps, fixes, (float(steps[0]), float(fixes.t_s[-1])), frame)


#: A low-pass judged undone live is used only when the refit before found one within this share of its τ (or
#: 2 s): a single refit's τ on ordinary fixes can be the slow GNSS error's wander (docs/server.md, i21p).
CONFIRM_TAU_SHARE = 0.25


def _confirmed(receiver: dict[str, Any], before: GnssDelay | None) -> dict[str, Any]:
    """``receiver`` (:func:`~navpdr.matching.receiver.judge_receiver`'s note) if it is not undone or the previous
    refit's model ``before`` had a low-pass of about the same τ (:data:`CONFIRM_TAU_SHARE`, ≥ 2 s), else not
    undone with the reason."""
    if not receiver.get("undone"):
        return receiver
    tau = float(receiver["smoothing_s"])
    prior = before.smoothing_s if before is not None else 0.0
    if prior > 0 and abs(tau - prior) <= max(2.0, CONFIRM_TAU_SHARE * tau):
        return receiver
    return receiver | {"undone": False, "reason": f"a low-pass of {tau:g} s not yet confirmed by the refit before "
                                                 f"({prior:g} s)"}  # fmt: skip


def _step_length(fixes: Positions, frame: LocalFrame, steps: FloatArray, lag: GnssDelay) -> float:
    """One step length (metres, rounded to 1 mm) as fusion fits the matcher's ``constant`` model: GNSS with the
    receiver's ``lag`` (:func:`_gnss_lag`) undone, fitted on 10-s segments from the first step to the last fix
    (:func:`~navpdr.pdr.step_models.fit_step_length`) and refused outside
    :data:`~navpdr.pdr.fusion.PLAUSIBLE_STEP_M`; :class:`CalibrationError` when not determined."""
    window = (float(steps[0]), float(fixes.t_s[-1]))
    gnss = lag.undo(fixes, frame)
    window = (window[0], min(window[1], float(gnss.t_s[-1])))
    iv = np.diff(steps, prepend=steps[0] - float(np.median(np.diff(steps))))
    z = np.zeros(steps.size)
    slm = fit_step_length(StepFeatures(steps, iv, 1.0 / np.maximum(iv, 1e-3), z, z), gnss, window, frame,
                          ("constant",))  # fmt: skip
    length = float(slm.params[0])
    lo, hi = PLAUSIBLE_STEP_M
    if not lo <= length <= hi:
        raise CalibrationError(f"the fitted step, {length:.2f} m, is not a walking step ({lo:g}-{hi:g} m)")
    return round(length, 3)


def _fit(snap: _Snapshot, prev: _Calibration) -> tuple[_Calibration, FloatArray]:
    """A new calibration (magnetometer, still-spell gyro bias, walking offset, step length) and forward axis from
    ``snap``, chained as ``fusion`` chains them; what cannot be fitted keeps its value in ``prev``."""
    cal = _Calibration(prev.fit, prev.offset_deg, prev.step_length_m, prev.fits + 1, list(prev.notes), prev.rotation,
                       prev.offset_learned_deg, prev.gnss_delay, prev.receiver, prev.forward_learned)  # fmt: skip
    fwd = snap.fwd
    fixes, frame = snap.fixes, snap.frame
    t0, t1 = float(fixes.t_s[0]), float(fixes.t_s[-1])
    steps = np.asarray([t for t in snap.step_t if t0 <= t <= t1])
    if len(fixes) >= 2 and steps.size >= 10:
        from navpdr.matching.receiver import judge_receiver  # the offline matcher's rule

        cal.gnss_delay = lag = _gnss_lag(fixes, frame, steps)
        if snap.cfg.undo_receiver:
            cal.receiver = _confirmed(judge_receiver(lag.to_json(), fixes, frame)[1], prev.gnss_delay)
        else:
            cal.receiver = {"delay_s": lag.delay_s, "smoothing_s": lag.smoothing_s, "undone": False,
                            "reason": "undo_receiver is off"}  # fmt: skip
        try:
            cal.step_length_m = _step_length(fixes, frame, steps, lag)
        except CalibrationError as exc:
            cal.notes.append(f"step length not determined: {exc}")
    if snap.t.size < 20:
        return cal, fwd
    t, m, up = snap.t, snap.mag, snap.up
    # walking starts at the first step after the rotation (the figure-eight): as fusion's calibration window, the
    # standing before it (GNSS wandering about a still walker) is not course evidence
    after = snap.rotation[0][1] if snap.rotation is not None else -math.inf
    first = next((x for x in snap.step_t if x >= after), math.inf)
    walking = t >= first
    cal.forward_learned = int(walking.sum()) >= MIN_WALKING_UP
    fwd = forward_axis(up[walking] if cal.forward_learned else up)
    _fit_magnetometer(snap, cal, fwd)
    if cal.fit is not None:
        # rounded (0.01 µT, 1e-4 of soft iron, below, 0.01° and 1 mm): the fits' linear algebra and least
        # squares, run in a thread beside other work, differ from run to run by up to ~1e-6, and a replay of the
        # same samples (a restarted server) must give the same steps
        cal.fit = replace(cal.fit, offset_ut=np.round(cal.fit.offset_ut, 2), soft_iron=np.round(cal.fit.soft_iron, 4))
    rows = snap.rows
    axis: WalkingAxis | None = None
    if len(fixes) >= 3:
        mc = m if cal.fit is None else cal.fit.apply(m)
        # the recalibrated magnetic azimuth (fusion learns it on its fused heading; the stream's, filtered under
        # the calibrations so far, spreads 4x wider against the GNSS course: 19 against 4.5° on a walk looked at)
        device = (azimuth_of_axis_deg(up, mc, fwd) + snap.decl_east) % 360.0
        # on fusion's 0.5-s course grid (COURSE_SAMPLE_S): its evidence rules count samples at that spacing
        k = np.flatnonzero(walking)
        k = k[decimate_index(t[k], 1.0 / COURSE_SAMPLE_S)]
        try:
            learned = learn_heading_offset(t[k], device[k], fixes, frame)
        except CalibrationError as exc:
            cal.notes.append(f"walking offset refused: {exc}")
            cal.offset_deg, cal.offset_learned_deg = 0.0, None
        else:
            span = rows[rows[:, 0] >= max(t0, float(t[walking][0]) if walking.any() else t0)]
            try:
                axis = walking_axis(span[:, 1:4], span[:, 4:7], fwd, snap.cfg.rate_hz)
            except CalibrationError:
                axis = None
            note = judge_offset(learned, cal.rotation is not None, axis)
            if note:
                cal.notes.append(note)
            cal.offset_learned_deg = round(float(learned.offset_deg), 2)
            cal.offset_deg = cal.offset_learned_deg if learned.applied else 0.0
    del cal.notes[:-5]
    return cal, fwd


def _rotation_fit(rows: FloatArray, field_ut: float, incl_deg: float) -> MagFit:
    """The magnetometer fit of a closed rotation span's 50 Hz ``rows`` (time, acc, ..., mag µT in 10:13), with
    gravity from the zero-phase low-pass over them, as fusion's fit on a window (the causal low-pass lags a
    waved phone by tens of degrees); :class:`CalibrationError` when not determined."""
    k = np.isfinite(rows[:, 10])
    if k.sum() < 20:
        raise CalibrationError("too few magnetometer samples in it")
    tk = rows[k, 0]
    up = gravity_up(Stream(tk, rows[k, 1:4], "acc"), tk)
    return fit_magnetometer(tk, rows[k, 10:13], up, field_ut, incl_deg, source="stream PDR, rotation")


def _batch_rotation(rows: FloatArray) -> tuple[float, float] | None:
    """The rotation the batch rule (:func:`~navpdr.pdr.activity.detect_activity`, zero-phase) finds in a closed
    span's ``rows``, when it is a shorter part of them (s), by at least one hop (:data:`HOP_S`, the rule's
    resolution): the causal rule joins a phone taken out of a pocket and the figure-eight waved right after
    into one span, whose fit the handling can refuse, and it closes a span later than the waving stopped, so
    the span's fit takes in the first second of walking, which can refuse it too; else None."""
    t = rows[:, 0]
    rot = detect_activity(Stream(t, rows[:, 1:4], "acc")).rotation_s
    if rot is None or rot[1] - rot[0] > (t[-1] - t[0]) - HOP_S:
        return None
    return rot


def _fit_magnetometer(snap: _Snapshot, cal: _Calibration, fwd: FloatArray) -> None:
    """The magnetometer fit, fusion's chain on the material so far: a rotation (kept once fitted), else the
    hard iron referenced to the GNSS course, else the WMM/ellipsoid fit; refusals go to ``cal.notes``."""
    field_ut, incl = snap.field
    rows = snap.rows
    if snap.rotation is not None and snap.rotation[0] != cal.rotation:
        (a, b), rows = snap.rotation
        try:
            cal.fit = _rotation_fit(rows, field_ut, incl)
            cal.rotation = snap.rotation[0]
            return
        except CalibrationError as exc:
            note = f"rotation {a:.0f}-{b:.0f} s refused: {exc}"
        sub = _batch_rotation(rows)
        if sub is not None:
            try:
                part = rows[(rows[:, 0] >= sub[0]) & (rows[:, 0] <= sub[1])]
                cal.fit = _rotation_fit(part, field_ut, incl)
                cal.rotation = snap.rotation[0]
                cal.notes.append(f"{note}; its part {sub[0]:.1f}-{sub[1]:.1f} s (the batch rule's rotation) used")
                return
            except CalibrationError as exc:
                note += f"; its part {sub[0]:.1f}-{sub[1]:.1f} s too: {exc}"
        cal.notes.append(note)
    if cal.rotation is not None:
        return
    t, m, up, fixes, frame = snap.t, snap.mag, snap.up, snap.fixes, snap.frame
    t0, t1 = float(fixes.t_s[0]), float(fixes.t_s[-1])
    if len(fixes) >= 5:
        course, disp = gnss_course_deg(fixes, t, frame)
        ca, _ = gnss_course_deg(fixes, t - 1.5, frame)
        cb, _ = gnss_course_deg(fixes, t + 1.5, frame)
        inside = (t > t0 + 2.0) & (t < t1 - 2.0)
        steady = inside & (disp >= 3.0) & (np.abs((cb - ca + 180.0) % 360.0 - 180.0) < 15.0)
        if steady.sum() >= 20:
            idx = np.flatnonzero(steady)
            idx = idx[np.linspace(0, idx.size - 1, min(idx.size, MAX_FIT_SAMPLES)).round().astype(int)]
            try:
                cal.fit, _ = fit_hard_iron_heading(
                    m[idx], up[idx], fwd, course[idx], field_ut, incl, snap.decl_east,
                    source="stream PDR, GNSS heading",
                )  # fmt: skip
                return
            except CalibrationError as exc:
                cal.notes.append(f"GNSS-heading fit refused: {exc}")
    try:
        rate = min(snap.cfg.cal_rate_hz, 2 * MAX_FIT_SAMPLES / max(float(t[-1] - t[0]), 1.0))
        cal.fit = fit_magnetometer(t, m, up, field_ut, incl, source="stream PDR", fit_rate_hz=rate)
    except CalibrationError as exc:
        cal.notes.append(f"magnetometer fit refused: {exc}")


def stream_walk(walk: Walk, batch_s: float = 1.0, config: StreamPdrConfig | None = None) -> list[StreamStep]:
    """Feed ``walk`` to a :class:`StreamPdr` in batches of ``batch_s`` seconds; every step, in order."""
    pdr = StreamPdr(config, walk.start_time)
    t = walk.t_start_s
    out: list[StreamStep] = []
    while t <= walk.t_end_s:
        part = walk.window(t, t + batch_s)
        t += batch_s
        if len(part.acc) or (part.gnss is not None and len(part.gnss)):  # a gap in the accelerometer: its fixes
            out.extend(pdr.feed(part))
    return out
