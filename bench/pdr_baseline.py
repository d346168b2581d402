"""A plain PDR baseline (bench-only comparator, issue 20) scored beside paper and fusion on every shared real walk.

The baseline, about a hundred lines, uses the package's own pieces where they fit:

* steps: peaks of the band-passed |a| (:func:`navpdr.pdr.robust_steps.step_signal`, 0.5-3.5 Hz) at least
  :data:`MIN_STEP_S` apart with prominence ≥ :data:`MIN_PROMINENCE_MS2`, inside the walking span;
* heading: the tilt-compensated magnetometer azimuth of the phone's forward axis
  (:func:`navpdr.pdr.attitude.azimuth_of_axis_deg`), averaged over each step, true north with the WMM
  declination; the magnetometer's hard iron constrained to the WMM intensity
  (:func:`navpdr.pdr.magcal.fit_hard_iron_wmm` on the calibration window, else on the whole record, else raw);
* walking offset: learned against the GNSS course of the calibration window
  (:func:`navpdr.pdr.walking_direction.learn_heading_offset`), used only when it is determined;
* step length: Weinberg, K fitted to GNSS (:func:`navpdr.pdr.step_models.fit_step_length`), else 0.70 m.

Protocol as :mod:`bench.pdr_lodo`: outdoor walks p95 after the calibration window (first 40 % of walking) vs
GNSS in % of its path; IPIN 2023 p75 at the POSI points after the first POSI in % of the POSI path. Per walk it
prints paper, fusion (shipped defaults) and baseline, and diagnostics where fusion loses: the walking-direction
error against the GNSS course after calibration (median / p90 over straight walking, degrees) of fusion and of
the baseline, and the step count's implied step length (GNSS path / steps after calibration) against the
length each method used.

Run: ``python -m bench.pdr_baseline [--data ../shared/data] [--jobs 2]``; per-walk rows go to
``bench/out/pdr-baseline.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

from bench.pdr_lodo import score_track, setup, walks
from navpdr.errors import CalibrationError, NavpdrError
from navpdr.geo import LocalFrame, angle_diff_deg
from navpdr.pdr import PdrConfig, run
from navpdr.pdr.attitude import azimuth_of_axis_deg, forward_axis, gravity_up, uniform_grid
from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field
from navpdr.pdr.fusion import steady_course
from navpdr.pdr.magcal import decimate_index, fit_hard_iron_wmm
from navpdr.pdr.robust_steps import step_signal
from navpdr.pdr.run import calibration_window, first_step_after_s, track_origin
from navpdr.pdr.step_length import path_length_m
from navpdr.pdr.step_models import DEFAULT_STEP_LENGTH_M, fit_step_length, step_features
from navpdr.pdr.walking_direction import learn_heading_offset
from navpdr.readers import read_any
from navpdr.track import Track
from navpdr.walk import Walk

ROOT = Path(__file__).resolve().parents[1]
#: Shortest step interval of the baseline's peak search, seconds.
MIN_STEP_S = 0.3
#: Smallest peak prominence of the band-passed |a| counted as a step, m/s².
MIN_PROMINENCE_MS2 = 0.5
GRID_HZ = 50.0


@dataclass
class Baseline:
    """The baseline's track and what it learned (for the per-walk diagnostics)."""

    track: Track
    window_s: tuple[float, float]
    mag: str
    offset_deg: float | None
    step_m: float


