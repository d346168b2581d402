"""Step length per step: constant, Weinberg, Kim and linear step-frequency models fitted to GNSS.

Per step k (the interval from the previous step to step k; the first step uses the median interval):

* ``constant``  L = c (the study's mean step length, for comparison);
* ``weinberg``  L = K·(a_max − a_min)^(1/4), a the band-passed |a| (m/s²) over the step (Weinberg 2002);
* ``kim``       L = K·(mean |a|)^(1/3), mean of the band-passed |a| over the step (Kim et al. 2004);
* ``linear``    L = α + β·f, f = 1/interval the step frequency in Hz.

Fitting: the calibration window is cut into segments of about ``segment_s`` seconds; each segment's GNSS
distance D_s (path length of the GNSS track smoothed over 3 s and sampled at 1 Hz, metres) must equal the
sum of its predicted step lengths. The free parameters come from linear least squares over segments. The
model used is the one with the smallest leave-one-segment-out RMS error (metres per segment); with no model
left out on a segment (the steps fall in as few segments as a model has parameters) none is determined. A linear fit
whose slope |β| exceeds :data:`MAX_LINEAR_SLOPE_M_PER_HZ` is not a candidate: it is fitted to GNSS noise over a
narrow cadence range (a 48-s window gave β = −12 m/Hz, steps swinging over 0.2–1.5 m), not to a gait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

from navpdr.errors import CalibrationError
from navpdr.geo import LocalFrame
from navpdr.walk import Positions

FloatArray = npt.NDArray[np.float64]

MODELS: tuple[str, ...] = ("constant", "weinberg", "kim", "linear")
#: Calibration segment length, seconds.
SEGMENT_S = 10.0
#: Largest accepted slope of the linear model, m per Hz: published fits are 0.2–0.5 m/Hz and walking at a
#: constant speed gives −v/f² ≈ −0.45 m/Hz; real walks fitted up to −1.9 m/Hz and gained from it (their
#: detectors' missed and extra steps make interval a proxy for distance), so 2.5: a 0.1-Hz cadence change may
#: move a step by 25 cm, not by a metre.
MAX_LINEAR_SLOPE_M_PER_HZ = 2.5
#: Predicted step lengths are clipped to this physical range, metres.
STEP_RANGE_M = (0.2, 1.5)


@dataclass
class StepFeatures:
    """Per-step features: ``t_s`` step times (s), ``interval_s``, ``freq_hz``, ``range_ms2`` (max − min of the
    band-passed |a|), ``mean_abs_ms2`` (mean |band-passed |a||)."""

    t_s: FloatArray
    interval_s: FloatArray
    freq_hz: FloatArray
    range_ms2: FloatArray
    mean_abs_ms2: FloatArray


def step_features(t_steps_s: npt.ArrayLike, t_sig_s: npt.ArrayLike, x_ms2: npt.ArrayLike) -> StepFeatures:
    """Features of each step from the detector's band-passed magnitude ``x_ms2`` at uniform times ``t_sig_s``."""
    ts = np.asarray(t_steps_s, dtype=np.float64)
    t = np.asarray(t_sig_s, dtype=np.float64)
    x = np.asarray(x_ms2, dtype=np.float64)
    k = ts.size
    if k == 0:
        z = np.zeros(0)
        return StepFeatures(z, z, z, z, z)
    iv = np.diff(ts)
    med = float(np.median(iv)) if iv.size else 0.5
    iv = np.concatenate([[med], np.minimum(iv, 2.0 * med if med > 0 else 2.0)])
    # step k spans [t_k − interval_k, t_k]; the starts are non-decreasing, so one reduceat per statistic does
    # all steps (each runs to the next start; the last one to the end of the last step)
    start = np.minimum(np.searchsorted(t, ts - iv), t.size - 1)
    end = min(int(np.searchsorted(t, ts[-1])), t.size)
    bounds = np.concatenate([start, [max(end, int(start[-1]) + 1)]])
    xx = np.concatenate([x, [0.0]])
    mx = np.maximum.reduceat(xx, bounds)[:-1]
    mn = np.minimum.reduceat(xx, bounds)[:-1]
    cs = np.concatenate([[0.0], np.cumsum(np.abs(x))])
    count = np.maximum(np.diff(bounds), 1)
    mean_abs = (cs[np.minimum(bounds[1:], t.size)] - cs[bounds[:-1]]) / count
    return StepFeatures(ts, iv, 1.0 / iv, np.asarray(mx - mn, dtype=np.float64), np.asarray(mean_abs, dtype=np.float64))


