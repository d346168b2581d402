"""A causal (streaming) PDR: raw sensor rows in, in time order and in batches of any size; steps out.

This is the simpler causal PDR of the navigation backend, not a streaming form of the batch ``fusion``
method (which looks at the whole walk: zero-phase filters, a gyro-fused heading, a yaw-bias slope over the
walk, a cross-validated step-length model). Every stage here uses only the samples received so far:

1. the accelerometer is linearly interpolated onto a ``rate_hz`` (50 Hz) grid as samples arrive;
2. gravity: a causal 2nd-order Butterworth low-pass (``gravity_cutoff_hz``) of the three axes → unit "up";
3. steps: |a| through a causal band-pass (``band_hz``); a step is a sample that is the largest within
   ``peak_window_s`` on both sides, above max(``min_peak_ms2``, ``rel_peak`` × the running RMS of the band
   signal over ``rms_window_s``), at least ``min_step_interval_s`` after the previous step. It is decided
   ``peak_window_s`` (0.2 s) after the peak, so every step is out within 0.5 s of its footfall;
4. heading: the tilt-compensated magnetic azimuth of the device's forward axis
   (:func:`navpdr.pdr.attitude.azimuth_of_axis_deg`, :func:`~navpdr.pdr.attitude.forward_axis`) with the
   hard iron removed, averaged over the step (circular mean), plus the WMM declination (east positive) and
   the walking offset (phone direction vs walking direction);
5. calibration while GNSS is good (fixes with accuracy ≤ ``gnss_good_acc_m``): every ``refit_every_s`` the
   hard iron is refitted on the magnetometer received since the start of walking —
   :func:`navpdr.pdr.magcal.fit_hard_iron_heading` with the GNSS course as the heading reference (as
   ``fusion``), else the WMM-constrained :func:`navpdr.pdr.magcal.fit_magnetometer` — the walking offset is
   learned against the GNSS course (:func:`navpdr.pdr.walking_direction.learn_heading_offset`, unless the
   heading fit gave it) and the step length is the GNSS path length over the steps counted meanwhile.
   When no good fix has come for ``gnss_lost_s`` the calibration is refitted a last time and **frozen**.
   A refit runs in a background thread on a copy of the material and is used from ``fit_delay_s`` (2 s) of
   samples later on (waiting for it if need be), so its cost stays off the feeding and the result does not
   depend on timing: the same samples give the same steps, whatever the batching or the machine's load.
   Before the first fit the magnetometer is used as recorded and the step length is ``default_step_length_m``.

Steps already given out are never revised. Units: seconds (the walk's time base), metres, µT, degrees
clockwise from true north.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage, signal

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.attitude import azimuth_of_axis_deg, forward_axis, yaw_rate_rad_s
from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field
from navpdr.pdr.magcal import MagFit, fit_hard_iron_heading, fit_magnetometer
from navpdr.pdr.walking_direction import gnss_course_deg, learn_heading_offset
from navpdr.walk import Positions, Stream, Walk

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
    gyro_time_constant_s: float = 20.0

    def __post_init__(self) -> None:
        lo, hi = self.band_hz
        if not (self.rate_hz > 0 and 0 < lo < hi < self.rate_hz / 2 and 0 < self.gravity_cutoff_hz < lo):
            raise ConfigError("stream PDR: need 0 < gravity_cutoff_hz < band_hz[0] < band_hz[1] < rate_hz / 2")
        if not (0 < self.peak_window_s <= 0.3 and 0 < self.min_step_interval_s):
            raise ConfigError(
                "stream PDR: need 0 < peak_window_s <= 0.3 s (steps out within 0.5 s) and an interval > 0"
            )
        for name in ("min_peak_ms2", "rel_peak", "rms_window_s", "gnss_good_acc_m", "gnss_lost_s", "refit_every_s",
                     "default_step_length_m", "cal_rate_hz"):  # fmt: skip
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"stream PDR: {name} must be a positive number, got {getattr(self, name)!r}")
        if not (math.isfinite(self.gyro_time_constant_s) and self.gyro_time_constant_s >= 0):
            raise ConfigError(
                f"stream PDR: gyro_time_constant_s must be >= 0 (0: no gyro), got {self.gyro_time_constant_s!r}"
            )
        if not (math.isfinite(self.fit_delay_s) and 0 <= self.fit_delay_s <= 10):
            raise ConfigError(f"stream PDR: fit_delay_s must be within 0..10 s, got {self.fit_delay_s!r}")


@dataclass(frozen=True)
class StreamStep:
    """One step: ``t_s`` (the peak, seconds), ``length_m``, ``heading_deg`` (walking direction, true north),
    ``decided_s`` the sample time at which it was decided, ``frozen`` whether the calibration was frozen, and
    ``fix`` the latest good GNSS fix (lat, lon, acc_m) received since the previous step, if any."""

    t_s: float
    length_m: float
    heading_deg: float
    decided_s: float
    frozen: bool
    fix: tuple[float, float, float] | None = None


@dataclass
class _Calibration:
    fit: MagFit | None = None
    offset_deg: float = 0.0
    step_length_m: float = math.nan
    fits: int = 0
    notes: list[str] = field(default_factory=list)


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
        self._psi = math.nan  # fused device heading, radians (magnetic, the hard iron removed)
        self._gyro_bias = 0.0  # rad/s
        self._fwd_old = np.array([0.0, 1.0, 0.0])
        self._up = np.array([0.0, 0.0, 1.0])
        self._fwd = np.array([0.0, 1.0, 0.0])
        # the tail of the band signal kept for the peak test: grid times, values, thresholds, heading sin/cos
        self._bt = np.zeros(0)
        self._bv = np.zeros(0)
        self._thr = np.zeros(0)
        self._hs = np.zeros(0)
        self._hc = np.zeros(0)
        self._scanned = -math.inf  # grid times up to here were tested for peaks
        self._last_step = -math.inf
        self._acc_s, self._acc_c = 0.0, 0.0  # heading sin/cos sums since the last step
        # calibration material while not frozen: 5 Hz (t, raw mag, up), good fixes, step times
        self._cal_t: list[float] = []
        self._cal_m: list[FloatArray] = []
        self._cal_up: list[FloatArray] = []
        self._cal_next = -math.inf
        self._fix_t: list[float] = []
        self._fix_lat: list[float] = []
        self._fix_lon: list[float] = []
        self._fix_acc: list[float] = []
        self._pending_fix: tuple[float, float, float] | None = None
        self._step_t: list[float] = []
        self.cal = _Calibration()
        self.frozen = False
        self._next_fit = math.nan
        self._job: Future[tuple[_Calibration, FloatArray]] | None = None  # a refit under way
        self._job_apply_s = math.inf  # the sample time from which its result is used
        #: the local frame at the first good fix, and that fix (t_s, lat, lon, acc_m); None before it
        self.frame: LocalFrame | None = None
        self.first_fix: tuple[float, float, float, float] | None = None
        self._decl_east = 0.0
        self._field: tuple[float, float] | None = None  # WMM intensity µT, inclination deg
        self.steps_out = 0
        self.t_s = -math.inf  # the latest sample time fed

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
        self._maybe_calibrate()
        return out

    def _take_fixes(self, g: Positions) -> None:
        assert g.acc_m is not None
        for t, la, lo, a in zip(g.t_s.tolist(), g.lat_deg.tolist(), g.lon_deg.tolist(), g.acc_m.tolist(), strict=True):
            good = not math.isfinite(a) or a <= self.cfg.gnss_good_acc_m
            if not good or self.frozen:
                continue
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
            self._pending_fix = (la, lo, a)

    def _grid(self, batch: Walk) -> list[StreamStep]:
        acc = batch.acc
        ta, xa = acc.t_s, acc.xyz
        if self._last_acc is not None:
            ta = np.r_[self._last_acc[0], ta]
            xa = np.vstack([self._last_acc[1], xa])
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
        mag = self._mag_at(batch, tg)
        b, self._zi_b = signal.sosfilt(self._sos_b, np.linalg.norm(a, axis=1), zi=self._zi_b)
        # running mean square (an exponential window) → threshold per sample
        ms = signal.lfilter(
            [self._rms_alpha], [1.0, self._rms_alpha - 1.0], b * b, zi=[self._ms * (1 - self._rms_alpha)]
        )
        msq, zf = ms
        self._ms = float(msq[-1])
        del zf
        thr = np.maximum(self.cfg.min_peak_ms2, self.cfg.rel_peak * np.sqrt(msq))
        gyro = self._gyro_at(batch, tg)
        if mag is not None:
            self._collect(tg, mag, up)
            m_cal = mag if self.cal.fit is None else self.cal.fit.apply(mag)
            az = np.radians(azimuth_of_axis_deg(up, m_cal, self._fwd))
            self._mag_last = (mag[-1].copy(), up[-1].copy())
            if gyro is not None and self.cfg.gyro_time_constant_s > 0:
                az = self._fuse(az, yaw_rate_rad_s(gyro, up))
            hs, hc = np.sin(az), np.cos(az)
        else:
            hs, hc = np.zeros(n), np.zeros(n)
        self._bt, self._bv = np.r_[self._bt, tg], np.r_[self._bv, b]
        self._thr, self._hs, self._hc = np.r_[self._thr, thr], np.r_[self._hs, hs], np.r_[self._hc, hc]
        return self._peaks()

    def _fuse(self, az: FloatArray, yaw_rate: FloatArray) -> FloatArray:
        """Heading (radians, per grid sample) of a critically damped complementary filter: the gyro's yaw
        rate less its estimated bias, pulled towards the magnetometer azimuth ``az`` with time constant τ."""
        tau = self.cfg.gyro_time_constant_s
        kp, ki, dt = 2.0 / tau, 1.0 / (tau * tau), self._dt
        psi, bias = self._psi, self._gyro_bias
        out = np.empty_like(az)
        for k, (m, w) in enumerate(zip(az.tolist(), yaw_rate.tolist(), strict=True)):
            if math.isnan(psi):
                psi = m
            e = (m - psi + math.pi) % (2.0 * math.pi) - math.pi
            bias -= ki * e * dt
            psi += (w - bias + kp * e) * dt
            out[k] = psi
        self._psi, self._gyro_bias = psi, bias
        return out

    def _recalibrated(self, old: MagFit | None) -> None:
        """A new magnetometer calibration moves the azimuth: move the fused heading by as much (the change at
        the latest sample) instead of letting the filter crawl there over τ."""
        if self._mag_last is None or math.isnan(self._psi):
            return
        m, up = self._mag_last[0][None, :], self._mag_last[1][None, :]
        a_old = azimuth_of_axis_deg(up, m if old is None else old.apply(m), self._fwd_old)[0]
        a_new = azimuth_of_axis_deg(up, m if self.cal.fit is None else self.cal.fit.apply(m), self._fwd)[0]
        self._psi += math.radians((a_new - a_old + 180.0) % 360.0 - 180.0)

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
        start = 0
        for i in cand.tolist():
            t = float(bt[i])
            if t - self._last_step < self.cfg.min_step_interval_s:
                continue
            j = int(np.searchsorted(bt, self._last_step, side="right")) if math.isfinite(self._last_step) else start
            j = max(j, i - int(2.0 * self.cfg.rate_hz))  # the step's heading: samples since the last step, ≤ 2 s
            s, c = float(self._hs[j : i + 1].sum()), float(self._hc[j : i + 1].sum())
            out.append(self._step(t, s, c, float(bt[i + w])))
            self._last_step = t
        self._scanned = float(bt[bt.size - w - 1])
        keep = max(0, bt.size - int(2.5 * self.cfg.rate_hz))  # enough for the window and a step's heading
        self._bt, self._bv, self._thr = bt[keep:], bv[keep:], self._thr[keep:]
        self._hs, self._hc = self._hs[keep:], self._hc[keep:]
        return out

    def _step(self, t: float, s: float, c: float, decided: float) -> StreamStep:
        device = math.degrees(math.atan2(s, c)) if (s or c) else 0.0
        heading = (device + self._decl_east + self.cal.offset_deg) % 360.0
        if not self.frozen:
            self._step_t.append(t)
        length = self.cal.step_length_m if math.isfinite(self.cal.step_length_m) else self.cfg.default_step_length_m
        fix, self._pending_fix = self._pending_fix, None
        self.steps_out += 1
        return StreamStep(t, length, heading, decided, self.frozen, fix)

    # -------------------------------------------------------------------------------------- calibration
    def _collect(self, tg: FloatArray, mag: FloatArray, up: FloatArray) -> None:
        if self.frozen:
            return
        for k in range(tg.size):
            if tg[k] >= self._cal_next:
                self._cal_t.append(float(tg[k]))
                self._cal_m.append(mag[k].copy())
                self._cal_up.append(up[k].copy())
                self._cal_next = float(tg[k]) + 1.0 / self.cfg.cal_rate_hz

    def _maybe_calibrate(self) -> None:
        if self._job is not None and self.t_s >= self._job_apply_s:
            old, self._fwd_old = self.cal.fit, self._fwd
            self.cal, self._fwd = self._job.result()  # waits when the fit is not done yet
            self._job = None
            self._recalibrated(old)
        if self.frozen or self.frame is None:
            return
        lost = self.t_s - self._fix_t[-1] >= self.cfg.gnss_lost_s
        if (lost or self.t_s >= self._next_fit) and self._job is None:
            snap = _Snapshot(
                self.frame, self._field or (math.nan, math.nan), self._decl_east, self._fwd,
                Positions(np.array(self._fix_t), np.array(self._fix_lat), np.array(self._fix_lon),
                          np.array(self._fix_acc)),
                list(self._step_t), np.array(self._cal_t), np.array(self._cal_m).reshape(-1, 3),
                np.array(self._cal_up).reshape(-1, 3), self.cfg,
            )  # fmt: skip
            self._job = _POOL.submit(_fit, snap, self.cal)
            self._job_apply_s = self.t_s + self.cfg.fit_delay_s
            self._next_fit = self.t_s + self.cfg.refit_every_s
            if self.cfg.fit_delay_s == 0.0:
                self._maybe_calibrate()
        if lost:
            self.frozen = True
            self._cal_t, self._cal_m, self._cal_up = [], [], []

    def to_json(self) -> dict[str, Any]:
        """The calibration state: ``frozen``, ``fits`` made, the magnetometer fit, walking offset and step length."""
        c = self.cal
        return {
            "frozen": self.frozen,
            "fits": c.fits,
            "magnetometer": None if c.fit is None else c.fit.kind,
            "walking_offset_deg": round(c.offset_deg, 2),
            "step_length_m": None if not math.isfinite(c.step_length_m) else round(c.step_length_m, 3),
            "steps": self.steps_out,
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


#: Refits run here, beside the feeding (two at a time for all the PDRs of a process).
_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="navpdr-stream-fit")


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


def _gnss_step_length(fixes: Positions, frame: LocalFrame, steps: FloatArray, prev_m: float) -> float:
    """One step length (metres, rounded to 1 mm): the GNSS path from the first to the last step (positions
    interpolated at those times, the fixes between them in order) over the step intervals in between. Only the
    walking span counts: the standing before the first step (a figure-eight) and after the last step is left
    out, so it does not dilute the speed. ``prev_m`` when the path is under 5 m."""
    e, n = frame.to_enu(fixes.lat_deg, fixes.lon_deg)
    t = np.asarray(fixes.t_s, dtype=np.float64)
    a, b = float(steps[0]), float(steps[-1])
    inner = (t > a) & (t < b)
    te = np.r_[a, t[inner], b]
    path_e, path_n = np.interp(te, t, e), np.interp(te, t, n)
    path = float(np.hypot(np.diff(path_e), np.diff(path_n)).sum())
    if path <= 5.0 or b <= a:
        return prev_m
    return round(path / (steps.size - 1), 3)


def _fit(snap: _Snapshot, prev: _Calibration) -> tuple[_Calibration, FloatArray]:
    """A new calibration (hard iron, walking offset, step length) and forward axis from ``snap``; what cannot
    be fitted keeps its value in ``prev``."""
    cal = _Calibration(prev.fit, prev.offset_deg, prev.step_length_m, prev.fits + 1, list(prev.notes))
    fwd = snap.fwd
    fixes, frame = snap.fixes, snap.frame
    t0, t1 = float(fixes.t_s[0]), float(fixes.t_s[-1])
    steps = [t for t in snap.step_t if t0 <= t <= t1]
    if len(fixes) >= 2 and len(steps) >= 10:
        cal.step_length_m = _gnss_step_length(fixes, frame, np.asarray(steps), prev.step_length_m)
    if snap.t.size < 20:
        return cal, fwd
    t, m, up = snap.t, snap.mag, snap.up
    fwd = forward_axis(up)
    field_ut, incl = snap.field
    fit: MagFit | None = None
    offset: float | None = None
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
                fit, offset = fit_hard_iron_heading(
                    m[idx], up[idx], fwd, course[idx], field_ut, incl, snap.decl_east,
                    source="stream PDR, GNSS heading",
                )  # fmt: skip
            except CalibrationError as exc:
                cal.notes.append(f"GNSS-heading fit refused: {exc}")
    if fit is None:
        try:
            rate = min(snap.cfg.cal_rate_hz, 2 * MAX_FIT_SAMPLES / max(float(t[-1] - t[0]), 1.0))
            fit = fit_magnetometer(t, m, up, field_ut, incl, source="stream PDR", fit_rate_hz=rate)
        except CalibrationError as exc:
            cal.notes.append(f"magnetometer fit refused: {exc}")
    if fit is not None:
        # rounded (0.01 µT, 1e-4 of soft iron, below, 0.01° and 1 mm): the fits' linear algebra and least
        # squares, run in a thread beside other work, differ from run to run by up to ~1e-6, and a replay of the
        # same samples (a restarted server) must give the same steps
        cal.fit = replace(fit, offset_ut=np.round(fit.offset_ut, 2), soft_iron=np.round(fit.soft_iron, 4))
    if offset is None and len(fixes) >= 3:
        mc = m if cal.fit is None else cal.fit.apply(m)
        device = (azimuth_of_axis_deg(up, mc, fwd) + snap.decl_east) % 360.0
        try:
            offset = learn_heading_offset(t, device, fixes, frame).offset_deg
        except CalibrationError as exc:
            cal.notes.append(f"walking offset refused: {exc}")
    if offset is not None:
        cal.offset_deg = round(float(offset), 2)
    del cal.notes[:-5]
    return cal, fwd


def stream_walk(walk: Walk, batch_s: float = 1.0, config: StreamPdrConfig | None = None) -> list[StreamStep]:
    """Feed ``walk`` to a :class:`StreamPdr` in batches of ``batch_s`` seconds; every step, in order."""
    pdr = StreamPdr(config, walk.start_time)
    t = walk.t_start_s
    out: list[StreamStep] = []
    while t <= walk.t_end_s:
        part = walk.window(t, t + batch_s)
        t += batch_s
        if part.acc is not None and len(part.acc):
            out.extend(pdr.feed(part))
    return out