def baseline_track(walk: Walk, config: PdrConfig) -> Baseline:
    """Dead-reckon ``walk`` with the plain baseline (module docstring); the window and origin as ``config``."""
    assert walk.mag is not None and walk.gnss is not None
    window, span = calibration_window(walk, config, allow_standing=True)  # as fusion: estimates fall back
    i0 = track_origin(walk.gnss, window, config)
    lat0, lon0 = float(walk.gnss.lat_deg[i0]), float(walk.gnss.lon_deg[i0])
    frame = LocalFrame(lat0, lon0)
    decl_east, incl, field_ut, _ = wmm_field(lat0, lon0, walk.start_time or UNDATED_EPOCH)
    # steps: band-passed |a| peaks inside the walking span
    t_sig, x = step_signal(walk.acc)
    pk, _ = signal.find_peaks(x, distance=max(1, round(MIN_STEP_S * GRID_HZ)), prominence=MIN_PROMINENCE_MS2)
    ts = t_sig[pk]
    ts = ts[(ts >= span[0] - 0.5) & (ts <= span[1] + 0.5)]
    if ts.size < 5:
        raise CalibrationError("baseline: fewer than five steps")
    # magnetometer: WMM-constrained hard iron on the window, else the whole record, else raw
    tg = uniform_grid(walk.t_start_s, walk.t_end_s, GRID_HZ)
    up = gravity_up(walk.acc, tg)
    mag_raw = walk.mag.interp(tg)
    offset, how = np.zeros(3), "raw"
    for label, (a, b) in (("window", window), ("whole", (walk.t_start_s, walk.t_end_s + 1.0))):
        k = np.flatnonzero((tg >= a) & (tg < b))
        k = k[decimate_index(tg[k], 5.0)]
        try:
            offset, how = fit_hard_iron_wmm(mag_raw[k], up[k], field_ut, incl).offset_ut, label
            break
        except NavpdrError:
            continue
    az = azimuth_of_axis_deg(up, mag_raw - offset, forward_axis(up[(tg >= span[0]) & (tg <= span[1])]))
    unwrapped = np.unwrap(np.radians(az + decl_east))
    # per-step heading: the mean over the step (the sway of a hand-held phone averages out)
    iv = np.minimum(np.diff(ts, prepend=ts[0] - np.median(np.diff(ts))), 1.5)
    cs = np.concatenate([[0.0], np.cumsum(unwrapped)])
    lo, hi = np.searchsorted(tg, ts - iv), np.maximum(np.searchsorted(tg, ts), np.searchsorted(tg, ts - iv) + 1)
    hi = np.minimum(hi, tg.size)
    lo = np.minimum(lo, hi - 1)
    step_heading = np.degrees((cs[hi] - cs[lo]) / (hi - lo)) % 360.0

    def heading_at(t: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
        return np.asarray(np.degrees(np.interp(t, tg, unwrapped)) % 360.0)

    t_cal = np.arange(window[0], window[1], 0.5)
    delta: float | None = None
    try:
        off = learn_heading_offset(t_cal, heading_at(t_cal), walk.gnss.window(window[0], window[1] + 1e-9), frame)
        delta = off.offset_deg if off.determined else None
    except CalibrationError:
        pass
    feats = step_features(ts, t_sig, x)
    try:
        lengths = fit_step_length(feats, walk.gnss, window, frame, ("weinberg",)).predict(feats)
    except CalibrationError:
        lengths = np.full(ts.size, DEFAULT_STEP_LENGTH_M)
    t0 = float(walk.gnss.t_s[i0])
    after = ts > first_step_after_s(t0, window)
    assert walk.gnss.acc_m is not None
    track = Track.from_steps(
        ts[after], lengths[after], (step_heading[after] + (delta or 0.0)) % 360.0, frame, t0,
        float(walk.gnss.acc_m[i0]), info={"method": "baseline"},
    )  # fmt: skip
    cal = (ts >= window[0]) & (ts < window[1])
    return Baseline(track, window, how, delta, float(np.median(lengths[cal])) if cal.any() else math.nan)


def direction_error_deg(walk: Walk, track: Track, after_s: float) -> tuple[float, float]:
    """(median, p90) |track walking direction − GNSS course| (degrees) at the steps after ``after_s`` where the
    GNSS course is steady (:func:`navpdr.pdr.fusion.steady_course`); nan without GNSS there."""
    if walk.gnss is None:
        return math.nan, math.nan
    g = walk.gnss.window(after_s - 3.0, math.inf)
    k = track.t_s > after_s + 2.0
    if len(g) < 5 or not k.any():
        return math.nan, math.nan
    course, ok = steady_course(g, track.t_s[k], track.frame)
    ok &= track.t_s[k] < float(g.t_s[-1]) - 2.0
    if ok.sum() < 10:
        return math.nan, math.nan
    d = np.abs(angle_diff_deg(track.heading_deg[k][ok], course[ok]))
    return float(np.median(d)), float(np.percentile(d, 90))


def implied_step_m(walk: Walk, track: Track, after_s: float) -> float:
    """GNSS path after ``after_s`` / steps counted after it, metres (nan without GNSS there)."""
    if walk.gnss is None:
        return math.nan
    g = walk.gnss.window(after_s, math.inf)
    n = int((track.t_s > after_s).sum())
    if len(g) < 3 or n == 0:
        return math.nan
    t_end = float(g.t_s[-1])
    return path_length_m(g)[0] / max(1, int(((track.t_s > after_s) & (track.t_s <= t_end)).sum()))


def score_walk(job: tuple[str, str]) -> dict[str, Any]:
    """Paper, fusion and baseline on one walk: scores (%) and the diagnostics of the module docstring."""
    dataset, path = job
    walk, _ = read_any(Path(path))
    row: dict[str, Any] = {"dataset": dataset, "walk": Path(path).name}
    todo = setup(dataset, walk)
    if todo is None:
        return {**row, "skip": "no reference"}
    w2, cfg = todo
    scored = walk  # the reference; the diagnostics use the walk's own GNSS (indoor scatter on IPIN 2023)
    for name in ("paper", "fusion"):
        try:
            r = run(w2, replace(cfg, method=name))
            row[name] = score_track(dataset, scored, r.track, r.calibration_window_s[1])
            if name == "fusion":
                t1 = r.calibration_window_s[1]
                row["fusion_dir_deg"] = direction_error_deg(walk, r.track, t1)
                row["fusion_step_m"] = float(np.median(r.track.step_length_m))
                row["implied_step_m"] = implied_step_m(walk, r.track, t1)
                c = r.collection
                row["fusion_detail"] = {
                    "mag": None if c["magnetometer"]["fit"] is None else c["magnetometer"]["fit"]["kind"],
                    "check": None if c["heading_check"] is None else c["heading_check"]["verdict"],
                    "fallback": c["heading_fallback"] is not None,
                    "offset": None if c["walking_offset"] is None else c["walking_offset"]["offset_deg"],
                    "offset_applied": None if c["walking_offset"] is None else c["walking_offset"]["applied"],
                    "model": c["step_length_model"]["model"],
                }
        except NavpdrError as exc:
            row[name] = math.nan
            row[f"{name}_error"] = str(exc)
    try:
        b = baseline_track(w2, cfg)
        row["baseline"] = score_track(dataset, scored, b.track, b.window_s[1])
        row["baseline_dir_deg"] = direction_error_deg(walk, b.track, b.window_s[1])
        row["baseline_step_m"] = b.step_m
        row["baseline_detail"] = {"mag": b.mag, "offset": b.offset_deg}
    except NavpdrError as exc:
        row["baseline"] = math.nan
        row["baseline_error"] = str(exc)
    return row


def _f(v: Any, fmt: str = "7.1f") -> str:
    return format(v, fmt) if isinstance(v, float) and math.isfinite(v) else format("-", ">" + fmt.split(".")[0])


def report(rows: list[dict[str, Any]]) -> None:
    """Print the per-walk table and the per-dataset medians, wins and the paper + 20 % check."""
    print(f"{'dataset':<9} {'walk':<42} {'paper':>7} {'fusion':>7} {'base':>7}  {'dir° fus':>9} {'dir° base':>9} "
          f"{'step m f/b/gnss':>16}  fusion detail")  # fmt: skip
    for r in rows:
        if "skip" in r:
            continue
        fd, bd = r.get("fusion_dir_deg", (math.nan,) * 2), r.get("baseline_dir_deg", (math.nan,) * 2)
        steps = "/".join(_f(r.get(k, math.nan), "4.2f") for k in ("fusion_step_m", "baseline_step_m", "implied_step_m"))
        print(f"{r['dataset']:<9} {r['walk'][:42]:<42} {_f(r['paper'])} {_f(r['fusion'])} {_f(r['baseline'])}  "
              f"{_f(fd[0], '4.1f')}/{_f(fd[1], '4.0f')} {_f(bd[0], '4.1f')}/{_f(bd[1], '4.0f')} {steps:>16}  "
              f"{r.get('fusion_detail', r.get('fusion_error', ''))}")  # fmt: skip
    print()
    ok = [r for r in rows if "skip" not in r]
    for d in sorted({r["dataset"] for r in ok}):
        rr = [r for r in ok if r["dataset"] == d]
        med = {m: statistics.median([r[m] if math.isfinite(r[m]) else 100.0 for r in rr])
               for m in ("paper", "fusion", "baseline")}  # fmt: skip
        wins = sum(
            1
            for r in rr
            if r["baseline"] < r["fusion"] or (math.isfinite(r["baseline"]) and not math.isfinite(r["fusion"]))
        )
        print(f"{d:<9} walks {len(rr):>2}  median % (failed = 100): paper {med['paper']:6.2f}  fusion "
              f"{med['fusion']:6.2f}  baseline {med['baseline']:6.2f}  baseline beats fusion on {wins}")  # fmt: skip
    worse = [f"{r['dataset']}/{r['walk']} {r['fusion']:.1f} vs {r['paper']:.1f}" for r in ok
             if math.isfinite(r["paper"]) and not r["fusion"] <= 1.2 * r["paper"]]  # fmt: skip
    print(f"fusion worse than paper by more than 20 %: {len(worse)} walk(s) {worse or ''}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--only", default="", help="comma-separated datasets (default: all)")
    args = ap.parse_args()
    todo = [w for w in walks(args.data) if not args.only or w[0] in args.only.split(",")]
    with ProcessPoolExecutor(args.jobs) as ex:
        rows = list(ex.map(score_walk, todo))
    report(rows)
    out = ROOT / "bench" / "out" / "pdr-baseline.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