def _design(name: str, f: StepFeatures) -> FloatArray:
    """Per-step regressors (K, p) so that L = regressors · params."""
    if name == "constant":
        return np.ones((f.t_s.size, 1))
    if name == "weinberg":
        return np.asarray(np.clip(f.range_ms2, 0, None) ** 0.25, dtype=np.float64)[:, None]
    if name == "kim":
        return np.asarray(np.clip(f.mean_abs_ms2, 0, None) ** (1 / 3), dtype=np.float64)[:, None]
    if name == "linear":
        return np.column_stack([np.ones(f.t_s.size), f.freq_hz])
    raise CalibrationError(f"unknown step-length model {name!r}; choose one of {', '.join(MODELS)}")


@dataclass
class StepLengthModel:
    """A fitted step-length model: ``name``, ``params``, ``cv_rmse_m`` its leave-one-out error per segment,
    ``all_cv_rmse_m`` every candidate's, ``segments`` used, ``fit_rmse_m`` in-sample, ``fitted_range_m`` the
    (lowest, highest) step length it gave on the calibration steps (metres; predictions are held inside it),
    ``rejected`` the candidates fitted but refused (name → reason)."""

    name: str
    params: FloatArray
    cv_rmse_m: float
    all_cv_rmse_m: dict[str, float]
    segments: int
    fit_rmse_m: float
    fitted_range_m: tuple[float, float] = STEP_RANGE_M
    rejected: dict[str, str] = field(default_factory=dict)

    def predict(self, f: StepFeatures) -> FloatArray:
        """Step length of each step, metres: clipped to the physical range and to the range the model gave on the
        calibration steps — a model fitted on a few segments of nearly constant cadence or intensity must not
        extrapolate (a linear step-frequency fit of 48 s gave 1.24-m steps for 0.8-m ones at a slower cadence)."""
        lo, hi = max(self.fitted_range_m[0], STEP_RANGE_M[0]), min(self.fitted_range_m[1], STEP_RANGE_M[1])
        return np.asarray(np.clip(_design(self.name, f) @ self.params, lo, hi), dtype=np.float64)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "model": self.name,
            "params": [float(p) for p in self.params],
            "cv_rmse_m": round(self.cv_rmse_m, 3) if math.isfinite(self.cv_rmse_m) else None,
            "all_cv_rmse_m": {k: (round(v, 3) if math.isfinite(v) else None) for k, v in self.all_cv_rmse_m.items()},
            "segments": self.segments,
            "fit_rmse_m": round(self.fit_rmse_m, 3) if math.isfinite(self.fit_rmse_m) else None,
            "fitted_range_m": [round(v, 3) for v in self.fitted_range_m],
            "rejected": dict(self.rejected),
        }


#: Step length used when the walk cannot determine one (no walking or too little GNSS in the calibration
#: window), metres: the middle of adult walking step lengths.
DEFAULT_STEP_LENGTH_M = 0.70


def default_step_model(step_length_m: float = DEFAULT_STEP_LENGTH_M) -> StepLengthModel:
    """A constant step length of ``step_length_m`` metres, not fitted (the fallback when no fit is determined)."""
    nan = math.nan
    return StepLengthModel("constant", np.array([step_length_m]), nan, {}, 0, nan, (step_length_m, step_length_m),
                           {"fit": "not determined"})  # fmt: skip


def gnss_segment_distances(gnss: Positions, edges_s: FloatArray, frame: LocalFrame) -> FloatArray:
    """GNSS path length (m) within each [edges[i], edges[i+1]): 3-s moving average in ENU, sampled at 1 Hz."""
    e, n = frame.to_enu(gnss.lat_deg, gnss.lon_deg)
    t = gnss.t_s
    if t.size < 2:
        raise CalibrationError("fewer than two GNSS fixes in the calibration window; cannot fit step length")
    tg = np.arange(edges_s[0], edges_s[-1] + 1e-9, 1.0)
    at = np.interp(edges_s, tg, _arc_length(np.interp(tg, t, e), np.interp(tg, t, n)))
    return np.asarray(np.diff(at), dtype=np.float64)


