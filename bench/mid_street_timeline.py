"""The mid-street u-turn unit scenario's filter run, step by step (``bench.seed_robustness``'s
``u_turn_mid_street``: grid row 2 walked east from node (0, 2) to 70 % of the way to node (2, 2), 112 m,
then straight back; no GNSS; the PDR heading flips 180° in one step).

For every step between two steps: the PDR heading (degrees), the true east position x (m, grid frame), the
share of particle weight within :data:`NEAR_M` of the truth, the share walking west, the share turning round
(``MatchConfig.motion.turn_round_steps``) and their mean x, the weighted mean x and its spread (m), the share
east of node (1, 2) by more than 16 m, and the count of particles (not weight) near the truth, near it
walking west, turning, turning at node (1, 2) and walking west within 1 m of it. The run is run ``--run``
of seed ``--seed`` (``MatchConfig.for_run``; default the run the match kept), as ``match_track`` makes it;
first the whole match's result for that seed (decisions, path, the run kept). ``--table N``: for seeds
0..N-1 every run's outcome (where its cloud turned back, its most particles near the truth walking west).
``--evidence N``: for seeds 0..N-1 every run's summed log mean likelihood (nats) before the flip window
(steps < :data:`FLIP0`), in it (:data:`FLIP0` ≤ k < :data:`FLIP1`) and after it, and its evidence per step
(what the run rule compares).

    python -m bench.mid_street_timeline --seed 6 --from 150 --to 185 --config I20ZB
    python -m bench.mid_street_timeline --table 10 --config I20ZB   # every run of seeds 0-9
    python -m bench.mid_street_timeline --evidence 10 --config I20ZB   # where each run's evidence is lost

where I20ZB is docs/robustness.md's i20zb configuration (``turn_round_steps=16,turn_round_settle_steps=3,``
``turn_round_settle_stride=1,turn_round_quick_steps=3,turn_round_settle_give_up=1``, no spaces).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from bench._config import parse_config

#: Metres from the true position within which a particle counts as near it.
NEAR_M = 5.0
#: The step the PDR heading flips (112 m at 0.7 m a step) and the steps after it judged by ``--table``.
TURN_STEP, AFTER = 160, 12
#: The flip window of ``--evidence``: from five steps before the flip to fifteen after it.
FLIP0, FLIP1 = TURN_STEP - 5, TURN_STEP + 15


def main(argv: list[str] | None = None) -> int:
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching import _kernels as k_
    from tests.matching.nets import grid_network, node, walk_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="matcher seed")
    ap.add_argument("--run", type=int, default=-1, help="filter run (default: the run the match kept)")
    ap.add_argument("--from", dest="k0", type=int, default=150, help="first step shown")
    ap.add_argument("--to", dest="k1", type=int, default=185, help="last step shown")
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")
    ap.add_argument("--table", type=int, default=0, help="instead: seeds 0..N-1, every run's outcome")
    ap.add_argument("--evidence", type=int, default=0, help="instead: seeds 0..N-1, where each run's evidence is lost")
    a = ap.parse_args(argv)
    if a.table:
        return _table(a.table, a.config)
    if a.evidence:
        return _evidence(a.evidence, a.config)
    net = grid_network()
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)
    cfg = MatchConfig(seed=a.seed).updated(**parse_config(a.config))
    res = match_track(tr.track, net, None, cfg)
    print("decisions", [(d.node, d.turn, d.step) for d in res.decisions])
    print("path", [(p.from_node, p.to_node) for p in res.path], "runs", res.info["runs"], "kept", res.info["run_kept"])
    run_i = res.info["run_kept"] if a.run < 0 else a.run
    run, inputs, (gf, gi, dims), x0 = _filter_run(net, tr, cfg, run_i)
    y0 = float(net.node_xy[net.node_index(node(0, 2))][1])
    x1 = float(net.node_xy[net.node_index(node(1, 2))][0]) - x0
    print(f"run {run_i}; node (1, 2) at x {x1:.0f} m; the true turn at x 112 m")
    for k, s in enumerate(inputs):
        run.step(s)
        if not a.k0 <= k <= a.k1:
            continue
        fs, st = run.pf._fs, run.pf._st
        w = fs[k_.W] / fs[k_.W].sum()
        xy = k_.point(gf, gi, dims, st[k_.EDGE], fs[k_.OFF])
        x = xy[:, 0] - x0
        tx, ty = tr.xy[min(k, len(tr.xy) - 1)] - (x0, y0)
        d = np.hypot(x - tx, xy[:, 1] - y0 - ty)
        trv = k_.travel_bearing(gf, gi, dims, st[k_.EDGE], fs[k_.OFF], st[k_.DIR])
        west = np.abs((trv - 270.0 + 180.0) % 360.0 - 180.0) < 60.0
        turning, near = fs[k_.TURN] != 0.0, d < NEAR_M
        node_x = np.abs(x - x1) < 1.0
        n_turn_node = int(np.sum(turning & node_x))
        mx = float(np.sum(w * x))
        tx_turn = float(np.sum(w[turning] * x[turning]) / w[turning].sum()) if w[turning].sum() > 0 else float("nan")
        print(
            f"{k:4d} hd {s.heading_deg:6.1f} true x {tx:6.1f} | near {w[near].sum():.3f} west {w[west].sum():.3f} "
            f"turning {w[turning].sum():.3f} at x {tx_turn:6.1f} | mean x {mx:6.1f} sd "
            f"{np.sqrt(np.sum(w * (x - mx) ** 2)):5.1f} | past node+16 {w[x > x1 + 16].sum():.3f} "
            f"n near {int(np.sum(near))} near&west {int(np.sum(near & west))} turning {int(np.sum(turning))} "
            f"at node (1, 2) {n_turn_node} west within 1 m of it {int(np.sum(west & node_x))} of {w.size}"
        )
    return 0


def _filter_run(net: Any, tr: Any, cfg: Any, run_i: int) -> tuple[Any, list[Any], tuple[Any, Any, Any], float]:
    """Filter run ``run_i`` of ``cfg`` on the scenario walk ``tr``, as ``match_track`` makes it, not yet stepped:
    (the run, its step inputs, the packed graph (gf, gi, dims), node (0, 2)'s east coordinate x0 in m)."""
    from navpdr.matching import _kernels as k_
    from navpdr.matching.core import FilterRun
    from navpdr.matching.match import filter_start, offline_inputs
    from navpdr.matching.network import graph_of
    from tests.matching.nets import node

    g = graph_of(net)
    inputs = offline_inputs(tr.track, net, None, cfg)
    rcfg = cfg.for_run(run_i)
    run = FilterRun(g, rcfg, filter_start(tr.track, net, rcfg), len(inputs) + 1, pooled=False)
    return run, inputs, k_.pack_graph(g), float(net.node_xy[net.node_index(node(0, 2))][0])


def _run_outcome(net: Any, tr: Any, cfg: Any, run_i: int) -> tuple[str, float, int]:
    """Where filter run ``run_i`` puts the walker :data:`AFTER` steps after the true turn: the weighted mean
    east position x (m from node (0, 2)) named by the nearest of the true turn (x 112 m, "mid"), node (1, 2)
    (80 m) and node (2, 2) (160 m) the cloud turned back at; and the most particles near the truth walking
    west in the :data:`AFTER` steps (mid-edge turn backs that could win)."""
    from navpdr.matching import _kernels as k_

    run, inputs, (gf, gi, dims), x0 = _filter_run(net, tr, cfg, run_i)
    most = 0
    for k, s in enumerate(inputs[: TURN_STEP + AFTER + 1]):
        run.step(s)
        if k < TURN_STEP:
            continue
        fs, st = run.pf._fs, run.pf._st
        xy = k_.point(gf, gi, dims, st[k_.EDGE], fs[k_.OFF])
        d = np.hypot(xy[:, 0] - tr.xy[k][0], xy[:, 1] - tr.xy[k][1])
        trv = k_.travel_bearing(gf, gi, dims, st[k_.EDGE], fs[k_.OFF], st[k_.DIR])
        west = np.abs((trv - 270.0 + 180.0) % 360.0 - 180.0) < 60.0
        most = max(most, int(np.sum((d < NEAR_M) & west)))
    w = fs[k_.W] / fs[k_.W].sum()
    turned_at = float(np.sum(w * (xy[:, 0] - x0))) + AFTER * 0.7  # back where the cloud turned
    names = {"node (1, 2)": 80.0, "mid": 112.0, "node (2, 2)": 160.0}
    where = min(names, key=lambda n: abs(names[n] - turned_at))
    return where, turned_at, most


def _table(n_seeds: int, config: str) -> int:
    """Every run of seeds 0..``n_seeds`` − 1: where it turned back and its near west-walking particles, and
    the run the match kept and whether the scenario passed."""
    from bench.seed_robustness import _u_mid_ok
    from navpdr.matching import MatchConfig, match_track
    from tests.matching.nets import grid_network, node, walk_path

    net = grid_network()
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)
    print(f"config: {config or 'default'}; turned back at (x m), most near particles walking west")
    for seed in range(n_seeds):
        cfg = MatchConfig(seed=seed).updated(**parse_config(config))
        res = match_track(tr.track, net, None, cfg)
        cells = []
        for r in range(res.info["runs"]):
            where, x, most = _run_outcome(net, tr, cfg, r)
            cells.append(f"run {r}: {where:11s} ({x:5.1f}) {most:4d}")
        ok = "pass" if _u_mid_ok(net, res, tr) else "FAIL"
        print(f"seed {seed}: {ok} kept {res.info['run_kept']} | " + " | ".join(cells))
    return 0


