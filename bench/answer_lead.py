"""How far the live answers run ahead of (or behind) the walker along the route, near route nodes.

``python -m bench.answer_lead DIR [DIR ...] [--walk NAME ...] [--node-m M]``

Each DIR holds followed walks ``python -m bench.guidance_eval --record DIR`` pickled. For every recorded answer
on the first route, all distances in metres along the route from its start:

* ``answer``: the answer's matched point (its edge and offset);
* ``true@answered``: the walker's true position at the step the answer places (``OnlineStep.t_s``);
* ``true@pushed``: the walker's true position at the newest pushed step (when the answer came out);
* ``post``: the weighted mean of the filter's newest posterior (at the pushed step) on the route.

``answer - true@answered`` is the matcher's placement error for its own step (the timing is not in it);
``answer - true@pushed`` is what the guide sees (placement and the answer's lag together). The PDR's
step-length error is reported per walk as the ratio of the stream PDR's summed step lengths to the true
walked metres over the same time span. Per walk the script prints these at the answers within ``--node-m``
of a route node with a turn (not ``straight``), and the medians over every answer; at the end, the placement
error of the last answer 0..3 m before each turning node, by the metres of route since the previous one.
``--rerun MAP SEED`` simulates a followed walk again and prints the filter's step scale beside the true one
(``--config key=value,...``: with those MatchConfig overrides of the live matcher).
"""

from __future__ import annotations

import argparse
import math
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from bench.guidance_eval import _net
from navpdr.navigation.route import Route

#: Metres between the route samples the true positions are projected on.
SAMPLE_M = 0.25
#: An along-route error this large (metres) counts as a lost filter in the summary, not a drift.
LOST_M = 20.0


def route_samples(net: Any, route: Route) -> tuple[np.ndarray, np.ndarray]:
    """(S,) metres along ``route`` and (S, 2) ENU points (metres) every SAMPLE_M along it."""
    along, xy = [], []
    for k, e in enumerate(route.edges):
        lo = route.edge_start_m[k]
        hi = route.edge_start_m[k + 1] if k + 1 < len(route.edges) else route.distance_m
        s = np.arange(lo, hi + 1e-9, SAMPLE_M)
        off = route.entry_offset_m[k] + (s - lo) * (1.0 if route.forward[k] else -1.0)
        along.append(s)
        xy.append(net.interpolate([e] * s.size, off))
    return np.concatenate(along), np.concatenate(xy)


def true_progress(along: np.ndarray, rxy: np.ndarray, steps_xy: np.ndarray) -> np.ndarray:
    """Metres along the route of each true step (nearest route sample, moving forward from the previous)."""
    out = np.empty(len(steps_xy))
    prev = 0.0
    for i, p in enumerate(steps_xy):
        win = (along >= prev - 5.0) & (along <= prev + 30.0)
        d = np.hypot(*(rxy[win] - p).T)
        prev = float(along[win][np.argmin(d)])
        out[i] = prev
    return out


def walk_rows(rec: dict[str, Any]) -> dict[str, np.ndarray]:
    """Per recorded answer: its time (pushed), answered time, and the four distances of the module docstring."""
    net, route = _net(rec["outcome"]["map"]), rec["first_route"]
    along, rxy = route_samples(net, route)
    tp = true_progress(along, rxy, rec["steps_xy"])
    ts = rec["steps_t"]
    n = len(rec["kept"])
    answered = np.array([row[0] for row in rec["where"][len(rec["where"]) - n :]])
    cols: dict[str, list[float]] = {k: [] for k in ("t", "t_ans", "answer", "true_ans", "true_push", "post")}
    prog = 0.0
    for (t, e, off, _sup, post, *_), ta in zip(rec["kept"], answered, strict=True):
        p = route.progress_m(e, off, max(prog - 10.0, 0.0))
        if p is not None:
            prog = max(prog, p)
        cols["t"].append(t)
        cols["t_ans"].append(float(ta))
        cols["answer"].append(math.nan if p is None else p)
        cols["true_ans"].append(float(np.interp(ta, ts, tp)))
        cols["true_push"].append(float(np.interp(t, ts, tp)))
        cols["post"].append(_post_progress(route, post, prog))
    return {k: np.asarray(v) for k, v in cols.items()}


