"""The gait slope γ of real walkers, from IPIN 2023's surveyed landmarks (POSI) and the robust step detector.

    python -m bench.gait_slope_real [--data ../shared/data] [--min-steps 8] [--min-dist 5]

Why: the matcher's gait model scales each step by s (1 + γ (f − 1.8 Hz)), f the cadence; the simulator's
walkers share γ ≈ 0.33 per Hz by construction, so how much of the learned gait prior's gain carries over
to people depends on what γ real walkers have. IPIN 2023 Track 3 (28 indoor trials, phone in front of the
chest) has 10–26 surveyed landmarks per trial, each with the time the walker passed it.

Per segment between consecutive landmarks: distance d = the straight line between them (metres, local
east/north), n = steps detected (:func:`navpdr.pdr.robust_steps.detect_steps_robust`) with times in the
segment, cadence f = 1 / the mean interval between those steps over intervals under 1 s (Hz: pauses at a
landmark do not count), step length L = d / n. Segments with fewer than ``--min-steps`` steps or shorter
than ``--min-dist`` metres are dropped, and trials with fewer than three segments. Per trial (none where
the cadence sd is under 0.005 Hz), γ is the least-squares slope, weighted by n, of
L / mean(L) − 1 on f − mean(f) (relative step-length change per Hz); pooled, the same over every segment
with each trial's own means (a per-trial intercept), with a bootstrap over trials (2000 resamples) for its
95 % interval.

Between repetitions: each route (TrainingTrialNN) was walked four times past the same landmarks, so its
length cancels: per repetition L = (sum of all landmark-to-landmark distances) / (steps between the first
and the last landmark) and f = 1 / the mean step interval under 1 s; γ is the slope of L / mean(L) − 1 on
f − mean(f) with a per-route intercept, over the routes whose repetitions share one landmark sequence
(equal distance sums to 1 %). If different people walked the repetitions, this mixes walkers.

Caveats, both printed: a straight line is shorter than a path that bends, which scatters L (and biases γ
upwards if walkers slow down where the path bends); step-count errors scatter L too. So read the pooled
figure and its interval, not single trials.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame
from navpdr.pdr.robust_steps import detect_steps_robust
from navpdr.readers import read_any
from navpdr.walk import FloatArray

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Segments:
    """One trial's usable landmark-to-landmark segments (``n`` steps, ``cadence_hz``, ``step_m`` metres) and
    its whole run from the first to the last landmark (straight-line distance sum, steps, cadence)."""

    name: str
    total_dist_m: float
    total_steps: int
    total_cadence_hz: float
    n: FloatArray
    cadence_hz: FloatArray
    step_m: FloatArray


def landmark_segments(
    name: str,
    t_ref_s: FloatArray,
    e_m: FloatArray,
    n_m: FloatArray,
    t_step_s: FloatArray,
    min_steps: int,
    min_dist_m: float,
) -> Segments:
    """The segments between consecutive landmarks passed at ``t_ref_s`` (seconds) at east/north ``e_m``,
    ``n_m`` (metres), given the step times ``t_step_s`` (seconds, sorted); see the module."""
    dist = np.hypot(np.diff(e_m), np.diff(n_m))
    lo = np.searchsorted(t_step_s, t_ref_s[:-1], side="right")
    hi = np.searchsorted(t_step_s, t_ref_s[1:], side="right")
    count = (hi - lo).astype(np.float64)
    dt = np.diff(t_step_s)
    cad = np.full(dist.size, np.nan)
    for k in np.flatnonzero(count >= min_steps):  # one mean per segment (10-26 per trial)
        d = dt[lo[k] : hi[k] - 1]
        d = d[d < 1.0]
        if d.size >= min_steps // 2:
            cad[k] = 1.0 / float(d.mean())
    keep = (count >= min_steps) & (dist >= min_dist_m) & np.isfinite(cad)
    inner = dt[lo[0] : hi[-1] - 1]
    inner = inner[inner < 1.0]
    total_cad = 1.0 / float(inner.mean()) if inner.size else float("nan")
    step = dist / np.maximum(count, 1.0)
    return Segments(name, float(dist.sum()), int(hi[-1] - lo[0]), total_cad, count[keep], cad[keep], step[keep])


def segments(path: Path, min_steps: int, min_dist_m: float) -> Segments | None:
    """The usable segments of one IPIN 2023 trial (None: fewer than three landmarks)."""
    walk, _ = read_any(path)
    ref = walk.ref
    if ref is None or len(ref) < 3:
        return None
    e, n = LocalFrame(float(ref.lat_deg[0]), float(ref.lon_deg[0])).to_enu(ref.lat_deg, ref.lon_deg)
    t_step = detect_steps_robust(walk.acc).t_s
    return landmark_segments(path.stem, ref.t_s, e, n, t_step, min_steps, min_dist_m)


def slope(x: FloatArray, y: FloatArray, w: FloatArray) -> float:
    """Weighted least-squares slope of y on x (both already centred per trial); nan when x's weighted sd is
    under 0.005 (Hz: no cadence variation to fit)."""
    den = float(np.sum(w * x * x))
    return float(np.sum(w * x * y) / den) if den > 0.005**2 * float(np.sum(w)) else float("nan")


def centred(s: Segments) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(f − mean f, L / mean L − 1, weights n) with step-count-weighted means."""
    w = s.n
    f0 = float(np.average(s.cadence_hz, weights=w))
    l0 = float(np.average(s.step_m, weights=w))
    return s.cadence_hz - f0, s.step_m / l0 - 1.0, w


