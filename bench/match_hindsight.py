"""Offline matching as the online session decoded with hindsight (issue 24): the same walks matched by
``match_track`` and by a :class:`~navpdr.matching.online.MatchSession` with the same single filter run (so
the same particles), once with a lag covering the whole walk (every step answered at ``finish()`` from the
final particles) and once with the default lag of 3 steps.

Per walk: whether the turn decisions (node, turn, angle) and the path (edge, from node, to node per segment)
are offline's, and the share of steps on offline's edge; for the whole lag also against offline without the
alignment (``align=False``), and of the steps that still differ, how many the session answered at support 1
(>= 0.999: all final weight's ancestors on its edge) and how many lie on offline's path. The walks: the demo
walk and the 12 walks of
``../shared/data/sim-independent`` (blind, as ``navpdr match`` matches them), default PDR, seed 0.

With ``--rules`` it also counts which rule of :class:`~navpdr.matching.crossings.CrossingBuilder` (the
numbered cases of its module docstring) each row that changes the stay hits, offline (the kept lineage's
rows) and online (the rows a lag-3 session reports), over all walks: what the two paths meet.

Run: ``python -m bench.match_hindsight [--data ../shared/data] [--seed 0] [--walks N] [--rules]`` (the
first N independent walks; default all 12). A walk the shared data does not have is skipped, saying so.
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


#: Rows per rule, per decoder (filled with ``--rules``), and the decoder being run.
RULES: dict[str, Counter[str]] = {"offline": Counter(), "whole": Counter(), "online": Counter()}
_DECODER = ["offline"]


def _rule(b: Any, e: int, d: int, via: int) -> str:
    """The case of the builder's rule a row (edge, dir, node crossed) hits, given the builder's state."""
    from navpdr.matching._path import edge_head, edge_tail

    g, last = b.g, b.stays[-1]
    ahead, behind, tail = edge_head(g, last.edge, last.dir), edge_tail(g, last.edge, last.dir), edge_tail(g, e, d)
    prev = b.crossings[-1] if b.crossings else None
    if (e, d) == (last.edge, last.dir):
        return "1 a loop round its node" if via == ahead == tail else "1 same edge and way, a node crossed: nothing"
    if via < 0 and prev is not None and (prev.from_edge, prev.from_dir) == (e, d) and b._undoable(prev):
        return "2 undone (a dead end's U-turn)" if prev.onto_edge == prev.from_edge else "2 undone (premature)"
    if via < 0 and e == last.edge:
        return "3 turn-back"
    if via >= 0 and via == tail and via == behind != ahead:
        return "3 turn-back, then the node behind"
    if tail == ahead:
        return "4 the node ahead" + ("" if via == ahead else " (a jump)")
    if via >= 0 and via == tail and b._near(ahead, via):
        return "5 bridged"
    if prev is not None and prev.node >= 0 and prev.node == tail:
        return "6 revised exit"
    return "6 re-acquired"


def count_rules() -> None:
    """Wrap the builder's per-row rule so that every row it judges is counted in :data:`RULES`."""
    from navpdr.matching.crossings import CrossingBuilder

    judge = CrossingBuilder._row

    def counted(self: Any, row: int, e: int, d: int, via: int) -> None:
        RULES[_DECODER[0]][_rule(self, e, d, via)] += 1
        judge(self, row, e, d, via)

    CrossingBuilder._row = counted  # type: ignore[method-assign]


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
    _DECODER[0] = "offline"
    off = match_track(track, net, walk.gnss, cfg)
    unaligned = match_track(track, net, walk.gnss, cfg.updated(align=False))
    row: dict[str, Any] = {"walk": walk_path.stem, "steps": len(track), "decisions": len(off.decisions)}
    for name, lag in (("whole", len(track)), ("lag3", 3)):
        _DECODER[0] = "online" if lag == 3 else "whole"
        on = match_track_online(track, net, walk.gnss, cfg, lag_steps=lag, runs=1).result
        if name == "whole":
            on_whole = on
        row[name] = {
            "decisions_equal": _turns(on) == _turns(off),
            "decisions": len(on.decisions),
            "path_equal": _segments(on) == _segments(off),
            "edge_agreement": round(float(np.mean(on.edge == off.edge)), 4),
        }
    row["whole"].update(_without_alignment(on_whole, unaligned))
    return row


def _without_alignment(on: Any, unaligned: Any) -> dict[str, Any]:
    """The whole-lag session against offline without the alignment (``align=False``: each step where the
    genealogical smoother along the kept lineage's path puts it): the share of steps on the same edge, and of
    the steps that differ, how many the session answered with support 1 (>= 0.999: every final particle's
    ancestor on its edge and direction) and how many lie on offline's path (the same path, another place along it)."""
    differ = on.edge != unaligned.edge
    on_path = np.isin(on.edge, [p.edge for p in unaligned.path])
    return {
        "edge_agreement_unaligned": round(float(np.mean(~differ)), 4),
        "differ_unaligned": int(differ.sum()),
        "differ_at_full_support": int(np.sum(differ & (on.support >= 0.999))),
        "differ_on_offline_path": int(np.sum(differ & on_path)),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0, help="matcher seed")
    ap.add_argument("--walks", type=int, default=12, help="the first N independent walks")
    ap.add_argument("--rules", action="store_true", help="count the rows per rule of the crossings builder")
    a = ap.parse_args(argv)
    if a.rules:
        count_rules()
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
    print(f"{'walk':<20} whole lag vs offline, no alignment: edge%, steps differing (at support 1, on its path)")
    for r in rows:
        x = r["whole"]
        print(f"{r['walk']:<20} {100 * x['edge_agreement_unaligned']:.2f}, {x['differ_unaligned']} "
              f"({x['differ_at_full_support']}, {x['differ_on_offline_path']})")  # fmt: skip
    for name in ("whole", "lag3"):
        dec = sum(r[name]["decisions_equal"] for r in rows)
        path = sum(r[name]["path_equal"] for r in rows)
        edge = float(np.mean([r[name]["edge_agreement"] for r in rows]))
        print(f"{name}: decisions equal on {dec} of {len(rows)} walks, path on {path}; edge {100 * edge:.2f} %")
    unal = float(np.mean([r["whole"]["edge_agreement_unaligned"] for r in rows]))
    print(f"whole lag vs offline without the alignment: edge {100 * unal:.2f} %")

    if a.rules:
        for decoder in ("offline", "online"):
            print(f"rows per rule, {decoder}{' (lag 3)' if decoder == 'online' else ''}:")
            for rule, n in sorted(RULES[decoder].items()):
                print(f"  {n:6d}  {rule}")


if __name__ == "__main__":
    main()
