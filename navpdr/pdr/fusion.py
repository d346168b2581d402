"""PDR beyond the paper (issue 7), registered as ``PdrConfig(method="fusion")``.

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
drift).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.attitude import BIAS_PARTS, attitude_track, forward_axis, gravity_up, uniform_grid
from navpdr.pdr.calibration import SphereFit
from navpdr.pdr.declination import UNDATED_EPOCH, Declination, wmm_field
from navpdr.pdr.gating import MagGate, magnetic_gate
from navpdr.pdr.magcal import MagFit, decimate_index, fit_hard_iron_heading, fit_magnetometer
from navpdr.pdr.robust_steps import RobustStepConfig, detect_steps_robust, step_signal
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
    track_error,
    track_origin,
)
from navpdr.pdr.step_length import StepLength, path_length_m
from navpdr.pdr.step_models import MODELS, fit_step_length, step_features
from navpdr.pdr.steps import StepDetection, StepModel, learn_model, magnitude
from navpdr.pdr.walking_direction import (
    HeadingOffset,
    WalkingAxis,
    gnss_course_deg,
    learn_heading_offset,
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
}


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
    if not float(opts["time_constant_s"]) > 0:
        raise ConfigError("fusion option time_constant_s must be positive")
    return opts


def calibrate_magnetometer(
    walk: Walk, window_s: tuple[float, float], field_ut: float, incl_deg: float, mode: str
) -> tuple[MagFit | None, list[str]]:
    """The magnetometer fit per ``mode`` and the reasons of any refusal (fits are tried in order; a refused fit
    is reported, never used)."""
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
        try:
            return fit_magnetometer(m.t_s, m.xyz, u, field_ut, incl_deg, source=what), notes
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


def run_fusion(walk: Walk, config: PdrConfig) -> PdrResult:
    """Dead-reckon ``walk`` with the issue-7 pipeline (see the module docstring)."""
    opts = _options(config)
    if walk.mag is None or len(walk.mag) == 0:
        raise CalibrationError("the walk has no magnetometer samples; PDR needs mx, my, mz for heading")
    if walk.gnss is None or len(walk.gnss) < 2:
        raise CalibrationError("the walk has no GNSS fixes; PDR needs GNSS during calibration for step length")
    window, span = calibration_window(walk, config)
    t_c0, t_c1 = window
    steps = detect_steps_robust(walk.acc, RobustStepConfig())
    if steps.count < 2:
        raise CalibrationError("fewer than two steps detected; is this a walk?")

    i0 = track_origin(walk.gnss, window, config)
    lat0, lon0, t0 = float(walk.gnss.lat_deg[i0]), float(walk.gnss.lon_deg[i0]), float(walk.gnss.t_s[i0])
    frame = LocalFrame(lat0, lon0)
    when = walk.start_time or UNDATED_EPOCH  # a fixed date, not today's: the same walk, the same headings
    decl_east, incl_deg, field_ut, _ = wmm_field(lat0, lon0, when)
    decl = Declination(-decl_east, "wmm", "fusion: WMM at the start fix")
    if config.declination != "wmm":  # a fixed value or the GSI grid, as for the paper method
        decl = resolve_declination(config, lat0, lon0, walk)
        decl_east = decl.east_deg

    # magnetometer calibration and gating; the paper's explicit choices (calibration walk, window, none) come first
    fit: MagFit | None = None
    mag_notes: list[str] = []
    mode = str(opts["mag_fit"])
    explicit = _explicit_mag_source(walk, config)
    rotation_calibrated = False  # fitted on a dedicated rotation (a figure-eight window or a calibration walk)
    if explicit is not None:
        what, mag_src, acc_src = explicit
        try:
            up = _up_at(acc_src, mag_src.t_s)
            fit = fit_magnetometer(mag_src.t_s, mag_src.xyz, up, field_ut, incl_deg, source=what)
            mode = "none"
            rotation_calibrated = True
        except CalibrationError as exc:  # fall back on the mag_fit chain rather than an uncalibrated field
            mag_notes.append(f"{what} refused, falling back on mag_fit={mode}: {exc}")
    elif config.mag_calibration == "none":
        mode = "none"
    if mode in ("gnss", "auto_gnss"):
        try:
            fit = calibrate_from_heading(walk, window, frame, field_ut, incl_deg, decl_east)
        except CalibrationError as exc:
            mag_notes.append(f"GNSS-heading calibration refused: {exc}")
        mode = "auto" if mode == "auto_gnss" else "none"
    if fit is None:
        fit, more = calibrate_magnetometer(walk, window, field_ut, incl_deg, mode)
        mag_notes += more
    mag_cal = Stream(walk.mag.t_s, walk.mag.xyz if fit is None else fit.apply(walk.mag.xyz), "mag")
    gate: MagGate | None = None

    gyro = walk.gyro if opts["gyro"] else None
    # an uncalibrated magnetometer is used only when asked for (mag_calibration="none") or when there is no gyro
    use_mag = fit is not None or config.mag_calibration == "none" or gyro is None
    if fit is None and gyro is None and config.mag_calibration != "none":
        mag_notes.append("no calibration determined and no gyroscope: magnetometer used as recorded")

    def trusted(t_s: np.ndarray, up: np.ndarray, m: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        nonlocal gate
        if not use_mag:
            return np.zeros(t_s.size, dtype=bool)
        gate = magnetic_gate(t_s, m, up, field_ut, incl_deg)  # always measured and reported
        return gate.trusted if opts["gating"] else np.ones(t_s.size, dtype=bool)

    def gated(t_s: np.ndarray, up: np.ndarray, m: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        # the yaw-bias slope against the magnetometer uses only undisturbed samples, whatever opts["gating"] says
        if not use_mag:
            return np.zeros(t_s.size, dtype=bool)
        return magnetic_gate(t_s, m, up, field_ut, incl_deg).trusted

    bias_ref = None
    if opts["gyro_bias"] == "gnss":
        t_ref, course, steady = straight_course(walk.gnss, window, frame)
        bias_ref = (t_ref[steady], course[steady])
    att = attitude_track(
        walk.acc,
        mag_cal,
        gyro,
        trusted,
        ATT_RATE_HZ,
        float(opts["time_constant_s"]),
        track_bias=opts["gyro_bias"] == "track",
        bias_window_s={"window": window, "walk": (t_c0, walk.t_end_s + 1.0)}.get(str(opts["gyro_bias"])),
        bias_reference=bias_ref,
        start_s=t_c0,
        bias_time_constant_s=float(opts["bias_time_constant_s"]) or None,
        bias_trusted_fn=gated,
        bias_parts=BIAS_PARTS if opts["gyro_bias"] == "walk" else 1,
    )
    true_heading = (att.heading_deg + decl_east) % 360.0

    # per-step walking direction: device heading at the middle of each step, plus the learned offset
    iv = np.diff(steps.t_s, prepend=steps.t_s[0] - np.median(np.diff(steps.t_s)))
    t_mid = steps.t_s - np.minimum(iv, 1.0) / 2
    unwrapped = np.unwrap(np.radians(true_heading))

    def heading_at(t: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        return np.asarray(np.degrees(np.interp(t, att.t_s, unwrapped)) % 360.0)

    offset: HeadingOffset | None = None
    offset_note = ""
    axis: WalkingAxis | None = None
    gnss_cal = walk.gnss.window(t_c0, t_c1 + 1e-9)
    if opts["walking_offset"]:
        t_cal = np.arange(t_c0, t_c1, 0.5)
        try:
            offset = learn_heading_offset(t_cal, heading_at(t_cal), gnss_cal, frame)
        except CalibrationError as exc:
            offset_note = str(exc)
        k = (att.t_s >= t_c0) & (att.t_s < t_c1)
        try:
            axis = walking_axis(walk.acc.interp(att.t_s[k]), att.up[k], att.axis, ATT_RATE_HZ)
        except CalibrationError as exc:
            offset_note = (offset_note + "; " if offset_note else "") + str(exc)
        if (
            offset is not None and rotation_calibrated and axis is not None and axis.pointing_forward
            and abs(offset.offset_deg) <= MAX_DROPPED_OFFSET_DEG and offset.samples * 0.5 < MIN_OFFSET_EVIDENCE_S
        ):  # fmt: skip
            offset.applied = False
            offset_note = (
                f"offset {offset.offset_deg:+.1f}° not applied: it rests on {offset.samples * 0.5:.0f} s of GNSS "
                f"course (< {MIN_OFFSET_EVIDENCE_S:g} s), the magnetometer was calibrated on a rotation and the phone "
                f"points along the walking axis ({axis.angle_deg:+.1f}°)"
            )
    delta = 0.0 if offset is None or not offset.applied else offset.offset_deg

    # step lengths
    t_sig, x_sig = step_signal(walk.acc, steps.config)
    feats = step_features(steps.t_s, t_sig, x_sig)
    models = MODELS if opts["step_model"] == "auto" else (str(opts["step_model"]),)
    slm = fit_step_length(feats, walk.gnss, window, frame, models)
    lengths = slm.predict(feats)

    after = steps.t_s > first_step_after_s(t0, window)
    if not after.any():
        raise CalibrationError(f"no steps detected after the start fix at {t0:.1f} s; nothing to dead-reckon")
    assert walk.gnss.acc_m is not None
    track = Track.from_steps(
        steps.t_s[after], lengths[after], (heading_at(t_mid[after]) + delta) % 360.0, frame, t0,
        float(walk.gnss.acc_m[i0]), info={"method": METHOD, "declination_west_deg": decl.west_deg},
    )  # fmt: skip

    error, reference, ref_path = track_error(walk, track, t_c1)

    # the paper's tables, filled from this pipeline where they apply
    cal_sel = (steps.t_s >= t_c0) & (steps.t_s < t_c1)
    cal_t = steps.t_s[cal_sel]
    gpath, gdur = path_length_m(gnss_cal)
    interval = float(np.diff(cal_t).mean()) if cal_t.size > 1 else math.nan
    speed = gpath / gdur if gdur > 0 else math.nan
    step_len = StepLength(float(np.mean(lengths[cal_sel])) if cal_sel.any() else math.nan, gpath, gdur, speed,
                          interval, len(gnss_cal))  # fmt: skip
    a = magnitude(walk.acc.window(t_c0, t_c1).xyz)
    model = _paper_model(a, config.reject_sigma)
    idx = np.searchsorted(t_sig, steps.t_s)
    det = StepDetection(
        steps.t_s, idx.astype(np.int64), steps.t_s, np.interp(steps.t_s, t_sig, x_sig), steps.t_s - iv / 2,
        np.full(steps.count, math.nan), steps.config.rate_hz,
    )  # fmt: skip
    truth = None
    if walk.ref_steps_t_s is not None and walk.ref_steps_t_s.size:
        truth = int(((walk.ref_steps_t_s >= t_c0) & (walk.ref_steps_t_s < t_c1)).sum())
    collection: dict[str, Any] = {
        "duration_s": round(t_c1 - t_c0, 3),
        "steps": int(cal_sel.sum()),
        "steps_truth": truth,
        "mean_acc_ms2": _r(model.avg_ms2),
        "acc_rate_hz": _r(_rate(walk.acc, t_c0, t_c1), 1),
        "detector_rate_hz": _r(steps.config.rate_hz, 1),
        "max_mean_ms2": _r(model.max_mean_ms2, 2),
        "max_std_ms2": _r(model.max_std_ms2, 2),
        "min_mean_ms2": _r(model.min_mean_ms2, 2),
        "min_std_ms2": _r(model.min_std_ms2, 2),
        "gnss_path_m": round(gpath, 1),
        "speed_mps": round(speed, 2) if math.isfinite(speed) else None,
        "step_interval_s": round(interval, 3) if math.isfinite(interval) else None,
        "step_length_m": round(step_len.step_length_m, 3) if math.isfinite(step_len.step_length_m) else None,
        "step_length_model": slm.to_json(),
        "magnetometer": {"fit": None if fit is None else fit.to_json(), "notes": mag_notes},
        "gating": None if gate is None else gate.to_json(),
        "attitude": att.to_json(),
        "walking_offset": None if offset is None else offset.to_json(),
        "walking_offset_note": offset_note,
        "walking_axis": None if axis is None else axis.to_json(),
        "wmm": {"field_ut": round(field_ut, 3), "inclination_deg": round(incl_deg, 3), "declination_east_deg":
                round(decl_east, 3)},
        "robust_steps": steps.to_json(),
    }  # fmt: skip
    t_end = walk.t_end_s
    pdr_table = {
        "duration_s": round(t_end - t0, 3),
        "start_t_s": round(t0, 3),
        "start_lat": round(lat0, 6),
        "start_lon": round(lon0, 6),
        "start_acc_m": _r(float(walk.gnss.acc_m[i0]), 1),
        "declination_west_deg": round(decl.west_deg, 2),
        "declination_source": f"{decl.source} {decl.detail}",
        "acc_rate_hz": _r(_rate(walk.acc, t0, t_end + 1), 1),
        "mag_rate_hz": _r(_rate(walk.mag, t0, t_end + 1), 1),
        "steps": len(track),
        "distance_m": round(track.distance_m, 1),
        "final_error_m": None if error is None else round(error["final"], 2),
    }
    # the paper's result type holds a hard-iron sphere: give it the WMM-constrained offset (radius = WMM F);
    # an ellipsoid (soft iron) has no sphere form and is reported in collection["magnetometer"] only
    sphere = None
    if fit is not None and fit.kind in ("wmm_hard_iron", "intensity_hard_iron", "heading_hard_iron"):
        o = fit.offset_ut
        sphere = SphereFit((float(o[0]), float(o[1]), float(o[2])), fit.field_ut, fit.residual_ut, fit.condition,
                           fit.samples, f"{fit.kind.replace('_', ' ')}, {fit.source}")  # fmt: skip
    return PdrResult(
        track, config, window, span, sphere, model, det, int(cal_sel.sum()), step_len, decl, collection, pdr_table,
        error, reference, ref_path,
    )  # fmt: skip


def _paper_model(a: np.ndarray, sigma: float) -> StepModel:  # type: ignore[type-arg]
    """The study's step model of |A| for the tables (nan where it cannot be learned)."""
    try:
        return learn_model(a, sigma, "calibration window")
    except CalibrationError:
        nan = math.nan
        return StepModel(float(a.mean()) if a.size else nan, nan, nan, nan, nan, sigma, 0, 0, 0, 0)


