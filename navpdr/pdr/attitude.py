"""Phone attitude for any holding posture: gravity, tilt-compensated azimuth, and gyro + magnetometer fusion.

Conventions (Android device axes: x to the right of the screen, y to its top, z out of the screen):

* the accelerometer at rest reads +g **upward** (flat, screen up: (0, 0, +9.81) m/s²), so the low-passed
  accelerometer direction is the world "up" vector ``up`` expressed in device axes;
* east = m × up and north = up × east (as Android's ``SensorManager.getRotationMatrix``), m the calibrated
  field in device axes (µT); the azimuth of a device axis v is atan2(east·v, north·v), degrees clockwise from
  magnetic north in [0, 360). For a flat phone and v = y this is the study's atan2(−Mx, My);
* the gyroscope is right-handed, counter-clockwise positive (rad/s); the heading of a device axis changes at
  dψ/dt = −(ω · up) (a counter-clockwise turn seen from above lowers the compass heading).

The fused heading integrates the gyro's yaw rate through turns and pulls it towards the tilt-compensated
magnetic azimuth with time constant ``time_constant_s``, only where the magnetometer is trusted (see
:mod:`navpdr.pdr.gating`), so a heading is never taken from the magnetometer mid-turn or in a disturbance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

from navpdr.errors import CalibrationError, ConfigError
from navpdr.walk import SENSOR_GAP_S, Stream

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Low-pass cut-off that separates gravity from walking accelerations, Hz.
GRAVITY_CUTOFF_HZ = 0.3
#: Time constant with which the fused heading follows the magnetometer, seconds.
FUSION_TIME_CONSTANT_S = 60.0
#: Smallest gyro yaw bias the magnetometer slope fit removes, deg/s (calibrated phone gyros are below it).
MIN_YAW_BIAS_DEG_S = 0.05
#: Shortest span of reference headings a yaw bias is estimated from, seconds (5° of error / 100 s = 0.05 deg/s).
MIN_BIAS_SPAN_S = 100.0
#: A yaw-bias slope is kept only if each part of the reference gives the same slope within this fraction of it.
BIAS_PART_TOLERANCE = 0.5
#: Parts a whole walk's magnetometer reference is cut into for that check.
BIAS_PARTS = 3
#: Shortest still spell (after trimming) whose gyro rate is used for the bias, seconds.
MIN_STILL_SPELL_S = 2.0
#: Trimmed off both ends of a still spell, seconds.
STILL_TRIM_S = 0.5


def uniform_grid(t0_s: float, t1_s: float, rate_hz: float) -> FloatArray:
    """Times t0, t0 + 1/rate, … up to t1 (seconds)."""
    if not (rate_hz > 0 and t1_s > t0_s):
        raise ConfigError("a uniform grid needs rate_hz > 0 and t1_s > t0_s")
    n = math.floor((t1_s - t0_s) * rate_hz) + 1
    return np.asarray(t0_s + np.arange(n) / rate_hz, dtype=np.float64)


def lowpass(x: FloatArray, rate_hz: float, cutoff_hz: float) -> FloatArray:
    """Zero-phase 2nd-order Butterworth low-pass of uniformly sampled rows of ``x`` (any unit)."""
    sos = signal.butter(2, cutoff_hz / (rate_hz / 2), output="sos")
    if x.shape[0] <= 15:
        return np.asarray(np.repeat(x.mean(axis=0, keepdims=True), x.shape[0], axis=0), dtype=np.float64)
    return np.asarray(signal.sosfiltfilt(sos, x, axis=0), dtype=np.float64)


def gravity_up(acc: Stream, t_s: FloatArray, cutoff_hz: float = GRAVITY_CUTOFF_HZ) -> FloatArray:
    """Unit "up" vector in device axes at uniformly spaced times ``t_s`` (n, 3), from the low-passed accelerometer."""
    rate = (t_s.size - 1) / (t_s[-1] - t_s[0]) if t_s.size > 1 else 1.0
    g = lowpass(acc.interp(t_s), rate, min(cutoff_hz, 0.45 * rate))
    norm = np.linalg.norm(g, axis=1, keepdims=True)
    if np.any(norm < 1e-6):
        raise CalibrationError("the accelerometer reads no gravity; cannot tell which way is up")
    return np.asarray(g / norm, dtype=np.float64)


def east_north(up: FloatArray, mag_ut: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit east and north vectors in device axes (n, 3 each) from ``up`` and the calibrated field (µT)."""
    east = np.cross(mag_ut, up)
    ne = np.linalg.norm(east, axis=1, keepdims=True)
    east = east / np.where(ne > 1e-9, ne, 1.0)
    north = np.cross(up, east)
    return np.asarray(east, dtype=np.float64), np.asarray(north, dtype=np.float64)


