"""Sensor synthesis: body acceleration of walking, and the accelerometer, gyroscope and magnetometer readings
of a phone with a given attitude, including their errors.

Frames: world = local ENU (east, north, up); device = Android axes (see :mod:`navpdr.sim.attitude`).
Units: m/s² (accelerometer, including gravity), rad/s (gyroscope), µT (magnetometer), seconds.

Walking acceleration (world frame, without gravity), all scaled by the walking envelope (0 standing):

* vertical: ``A_k · w(G)`` with G the gait phase (1 per step) and
  ``w = cos 2π(G-φ) + h2 cos(4π(G-φ) + p2) + h3 cos(6π(G-φ) + p3)``: the fundamental at the step
  frequency with a second and third harmonic, peaking just after each heel strike. The amplitude
  ``A_k = A0 (f_k / 1.8 Hz)^1.5 (1 ± a) (1 + 0.18 ε_k)`` grows with cadence, differs between left and right
  steps (a = 0–12 % in hand, 30–50 % in a pocket) and varies per step;
* heel strike: a zero-mean Ricker wavelet (width ~25 ms) per step, vertical and (negative) forward, with
  the same left/right difference; in a pocket also a zero-mean bump (60 ms, with a 180 ms compensating
  dip) mid-way through every other step, when the phone's thigh ends its swing;
* forward: ``F cos 2π(G - 0.25)`` (braking at heel strike, push-off); lateral: ``L sin(π G)`` at the stride
  frequency (the body sways over the supporting foot);
* gait irregularity: low-passed (≈5 Hz) random acceleration, 0.45 m/s² per axis.

Sensor errors (every one scaled by ``noise_scale``): accelerometer bias N(0, 0.08) m/s² and scale
N(1, 0.005) per axis, white noise 0.04 m/s²; gyroscope bias N(0, 0.004) rad/s per axis, white noise
0.003 rad/s; magnetometer hard-iron offset of 5–30 µT in a random device direction, soft-iron matrix
I + sym(N(0, 0.015)), white noise 0.35 µT. Readings are quantised like a phone's (1 mm/s², 0.1 mrad/s,
0.01 µT).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.signal import butter, sosfiltfilt

from navpdr.sim.gait import Gait
from navpdr.walk import STANDARD_GRAVITY

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Waveform:
    """Per-walk constants of the walking acceleration (m/s², radians, seconds)."""

    a_vert: float
    phi: float
    h2: float
    p2: float
    h3: float
    p3: float
    a_fwd: float
    a_lat: float
    spike: float
    spike_sigma_s: float
    irregular: float
    asym: float
    gain: float
    swing_bump: float = 0.0  # pocket: the phone's thigh braking at the end of its swing, m/s²


def draw_waveform(
    rng: np.random.Generator,
    gain: float = 1.0,
    spike_gain: float = 1.0,
    asym: tuple[float, float] = (0.0, 0.12),
    swing_bump: tuple[float, float] = (0.0, 0.0),
) -> Waveform:
    """Random per-walk waveform constants; ``gain`` scales the whole body acceleration, ``spike_gain`` the
    heel strikes and ``asym`` is the range of the left/right difference (pocket: the phone's own leg
    dominates, so all three are larger)."""
    return Waveform(
        a_vert=rng.uniform(1.9, 3.2), phi=rng.uniform(0.04, 0.12),
        h2=rng.uniform(0.2, 0.45), p2=rng.uniform(-0.6, 0.6),
        h3=rng.uniform(0.05, 0.15), p3=rng.uniform(-np.pi, np.pi),
        a_fwd=rng.uniform(0.8, 1.6), a_lat=rng.uniform(0.4, 0.9),
        spike=rng.uniform(0.4, 1.6) * spike_gain / gain, spike_sigma_s=rng.uniform(0.018, 0.03),
        irregular=0.45, asym=rng.uniform(*asym), gain=gain, swing_bump=rng.uniform(*swing_bump) / gain,
    )  # fmt: skip


def _ricker(tau: FloatArray, sigma: float) -> FloatArray:
    x = (tau / sigma) ** 2
    return np.asarray((1.0 - x) * np.exp(-x / 2.0), dtype=float)


def body_acceleration(
    t_s: FloatArray, gait: Gait, heading_deg: FloatArray, wf: Waveform, rng: np.random.Generator
) -> FloatArray:
    """(n, 3) walking acceleration in ENU m/s² (gravity excluded) at sample times ``t_s``.

    ``heading_deg`` (n,) is the walking direction at each sample (compass degrees)."""
    g = gait.phase_at(t_s)
    env = gait.envelope_at(t_s)
    k = len(gait)
    left_right = 1.0 + wf.asym * np.where(np.arange(k) % 2 == 0, 1.0, -1.0)  # the two legs differ
    amp_k = wf.a_vert * (gait.cadence_hz / 1.8) ** 1.5 * left_right * (1.0 + 0.18 * rng.standard_normal(k))
    amp = np.interp(t_s, gait.step_t_s, amp_k)
    ph = 2 * np.pi * (g - wf.phi)
    vert = amp * (np.cos(ph) + wf.h2 * np.cos(2 * ph + wf.p2) + wf.h3 * np.cos(3 * ph + wf.p3))
    spike_k = wf.spike * left_right * np.exp(0.25 * rng.standard_normal(k))
    i = np.clip(np.searchsorted(gait.step_t_s, t_s), 1, max(k - 1, 1))
    spike = np.zeros_like(t_s)
    for j in (i - 1, np.minimum(i, k - 1)):
        spike += spike_k[j] * _ricker(t_s - gait.step_t_s[j] - 0.02, wf.spike_sigma_s)
    if k == 1:
        spike /= 2.0
    if wf.swing_bump > 0:  # every other step, mid-step: the phone's leg ends its swing
        mid = gait.step_t_s - 0.5 * gait.step_period_s
        bump_k = wf.swing_bump * (np.arange(k) % 2 == 0) * np.exp(0.25 * rng.standard_normal(k))
        j = np.clip(np.searchsorted(mid, t_s), 0, k - 1)
        for jj in (np.maximum(j - 1, 0), j):
            tau = t_s - mid[jj]
            # difference of Gaussians (60 ms bump, 180 ms compensating dip): zero mean, so no velocity drift
            spike += bump_k[jj] * (np.exp(-0.5 * (tau / 0.06) ** 2) - np.exp(-0.5 * (tau / 0.18) ** 2) / 3.0)
    fwd = wf.a_fwd * np.cos(2 * np.pi * (g - 0.25)) - 0.4 * spike
    lat = wf.a_lat * np.sin(np.pi * g)
    n = t_s.size
    irr = rng.standard_normal((n, 3))
    if n > 30:
        fs = 1.0 / float(np.median(np.diff(t_s)))
        sos = butter(2, min(5.0, 0.45 * fs), fs=fs, output="sos")
        irr = sosfiltfilt(sos, irr, axis=0)
        irr /= irr.std(axis=0, keepdims=True) + 1e-12
    irr *= wf.irregular
    psi = np.radians(heading_deg)
    f_e, f_n = np.sin(psi), np.cos(psi)  # forward
    r_e, r_n = np.cos(psi), -np.sin(psi)  # right
    a_f = env * (fwd + irr[:, 0])
    a_l = env * (lat + irr[:, 1])
    a_v = env * (vert + spike + irr[:, 2])
    out = np.column_stack([a_f * f_e + a_l * r_e, a_f * f_n + a_l * r_n, a_v])
    return np.asarray(out * wf.gain, dtype=float)


def hand_wave_acceleration(t_s: FloatArray, calibration_s: float, t0_s: float = 0.0) -> FloatArray:
    """(n, 3) ENU m/s² of the hand moving during the figure-eight calibration over [t0_s, t0_s + calibration_s)
    (zero outside it)."""
    if calibration_s <= 0:
        return np.zeros((t_s.size, 3))
    t_s = t_s - t0_s  # exact for the default start at 0
    win = np.where((t_s > 0) & (t_s < calibration_s), np.sin(np.pi * np.clip(t_s / calibration_s, 0, 1)) ** 2, 0.0)
    return np.column_stack(
        [0.8 * win * np.sin(2 * np.pi * 0.5 * t_s), 0.8 * win * np.sin(2 * np.pi * 0.7 * t_s + 1.0),
         0.6 * win * np.sin(2 * np.pi * 0.9 * t_s + 2.0)]
    )  # fmt: skip


def world_to_device(rot: FloatArray, v_world: FloatArray) -> FloatArray:
    """(n, 3) device-axis components of world vectors, given (n, 3, 3) device->ENU rotations."""
    return np.asarray(np.einsum("nji,nj->ni", rot, v_world), dtype=float)


@dataclass(frozen=True)
class SensorErrors:
    """Per-walk sensor error constants (device axes): accelerometer bias (m/s²) and scale, gyroscope bias
    (rad/s), magnetometer hard iron (µT) and soft-iron matrix, and white-noise sigmas."""

    acc_bias: FloatArray
    acc_scale: FloatArray
    acc_noise: float
    gyro_bias: FloatArray
    gyro_noise: float
    hard_iron_ut: FloatArray
    soft_iron: FloatArray
    mag_noise_ut: float


def draw_errors(rng: np.random.Generator, scale: float) -> SensorErrors:
    """Random per-walk sensor errors, all multiplied by ``scale`` (0 = ideal sensors)."""
    d = rng.standard_normal(3)
    d /= np.linalg.norm(d)
    m = rng.standard_normal((3, 3)) * 0.015
    return SensorErrors(
        acc_bias=rng.normal(0, 0.08, 3) * scale,
        acc_scale=1.0 + rng.normal(0, 0.005, 3) * scale,
        acc_noise=0.04 * scale,
        gyro_bias=rng.normal(0, 0.004, 3) * scale,
        gyro_noise=0.003 * scale,
        hard_iron_ut=d * rng.uniform(5.0, 30.0) * scale,
        soft_iron=np.eye(3) + 0.5 * (m + m.T) * scale,
        mag_noise_ut=0.35 * scale,
    )


def accelerometer(rot: FloatArray, acc_world: FloatArray, err: SensorErrors, rng: np.random.Generator) -> FloatArray:
    """(n, 3) accelerometer readings in device axes, m/s², including gravity: R^T (a + g ẑ) with errors."""
    f = acc_world + np.array([0.0, 0.0, STANDARD_GRAVITY])
    a = world_to_device(rot, f) * err.acc_scale + err.acc_bias + rng.standard_normal(f.shape) * err.acc_noise
    return np.asarray(np.round(a, 3), dtype=np.float64)


def gyroscope(omega_dev: FloatArray, err: SensorErrors, rng: np.random.Generator) -> FloatArray:
    """(n, 3) gyroscope readings, rad/s, device axes."""
    return np.round(omega_dev + err.gyro_bias + rng.standard_normal(omega_dev.shape) * err.gyro_noise, 4)


def magnetometer(
    rot: FloatArray, field_world_ut: FloatArray, err: SensorErrors, rng: np.random.Generator
) -> FloatArray:
    """(n, 3) magnetometer readings, µT, device axes: S · R^T B + hard iron + noise."""
    b = world_to_device(rot, field_world_ut) @ err.soft_iron.T
    return np.asarray(np.round(b + err.hard_iron_ut + rng.standard_normal(b.shape) * err.mag_noise_ut, 2))