#: Largest GNSS delay searched, seconds (a phone's position filter plus its reporting lag).
MAX_GNSS_DELAY_S = 25.0
#: A delay is used only when it explains the GNSS path this much better than none (RMS residual ratio): a GNSS
#: error correlated over tens of seconds also makes some delay fit a little better (on the project's evaluation
#: set a 0.8 ratio took 4-5 s "delays" that cost kusatsu 0.7 m of p95; the stress set's low-passed GNSS gives
#: ratios of 0.2-0.35).
MIN_DELAY_GAIN = 0.5


#: Largest position-filter time constant searched, seconds (a first-order low-pass of the receiver's track).
MAX_GNSS_SMOOTHING_S = 25.0


@dataclass(frozen=True)
class GnssDelay:
    """How the GNSS track follows the steps: ``delay_s`` behind them (0 when not determined) and, beyond a plain
    delay, a first-order low-pass of time constant ``smoothing_s`` (0: none); the RMS residuals (metres) of
    the cumulative path against the cumulative steps with the model, with none, and with the best plain delay;
    ``used``."""

    delay_s: float
    residual_m: float
    residual_none_m: float
    used: bool
    smoothing_s: float = 0.0
    residual_delay_m: float = math.nan
    fitted_delay_s: float = 0.0
    onset_residual_m: float = math.nan
    onset_residual_none_m: float = math.nan
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        """JSON-ready summary: the model, its residuals, and the onset test of the best plain delay
        (``fitted_delay_s``, the RMS misfits over its first seconds of walking with and without it, and the
        ``reason`` when it is not used)."""
        out: dict[str, Any] = {"delay_s": self.delay_s, "residual_m": round(self.residual_m, 2),
                               "residual_none_m": round(self.residual_none_m, 2), "used": self.used}  # fmt: skip
        if self.smoothing_s > 0:
            out |= {"smoothing_s": self.smoothing_s, "residual_delay_m": round(self.residual_delay_m, 2)}
        if self.fitted_delay_s > 0:
            out |= {"fitted_delay_s": self.fitted_delay_s, "onset_residual_m": _rounded(self.onset_residual_m),
                    "onset_residual_none_m": _rounded(self.onset_residual_none_m)}  # fmt: skip
        if self.reason:
            out["reason"] = self.reason
        return out

    def undo(self, gnss: Positions, frame: LocalFrame) -> Positions:
        """``gnss`` as the walker was: moved ``delay_s`` earlier and, with a low-pass, unfiltered (x = y + τ·dy/dt
        in the ``frame``'s metres, the exact inverse of a first-order low-pass of time constant τ)."""
        moved = delayed(gnss, self.delay_s)
        if self.smoothing_s <= 0 or len(moved) < 3:
            return moved
        e, n = frame.to_enu(moved.lat_deg, moved.lon_deg)
        e = e + self.smoothing_s * np.gradient(e, moved.t_s)
        n = n + self.smoothing_s * np.gradient(n, moved.t_s)
        lat, lon = frame.to_latlon(e, n)
        return Positions(moved.t_s, lat, lon, moved.acc_m, moved.name)


def _rounded(x: float) -> float | None:
    """``x`` to 2 decimals for JSON, None for NaN."""
    return None if math.isnan(x) else round(x, 2)


def _low_passed(x: FloatArray, tau_s: float, dt_s: float) -> FloatArray:
    """A first-order low-pass (time constant ``tau_s``) along the last axis of ``x`` sampled every ``dt_s``,
    from rest: y[k] = a·y[k−1] + (1 − a)·x[k], a = exp(−dt/τ)."""
    if tau_s <= 0:
        return x
    a = math.exp(-dt_s / tau_s)
    return np.asarray(signal.lfilter([1.0 - a], [1.0, -a], x, axis=-1), dtype=np.float64)


