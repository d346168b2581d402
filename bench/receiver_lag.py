"""What the PDR learns of the GNSS receiver, walk by walk, against what the simulator drew.

    python -m bench.receiver_lag --set bench/out/evalset-stress --walks 10 [--skip 10] [--jobs 2] [--quiet]

Per walk of an evaluation set (a folder with ``manifest.json``, as ``bench.evalset`` writes it): the receiver
model fusion's calibration determined (``gnss_delay``: delay d, low-pass τ, used), the simulated receiver (the
stress draw's ``gnss_lag_s`` and ``gnss_smoothing_s``; 0 on the default set), and the PDR's step length
against the truth, true / PDR distance (``bench.match_eval.true_scale_track``); a best plain delay that the onset
test refused is shown as ``refused d``. The summary: how many walks got a plain delay or a low-pass, and the
median and p90 of |true / PDR − 1| split by what was determined. ``--skip K --walks N``: walks K..K+N−1 per map
(e.g. the held-out walks 10–19 of a 20-walk set).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.evalset import first_walks_per_map


def one(job: tuple[str, str]) -> dict[str, Any]:
    """One walk (set folder, walk path in it): the PDR's receiver model and its step length vs the truth."""
    from bench.match_eval import true_scale_track
    from navpdr.errors import NavpdrError
    from navpdr.matching.match import matching_pdr_config
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    set_dir, rel = job
    truth = json.loads((Path(set_dir) / rel.replace(".csv", ".truth.json")).read_text(encoding="utf-8"))
    try:
        pdr = run(read_walk(Path(set_dir) / rel), matching_pdr_config())
    except NavpdrError as exc:
        return {"walk": rel, "failed": str(exc)}
    lag = pdr.collection.get("gnss_delay") or {}
    return {"walk": rel, "lag": lag, "true_scale": float(true_scale_track(pdr.track, truth)[1])}


def kind(lag: dict[str, Any]) -> str:
    """What the PDR determined: "low-pass", "delay" or "none"."""
    if not lag.get("used"):
        return "none"
    return "low-pass" if lag.get("smoothing_s") else "delay"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", type=Path, required=True, help="evaluation set folder (with manifest.json)")
    ap.add_argument("--walks", type=int, default=None, help="first N walks per map (default: all)")
    ap.add_argument("--skip", type=int, default=0, help="skip the first K walks per map (default 0)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--quiet", action="store_true", help="the summary only")
    args = ap.parse_args()
    manifest = json.loads((args.set / "manifest.json").read_text(encoding="utf-8"))
    walks = first_walks_per_map(manifest, args.walks, args.skip)
    jobs = [(str(args.set), w["walk"]) for w in walks]
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        rows = list(ex.map(one, jobs))
    drawn = {w["walk"]: w.get("stress", {}) for w in walks}
    by_kind: dict[str, list[float]] = {}
    for r in rows:
        if "failed" in r:
            print(f"{r['walk']:<34} failed: {r['failed']}")
            continue
        lag, st = r["lag"], drawn[r["walk"]]
        by_kind.setdefault(kind(lag), []).append(abs(r["true_scale"] - 1.0))
        if not args.quiet:
            found = f"d {lag.get('delay_s', 0):4.1f} s  tau {lag.get('smoothing_s', 0):4.1f} s"
            if lag.get("reason"):
                found += f"  (refused d {lag.get('fitted_delay_s', 0):4.1f} s)"
            sim = f"lag {st.get('gnss_lag_s', 0):4.2f} s, tau {st.get('gnss_smoothing_s', 0):4.1f} s"
            print(f"{r['walk']:<34} {kind(lag):<8} {found}  (drawn: {sim})  true/PDR {r['true_scale']:.3f}")
    allv = [v for vs in by_kind.values() for v in vs]
    print(f"{len(allv)} walks: " + ", ".join(f"{k} {len(v)}" for k, v in sorted(by_kind.items())))
    for k, v in sorted(by_kind.items()) + [("all", allv)]:
        a = 100 * np.asarray(v)
        med, p90 = np.median(a), np.percentile(a, 90)
        print(f"  {k:<8} |true / PDR - 1| median {med:.2f} %, p90 {p90:.2f} %  ({a.size} walks)")


if __name__ == "__main__":
    main()
