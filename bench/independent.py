"""The default pipeline on walks nobody here tuned on: ``../shared/data/sim-independent`` (12 walks).

Each walk is matched blind, as ``navpdr match WALK --map maps/MAP.graphml --json`` would match it with its
``ref_*`` columns removed, then scored against its truth file (edges, turn decisions, position error). Per walk
and pooled: share of steps on the right edge, decision precision / recall, position p50 / p95, and whether the
match carries a warning (every walk under 80 % on the right edge must). These walks come from a simulator that
is not navpdr's; they find failure classes and are never used to choose a default.

Run: ``python -m bench.independent [--data ../shared/data] [--jobs 2] [--pdr fusion|paper] [--seed 0]
[--seeds N]``. With ``--seeds N`` the matcher runs with seeds ``seed .. seed + N - 1`` and the table ends with
each seed's pooled line and their mean and range: on twelve walks one walk's swing moves the pooled figures
by a point, so a change is judged on several seeds. Figures go to stdout and to
``bench/out/independent-<pdr>.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

from bench._config import parse_config

ROOT = Path(__file__).resolve().parents[1]
#: A walk under this share of steps on the right edge must carry a warning.
WARN_BELOW = 0.80


def _one(job: tuple[str, str, str, int]) -> dict[str, Any]:
    """Match one blind walk and score it: (walk csv, truth json, map graphml, seed) -> a JSON-ready row."""
    from navpdr.matching import MatchConfig
    from navpdr.matching.match import match_walk, matching_pdr_config
    from navpdr.matching.score import score_walk
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    walk_path, truth_path, map_path, seed = job
    walk = read_walk(walk_path)
    blind = replace(walk, ref=None, ref_steps_t_s=None)
    net = WalkNetwork.load(map_path)
    t0 = time.perf_counter()
    pdr = matching_pdr_config(_PDR)
    res, _track = match_walk(blind, net, MatchConfig().updated(**_CONFIG, seed=seed), pdr)
    secs = time.perf_counter() - t0
    match = res.to_json()
    truth = json.loads(Path(truth_path).read_text(encoding="utf-8"))
    s = score_walk(match, truth, Path(walk_path).stem)
    sj = score_walk(match, truth, Path(walk_path).stem, junctions=True)
    warnings = list(match.get("warnings") or [])
    return {
        "walk": Path(walk_path).stem,
        "edge": s.edge_correct,
        "precision": s.precision,
        "recall": s.recall,
        "decisions": [s.decisions_correct, s.decisions_matched, s.decisions_true],
        "junctions": [sj.decisions_correct, sj.decisions_matched, sj.decisions_true],
        "p50_m": s.error_p50_m,
        "p95_m": s.error_p95_m,
        "raw_p95_m": s.raw_error_p95_m,
        "confidence": match.get("confidence"),
        "warnings": warnings,
        "seconds": round(secs, 2),
    }


_PDR = "fusion"


#: MatchConfig overrides of every match (``--config``).
_CONFIG: dict[str, Any] = {}


def _init(pdr: str, config: str = "") -> None:
    global _PDR, _CONFIG
    _PDR = pdr
    _CONFIG = parse_config(config)


def jobs(data: Path, seed: int) -> list[tuple[str, str, str, int]]:
    """(walk, truth, map, seed) for every walk of ``data/sim-independent``, map = the name before the number."""
    folder = data / "sim-independent"
    out = []
    for csv in sorted(folder.glob("*.csv")):
        map_name = csv.stem.rsplit("-", 1)[0]
        out.append((str(csv), str(csv.with_suffix(".truth.json")), str(ROOT / "maps" / f"{map_name}.graphml"), seed))
    return out


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Pooled figures: mean edge share, decision P / R pooled over walks (and by the junction scoring,
    ``navpdr.matching.score.one_per_junction``, when the rows carry ``junctions``), median walk p95, warning
    coverage."""
    c = sum(r["decisions"][0] for r in rows)
    m = sum(r["decisions"][1] for r in rows)
    t = sum(r["decisions"][2] for r in rows)
    low = [r for r in rows if r["edge"] < WARN_BELOW]
    junction: dict[str, float] = {}
    if all("junctions" in r for r in rows):
        jc, jm, jt = (sum(r["junctions"][i] for r in rows) for i in range(3))
        junction = {"junction_precision": jc / jm if jm else math.nan, "junction_recall": jc / jt if jt else math.nan}
    return {
        **junction,
        "walks": len(rows),
        "edge_mean": statistics.fmean(r["edge"] for r in rows),
        "precision": c / m if m else math.nan,
        "recall": c / t if t else math.nan,
        "median_walk_p95_m": statistics.median(r["p95_m"] for r in rows),
        "walks_under_80": len(low),
        "walks_under_80_warned": sum(1 for r in low if r["warnings"]),
    }


