"""The matcher's unit scenarios (tests/matching/test_match.py) over filter seeds, the default and a variant.

    python -m bench.seed_robustness                      # seeds 0-9, the default MatchConfig
    python -m bench.seed_robustness --seeds 20 --config adapt_min=300   # and the default with overrides
    python -m bench.seed_robustness --config uturn_mid_proposal=0.01 --per-seed   # and each seed's p95

Each scenario is the test's setup (the hand-made grid of tests/matching/nets.py, the same synthetic track)
and its pass condition, matched with ``MatchConfig(seed=s)`` for every seed s: a test that passes on one
seed only is luck. Prints per scenario and configuration the seeds passed, the failing seeds and the median p95
position error (metres) and the median of the step scale found (``MatchResult.scale``; every scenario's PDR
but the bias-and-scale one has the true scale 1), and the CPU seconds of all the matches of each configuration (load
average beside it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench._config import parse_config
from navpdr.matching import MatchConfig, match_track
from navpdr.walk import Positions
from tests.matching.nets import Truth, grid_network, node, position_error_m, walk_path


@dataclass(frozen=True)
class Scenario:
    """A test's track (from the grid network) and its pass condition on the match."""

    name: str
    make: Callable[[Any], tuple[Truth, Positions | None]]
    passes: Callable[[Any, Any, Truth], bool]


def _streets(res: Any) -> list[str]:
    out: list[str] = []
    for s in res.street:
        if not out or out[-1] != s:
            out.append(s)
    return out


def _early_gnss(net: Any, tr: Truth, n: int = 80, acc_m: float = 4.0) -> Positions:
    lat, lon = net.to_latlon(tr.xy[:n])
    return Positions(tr.track.t_s[:n] - 0.01, lat, lon, np.full(n, acc_m))


def _straight_ok(net: Any, res: Any, tr: Truth) -> bool:
    turns = [(d.node, d.turn) for d in res.decisions]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    return bool(
        _streets(res) == ["row 1"]
        and turns == [(node(1, 1), "straight"), (node(2, 1), "straight"), (node(3, 1), "straight")]
        and np.percentile(err, 95) < 0.12 * tr.track.distance_m
        and res.path[0].from_node == node(0, 1)
        and res.path[-1].to_node == node(4, 1)
    )


def _l_turn_ok(net: Any, res: Any, tr: Truth) -> bool:
    turns = [(d.node, d.turn) for d in res.decisions]
    right = [d for d in res.decisions if d.turn == "right"]
    if (node(1, 2), "right") not in turns or [t for _, t in turns if t != "straight"] != ["right"]:
        return False
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    k = right[0].step
    near = np.max(err[k - 20 : k + 20])
    return bool(_streets(res) == ["col 1", "row 2"] and right[0].confidence > 0.9 and near < 3.0)


def _u_node_ok(net: Any, res: Any, tr: Truth) -> bool:
    turns = [(d.node, d.turn) for d in res.decisions]
    return bool(
        (node(2, 2), "u_turn") in turns
        and [t for _, t in turns if t != "straight"] == ["u_turn"]
        and set(res.street) == {"row 2"}
        and res.path[-1].to_node == node(0, 2)
    )


def _u_mid_ok(net: Any, res: Any, tr: Truth) -> bool:
    return bool(
        set(res.street) == {"row 2"}
        and all(d.turn == "straight" and d.node == node(1, 2) for d in res.decisions)
        and len(res.decisions) == 2
        and -1 in [p.to_node for p in res.path]
    )


def _bias_ok(net: Any, res: Any, tr: Truth) -> bool:
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    return bool(
        abs(res.heading_bias_deg - 15.0) <= 2.0
        and abs(res.scale - 1 / 1.15) <= 0.03
        and [d.turn for d in res.decisions if d.turn != "straight"] == ["left", "right", "left"]
        and np.percentile(err, 95) < 5.0
    )


def _with_gnss(net: Any, tr: Truth) -> tuple[Truth, Positions | None]:
    return tr, _early_gnss(net, tr)


