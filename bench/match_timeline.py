"""One independent walk's filter run, step by step, against its truth: why a match goes wrong and stays wrong.

For every step between two times: the PDR heading (degrees) and step length (m), the row of the lineage of the
run's heaviest final particle (edge by its OSM end nodes, direction ±1, offset metres from u, node crossed,
heading bias degrees), the true edge walked (u -> v) and the share of the particle weight on it (0 when the
filter has lost every hypothesis on the true edge: particle depletion), and the step's log mean likelihood.
The run is the one ``navpdr match`` makes as run ``--run`` of seed ``--seed`` (``MatchConfig.for_run``), with
the heading prior widened when the PDR's heading check failed, as ``match_walk`` does; the walk is matched
blind (its ``ref_*`` columns dropped).

Run: ``python -m bench.match_timeline --walk kyoto-station-102 --seed 0 --run 0 --from 320 --to 400``
(``--config key=value,...`` MatchConfig overrides, as ``bench.independent``).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench._config import add_run_args, run_config
from bench.independent import ROOT


def main() -> None:
    from navpdr.matching.match import matching_pdr_config, run_filter
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run as pdr_run
    from navpdr.walk import read_walk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--walk", default="kyoto-station-102", help="walk name in sim-independent")
    add_run_args(ap)
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="first time shown, s")
    ap.add_argument("--to", dest="t1", type=float, default=1e9, help="last time shown, s")
    args = ap.parse_args()
    folder = args.data / "sim-independent"
    walk = replace(read_walk(folder / f"{args.walk}.csv"), ref=None, ref_steps_t_s=None)
    truth = json.loads((folder / f"{args.walk}.truth.json").read_text(encoding="utf-8"))
    net = WalkNetwork.load(ROOT / "maps" / f"{args.walk.rsplit('-', 1)[0]}.graphml")
    pdr = pdr_run(walk, matching_pdr_config("fusion"))
    cfg, widened = run_config(args, pdr.collection)
    hist, g = run_filter(pdr.track, net, walk.gnss, cfg)
    ids = np.asarray(net.node_ids, dtype=np.int64)
    ends = zip(g.edge_u.tolist(), g.edge_v.tolist(), strict=True)
    key = {tuple(sorted((int(ids[u]), int(ids[v])))): e for e, (u, v) in enumerate(ends)}
    print(f"{args.walk}, seed {args.seed}, run {args.run}: heading prior widened {widened}; "
          f"mean log-likelihood per step {float(np.mean(hist.loglik[1:])):.3f}")  # fmt: skip
    t_true = np.array([float(s["t"]) for s in truth["steps"]])
    lin = hist.lineage(int(np.argmax(hist.weight[-1])))
    track = pdr.track
    for k in np.flatnonzero((track.t_s >= args.t0) & (track.t_s <= args.t1)).tolist():
        row, s = k + 1, truth["steps"][int(np.argmin(np.abs(t_true - track.t_s[k])))]
        true_e = key.get(tuple(sorted((int(s["u"]), int(s["v"])))), -1)
        share = float(hist.weight[row][hist.edge[row] == true_e].sum())
        p = int(lin[row])
        e, via = int(hist.edge[row, p]), int(hist.via[row, p])
        print(
            f"{track.t_s[k]:7.1f} s  PDR {track.heading_deg[k]:6.1f}° {track.step_length_m[k]:.2f} m | lineage "
            f"{ids[g.edge_u[e]]}-{ids[g.edge_v[e]]} {int(hist.dir[row, p]):+d} {float(hist.off_m[row, p]):5.1f} m "
            f"via {ids[via] if via >= 0 else '-'} bias {float(hist.bias_deg[row, p]):6.1f}° | true {s['u']}->{s['v']} "
            f"share {share:.3f} | loglik {float(hist.loglik[row]):.2f}"
        )


if __name__ == "__main__":
    main()