def _arc_length(e: FloatArray, n: FloatArray) -> FloatArray:
    """Cumulative path (metres, 0 at the first sample) along the last axis of 1-s samples ``e``, ``n`` (1-D, or
    one row per model), each first 3-point smoothed with its ends kept, against the fixes' epoch-to-epoch noise."""
    if e.ndim == 2:
        return np.array([_arc_length(a, b) for a, b in zip(e, n, strict=True)]).reshape(e.shape)
    if e.size >= 3:
        k = np.ones(3) / 3
        e = np.concatenate([e[:1], np.convolve(e, k, mode="valid"), e[-1:]])
        n = np.concatenate([n[:1], np.convolve(n, k, mode="valid"), n[-1:]])
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(e), np.diff(n)))])


def _low_passed_path(counted: FloatArray, track: tuple[FloatArray, FloatArray] | None, tau_s: float) -> FloatArray:
    """The model path with a low-pass of ``tau_s`` on 1-s samples: of the step count ``counted`` without a
    ``track``, else the arc length of the low-passed unit-step track (east, north)."""
    if track is None:
        return _low_passed(counted, tau_s, 1.0)
    return _arc_length(_low_passed(track[0], tau_s, 1.0), _low_passed(track[1], tau_s, 1.0))


def gnss_delay_s(
    step_t_s: FloatArray,
    gnss: Positions,
    window_s: tuple[float, float],
    frame: LocalFrame,
    step_heading_deg: FloatArray | None = None,
) -> GnssDelay:
    """How the GNSS track follows the steps over the calibration window: a delay d (seconds) and, when it
    explains the path much better, a first-order low-pass τ (seconds) of the receiver's position filter.

    A plain reporting lag shifts the track: the GNSS path walked since the window started, P(t), is the steps'
    distance d seconds earlier, L·N(t − d), with N the steps counted since the start and L the step length. A
    position filter also smooths it: P(t) = L·LP_τ[N(· − d)](t), which starts slower than the steps from a
    standing start (a plain delay fitted to it leaves the step length short by about τ / window). Both curves
    start at 0 where walking starts, so the onset of walking (and any pause) pins d and τ. d is searched on a
    0.5-s grid up to :data:`MAX_GNSS_DELAY_S` and τ on a 1-s grid up to :data:`MAX_GNSS_SMOOTHING_S`, with L
    fitted for each. A delay is used only when its RMS residual is below :data:`MIN_DELAY_GAIN` × that of no
    delay, and a low-pass only when it is below that × the better of no delay and the best plain delay (the
    simpler model is each one's fallback).

    With ``step_heading_deg`` (each step's heading, degrees from north; any constant offset does not matter) the
    model is the path of the steps' own track rather than their count: P(t) = L·|LP_τ[X(· − d)]|(t), the arc
    length of the low-passed unit-step track X = Σ (sin ψ, cos ψ), sampled and 3-point smoothed as the fixes are.
    A low-pass cuts the corners of a winding path, which a low-pass of the count cannot show (a hill walk of
    68 m that GNSS low-passed at τ ≈ 6 s shows as 42 m); on a straight the two models are the same. Both model
    families are fitted and the one whose chosen model leaves the smaller residual is kept: headings that are
    wrong in the window (a phone being pocketed) make the track's path the worse explanation."""
    t0, t1 = window_s
    g = gnss.window(t0 - 2.0, t1 + 1e-9)
    t = np.arange(t0, t1, 1.0)
    if len(g) < 5 or t.size < 10:
        return GnssDelay(0.0, math.nan, math.nan, False)
    seen = slice(int(np.searchsorted(t, g.t_s[0])), int(np.searchsorted(t, g.t_s[-1], side="right")))
    if seen.stop - seen.start < 10:
        return GnssDelay(0.0, math.nan, math.nan, False)
    e, n = frame.to_enu(g.lat_deg, g.lon_deg)
    path = _arc_length(np.interp(t, g.t_s, e), np.interp(t, g.t_s, n))
    steps = np.asarray(step_t_s, dtype=np.float64)
    inside = (steps >= t0) & (steps < t1)
    delays = np.arange(0.0, MAX_GNSS_DELAY_S + 1e-9, 0.5)
    taken = np.searchsorted(steps[inside], t[None, :] - delays[:, None])  # steps taken by t − d, (delay, t)
    on_count = _fit_lag(path, taken.astype(np.float64), None, delays, seen)
    if step_heading_deg is None:
        return on_count
    psi = np.radians(np.asarray(step_heading_deg, dtype=np.float64)[inside])
    track = (np.concatenate([[0.0], np.cumsum(np.sin(psi))])[taken],
             np.concatenate([[0.0], np.cumsum(np.cos(psi))])[taken])  # fmt: skip
    on_track = _fit_lag(path, _arc_length(*track), track, delays, seen)
    return on_track if on_track.residual_m < on_count.residual_m else on_count


