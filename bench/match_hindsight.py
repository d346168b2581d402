"""Offline matching as the online session decoded with hindsight (issue 24): the same walks matched by
``match_track`` and by a :class:`~navpdr.matching.online.MatchSession` with the same single filter run (so
the same particles), once with a lag covering the whole walk (every step answered at ``finish()`` from the
final particles) and once with the default lag of 3 steps.

Per walk: whether the turn decisions (node, turn, angle) and the path (edge, from node, to node per segment)
are offline's, and the share of steps on offline's edge. The walks: the demo walk and the 12 walks of
``../shared/data/sim-independent`` (blind, as ``navpdr match`` matches them), default PDR, seed 0.

Run: ``python -m bench.match_hindsight [--data ../shared/data] [--seed 0] [--walks N]`` (the first N
independent walks; default all 12). A walk the shared data does not have is skipped, saying so.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _turns(res: Any) -> list[tuple[int, str, float]]:
    return [(d.node, d.turn, d.angle_deg) for d in res.decisions]


def _segments(res: Any) -> list[tuple[int, int, int]]:
    return [(p.edge, p.from_node, p.to_node) for p in res.path]


def compare(walk_path: Path, map_path: Path, seed: int) -> dict[str, Any]:
    """Match one walk offline and online (whole-walk lag and lag 3, one run each): what agrees."""
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.online import match_track_online
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    walk = replace(read_walk(walk_path), ref=None, ref_steps_t_s=None)
    net = WalkNetwork.load(map_path)
    track = run(walk, matching_pdr_config()).track
    cfg = MatchConfig(seed=seed).updated(min_runs=1, max_runs=1)
    off = match_track(track, net, walk.gnss, cfg)
    row: dict[str, Any] = {"walk": walk_path.stem, "steps": len(track), "decisions": len(off.decisions)}
    for name, lag in (("whole", len(track)), ("lag3", 3)):
        on, _wall, _cpu = match_track_online(track, net, walk.gnss, cfg, lag_steps=lag, runs=1)
        row[name] = {
            "decisions_equal": _turns(on) == _turns(off),
            "decisions": len(on.decisions),
            "path_equal": _segments(on) == _segments(off),
            "edge_agreement": round(float(np.mean(on.edge == off.edge)), 4),
        }
    return row


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0, help="matcher seed")
    ap.add_argument("--walks", type=int, default=12, help="the first N independent walks")
    a = ap.parse_args(argv)
    jobs = [(ROOT / "routes" / "kusatsu-bkc-walk.csv", ROOT / "maps" / "kusatsu.graphml")]
    folder = a.data / "sim-independent"
    if folder.is_dir():
        for csv in sorted(folder.glob("*.csv"))[: a.walks]:
            jobs.append((csv, ROOT / "maps" / f"{csv.stem.rsplit('-', 1)[0]}.graphml"))
    else:
        print(f"skipping the independent walks: {folder} is absent")
    head = f"{'walk':<20} {'steps':>5} {'dec':>4}  {'whole lag: dec, path, edge%':<30}  lag 3: dec, path, edge%"
    print(head)
    rows = []
    for walk_path, map_path in jobs:
        r = compare(walk_path, map_path, a.seed)
        rows.append(r)
        cells = []
        for name in ("whole", "lag3"):
            x = r[name]
            same = "same" if x["decisions_equal"] else f"differ ({x['decisions']})"
            cells.append(f"{same}, {'same' if x['path_equal'] else 'differs'}, {100 * x['edge_agreement']:.2f}")
        print(f"{r['walk']:<20} {r['steps']:>5} {r['decisions']:>4}  {cells[0]:<30}  {cells[1]}")
    for name in ("whole", "lag3"):
        dec = sum(r[name]["decisions_equal"] for r in rows)
        path = sum(r[name]["path_equal"] for r in rows)
        edge = float(np.mean([r[name]["edge_agreement"] for r in rows]))
        print(f"{name}: decisions equal on {dec} of {len(rows)} walks, path on {path}; edge {100 * edge:.2f} %")


if __name__ == "__main__":
    main()