def scenarios() -> list[Scenario]:
    """The scenarios of tests/matching/test_match.py, by the test's name."""
    bias_path = [node(0, 0), node(2, 0), node(2, 2), node(4, 2), node(4, 4)]
    return [
        Scenario("straight_walk", lambda n: (walk_path(n, [node(0, 1), node(4, 1)]), None), _straight_ok),
        Scenario("l_turn", lambda n: (walk_path(n, [node(1, 0), node(1, 2), node(3, 2)]), None), _l_turn_ok),
        Scenario(
            "u_turn_at_an_intersection",
            lambda n: _with_gnss(n, walk_path(n, [node(0, 2), node(2, 2), node(0, 2)], scale_err=0.1)),
            _u_node_ok,
        ),
        Scenario("u_turn_mid_street", lambda n: (walk_path(n, [node(0, 2), node(2, 2)], back_at=0.7), None), _u_mid_ok),
        Scenario(
            "heading_bias_and_scale_are_recovered",
            lambda n: (walk_path(n, bias_path, bias_deg=15.0, scale_err=0.15), None),
            _bias_ok,
        ),
    ]  # fmt: skip


def run(models: dict[str, MatchConfig], seeds: list[int]) -> dict[str, Any]:
    """Per configuration and scenario: the seeds passed and failed, the median p95 error and step scale; per
    configuration the CPU seconds of its matches."""
    net = grid_network()
    out: dict[str, Any] = {}
    for label, base in models.items():
        match_track(walk_path(net, [node(0, 1), node(1, 1)]).track, net, config=base)  # compile first
        cpu0 = time.process_time()
        rows = {}
        for sc in scenarios():
            tr, gnss = sc.make(net)
            passed: list[int] = []
            failed: list[int] = []
            p95: list[float] = []
            scale: list[float] = []
            for s in seeds:
                res = match_track(tr.track, net, gnss, base.updated(seed=s))
                (passed if sc.passes(net, res, tr) else failed).append(s)
                p95.append(float(np.percentile(position_error_m(net, res.lat_deg, res.lon_deg, tr), 95)))
                scale.append(float(res.scale))
            rows[sc.name] = {"passed": len(passed), "failed_seeds": failed, "median_p95_m": statistics.median(p95),
                             "median_scale": statistics.median(scale), "p95_by_seed_m": p95}  # fmt: skip
        out[label] = {"scenarios": rows, "cpu_s": time.process_time() - cpu0}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="filter seeds 0..N-1 (default 10)")
    ap.add_argument("--config", default="", help="also the default with these overrides: key=value,key=value")
    ap.add_argument("--per-seed", action="store_true", help="also print each scenario's p95 (m) by seed")
    a = ap.parse_args()
    models = {"default (2000)": MatchConfig()}
    if a.config:
        models[a.config] = MatchConfig().updated(**parse_config(a.config))
    seeds = list(range(a.seeds))
    load = os.getloadavg()[0]
    res = run(models, seeds)
    print(f"seeds 0-{a.seeds - 1}; 1-min load average at start {load:.1f}")
    print(f"{'scenario':40s}" + "".join(f"{m:>42s}" for m in models))
    for sc in scenarios():
        cells = []
        for m in models:
            r = res[m]["scenarios"][sc.name]
            fail = ",".join(map(str, r["failed_seeds"])) or "-"
            cells.append(
                f"{r['passed']:>3d}/{len(seeds)} p95 {r['median_p95_m']:5.2f} m "
                f"s {r['median_scale']:.3f} fail {fail:>9s}"
            )
        print(f"{sc.name:40s}" + "".join(f"{c:>42s}" for c in cells))
    print(f"{'CPU s (all matches)':40s}" + "".join(f"{res[m]['cpu_s']:>42.1f}" for m in models))
    if a.per_seed:
        _print_per_seed(res, seeds)


def _print_per_seed(res: dict[str, Any], seeds: list[int]) -> None:
    """Each scenario's p95 position error (metres) by filter seed, one line per configuration."""
    print(f"p95 m by filter seed {seeds[0]}..{seeds[-1]}")
    for sc in scenarios():
        for m, r in res.items():
            vals = " ".join(f"{v:5.1f}" for v in r["scenarios"][sc.name]["p95_by_seed_m"])
            print(f"  {sc.name:38s} {m:>26s}: {vals}")


if __name__ == "__main__":
    main()