def _fit_lag(
    path: FloatArray,
    counted: FloatArray,
    track: tuple[FloatArray, FloatArray] | None,
    delays: FloatArray,
    seen: slice,
) -> GnssDelay:
    """:func:`gnss_delay_s`'s fit of one model family to the GNSS ``path`` (metres on the 1-s grid): the steps'
    path at t − d, ``counted`` (delay, t), and, for the low-pass, their count (``track`` None) or unit-step
    ``track`` low-passed; both compared over the grid samples the fixes span, ``seen``, from its first."""
    walked = path[seen] - path[seen.start]

    def misfits(model: FloatArray) -> FloatArray:
        """Each model row's misfit (metres, per sample) with its step length fitted; NaN where it has no steps."""
        model = model[:, seen] - model[:, seen.start, None]
        den = np.einsum("ij,ij->i", model, model)
        length = model @ walked / np.where(den > 0, den, 1.0)
        return np.where(den[:, None] > 0, walked[None, :] - length[:, None] * model, math.nan)

    def residuals(model: FloatArray) -> FloatArray:
        res = np.sqrt(np.mean(misfits(model) ** 2, axis=1))
        return np.asarray(np.where(np.isnan(res), math.inf, res), dtype=np.float64)

    plain = misfits(counted)
    res = residuals(counted)  # plain delays
    best = int(np.argmin(res))
    none = float(res[0])
    if not math.isfinite(none):  # no steps while the fixes run: only steps before them, delayed, could be seen
        return GnssDelay(0.0, float(res[best]), none, False)
    onset = _onset_residuals(plain[[0, best]], float(delays[best]), seen.start == 0)
    gained = bool(best > 0 and res[best] < MIN_DELAY_GAIN * none)
    pinned = bool(onset[1] < MIN_DELAY_GAIN * onset[0])
    reason = "" if not gained or pinned else _UNPINNED if seen.start == 0 else _ONSET_UNSEEN
    used = gained and pinned
    simpler = GnssDelay(float(delays[best]) if used else 0.0, float(res[best]), none, used,
                        fitted_delay_s=float(delays[best]), onset_residual_m=onset[1],
                        onset_residual_none_m=onset[0], reason=reason)  # fmt: skip
    taus = np.arange(1.0, MAX_GNSS_SMOOTHING_S + 1e-9, 1.0)
    lp = np.array([residuals(_low_passed_path(counted, track, float(tau))) for tau in taus])  # (tau, delay)
    i, j = np.unravel_index(int(np.argmin(lp)), lp.shape)
    if not lp[i, j] < MIN_DELAY_GAIN * min(none, float(res[best])):
        return simpler
    return replace(simpler, delay_s=float(delays[j]), residual_m=float(lp[i, j]), used=True,
                   smoothing_s=float(taus[i]), residual_delay_m=float(res[best]), reason="")  # fmt: skip


_UNPINNED = "the walking onset does not pin the delay (the fixes move while the delayed steps do not)"
_ONSET_UNSEEN = "the fixes start after the walking onset: nothing pins a delay"


def _onset_residuals(misfit: FloatArray, delay_s: float, onset_seen: bool) -> tuple[float, float]:
    """(RMS misfit without a delay, with ``delay_s``), metres, over the first ``delay_s`` seconds of walking
    (the grid samples 1..⌈d⌉ of the two rows of ``misfit``): where a receiver's lag holds its fixes still
    while the steps already count. NaN when the fixes do not see the onset or there is no delay."""
    k = math.ceil(delay_s)
    if not onset_seen or k < 1 or misfit.shape[1] <= k:
        return math.nan, math.nan
    rms = np.sqrt(np.mean(misfit[:, 1 : k + 1] ** 2, axis=1))
    return float(rms[0]), float(rms[1])


def delayed(gnss: Positions, delay_s: float) -> Positions:
    """``gnss`` with its times moved ``delay_s`` seconds earlier (undoing a lag of that much)."""
    return Positions(gnss.t_s - delay_s, gnss.lat_deg, gnss.lon_deg, gnss.acc_m, gnss.name)