def count_steps_fusion(walk: Walk, config: PdrConfig | None = None) -> StepsResult:
    """Step detection alone with the robust detector (``navpdr steps --method fusion``): no calibration needed,
    standing still counts 0; compared with the walk's ``ref_step`` rows when present. The study's model on the
    calibration window is reported for comparison only."""
    cfg = config or PdrConfig(method=METHOD)
    steps = detect_steps_robust(walk.acc, RobustStepConfig())
    try:
        window, _ = calibration_window(walk, cfg)
    except CalibrationError:  # nobody walks: 0 steps is the answer, not an error
        window = (walk.t_start_s, walk.t_start_s)
    model = _paper_model(magnitude(walk.acc.window(*window).xyz), cfg.reject_sigma)
    t_sig, x_sig = step_signal(walk.acc, steps.config)
    iv = np.diff(steps.t_s, prepend=steps.t_s[0]) if steps.count else np.zeros(0)
    det = StepDetection(
        steps.t_s, np.searchsorted(t_sig, steps.t_s).astype(np.int64), steps.t_s,
        np.interp(steps.t_s, t_sig, x_sig) if steps.count else np.zeros(0), steps.t_s - iv / 2,
        np.full(steps.count, math.nan), steps.config.rate_hz,
    )  # fmt: skip
    truth = None if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else int(walk.ref_steps_t_s.size)
    err = None if truth is None else 100.0 * (steps.count - truth) / truth
    return StepsResult(steps.count, truth, err, window, model, det, walk.duration_s)


register_method(METHOD, run_fusion)
