"""PDR beyond the paper, registered as ``PdrConfig(method="fusion")``.

Same calibration window, origin fix, error measure and result type as the paper method
(:mod:`navpdr.pdr.run`); each stage is replaced:

1. steps: :func:`navpdr.pdr.robust_steps.detect_steps_robust` (any placement, standing still counts 0);
2. magnetometer (``mag_fit``, default ``auto_gnss``): first the heading-referenced hard iron
   (:func:`navpdr.pdr.magcal.fit_hard_iron_heading`: while GNSS is good its course is the walking direction, so
   with the WMM field and gravity each reading's expected field is known — no phone rotation needed); if that
   is not determined, :func:`navpdr.pdr.magcal.fit_magnetometer` (ellipsoid if the readings cover enough
   directions, else WMM-constrained hard iron, for waved readings then intensity-only hard iron) on the
   calibration window, then on the whole magnetometer record (no GNSS involved), else none (gyro only). A refused
   fit is never used; the result says which happened;
3. disturbance gating vs WMM magnitude and dip (:mod:`navpdr.pdr.gating`);
4. heading: tilt-compensated azimuth fused with the gyro (:mod:`navpdr.pdr.attitude`; gyro bias from still
   spells less the rotation gravity and field show, and a yaw-bias slope against the gated magnetometer over the
   walk, kept only when three parts of the walk agree), true north with the WMM declination (east-positive:
   ψ_true = ψ_mag + D_east);
5. walking direction = device heading + an offset learned against GNSS in the calibration window
   (:mod:`navpdr.pdr.walking_direction`), not applied when it is weak evidence (< MIN_OFFSET_EVIDENCE_S of
   course, ≤ MAX_DROPPED_OFFSET_DEG) for a phone calibrated on a rotation whose step-acceleration axis
   (:func:`navpdr.pdr.walking_direction.walking_axis`) says it points forward;
6. step length per step from the model with the best cross-validated error (:mod:`navpdr.pdr.step_models`;
   implausibly steep linear fits refused, predictions held in the range fitted on the calibration steps).

The paper's settings keep their meaning: ``declination`` fixed/gsi replaces the WMM declination (the WMM field
magnitude and inclination are still used for calibration and gating); ``mag_calibration_walk`` or
``mag_window_s`` (also a window the walk declares, e.g. the simulator's figure-eight) are fitted with
:func:`navpdr.pdr.magcal.fit_magnetometer` instead of the chain below (a refused fit falls back on the chain
and says so: an uncalibrated magnetometer would leave the gyro alone, drifting with its bias);
``mag_calibration="none"`` uses the magnetometer as recorded.

``PdrConfig.options`` (all optional; defaults in :data:`DEFAULT_OPTIONS`, picked on the six real outdoor walks,
see ``bench/pdr_compare.py``): ``mag_fit`` one of :data:`MAG_FIT_MODES` ("gnss" heading-referenced only,
"window"/"before"/"walk" the WMM/ellipsoid fit on the calibration window / everything before its end / the
whole record, "auto" window then walk, "auto_gnss" gnss then auto, "none"); ``gyro`` True/False; ``gating``
True/False (the gate is always measured and its share reported; by default it does not switch the
magnetometer off: on the outdoor walks that helped one and hurt two); ``gyro_bias`` "walk" (default: yaw-bias
slope against the undisturbed magnetometer from the start of walking to the end, used only if each third of the
walk gives the same slope within 50 % — a constant bias drifts alike all along, a calibration error along a
half-circle does not; on the six real walks it never passes, on the simulator's uncalibrated gyros it does)
| "none" | "gnss" (against the GNSS course of the calibration window) | "window" (against the magnetometer of
the calibration window) | "track" (inside the filter; ``bias_time_constant_s`` > 0 learns the drift over that
slower time constant instead of critically damped at ``time_constant_s``) — "gnss", "window" and "track" hurt
at least one real walk (``python -m bench.gyro_bias_eval --real``);
``walking_offset`` True/False; ``step_model`` one of :data:`navpdr.pdr.step_models.MODELS` or "auto";
``time_constant_s`` of the fusion (60 s: the gyro carries the heading through turns, the magnetometer removes
drift); ``fallback_max_disturbed`` the largest share of disturbed magnetometer samples (the gate,
:mod:`navpdr.pdr.gating`) at which a failed heading self-check falls back on the magnetometer leading
(:data:`FALLBACK_TIME_CONSTANT_S`; 0.25: above it the failed check may be the magnetometer's fault, not the
gyro's, and the fused heading is kept and the check reported — the matcher then widens its heading prior —
unless the failure is persistent, :attr:`~navpdr.pdr.checks.HeadingCheck.persistent`: seen over at least
:data:`~navpdr.pdr.checks.PERSISTENT_WINDOWS` independent windows of clean straight walking, which local
disturbances cannot explain but a gyro scale or bias error can).

Stages, each a function: :func:`_setting` (windows, origin, WMM), :func:`_magnetometer`, :func:`_heading` (with
:func:`navpdr.pdr.checks.heading_check`), :func:`_walking_offset`, :func:`_step_lengths`. Every learned
quantity reports its evidence and decision in ``PdrResult.collection`` and falls back on a simpler one when
it is not determined: the magnetometer fit (refusals in ``magnetometer.notes``), the yaw-bias slope
(``attitude.yaw_bias_fit``), the heading (``heading_check``, ``heading_fallback``), the walking offset
(``walking_offset.determined``) and the step length (``step_length_note``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.activity import (
    POSTURE_CHANGE_DEG,
    SUSTAINED_HANDLING_S,
    Activity,
    detect_activity,
    posture_sides,
)
from navpdr.pdr.attitude import (
    BIAS_PARTS,
    AttitudeTrack,
    attitude_track,
    forward_axis,
    gravity_up,
    uniform_grid,
)
from navpdr.pdr.checks import MAX_P95_DEG, HeadingCheck, heading_check
from navpdr.pdr.declination import UNDATED_EPOCH, Declination, wmm_field
from navpdr.pdr.gating import MagGate, magnetic_gate
from navpdr.pdr.magcal import MagFit, decimate_index, fit_hard_iron_heading, fit_magnetometer
from navpdr.pdr.robust_steps import RobustStepConfig, RobustSteps, detect_steps_robust, step_signal
from navpdr.pdr.run import (
    PdrConfig,
    PdrResult,
    StepsResult,
    _r,
    _rate,
    calibration_window,
    first_step_after_s,
    register_method,
    resolve_declination,
    standing_window,
    track_error,
    track_origin,
)
from navpdr.pdr.step_length import StepLength, path_length_m
from navpdr.pdr.step_models import (
    DEFAULT_STEP_LENGTH_M,
    MODELS,
    GnssDelay,
    StepLengthModel,
    default_step_model,
    fit_step_length,
    gnss_delay_s,
    step_features,
)
from navpdr.pdr.steps import StepTimes, magnitude
from navpdr.pdr.walking_direction import (
    MAX_OFFSET_SE_DEG,
    HeadingOffset,
    PostureOffset,
    WalkingAxis,
    gnss_course_deg,
    learn_heading_offset,
    posture_offsets,
    walking_axis,
)
from navpdr.track import Track
from navpdr.walk import Positions, Stream, Walk

METHOD = "fusion"
ATT_RATE_HZ = 50.0
#: A learned walking offset up to this size (degrees) resting on less than MIN_OFFSET_EVIDENCE_S of GNSS course is
#: not applied when the magnetometer was calibrated on a rotation and the step acceleration says the phone points
#: forward: it is then the GNSS and disturbance error of a short calibration window (GNSS errors are correlated
#: over tens of seconds; on the simulator's 48-s windows the learned offsets were 6° RMS off against 4° for none),
#: not attitude. With longer windows the offset agrees with the acceleration axis and is kept.
MAX_DROPPED_OFFSET_DEG = 20.0
#: Seconds of GNSS course (samples every 0.5 s) below which a walking offset counts as weak evidence.
MIN_OFFSET_EVIDENCE_S = 60.0
#: Fusion time constant (s) used instead of ``time_constant_s`` when the heading check fails: the magnetometer
#: leads and a wrong gyro bias can pull the heading off by only bias × this.
FALLBACK_TIME_CONSTANT_S = 15.0
#: A fitted step length whose median over the calibration steps falls outside this range (metres) is not a
#: walking step and is not used: adults walk with steps of about 0.5-0.9 m.
PLAUSIBLE_STEP_M = (0.40, 1.10)
#: A span handled (:mod:`navpdr.pdr.activity`) for less than this share of its magnetometer samples is fitted as
#: carried, not waved: its gravity is reliable, so a fit that drops the dip is not tried on it.
STEADY_MAX_HANDLED = 0.5
GYRO_BIAS_MODES = ("none", "gnss", "window", "walk", "track")
MAG_FIT_MODES = ("auto_gnss", "auto", "gnss", "window", "before", "walk", "none")
DEFAULT_OPTIONS: dict[str, Any] = {
    "mag_fit": "auto_gnss",
    "gyro": True,
    "gating": False,
    "walking_offset": True,
    "step_model": "auto",
    "time_constant_s": 60.0,
    "gyro_bias": "walk",
    "bias_time_constant_s": 0.0,
    "fallback_max_disturbed": 0.25,
}


def walked_steps(walk: Walk, activity: Activity | None = None) -> RobustSteps:
    """The robust detector's steps less those inside sustained phone handling (``activity``, detected from the
    walk when not given: :mod:`navpdr.pdr.activity`)."""
    steps = detect_steps_robust(walk.acc, RobustStepConfig())
    keep = ~(activity or detect_activity(walk.acc)).sustained(steps.t_s)
    return replace(steps, t_s=steps.t_s[keep], prominence_ms2=steps.prominence_ms2[keep])


def _options(config: PdrConfig) -> dict[str, Any]:
    opts = {**DEFAULT_OPTIONS, **dict(config.options)}
    unknown = set(opts) - set(DEFAULT_OPTIONS)
    if unknown:
        raise ConfigError(f"unknown fusion option(s): {', '.join(sorted(unknown))}")
    if opts["mag_fit"] not in MAG_FIT_MODES:
        raise ConfigError(f"fusion option mag_fit must be one of {', '.join(MAG_FIT_MODES)}")
    if opts["step_model"] != "auto" and opts["step_model"] not in MODELS:
        raise ConfigError(f"fusion option step_model must be auto or one of {', '.join(MODELS)}")
    if opts["gyro_bias"] not in GYRO_BIAS_MODES:  # see the module docstring
        raise ConfigError(f"fusion option gyro_bias must be one of {', '.join(GYRO_BIAS_MODES)}")
    if not float(opts["bias_time_constant_s"]) >= 0:
        raise ConfigError("fusion option bias_time_constant_s must be ≥ 0 (0: critically damped at time_constant_s)")
    if not 0.0 <= float(opts["fallback_max_disturbed"]) <= 1.0:
        raise ConfigError("fusion option fallback_max_disturbed must be a share in [0, 1]")
    if not float(opts["time_constant_s"]) > 0:
        raise ConfigError("fusion option time_constant_s must be positive")
    return opts


def calibrate_magnetometer(
    walk: Walk,
    window_s: tuple[float, float],
    field_ut: float,
    incl_deg: float,
    mode: str,
    activity: Activity | None = None,
) -> tuple[MagFit | None, list[str]]:
    """The magnetometer fit per ``mode`` and the reasons of any refusal (fits are tried in order; a refused fit
    is reported, never used). With ``activity``, a span handled for less than :data:`STEADY_MAX_HANDLED` of its
    samples is fitted as carried, not waved (``fit_magnetometer(steady=True)``)."""
    assert walk.mag is not None
    notes: list[str] = []
    # "window": the calibration window; "before": everything recorded before its end (incl. a figure-eight
    # before walking); "walk": the whole record (no GNSS is involved); "auto": window, then walk
    before = (float(walk.mag.t_s[0]), window_s[1])
    whole = (float(walk.mag.t_s[0]), float(walk.mag.t_s[-1]) + 1e-9)
    spans = {"window": [window_s], "before": [before], "walk": [whole], "none": [], "auto": [window_s, whole]}
    for t0, t1 in spans[mode]:
        m = walk.mag.window(t0, t1)
        if len(m) < 20:
            notes.append(f"{t0:.0f}-{t1:.0f} s: too few magnetometer samples")
            continue
        u = _up_at(walk.acc, m.t_s)
        what = {before: "until calibration end", window_s: "calibration window"}.get((t0, t1), "whole walk")
        steady = activity is not None and float(activity.handling(m.t_s).mean()) < STEADY_MAX_HANDLED
        try:
            return fit_magnetometer(m.t_s, m.xyz, u, field_ut, incl_deg, source=what, steady=steady), notes
        except CalibrationError as exc:
            notes.append(f"{what} refused: {exc}")
    return None, notes


def steady_course(gnss: Positions, t_s: np.ndarray, frame: LocalFrame) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    """(GNSS course in degrees at ``t_s``, mask where it is a good heading reference: ≥ 3 m moved over ±2 s of
    smoothed GNSS and the course steady within 15° over ±1.5 s, i.e. walking straight)."""
    course, disp = gnss_course_deg(gnss, t_s, frame)
    c_a, _ = gnss_course_deg(gnss, t_s - 1.5, frame)
    c_b, _ = gnss_course_deg(gnss, t_s + 1.5, frame)
    return course, (disp >= 3.0) & (np.abs((c_b - c_a + 180.0) % 360.0 - 180.0) < 15.0)


def straight_course(
    gnss: Positions, window_s: tuple[float, float], frame: LocalFrame
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    """(times at 2 Hz inside the calibration window, GNSS course deg, steady mask) — see :func:`steady_course`."""
    t0, t1 = window_s
    g = gnss.window(t0 - 3.0, t1 + 1e-9)
    t = np.arange(t0 + 2.0, t1 - 2.0, 0.5)
    if len(g) < 5 or t.size == 0:
        return t, np.zeros(t.size), np.zeros(t.size, dtype=bool)
    course, steady = steady_course(g, t, frame)
    return t, course, steady


def calibrate_from_heading(
    walk: Walk, window_s: tuple[float, float], frame: LocalFrame, field_ut: float, incl_deg: float, decl_east: float
) -> MagFit:
    """Hard iron from the calibration window with GNSS course as the heading reference
    (:func:`navpdr.pdr.magcal.fit_hard_iron_heading`): samples at 5 Hz where the walker moves straight (course
    from ±2 s of smoothed GNSS, ≥ 3 m moved, course steady within 15° over ±1.5 s)."""
    assert walk.mag is not None and walk.gnss is not None
    t0, t1 = window_s
    gnss = walk.gnss.window(t0 - 3.0, t1 + 1e-9)
    if len(gnss) < 5:
        raise CalibrationError("too few GNSS fixes in the calibration window for a heading-referenced calibration")
    m = walk.mag.window(t0 + 2.0, t1 - 2.0)
    idx = decimate_index(m.t_s, 5.0)
    t = m.t_s[idx]
    course, steady = steady_course(gnss, t, frame)
    if steady.sum() < 20:
        raise CalibrationError("the calibration window has too little straight walking for a heading reference")
    tg = uniform_grid(float(t[0]), float(t[-1]), ATT_RATE_HZ)
    up_g = gravity_up(walk.acc, tg)
    up = np.stack([np.interp(t, tg, up_g[:, k]) for k in range(3)], axis=1)
    fwd = forward_axis(up)
    fit, _ = fit_hard_iron_heading(
        m.xyz[idx][steady], up[steady], fwd, course[steady], field_ut, incl_deg, decl_east,
        source="calibration window, GNSS heading",
    )  # fmt: skip
    return fit


def _up_at(acc: Stream, t_s: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    """Unit gravity-up (n, 3) in device axes at times ``t_s`` (low-passed accelerometer on a 50 Hz grid)."""
    tg = uniform_grid(float(t_s[0]), float(t_s[-1]) + 1.0 / ATT_RATE_HZ, ATT_RATE_HZ)
    up = gravity_up(acc, tg)
    return np.stack([np.interp(t_s, tg, up[:, k]) for k in range(3)], axis=1)


def _explicit_mag_source(walk: Walk, config: PdrConfig) -> tuple[str, Stream, Stream] | None:
    """(label, magnetometer, accelerometer) of a calibration the user asked for: a separate calibration walk
    (``--mag-calibration-walk``) or a window of this walk (``--mag-calibration START:END``); else None."""
    cw = config.mag_calibration_walk
    if cw is not None:
        if cw.mag is None or len(cw.mag) < 20:
            raise CalibrationError("the magnetometer calibration walk has too few magnetometer samples")
        return "calibration walk", cw.mag, cw.acc
    if config.mag_window_s is not None and walk.mag is not None:
        a, b = config.mag_window_s
        m = walk.mag.window(a, b)
        if len(m) < 20:
            raise CalibrationError(f"--mag-calibration {a:g}:{b:g} holds fewer than 20 magnetometer samples")
        return f"walk {a:g}-{b:g} s", m, walk.acc
    return None


@dataclass
class _Setting:
    """What every stage needs: the options, windows (s), origin fix, local frame and the WMM field there."""

    walk: Walk
    config: PdrConfig
    opts: dict[str, Any]
    window: tuple[float, float]
    span: tuple[float, float]
    i0: int
    frame: LocalFrame
    decl: Declination
    decl_east: float
    incl_deg: float
    field_ut: float
    activity: Activity

    @property
    def gnss(self) -> Positions:
        assert self.walk.gnss is not None
        return self.walk.gnss


@dataclass
class _Magnetometer:
    """The calibration stage: the fit (None: not determined), the refusals, whether the fit came from a dedicated
    rotation, the calibrated stream and whether the heading may use it."""

    fit: MagFit | None
    notes: list[str]
    rotation_calibrated: bool
    calibrated: Stream | None
    use: bool


@dataclass
class _Heading:
    """The heading stage: the attitude track used, the self-check on it (and on the first try when it fell back),
    the fallback taken, and the disturbance gate."""

    att: AttitudeTrack
    check: HeadingCheck | None
    first_check: HeadingCheck | None
    fallback: dict[str, Any] | None
    gate: MagGate | None


def _setting(walk: Walk, config: PdrConfig) -> _Setting:
    """Options, calibration window, walking span, origin fix and the WMM field at it; refuses a walk without
    magnetometer or GNSS."""
    opts = _options(config)
    if (walk.mag is None or len(walk.mag) == 0) and (walk.gyro is None or not opts["gyro"]):
        raise CalibrationError(
            "the walk has neither magnetometer nor gyroscope samples; PDR needs mx, my, mz or gx, gy, gz for heading"
        )
    if walk.gnss is None or len(walk.gnss) < 2:
        raise CalibrationError("the walk has no GNSS fixes; PDR needs GNSS during calibration for step length")
    window, span = calibration_window(walk, config, allow_standing=True)
    i0 = track_origin(walk.gnss, window, config)
    lat0, lon0 = float(walk.gnss.lat_deg[i0]), float(walk.gnss.lon_deg[i0])
    decl_east, incl_deg, field_ut, _ = wmm_field(lat0, lon0, walk.start_time or UNDATED_EPOCH)
    decl = Declination(-decl_east, "wmm", "fusion: WMM at the start fix")
    if config.declination != "wmm":  # a fixed value or the GSI grid, as for the paper method
        decl = resolve_declination(config, lat0, lon0, walk)
        decl_east = decl.east_deg
    return _Setting(walk, config, opts, window, span, i0, LocalFrame(lat0, lon0), decl, decl_east, incl_deg, field_ut,
                    detect_activity(walk.acc))  # fmt: skip


def _magnetometer(st: _Setting) -> _Magnetometer:
    """Calibrate the magnetometer: the user's explicit choice first (calibration walk, window, a declared or
    detected figure-eight, or none), then the ``mag_fit`` chain; a refused fit is reported, never used."""
    walk, config = st.walk, st.config
    if walk.mag is None or len(walk.mag) == 0:
        return _Magnetometer(None, ["no magnetometer: the gyro carries the heading, the GNSS course fixes it"], False,
                             None, False)  # fmt: skip
    fit: MagFit | None = None
    notes: list[str] = []
    mode = str(st.opts["mag_fit"])
    explicit = _explicit_mag_source(walk, config)
    rotation_calibrated = False  # fitted on a dedicated rotation (a figure-eight window or a calibration walk)
    if explicit is not None:
        what, mag_src, acc_src = explicit
        try:
            up = _up_at(acc_src, mag_src.t_s)
            fit = fit_magnetometer(mag_src.t_s, mag_src.xyz, up, st.field_ut, st.incl_deg, source=what)
            mode = "none"
            rotation_calibrated = True
        except CalibrationError as exc:  # fall back on the mag_fit chain rather than an uncalibrated field
            notes.append(f"{what} refused, falling back on mag_fit={mode}: {exc}")
    elif config.mag_calibration == "none":
        mode = "none"
    if mode in ("gnss", "auto_gnss"):
        try:
            fit = calibrate_from_heading(walk, st.window, st.frame, st.field_ut, st.incl_deg, st.decl_east)
        except CalibrationError as exc:
            notes.append(f"GNSS-heading calibration refused: {exc}")
        mode = "auto" if mode == "auto_gnss" else "none"
    if fit is None:
        fit, more = calibrate_magnetometer(walk, st.window, st.field_ut, st.incl_deg, mode, st.activity)
        notes += more
    calibrated = Stream(walk.mag.t_s, walk.mag.xyz if fit is None else fit.apply(walk.mag.xyz), "mag")
    has_gyro = bool(st.opts["gyro"]) and walk.gyro is not None
    # an uncalibrated magnetometer is used only when asked for (mag_calibration="none") or when there is no gyro
    use = fit is not None or config.mag_calibration == "none" or not has_gyro
    if fit is None and not has_gyro and config.mag_calibration != "none":
        notes.append("no calibration determined and no gyroscope: magnetometer used as recorded")
    return _Magnetometer(fit, notes, rotation_calibrated, calibrated, use)


def _heading(st: _Setting, mag: _Magnetometer) -> _Heading:
    """Fuse gyro and magnetometer into the device heading, then check it (:func:`navpdr.pdr.checks.heading_check`):
    when the fused heading left an undisturbed magnetometer for minutes, fuse again with the magnetometer leading
    (:data:`FALLBACK_TIME_CONSTANT_S`)."""
    walk, opts = st.walk, st.opts
    gyro = walk.gyro if opts["gyro"] else None
    gates: list[MagGate] = []

    def undisturbed(t_s: np.ndarray, up: np.ndarray, m: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        if not mag.use:
            return np.zeros(t_s.size, dtype=bool)
        gates.append(magnetic_gate(t_s, m, up, st.field_ut, st.incl_deg))
        return gates[-1].trusted

    def trusted(t_s: np.ndarray, up: np.ndarray, m: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        # the gate is always measured and reported; it switches the magnetometer off only with opts["gating"]
        ok = undisturbed(t_s, up, m)
        return ok if opts["gating"] or not mag.use else np.ones(t_s.size, dtype=bool)

    # sustained phone handling tilts the phone through tens of degrees: the integrated yaw means nothing after it
    # and a posture change (hand to pocket) leaves the phone's axis pointing elsewhere, however quick it was
    sustained = {b for a, b in st.activity.handling_s if b - a >= SUSTAINED_HANDLING_S}
    restart_s = tuple(sorted(sustained | {b for a, b in st.activity.posture_changes_s}))
    bias_ref = None
    if opts["gyro_bias"] == "gnss" or mag.calibrated is None:  # without a magnetometer GNSS is the only reference
        t_ref, course, steady = straight_course(st.gnss, st.window, st.frame)
        bias_ref = (t_ref[steady], course[steady])

    def fuse(time_constant_s: float) -> AttitudeTrack:
        return attitude_track(
            walk.acc, mag.calibrated, gyro, trusted, ATT_RATE_HZ, time_constant_s,
            track_bias=opts["gyro_bias"] == "track",
            bias_window_s={"window": st.window, "walk": (st.window[0], walk.t_end_s + 1.0)}.get(str(opts["gyro_bias"])),
            bias_reference=bias_ref, start_s=st.window[0],
            bias_time_constant_s=float(opts["bias_time_constant_s"]) or None,
            bias_trusted_fn=undisturbed, bias_parts=BIAS_PARTS if opts["gyro_bias"] == "walk" else 1,
            restart_s=restart_s,
        )  # fmt: skip

    att = fuse(float(opts["time_constant_s"]))
    gate = gates[0] if gates else None
    if not (att.fused and mag.use):
        return _Heading(att, None, None, None, gate)
    walking = (att.t_s >= st.span[0]) & (att.t_s <= st.span[1])
    assert mag.calibrated is not None
    clean = undisturbed(att.t_s, att.up, mag.calibrated.interp(att.t_s))
    check = heading_check(att.t_s, att.heading_deg, att.mag_azimuth_deg, walking, clean)
    disturbed = float(1.0 - clean[walking].mean()) if walking.any() else 1.0
    if not (
        check.failed
        and (disturbed <= float(opts["fallback_max_disturbed"]) or check.persistent)
        and float(opts["time_constant_s"]) > FALLBACK_TIME_CONSTANT_S
    ):
        return _Heading(att, check, None, None, gate)
    # the gyro pulled the heading off an undisturbed magnetometer for minutes: let the magnetometer lead
    att = fuse(FALLBACK_TIME_CONSTANT_S)
    fallback = {
        "reason": f"heading check failed (smoothed fused − magnetometer p95 {check.p95_deg:.1f}° > {MAX_P95_DEG:g}°)",
        "time_constant_s": FALLBACK_TIME_CONSTANT_S,
        "disturbed_share": round(disturbed, 3),
        "evidence_windows": round(check.windows, 1),
        "persistent": check.persistent,
    }
    after = heading_check(att.t_s, att.heading_deg, att.mag_azimuth_deg, walking, clean)
    return _Heading(att, after, check, fallback, gate)


def _walking_offset(
    st: _Setting, mag: _Magnetometer, att: AttitudeTrack, heading_at: Any
) -> tuple[HeadingOffset | None, str, WalkingAxis | None]:
    """The offset from device heading to walking direction, learned against the GNSS course of the calibration
    window; weak evidence for a phone calibrated on a rotation and pointing forward is not applied."""
    if not st.opts["walking_offset"]:
        return None, "", None
    t_c0, t_c1 = st.window
    offset: HeadingOffset | None = None
    note = ""
    axis: WalkingAxis | None = None
    t_cal = np.arange(t_c0, t_c1, 0.5)
    try:
        offset = learn_heading_offset(t_cal, heading_at(t_cal), st.gnss.window(t_c0, t_c1 + 1e-9), st.frame)
    except CalibrationError as exc:
        note = str(exc)
    k = (att.t_s >= t_c0) & (att.t_s < t_c1)
    try:
        axis = walking_axis(st.walk.acc.interp(att.t_s[k]), att.up[k], att.axis, ATT_RATE_HZ)
    except CalibrationError as exc:
        note = (note + "; " if note else "") + str(exc)
    if offset is not None:
        note = judge_offset(offset, mag.rotation_calibrated, axis) or note
    return offset, note, axis


def judge_offset(offset: HeadingOffset, rotation_calibrated: bool, axis: WalkingAxis | None) -> str:
    """The walking-offset rule: set ``offset.applied`` and return why it is not applied ('' when it is). Not
    applied when not determined (standard error above :data:`~navpdr.pdr.walking_direction.MAX_OFFSET_SE_DEG`),
    nor when it is weak evidence (under :data:`MIN_OFFSET_EVIDENCE_S` of course, within
    :data:`MAX_DROPPED_OFFSET_DEG`) for a phone calibrated on a rotation whose walking ``axis`` says it points
    forward. The batch PDR judges its calibration window's offset with it, the stream PDR every refit's."""
    if not offset.determined:
        offset.applied = False
        return (
            f"offset {offset.offset_deg:+.1f}° not applied: its standard error {offset.standard_error_deg:.0f}° "
            f"exceeds {MAX_OFFSET_SE_DEG:g}° (spread {offset.spread_deg:.0f}° over {offset.samples} course samples)"
        )
    if (
        rotation_calibrated and axis is not None and axis.pointing_forward
        and abs(offset.offset_deg) <= MAX_DROPPED_OFFSET_DEG and offset.samples * 0.5 < MIN_OFFSET_EVIDENCE_S
    ):  # fmt: skip
        offset.applied = False
        return (
            f"offset {offset.offset_deg:+.1f}° not applied: it rests on {offset.samples * 0.5:.0f} s of GNSS "
            f"course (< {MIN_OFFSET_EVIDENCE_S:g} s), the magnetometer was calibrated on a rotation and the phone "
            f"points along the walking axis ({axis.angle_deg:+.1f}°)"
        )
    return ""


def _measuring_fixes(gnss: Positions, max_acc_m: float) -> Positions:
    """The fixes of ``gnss`` whose reported accuracy is within ``max_acc_m`` metres (unknown counts as good)."""
    if gnss.acc_m is None:
        return gnss
    keep = ~(gnss.acc_m > max_acc_m)
    return Positions(gnss.t_s[keep], gnss.lat_deg[keep], gnss.lon_deg[keep], gnss.acc_m[keep], gnss.name)


def _step_lengths(
    st: _Setting, steps: RobustSteps, heading_deg: np.ndarray
) -> tuple[StepLengthModel, Any, str, GnssDelay]:
    """(model, per-step lengths m, note, GNSS delay): the model with the best cross-validated error against GNSS
    (moved back by its delay behind the steps when that is determined, :func:`gnss_delay_s` on the track of the
    steps' device headings ``heading_deg``, degrees), or the default step length when none is determined."""
    t_sig, x_sig = step_signal(st.walk.acc, steps.config)
    feats = step_features(steps.t_s, t_sig, x_sig)
    models = MODELS if st.opts["step_model"] == "auto" else (str(st.opts["step_model"]),)
    note = ""
    # a fix whose reported accuracy is worse than the origin's limit cannot measure a path of a few metres
    # (indoors a phone's GNSS wanders tens of metres: IPIN 2023 reports 33 m and "walks" 92 m in 60 s)
    good = _measuring_fixes(st.gnss, st.config.origin_max_acc_m)
    if len(good.window(*st.window)) < 2:
        slm = default_step_model()
        note = (f"step length not determined (fewer than two GNSS fixes within {st.config.origin_max_acc_m:g} m "
                f"in the calibration window); using the default {DEFAULT_STEP_LENGTH_M:g} m")  # fmt: skip
        return slm, slm.predict(feats), note, GnssDelay(0.0, math.nan, math.nan, False)
    lag = gnss_delay_s(steps.t_s, good, st.window, st.frame, heading_deg)
    gnss = lag.undo(good, st.frame)
    # the delayed track's last fix ends the window: the steps after it have no GNSS to be measured by
    window = (st.window[0], min(st.window[1], float(gnss.t_s[-1])))
    try:
        slm = fit_step_length(feats, gnss, window, st.frame, models)
        cal = (steps.t_s >= window[0]) & (steps.t_s < window[1])
        typical = float(np.median(slm.predict(feats)[cal])) if cal.any() else math.nan
        lo, hi = PLAUSIBLE_STEP_M
        if not lo <= typical <= hi:  # e.g. a low-passed or lagging GNSS track shortens the path it is fitted to
            raise CalibrationError(f"the fitted step, {typical:.2f} m, is not a walking step ({lo:g}-{hi:g} m)")
    except CalibrationError as exc:  # not determined: the population step length, and the output says so
        slm = default_step_model()
        note = f"step length not determined ({exc}); using the default {DEFAULT_STEP_LENGTH_M:g} m"
    return slm, slm.predict(feats), note, lag


def _true_heading(att: AttitudeTrack, decl_east: float) -> Any:
    """A function of times ``t`` (s, array) giving the true device heading of ``att`` there (degrees)."""
    unwrapped = np.unwrap(np.radians((att.heading_deg + decl_east) % 360.0))

    def heading_at(t: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        return np.asarray(np.degrees(np.interp(t, att.t_s, unwrapped)) % 360.0)

    return heading_at


def run_fusion(walk: Walk, config: PdrConfig) -> PdrResult:
    """Dead-reckon ``walk`` with the fusion pipeline (see the module docstring), stage by stage."""
    st = _setting(walk, config)
    t_c0, t_c1 = st.window
    activity = st.activity
    steps = walked_steps(walk, activity)
    if steps.count < 2:
        raise CalibrationError("fewer than two steps detected; is this a walk?")
    mag = _magnetometer(st)
    hd = _heading(st, mag)
    heading_at = _true_heading(hd.att, st.decl_east)
    offset, offset_note, axis = _walking_offset(st, mag, hd.att, heading_at)
    if not mag.use and mag.calibrated is not None and (offset is None or not offset.applied):
        # no calibration determined and no GNSS course to fix the gyro's heading: a gyro heading alone would be
        # relative (0° at the start), so the magnetometer as recorded anchors it (a hard iron left in it errs
        # by a few degrees on a phone that calibrates itself, by up to asin(|b| / B_h) on one that does not)
        mag = replace(mag, use=True, notes=[*mag.notes, "no calibration determined and the walking offset does not fix "
                                            "the gyro's heading: the magnetometer as recorded anchors it"])  # fmt: skip
        hd = _heading(st, mag)
        heading_at = _true_heading(hd.att, st.decl_east)
        offset, offset_note, axis = _walking_offset(st, mag, hd.att, heading_at)
    if mag.calibrated is None and (offset is None or not offset.applied):
        raise CalibrationError(
            "the walk has no magnetometer and the GNSS course of the calibration window does not fix the gyro's "
            f"heading ({offset_note or 'walking offset off'}); give a walk with a magnetometer or more GNSS walking"
        )
    delta = 0.0 if offset is None or not offset.applied else offset.offset_deg
    # per-step walking direction: device heading at the middle of each step, plus the learned offset
    iv = np.diff(steps.t_s, prepend=steps.t_s[0] - np.median(np.diff(steps.t_s)))
    t_mid = steps.t_s - np.minimum(iv, 1.0) / 2
    slm, lengths, step_note, gnss_lag = _step_lengths(st, steps, heading_at(t_mid))

    t0 = float(st.gnss.t_s[st.i0])
    after = steps.t_s > first_step_after_s(t0, st.window)
    if not after.any():
        raise CalibrationError(f"no steps detected after the start fix at {t0:.1f} s; nothing to dead-reckon")
    assert st.gnss.acc_m is not None
    device = heading_at(t_mid[after])
    changes = tuple(c for c in st.activity.posture_changes_s if c[0] >= t_c1) if st.opts["walking_offset"] else ()
    sides = [x for c in changes if (x := posture_sides(walk.acc, c)) is not None]
    assert len(sides) == len(changes)  # a posture change is judged on both its sides
    deltas, posture = posture_offsets(t_mid[after], device, delta, changes, sides, POSTURE_CHANGE_DEG)
    track = Track.from_steps(
        steps.t_s[after], lengths[after], (device + deltas) % 360.0, st.frame, t0,
        float(st.gnss.acc_m[st.i0]), info={"method": METHOD, "declination_west_deg": st.decl.west_deg},
        sensor_gaps_s=walk.sensor_gaps(),
    )  # fmt: skip
    error, reference, ref_path = track_error(walk, track, t_c1)
    cal_sel = (steps.t_s >= t_c0) & (steps.t_s < t_c1)
    step_len, collection = _collection(walk, st, steps, lengths, cal_sel, (slm, step_note, gnss_lag), mag, hd,
                                       (offset, offset_note, axis), posture)  # fmt: skip
    pdr_table = _pdr_table(walk, st, track, t0, error)
    return PdrResult(
        track, config, st.window, st.span, mag.fit, None, step_times(walk, steps), int(cal_sel.sum()), step_len,
        st.decl, collection, pdr_table, error, reference, ref_path,
    )  # fmt: skip


def _collection(
    walk: Walk,
    st: _Setting,
    steps: RobustSteps,
    lengths: np.ndarray,  # type: ignore[type-arg]
    cal_sel: np.ndarray,  # type: ignore[type-arg]
    length_fit: tuple[StepLengthModel, str, GnssDelay],
    mag: _Magnetometer,
    hd: _Heading,
    walking: tuple[HeadingOffset | None, str, WalkingAxis | None],
    posture: list[PostureOffset],
) -> tuple[StepLength, dict[str, Any]]:
    """The paper's calibration table, filled from this pipeline where it applies: the step length over the
    calibration window (``cal_sel`` marks its steps; metres, seconds) and the ``collection`` JSON."""
    t_c0, t_c1 = st.window
    slm, step_note, gnss_lag = length_fit
    offset, offset_note, axis = walking
    att, activity = hd.att, st.activity
    cal_t = steps.t_s[cal_sel]
    gnss_cal = st.gnss.window(t_c0, t_c1 + 1e-9)
    gpath, gdur = path_length_m(gnss_cal)
    interval = float(np.diff(cal_t).mean()) if cal_t.size > 1 else math.nan
    speed = gpath / gdur if gdur > 0 else math.nan
    step_len = StepLength(float(np.mean(lengths[cal_sel])) if cal_sel.any() else math.nan, gpath, gdur, speed,
                          interval, len(gnss_cal))  # fmt: skip
    a = magnitude(walk.acc.window(t_c0, t_c1).xyz)
    truth = None
    if walk.ref_steps_t_s is not None and walk.ref_steps_t_s.size:
        truth = int(((walk.ref_steps_t_s >= t_c0) & (walk.ref_steps_t_s < t_c1)).sum())
    return step_len, {
        "duration_s": round(t_c1 - t_c0, 3),
        # the walker stood through the window (walking starts after calibrate_until_s): nothing learned from GNSS
        "calibration_standing": standing_window(st.window, st.span),
        "steps": int(cal_sel.sum()),
        "steps_truth": truth,
        "mean_acc_ms2": _r(float(a.mean())) if a.size else None,
        "acc_rate_hz": _r(_rate(walk.acc, t_c0, t_c1), 1),
        "detector_rate_hz": _r(steps.config.rate_hz, 1),
        "max_mean_ms2": None,  # the study's extrema model: not part of this method
        "max_std_ms2": None,
        "min_mean_ms2": None,
        "min_std_ms2": None,
        "gnss_path_m": round(gpath, 1),
        "speed_mps": round(speed, 2) if math.isfinite(speed) else None,
        "step_interval_s": round(interval, 3) if math.isfinite(interval) else None,
        "step_length_m": round(step_len.step_length_m, 3) if math.isfinite(step_len.step_length_m) else None,
        "step_length_model": slm.to_json(),
        "step_length_note": step_note,
        "gnss_delay": gnss_lag.to_json(),
        "magnetometer": {"fit": None if mag.fit is None else mag.fit.to_json(), "notes": mag.notes},
        "gating": None if hd.gate is None else hd.gate.to_json(),
        "attitude": att.to_json(),
        "activity": activity.to_json(),
        # after the calibration window starts, a posture change can invalidate the walking offset learned in it
        "posture_changes_s": [[round(a, 2), round(b, 2)] for a, b in activity.posture_changes_s if b > t_c0],
        "sensor_gaps_s": [[round(a, 2), round(b, 2)] for a, b in walk.sensor_gaps()],
        "heading_check": None if hd.check is None else hd.check.to_json(),
        "heading_check_first": None if hd.first_check is None else hd.first_check.to_json(),
        "heading_fallback": hd.fallback,
        "walking_offset": None if offset is None else offset.to_json(),
        "walking_offset_note": offset_note,
        "posture_offsets": [p.to_json() for p in posture],
        "walking_axis": None if axis is None else axis.to_json(),
        "wmm": {"field_ut": round(st.field_ut, 3), "inclination_deg": round(st.incl_deg, 3),
                "declination_east_deg": round(st.decl_east, 3)},
        "robust_steps": steps.to_json(),
    }  # fmt: skip


def _pdr_table(walk: Walk, st: _Setting, track: Track, t0: float, error: dict[str, Any] | None) -> dict[str, Any]:
    """The paper's PDR table: the dead-reckoned span from the start fix at ``t0`` (seconds), its start, rates,
    declination, steps, distance and final error (metres)."""
    assert st.gnss.acc_m is not None
    t_end = walk.t_end_s
    lat0, lon0 = float(st.gnss.lat_deg[st.i0]), float(st.gnss.lon_deg[st.i0])
    return {
        "duration_s": round(t_end - t0, 3),
        "start_t_s": round(t0, 3),
        "start_lat": round(lat0, 6),
        "start_lon": round(lon0, 6),
        "start_acc_m": _r(float(st.gnss.acc_m[st.i0]), 1),
        "declination_west_deg": round(st.decl.west_deg, 2),
        "declination_source": f"{st.decl.source} {st.decl.detail}",
        "acc_rate_hz": _r(_rate(walk.acc, t0, t_end + 1), 1),
        "mag_rate_hz": _r(_rate(walk.mag, t0, t_end + 1), 1),
        "steps": len(track),
        "distance_m": round(track.distance_m, 1),
        "final_error_m": None if error is None else round(error["final"], 2),
    }


def step_times(walk: Walk, steps: RobustSteps) -> StepTimes:
    """The robust detector's steps as step times with the detector signal at each (m/s²)."""
    t_sig, x_sig = step_signal(walk.acc, steps.config)
    peak = np.interp(steps.t_s, t_sig, x_sig) if steps.count else np.zeros(0)
    return StepTimes(steps.t_s, peak, steps.config.rate_hz)


def count_steps_fusion(walk: Walk, config: PdrConfig | None = None) -> StepsResult:
    """Step detection alone with the robust detector (``navpdr steps --method fusion``): no calibration needed,
    standing still and phone handling count 0; compared with the walk's ``ref_step`` rows when present."""
    cfg = config or PdrConfig(method=METHOD)
    steps = walked_steps(walk)
    try:
        window, _ = calibration_window(walk, cfg)
    except CalibrationError:  # nobody walks: 0 steps is the answer, not an error
        window = (walk.t_start_s, walk.t_start_s)
    truth = None if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else int(walk.ref_steps_t_s.size)
    err = None if truth is None else 100.0 * (steps.count - truth) / truth
    return StepsResult(steps.count, truth, err, window, None, step_times(walk, steps), walk.duration_s)


register_method(METHOD, run_fusion)
