"""Robust step detection for any phone placement (hand, pockets, bag, armband, swinging arm).

The orientation-free signal is the accelerometer magnitude |a| (m/s², including gravity). It is
box-averaged onto a uniform time base (``rate_hz``, which also anti-aliases high-rate logs), band-passed
(``highpass_hz`` … ``lowpass_hz``, zero-phase Butterworth) and searched for peaks:

1. candidate peaks at least ``min_interval_s`` apart with prominence ≥ ``min_prominence_ms2``;
2. peaks weaker than ``rel_prominence`` × the strongest prominence within ±``rel_window_s``/2 are dropped
   (adaptive threshold: follows a soft carpet walk as well as a hard-floor one);
3. double peaks: a peak closer than ``double_peak_frac`` × the local median step interval to the previous
   kept peak replaces it only when stronger (one peak per step);
4. period constraint (gap rule): in a gap of ``gap_fill_ratio`` … 2.5 × the local median interval (one step
   missed: a soft footfall under the adaptive threshold), the rejected candidate nearest the gap's midpoint
   is restored when it lies within ``gap_fill_tol`` × the interval of it;
5. walk/no-walk gating: a step counts only inside a run of at least ``min_run_steps`` peaks whose
   intervals are below ``max_interval_s`` and change by less than a factor ``max_interval_ratio`` from one
   to the next (a pocket's alternating long/short intervals pass; isolated bumps, standing still and
   fidgeting do not; a bout's first interval after a pause is not compared with the pause);
6. edge trimming: each run's first/last steps are dropped while their interval exceeds ``edge_trim_ratio``
   × the run's median interval or their prominence is below ``edge_prom_frac`` × the run's median
   prominence (putting the phone in place and taking it out, a bag swinging on after the walker stops:
   slower, weaker bumps that chain onto the gait), then the run length is checked; a run whose median
   interval exceeds ``max_run_interval_s`` (regular but slower than any gait: waving the phone in a
   figure-eight, rocking it) is dropped whole;
7. weak runs: a run whose median prominence is below ``weak_run_frac`` × the median prominence of all the
   runs' steps is dropped (fidgeting through a long stop, which the ±2-s adaptive threshold cannot see).

Standing still gives no peak above ``min_prominence_ms2`` and no run, hence 0 steps.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage, signal

from navpdr.errors import ConfigError, InputError
from navpdr.walk import Stream

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RobustStepConfig:
    """Parameters of :func:`detect_steps_robust` (one set for every placement and file)."""

    rate_hz: float = 50.0
    highpass_hz: float = 0.5
    lowpass_hz: float = 3.5
    min_interval_s: float = 0.25
    min_prominence_ms2: float = 0.25
    rel_prominence: float = 0.3
    rel_window_s: float = 4.0
    double_peak_frac: float = 0.6
    max_interval_s: float = 2.0
    max_interval_ratio: float = 2.5
    min_run_steps: int = 5
    max_run_interval_s: float = 1.0
    gap_fill_ratio: float = 1.6
    gap_fill_tol: float = 0.25
    edge_trim_ratio: float = 1.5
    edge_prom_frac: float = 0.25
    weak_run_frac: float = 0.25

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and 0 < self.highpass_hz < self.lowpass_hz < self.rate_hz / 2):
            raise ConfigError("robust steps: need 0 < highpass_hz < lowpass_hz < rate_hz / 2")
        if self.min_interval_s <= 0 or self.max_interval_s <= self.min_interval_s:
            raise ConfigError("robust steps: need 0 < min_interval_s < max_interval_s")
        if self.min_prominence_ms2 < 0 or not (0 <= self.rel_prominence < 1) or self.rel_window_s <= 0:
            raise ConfigError("robust steps: prominence thresholds must be >= 0 and rel_prominence < 1")
        if not (0 < self.double_peak_frac < 1) or self.max_interval_ratio <= 1 or self.min_run_steps < 1:
            raise ConfigError("robust steps: need 0 < double_peak_frac < 1, max_interval_ratio > 1, min_run_steps >= 1")
        if not 0 <= self.weak_run_frac < 1:
            raise ConfigError("robust steps: need 0 <= weak_run_frac < 1 (0: off)")
        if not (1 < self.gap_fill_ratio < 2 and 0 <= self.gap_fill_tol < 0.5 and self.edge_trim_ratio > 1):
            raise ConfigError(
                "robust steps: need 1 < gap_fill_ratio < 2, 0 <= gap_fill_tol < 0.5 (0: off), edge_trim_ratio > 1"
            )


@dataclass
class RobustSteps:
    """Detected steps: ``t_s`` (K,) step times in seconds (walk time base), ``prominence_ms2`` (K,) peak strengths.

    ``candidates`` is the number of peaks before gating; ``bouts`` the number of walking runs kept;
    ``walking_s`` the time spanned by those runs.
    """

    t_s: FloatArray
    prominence_ms2: FloatArray
    candidates: int
    bouts: int
    walking_s: float
    config: RobustStepConfig

    @property
    def count(self) -> int:
        """Number of steps."""
        return int(self.t_s.size)

    def to_json(self) -> dict[str, Any]:
        """Counts, bouts and the configuration (step times are left to the track)."""
        return {
            "steps": self.count,
            "candidates": self.candidates,
            "bouts": self.bouts,
            "walking_s": self.walking_s,
            "config": asdict(self.config),
        }


def uniform_magnitude(acc: Stream, rate_hz: float) -> tuple[FloatArray, FloatArray]:
    """|a| (m/s²) box-averaged onto a uniform grid at ``rate_hz``: returns (t_s, magnitude), both (n,).

    Each output sample is the exact time-average of the linearly interpolated input over its 1/rate bin,
    which is an anti-alias filter for logs faster than ``rate_hz`` and plain interpolation for slower ones.
    """
    t = acc.t_s
    m = acc.norm
    if t.size < 2 or acc.duration_s <= 0:
        raise InputError("accelerometer needs at least two samples over a positive time span to detect steps")
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (m[1:] + m[:-1]) * np.diff(t))])
    n = math.floor(acc.duration_s * rate_hz) + 1
    tg = t[0] + np.arange(n) / rate_hz
    edges = np.clip(np.concatenate([tg - 0.5 / rate_hz, [tg[-1] + 0.5 / rate_hz]]), t[0], t[-1])
    width = np.diff(edges)
    ci = np.interp(edges, t, integral)
    mean = np.diff(ci) / np.where(width > 0, width, 1.0)
    # the clipped end bins can be empty for a single-sample span; fall back to interpolation there
    mean = np.where(width > 0, mean, np.interp(tg, t, m))
    return tg, np.asarray(mean, dtype=np.float64)


def step_signal(acc: Stream, config: RobustStepConfig | None = None) -> tuple[FloatArray, FloatArray]:
    """The band-passed magnitude the detector searches: (t_s, x_ms2) on the uniform grid."""
    cfg = config or RobustStepConfig()
    tg, m = uniform_magnitude(acc, cfg.rate_hz)
    nyq = cfg.rate_hz / 2
    sos = signal.butter(4, [cfg.highpass_hz / nyq, cfg.lowpass_hz / nyq], btype="band", output="sos")
    if m.size <= 3 * 2 * sos.shape[0]:
        return tg, np.zeros_like(m)
    x = signal.sosfiltfilt(sos, m - m.mean())
    return tg, np.asarray(x, dtype=np.float64)


def _remove_double_peaks(
    p: npt.NDArray[np.intp], prom: FloatArray, rate_hz: float, frac: float
) -> npt.NDArray[np.intp]:
    """Indices (into p) of peaks kept after merging peaks closer than frac × the local median interval."""
    if p.size < 4:
        return np.arange(p.size)
    med = ndimage.median_filter(np.diff(p) / rate_hz, size=9, mode="nearest")
    keep = [0]
    for i in range(1, p.size):  # state carries: the last kept peak
        if (p[i] - p[keep[-1]]) / rate_hz < frac * med[i - 1]:
            if prom[i] > prom[keep[-1]]:
                keep[-1] = i
        else:
            keep.append(i)
    return np.asarray(keep, dtype=np.intp)


def _local_median_interval(p: npt.NDArray[np.intp], rate_hz: float) -> FloatArray:
    """Median step interval (s) around each gap between consecutive peaks p (grid indices): (K - 1,)."""
    return np.asarray(ndimage.median_filter(np.diff(p) / rate_hz, size=9, mode="nearest"), dtype=np.float64)


def _fill_gaps(
    p: npt.NDArray[np.intp], cand: npt.NDArray[np.intp], rate_hz: float, cfg: RobustStepConfig
) -> npt.NDArray[np.intp]:
    """Peaks p plus, in each gap of gap_fill_ratio … 2.5 × the local median interval (one step missed), the
    rejected candidate nearest the gap's midpoint if it lies within gap_fill_tol × that interval of it."""
    if p.size < 4 or not cand.size:
        return p
    med = _local_median_interval(p, rate_hz)
    gap = np.diff(p) / rate_hz
    g = np.flatnonzero((gap > cfg.gap_fill_ratio * med) & (gap < 2.5 * med))
    if not g.size:
        return p
    mid = 0.5 * (p[g] + p[g + 1])
    j = np.clip(np.searchsorted(cand, mid), 1, cand.size - 1)
    nearest = np.where(np.abs(cand[j] - mid) < np.abs(cand[j - 1] - mid), cand[j], cand[j - 1])
    ok = np.abs(nearest - mid) / rate_hz < cfg.gap_fill_tol * med[g]
    return np.union1d(p, nearest[ok])


