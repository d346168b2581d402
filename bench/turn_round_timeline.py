"""One simulated walk's filter run, step by step, against its truth: where the weight is and how much of it is
turning round (the turn in progress, ``MatchConfig.motion.turn_round_steps``).

For every step between two times: the PDR heading and the true one (degrees), the share of particle weight
within :data:`NEAR_M` of the true position, of it also heading within 60° of the true heading, the share
turning round and turning near the truth, the heaviest particle's distance from the truth (m), its turn
steps and calm steps, the weighted mean distance (m), and the true decisions of the step. The run is the one
``navpdr match`` makes as run ``--run`` of seed ``--seed`` (``MatchConfig.for_run``, the heading prior widened
as ``match_walk`` widens it), the walk matched blind. The walks are those of ``bench.evalset``'s sets
(``bench/out/<set>/<walk>.csv``; their truth gives east/north per step); ``bench.match_timeline`` is the same
for the independent walks.

    python -m bench.evalset --stress --stress-only turnback --walks 10 --jobs 1
    python -m bench.turn_round_timeline --set evalset-stress-turnback --walk hieizan/hieizan-008 \
        --config turn_round_steps=16,turn_round_settle_steps=3 --from 25 --to 40
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from bench._config import add_run_args, run_config

ROOT = Path(__file__).resolve().parents[1]
FloatArray = npt.NDArray[np.float64]
#: Metres from the true position within which a particle counts as near it.
NEAR_M = 5.0


def _truth_arrays(truth: dict[str, Any]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(t s, east m, north m, heading deg) of every true step."""
    steps = truth["steps"]
    t, e, n, h = (np.array([s[k] for s in steps], dtype=float) for k in ("t", "e", "n", "heading_deg"))
    return t, e, n, h


def main(argv: list[str] | None = None) -> int:
    from navpdr.matching import _kernels as k_
    from navpdr.matching.core import FilterRun
    from navpdr.matching.match import filter_start, matching_pdr_config, offline_inputs
    from navpdr.matching.network import graph_of
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run as pdr_run
    from navpdr.walk import read_walk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="evalset-stress-turnback", help="set folder under bench/out")
    ap.add_argument("--walk", default="hieizan/hieizan-008", help="walk, as MAP/NAME without .csv")
    add_run_args(ap)
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="first time shown, s")
    ap.add_argument("--to", dest="t1", type=float, default=1e9, help="last time shown, s")
    a = ap.parse_args(argv)
    folder = ROOT / "bench" / "out" / a.set
    walk = replace(read_walk(folder / f"{a.walk}.csv"), ref=None, ref_steps_t_s=None)
    truth = json.loads((folder / f"{a.walk}.truth.json").read_text(encoding="utf-8"))
    net = WalkNetwork.load(ROOT / "maps" / f"{a.walk.split('/')[0]}.graphml")
    pdr = pdr_run(walk, matching_pdr_config())
    cfg, _ = run_config(a, pdr.collection)
    g = graph_of(net)
    inputs = offline_inputs(pdr.track, net, walk.gnss, cfg)
    run = FilterRun(g, cfg, filter_start(pdr.track, net, cfg), len(inputs) + 1, pooled=False)
    gf, gi, dims = k_.pack_graph(g)
    ts, te, tn, th = _truth_arrays(truth)
    for s in inputs:
        run.step(s)
        if not a.t0 <= s.t_s <= a.t1:
            continue
        fs, st = run.pf._fs, run.pf._st
        w = fs[k_.W]
        xy = k_.point(gf, gi, dims, st[k_.EDGE], fs[k_.OFF])
        j = int(np.argmin(np.abs(ts - s.t_s)))
        d = np.hypot(xy[:, 0] - te[j], xy[:, 1] - tn[j])
        trv = k_.travel_bearing(gf, gi, dims, st[k_.EDGE], fs[k_.OFF], st[k_.DIR])
        along = np.abs((trv - th[j] + 180.0) % 360.0 - 180.0) < 60.0
        turning, near = fs[k_.TURN] != 0.0, d < NEAR_M
        b = int(np.argmax(w))
        dec = " ".join(f"{x['turn']}@{x['node']}" for x in truth["decisions"] if abs(x["t"] - s.t_s) < 0.4)
        print(
            f"{s.t_s:7.1f} s hd {s.heading_deg:6.1f} true {th[j]:6.1f} | near {w[near].sum():.3f} "
            f"near+dir {w[near & along].sum():.3f} turning {w[turning].sum():.3f} turn&near "
            f"{w[turning & near].sum():.3f} | best d {d[b]:5.1f} turn {fs[k_.TURN, b]:.0f} calm "
            f"{fs[k_.TCALM, b]:.0f} | wmean d {np.sum(w * d):6.1f} {dec}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
