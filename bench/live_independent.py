"""The live session on walks nobody here tuned on: ``../shared/data/sim-independent`` (12 walks).

Each walk, its ``ref_*`` columns removed, is replayed through :class:`~navpdr.server.live.LiveSession` (what
``navpdr serve`` runs: the stream PDR and the online matcher) in 1-s batches, as a phone would send it. Its
answers (one per step the matcher answered, the street and position then) and decisions are scored against
the truth by :func:`navpdr.matching.score.score_detail`, as ``bench.independent`` scores ``navpdr match``:
right edge %, decisions P / R, position p50 / p95 (metres), over the whole walk and after GNSS loss (the
README: GNSS until 60 s). A walk under 80 % on the right edge should end with an informative doubt
(:meth:`~navpdr.server.live.LiveSession.doubts`, any but the long stretch without a turn). These walks tune
nothing: they are for finding failure classes.

    python -m bench.live_independent [--data ../shared/data] [--jobs 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import replace
from pathlib import Path
from typing import Any

from bench.live_set import feed_walk, informative, run_all
from bench.stress_report import LOW
from navpdr.matching.online import OnlineStep
from navpdr.matching.score import score_detail
from navpdr.network.walknetwork import WalkNetwork
from navpdr.server.live import LiveSession
from navpdr.walk import read_walk

ROOT = Path(__file__).resolve().parents[1]
#: GNSS is good until then in every independent walk (their README), seconds.
GNSS_UNTIL_S = 60.0
#: A walk under this share of steps on the right edge should carry a warning (``bench.stress_report``'s).
WARN_BELOW = LOW


class Recorder(LiveSession):
    """A live session that keeps every answer as a scored per-step row (t, lat, lon, edge's OSM nodes) and
    every answer's new decisions (``announced``, JSON)."""

    def __init__(self, *a: Any, **k: Any) -> None:
        super().__init__(*a, **k)
        self.rows: list[dict[str, Any]] = []
        self.announced: list[dict[str, Any]] = []

    def _answer(self, a: OnlineStep, post: Any = None) -> None:
        super()._answer(a, post)
        self.announced.extend(d.to_json() for d in a.decisions)
        net = self.network
        u, v = (int(net.node_ids[net.edge_u[a.edge]]), int(net.node_ids[net.edge_v[a.edge]])) if a.edge >= 0 else (0, 0)
        row: dict[str, Any] = {"t": float(a.t_s), "lat": float(a.lat_deg), "lon": float(a.lon_deg)}
        self.rows.append(row | ({"edge_nodes": [u, v]} if a.edge >= 0 else {}))


def replay(job: tuple[str, str, str]) -> dict[str, Any]:
    """Replay walk ``job[0]`` (csv) against truth ``job[1]`` on map ``job[2]`` (graphml): its scores."""
    walk_path, truth_path, map_path = job
    walk = replace(read_walk(walk_path), ref=None, ref_steps_t_s=None)
    net = WalkNetwork.load(map_path)
    live = Recorder(Path(walk_path).stem, net)
    state = feed_walk(live, walk)
    truth = json.loads(Path(truth_path).read_text(encoding="utf-8"))
    match = {"steps": live.rows, "decisions": live.decisions()}
    name = Path(walk_path).stem
    whole = score_detail(match, truth, name).score
    after = score_detail(match, truth, name, since_s=GNSS_UNTIL_S).score
    return {"walk": name, "answers": len(live.rows), "edge": whole.edge_correct, "precision": whole.precision,
            "recall": whole.recall, "decisions": [whole.decisions_correct, whole.decisions_matched,
                                                  whole.decisions_true],
            "p50_m": whole.error_p50_m, "p95_m": whole.error_p95_m, "edge_after": after.edge_correct,
            "p95_after_m": after.error_p95_m, "warnings": list(state.get("warnings", [])),
            "doubts": live.doubts()}  # fmt: skip


def jobs(data: Path) -> list[tuple[str, str, str]]:
    """(walk csv, truth json, map graphml) of every independent walk."""
    folder = data / "sim-independent"
    out = []
    for csv in sorted(folder.glob("*.csv")):
        truth = csv.with_suffix(".truth.json")
        name = json.loads(truth.read_text(encoding="utf-8"))["map"]
        out.append((str(csv), str(truth), str(ROOT / "maps" / f"{name}.graphml")))
    return out


def report(rows: list[dict[str, Any]]) -> None:
    """Walk by walk, then pooled: mean right edge, decisions P / R pooled, median p95, warned low walks."""
    print(f"{'walk':<20} {'answers':>7} {'edge %':>7} {'P %':>6} {'R %':>6} {'p50 m':>7} {'p95 m':>7} "
          f"{'edge % after':>12} {'p95 after':>9}  doubts")  # fmt: skip
    for r in rows:
        print(f"{r['walk']:<20} {r['answers']:7d} {100 * r['edge']:7.1f} {100 * r['precision']:6.1f} "
              f"{100 * r['recall']:6.1f} {r['p50_m']:7.2f} {r['p95_m']:7.1f} {100 * r['edge_after']:12.1f} "
              f"{r['p95_after_m']:9.1f}  {'; '.join(r['doubts'])}")  # fmt: skip
    correct, matched, true = (sum(r["decisions"][k] for r in rows) for k in range(3))
    low = [r for r in rows if r["edge"] < WARN_BELOW]
    high = [r for r in rows if r["edge"] >= WARN_BELOW]
    print(f"{len(rows)} walks, live session: edge {100 * statistics.fmean(r['edge'] for r in rows):.1f} % "
          f"(after GNSS loss {100 * statistics.fmean(r['edge_after'] for r in rows):.1f} %), "
          f"P {100 * correct / max(matched, 1):.1f} / R {100 * correct / max(true, 1):.1f} %, "
          f"median p95 {statistics.median(r['p95_m'] for r in rows):.2f} m; "
          f"under {100 * WARN_BELOW:.0f} %: {len(low)}, with an informative doubt "
          f"{sum(informative(r['doubts']) for r in low)}; over: {len(high)}, with one "
          f"{sum(informative(r['doubts']) for r in high)}")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--json", type=Path, help="write every walk's scores here")
    a = ap.parse_args(argv)
    todo = jobs(a.data)
    if not todo:
        raise SystemExit(f"no independent walks in {a.data / 'sim-independent'}: give --data the shared data folder")
    run_all(replay, todo, a.jobs, a.json, report)


if __name__ == "__main__":
    main()