def _post_progress(route: Route, post: Any, near_m: float) -> float:
    """The weighted mean route progress of the posterior's weight on the route (NaN without any)."""
    if post is None or not post.edge.size:
        return math.nan
    ps, ws = [], []
    for e, o, w in zip(post.edge.tolist(), post.offset_m.tolist(), post.weight.tolist(), strict=True):
        p = route.progress_m(int(e), float(o), max(near_m - 20.0, 0.0))
        if p is not None and abs(p - near_m) < 40.0:
            ps.append(p)
            ws.append(w)
    return float(np.average(ps, weights=ws)) if ws and sum(ws) > 0 else math.nan


def pdr_ratio(rec: dict[str, Any]) -> float:
    """The stream PDR's summed step lengths over the true metres walked in the same time span."""
    pdr, ts, sxy = rec["pdr_steps"], rec["steps_t"], rec["steps_xy"]
    t0, t1 = float(pdr[0, 0]), float(pdr[-1, 0])
    sel = (ts >= t0) & (ts <= t1)
    true_m = float(np.hypot(*np.diff(sxy[sel], axis=0).T).sum())
    return float(pdr[1:, 2].sum()) / true_m if true_m > 0 else math.nan


#: (metres of route since the previous turning node or the start, answer - true@answered at the last answer
#: 0..3 m before the node) per turning node reached, over the walks reported
APPROACH: list[tuple[float, float]] = []


def report(path: Path, node_m: float, quiet: bool = False) -> dict[str, float]:
    """Print one walk's answers near its turning route nodes; its medians."""
    with path.open("rb") as f:
        rec = pickle.load(f)
    r = walk_rows(rec)
    route = rec["first_route"]
    turns = [i.distance_m for i in route.instructions if i.turn != "straight"]
    place, seen = r["answer"] - r["true_ans"], r["answer"] - r["true_push"]
    med = {"placement": float(np.nanmedian(place)), "seen": float(np.nanmedian(seen)), "pdr": pdr_ratio(rec),
           "post": float(np.nanmedian(r["post"] - r["true_push"]))}  # fmt: skip
    print(f"{path.stem}: PDR/true metres {med['pdr']:.3f}; median answer - true@answered {med['placement']:+.1f} m, "
          f"answer - true@pushed {med['seen']:+.1f} m, post - true@pushed {med['post']:+.1f} m")  # fmt: skip
    for prev, d in zip([0.0, *turns], turns, strict=False):
        before = np.flatnonzero((r["answer"] <= d) & (r["answer"] >= d - 3.0))
        if before.size:  # the last answer 0..3 m before the node: its placement error, the straight metres before
            k = int(before[-1])
            APPROACH.append((d - prev, float(place[k])))
        near = np.flatnonzero(np.abs(r["answer"] - d) <= node_m)
        if not near.size or quiet:
            continue
        print(f"  turn at {d:.1f} m: t_push  t_ans   answer  true@ans true@push  post   (metres to the node)")
        for j in near.tolist():
            vals = [r[c][j] - d for c in ("answer", "true_ans", "true_push", "post")]
            print(f"    {r['t'][j]:7.2f} {r['t_ans'][j]:7.2f} " + " ".join(f"{v:+8.1f}" for v in vals))
    return med