def _run_labels(t_s: FloatArray, cfg: RobustStepConfig) -> npt.NDArray[np.intp]:
    """Per step the id (1, 2, …) of the regular run it belongs to, 0 outside runs (before length checks).

    A link between consecutive steps holds when their interval is below max_interval_s and differs from the
    previous interval by less than a factor max_interval_ratio; a run is a chain of links.
    """
    k = t_s.size
    labels = np.zeros(k, dtype=np.intp)
    if k < 2:
        return labels
    iv = np.diff(t_s)
    ratio = iv[1:] / iv[:-1]
    steady = (ratio < cfg.max_interval_ratio) & (ratio > 1 / cfg.max_interval_ratio)
    # after a pause (previous interval too long to be a step) the new bout's first interval is not compared
    steady = np.concatenate([[True], steady | (iv[:-1] >= cfg.max_interval_s)])
    link_labels, _ = ndimage.label((iv < cfg.max_interval_s) & steady)  # link i joins step i and step i+1
    labels[:-1] = link_labels
    labels[1:] = np.maximum(labels[1:], link_labels)  # a step belongs to the run of either of its links
    return labels


def _trim_edges(
    t_s: FloatArray, prom: FloatArray, labels: npt.NDArray[np.intp], cfg: RobustStepConfig
) -> npt.NDArray[np.intp]:
    """Run labels with each run's leading/trailing steps dropped (label 0) while their interval to the rest of
    the run exceeds edge_trim_ratio × the run's median interval or their prominence is below edge_prom_frac ×
    the run's median prominence: putting the phone in place, taking it out, or a bag still swinging after the
    walker stops are slower, weaker or less regular than the gait they join. A run whose remaining median
    interval exceeds max_run_interval_s is dropped whole."""
    out = labels.copy()
    for r in np.unique(labels[labels > 0]):  # per walking bout: its ends move inward while not gait-like
        idx = np.flatnonzero(labels == r)
        iv = np.diff(t_s[idx])
        pr = prom[idx]
        lim = cfg.edge_trim_ratio * float(np.median(iv))
        weak = pr < cfg.edge_prom_frac * float(np.median(pr))
        a, b = 0, iv.size  # steps idx[a] … idx[b] stay
        while a < b and (iv[a] > lim or weak[a]):
            a += 1
        while b > a and (iv[b - 1] > lim or weak[b]):
            b -= 1
        out[idx[:a]] = 0
        out[idx[b + 1 :]] = 0
        if a < b and float(np.median(iv[a:b])) > cfg.max_run_interval_s:
            out[idx] = 0  # slower than any gait: waving or rocking the phone, not walking
    return out


