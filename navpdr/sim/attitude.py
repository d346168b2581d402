"""Phone attitude over time: rotation matrices from device axes to the local ENU frame.

``R[i]`` (3, 3) has as columns the device x, y, z axes (Android: x right of the screen, y its top, z out of
the screen) expressed in ENU (east, north, up), so a world vector v reads ``R.T @ v`` in device axes.
The walker's body frame is x right, y forward (the walking direction, compass heading psi), z up.

Postures (angles in degrees in the docstrings, radians in code):

* ``flat`` in hand, y forward, screen up (the study's posture): a per-walk tilt of a few degrees, a yaw
  offset of the phone from the walking direction (constant plus a slow wander), and step-synchronous sway
  (pitch at the step frequency, roll and yaw at the stride frequency, 1–3°);
* ``tilted`` in hand as when reading: pitched up 25–50° about the device x axis, otherwise like flat;
* ``pocket`` in a front trouser pocket: y up along the thigh, screen towards the body, rolled a little in
  the pocket, swinging with the thigh ±15–25° about the body's right axis at the stride frequency, 0.2–0.35 m
  below the hip joint (so the swing adds tangential and centripetal acceleration), with heel strikes
  reaching it 5–9 times stronger than a hand-held phone, the phone's own leg dominating (30–50 % left/right
  difference) and a bump of 3–5 m/s² as that thigh ends its swing, mid-way through every other step.

Before walking, ``calibration_s`` seconds of figure-eight waving (large yaw, pitch and roll sweeps under a
Hann window) let a sphere fit find the magnetometer's hard-iron offset, as in the study.

Stress options (:class:`Handling`, :func:`blend`): taking the phone out of a pocket before the figure-eight and
putting it away after the last step (a large rotation and a lift while standing), and a second posture held
for a stretch of the walk.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def rot_x(a: FloatArray) -> FloatArray:
    """(n, 3, 3) rotations by angles ``a`` (radians) about x (right-handed)."""
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a: FloatArray) -> FloatArray:
    """(n, 3, 3) rotations by angles ``a`` (radians) about y (right-handed)."""
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a: FloatArray) -> FloatArray:
    """(n, 3, 3) rotations by angles ``a`` (radians) about z (right-handed: positive turns x towards y)."""
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def body_to_enu(heading_deg: FloatArray) -> FloatArray:
    """(n, 3, 3) body (x right, y forward, z up) -> ENU for compass headings in degrees (clockwise from north)."""
    return rot_z(-np.radians(heading_deg))


def angular_rate(rot: Callable[[FloatArray], FloatArray], t_s: FloatArray, h_s: float = 1e-3) -> FloatArray:
    """(n, 3) angular velocity in the rotating (device) frame, rad/s, of ``rot(t)`` by central differences:
    R(t-h)ᵀ R(t+h) ≈ I + [ω]× 2h."""
    a, b = rot(t_s - h_s), rot(t_s + h_s)
    d = np.einsum("nji,njk->nik", a, b)
    w = np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0], d[:, 1, 0] - d[:, 0, 1]], -1)
    return np.asarray(w / (4.0 * h_s), dtype=float)


@dataclass(frozen=True)
class Posture:
    """Per-walk constants of a posture (radians, metres and dimensionless factors)."""

    kind: str
    pitch0: float  # about device/body x: tilt of the screen towards the user
    roll0: float  # about the device y axis
    yaw0: float  # phone yaw from the walking direction (positive = phone points left of it)
    sway_pitch: float
    sway_roll: float
    sway_yaw: float
    swing: float  # pocket: thigh swing amplitude
    swing_phase: float
    body_acc_gain: float  # pocket: the thigh moves more than the hand
    spike_gain: float = 1.0  # pocket: heel strikes reach the thigh almost undamped
    lever_m: float = 0.0  # pocket: distance from the hip joint to the phone, metres
    asym: tuple[float, float] = (0.0, 0.12)  # range of the left/right step difference
    swing_bump: tuple[float, float] = (0.0, 0.0)  # pocket: range of the mid-swing bump, m/s²


def draw_posture(kind: str, rng: np.random.Generator) -> Posture:
    """Random per-walk posture constants for ``kind`` in (flat, tilted, pocket)."""
    d = np.radians
    if kind == "flat":
        return Posture(kind, d(rng.uniform(-3, 8)), d(rng.normal(0, 2)), d(rng.normal(0, 3)),
                       d(rng.uniform(1, 2.5)), d(rng.uniform(1, 3)), d(rng.uniform(1, 3)), 0.0, 0.0, 1.0)  # fmt: skip
    if kind == "tilted":
        return Posture(kind, d(rng.uniform(25, 50)), d(rng.normal(0, 3)), d(rng.normal(0, 4)), d(rng.uniform(1.5, 3)),
                       d(rng.uniform(1.5, 3.5)), d(rng.uniform(1, 3)), 0.0, 0.0, 1.0)  # fmt: skip
    if kind == "pocket":
        return Posture(kind, d(90.0 + rng.uniform(-10, 10)), d(rng.normal(0, 15)), d(rng.normal(0, 8)),
                       d(1.0), d(2.0), d(rng.uniform(2, 5)), d(rng.uniform(15, 25)),
                       float(rng.choice([0.0, np.pi])), 1.1, rng.uniform(5.0, 9.0), rng.uniform(0.2, 0.35),
                       (0.3, 0.5), (3.0, 5.0))  # fmt: skip
    raise ValueError(f"unknown attitude {kind!r}")


@dataclass(frozen=True, eq=False)
class AttitudeModel:
    """Phone attitude as a function of time (see the module docstring).

    ``heading_deg(t)`` is the walking direction, ``phase(t)`` the gait phase G (1 per step), ``env(t)`` the
    walking intensity 0..1, ``wander_rad(t)`` a slow yaw wander of the hand; ``calibration_s`` the length of
    the figure-eight phase at the start.
    """

    posture: Posture
    heading_deg: Callable[[FloatArray], FloatArray]
    phase: Callable[[FloatArray], FloatArray]
    env: Callable[[FloatArray], FloatArray]
    wander_rad: Callable[[FloatArray], FloatArray]
    calibration_s: float
    wave_amp_rad: tuple[float, float, float]
    wave_hz: tuple[float, float, float]
    wave_phase: tuple[float, float, float]
    calibration_t0_s: float = 0.0  # the figure-eight runs over [calibration_t0_s, + calibration_s)

    def swing_rad(self, t_s: FloatArray) -> FloatArray:
        """Thigh swing angle (radians, forward positive) at ``t_s``: 0 unless the phone is in a pocket."""
        p = self.posture
        return np.asarray(self.env(t_s) * p.swing * np.sin(np.pi * self.phase(t_s) + p.swing_phase), dtype=float)

    def lever_acceleration(self, t_s: FloatArray, h_s: float = 1e-3) -> FloatArray:
        """(n, 3) ENU m/s² of a pocket phone swinging on the thigh about the hip (zeros otherwise).

        The phone sits ``lever_m`` below the hip: p = r (sin α · forward − cos α · up) with the swing
        α = env · A · sin θ, θ = π G + φ. With the walking envelope and cadence taken as locally constant
        (θ' = π dG/dt), α' = env A θ' cos θ and α'' = −env A θ'² sin θ, so
        p'' = r [(α'' cos α − α'² sin α) forward + (α'' sin α + α'² cos α) up]: tangential and centripetal
        parts, bounded across the kinks of the piecewise-linear envelope and phase."""
        t = np.asarray(t_s, dtype=float)
        p = self.posture
        if p.lever_m == 0.0 or p.swing == 0.0:
            return np.zeros((t.size, 3))
        env = self.env(t)
        theta = np.pi * self.phase(t) + p.swing_phase
        rate = np.pi * (self.phase(t + h_s) - self.phase(t - h_s)) / (2.0 * h_s)
        a = env * p.swing * np.sin(theta)
        da = env * p.swing * rate * np.cos(theta)
        dda = -env * p.swing * rate**2 * np.sin(theta)
        fwd = p.lever_m * (dda * np.cos(a) - da**2 * np.sin(a))
        up = p.lever_m * (dda * np.sin(a) + da**2 * np.cos(a))
        psi = np.radians(self.heading_deg(t))
        return np.column_stack([fwd * np.sin(psi), fwd * np.cos(psi), up])

    def body_to_device_angles(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(yaw, pitch, roll) radians of the device in the body frame at ``t_s``."""
        p = self.posture
        g, e = self.phase(t_s), self.env(t_s)
        stride = np.pi * g + p.swing_phase  # one stride = two steps
        yaw = p.yaw0 + self.wander_rad(t_s) + e * p.sway_yaw * np.sin(stride)
        pitch = p.pitch0 + e * p.sway_pitch * np.cos(2 * np.pi * g + 0.5) + self.swing_rad(t_s)
        roll = p.roll0 + e * p.sway_roll * np.sin(stride + 0.3)
        return yaw, pitch, roll

    def __call__(self, t_s: FloatArray) -> FloatArray:
        """(n, 3, 3) device -> ENU rotations at times ``t_s`` (seconds)."""
        t = np.asarray(t_s, dtype=float)
        yaw, pitch, roll = self.body_to_device_angles(t)
        r = body_to_enu(self.heading_deg(t)) @ rot_z(yaw) @ rot_x(pitch) @ rot_y(roll)
        if self.calibration_s > 0:
            c = self.calibration_s
            t = t - self.calibration_t0_s  # exact for the default start at 0
            win = np.where((t > 0) & (t < c), np.sin(np.pi * np.clip(t / c, 0, 1)) ** 2, 0.0)
            ang = [win * a * np.sin(2 * np.pi * f * t + ph)
                   for a, f, ph in zip(self.wave_amp_rad, self.wave_hz, self.wave_phase, strict=True)]  # fmt: skip
            r = r @ rot_z(ang[0]) @ rot_x(ang[1]) @ rot_y(ang[2])
        return np.asarray(r, dtype=float)


def smootherstep(u: FloatArray) -> FloatArray:
    """Quintic 0 -> 1 ramp over u in [0, 1] (clipped outside) with zero first and second derivative at both ends."""
    x = np.clip(u, 0.0, 1.0)
    return np.asarray(x**3 * (10.0 - 15.0 * x + 6.0 * x**2), dtype=float)


def _smootherstep_dd(u: FloatArray) -> FloatArray:
    """Second derivative of :func:`smootherstep` with respect to u (0 outside [0, 1])."""
    x = np.clip(u, 0.0, 1.0)
    return np.asarray(np.where((u > 0) & (u < 1), 60.0 * x - 180.0 * x**2 + 120.0 * x**3, 0.0), dtype=float)


@dataclass(frozen=True)
class Handling:
    """Phone handling while standing: out of a pocket over [0, ``start_s``) at the start of the recording, back
    into it over [``end_t0_s``, ``end_t0_s`` + ``end_s``). In the pocket the phone is rotated by ``angles_rad``
    (about device x, then y, then z) from its posture in hand and ``lift_m`` metres lower; both ramp with a
    quintic step, so the lift's acceleration is smooth and integrates to zero velocity."""

    start_s: float
    end_t0_s: float
    end_s: float
    angles_rad: tuple[float, float, float]
    lift_m: float

    def weight(self, t_s: FloatArray) -> FloatArray:
        """How far into the pocket the phone is at ``t_s``: 1 in it, 0 in hand."""
        w = np.zeros_like(t_s)
        if self.start_s > 0:
            w = w + 1.0 - smootherstep(t_s / self.start_s)
        if self.end_s > 0:
            w = w + smootherstep((t_s - self.end_t0_s) / self.end_s)
        return np.asarray(w, dtype=float)

    def rotation(self, t_s: FloatArray) -> FloatArray:
        """(n, 3, 3) device-frame rotation to apply after the posture's (identity in hand)."""
        w = self.weight(t_s)
        ax, ay, az = self.angles_rad
        return np.asarray(rot_x(w * ax) @ rot_y(w * ay) @ rot_z(w * az), dtype=float)

    def acceleration(self, t_s: FloatArray) -> FloatArray:
        """(n, 3) ENU m/s² of the lift: up while raising the phone, down while putting it away."""
        up = np.zeros_like(t_s)
        if self.start_s > 0:  # height -lift (1 - S(t / T)): acceleration lift S'' / T²
            up = up + self.lift_m * _smootherstep_dd(t_s / self.start_s) / self.start_s**2
        if self.end_s > 0:
            up = up - self.lift_m * _smootherstep_dd((t_s - self.end_t0_s) / self.end_s) / self.end_s**2
        return np.column_stack([np.zeros_like(t_s), np.zeros_like(t_s), up])


def blend(r1: FloatArray, r2: FloatArray, w: FloatArray) -> FloatArray:
    """(n, 3, 3) rotations a share ``w`` (n,) in [0, 1] of the way from ``r1`` to ``r2`` (geodesic: r1 · exp(w ·
    log(r1ᵀ r2))); exactly ``r1`` where w = 0 and ``r2`` where w = 1."""
    from scipy.spatial.transform import Rotation

    out = np.array(r1, dtype=float, copy=True)
    mid = (w > 0) & (w < 1)
    out[w >= 1] = r2[w >= 1]
    if mid.any():
        rel = Rotation.from_matrix(np.einsum("nji,njk->nik", r1[mid], r2[mid])).as_rotvec()
        out[mid] = r1[mid] @ Rotation.from_rotvec(rel * w[mid, None]).as_matrix()
    return out