def rerun_scale(name: str, seed: int, every_s: float = 10.0, config: str = "") -> None:
    """Simulate the followed walk ``name`` (map) ``seed`` again, as ``bench.guidance_eval`` does, and print every
    ``every_s`` seconds the filter's step scale (``OnlineStep.scale``, true/PDR), the true/PDR ratio of the last
    ``every_s`` seconds, and the answer's along-route error for its own step (as ``answer - true@answered``);
    ``config`` the live matcher's MatchConfig overrides (key=value,..., as ``bench.guidance_eval --config``)."""
    import tempfile

    from bench import guidance_eval as ge

    scales: list[tuple[float, float]] = []

    class _ScaleRecorder(ge._Recorder):
        def _answer(self, a: Any, post: Any = None) -> None:
            scales.append((float(a.t_s), float(a.scale)))
            super()._answer(a, post)

    with tempfile.TemporaryDirectory() as d:
        saved, ge._Recorder = ge._Recorder, _ScaleRecorder  # type: ignore[misc]
        try:
            ge.run_walk(("follow", name, seed, False, "stream", d, False, 0.0, 0.0, config))
        finally:
            ge._Recorder = saved  # type: ignore[misc]
        with (Path(d) / f"follow-{name}-{seed}.pkl").open("rb") as f:
            rec = pickle.load(f)
    r = walk_rows(rec)
    pdr, ts, sxy = rec["pdr_steps"], rec["steps_t"], rec["steps_xy"]
    cum_true = np.r_[0.0, np.cumsum(np.hypot(*np.diff(sxy, axis=0).T))]
    cum_pdr = np.cumsum(pdr[:, 2])
    st = np.array(scales)
    print(f"follow-{name}-{seed}: t_s  filter scale  true/PDR over the last {every_s:g} s  answer - true@answered")
    for t in np.arange(float(st[0, 0]) + every_s, float(st[-1, 0]), every_s):
        tt, pp = np.interp([t - every_s, t], ts, cum_true), np.interp([t - every_s, t], pdr[:, 0], cum_pdr)
        k = int(np.argmin(np.abs(r["t_ans"] - t)))
        scale = float(np.interp(t, st[:, 0], st[:, 1]))
        err = r["answer"][k] - r["true_ans"][k]
        print(f"  {t:7.1f} {scale:7.3f} {(tt[1] - tt[0]) / (pp[1] - pp[0]):7.3f} {err:+7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", type=Path, nargs="*")
    ap.add_argument("--rerun", nargs=2, metavar=("MAP", "SEED"), action="append",
                    help="simulate this followed walk again and print the filter's step scale over time")  # fmt: skip
    ap.add_argument("--config", default="", help="with --rerun: MatchConfig overrides key=value,... of the matcher")
    ap.add_argument("--walk", action="append", help="only walks whose file stem contains this")
    ap.add_argument("--node-m", type=float, default=6.0, help="answers within this of a turning node are listed")
    ap.add_argument("--quiet", action="store_true", help="only the per-walk medians and the summary")
    args = ap.parse_args()
    for name, seed in args.rerun or []:
        rerun_scale(name, int(seed), config=args.config)
    paths = [p for d in args.dirs for p in sorted(d.glob("follow-*.pkl"))]
    if args.walk:
        paths = [p for p in paths if any(w in p.stem for w in args.walk)]
    meds = [report(p, args.node_m, args.quiet) for p in paths]
    if len(meds) > 1:
        print(" ".join(f"{k} median {np.nanmedian([m[k] for m in meds]):+.3f}" for k in meds[0]))
    if APPROACH:
        a = np.array(APPROACH)
        print("the last answer 0..3 m before a turning node: answer - true@answered by the metres of route since the "
              "previous turning node (or the start)")  # fmt: skip
        for lo, hi in ((0.0, 50.0), (50.0, 100.0), (100.0, 1e9)):
            e = a[(a[:, 0] >= lo) & (a[:, 0] < hi), 1]
            if e.size:
                ahead, lost = int(np.sum((e >= 3.0) & (e < LOST_M))), int(np.sum(np.abs(e) >= LOST_M))
                behind = int(np.sum((e <= -3.0) & (e > -LOST_M)))
                print(f"  {lo:4.0f}-{min(hi, 999):3.0f} m: {e.size:3d} nodes, median {np.median(e):+.1f} m, "
                      f"|error| p90 {np.percentile(np.abs(e), 90):.1f} m; 3 m or more ahead {ahead}, 3 m or more "
                      f"behind {behind}, {LOST_M:g} m or more off {lost}")  # fmt: skip


if __name__ == "__main__":
    main()