def _span_of_fixes(gnss: Positions, window_s: tuple[float, float]) -> tuple[float, float]:
    """``window_s`` (seconds) narrowed to the times of the first and last fix of ``gnss`` within 2 s of it."""
    t0, t1 = window_s
    g = gnss.window(t0 - 2.0, t1 + 2.0)
    if len(g) < 2:
        return t0, t1
    return max(t0, float(g.t_s[0])), min(t1, float(g.t_s[-1]))


def fit_step_length(
    features: StepFeatures,
    gnss: Positions,
    window_s: tuple[float, float],
    frame: LocalFrame,
    models: tuple[str, ...] = MODELS,
    segment_s: float = SEGMENT_S,
) -> StepLengthModel:
    """Fit every model in ``models`` on the steps inside ``window_s`` against GNSS, keep the best by LOO-CV.

    The window is first narrowed to the span of the fixes in it: before the first fix (a dropout over the start
    of walking) there is no GNSS path to measure the steps by, only the first fix held still."""
    t0, t1 = _span_of_fixes(gnss, window_s)
    nseg = max(1, round((t1 - t0) / segment_s))
    edges = np.linspace(t0, t1, nseg + 1)
    dist = gnss_segment_distances(gnss.window(t0 - 2.0, t1 + 2.0), edges, frame)
    sel = (features.t_s >= t0) & (features.t_s < t1)
    if sel.sum() < 5:
        raise CalibrationError(f"only {int(sel.sum())} steps in the calibration window; cannot fit step length")
    seg_of = np.clip(np.searchsorted(edges, features.t_s[sel], side="right") - 1, 0, nseg - 1)
    fsel = StepFeatures(
        *(getattr(features, n)[sel] for n in ("t_s", "interval_s", "freq_hz", "range_ms2", "mean_abs_ms2"))
    )
    results: dict[str, tuple[FloatArray, float, float]] = {}
    rejected: dict[str, str] = {}
    for name in models:
        x = _design(name, fsel)
        xs = np.zeros((nseg, x.shape[1]))
        np.add.at(xs, seg_of, x)
        keep = xs[:, 0] != 0 if name != "linear" else xs[:, 0] > 0
        xs_k, d_k = xs[keep], dist[keep]
        if xs_k.shape[0] < x.shape[1]:
            continue
        params = np.asarray(np.linalg.lstsq(xs_k, d_k, rcond=None)[0], dtype=np.float64)
        if name == "linear" and abs(float(params[1])) > MAX_LINEAR_SLOPE_M_PER_HZ:
            rejected[name] = f"slope {float(params[1]):+.2f} m/Hz beyond ±{MAX_LINEAR_SLOPE_M_PER_HZ:g}"
            continue
        fit_rmse = float(np.sqrt(np.mean((xs_k @ params - d_k) ** 2)))
        if xs_k.shape[0] <= x.shape[1]:
            cv = math.inf
        else:
            errs = []
            for i in range(xs_k.shape[0]):  # leave-one-segment-out; a handful of segments
                m = np.arange(xs_k.shape[0]) != i
                p = np.linalg.lstsq(xs_k[m], d_k[m], rcond=None)[0]
                errs.append(float(xs_k[i] @ p - d_k[i]))
            cv = float(np.sqrt(np.mean(np.square(errs))))
        results[name] = (params, cv, fit_rmse)
    if not results:
        raise CalibrationError("the calibration window has too few segments with steps to fit a step-length model")
    best = min(results, key=lambda k: results[k][1] if math.isfinite(results[k][1]) else results[k][2] + 1e9)
    params, cv, fit_rmse = results[best]
    if not math.isfinite(cv):  # a model fitted on as many segments as it has parameters is not checked by any
        raise CalibrationError("the steps of the calibration window fall in too few segments to cross-validate a "
                               "step-length model")  # fmt: skip
    fitted = np.clip(_design(best, fsel) @ params, *STEP_RANGE_M)
    return StepLengthModel(
        best, params, cv, {k: v[1] for k, v in results.items()}, nseg, fit_rmse,
        (float(fitted.min()), float(fitted.max())), rejected,
    )  # fmt: skip