def _run_loglik(net: Any, tr: Any, cfg: Any, run_i: int) -> np.ndarray:
    """The log mean likelihood of every step of filter run ``run_i`` (nats), as ``match_track`` makes it."""
    run, inputs, _graph, _x0 = _filter_run(net, tr, cfg, run_i)
    out = np.empty(len(inputs))
    for k, s in enumerate(inputs):
        before = run.loglik_sum
        run.step(s)
        out[k] = run.loglik_sum - before
    return out


def _evidence(n_seeds: int, config: str) -> int:
    """Every run of seeds 0..``n_seeds`` − 1: its log-likelihood (nats) summed before, in and after the flip
    window and its evidence per step; the run the match kept and whether the scenario passed."""
    from bench.seed_robustness import _u_mid_ok
    from navpdr.matching import MatchConfig, match_track
    from tests.matching.nets import grid_network, node, walk_path

    net = grid_network()
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)
    head = f"nats before step {FLIP0} / steps {FLIP0}-{FLIP1 - 1} / after; per step"
    print(f"config: {config or 'default'}; per run: {head}")
    for seed in range(n_seeds):
        cfg = MatchConfig(seed=seed).updated(**parse_config(config))
        res = match_track(tr.track, net, None, cfg)
        cells = []
        for r in range(res.info["runs"]):
            ll = _run_loglik(net, tr, cfg, r)
            parts = (ll[:FLIP0].sum(), ll[FLIP0:FLIP1].sum(), ll[FLIP1:].sum())
            cells.append(f"run {r}: {parts[0]:6.2f} {parts[1]:7.2f} {parts[2]:7.2f} {ll.mean():.4f}")
        ok = "pass" if _u_mid_ok(net, res, tr) else "FAIL"
        print(f"seed {seed}: {ok} kept {res.info['run_kept']} | " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