def _table(rows: list[dict[str, Any]]) -> None:
    head = f"{'walk':<20} {'edge %':>7} {'P %':>6} {'R %':>6} {'p50 m':>7} {'p95 m':>7} {'raw p95':>8} {'conf':>5}"
    head += "  warnings"
    print(head)
    print("-" * len(head))
    for r in rows:
        conf = "-" if r["confidence"] is None else f"{r['confidence']:.2f}"
        print(
            f"{r['walk']:<20} {100 * r['edge']:7.1f} {100 * r['precision']:6.1f} {100 * r['recall']:6.1f} "
            f"{r['p50_m']:7.2f} {r['p95_m']:7.2f} {r['raw_p95_m']:8.1f} {conf:>5}  {'; '.join(r['warnings'])[:80]}"
        )


def _line(s: dict[str, Any], label: str) -> str:
    junction = ""
    if "junction_precision" in s:
        junction = f" (junction scoring P {100 * s['junction_precision']:.1f} % / R {100 * s['junction_recall']:.1f} %)"
    return (
        f"{s['walks']} walks, {label}: edge {100 * s['edge_mean']:.1f} %, "
        f"P {100 * s['precision']:.1f} % / R {100 * s['recall']:.1f} %{junction}, median walk p95 "
        f"{s['median_walk_p95_m']:.2f} m; "
        f"walks under 80 %: {s['walks_under_80']}, of them warned: {s['walks_under_80_warned']}"
    )


def _over_seeds(per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean and (min, max) over seeds of each pooled figure."""
    keys = [k for k in ("edge_mean", "precision", "recall", "junction_precision", "junction_recall",
            "median_walk_p95_m") if all(k in s for s in per_seed)]  # fmt: skip
    return {k: {"mean": statistics.fmean(s[k] for s in per_seed), "range": [min(s[k] for s in per_seed),
                max(s[k] for s in per_seed)]} for k in keys}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--pdr", default="fusion", choices=["fusion", "paper"], help="the PDR method behind the matcher")
    ap.add_argument("--seed", type=int, default=0, help="matcher seed (the first one with --seeds)")
    ap.add_argument("--seeds", type=int, default=1, help="how many matcher seeds to run, from --seed on")
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")
    args = ap.parse_args()
    seeds = list(range(args.seed, args.seed + max(1, args.seeds)))
    if not jobs(args.data, args.seed):
        raise SystemExit(f"no walks in {args.data / 'sim-independent'}")
    runs: list[tuple[int, list[dict[str, Any]], dict[str, Any]]] = []
    with ProcessPoolExecutor(args.jobs, initializer=_init, initargs=(args.pdr, args.config)) as ex:
        for seed in seeds:
            rows = list(ex.map(_one, jobs(args.data, seed)))
            runs.append((seed, rows, summarise(rows)))
    _table(runs[0][1])
    print()
    for seed, _rows, s in runs:
        print(_line(s, f"PDR {args.pdr}, seed {seed}"))
    result: dict[str, Any] = {"summary": runs[0][2], "walks": runs[0][1]}
    if len(runs) > 1:
        agg = _over_seeds([s for _seed, _rows, s in runs])
        result["seeds"] = {"seeds": seeds, "per_seed": [s for _seed, _rows, s in runs], "over_seeds": agg}
        print(
            f"over {len(runs)} seeds, mean (min-max): edge {100 * agg['edge_mean']['mean']:.1f} % "
            f"({100 * agg['edge_mean']['range'][0]:.1f}-{100 * agg['edge_mean']['range'][1]:.1f}), "
            f"P {100 * agg['precision']['mean']:.1f} %, R {100 * agg['recall']['mean']:.1f} % "
            f"(junction scoring P {100 * agg['junction_precision']['mean']:.1f} %, "
            f"R {100 * agg['junction_recall']['mean']:.1f} %), "
            f"median walk p95 {agg['median_walk_p95_m']['mean']:.2f} m "
            f"({agg['median_walk_p95_m']['range'][0]:.2f}-{agg['median_walk_p95_m']['range'][1]:.2f})"
        )
    tag = "".join(f"-{kv.replace('=', '')}" for kv in args.config.split(",") if kv)
    out = ROOT / "bench" / "out" / f"independent-{args.pdr}{tag}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