def _strong_runs(
    labels: npt.NDArray[np.intp], prom: FloatArray, runs: npt.NDArray[np.intp], frac: float
) -> npt.NDArray[np.intp]:
    """The runs of ``runs`` whose median prominence is at least ``frac`` × the median prominence of all their
    steps (m/s²): fidgeting while standing at an exhibit chains into regular "runs" of bumps a tenth as strong as
    the walk's steps (IPIN 2023: 0.3-0.8 against 2.4-4.6 m/s²), the local adaptive threshold cannot see it over a
    long stop. One recording keeps one placement, so the ratio holds for soft and hard steps alike."""
    if frac <= 0 or runs.size < 2:
        return runs
    ref = float(np.median(prom[np.isin(labels, runs)]))
    return np.asarray([r for r in runs if float(np.median(prom[labels == r])) >= frac * ref], dtype=np.intp)


def detect_steps_robust(acc: Stream, config: RobustStepConfig | None = None) -> RobustSteps:
    """Detect steps in an accelerometer stream (m/s², any device axes and placement); see the module doc."""
    cfg = config or RobustStepConfig()
    tg, x = step_signal(acc, cfg)
    p, props = signal.find_peaks(
        x, distance=max(1, round(cfg.min_interval_s * cfg.rate_hz)), prominence=cfg.min_prominence_ms2
    )
    prom = np.asarray(props.get("prominences", np.zeros(p.size)), dtype=np.float64)
    candidates = int(p.size)
    if p.size:
        env = np.zeros(x.size)
        env[p] = prom
        local_max = ndimage.maximum_filter1d(env, size=max(1, round(cfg.rel_window_s * cfg.rate_hz)))
        strong = prom >= cfg.rel_prominence * local_max[p]
        p_all, prom_all = p, prom
        p, prom = p[strong], prom[strong]
        kept = _remove_double_peaks(p, prom, cfg.rate_hz, cfg.double_peak_frac)
        p = _fill_gaps(p[kept], np.setdiff1d(p_all, p[kept]), cfg.rate_hz, cfg)
        prom = prom_all[np.searchsorted(p_all, p)]
    t_steps = tg[p]
    labels = _trim_edges(t_steps, prom, _run_labels(t_steps, cfg), cfg)
    good = np.flatnonzero(np.bincount(labels) >= cfg.min_run_steps)
    good = _strong_runs(labels, prom, good[good > 0], cfg.weak_run_frac)
    mask = np.isin(labels, good)
    bouts = int(good.size)
    t_steps, prom = t_steps[mask], prom[mask]
    walking_s = 0.0
    if t_steps.size > 1:
        iv = np.diff(t_steps)
        walking_s = float(iv[iv < cfg.max_interval_s].sum())
    return RobustSteps(t_steps, prom, candidates, bouts, walking_s, cfg)
