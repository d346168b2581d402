"""The PDR pipeline: :class:`PdrConfig` -> :func:`run` -> :class:`PdrResult` (and :func:`count_steps`).

The study's method (``method="paper"``), step by step:

1. calibration window [t_c0, t_c1): from the start of walking (moving σ of |A| above ``WALK_STD_MS2``) to
   ``calibrate_until_s`` (default: ``calibrate_fraction`` = half of the walking time). GNSS is used only
   inside it and ignored afterwards, as if lost;
2. magnetometer hard-iron sphere fit (:mod:`navpdr.pdr.calibration`) on a given window, a separate
   calibration walk, or by default the calibration window of the walk itself; M' = M − M_o;
3. step detector learned on the calibration window and run over the whole walk (:mod:`navpdr.pdr.steps`);
4. mean step length Ŵ = GNSS speed over the window × mean step interval (:mod:`navpdr.pdr.step_length`);
5. heading of step k = ψ' − D just before its detection sample (:mod:`navpdr.pdr.heading`), D from WMM,
   a GSI grid or a fixed value (:mod:`navpdr.pdr.declination`);
6. ENU step recursion (:meth:`navpdr.track.Track.from_steps`) from the last good GNSS fix at or before t_c1
   (``track_start="calibration_end"``, the study's model). ``track_start="walk_start"`` starts it at the start
   of walking instead, so the steps of the calibration window are in the track too (the map matcher uses their
   GNSS fixes and turns to place the walk before GNSS is lost; see :func:`track_origin`).

Other methods register with :func:`register_method` and are chosen by ``PdrConfig.method``; a method
named ``X`` that lives in module ``navpdr.pdr.X`` is imported (and so registered) on first use.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.activity import detect_activity
from navpdr.pdr.calibration import SphereFit, fit_sphere, fit_stream_window
from navpdr.pdr.declination import Declination, fixed_declination, load_gsi_grid, wmm_declination
from navpdr.pdr.heading import heading_before, magnetic_azimuth_deg, true_azimuth_deg
from navpdr.pdr.magcal import MagFit
from navpdr.pdr.step_length import StepLength, mean_step_length, path_length_m
from navpdr.pdr.steps import (
    DEFAULT_RATE_HZ,
    REJECT_SIGMA,
    WALK_STD_MS2,
    StepDetection,
    StepModel,
    Steps,
    block_average,
    detect_steps,
    learn_model,
    magnitude,
    walking_span,
)
from navpdr.track import Track
from navpdr.walk import Positions, Stream, Walk

FloatArray = npt.NDArray[np.float64]

#: Default share of the walking time used for calibration when ``calibrate_until_s`` is not given.
DEFAULT_CALIBRATE_FRACTION = 0.5
#: The origin is the last fix at or before t_c1 whose accuracy is at most this (metres; unknown counts as good).
ORIGIN_MAX_ACC_M = 20.0
#: Steps detected this long before the start of walking still count (the walking test lags the first step), s.
WALK_START_SLACK_S = 0.5
#: The walking span starts with the first (and ends with the last) run of gait-like |A| at least this long,
#: seconds (about five steps, the robust detector's shortest run): a second of lifting the phone before a
#: calibration figure-eight, cut short by the handling, is not the start of the walk.
MIN_WALK_RUN_S = 3.0
#: Shortest calibration window accepted, seconds.
MIN_CALIBRATION_S = 5.0

MAG_MODES = ("window", "none")
DECLINATION_SOURCES = ("wmm", "gsi", "fixed")
TRACK_STARTS = ("calibration_end", "walk_start")


@dataclass(frozen=True)
class PdrConfig:
    """How to run PDR on a walk. Validated on construction (:class:`ConfigError`).

    * ``method``: a registered method name: ``"fusion"`` (the default, as on the CLI) or ``"paper"`` (the study's);
    * ``calibrate_until_s``: end of the calibration window (seconds on the walk's time base); None = the start
      of walking + ``calibrate_fraction`` × the walking time;
    * ``mag_window_s`` (start, end) seconds of the walk to fit the sphere on, or ``mag_calibration_walk`` a
      separate recording (all of its magnetometer samples); with neither, ``mag_calibration`` says what to do:
      ``"window"`` fit on the calibration window, ``"none"`` use the magnetometer as recorded;
    * ``declination``: ``"wmm"`` (World Magnetic Model at the start point and the walk's date), ``"gsi"``
      (nearest cell of the grid file ``declination_grid``) or ``"fixed"`` (``declination_west_deg``,
      west-positive as in the study: ψ = ψ' − D);
    * ``acc_rate_hz``: rate the step detector runs at (block average; None = as recorded);
    * ``reject_sigma``: half-width of the learned extrema ranges in σ (the study: 3);
    * ``walk_std_ms2``: moving σ of |A| that counts as walking (places the default window);
    * ``origin_max_acc_m``: the worst GNSS accuracy accepted for the start fix, metres;
    * ``track_start``: where the dead-reckoned track starts, ``"calibration_end"`` (the study: the last good fix
      of the calibration window) or ``"walk_start"`` (the start of walking; see :func:`track_origin`);
    * ``options``: free method-specific settings for registered methods (the paper method takes none).
    """

    method: str = "fusion"
    calibrate_until_s: float | None = None
    calibrate_fraction: float = DEFAULT_CALIBRATE_FRACTION
    mag_window_s: tuple[float, float] | None = None
    mag_calibration_walk: Walk | None = field(default=None, repr=False, compare=False)
    mag_calibration: str = "window"
    declination: str = "wmm"
    declination_west_deg: float | None = None
    declination_grid: str | None = None
    acc_rate_hz: float | None = DEFAULT_RATE_HZ
    reject_sigma: float = REJECT_SIGMA
    walk_std_ms2: float = WALK_STD_MS2
    origin_max_acc_m: float = ORIGIN_MAX_ACC_M
    track_start: str = "calibration_end"
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.method not in METHODS and not _discover(self.method):
            raise ConfigError(f"unknown PDR method {self.method!r}; choose one of {', '.join(sorted(METHODS))}")
        if self.calibrate_until_s is not None and not (
            math.isfinite(self.calibrate_until_s) and self.calibrate_until_s > 0
        ):
            raise ConfigError(f"--calibrate-until must be a positive number of seconds, got {self.calibrate_until_s}")
        if not 0.0 < self.calibrate_fraction < 1.0:
            raise ConfigError(f"calibrate_fraction must lie in (0, 1), got {self.calibrate_fraction}")
        if self.mag_window_s is not None:
            a, b = self.mag_window_s
            if not (math.isfinite(a) and math.isfinite(b) and b > a >= 0):
                raise ConfigError(f"--mag-calibration START:END needs 0 <= START < END seconds, got {a:g}:{b:g}")
            if self.mag_calibration_walk is not None:
                raise ConfigError("give either --mag-calibration or --mag-calibration-walk, not both")
        if self.mag_calibration not in MAG_MODES:
            raise ConfigError(f"mag_calibration must be one of {', '.join(MAG_MODES)}, got {self.mag_calibration!r}")
        if self.declination not in DECLINATION_SOURCES:
            raise ConfigError(f"declination source must be one of {', '.join(DECLINATION_SOURCES)}")
        if self.declination == "fixed":
            if self.declination_west_deg is None:
                raise ConfigError("a fixed declination needs a value: --declination DEG (west-positive)")
            fixed_declination(self.declination_west_deg)
        if self.declination == "gsi" and not self.declination_grid:
            raise ConfigError("GSI declination needs a grid file: --declination-grid FILE")
        if self.acc_rate_hz is not None and not (math.isfinite(self.acc_rate_hz) and self.acc_rate_hz > 0):
            raise ConfigError(f"acc_rate_hz must be a positive rate in Hz, got {self.acc_rate_hz}")
        if not (math.isfinite(self.reject_sigma) and self.reject_sigma > 0):
            raise ConfigError(f"reject_sigma must be positive, got {self.reject_sigma}")
        if not self.walk_std_ms2 > 0:
            raise ConfigError(f"walk_std_ms2 must be positive, got {self.walk_std_ms2}")
        if not self.origin_max_acc_m > 0:
            raise ConfigError(f"origin_max_acc_m must be positive, got {self.origin_max_acc_m}")
        if self.track_start not in TRACK_STARTS:
            raise ConfigError(f"track_start must be one of {', '.join(TRACK_STARTS)}, got {self.track_start!r}")
        object.__setattr__(self, "options", dict(self.options))

    def to_json(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict (a calibration walk is summarised)."""
        cw = self.mag_calibration_walk
        return {
            "method": self.method,
            "calibrate_until_s": self.calibrate_until_s,
            "calibrate_fraction": self.calibrate_fraction,
            "mag_window_s": list(self.mag_window_s) if self.mag_window_s else None,
            "mag_calibration_walk": None if cw is None else f"walk ({len(cw.mag) if cw.mag else 0} mag samples)",
            "mag_calibration": self.mag_calibration,
            "declination": self.declination,
            "declination_west_deg": self.declination_west_deg,
            "declination_grid": self.declination_grid,
            "acc_rate_hz": self.acc_rate_hz,
            "reject_sigma": self.reject_sigma,
            "walk_std_ms2": self.walk_std_ms2,
            "origin_max_acc_m": self.origin_max_acc_m,
            "track_start": self.track_start,
            "options": dict(self.options),
        }

    def __str__(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.to_json().items() if v not in (None, {}))


# -------------------------------------------------------------------------------------------- results


def _r(v: float, d: int = 3) -> float | None:
    return round(float(v), d) if math.isfinite(v) else None


@dataclass
class PdrResult:
    """The outcome of :func:`run`.

    One shape for every method. ``track`` the dead-reckoned steps after the start fix; ``calibration_window_s``
    (t_c0, t_c1) and ``walking_span_s`` seconds; ``mag_fit`` the magnetometer calibration used (the study's
    sphere, or fusion's :class:`~navpdr.pdr.magcal.MagFit`; None when uncalibrated); ``step_model`` what the
    study's step detector learned (None for a method without it); ``steps`` every detected step of the walk
    (the study's detections, or step times); ``calibration_steps`` how many fell in the window;
    ``step_length``; ``declination``; ``collection`` and ``pdr`` the two results tables of the study as dicts
    (``collection`` also holds each learned estimate's evidence and decision); ``error_m`` {final, p50, p95,
    rmse} in metres against ``reference`` ("ref" or "gnss"), or None.
    """

    track: Track
    config: PdrConfig
    calibration_window_s: tuple[float, float]
    walking_span_s: tuple[float, float]
    mag_fit: SphereFit | MagFit | None
    step_model: StepModel | None
    steps: Steps
    calibration_steps: int
    step_length: StepLength
    declination: Declination
    collection: dict[str, Any]
    pdr: dict[str, Any]
    error_m: dict[str, float] | None
    reference: str | None
    reference_path_m: float | None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict: the headline numbers, both tables, calibration details and per-step data."""
        pdr_steps = self.steps.window(first_step_after_s(self.track.t0_s, self.calibration_window_s) + 1e-9, math.inf)
        return {
            "method": self.config.method,
            "steps": len(self.track),
            "step_length_m": _r(self.step_length.step_length_m),
            "distance_m": _r(self.track.distance_m),
            "duration_s": _r(self.pdr["duration_s"]),
            "error_m": None if self.error_m is None else {k: _r(v) for k, v in self.error_m.items()},
            "reference": self.reference,
            "reference_path_m": None if self.reference_path_m is None else _r(self.reference_path_m),
            "calibration_window_s": [_r(x) for x in self.calibration_window_s],
            "walking_span_s": [_r(x) for x in self.walking_span_s],
            "collection": self.collection,
            "pdr": self.pdr,
            "mag_fit": None if self.mag_fit is None else self.mag_fit.to_json(),
            "step_model": None if self.step_model is None else self.step_model.to_json(),
            "step_length": self.step_length.to_json(),
            "declination": self.declination.to_json(),
            "config": self.config.to_json(),
            "step_detail": pdr_steps.to_json(),
        }


@dataclass
class StepsResult:
    """The outcome of :func:`count_steps`: ``steps`` detected over the whole walk, ``truth`` ground-truth steps
    and ``error_pct`` = 100·(steps − truth)/truth when the walk has them, the learning window and the model."""

    steps: int
    truth: int | None
    error_pct: float | None
    calibration_window_s: tuple[float, float]
    step_model: StepModel | None
    detection: Steps
    duration_s: float

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {
            "steps": self.steps,
            "truth": self.truth,
            "error_pct": None if self.error_pct is None else _r(self.error_pct, 2),
            "duration_s": _r(self.duration_s),
            "calibration_window_s": [_r(x) for x in self.calibration_window_s],
            "rate_hz": _r(self.detection.rate_hz, 2),
            "mean_interval_s": _r(self.detection.mean_interval_s),
            "step_model": None if self.step_model is None else self.step_model.to_json(),
            "step_detail": self.detection.to_json(),
        }


# ------------------------------------------------------------------------------------------ the steps


def detector_signal(walk: Walk, config: PdrConfig) -> tuple[FloatArray, FloatArray]:
    """(t_s, |A| m/s²) the step detector runs on: the accelerometer block-averaged to ``acc_rate_hz``."""
    acc = walk.acc if config.acc_rate_hz is None else block_average(walk.acc, config.acc_rate_hz)
    return acc.t_s, magnitude(acc.xyz)


def calibration_window(
    walk: Walk, config: PdrConfig, allow_standing: bool = False
) -> tuple[tuple[float, float], tuple[float, float]]:
    """((t_c0, t_c1), (walk_start, walk_end)) in seconds; :class:`ConfigError` when the window is empty or off
    the walk, :class:`CalibrationError` when nobody walks.

    Without ``calibrate_until_s`` the window ends ``calibrate_fraction`` of the walking time after walking starts,
    or at the last GNSS fix when GNSS is lost before that. Phone handling (:mod:`navpdr.pdr.activity`, e.g. a
    calibration figure-eight) is not walking: the span starts after it. With ``allow_standing`` (a method whose
    every learned estimate has a fallback) a ``calibrate_until_s`` before walking starts is accepted: the window
    is then the :data:`MIN_CALIBRATION_S` seconds of standing before it, in which no step length or walking
    offset can be learned (:func:`standing_window`)."""
    activity = detect_activity(walk.acc)
    span = walking_span(
        walk.acc.t_s, walk.acc.norm, config.walk_std_ms2, exclude=activity.handling(walk.acc.t_s),
        min_run_s=MIN_WALK_RUN_S,
    )  # fmt: skip
    if span is None:
        raise CalibrationError("no walking found: |A| never varies like a gait; is this a walk?")
    w0, w1 = span
    if config.calibrate_until_s is None:
        t1 = w0 + config.calibrate_fraction * (w1 - w0)
        if walk.gnss is not None and len(walk.gnss) and w0 + MIN_CALIBRATION_S < walk.gnss.t_s[-1] < t1:
            t1 = float(walk.gnss.t_s[-1])  # GNSS is lost before the default window ends: PDR takes over there
    else:
        t1 = config.calibrate_until_s
        if t1 > walk.t_end_s:
            raise ConfigError(
                f"--calibrate-until {t1:g} s is outside the walk (it ends at {walk.t_end_s:.1f} s); give less"
            )
        if t1 <= w0 + MIN_CALIBRATION_S and allow_standing and t1 - MIN_CALIBRATION_S >= walk.t_start_s:
            return (t1 - MIN_CALIBRATION_S, t1), (w0, w1)
        if t1 <= w0 + MIN_CALIBRATION_S:
            raise ConfigError(
                f"calibration window is empty: walking starts at {w0:.1f} s, --calibrate-until {t1:g} s leaves less "
                f"than {MIN_CALIBRATION_S:g} s; give a later time"
            )
    if t1 - w0 < MIN_CALIBRATION_S:
        raise CalibrationError(f"the walking part ({w0:.1f}-{w1:.1f} s) is too short to calibrate on")
    return (w0, t1), (w0, w1)


def standing_window(window_s: tuple[float, float], span_s: tuple[float, float]) -> bool:
    """Whether the calibration window ``window_s`` ends before walking (``span_s``) has started (seconds): the
    walker stood through it (see :func:`calibration_window`'s ``allow_standing``)."""
    return window_s[1] <= span_s[0] + MIN_CALIBRATION_S


def learn_and_detect(walk: Walk, config: PdrConfig, window_s: tuple[float, float]) -> tuple[StepModel, StepDetection]:
    """Learn the detector on ``window_s`` and detect steps over the whole walk, less those inside sustained
    phone handling (:meth:`navpdr.pdr.activity.Activity.sustained`)."""
    t, a = detector_signal(walk, config)
    k = (t >= window_s[0]) & (t < window_s[1])
    what = f"calibration window {window_s[0]:.1f}-{window_s[1]:.1f} s"
    model = learn_model(a[k], config.reject_sigma, what)
    det = detect_steps(t, a, model)
    return model, det.select(~detect_activity(walk.acc).sustained(det.t_s))


def count_steps(walk: Walk, config: PdrConfig | None = None) -> StepsResult:
    """Step detection alone (``navpdr steps``): learn on the calibration window (no GNSS needed), count over
    the whole walk, and compare with the walk's ``ref_step`` rows when present."""
    cfg = config or PdrConfig(method="paper")
    window, _ = calibration_window(walk, cfg)
    model, det = learn_and_detect(walk, cfg, window)
    truth = None if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else int(walk.ref_steps_t_s.size)
    err = None if truth is None else 100.0 * (len(det) - truth) / truth
    return StepsResult(len(det), truth, err, window, model, det, walk.duration_s)


# ------------------------------------------------------------------------------------------ the track


def origin_fix(gnss: Positions, t_until_s: float, max_acc_m: float) -> int:
    """Index of the last fix at or before ``t_until_s`` with accuracy <= max_acc_m (unknown = good); if none is
    that good, the last fix before it. :class:`CalibrationError` when there is no fix before it."""
    before = gnss.t_s <= t_until_s
    if not before.any():
        raise CalibrationError(f"no GNSS fix before {t_until_s:.1f} s to start PDR from; calibrate for longer")
    assert gnss.acc_m is not None
    good = before & ~(gnss.acc_m > max_acc_m)
    idx = np.flatnonzero(good if good.any() else before)
    return int(idx[-1])


def track_origin(gnss: Positions, window_s: tuple[float, float], config: PdrConfig) -> int:
    """Index of the GNSS fix the track starts from, per ``config.track_start``.

    ``"calibration_end"``: :func:`origin_fix` at t_c1. ``"walk_start"``: the last fix at or before the start of
    walking t_c0 with accuracy <= ``origin_max_acc_m`` (unknown = good), else the first such fix before t_c1,
    else :func:`origin_fix` at t_c1."""
    t_c0, t_c1 = window_s
    if config.track_start == "walk_start":
        assert gnss.acc_m is not None
        good = ~(gnss.acc_m > config.origin_max_acc_m)
        before = np.flatnonzero(good & (gnss.t_s <= t_c0))
        if before.size:
            return int(before[-1])
        inside = np.flatnonzero(good & (gnss.t_s <= t_c1))
        if inside.size:
            return int(inside[0])
    return origin_fix(gnss, t_c1, config.origin_max_acc_m)


def first_step_after_s(t0_s: float, window_s: tuple[float, float]) -> float:
    """Steps after this time (seconds) are dead-reckoned from the start fix at ``t0_s``: after the fix, and not
    while standing before walking starts (a step detector fires on fidgeting too)."""
    return max(t0_s, window_s[0] - WALK_START_SLACK_S)


def magnetometer_fit(walk: Walk, config: PdrConfig, window_s: tuple[float, float]) -> SphereFit | None:
    """The hard-iron sphere per the config: calibration walk, explicit window, calibration window, or none."""
    assert walk.mag is not None
    cw = config.mag_calibration_walk
    if cw is not None:
        if cw.mag is None or len(cw.mag) == 0:
            raise CalibrationError("the magnetometer calibration walk has no magnetometer samples")
        return fit_sphere(cw.mag.xyz, "calibration walk")
    if config.mag_window_s is not None:
        return fit_stream_window(walk.mag, *config.mag_window_s)
    if config.mag_calibration == "none":
        return None
    return fit_stream_window(walk.mag, *window_s, what="calibration window")


def resolve_declination(config: PdrConfig, lat_deg: float, lon_deg: float, walk: Walk) -> Declination:
    """D (west-positive) at the start point from the configured source."""
    if config.declination == "fixed":
        assert config.declination_west_deg is not None
        return fixed_declination(config.declination_west_deg)
    if config.declination == "gsi":
        assert config.declination_grid is not None
        return load_gsi_grid(config.declination_grid).declination(lat_deg, lon_deg)
    return wmm_declination(lat_deg, lon_deg, walk.start_time)


def step_headings(
    mag: Stream, fit: SphereFit | None, declination_west_deg: float, t_step_s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(heading of each step, azimuth of every magnetometer sample), degrees from true north in [0, 360)."""
    m = mag.xyz if fit is None else fit.apply(mag.xyz)
    az = true_azimuth_deg(magnetic_azimuth_deg(m[:, 0], m[:, 1]), declination_west_deg)
    return heading_before(mag.t_s, az, t_step_s), az


def position_errors(track: Track, ref_t_s: FloatArray, ref_e_m: FloatArray, ref_n_m: FloatArray) -> FloatArray:
    """Horizontal distance (metres) between the track, linearly interpolated in time from (0, 0) at t0, and
    reference east/north positions at ``ref_t_s`` (held at the last step after it)."""
    t = np.concatenate([[track.t0_s], track.t_s])
    en = track.positions_en(include_start=True)
    e = np.interp(ref_t_s, t, en[:, 0])
    n = np.interp(ref_t_s, t, en[:, 1])
    return np.asarray(np.hypot(e - ref_e_m, n - ref_n_m), dtype=np.float64)


def error_summary(err_m: FloatArray) -> dict[str, float]:
    """{final, p50, p95, rmse} of a time-ordered error series, metres."""
    return {
        "final": float(err_m[-1]),
        "p50": float(np.percentile(err_m, 50)),
        "p95": float(np.percentile(err_m, 95)),
        "rmse": float(np.sqrt(np.mean(err_m**2))),
    }


def _rate(s: Stream | None, t0: float, t1: float) -> float:
    if s is None:
        return math.nan
    w = s.window(t0, t1)
    return w.rate_hz if len(w) > 1 else math.nan


def run_paper(walk: Walk, config: PdrConfig) -> PdrResult:
    """The study's PDR method on ``walk`` (see the module docstring)."""
    if walk.mag is None or len(walk.mag) == 0:
        raise CalibrationError("the walk has no magnetometer samples; PDR needs mx, my, mz for heading")
    if walk.gnss is None or len(walk.gnss) < 2:
        raise CalibrationError("the walk has no GNSS fixes; PDR needs GNSS during calibration for step length")
    window, span = calibration_window(walk, config)
    t_c0, t_c1 = window
    model, det = learn_and_detect(walk, config, window)
    cal = det.window(t_c0, t_c1)
    gnss_cal = walk.gnss.window(t_c0, t_c1 + 1e-9)
    wlen = mean_step_length(gnss_cal, cal.mean_interval_s, f"calibration window {t_c0:.1f}-{t_c1:.1f} s")
    fit = magnetometer_fit(walk, config, window)

    i0 = track_origin(walk.gnss, window, config)
    lat0, lon0, t0 = float(walk.gnss.lat_deg[i0]), float(walk.gnss.lon_deg[i0]), float(walk.gnss.t_s[i0])
    assert walk.gnss.acc_m is not None
    frame = LocalFrame(lat0, lon0)
    decl = resolve_declination(config, lat0, lon0, walk)

    pdr = det.window(first_step_after_s(t0, window) + 1e-9, math.inf)
    if len(pdr) == 0:
        raise CalibrationError(f"no steps detected after the start fix at {t0:.1f} s; nothing to dead-reckon")
    heading, _ = step_headings(walk.mag, fit, decl.west_deg, pdr.t_s)
    track = Track.from_steps(
        pdr.t_s, np.full(len(pdr), wlen.step_length_m), heading, frame, t0, float(walk.gnss.acc_m[i0]),
        info={"method": config.method, "declination_west_deg": decl.west_deg}, sensor_gaps_s=walk.sensor_gaps(),
    )  # fmt: skip

    error, reference, ref_path = track_error(walk, track, t_c1)

    t_end = walk.t_end_s
    acc_rate = _rate(walk.acc, t_c0, t_c1)
    truth = None
    if walk.ref_steps_t_s is not None and walk.ref_steps_t_s.size:
        truth = int(((walk.ref_steps_t_s >= t_c0) & (walk.ref_steps_t_s < t_c1)).sum())
    collection = {
        "duration_s": _r(t_c1 - t_c0),
        "steps": len(cal),
        "steps_truth": truth,
        "mean_acc_ms2": _r(model.avg_ms2),
        "acc_rate_hz": _r(acc_rate, 1),
        "detector_rate_hz": _r(det.rate_hz, 1),
        "max_mean_ms2": _r(model.max_mean_ms2, 2),
        "max_std_ms2": _r(model.max_std_ms2, 2),
        "min_mean_ms2": _r(model.min_mean_ms2, 2),
        "min_std_ms2": _r(model.min_std_ms2, 2),
        "gnss_path_m": _r(wlen.path_m, 1),
        "speed_mps": _r(wlen.speed_mps, 2),
        "step_interval_s": _r(wlen.step_interval_s, 3),
        "step_length_m": _r(wlen.step_length_m, 3),
    }
    pdr_table = {
        "duration_s": _r(t_end - t0),
        "start_t_s": _r(t0),
        "start_lat": round(lat0, 6),
        "start_lon": round(lon0, 6),
        "start_acc_m": _r(float(walk.gnss.acc_m[i0]), 1),
        "declination_west_deg": _r(decl.west_deg, 2),
        "declination_source": f"{decl.source} {decl.detail}".strip(),
        "acc_rate_hz": _r(_rate(walk.acc, t0, t_end + 1), 1),
        "mag_rate_hz": _r(_rate(walk.mag, t0, t_end + 1), 1),
        "steps": len(track),
        "distance_m": _r(track.distance_m, 1),
        "final_error_m": None if error is None else _r(error["final"], 2),
    }
    return PdrResult(
        track, config, window, span, fit, model, det, len(cal), wlen, decl, collection, pdr_table, error, reference,
        ref_path,
    )  # fmt: skip


def track_error(walk: Walk, track: Track, t_until_s: float) -> tuple[dict[str, float] | None, str | None, float | None]:
    """(error summary in metres, reference kind, reference path length m) of ``track``: against the walk's ground
    truth (``ref``) after the track's start when it has it, else against GNSS after ``t_until_s`` (the end of the
    calibration window); (None, None, None) without either."""
    t0 = track.t0_s
    ref: Positions | None = None
    reference = None
    if walk.ref is not None and (walk.ref.t_s > t0).any():
        ref, reference = walk.ref.window(t0 + 1e-9, math.inf), "ref"
    elif walk.gnss is not None and (walk.gnss.t_s > t_until_s).any():
        ref, reference = walk.gnss.window(t_until_s + 1e-9, math.inf), "gnss"
    if ref is None or not len(ref):
        return None, None, None
    re_m, rn_m = track.frame.to_enu(ref.lat_deg, ref.lon_deg)
    return error_summary(position_errors(track, ref.t_s, re_m, rn_m)), reference, path_length_m(ref)[0]


#: Registered PDR methods: name -> function(walk, config) -> PdrResult.
METHODS: dict[str, Callable[[Walk, PdrConfig], PdrResult]] = {"paper": run_paper}


def _discover(name: str) -> bool:
    """Import ``navpdr.pdr.<name>`` (a method module registers itself on import); True when ``name`` is now known."""
    if not name.isidentifier():
        return False
    try:
        importlib.import_module(f"navpdr.pdr.{name}")
    except ImportError:
        return False
    return name in METHODS


def register_method(name: str, fn: Callable[[Walk, PdrConfig], PdrResult]) -> None:
    """Make ``fn`` selectable as ``PdrConfig(method=name)`` (for methods beyond the paper)."""
    METHODS[name] = fn


def declared_mag_window(walk: Walk) -> tuple[float, float] | None:
    """The magnetometer calibration window a walk declares in its ``mag_calibration_s: START:END`` metadata
    (seconds; e.g. a figure-eight recorded before walking), or None. :class:`ConfigError` when malformed."""
    raw = walk.meta.get("mag_calibration_s", "").strip()
    if not raw:
        return None
    a, sep, b = raw.partition(":")
    try:
        window = (float(a), float(b))
    except ValueError:
        window = (math.nan, math.nan)
    if not sep or not (math.isfinite(window[0]) and math.isfinite(window[1]) and window[1] > window[0] >= 0):
        raise ConfigError(f"walk metadata mag_calibration_s must be START:END seconds, got {raw!r}")
    return window


def run(walk: Walk, config: PdrConfig | None = None) -> PdrResult:
    """Dead-reckon ``walk`` with ``config`` (default: ``PdrConfig()``, the fusion method, as ``navpdr track``).

    When the config names no magnetometer calibration of its own (no window, no calibration walk, mode
    ``"window"``) and the walk declares one in its metadata (``mag_calibration_s``), that window is used; without
    one, a rotation found in the recording (:func:`navpdr.pdr.activity.detect_activity`, e.g. an undeclared
    figure-eight) is. A refused fit on it falls back as any refused window does.
    """
    cfg = config or PdrConfig()
    declared = declared_mag_window(walk) or detect_activity(walk.acc).rotation_s
    if (
        declared is not None
        and cfg.mag_window_s is None
        and cfg.mag_calibration_walk is None
        and cfg.mag_calibration == "window"
    ):
        cfg = replace(cfg, mag_window_s=declared)
    return METHODS[cfg.method](walk, cfg)
