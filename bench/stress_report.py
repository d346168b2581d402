"""The stress set beside the default set, walk by walk: which drawn stress goes with a bad match.

    python -m bench.evalset --stress --walks 10          # bench/out/evalset-stress/
    python -m bench.evalset --walks 10                   # bench/out/evalset/ (the same seeds: same routes)
    python -m bench.match_eval --set bench/out/evalset-stress --walks 10
    python -m bench.match_eval --set bench/out/evalset --walks 10
    python -m bench.stress_report                        # reads the two match_eval reports and the manifests

Both sets use walk i of map m with seed ``SEED_BASE[m] + i`` and the same attitude cycle, so each stress walk
has a default twin on the same route with the same pauses. Per walk: the share of steps on the right edge
(whole walk and after GNSS loss), p95 after GNSS loss, PDR steps vs true steps, the confidence and warnings, and
its drawn stress; then the pooled edge share split by each stress option (above / below its median draw, or
with / without).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out"


def _rows(report: dict[str, Any], part: str) -> dict[str, dict[str, Any]]:
    """match_eval per-walk rows of score ``part`` ("maps" or "maps_after_gnss_loss") by walk file name."""
    return {w["name"]: w for m in report[part].values() for w in m["per_walk"]}


def _manifest(set_dir: Path) -> dict[str, dict[str, Any]]:
    man = json.loads((set_dir / "manifest.json").read_text(encoding="utf-8"))
    return {w["walk"]: w for w in man["walks"]}


def split_by(walks: list[dict[str, Any]], key: str) -> tuple[str, list[dict[str, Any]], list[dict[str, Any]]]:
    """(label, walks on one side, the other) of stress option ``key``: with / without for the mid-walk
    posture, else at or above / below the median of the drawn magnitudes (the max |axis| for the gyro bias)."""

    def value(w: dict[str, Any]) -> float:
        v = w["stress"].get(key)
        if v is None:  # a set drawn before the option existed
            return 0.0
        if key in ("gyro_bias_dps", "gyro_scale_error"):
            return float(np.max(np.abs(v)))
        return float(v)

    if key == "attitude_mid":
        return (
            "mid-walk posture: with / without",
            [w for w in walks if key in w["stress"]],
            [w for w in walks if key not in w["stress"]],
        )
    med = float(np.median([value(w) for w in walks]))
    return (
        f"{key} >= / < {med:.3g}",
        [w for w in walks if value(w) >= med],
        [w for w in walks if value(w) < med],
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stress-set", type=Path, default=OUT / "evalset-stress")
    ap.add_argument("--default-set", type=Path, default=OUT / "evalset")
    ap.add_argument("--pdr", default="default", help="the match_eval report's PDR tag (default 'default')")
    a = ap.parse_args(argv)
    paths = [OUT / f"match_eval-{a.pdr}-{s.name}.json" for s in (a.stress_set, a.default_set)]
    for p in paths:
        if not p.exists():
            print(f"stress_report: {p} is missing; run bench.match_eval on that set first", file=sys.stderr)
            return 2
    rep_s, rep_d = (json.loads(p.read_text(encoding="utf-8")) for p in paths)
    man_s = _manifest(a.stress_set)
    whole_s, lost_s = _rows(rep_s, "maps"), _rows(rep_s, "maps_after_gnss_loss")
    whole_d, lost_d = _rows(rep_d, "maps"), _rows(rep_d, "maps_after_gnss_loss")
    walks = []
    for name, m in man_s.items():
        if name not in whole_s:
            continue
        w, lo = whole_s[name], lost_s[name]
        twin = whole_d.get(name)
        walks.append({
            "walk": name, "attitude": m["attitude"], "stress": m["stress"], "true_steps": m["steps"],
            "track_steps": w.get("track_steps", -1), "edge": w["edge_correct"], "edge_lost": lo["edge_correct"],
            "p95_lost": lo["error_p95_m"], "confidence": w.get("confidence"), "warnings": w.get("warnings", []),
            "widened": w.get("widened", False), "twin_edge": twin["edge_correct"] if twin else float("nan"),
            "twin_edge_lost": lost_d[name]["edge_correct"] if twin else float("nan"),
        })  # fmt: skip
    failed = sorted(set(man_s) - set(whole_s))
    walks.sort(key=lambda w: w["edge"])
    print(f"stress_report  {len(walks)} stress walks matched, {len(failed)} failed; twins from {a.default_set.name}")
    print(f"{'walk':<36} {'att':<6} {'mid':<12} {'edge%':>6} {'twin%':>6} {'lost%':>6} {'p95 m':>6} "
          f"{'steps':>11} {'conf':>5} {'gyro°/s':>7} {'L1':>5} {'lag':>4} {'lp s':>4}  warnings")  # fmt: skip
    for w in walks:
        st = w["stress"]
        mid = f"{st['attitude_mid']}@{st['attitude_mid_span'][0]:.2f}" if "attitude_mid" in st else "-"
        print(
            f"{w['walk']:<36} {w['attitude']:<6} {mid:<12} {100 * w['edge']:6.1f} {100 * w['twin_edge']:6.1f} "
            f"{100 * w['edge_lost']:6.1f} {w['p95_lost']:6.1f} {w['track_steps']:>5}/{w['true_steps']:<5} "
            f"{w['confidence'] if w['confidence'] is not None else float('nan'):5.2f} "
            f"{max(abs(v) for v in st['gyro_bias_dps']):7.2f} {st['step_l1_m_per_hz']:5.2f} {st['gnss_lag_s']:4.1f} "
            f"{st['gnss_smoothing_s']:4.0f}  " + ("; ".join(w["warnings"]) or "-")
        )
    for name in failed:
        print(f"  failed {name}")
    print("pooled edge share (mean of walks, %) split by each stress option: one side / the other")
    for key in ("attitude_mid", "gyro_bias_dps", "gyro_scale_error", "step_l1_m_per_hz", "gnss_lag_s",
                "gnss_smoothing_s", "handling_start_s", "handling_end_s", "calibration_s"):  # fmt: skip
        label, one, other = split_by(walks, key)

        def mean(ws: list[dict[str, Any]], k: str) -> float:
            return 100 * float(np.mean([w[k] for w in ws])) if ws else float("nan")

        print(
            f"  {label:<36} whole {mean(one, 'edge'):5.1f} / {mean(other, 'edge'):5.1f}   after loss "
            f"{mean(one, 'edge_lost'):5.1f} / {mean(other, 'edge_lost'):5.1f}   ({len(one)} / {len(other)} walks)"
        )
    print(f"warnings by kind on walks below / at or above {100 * LOW:.0f} % on the right edge (whole walk), "
          "and the median confidence of each side")  # fmt: skip
    for label, ws in (("stress", walks), ("default twins", twins(rep_d))):
        low = [w for w in ws if w["edge"] < LOW]
        high = [w for w in ws if w["edge"] >= LOW]
        kinds = {k: (sum(kind_of(w, k) for w in low), sum(kind_of(w, k) for w in high)) for k in WARNING_KINDS}
        conf = [float(np.median([w["confidence"] for w in g])) if g else float("nan") for g in (low, high)]
        print(
            f"  {label:<14} {len(low)} / {len(high)} walks; any warning {sum(bool(w['warnings']) for w in low)} / "
            f"{sum(bool(w['warnings']) for w in high)}; "
            + "; ".join(f"{k} {a} / {b}" for k, (a, b) in kinds.items())
            + f"; any but unpinned {sum(informative(w) for w in low)} / {sum(informative(w) for w in high)}"
            + f"; confidence {conf[0]:.2f} / {conf[1]:.2f}"
        )
    return 0


#: Below this share of steps on the right edge a walk counts as badly matched (as match_eval's LOW_EDGE_SHARE).
LOW = 0.8
#: Warning kinds of :mod:`navpdr.matching.confidence`, by a word of their text.
WARNING_KINDS = {"heading check": "heading check", "flat evidence": "flat", "unexplained": "not explained",
                 "unpinned": "without a turn"}  # fmt: skip


def kind_of(w: dict[str, Any], kind: str) -> bool:
    """Whether walk row ``w`` carries a warning of ``kind`` (a key of :data:`WARNING_KINDS`)."""
    return any(WARNING_KINDS[kind] in x for x in w["warnings"])


def informative(w: dict[str, Any]) -> bool:
    """Whether walk row ``w`` carries a warning other than "unpinned" (which a turn-free street alone raises)."""
    return any(kind_of(w, k) for k in WARNING_KINDS if k != "unpinned")


def twins(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The default set's per-walk rows (whole walk) as the report's walk rows: edge, confidence, warnings."""
    return [
        {"edge": w["edge_correct"], "confidence": w.get("confidence"), "warnings": w.get("warnings", [])}
        for m in report["maps"].values()
        for w in m["per_walk"]
    ]


if __name__ == "__main__":
    sys.exit(main())
