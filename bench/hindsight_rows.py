"""Why a whole-lag session's decisions differ from offline's on a walk (issue 24): the rows each decoder
feeds the one crossings builder.

Both decoders build crossings with :class:`~navpdr.matching.crossings.CrossingBuilder` and the same
walked-excursion judge; what they feed it differs. Offline feeds the rows of one lineage (the kept run's
best final particle traced back); a :class:`~navpdr.matching.online.MatchSession` feeds, row by row, the
weight mode of the final particles' ancestors at that row (``reported_branch``), with the edge, direction,
offset and node crossed (``via``) of that group's heaviest ancestor. With one filter run and a lag covering
the whole walk both read the same particles. This script, for one walk:

1. records the rows the session fed its builder and traces offline's lineage (``run_filter``, the same run);
2. checks that :func:`~navpdr.matching.match.lineage_path` (offline's decoder) fed the session's rows gives
   the session's crossings (the same code on the same rows);
3. lists the rows where the session's (edge, direction, via) is not the lineage's, and for each whether
   putting the lineage's row there alone makes the session's rows give offline's crossings.

Run: ``python -m bench.hindsight_rows [--walk kyoto-station-103] [--data ../shared/data] [--seed 0]``
(a walk of ``sim-independent``, matched blind as ``navpdr match`` matches it).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _session_rows(
    track: Any, net: Any, gnss: Any, cfg: Any
) -> tuple[Any, list[tuple[int, int, int, float, int]], Any, list[int]]:
    """The whole-lag session's result, the rows (row, edge, dir, offset, via) it fed its builder, its
    per-row heading bias (degrees) and its builder's crossings (graph node indices)."""
    from navpdr.matching import online
    from navpdr.matching.crossings import CrossingBuilder

    fed: list[tuple[int, int, int, float, int]] = []
    sessions: list[Any] = []
    feed, result = CrossingBuilder.feed, online.MatchSession.result

    def record(self: Any, row: int, e: int, d: int, off: float, via: int) -> int:
        fed.append((row, e, d, off, via))
        return feed(self, row, e, d, off, via)

    def keep(self: Any, raw: Any = None) -> Any:
        sessions.append(self)
        return result(self, raw)

    CrossingBuilder.feed = record  # type: ignore[method-assign]
    online.MatchSession.result = keep  # type: ignore[method-assign]
    try:
        res = online.match_track_online(track, net, gnss, cfg, lag_steps=len(track), runs=1).result
    finally:
        CrossingBuilder.feed = feed  # type: ignore[method-assign]
        online.MatchSession.result = result  # type: ignore[method-assign]
    s = sessions[0]
    return res, fed, np.asarray(s._out.bias, dtype=np.float64), [c.node for c in s._builder.crossings]


def main(argv: list[str] | None = None) -> None:
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import SpurEvidence, _kept_lineage, lineage_path, matching_pdr_config, run_filter
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walk", default="kyoto-station-103", help="a walk of sim-independent")
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0, help="matcher seed")
    a = ap.parse_args(argv)
    walk = replace(read_walk(a.data / "sim-independent" / f"{a.walk}.csv"), ref=None, ref_steps_t_s=None)
    net = WalkNetwork.load(ROOT / "maps" / f"{a.walk.rsplit('-', 1)[0]}.graphml")
    track = run(walk, matching_pdr_config()).track
    cfg = MatchConfig(seed=a.seed).updated(min_runs=1, max_runs=1)
    off = match_track(track, net, walk.gnss, cfg)
    on, fed, bias_on, built = _session_rows(track, net, walk.gnss, cfg)
    hist, g = run_filter(track, net, walk.gnss, cfg)
    kept = _kept_lineage(hist, len(track), cfg.runs.confidence_lag_steps, cfg.runs.confidence_window_steps)
    rows = [np.concatenate([[x0], [f[i] for f in fed]]) for i, x0 in ((1, kept.edge[0]), (2, kept.dir[0]),
            (3, kept.off_m[0]), (4, kept.via[0]))]  # fmt: skip
    e, d, o, v = (
        rows[0].astype(np.int64),
        rows[1].astype(np.int64),
        rows[2].astype(np.float64),
        rows[3].astype(np.int64),
    )

    def nodes(e: Any, d: Any, o: Any, v: Any, bias: Any) -> list[int]:
        ev = SpurEvidence.of(track, bias, cfg)
        return [c.node for c in lineage_path(net, g, e, d, o, v, ev, cfg.decoding).crossings]

    offline_nodes = nodes(kept.edge, kept.dir, kept.off_m, kept.via, kept.bias_deg)
    session_nodes = nodes(e, d, o, v, bias_on)
    print(
        f"{a.walk}: {len(track)} steps; decisions offline {len(off.decisions)}, whole-lag session {len(on.decisions)}"
    )
    print(f"crossings: offline's lineage {len(offline_nodes)}, session's rows {len(session_nodes)}")
    print(f"lineage_path on the session's rows gives the session's crossings: {session_nodes == built}")
    differ = np.flatnonzero((e != kept.edge) | (d != kept.dir) | (v != kept.via))
    print(f"rows where the session's (edge, dir, via) is not the lineage's: {differ.size}")
    for r in differ.tolist():
        e2, d2, o2, v2 = e.copy(), d.copy(), o.copy(), v.copy()
        e2[r], d2[r], o2[r], v2[r] = kept.edge[r], kept.dir[r], kept.off_m[r], kept.via[r]
        fixed = nodes(e2, d2, o2, v2, bias_on) == offline_nodes
        print(f"  row {r}: session (edge {e[r]}, dir {d[r]:+d}, {o[r]:.1f} m, via {v[r]}, support "
              f"{on.support[r - 1] if r else 1.0:.3f}), lineage (edge {kept.edge[r]}, dir {kept.dir[r]:+d}, "
              f"{kept.off_m[r]:.1f} m, via {kept.via[r]}); the lineage's row there alone gives offline's "
              f"crossings: {fixed}")  # fmt: skip


if __name__ == "__main__":
    main()
