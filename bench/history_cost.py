"""What pruning the filter history costs in CPU: one run and its decoding, full history against pruned.

    python -m bench.history_cost [--minutes 10,60] [--map kusatsu] [--repeat 2] [--json]

For each walk of :mod:`bench.match_memory` (simulated once, cached in ``bench/out/memory/``) the PDR runs once,
then, on one pinned core in this process, the first filter run of ``navpdr match`` is made and decoded
(``match.extract``) with a full :class:`~navpdr.matching.filter.History` (``FilterRun``, not pooled) and with
a :class:`~navpdr.matching.history.PrunedRun`, alternately, ``--repeat`` times each; the figures are the least
CPU seconds (``time.process_time``) of each, with the pruned run's entries, checkpoints and decisions. The
two decodings are checked equal (positions, edges, support, decisions).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from bench._measure import ROOT, machine, pin_one_core
from bench.match_memory import MAPS, walk_file


def _one(track: Any, net: Any, gnss: Any, repeat: int) -> dict[str, Any]:
    from navpdr.matching import MatchConfig
    from navpdr.matching.core import FilterRun
    from navpdr.matching.history import PrunedRun
    from navpdr.matching.match import extract, filter_start, offline_inputs
    from navpdr.matching.network import graph_of

    cfg = MatchConfig()
    g = graph_of(net)
    start = filter_start(track, net, cfg)
    inputs = offline_inputs(track, net, gnss, cfg)
    best: dict[str, float] = {"full": float("inf"), "pruned": float("inf")}
    out: dict[str, Any] = {}
    for _ in range(repeat):
        c0 = time.process_time()
        full = FilterRun(g, cfg, start, len(inputs) + 1, pooled=False)
        for s in inputs:
            full.step(s)
        a = extract(track, net, full.hist, g, cfg, gnss)
        best["full"] = min(best["full"], time.process_time() - c0)
        del full
        c0 = time.process_time()
        pruned = PrunedRun(g, cfg, start, inputs).run()
        b = extract(track, net, pruned, g, cfg, gnss)
        best["pruned"] = min(best["pruned"], time.process_time() - c0)
        same = all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("lat_deg", "lon_deg", "edge", "support"))
        if not (same and a.decisions == b.decisions):
            raise SystemExit("history_cost: the pruned run decoded differently from the full one")
        out = {"steps": len(track), "decisions": len(b.decisions), "entries": pruned.hist.entries,
               "entries_share": round(pruned.hist.entries / ((len(track) + 1) * cfg.particles.n_particles), 4),
               "checkpoints": len(pruned.checkpoints)}  # fmt: skip
    out["full_cpu_s"], out["pruned_cpu_s"] = round(best["full"], 3), round(best["pruned"], 3)
    out["overhead_pct"] = round(100.0 * (best["pruned"] / best["full"] - 1.0), 1)
    return out


def measure(map_name: str, minutes: list[int], repeat: int) -> dict[str, Any]:
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    pin_one_core()
    net = WalkNetwork.load(ROOT / MAPS[map_name])
    rows = []
    for m in minutes:
        walk = read_walk(walk_file(map_name, m))
        pdr = run(walk, matching_pdr_config())
        rows.append({"minutes_asked": m, **_one(pdr.track, net, walk.gnss, repeat)})
    return {"measure": "history_cost", "map": MAPS[map_name], "repeat": repeat, "machine": machine(), "walks": rows}


def report(r: dict[str, Any]) -> str:
    lines = [f"one filter run + decoding, full vs pruned history, {r['map']} (least CPU of {r['repeat']}, one core)"]
    lines.append("  minutes  steps  decisions  full cpu s  pruned cpu s  overhead  entries kept  checkpoints")
    for w in r["walks"]:
        lines.append(
            f"  {w['minutes_asked']:>7} {w['steps']:>6} {w['decisions']:>10} {w['full_cpu_s']:>11.2f} "
            f"{w['pruned_cpu_s']:>13.2f} {w['overhead_pct']:>8.1f}% {100 * w['entries_share']:>12.1f}% "
            f"{w['checkpoints']:>12}"
        )
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1min']} (shared with other work)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.history_cost", description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", default="10,60", help="walk lengths in minutes, comma-separated")
    ap.add_argument("--map", default="kusatsu", choices=sorted(MAPS))
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    r = measure(a.map, [int(v) for v in a.minutes.split(",")], max(a.repeat, 1))
    print(json.dumps(r, indent=2) if a.json else report(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
