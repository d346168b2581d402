"""The study's step detector: |A| mean crossings, extrema between crossings, mean ± 3σ ranges, min→max steps.

Signal: A = √(Ax² + Ay² + Az²) in m/s² (accelerometer including gravity). With Avg the mean of A over the
learning (calibration) window:

* a *minimum* is the lowest A between a downward crossing (A(i) > Avg > A(i+1)) and the next upward
  crossing (A(j) < Avg < A(j+1)), taken over samples i..j+1; a *maximum* the highest A between an upward
  crossing and the next downward one;
* learning: the mean and σ of the maxima and of the minima; extrema outside mean ± 3σ are rejected (one pass);
  the surviving ones give the learned ranges [mean − 3σ, mean + 3σ];
* counting: extrema outside their learned range are not extrema; a step counts only when a (valid) minimum is
  followed by a (valid) maximum.

Interpretations (the slides leave these open):

* a sample exactly equal to Avg counts as *below* it (crossings are sign changes of A − Avg > 0);
* σ is the population standard deviation, the ± 3σ rejection is a single pass;
* the counter uses the Avg learned on the calibration window (a real-time counter cannot know the later mean);
* a step is *detected* when its maximum is confirmed, i.e. at the first sample at/below Avg after the maximum
  (the closing downward crossing) — that is the sample i_k whose preceding azimuth gives the heading;
* the study's accelerometer ran at ~10.5 Hz; the detector works on samples, so by default the accelerometer is
  block-averaged to ``DEFAULT_RATE_HZ`` first (each axis, then |A|), reproducing the study's sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import CalibrationError
from navpdr.walk import Stream

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: The study's accelerometer rate (10.5 Hz on its slide), the default rate the detector runs at.
DEFAULT_RATE_HZ = 10.0
#: Half-width (in σ) of the learned extrema ranges.
REJECT_SIGMA = 3.0
#: Walking = moving standard deviation of |A| (over WALK_WINDOW_S) above this, m/s².
WALK_STD_MS2 = 0.6
WALK_WINDOW_S = 1.0


def magnitude(acc_xyz: npt.ArrayLike) -> FloatArray:
    """|A| = √(Ax² + Ay² + Az²) of (n, 3) accelerometer samples, m/s²."""
    a = np.asarray(acc_xyz, dtype=np.float64).reshape(-1, 3)
    return np.asarray(np.sqrt(np.einsum("ij,ij->i", a, a)), dtype=np.float64)


def block_average(acc: Stream, rate_hz: float) -> Stream:
    """The stream averaged over consecutive blocks of 1/rate_hz seconds (each axis), stamped at block centres.

    Mimics a sensor read at ``rate_hz``; empty blocks (gaps) are dropped. A stream already at or below
    ``rate_hz`` is returned unchanged.
    """
    if not rate_hz > 0:
        raise CalibrationError(f"accelerometer rate must be positive, got {rate_hz} Hz")
    if len(acc) < 2 or not acc.rate_hz > rate_hz * 1.05:
        return acc
    dt = 1.0 / rate_hz
    b = np.floor((acc.t_s - acc.t_s[0]) / dt).astype(np.int64)
    n = int(b[-1]) + 1
    cnt = np.bincount(b, minlength=n).astype(np.float64)
    sums = np.stack([np.bincount(b, weights=acc.xyz[:, k], minlength=n) for k in range(3)], axis=1)
    keep = cnt > 0
    t = acc.t_s[0] + (np.arange(n)[keep] + 0.5) * dt
    return Stream(t, sums[keep] / cnt[keep, None], acc.name)


def moving_std(t_s: npt.ArrayLike, a: npt.ArrayLike, window_s: float) -> FloatArray:
    """Standard deviation of ``a`` over the samples within ± window_s/2 of each sample time (vectorised)."""
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(a, dtype=np.float64)
    lo = np.searchsorted(t, t - window_s / 2, side="left")
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    n = (hi - lo).astype(np.float64)
    mean = (c1[hi] - c1[lo]) / n
    var = np.maximum((c2[hi] - c2[lo]) / n - mean**2, 0.0)
    return np.asarray(np.sqrt(var), dtype=np.float64)


def walking_span(
    t_s: npt.ArrayLike,
    a: npt.ArrayLike,
    std_ms2: float = WALK_STD_MS2,
    window_s: float = WALK_WINDOW_S,
    exclude: npt.ArrayLike | None = None,
    min_run_s: float = 0.0,
) -> tuple[float, float] | None:
    """(first, last) time in seconds where the moving σ of |A| exceeds ``std_ms2``; None when it never does.

    ``exclude`` (bool per sample) marks samples that are not walking whatever |A| does, e.g. phone handling
    (:mod:`navpdr.pdr.activity`): a calibration figure-eight shakes |A| as much as a gait. With ``min_run_s``
    the span runs from the first to the last run of moving samples that lasts at least that long (seconds):
    the second of lifting the phone before a calibration figure-eight is not a walk; when no run is that long,
    from the first to the last moving sample.

    Not part of the study: used only to place the default calibration window on the walking part of a
    recording (e.g. ETH's walk starts after ~196 s of standing).
    """
    t = np.asarray(t_s, dtype=np.float64)
    moving = moving_std(t, a, window_s) > std_ms2
    if exclude is not None:
        moving &= ~np.asarray(exclude, dtype=bool)
    if not moving.any():
        return None
    idx = np.flatnonzero(moving)
    if min_run_s > 0:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(np.int8), [0]])))
        starts, ends = edges[::2], edges[1::2] - 1  # inclusive sample indices of each run
        long = t[ends] - t[starts] >= min_run_s
        if long.any():
            return float(t[starts[long][0]]), float(t[ends[long][-1]])
    return float(t[idx[0]]), float(t[idx[-1]])


def mean_crossings(a: npt.ArrayLike, avg: float) -> tuple[IntArray, BoolArray]:
    """Crossings of Avg: indices i where A changes side between samples i and i+1, and whether it goes down.

    Down: A(i) > Avg >= A(i+1); up: A(i) <= Avg < A(i+1). Crossings alternate down/up by construction.
    """
    above = np.asarray(a, dtype=np.float64) > avg
    step = np.diff(above.astype(np.int8))
    idx = np.flatnonzero(step).astype(np.int64)
    return idx, step[idx] < 0


@dataclass(frozen=True, eq=False)
class Extrema:
    """Extrema between consecutive mean crossings, in time order.

    ``idx`` sample index of each extremum, ``value_ms2`` its |A|, ``is_max`` maximum (True) or minimum,
    ``close_idx`` the first sample past the crossing that closes it (when a real-time counter knows it).
    """

    idx: IntArray
    value_ms2: FloatArray
    is_max: BoolArray
    close_idx: IntArray

    def __len__(self) -> int:
        return int(self.idx.size)

    def select(self, mask: BoolArray) -> Extrema:
        """The extrema where ``mask`` is True."""
        return Extrema(self.idx[mask], self.value_ms2[mask], self.is_max[mask], self.close_idx[mask])


def find_extrema(a: npt.ArrayLike, avg: float) -> Extrema:
    """Minimum/maximum of A between each pair of consecutive crossings of ``avg`` (vectorised via reduceat).

    A segment from crossing c_m to c_{m+1} covers samples c_m+1 .. c_{m+1} (the study's (i, j+1) range less
    its end points, which lie on the other side of Avg); a segment opened by a downward crossing holds a
    minimum, one opened by an upward crossing a maximum. The open segments before the first and after the
    last crossing are dropped.
    """
    x = np.asarray(a, dtype=np.float64)
    cross, down = mean_crossings(x, avg)
    empty_i = np.zeros(0, dtype=np.int64)
    if cross.size < 2:
        return Extrema(empty_i, np.zeros(0), np.zeros(0, dtype=bool), empty_i)
    starts = cross + 1  # first sample of each segment
    ends = cross[1:] + 1  # one past the last sample of each closed segment
    seg_max = np.maximum.reduceat(x, starts)[:-1]
    seg_min = np.minimum.reduceat(x, starts)[:-1]
    is_max = ~down[:-1]
    value = np.where(is_max, seg_max, seg_min)
    # sample index of the (first) extremum in each segment
    nseg = ends.size
    seg_id = np.repeat(np.arange(nseg), ends - starts[:-1])
    samples = np.arange(starts[0], ends[-1])
    hit = x[samples] == value[seg_id]
    first = np.unique(seg_id[hit], return_index=True)[1]
    idx = samples[hit][first].astype(np.int64)
    close = np.minimum(ends, x.size - 1).astype(np.int64)
    return Extrema(idx, value, is_max, close)


@dataclass(frozen=True)
class StepModel:
    """What the detector learned on the calibration window (all in m/s²).

    ``avg_ms2`` the mean |A|; ``max_mean_ms2``/``max_std_ms2`` and ``min_mean_ms2``/``min_std_ms2`` the mean and
    σ of the maxima and minima left after the ± ``reject_sigma`` σ rejection; ``n_max``/``n_min`` how many were
    kept, ``n_max_raw``/``n_min_raw`` how many were found.
    """

    avg_ms2: float
    max_mean_ms2: float
    max_std_ms2: float
    min_mean_ms2: float
    min_std_ms2: float
    reject_sigma: float
    n_max: int
    n_min: int
    n_max_raw: int
    n_min_raw: int

    @property
    def max_range_ms2(self) -> tuple[float, float]:
        """Learned range of valid maxima, m/s²."""
        d = self.reject_sigma * self.max_std_ms2
        return self.max_mean_ms2 - d, self.max_mean_ms2 + d

    @property
    def min_range_ms2(self) -> tuple[float, float]:
        """Learned range of valid minima, m/s²."""
        d = self.reject_sigma * self.min_std_ms2
        return self.min_mean_ms2 - d, self.min_mean_ms2 + d

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict including the ranges."""
        return {
            "avg_ms2": self.avg_ms2,
            "max_mean_ms2": self.max_mean_ms2,
            "max_std_ms2": self.max_std_ms2,
            "min_mean_ms2": self.min_mean_ms2,
            "min_std_ms2": self.min_std_ms2,
            "reject_sigma": self.reject_sigma,
            "max_range_ms2": list(self.max_range_ms2),
            "min_range_ms2": list(self.min_range_ms2),
            "n_max": self.n_max,
            "n_min": self.n_min,
            "n_max_raw": self.n_max_raw,
            "n_min_raw": self.n_min_raw,
        }


def reject_outliers(values: npt.ArrayLike, sigma: float = REJECT_SIGMA) -> BoolArray:
    """Mask of values within mean ± sigma·σ (population σ, one pass); all False for an empty input."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return np.zeros(0, dtype=bool)
    m, s = float(v.mean()), float(v.std())
    return np.asarray(np.abs(v - m) <= sigma * s, dtype=np.bool_)


def learn_model(a: npt.ArrayLike, sigma: float = REJECT_SIGMA, what: str = "calibration window") -> StepModel:
    """Learn Avg and the extrema ranges from |A| samples (m/s²) of the learning window."""
    x = np.asarray(a, dtype=np.float64)
    if x.size < 3:
        raise CalibrationError(f"{what} holds {x.size} accelerometer samples; it needs a walk to learn steps from")
    avg = float(x.mean())
    ext = find_extrema(x, avg)
    vmax, vmin = ext.value_ms2[ext.is_max], ext.value_ms2[~ext.is_max]
    kmax, kmin = vmax[reject_outliers(vmax, sigma)], vmin[reject_outliers(vmin, sigma)]
    if kmax.size < 2 or kmin.size < 2:
        raise CalibrationError(
            f"no steps in the {what}: found {kmax.size} maxima and {kmin.size} minima of |A|; "
            "choose a window where the walker walks (--calibrate-until)"
        )
    return StepModel(
        avg, float(kmax.mean()), float(kmax.std()), float(kmin.mean()), float(kmin.std()), sigma,
        int(kmax.size), int(kmin.size), int(vmax.size), int(vmin.size),
    )  # fmt: skip


def valid_extrema(ext: Extrema, model: StepModel) -> BoolArray:
    """Mask of extrema inside their learned range (maxima in the maxima range, minima in the minima range)."""
    lo = np.where(ext.is_max, model.max_range_ms2[0], model.min_range_ms2[0])
    hi = np.where(ext.is_max, model.max_range_ms2[1], model.min_range_ms2[1])
    return np.asarray((ext.value_ms2 >= lo) & (ext.value_ms2 <= hi), dtype=np.bool_)


def min_then_max(is_max: npt.ArrayLike) -> BoolArray:
    """Mask of the maxima whose preceding (valid) extremum is a minimum: the study's step rule."""
    m = np.asarray(is_max, dtype=bool)
    prev_min = np.concatenate([[False], ~m[:-1]]) if m.size else m
    return np.asarray(m & prev_min, dtype=np.bool_)


@dataclass(frozen=True, eq=False)
class StepDetection:
    """Detected steps, in time order (seconds on the walk's time base, |A| in m/s²).

    Per step: ``t_s`` detection time (sample i_k, the first sample past the maximum's closing crossing),
    ``det_idx`` that sample's index in the detector's signal, ``t_max_s``/``max_ms2`` the maximum and
    ``t_min_s``/``min_ms2`` the minimum before it that made the step. ``rate_hz`` is the rate the detector ran at.
    """

    t_s: FloatArray
    det_idx: IntArray
    t_max_s: FloatArray
    max_ms2: FloatArray
    t_min_s: FloatArray
    min_ms2: FloatArray
    rate_hz: float

    def __len__(self) -> int:
        return int(self.t_s.size)

    def window(self, t0_s: float, t1_s: float) -> StepDetection:
        """The steps detected with t0_s <= t < t1_s."""
        return self.select((self.t_s >= t0_s) & (self.t_s < t1_s))

    def select(self, keep: npt.ArrayLike) -> StepDetection:
        """The steps where ``keep`` (bool per step) is true."""
        k = np.asarray(keep, dtype=bool)
        return StepDetection(
            self.t_s[k], self.det_idx[k], self.t_max_s[k], self.max_ms2[k], self.t_min_s[k], self.min_ms2[k],
            self.rate_hz,
        )  # fmt: skip

    @property
    def mean_interval_s(self) -> float:
        """Mean time between consecutive maxima of the steps, seconds (nan for fewer than two steps)."""
        return float(np.diff(self.t_max_s).mean()) if self.t_s.size > 1 else math.nan

    def to_json(self) -> dict[str, Any]:
        """Per-step lists (rounded to ms / 0.001 m/s²)."""
        return {
            "t_s": np.round(self.t_s, 3).tolist(),
            "t_max_s": np.round(self.t_max_s, 3).tolist(),
            "max_ms2": np.round(self.max_ms2, 3).tolist(),
            "t_min_s": np.round(self.t_min_s, 3).tolist(),
            "min_ms2": np.round(self.min_ms2, 3).tolist(),
        }


@dataclass
class StepTimes:
    """Detected steps of a detector that has no study-style extrema (the robust detector): ``t_s`` step times
    and ``peak_ms2`` the detector signal at each (seconds, m/s²), ``rate_hz`` the detector's rate."""

    t_s: FloatArray
    peak_ms2: FloatArray
    rate_hz: float

    def __len__(self) -> int:
        return int(self.t_s.size)

    def window(self, t0_s: float, t1_s: float) -> StepTimes:
        """The steps with t0_s <= t < t1_s."""
        return self.select((self.t_s >= t0_s) & (self.t_s < t1_s))

    def select(self, keep: npt.ArrayLike) -> StepTimes:
        """The steps where ``keep`` (bool per step) is true."""
        k = np.asarray(keep, dtype=bool)
        return StepTimes(self.t_s[k], self.peak_ms2[k], self.rate_hz)

    @property
    def mean_interval_s(self) -> float:
        """Mean time between consecutive steps, seconds (nan for fewer than two steps)."""
        return float(np.diff(self.t_s).mean()) if self.t_s.size > 1 else math.nan

    def to_json(self) -> dict[str, Any]:
        """Per-step lists (rounded to ms / 0.001 m/s²)."""
        return {"t_s": np.round(self.t_s, 3).tolist(), "peak_ms2": np.round(self.peak_ms2, 3).tolist()}


#: Steps as a PDR result holds them: the study's detections, or a detector's step times.
Steps = StepDetection | StepTimes


def detect_steps(t_s: npt.ArrayLike, a: npt.ArrayLike, model: StepModel) -> StepDetection:
    """Count steps over the whole signal ``a`` (|A|, m/s², at times ``t_s``) with a learned model."""
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(a, dtype=np.float64)
    ext = find_extrema(x, model.avg_ms2)
    ext = ext.select(valid_extrema(ext, model))
    step = min_then_max(ext.is_max)
    k = np.flatnonzero(step)
    mins = k - 1  # the preceding valid extremum is the minimum that opened the step
    rate = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else math.nan
    return StepDetection(
        t[ext.close_idx[k]], ext.close_idx[k], t[ext.idx[k]], ext.value_ms2[k], t[ext.idx[mins]],
        ext.value_ms2[mins], float(rate),
    )  # fmt: skip