def azimuth_of_axis_deg(up: FloatArray, mag_ut: FloatArray, axis: npt.ArrayLike = (0.0, 1.0, 0.0)) -> FloatArray:
    """Tilt-compensated magnetic azimuth (degrees, [0, 360), clockwise from magnetic north) of a device axis.

    ``up`` (n, 3) unit up in device axes, ``mag_ut`` (n, 3) calibrated field, ``axis`` a device vector (default y,
    the top of the phone). The axis is projected on the horizontal plane; for a flat phone and axis y this is
    atan2(−Mx, My).
    """
    v = np.asarray(axis, dtype=np.float64).reshape(-1, 3)
    east, north = east_north(up, mag_ut)
    az = np.degrees(np.arctan2((east * v).sum(axis=1), (north * v).sum(axis=1)))
    return np.asarray(az % 360.0, dtype=np.float64)


def forward_axis(up: FloatArray) -> FloatArray:
    """The device axis used as "forward" for a walk: y (top of the phone) unless y is near vertical on average
    (phone upright: in a pocket, or held to read vertically), then −z (out of the back). Unit (3,)."""
    mean_up = up.mean(axis=0)
    if abs(mean_up[1]) < 0.8:
        return np.array([0.0, 1.0, 0.0])
    return np.array([0.0, 0.0, -1.0])


def yaw_rate_rad_s(gyro_rad_s: FloatArray, up: FloatArray) -> FloatArray:
    """Rate of change of compass heading (rad/s, clockwise positive) from body rates and up (both device axes)."""
    return np.asarray(-(gyro_rad_s * up).sum(axis=1), dtype=np.float64)


