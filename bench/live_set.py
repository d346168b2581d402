"""The live session (stream PDR, online matcher) on an evaluation set: right edge and position error after GNSS loss.

    python -m bench.live_set --set bench/out/sensor-gap-10-held [--walks N] [--jobs 2] [--config key=value,...]

Each walk of ``--set`` (a folder with ``manifest.json`` and truth files, as ``bench.evalset`` or
``bench.sensor_gap`` write them) is replayed as a phone would send it to ``navpdr serve``: in 1 s batches of
the walk format through a :class:`navpdr.server.live.LiveSession` (no destination). Every answer after the
truth's ``gnss_until_s`` is scored against the truth at the answered step's time: on the true edge (either
direction) or not, and the distance (metres) from the true position. Per map: answers, right edge %, p50 /
p95 m; the walks under 80 % and those above, with how many of them ended with a doubt
(:meth:`~navpdr.server.live.LiveSession.doubts`: any; a sensor pause; an informative one, any but the long
stretch without a turn, which a turn-free street alone raises); and the share of wrong and of right answers
that came with an informative doubt up.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.evalset import first_walks_per_map
from bench.stress_report import LOW, WARNING_KINDS
from navpdr.geo import LocalFrame
from navpdr.network.walknetwork import WalkNetwork
from navpdr.server.live import LiveSession, parse_batch
from navpdr.server.replay import split_batches
from navpdr.walk import read_walk, write_walk

if TYPE_CHECKING:
    from collections.abc import Callable

    from navpdr.walk import Walk

ROOT = Path(__file__).resolve().parents[1]


def informative(doubts: list[str]) -> bool:
    """Whether ``doubts`` hold one other than the long stretch without a turn (which a turn-free street raises
    on a well-matched walk: ``bench.stress_report``'s "unpinned" kind)."""
    return any(WARNING_KINDS["unpinned"] not in d for d in doubts)


class _Recorder(LiveSession):
    """A live session that keeps every answer's (step time s, edge, lat, lon) and whether the state it came
    with had an informative doubt (``doubted``)."""

    def __init__(self, *a: Any, **k: Any) -> None:
        super().__init__(*a, **k)
        self.kept: list[tuple[float, int, float, float]] = []
        self.doubted: list[bool] = []

    def _answer(self, a: Any, post: Any = None) -> None:
        super()._answer(a, post)
        self.kept.append((float(a.t_s), int(a.edge), float(a.lat_deg), float(a.lon_deg)))

    def feed(self, seq: int, batch: Any) -> dict[str, Any]:
        state = super().feed(seq, batch)
        self.doubted.extend([informative(self.doubts())] * (len(self.kept) - len(self.doubted)))
        return state


def feed_walk(live: LiveSession, walk: Walk) -> dict[str, Any]:
    """Feed ``walk`` to ``live`` as a phone would send it, in the 1-s batches of its CSV; the last state."""
    with tempfile.NamedTemporaryFile(suffix=".csv") as f:
        write_walk(walk, f.name)
        text = Path(f.name).read_text(encoding="utf-8")
    state: dict[str, Any] = {}
    for seq, body in enumerate(split_batches(text)):
        state = live.feed(seq, parse_batch(body))
    return state


def run_all(replay: Callable[[Any], dict[str, Any]], jobs: list[Any], workers: int, out: Path | None,
            report: Callable[[list[dict[str, Any]]], None]) -> None:  # fmt: skip
    """``replay`` every job on ``workers`` processes, ``report`` the rows and write them to ``out`` (JSON)."""
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(replay, jobs))
    report(rows)
    if out:
        out.write_text(json.dumps(rows), encoding="utf-8")


