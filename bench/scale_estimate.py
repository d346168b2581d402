"""The step scale a unit scenario's match reports, as one ancestral family's draw and as the posterior mean.

    python -m bench.scale_estimate                          # the straight walk, filter seeds 0-9, one run
    python -m bench.scale_estimate --seeds 20 --scenario u_turn_at_an_intersection
    python -m bench.scale_estimate --config min_runs=3,max_runs=4   # the default's runs (posterior of run 0)

Per seed, for the scenario of tests/matching/test_match.py (``bench.seed_robustness``'s setup): the scale
``match_track`` reports (``MatchResult.scale``) and the p95 position error (metres) with
``Decoding.scale_estimate`` "draw" and "mean"; from the same seed's first run (``run_filter``, full history):
the weighted mean and standard deviation of the final particles' scale on the heaviest one's edge and
direction (the posterior where the walk ends), and the share of the final weight whose ancestor at row 0
is on the lineage's row-0 edge and direction (what the "draw" smoother keeps). The runs default to one
(``min_runs=1,max_runs=1``) so that the first run is the one decoded; ``--config`` overrides go on top.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from bench._config import parse_config
from bench.seed_robustness import scenarios
from navpdr.matching import MatchConfig, _kernels, match_track
from navpdr.matching.match import run_filter
from tests.matching.nets import grid_network, position_error_m


def final_posterior(track: object, net: object, gnss: object, cfg: MatchConfig) -> tuple[float, float, float]:
    """(mean, sd) of the final particles' scale on the heaviest one's edge and direction, and the final
    weight share whose row-0 ancestor shares the heaviest one's row-0 edge and direction."""
    hist, _g = run_filter(track, net, gnss, cfg)  # type: ignore[arg-type]
    w = hist.weight[-1].astype(np.float64)
    best = int(np.argmax(w))
    on = (hist.edge[-1] == hist.edge[-1, best]) & (hist.dir[-1] == hist.dir[-1, best])
    scale = hist.scale[-1].astype(np.float64)
    mean = float(np.sum(w[on] * scale[on]) / np.sum(w[on]))
    sd = float(np.sqrt(np.sum(w[on] * (scale[on] - mean) ** 2) / np.sum(w[on])))
    a0 = _kernels.ancestry(hist.parent)[0]
    row0 = (hist.edge[0, a0] == hist.edge[0, a0[best]]) & (hist.dir[0, a0] == hist.dir[0, a0[best]])
    share = float(w[row0].sum() / w.sum())
    hist.release()
    return mean, sd, share


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="filter seeds 0..N-1 (default 10)")
    ap.add_argument("--scenario", default="straight_walk", help="a bench.seed_robustness scenario name")
    ap.add_argument("--config", default="", help="MatchConfig overrides on top of min_runs=1,max_runs=1")
    a = ap.parse_args()
    net = grid_network()
    sc = next(s for s in scenarios() if s.name == a.scenario)
    tr, gnss = sc.make(net)
    base = MatchConfig().updated(min_runs=1, max_runs=1, **parse_config(a.config))
    print(f"{a.scenario}, seeds 0-{a.seeds - 1}, {a.config or 'one run'}; 1-min load {os.getloadavg()[0]:.1f}")
    print("seed  draw: scale  p95 m   mean: scale  p95 m   final edge: mean   sd   row-0 share")
    for s in range(a.seeds):
        cells = []
        for mode in ("draw", "mean"):
            res = match_track(tr.track, net, gnss, base.updated(seed=s, scale_estimate=mode))
            p95 = float(np.percentile(position_error_m(net, res.lat_deg, res.lon_deg, tr), 95))
            cells.append(f"{res.scale:11.3f} {p95:6.1f}{'' if sc.passes(net, res, tr) else '!'}")
        mean, sd, share = final_posterior(tr.track, net, gnss, base.updated(seed=s))
        print(f"{s:4d} {cells[0]:>19s} {cells[1]:>19s} {mean:17.3f} {sd:5.3f} {share:8.2f}")
    print("! = the scenario's test fails")


if __name__ == "__main__":
    main()