def _skew(v: FloatArray) -> FloatArray:
    """(3, 3) matrix S with S @ w = v × w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def still_spells(
    t_s: FloatArray,
    gyro_rad_s: FloatArray,
    acc_ms2: FloatArray,
    still_std_ms2: float = 0.15,
    seen: BoolArray | None = None,
) -> list[tuple[int, int]]:
    """Index ranges [i0, i1) of still spells on a uniform grid: 1-s σ of |a| below ``still_std_ms2`` (m/s²) and
    |ω| < 0.1 rad/s, each at least :data:`MIN_STILL_SPELL_S` long after trimming ``STILL_TRIM_S`` at both ends
    (the 1-s window smears the walking into a spell's edges); only where ``seen`` (default everywhere): a
    pause of the sensors, which the grid only bridges by interpolation, is no still phone."""
    rate = (t_s.size - 1) / (t_s[-1] - t_s[0]) if t_s.size > 1 else 1.0
    w = max(1, round(rate))
    a = np.linalg.norm(acc_ms2, axis=1)
    kern = np.ones(w) / w
    mean = np.convolve(a, kern, mode="same")
    var = np.convolve(a**2, kern, mode="same") - mean**2
    still = (np.sqrt(np.clip(var, 0, None)) < still_std_ms2) & (np.linalg.norm(gyro_rad_s, axis=1) < 0.1)
    if seen is not None:
        still &= np.asarray(seen, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    trim = round(STILL_TRIM_S * rate)
    spans = [(int(i0) + trim, int(i1) - trim) for i0, i1 in zip(edges[::2], edges[1::2], strict=True)]
    return [(i0, i1) for i0, i1 in spans if (i1 - i0) >= MIN_STILL_SPELL_S * rate]


def reference_rate_rad_s(t_s: FloatArray, up: FloatArray, mag_ut: FloatArray) -> FloatArray:
    """Device rotation rate (3,) rad/s over a short span from two world-fixed directions seen in device axes:
    gravity ``up`` (unit) and the field ``mag_ut`` (calibrated, µT). A fixed world vector v read in device axes
    changes as dv/dt = v × ω; the least-squares linear trend of each unit vector over the span gives dv/dt, and
    the stacked equations [up]× ω = d(up)/dt, [m̂]× ω = d(m̂)/dt give ω (the field resolves the yaw that gravity
    cannot)."""
    m_hat = mag_ut / np.maximum(np.linalg.norm(mag_ut, axis=1, keepdims=True), 1e-9)
    tc = t_s - t_s.mean()
    den = float(np.sum(tc * tc))
    rows, rhs = [], []
    for v in (up, m_hat):
        slope = (tc @ (v - v.mean(axis=0))) / den if den > 0 else np.zeros(3)
        rows.append(_skew(v.mean(axis=0)))
        rhs.append(slope)
    omega = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    return np.asarray(omega, dtype=np.float64)


def gyro_bias_rad_s(
    t_s: FloatArray,
    gyro_rad_s: FloatArray,
    acc_ms2: FloatArray,
    still_std_ms2: float = 0.15,
    mag_ut: FloatArray | None = None,
    seen: BoolArray | None = None,
) -> FloatArray:
    """Gyro bias (3,) rad/s from still spells (:func:`still_spells`, uniform grid ``t_s``, ``acc_ms2`` the raw
    accelerometer on it); zeros when the phone is never still (most phones deliver a calibrated gyro anyway).

    A "still" phone in a standing walker's hand still turns slowly (a hand drifting by a few degrees over a pause
    reads like a bias of 0.5°/s, which a 60-s fusion turns into a 30° heading error), so with the calibrated
    field ``mag_ut`` on the same grid each spell's true rotation (:func:`reference_rate_rad_s`) is subtracted
    from its mean gyro rate; the spells are combined weighted by their length. Gravity for that rotation is the
    accelerometer's own direction: a still phone reads gravity alone, while a low-passed gravity still lags a
    phone that has just been put down or waved (read as a rotation of 1-2°/s on the spell after a
    figure-eight). Without ``mag_ut``: the median rate over the spells (the phone assumed not to turn).
    ``seen``: where the sensors were read (see :func:`still_spells`)."""
    spells = still_spells(t_s, gyro_rad_s, acc_ms2, still_std_ms2, seen)
    if not spells:
        return np.zeros(3)
    if mag_ut is None:
        idx = np.concatenate([np.arange(i0, i1) for i0, i1 in spells])
        return np.asarray(np.median(gyro_rad_s[idx], axis=0), dtype=np.float64)
    est, n = spell_biases(t_s, gyro_rad_s, acc_ms2, mag_ut, spells)
    return np.asarray((n[:, None] * est).sum(axis=0) / n.sum(), dtype=np.float64)


def spell_biases(
    t_s: FloatArray, gyro_rad_s: FloatArray, acc_ms2: FloatArray, mag_ut: FloatArray, spells: list[tuple[int, int]]
) -> tuple[FloatArray, FloatArray]:
    """Per still spell (index ranges of :func:`still_spells`) the gyro bias (k, 3) rad/s — its mean rate less the
    rotation gravity and the calibrated field show (:func:`reference_rate_rad_s`) — and its length in samples
    (k,): :func:`gyro_bias_rad_s` weights them by length; the stream PDR sums them as spells come."""
    up = acc_ms2 / np.maximum(np.linalg.norm(acc_ms2, axis=1, keepdims=True), 1e-9)
    est = np.array(
        [
            gyro_rad_s[i0:i1].mean(axis=0) - reference_rate_rad_s(t_s[i0:i1], up[i0:i1], mag_ut[i0:i1])
            for i0, i1 in spells
        ]
    )
    n = np.array([i1 - i0 for i0, i1 in spells], dtype=np.float64)
    return est, n


def fuse_heading_deg(
    t_s: FloatArray,
    mag_azimuth_deg: FloatArray,
    yaw_rate: FloatArray,
    trusted: BoolArray | None = None,
    time_constant_s: float = FUSION_TIME_CONSTANT_S,
    initial_deg: float | None = None,
    track_bias: bool = True,
    bias_time_constant_s: float | None = None,
    restart: BoolArray | None = None,
) -> FloatArray:
    """Complementary filter on a uniform grid: gyro-integrated heading corrected towards the magnetic azimuth.

    The filter runs on the offset o between the fused heading and the integrated gyro G (ψ = G + o), driven by
    the error e = unwrap(z − G) − o where ``trusted``: o += s·Δt + K1·e, s += K2·e, with ω = 1/τ and critical
    damping K1 = 2ωΔt, K2 = ω²Δt. The drift rate s (deg/s) is the gyro's yaw bias, learned while the
    magnetometer is trusted and still removed where it is not; ``track_bias=False`` gives the plain first-order
    filter (K1 = Δt/τ, s = 0). With ``bias_time_constant_s`` τb the filter is overdamped with poles 1/τ and
    1/τb instead (K1 = (1/τ + 1/τb)Δt, K2 = Δt/(τ·τb)): the heading still follows the magnetometer with τ
    while the drift rate is learned over the slower τb. Without ``initial_deg``, K1 is never below
    Δt/(trusted time so far), so the filter starts as a running mean of the offset and forgets a bad start
    quickly. Degrees in, degrees out ([0, 360)); ``yaw_rate`` rad/s clockwise positive. ``initial_deg`` starts
    the filter (default: the mean azimuth of the first two trusted seconds). ``restart`` (bool per sample) marks
    where the filter forgets the integrated gyro as at a start without ``initial_deg`` (the gain starts again
    as a running mean of the offset, the drift rate at 0): after phone handling, whose tilting makes the
    integrated yaw meaningless.
    """
    n = t_s.size
    if not (mag_azimuth_deg.shape == yaw_rate.shape == (n,)):
        raise ConfigError("fusion inputs must all have one value per time")
    if time_constant_s <= 0:
        raise ConfigError(f"fusion time constant must be positive, got {time_constant_s}")
    ok = np.ones(n, dtype=bool) if trusted is None else np.asarray(trusted, dtype=bool)
    dt = np.diff(t_s, prepend=t_s[0])
    gyro_deg = np.cumsum(np.degrees(yaw_rate) * dt)  # integrated gyro heading, degrees (unwrapped)
    # offset between magnetometer and integrated gyro: slowly varying, so safe to unwrap on its own
    d = np.degrees(np.unwrap(np.radians(mag_azimuth_deg - gyro_deg)))
    if initial_deg is not None:
        o = float(initial_deg) - gyro_deg[0]
        o += 360.0 * round((d[0] - o) / 360.0)
    elif ok.any():
        # seed on the mean offset over the first two trusted seconds rather than on one noisy sample
        rate = (n - 1) / (t_s[-1] - t_s[0]) if n > 1 and t_s[-1] > t_s[0] else 1.0
        o = float(np.mean(d[np.flatnonzero(ok)[: max(1, round(2.0 * rate))]]))
    else:
        o = 0.0
    out = np.empty(n)
    if bias_time_constant_s is not None and not bias_time_constant_s > 0:
        raise ConfigError(f"fusion bias time constant must be positive, got {bias_time_constant_s}")
    w = 1.0 / time_constant_s
    if not track_bias:
        k1, k2 = (dt / time_constant_s).tolist(), np.zeros(n).tolist()
    elif bias_time_constant_s is None:  # critical damping at ω = 1/τ
        k1, k2 = (2.0 * w * dt).tolist(), (w * w * dt).tolist()
    else:  # overdamped: poles 1/τ (heading) and 1/τb (drift rate)
        wb = 1.0 / bias_time_constant_s
        k1, k2 = ((w + wb) * dt).tolist(), (w * wb * dt).tolist()
    rl = np.zeros(n, dtype=bool).tolist() if restart is None else np.asarray(restart, dtype=bool).tolist()
    # trusted time so far: without a given start the gain begins as a running mean and settles at Δt/τ
    rec = _OffsetRecursion(o, math.inf if initial_deg is not None else 0.0)
    out[:] = rec.run(d.tolist(), ok.tolist(), dt.tolist(), rl, k1, k2)
    return np.asarray((gyro_deg + out) % 360.0, dtype=np.float64)


@dataclass
class _OffsetRecursion:
    """The state of :func:`fuse_heading_deg`'s recursion: offset ``o`` (degrees) of the fused heading from the
    integrated gyro, drift rate ``slope`` (°/s) and trusted time ``seen_s`` since the (re)start (seconds)."""

    o: float
    seen_s: float
    slope: float = 0.0

    def run(self, dl: list[float], okl: list[bool], dtl: list[float], rl: list[bool], k1: list[float],
            k2: list[float]) -> list[float]:  # fmt: skip
        """Advance over samples (unwrapped azimuth − gyro ``dl``, trusted, Δt s, restart, gains); the offsets."""
        o, slope, seen_s = self.o, self.slope, self.seen_s
        out = [0.0] * len(dl)
        for k in range(len(dl)):  # scalar recursion: offset and drift-rate state carry
            if rl[k]:
                seen_s, slope = 0.0, 0.0
            o += slope * dtl[k]
            if okl[k]:
                seen_s += dtl[k]
                e = dl[k] - o
                # min(max(k1, Δt / max(seen, 1e-9)), 1) written out: the builtins' semantics (the first
                # argument unless the second is strictly greater / smaller), without three calls a sample
                g = dtl[k] / (1e-9 if 1e-9 > seen_s else seen_s)
                g = g if g > k1[k] else k1[k]
                o += (1.0 if 1.0 < g else g) * e
                slope += k2[k] * e
            out[k] = o
        self.o, self.slope, self.seen_s = o, slope, seen_s
        return out


class HeadingFuser:
    """:func:`fuse_heading_deg` fed causally on a uniform grid of step ``dt_s`` seconds, in batches of any size:
    the same recursion, its state carried; first order as the fusion PDR runs it by default, or with
    ``track_bias`` its drift rate tracked, critically damped at τ (fusion's ``gyro_bias="track"``). It starts as
    at a start without ``initial_deg`` (a running mean of azimuth − gyro). ``time_constant_s`` may be changed
    between batches (the heading check's fallback); :meth:`restart` restarts it (a recalibration)."""

    def __init__(self, time_constant_s: float, dt_s: float, track_bias: bool = False) -> None:
        if not (time_constant_s > 0 and dt_s > 0):
            raise ConfigError("heading fuser: time constant and grid step must be positive")
        self.time_constant_s, self.dt_s, self.track_bias = time_constant_s, dt_s, track_bias
        self._gyro_deg = 0.0  # integrated gyro heading so far (unwrapped), degrees
        self._d_last = math.nan  # the latest unwrapped azimuth − gyro, degrees
        self._rec: _OffsetRecursion | None = None

    def feed(self, mag_azimuth_deg: FloatArray, yaw_rate: FloatArray, restart: BoolArray | None = None) -> FloatArray:
        """Fused heading (degrees [0, 360)) at the next grid samples from the magnetic azimuth (degrees) and the
        yaw rate (rad/s clockwise) there; ``restart`` marks where the integrated gyro is forgotten."""
        n = mag_azimuth_deg.size
        if n == 0:
            return np.zeros(0)
        gyro = np.cumsum(np.r_[self._gyro_deg, np.degrees(yaw_rate) * self.dt_s])[1:]
        self._gyro_deg = float(gyro[-1])
        raw = mag_azimuth_deg - gyro
        if math.isnan(self._d_last):
            self._d_last = float(raw[0])
        d = np.unwrap(np.r_[self._d_last, raw], period=360.0)[1:]
        self._d_last = float(d[-1])
        if self._rec is None:
            self._rec = _OffsetRecursion(float(d[0]), 0.0)
        dtl = [self.dt_s] * n
        w = 1.0 / self.time_constant_s
        if self.track_bias:  # critically damped at ω = 1/τ, as fuse_heading_deg
            k1, k2 = [2.0 * w * self.dt_s] * n, [w * w * self.dt_s] * n
        else:
            k1, k2 = [w * self.dt_s] * n, [0.0] * n
        rl = [False] * n if restart is None else np.asarray(restart, dtype=bool).tolist()
        out = np.asarray(self._rec.run(d.tolist(), [True] * n, dtl, rl, k1, k2))
        return np.asarray((gyro + out) % 360.0, dtype=np.float64)

    def restart(self) -> None:
        """Forget the integrated gyro from the next sample on, as ``restart`` does (a new calibration)."""
        if self._rec is not None:
            self._rec.seen_s, self._rec.slope = 0.0, 0.0


@dataclass
class AttitudeTrack:
    """Device heading on a uniform grid: ``t_s`` seconds, ``heading_deg`` clockwise from magnetic north of the
    device ``axis`` (fused or magnetic only), ``mag_azimuth_deg`` the tilt-compensated magnetometer azimuth,
    ``up`` (n, 3) device up vectors, ``trusted`` where the magnetometer was used, ``fused`` whether a gyro was;
    ``yaw_bias`` the yaw-rate bias fitted against reference headings and ``still_bias_rad_s`` (3,) the gyro bias
    measured on still spells (device axes; zeros when the phone was never still), both removed from the gyro."""

    t_s: FloatArray
    heading_deg: FloatArray
    mag_azimuth_deg: FloatArray
    up: FloatArray
    trusted: BoolArray
    axis: FloatArray
    fused: bool
    yaw_bias: YawBias | None = None
    still_bias_rad_s: FloatArray | None = None

    @property
    def yaw_bias_rad_s(self) -> float:
        """The yaw-rate bias removed from the gyro (rad/s; 0 when none was fitted or it was not used)."""
        return 0.0 if self.yaw_bias is None else self.yaw_bias.bias_rad_s

    def at(self, t_s: npt.ArrayLike) -> FloatArray:
        """Heading (degrees [0, 360)) interpolated on the circle at times ``t_s``."""
        u = np.unwrap(np.radians(self.heading_deg))
        return np.asarray(np.degrees(np.interp(np.asarray(t_s, dtype=float), self.t_s, u)) % 360.0)

    def to_json(self) -> dict[str, Any]:
        """Summary numbers."""
        return {
            "samples": int(self.t_s.size),
            "axis": [float(v) for v in self.axis],
            "fused_gyro": self.fused,
            "yaw_bias_deg_s": round(math.degrees(self.yaw_bias_rad_s), 4),
            "yaw_bias_fit": None if self.yaw_bias is None else self.yaw_bias.to_json(),
            "still_bias_deg_s": None
            if self.still_bias_rad_s is None
            else [round(math.degrees(float(v)), 4) for v in self.still_bias_rad_s],
            "mag_trusted_share": float(self.trusted.mean()) if self.trusted.size else math.nan,
        }


@dataclass(frozen=True)
class YawBias:
    """A yaw-rate bias fitted against reference headings: ``slope_deg_s`` the fitted drift of reference − gyro
    heading (°/s; the bias is its negative), ``part_slopes_deg_s`` the same per consecutive part, ``span_s`` the
    references' time span, ``samples``; ``used`` whether it is removed from the gyro, and ``reason`` why not."""

    slope_deg_s: float
    part_slopes_deg_s: tuple[float, ...]
    span_s: float
    samples: int
    used: bool
    reason: str

    @property
    def bias_rad_s(self) -> float:
        """The yaw-rate bias removed (rad/s, clockwise positive): 0 when not used."""
        return -math.radians(self.slope_deg_s) if self.used else 0.0

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary: the evidence and the decision."""
        return {
            "slope_deg_s": round(self.slope_deg_s, 4) if math.isfinite(self.slope_deg_s) else None,
            "part_slopes_deg_s": [round(v, 4) for v in self.part_slopes_deg_s],
            "span_s": round(self.span_s, 1),
            "samples": self.samples,
            "used": self.used,
            "reason": self.reason,
        }


def yaw_bias_from_reference(
    t_s: FloatArray,
    yaw_rate: FloatArray,
    t_ref_s: FloatArray,
    ref_heading_deg: FloatArray,
    min_bias_deg_s: float = MIN_YAW_BIAS_DEG_S,
    min_span_s: float = MIN_BIAS_SPAN_S,
    parts: int = 1,
) -> YawBias:
    """Yaw-rate bias of the gyro against reference headings (degrees) at ``t_ref_s``: the least-squares slope of
    unwrap(reference − integrated gyro heading). Any constant offset of the reference (declination, phone
    mounting) drops out. Used only when larger than ``min_bias_deg_s`` (smaller slopes are indistinguishable
    from reference errors) and when the references span at least ``min_span_s`` (a few degrees of reference
    error over a short span would look like a bias); otherwise reported with the reason and not used.

    With ``parts`` > 1 the references are also cut into that many consecutive equal shares and the slope is
    used only if every share's own slope is within :data:`BIAS_PART_TOLERANCE` × |slope| of it: a constant
    gyro bias drifts alike all walk long, while a slope made by a heading-dependent calibration error or by
    disturbances along the way (a half-circle walk, a few disturbed stretches) differs from part to part."""
    n = int(t_ref_s.size)
    span = float(np.ptp(t_ref_s)) if n else 0.0
    if n < 10 * parts or span < min_span_s:
        return YawBias(math.nan, (), span, n, False, f"references span {span:.0f} s (< {min_span_s:g} s) or too few")
    dt = np.diff(t_s, prepend=t_s[0])
    gyro_deg = np.interp(t_ref_s, t_s, np.cumsum(np.degrees(yaw_rate) * dt))
    d = np.degrees(np.unwrap(np.radians(ref_heading_deg - gyro_deg)))
    slope = float(np.polyfit(t_ref_s, d, 1)[0])  # deg/s; d drifts at −bias
    part_slopes: tuple[float, ...] = ()
    if parts > 1:
        shares = np.array_split(np.arange(n), parts)
        part_slopes = tuple(float(np.polyfit(t_ref_s[i], d[i], 1)[0]) for i in shares)
    if abs(slope) <= min_bias_deg_s:
        return YawBias(slope, part_slopes, span, n, False, f"|slope| ≤ {min_bias_deg_s:g} °/s")
    if part_slopes and max(abs(p - slope) for p in part_slopes) > BIAS_PART_TOLERANCE * abs(slope):
        why = f"the {parts} parts disagree beyond ±{BIAS_PART_TOLERANCE:.0%}"
        return YawBias(slope, part_slopes, span, n, False, why)
    return YawBias(slope, part_slopes, span, n, True, "")


def attitude_track(
    acc: Stream,
    mag_cal_ut: Stream | None,
    gyro: Stream | None,
    trusted_fn: Any = None,
    rate_hz: float = 50.0,
    time_constant_s: float = FUSION_TIME_CONSTANT_S,
    axis: npt.ArrayLike | None = None,
    track_bias: bool = False,
    bias_window_s: tuple[float, float] | None = None,
    bias_reference: tuple[FloatArray, FloatArray] | None = None,
    start_s: float | None = None,
    bias_time_constant_s: float | None = None,
    bias_trusted_fn: Any = None,
    bias_parts: int = 1,
    restart_s: tuple[float, ...] = (),
) -> AttitudeTrack:
    """Heading of a device axis over the walk from accelerometer (m/s²), calibrated magnetometer (µT) and gyro.

    ``trusted_fn(t_s, up, mag_ut) -> bool array`` marks where the magnetometer may correct the heading (default:
    everywhere). Without a gyro the heading is the tilt-compensated magnetic azimuth alone; without a magnetometer
    (``mag_cal_ut`` None) it is the integrated gyro, 0° at the start: a relative heading. The gyro's bias is
    removed from still spells (:func:`gyro_bias_rad_s`), then its remaining yaw bias against reference headings
    (:func:`yaw_bias_from_reference`): ``bias_reference`` = (times s, headings deg), e.g. the GNSS course, or with
    ``bias_window_s`` the trusted magnetic azimuth over that window (``bias_trusted_fn``, same signature as
    ``trusted_fn``, marks the samples trusted for that instead, e.g. the disturbance gate even where the fusion
    itself does not gate; ``bias_parts`` > 1 demands the same slope in that many parts of the window, see
    :func:`yaw_bias_from_reference`); ``track_bias`` also tracks it
    inside the filter (see :func:`fuse_heading_deg`; ``bias_time_constant_s`` its drift-rate time constant).
    With ``start_s`` (e.g. the start of walking) the filter starts there — before it the heading is the
    magnetic azimuth — so phone waving before a walk (a figure-eight) cannot seed it; at each of ``restart_s``
    (e.g. the end of a phone handling) it forgets the integrated gyro and starts again (see
    :func:`fuse_heading_deg`).
    """
    t = uniform_grid(*_heading_span(acc, mag_cal_ut, gyro), rate_hz)
    up = gravity_up(acc, t)
    ax = forward_axis(up) if axis is None else np.asarray(axis, dtype=np.float64)
    if mag_cal_ut is None:
        m, z, trusted = None, np.zeros(t.size), np.zeros(t.size, dtype=bool)
        bias_window_s = None
    else:
        m = mag_cal_ut.interp(t)
        z = azimuth_of_axis_deg(up, m, ax)
        trusted = np.ones(t.size, dtype=bool) if trusted_fn is None else np.asarray(trusted_fn(t, up, m), dtype=bool)
        trusted &= ~mag_cal_ut.inside_gaps(t, SENSOR_GAP_S)  # an interpolated field is no reading
    if gyro is None or len(gyro) < 2:
        return AttitudeTrack(t, z, z, up, trusted, ax, False)
    w = gyro.interp(t)
    gyro_pause = gyro.inside_gaps(t, SENSOR_GAP_S)
    seen = ~(gyro_pause | acc.inside_gaps(t, SENSOR_GAP_S))
    still_bias = gyro_bias_rad_s(t, w, acc.interp(t), mag_ut=m, seen=seen)
    w = w - still_bias
    rate = yaw_rate_rad_s(w, up)
    rate[gyro_pause] = 0.0  # nothing was read: no rotation is integrated over a pause of the gyro...
    yaw_bias = _yaw_bias(t, rate, z, (up, m, trusted), bias_reference, bias_window_s, bias_trusted_fn, bias_parts)
    rate = rate - (0.0 if yaw_bias is None else yaw_bias.bias_rad_s)
    psi = z.copy()
    i0 = 0 if start_s is None else int(np.searchsorted(t, start_s))
    if i0 < t.size:
        psi[i0:] = fuse_heading_deg(
            t[i0:],
            z[i0:],
            rate[i0:],
            trusted[i0:],
            time_constant_s,
            track_bias=track_bias,
            bias_time_constant_s=bias_time_constant_s,
            # ...and the walker may have turned over it: the filter starts again from the field after it
            restart=_marks(t[i0:], (*restart_s, *(b for _, b in gyro.gaps(SENSOR_GAP_S)))),
        )
    return AttitudeTrack(t, psi, z, up, trusted, ax, True, yaw_bias, still_bias)


def _heading_span(acc: Stream, mag_cal_ut: Stream | None, gyro: Stream | None) -> tuple[float, float]:
    """The span (seconds) where the accelerometer and the heading sensors overlap: the magnetometer, or without
    one the gyro (a relative heading); :class:`CalibrationError` when there is none."""
    if mag_cal_ut is None:  # gyro only: a relative heading, 0 at the start (the caller fixes its offset)
        if gyro is None or len(gyro) < 2:
            raise CalibrationError("no magnetometer and no gyroscope: nothing gives a heading")
        t0, t1 = max(acc.t_s[0], gyro.t_s[0]), min(acc.t_s[-1], gyro.t_s[-1])
    else:
        t0, t1 = max(acc.t_s[0], mag_cal_ut.t_s[0]), min(acc.t_s[-1], mag_cal_ut.t_s[-1])
    if t1 <= t0:
        raise CalibrationError(
            "the accelerometer and the heading sensors do not overlap in time; cannot compute a heading"
        )
    return t0, t1


def _yaw_bias(
    t: FloatArray,
    rate: FloatArray,
    z: FloatArray,
    grid: tuple[FloatArray, FloatArray | None, BoolArray],
    bias_reference: tuple[FloatArray, FloatArray] | None,
    bias_window_s: tuple[float, float] | None,
    bias_trusted_fn: Any,
    bias_parts: int,
) -> YawBias | None:
    """The gyro's remaining yaw bias (see :func:`attitude_track`): against ``bias_reference`` (times s, headings
    deg), else against the trusted magnetic azimuth ``z`` (deg) over ``bias_window_s``; ``grid`` = (up, calibrated
    mag µT or None, trusted) at the grid times ``t``; ``rate`` the yaw rate (rad/s). None when neither is given."""
    up, m, trusted = grid
    if bias_reference is not None:
        return yaw_bias_from_reference(t, rate, bias_reference[0], bias_reference[1])
    if bias_window_s is None:
        return None
    ok = trusted if bias_trusted_fn is None else np.asarray(bias_trusted_fn(t, up, m), dtype=bool)
    k = (t >= bias_window_s[0]) & (t < bias_window_s[1]) & ok
    return yaw_bias_from_reference(t, rate, t[k], z[k], parts=bias_parts)


def _marks(t_s: FloatArray, at_s: tuple[float, ...]) -> BoolArray:
    """True at the first grid sample at or after each time of ``at_s`` inside the grid ``t_s`` (seconds)."""
    out = np.zeros(t_s.size, dtype=bool)
    idx = np.searchsorted(t_s, np.asarray(at_s, dtype=np.float64))
    out[idx[(idx > 0) & (idx < t_s.size)]] = True
    return out
