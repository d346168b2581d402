"""The study's PDR (``navpdr track`` defaults) on every real outdoor walk: bjtu ×2, ethz, shanghai ×3.

Run: ``python -m bench.pdr_real [--data ../shared/data]``. Reads the recordings with ``navpdr.readers``, runs
:func:`navpdr.pdr.run` with the default :class:`~navpdr.pdr.PdrConfig` (what ``navpdr track WALK`` does) and
prints one row per walk: calibration window, steps, step length, PDR distance, error vs GNSS after the window.
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

from navpdr.errors import NavpdrError
from navpdr.pdr import PdrConfig, run
from navpdr.pdr.calibration import SphereFit
from navpdr.readers import read_any

ROOT = Path(__file__).resolve().parents[1]
WALKS = (
    "bjtu/2022-04-08_15-47-51.csv",
    "bjtu/2022-04-08_16-05-16.csv",
    "ethz",
    "shanghai/2017_4_13_test_ZTE_halfcirlce.log",
    "shanghai/2017_4_28_1.log",
    "shanghai/2017_4_28_3.log",
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--mag-calibration", default="window", choices=["window", "none"], help="hard-iron fit mode")
    args = ap.parse_args()
    config = PdrConfig(method="paper", mag_calibration=args.mag_calibration)
    print(f"config: {config}")
    head = (
        f"{'walk':<44} {'calib s':>13} {'steps':>5} {'W m':>5} {'PDR m':>6} {'GNSS m':>6} {'final m':>7} "
        f"{'p95 m':>6} {'p95 %':>6} {'D°W':>5} {'r µT':>5} {'cond':>7}"
    )
    print(head)
    print("-" * len(head))
    pct: list[float] = []
    for rel in WALKS:
        path = args.data / "walks" / rel
        try:
            walk, _ = read_any(path)
            r = run(walk, config)
        except NavpdrError as exc:
            print(f"{rel:<44} error: {exc}")
            continue
        e = r.error_m or {}
        ref = r.reference_path_m or math.nan
        p95 = e.get("p95", math.nan)
        p = 100 * p95 / ref if ref > 0 else math.nan
        pct.append(p)
        w0, w1 = r.calibration_window_s
        fit = r.mag_fit
        radius = f"{fit.radius_ut:5.1f}" if isinstance(fit, SphereFit) else "    -"
        cond = f"{fit.condition:7.1e}" if fit else "      -"
        print(
            f"{rel:<44} {w0:6.1f}-{w1:6.1f} {len(r.track):>5} {r.step_length.step_length_m:5.2f} "
            f"{r.track.distance_m:6.1f} {ref:6.1f} {e.get('final', math.nan):7.1f} {p95:6.1f} {p:6.1f} "
            f"{r.declination.west_deg:5.2f} {radius} {cond}"
        )
    if pct:
        print(f"\np95 error as % of the GNSS path after the window: median {statistics.median(pct):.1f} %, "
              f"max {max(pct):.1f} % over {len(pct)} walks")  # fmt: skip
    print("steps = PDR steps after the start fix; W = mean step length; GNSS m = GNSS path after the window;")
    print("errors vs phone GNSS after the calibration window (itself off by metres); D = declination, west-positive;")
    print("r, cond = hard-iron sphere radius and normal-matrix condition number (walking-only fits are ill-posed).")


if __name__ == "__main__":
    main()