def replay_walk(job: tuple[str, str] | tuple[str, str, str]) -> dict[str, Any]:
    """Replay walk ``job[1]`` of set folder ``job[0]`` (the live matcher with ``job[2]``'s MatchConfig overrides,
    key=value,...): its score (see the module docstring)."""
    from bench._config import parse_config
    from navpdr.matching import MatchConfig

    folder, rel = Path(job[0]), job[1]
    cfg = MatchConfig().updated(**parse_config(job[2])) if len(job) > 2 and job[2] else None
    walk = read_walk(folder / rel)
    truth = json.loads((folder / rel.replace(".csv", ".truth.json")).read_text(encoding="utf-8"))
    name = truth["map"]  # a path from the checkout (bench.evalset) or a shipped map's name (navpdr simulate)
    net = WalkNetwork.load(ROOT / name if name.endswith(".graphml") else ROOT / "maps" / f"{name}.graphml")
    live = _Recorder(rel, net, config=cfg)
    state = feed_walk(live, walk)
    steps = truth["steps"]
    t_true = np.array([s["t"] for s in steps])
    keep = [j for j, k in enumerate(live.kept) if k[0] >= truth["gnss_until_s"]]
    doubts = live.doubts()
    if not keep:
        return {"walk": rel, "answers": 0, "edge": float("nan"), "err": [], "warnings": state.get("warnings", []),
                "doubts": doubts, "doubted": []}  # fmt: skip
    t, edge, lat, lon = (np.array(c) for c in zip(*(live.kept[j] for j in keep), strict=True))
    i = np.clip(np.searchsorted(t_true, t + 1e-9) - 1, 0, len(steps) - 1)  # the true step at or before
    true_edge = np.array([steps[j]["edge"] for j in i])
    e, n = LocalFrame(*truth["frame_origin"]).to_enu(lat, lon)
    err = np.hypot(e - np.array([steps[j]["e"] for j in i]), n - np.array([steps[j]["n"] for j in i]))
    return {"walk": rel, "answers": int(t.size), "edge": float(np.mean(edge == true_edge)), "err": err.tolist(),
            "warnings": list(state.get("warnings", [])), "doubts": doubts, "right": (edge == true_edge).tolist(),
            "doubted": [live.doubted[j] for j in keep]}  # fmt: skip


def report(rows: list[dict[str, Any]]) -> None:
    """Per map: walks, answers after loss, right edge %, p50 / p95 m, walks under / over 80 % with their final
    doubts (any / sensor pause / informative; over: any / informative / an informative one up with some answer
    after GNSS loss), wrong and right answers with an informative doubt up (%)."""
    print("map            walks answers  edge%  p50 m  p95 m  under 80 %: all (any / pause / informative)  "
          "80 % and over: all (any / informative / informative at some time)  "
          "answers with a doubt up: wrong / right %")  # fmt: skip
    for m in sorted({r["walk"].split("/")[0] for r in rows}):
        rs = [r for r in rows if r["walk"].startswith(m + "/") and r["answers"]]
        n = sum(r["answers"] for r in rs)
        edge = sum(r["edge"] * r["answers"] for r in rs) / max(n, 1)
        err = np.concatenate([r["err"] for r in rs]) if rs else np.zeros(1)
        low = [r for r in rs if r["edge"] < LOW]
        high = [r for r in rs if r["edge"] >= LOW]
        paused = sum(any("sensors paused" in w for w in r["doubts"]) for r in low)
        right = np.concatenate([r["right"] for r in rs]).astype(bool) if rs else np.zeros(0, bool)
        doubted = np.concatenate([r["doubted"] for r in rs]).astype(bool) if rs else np.zeros(0, bool)
        wrong_up = 100 * float(doubted[~right].mean()) if (~right).any() else float("nan")
        right_up = 100 * float(doubted[right].mean()) if right.any() else float("nan")
        print(f"{m:14s} {len(rs):5d} {n:7d} {100 * edge:6.2f} {np.percentile(err, 50):6.2f} "
              f"{np.percentile(err, 95):6.1f}  {len(low):3d} ({sum(bool(r['doubts']) for r in low)} / {paused} / "
              f"{sum(informative(r['doubts']) for r in low)}){'':24s}{len(high):3d} "
              f"({sum(bool(r['doubts']) for r in high)} / {sum(informative(r['doubts']) for r in high)} / "
              f"{sum(any(r['doubted']) for r in high)}){'':20s}{wrong_up:5.1f} / {right_up:4.1f}")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", type=Path, required=True, help="evaluation set folder (with manifest.json)")
    ap.add_argument("--walks", type=int, help="first N walks per map (default: all)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--json", type=Path, help="write every walk's score here")
    ap.add_argument("--config", default="", help="MatchConfig overrides of the live matcher: key=value,key=value")
    a = ap.parse_args(argv)
    manifest = json.loads((a.set / "manifest.json").read_text(encoding="utf-8"))
    jobs = [(str(a.set), w["walk"], a.config) for w in first_walks_per_map(manifest, a.walks)]
    run_all(replay_walk, jobs, a.jobs, a.json, report)


if __name__ == "__main__":
    main()
