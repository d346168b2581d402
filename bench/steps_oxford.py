"""Step detectors on the Oxford step-counter benchmark, per file: the study's or the robust one.

Run: ``python -m bench.steps_oxford [--data ../shared/data] [--detector paper|robust] [--rate HZ]``.

* ``paper`` (default): the study's detector (``navpdr steps`` defaults), which learns on the first half of the
  walking time and counts over the whole recording;
* ``robust``: :func:`navpdr.pdr.robust_steps.detect_steps_robust` (the fusion method's, default config), with
  where in time its count departs from the reference: steps before the first (``lead``) and after the last
  (``tail``) reference step, the difference in between (``body``), and the 10-s bin with the largest
  |detected − reference| difference (``worst bin``).

Every optimisation recording and every validation file, read with ``navpdr.readers``; |error| % against the
ground-truth steps as given; median and 90th percentile per set.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from navpdr.errors import NavpdrError
from navpdr.pdr import PdrConfig, count_steps
from navpdr.pdr.robust_steps import detect_steps_robust
from navpdr.readers import read_any
from navpdr.walk import FloatArray

ROOT = Path(__file__).resolve().parents[1]
BIN_S = 10.0


def recordings(data: Path) -> list[Path]:
    """Optimisation folders and validation CSVs of the Oxford benchmark, sorted."""
    base = data / "walks" / "oxford"
    opt = sorted(p for p in (base / "optimisation").iterdir() if p.is_dir())
    val = sorted(p for p in (base / "validation").glob("*.csv"))
    return [*opt, *val]


def where(t_det_s: FloatArray, t_ref_s: FloatArray, duration_s: float) -> str:
    """Lead, tail, body difference and the worst 10-s bin of detected vs reference step times (seconds)."""
    lead = int((t_det_s < t_ref_s[0] - 0.3).sum())
    tail = int((t_det_s > t_ref_s[-1] + 0.3).sum())
    body = int(((t_det_s >= t_ref_s[0] - 0.3) & (t_det_s <= t_ref_s[-1] + 0.3)).sum()) - int(t_ref_s.size)
    edges = np.arange(0.0, duration_s + BIN_S, BIN_S)
    d = np.histogram(t_det_s, edges)[0] - np.histogram(t_ref_s, edges)[0]
    k = int(np.argmax(np.abs(d)))
    return f"{lead:>4} {tail:>4} {body:>+5} {edges[k]:>5.0f}-{edges[k + 1]:<4.0f}s {d[k]:>+3}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--detector", choices=("paper", "robust"), default="paper", help="which step detector")
    ap.add_argument("--rate", type=float, default=None, help="paper detector rate in Hz (default: PdrConfig's)")
    args = ap.parse_args()
    config = PdrConfig(method="paper")
    if args.rate is not None:
        config = replace(config, acc_rate_hz=args.rate if args.rate > 0 else None)
    if args.detector == "paper":
        print(f"config: acc_rate_hz={config.acc_rate_hz}, reject_sigma={config.reject_sigma}, "
              f"calibrate_fraction={config.calibrate_fraction}")  # fmt: skip
        print(f"{'recording':<42} {'set':<5} {'steps':>5} {'truth':>5} {'error %':>8}")
    else:
        print("robust detector, default RobustStepConfig")
        print(f"{'recording':<42} {'set':<5} {'steps':>5} {'truth':>5} {'error %':>8} "
              f"{'lead':>4} {'tail':>4} {'body':>5} {'worst bin':>12}")  # fmt: skip
    groups: dict[str, list[float]] = {"opt": [], "val": []}
    for path in recordings(args.data):
        kind = "opt" if path.is_dir() else "val"
        try:
            walk, _ = read_any(path, "oxford")
            ref = walk.ref_steps_t_s
            detail = ""
            if args.detector == "paper":
                r = count_steps(walk, config)
                steps, truth = r.steps, r.truth
            else:
                rr = detect_steps_robust(walk.acc)
                steps, truth = rr.count, None if ref is None else int(ref.size)
                if ref is not None and ref.size:
                    detail = " " + where(rr.t_s, ref, walk.acc.duration_s)
        except NavpdrError as exc:
            print(f"{path.name:<42} {kind:<5} error: {exc}")
            continue
        if not truth:
            print(f"{path.name:<42} {kind:<5} {steps:>5}     -        -")
            continue
        error_pct = 100.0 * (steps - truth) / truth
        groups[kind].append(abs(error_pct))
        print(f"{path.name:<42} {kind:<5} {steps:>5} {truth:>5} {error_pct:>+8.1f}{detail}")
    every = groups["opt"] + groups["val"]
    print()
    for name, vals in (("optimisation", groups["opt"]), ("validation", groups["val"]), ("all", every)):
        if vals:
            v = np.asarray(vals)
            med, p90 = np.median(v), np.percentile(v, 90)
            print(f"{name:<13} n={v.size:>2}  median |error| {med:5.1f} %   90th percentile {p90:5.1f} %")


if __name__ == "__main__":
    main()