def pooled(trials: list[Segments]) -> float:
    """The pooled slope with a per-trial intercept."""
    x, y, w = (np.concatenate(v) for v in zip(*(centred(s) for s in trials), strict=True))
    return slope(x, y, w)


def between_repetitions(trials: list[Segments]) -> list[tuple[FloatArray, FloatArray]]:
    """Per route, (f − mean f, L / mean L − 1) over its repetitions (see the module), for the routes whose
    repetitions share one landmark sequence."""
    routes: dict[str, list[Segments]] = {}
    for s in trials:
        routes.setdefault(s.name.split("_repetition")[0], []).append(s)
    out = []
    for reps in routes.values():
        d = np.array([r.total_dist_m for r in reps])
        steps = np.array([r.total_steps for r in reps], dtype=np.float64)
        if len(reps) < 2 or np.ptp(d) > 0.01 * d.mean() or steps.min() < 1:
            continue
        length = d / steps
        f = np.array([r.total_cadence_hz for r in reps])
        out.append((f - f.mean(), length / length.mean() - 1.0))
    return out


def route_slope(routes: list[tuple[FloatArray, FloatArray]]) -> float:
    """The slope over all routes' centred repetitions, equal weights."""
    x = np.concatenate([r[0] for r in routes])
    return slope(x, np.concatenate([r[1] for r in routes]), np.ones_like(x))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--min-steps", type=int, default=8, help="fewest steps in a segment")
    ap.add_argument("--min-dist", type=float, default=5.0, help="shortest segment (metres)")
    a = ap.parse_args(argv)
    folder = a.data / "walks" / "ipin2023"
    files = sorted(folder.glob("*.txt"))
    if not files:
        print(f"gait_slope_real: no IPIN 2023 trials in {folder}; give --data", file=sys.stderr)
        return 2
    print(f"gait_slope_real  IPIN 2023 Track 3, {len(files)} trials; segments of >= {a.min_steps} steps "
          f"and >= {a.min_dist:g} m between surveyed landmarks")  # fmt: skip
    print(f"{'trial':<46} {'segs':>4} {'steps':>5} {'f mean Hz':>9} {'f sd Hz':>7} {'L mean m':>8} {'γ /Hz':>7}")
    trials: list[Segments] = []
    all_trials: list[Segments] = []
    for p in files:
        try:
            s = segments(p, a.min_steps, a.min_dist)
        except NavpdrError as exc:
            print(f"{p.stem:<46} skipped: {exc}")
            continue
        if s is not None:
            all_trials.append(s)
        if s is None or s.n.size < 3:
            print(f"{p.stem:<46} skipped: fewer than three usable segments")
            continue
        trials.append(s)
        x, y, w = centred(s)
        f_sd = float(np.sqrt(np.average(x * x, weights=w)))
        print(f"{s.name:<46} {s.n.size:>4} {int(s.n.sum()):>5} {np.average(s.cadence_hz, weights=w):>9.2f} "
              f"{f_sd:>7.3f} {np.average(s.step_m, weights=w):>8.3f} {slope(x, y, w):>+7.3f}")  # fmt: skip
    if len(trials) < 2:
        print("gait_slope_real: fewer than two usable trials", file=sys.stderr)
        return 2
    g = pooled(trials)
    rng = np.random.default_rng(0)
    boot = np.array([pooled([trials[i] for i in rng.integers(0, len(trials), len(trials))]) for _ in range(2000)])
    lo, hi = np.percentile(boot, [2.5, 97.5])
    per = np.array([slope(*centred(s)) for s in trials])
    print(f"pooled γ {g:+.3f} per Hz (95 % bootstrap over trials {lo:+.3f} … {hi:+.3f}); "
          f"{sum(s.n.size for s in trials)} segments in {len(trials)} trials; "
          f"per-trial γ median {np.nanmedian(per):+.3f}, "
          f"quartiles {np.nanpercentile(per, 25):+.3f} … {np.nanpercentile(per, 75):+.3f}")  # fmt: skip
    routes = between_repetitions(all_trials)
    if len(routes) >= 2:
        picks = (rng.integers(0, len(routes), len(routes)) for _ in range(2000))
        rb = np.array([route_slope([routes[i] for i in pick]) for pick in picks])
        blo, bhi = np.nanpercentile(rb, [2.5, 97.5])
        f_sd = float(np.std(np.concatenate([r[0] for r in routes])))
        print(f"between repetitions of a route: γ {route_slope(routes):+.3f} per Hz (95 % bootstrap over routes "
              f"{blo:+.3f} … {bhi:+.3f}); {sum(r[0].size for r in routes)} repetitions of {len(routes)} routes, "
              f"cadence sd {f_sd:.3f} Hz")  # fmt: skip
    print("caveats: straight-line distances between landmarks (a bending path is longer); detector miscounts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
