"""The causal stream PDR (navpdr.pdr.stream) against the batch fusion PDR: step counts and per-step heading.

``python -m bench.stream_pdr [--data ../shared/data] [--batch-s 1.0]``: on the six real outdoor walks (as
bench.pdr_real), the shipped route and the independent simulated walks, prints per walk the batch and stream
step counts (and the truth's when the walk has ``ref_step`` rows), and the heading difference stream − batch
over the steps of the two that pair up (nearest in time, within 0.25 s): median and p95 of |difference|, all
steps and after the stream's calibration froze; for walks with a truth JSON (the simulated ones), each PDR's
heading error against the true bearing between consecutive true steps, after GNSS ends.
``--gyro-tau 0`` runs the stream PDR on the magnetometer alone.

``--sim N``: also N walks per shipped map simulated by ``navpdr.sim`` as ``bench.guidance_eval`` makes them
(the shortest route between two random nodes, 300-500 m, GNSS lost after 60 s, the phone flat / tilted /
pocket in turn) from the set ``--sim-seed`` (default 2: a set neither the guide nor the stream PDR was
looked at on), each PDR's heading against the true walking direction after GNSS ends. ``--oxford``: step
counts of both PDRs against the Oxford benchmark's foot-contact truth (accelerometer only).
``--posture-set DIR`` (e.g. bench/out/evalset-stress-posture, ``--walks`` per map): per walk of a stress set,
both PDRs' headings against the truth after GNSS in the mid-walk posture, after the return and over the
first 20 steps after each change, and the walk replayed in 1 s batches into a live session (stream PDR +
online matcher) scored against the truth after GNSS (docs/server.md, posture changes after GNSS is lost). The summary
gives both per posture: hand (flat, tilted, Oxford InHand), pocket, swing (SwingingArm), bag (Purse) and
other (Armband, NeckPouch).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.pdr_real import WALKS
from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame
from navpdr.matching.match import matching_pdr_config
from navpdr.pdr import run
from navpdr.pdr.fusion import count_steps_fusion
from navpdr.pdr.stream import StreamPdrConfig, stream_walk
from navpdr.readers import read_any
from navpdr.walk import Walk, read_walk

ROOT = Path(__file__).resolve().parents[1]


def truth_heading(path: Path) -> tuple[np.ndarray, np.ndarray, float] | None:  # type: ignore[type-arg]
    """(step times, true walking bearing of each step in degrees, GNSS end s) from a truth JSON beside a walk."""
    tj = path.with_suffix("").with_suffix(".truth.json") if path.suffix == ".csv" else None
    if tj is None or not tj.is_file():
        return None
    truth = json.loads(tj.read_text())
    steps = truth.get("steps")
    if not isinstance(steps, list) or len(steps) < 3 or "lat" not in steps[0]:
        return None
    t = np.array([s["t"] for s in steps])
    lat, lon = np.array([s["lat"] for s in steps]), np.array([s["lon"] for s in steps])
    e, n = LocalFrame(float(lat[0]), float(lon[0])).to_enu(lat, lon)
    bearing = np.degrees(np.arctan2(np.diff(e), np.diff(n))) % 360.0
    return t[1:], bearing, float(truth.get("gnss_until_s") or 0.0)


def vs_truth(t_s: np.ndarray, heading: np.ndarray, truth: tuple[np.ndarray, np.ndarray, float]) -> str:  # type: ignore[type-arg]
    """p50 / p95 of |heading − true bearing| over the steps after GNSS ends (nearest true step within 0.3 s)."""
    tt, th, t_gnss = truth
    k = np.searchsorted(tt, t_s).clip(1, tt.size - 1)
    k = np.where(np.abs(tt[k - 1] - t_s) < np.abs(tt[k] - t_s), k - 1, k)
    ok = (np.abs(tt[k] - t_s) < 0.3) & (t_s > t_gnss)
    d = np.abs((heading - th[k] + 180.0) % 360.0 - 180.0)[ok]
    return f"{np.median(d):5.1f} / {np.percentile(d, 95):5.1f}" if d.size else "    - /     -"


def compare(walk: Walk, batch_s: float, truth: tuple[np.ndarray, np.ndarray, float] | None = None,
            gyro_tau_s: float | None = None) -> str:  # fmt: skip
    """One report line for ``walk``."""
    track = run(walk, matching_pdr_config()).track
    cfg = None if gyro_tau_s is None else StreamPdrConfig(gyro_time_constant_s=gyro_tau_s)
    steps = stream_walk(walk, batch_s, cfg)
    ts = np.array([s.t_s for s in steps])
    hs = np.array([s.heading_deg for s in steps])
    frozen = np.array([s.frozen for s in steps])
    n_truth = "-" if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else str(walk.ref_steps_t_s.size)
    # batch steps counted from the stream's first step on: the batch track starts at the start of walking
    if ts.size < 2 or len(track) < 2:
        return f"batch {len(track):5d}  stream {ts.size:5d}  truth {n_truth:>5}"
    k = np.searchsorted(ts, track.t_s).clip(1, ts.size - 1)
    k = np.where(np.abs(ts[k - 1] - track.t_s) < np.abs(ts[k] - track.t_s), k - 1, k)
    ok = np.abs(ts[k] - track.t_s) < 0.25
    d = np.abs((hs[k] - track.heading_deg + 180.0) % 360.0 - 180.0)
    in_span = (ts >= track.t_s[0] - 0.25) & (ts <= track.t_s[-1] + 0.25)
    after = ok & frozen[k]

    def stat(m: np.ndarray) -> str:  # type: ignore[type-arg]
        return f"{np.median(d[m]):5.1f} / {np.percentile(d[m], 95):5.1f}" if m.any() else "    - /     -"

    line = (
        f"batch {len(track):5d}  stream {int(in_span.sum()):5d} ({ts.size:5d} all)  truth {n_truth:>5}  "
        f"paired {int(ok.sum()):5d}  |dheading| p50/p95 all {stat(ok)}°  frozen {stat(after)}°"
    )
    if truth is not None:
        line += (
            f"  vs truth after GNSS: batch {vs_truth(track.t_s, track.heading_deg, truth)}°"
            f"  stream {vs_truth(ts, hs, truth)}°"
        )
    return line


#: Oxford placement (folder name) → posture of the summary.
OXFORD_POSTURE = {"InHand": "hand", "BackPocket": "pocket", "FrontPocket": "pocket", "SwingingArm": "swing",
                  "Purse": "bag", "Armband": "other", "NeckPouch": "other"}  # fmt: skip
SIM_POSTURE = {"flat": "hand", "tilted": "hand", "pocket": "pocket"}


def _truth_errors(t_s: np.ndarray, heading: np.ndarray, truth: tuple[np.ndarray, np.ndarray, float]) -> np.ndarray:  # type: ignore[type-arg]
    """|heading − true bearing| (degrees) of the steps after GNSS ends (nearest true step within 0.3 s)."""
    tt, th, t_gnss = truth
    k = np.searchsorted(tt, t_s).clip(1, tt.size - 1)
    k = np.where(np.abs(tt[k - 1] - t_s) < np.abs(tt[k] - t_s), k - 1, k)
    ok = (np.abs(tt[k] - t_s) < 0.3) & (t_s > t_gnss)
    return np.asarray(np.abs((heading - th[k] + 180.0) % 360.0 - 180.0)[ok])


def sim_walk(job: tuple[str, int, float]) -> dict[str, Any]:
    """Simulate one guidance-style walk and compare the two PDRs on it (a row of the summary)."""
    from bench.guidance_eval import ATTITUDES, GNSS_UNTIL_S, _net, _shortest
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    name, seed, batch_s = job
    net = _net(name)
    planned = _shortest(net, np.random.default_rng([seed, 0x6775_6964]), 300.0, 500.0)
    cfg = SimConfig(seed=seed, attitude=ATTITUDES[seed % 3], gnss_until_s=GNSS_UNTIL_S)  # type: ignore[arg-type]
    sim = simulate(net, cfg, route=route_from_nodes(net, planned), map_name=name)
    st = sim.truth.steps
    truth = (np.array([s.t for s in st]), np.array([s.heading_deg for s in st]), GNSS_UNTIL_S)
    track = run(sim.walk, matching_pdr_config()).track
    steps = stream_walk(sim.walk, batch_s)
    ts, hs = np.array([s.t_s for s in steps]), np.array([s.heading_deg for s in steps])
    return {"name": f"{name}:{seed}", "attitude": cfg.attitude, "posture": SIM_POSTURE[cfg.attitude],
            "truth": len(st), "batch": len(track), "stream": len(steps),
            "batch_err": _truth_errors(track.t_s, track.heading_deg, truth).tolist(),
            "stream_err": _truth_errors(ts, hs, truth).tolist()}  # fmt: skip


def oxford_walk(job: tuple[Path, float]) -> dict[str, Any]:
    """Step counts of both PDRs on one Oxford optimisation recording."""
    path, batch_s = job
    walk, _ = read_any(path, "oxford")
    place = next((v for k, v in OXFORD_POSTURE.items() if f"_{k}_" in path.name + "_"), "other")
    truth = 0 if walk.ref_steps_t_s is None else int(walk.ref_steps_t_s.size)
    return {"name": path.name, "posture": place, "truth": truth, "batch": count_steps_fusion(walk).steps,
            "stream": len(stream_walk(walk, batch_s))}  # fmt: skip


#: A stream walk diverges where its dead-reckoned position (both PDRs started at the true position when GNSS
#: ends) is this much (metres) farther from the truth than the batch PDR's.
DIVERGE_M = 10.0


def _dead_reckon(t_s: np.ndarray, length_m: np.ndarray, heading_deg: np.ndarray, t_from: float,  # type: ignore[type-arg]
                 start: tuple[float, float], at_s: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]  # fmt: skip
    """(k, 2) east/north (metres) at the times ``at_s`` of a track dead-reckoned from ``start`` at ``t_from``."""
    k = t_s > t_from
    h = np.radians(heading_deg[k])
    e = start[0] + np.r_[0.0, np.cumsum(length_m[k] * np.sin(h))]
    n = start[1] + np.r_[0.0, np.cumsum(length_m[k] * np.cos(h))]
    i = np.searchsorted(t_s[k], at_s, side="right")  # steps taken by then
    return np.column_stack([e[i], n[i]])


def _aligned_error(dr: np.ndarray, true: np.ndarray, start: tuple[float, float]) -> np.ndarray:  # type: ignore[type-arg]
    """|dead-reckoned − true| (metres) after the one rotation and scale about ``start`` that fit the whole span
    best (least squares): what a matcher that learns a constant heading bias and step scale cannot absorb."""
    z = (dr[:, 0] - start[0]) + 1j * (dr[:, 1] - start[1])
    w = (true[:, 0] - start[0]) + 1j * (true[:, 1] - start[1])
    c = np.vdot(z, w) / max(float(np.vdot(z, z).real), 1e-9)
    return np.asarray(np.abs(c * z - w))


def _signed(d: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    return np.asarray((d + 180.0) % 360.0 - 180.0)


def diverge_walk(job: tuple[str, int, float]) -> dict[str, Any]:
    """One guidance followed walk (as ``bench.guidance_eval`` makes it): both PDRs dead-reckoned from the true
    position when GNSS ends, each with its best constant rotation and scale (:func:`_aligned_error`); the first
    step where the stream's error exceeds the batch's by DIVERGE_M, and what differs up to there (steps, step
    length, constant heading error, heading error after turns)."""
    from bench.guidance_eval import ATTITUDES, GNSS_UNTIL_S, _net, _shortest
    from navpdr.pdr.stream import StreamPdr
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    name, seed, batch_s = job
    net = _net(name)
    planned = _shortest(net, np.random.default_rng([seed, 0x6775_6964]), 300.0, 500.0)
    cfg = SimConfig(seed=seed, attitude=ATTITUDES[seed % 3], gnss_until_s=GNSS_UNTIL_S)  # type: ignore[arg-type]
    sim = simulate(net, cfg, route=route_from_nodes(net, planned), map_name=name)
    walk, st = sim.walk, sim.truth.steps
    tt = np.array([s.t for s in st])
    te, tn = np.array([s.e for s in st]), np.array([s.n for s in st])
    th, tl = np.array([s.heading_deg for s in st]), np.array([s.length_m for s in st])
    res = run(walk, matching_pdr_config())
    track, b_off = res.track, res.collection.get("walking_offset") or {}
    b_fit = (res.collection["magnetometer"]["fit"] or {}).get("kind")
    pdr = StreamPdr(None, walk.start_time)
    steps, t, frozen_state = [], walk.t_start_s, None
    while t <= walk.t_end_s:
        part = walk.window(t, t + batch_s)
        t += batch_s
        if part.acc is not None and len(part.acc):
            steps.extend(pdr.feed(part))
            if pdr.frozen and frozen_state is None:
                frozen_state = pdr.to_json()
    ts = np.array([s.t_s for s in steps])
    ls, hs = np.array([s.length_m for s in steps]), np.array([s.heading_deg for s in steps])
    i0 = int(np.searchsorted(tt, GNSS_UNTIL_S))
    t_from, start = float(tt[i0 - 1]), (float(te[i0 - 1]), float(tn[i0 - 1]))
    at = tt[i0:]
    true = np.column_stack([te[i0:], tn[i0:]])
    err_s = _aligned_error(_dead_reckon(ts, ls, hs, t_from, start, at), true, start)
    err_b = _aligned_error(_dead_reckon(track.t_s, track.step_length_m, track.heading_deg, t_from, start, at),
                           true, start)  # fmt: skip
    worse = np.flatnonzero(err_s - err_b > DIVERGE_M)
    j = int(worse[0]) if worse.size else at.size - 1
    t_div = float(at[j])
    # up to the divergence (or the end): what the stream does differently
    n_true = int(((tt > t_from) & (tt <= t_div)).sum())
    n_s, n_b = int(((ts > t_from) & (ts <= t_div)).sum()), int(((track.t_s > t_from) & (track.t_s <= t_div)).sum())
    true_len = float(tl[(tt > t_from) & (tt <= t_div)].mean())
    win_s, win_b = (ts > t_from) & (ts <= t_div), (track.t_s > t_from) & (track.t_s <= t_div)

    # heading error against the true step heading nearest in time; "turning": within 3 s after a true bearing change
    def herr(tq: np.ndarray, hq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
        k = np.clip(np.searchsorted(tt, tq), 0, tt.size - 1)
        turn = np.abs(_signed(np.diff(th, prepend=th[0]))) > 20.0
        t_turn = tt[turn]
        since = tq - t_turn[np.clip(np.searchsorted(t_turn, tq, side="right") - 1, 0, None)] if t_turn.size else tq
        return _signed(hq - th[k]), (since >= 0) & (since < 3.0)

    def shift(tq: np.ndarray, hq: np.ndarray) -> tuple[float, float]:  # type: ignore[type-arg]
        """Median heading error (degrees) over the 30 s of GNSS before it ends, and over the 60 s after."""
        e, _ = herr(tq, hq)
        before = (tq > GNSS_UNTIL_S - 30.0) & (tq <= GNSS_UNTIL_S)
        after_ = (tq > GNSS_UNTIL_S) & (tq <= GNSS_UNTIL_S + 60.0)
        return (float(np.median(e[before])) if before.any() else math.nan,
                float(np.median(e[after_])) if after_.any() else math.nan)  # fmt: skip

    ds, turn_s = herr(ts[win_s], hs[win_s])
    db, _ = herr(track.t_s[win_b], track.heading_deg[win_b])
    straight = ~turn_s
    fz = frozen_state or pdr.to_json()
    return {
        "name": f"{name}:{seed}",
        "attitude": cfg.attitude,
        "diverged": bool(worse.size),
        "t_div": t_div,
        "err_end_stream": float(err_s[-1]),
        "err_end_batch": float(err_b[-1]),
        "err_p95_stream": float(np.percentile(err_s, 95)),
        "err_p95_batch": float(np.percentile(err_b, 95)),
        "steps_true": n_true,
        "steps_stream": n_s,
        "steps_batch": n_b,
        "len_true": true_len,
        "len_stream": float(ls[win_s].mean()) if win_s.any() else math.nan,
        "len_batch": float(track.step_length_m[win_b].mean()) if win_b.any() else math.nan,
        "bias_stream": float(np.median(ds[straight])) if straight.any() else math.nan,
        "bias_batch": float(np.median(db)) if db.size else math.nan,
        "turn_err_stream": float(np.median(np.abs(ds[turn_s]))) if turn_s.any() else math.nan,
        "offset_applied": fz["walking_offset_deg"],
        "offset_learned": fz["walking_offset_learned_deg"],
        "shift_stream": shift(ts, hs),
        "shift_batch": shift(track.t_s, track.heading_deg),
        "batch_offset": b_off.get("offset_deg") if b_off.get("applied") else 0.0,
        "batch_offset_learned": b_off.get("offset_deg"),
        "batch_mag": b_fit,
        "fits_at_freeze": fz["fits"],
        "mag": fz["magnetometer"],
        "dropped": pdr.dropped_handling,
        "notes": fz["notes"][-2:],
    }


def cause(r: dict[str, Any]) -> str:
    """The largest difference of a diverged stream walk from the batch PDR, as a metre budget at the divergence:
    missing / extra steps and step length (along the route), a constant heading error (cross-track), the heading
    error after turns (filter lag)."""
    dist = r["steps_true"] * r["len_true"]
    steps_m = abs(r["steps_stream"] - r["steps_batch"]) * r["len_true"]
    length_m = abs(r["len_stream"] - r["len_batch"]) * r["steps_stream"]
    extra_deg = abs(r["bias_stream"]) - min(abs(r["bias_stream"]), abs(r["bias_batch"]))
    bias_m = abs(math.sin(math.radians(extra_deg))) * dist
    budget = {"steps": steps_m, "step length": length_m, "heading bias": bias_m}
    c = max(budget, key=lambda k: budget[k])
    if c == "heading bias":
        c = "walking offset" if abs(r["offset_applied"] - r["batch_offset"]) > 3.0 else "calibration"
    return c


def diverge(seed_set: int, walks: int, jobs: int, batch_s: float) -> None:
    """--diverge: the followed walks of bench.guidance_eval's set ``seed_set``, stream against batch."""
    from bench.guidance_eval import MAPS, SEED_BASE

    todo = [(m, SEED_BASE[m] + 1000 * seed_set + i, batch_s) for m in MAPS for i in range(walks)]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(jobs) as ex:
        for r in ex.map(diverge_walk, todo):
            rows.append(r)
            c = cause(r) if r["diverged"] else "-"
            print(
                f"{r['name']:<20} {r['attitude']:<7} {'DIVERGED' if r['diverged'] else 'ok      '} "
                f"t {r['t_div']:6.1f}  end err s/b {r['err_end_stream']:6.1f} / {r['err_end_batch']:6.1f} m  "
                f"steps t/s/b {r['steps_true']}/{r['steps_stream']}/{r['steps_batch']}  "
                f"len t/s/b {r['len_true']:.3f}/{r['len_stream']:.3f}/{r['len_batch']:.3f}  "
                f"bias s/b {r['bias_stream']:5.1f}/{r['bias_batch']:5.1f}°  turn {r['turn_err_stream']:5.1f}°  "
                f"offset s {r['offset_applied']} ({r['offset_learned']}) b {r['batch_offset']} "
                f"({r['batch_offset_learned']})  fits {r['fits_at_freeze']} {r['mag']} b {r['batch_mag']}  "
                f"dropped {r['dropped']}  bias before/after GNSS end s {r['shift_stream'][0]:5.1f}/"
                f"{r['shift_stream'][1]:5.1f} b {r['shift_batch'][0]:5.1f}/{r['shift_batch'][1]:5.1f}°  cause {c}"
            )
    causes = defaultdict(list)
    for r in rows:
        if r["diverged"]:
            causes[cause(r)].append(r["name"])
    print(f"diverged {sum(r['diverged'] for r in rows)} of {len(rows)}")
    for c, names in sorted(causes.items(), key=lambda kv: -len(kv[1])):
        print(f"  {c:<16} {len(names):3d}  {' '.join(names)}")


def memory(length_m: float, cal_span_s: float | None) -> None:
    """--memory: one long simulated walk with GNSS throughout (the calibration learns all the way), fed in 1 s
    batches; every 5 minutes walked, the session's buffers (:meth:`StreamPdr.buffer_sizes`) and the Python heap
    it holds (tracemalloc: memory allocated since the session was made and still alive, the steps given out
    not kept)."""
    import tracemalloc

    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr.stream import StreamPdr
    from navpdr.sim import SimConfig, simulate

    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    walk = simulate(net, SimConfig(seed=7, length_m=length_m), map_name="kusatsu").walk
    cfg = None if cal_span_s is None else StreamPdrConfig(cal_span_s=cal_span_s)
    print(f"{walk.t_end_s - walk.t_start_s:.0f} s walk ({length_m:.0f} m), GNSS throughout, cal_span_s "
          f"{(cfg or StreamPdrConfig()).cal_span_s:g} s")  # fmt: skip
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    pdr = StreamPdr(cfg, walk.start_time)
    t, mark, steps = walk.t_start_s, walk.t_start_s + 300.0, 0
    while t <= walk.t_end_s:
        steps += len(pdr.feed(walk.window(t, t + 1.0)))
        t += 1.0
        if t >= mark:
            mark += 300.0
            kb = (tracemalloc.get_traced_memory()[0] - base) / 1024
            print(
                f"  {(t - walk.t_start_s) / 60:5.1f} min  {steps:5d} steps  session heap {kb:8.0f} kB  "
                + "  ".join(f"{k} {v}" for k, v in pdr.buffer_sizes().items())
            )
    tracemalloc.stop()


#: --swap: which of the stream's step fields take the batch PDR's value (nearest batch step in time).
SWAPS = {"stream": (), "batch heading": ("heading",), "batch length": ("length",), "batch both": ("heading", "length")}


class _SwapPdr:
    """The live session's stream PDR, with the heading and/or length of each step it gives out replaced by the
    batch ``fusion`` PDR's (its step nearest in time): which part of the stream loses the live matcher."""

    def __init__(self, walk: Walk, swap: tuple[str, ...]) -> None:
        from navpdr.pdr.stream import StreamPdr

        self._pdr = StreamPdr(None, walk.start_time)
        track = run(walk, matching_pdr_config()).track
        self._t, self._h, self._l = track.t_s, track.heading_deg, track.step_length_m
        self._swap = swap

    def __getattr__(self, name: str) -> Any:
        return getattr(self._pdr, name)

    def feed(self, batch: Walk) -> list[Any]:
        from dataclasses import replace

        out = []
        for s in self._pdr.feed(batch):
            k = int(np.clip(np.searchsorted(self._t, s.t_s), 1, self._t.size - 1))
            k = k - 1 if abs(self._t[k - 1] - s.t_s) < abs(self._t[k] - s.t_s) else k
            near = abs(self._t[k] - s.t_s) < 0.5
            h = float(self._h[k]) if near and "heading" in self._swap else s.heading_deg
            ln = float(self._l[k]) if near and "length" in self._swap else s.length_m
            out.append(replace(s, heading_deg=h, length_m=ln))
        return out


def swap_walk(job: tuple[str, int, str]) -> dict[str, Any]:
    """Replay one followed guidance walk (as ``bench.guidance_eval``) through a live session whose stream PDR
    has the fields of ``SWAPS[variant]`` from the batch PDR: false off_route alarms, the live matcher's p95."""
    from bench.guidance_eval import ATTITUDES, GNSS_UNTIL_S, Outcome, _net, _Recorder, _score, _shortest, replay
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    name, seed, variant = job
    net = _net(name)
    planned = _shortest(net, np.random.default_rng([seed, 0x6775_6964]), 300.0, 500.0)
    cfg = SimConfig(seed=seed, attitude=ATTITUDES[seed % 3], gnss_until_s=GNSS_UNTIL_S)  # type: ignore[arg-type]
    sim = simulate(net, cfg, route=route_from_nodes(net, planned), map_name=name)
    la, lo = net.to_latlon(net.node_xy[[planned[-1]]])
    live = _Recorder("eval", net, (float(la[0]), float(lo[0])))
    live.pdr = _SwapPdr(sim.walk, SWAPS[variant])  # type: ignore[assignment]
    batch_end = replay(live, sim.walk)
    o = _score(Outcome("follow", name, seed, attitude=cfg.attitude), live, batch_end, sim.truth, net,
               [int(e) for e in sim.route.edges], None)  # fmt: skip
    return {"name": f"{name}:{seed}", "variant": variant, "attitude": cfg.attitude, "false": o.false_alarms,
            "p95": o.err_p95_m}  # fmt: skip


def swap(seed_set: int, walks: int, jobs: int, only: str) -> None:
    """--swap: each followed walk of guidance set ``seed_set`` replayed with every SWAPS variant."""
    from bench.guidance_eval import MAPS, SEED_BASE

    names = [(m, SEED_BASE[m] + 1000 * seed_set + i) for m in MAPS for i in range(walks)]
    names = [(m, sd) for m, sd in names if not only or f"{m}:{sd}" in only.split(",")]
    todo = [(m, sd, v) for m, sd in names for v in SWAPS]
    res: dict[tuple[str, str], dict[str, Any]] = {}
    with ProcessPoolExecutor(jobs) as ex:
        for r in ex.map(swap_walk, todo):
            res[r["name"], r["variant"]] = r
    print(f"{'walk':<20} {'attitude':<8} " + "  ".join(f"{v:>22}" for v in SWAPS) + "   (false alarms, live p95 m)")
    for m, sd in names:
        n = f"{m}:{sd}"
        print(
            f"{n:<20} {res[n, 'stream']['attitude']:<8} "
            + "  ".join(f"{res[n, v]['false']:>12d} {res[n, v]['p95']:7.1f} m" for v in SWAPS)
        )
    for v in SWAPS:
        rs = [res[f"{m}:{sd}", v] for m, sd in names]
        print(
            f"  {v:<14} walks without a false off_route {sum(r['false'] == 0 for r in rs)} / {len(rs)}, "
            f"live p95 <= 10 m {sum(r['p95'] <= 10.0 for r in rs)} / {len(rs)}"
        )


#: ``--posture-set``: steps right after a posture change whose heading error is reported apart (the carried ones).
POSTURE_FIRST_STEPS = 20


def _live_session(net: Any) -> Any:
    """A live session (no destination) that keeps its stream PDR's steps and its matched answers as
    ``navpdr match --json`` rows."""
    from navpdr.server.live import LiveSession

    class _Live(LiveSession):
        pdr_steps: list[Any]
        rows: list[dict[str, Any]]

        def _match_step(self, step: Any) -> None:
            self.pdr_steps.append(step)
            super()._match_step(step)

        def _answer(self, a: Any, post: Any = None) -> None:
            super()._answer(a, post)
            self.rows.append({"t": a.t_s, "lat": a.lat_deg, "lon": a.lon_deg, "edge": a.edge,
                              "edge_nodes": list(a.edge_nodes), "street": a.street})  # fmt: skip

    live = _Live("posture", net)
    live.pdr_steps, live.rows = [], []
    return live


def _segments(ts: np.ndarray, mid: list[float] | None, t_gnss: float) -> dict[str, np.ndarray]:  # type: ignore[type-arg]
    """Masks of the steps (times ``ts``, s) after GNSS: all; with a mid-walk posture (``mid``: its true start
    and end), in it, after the return, and the first :data:`POSTURE_FIRST_STEPS` after each of the two changes."""
    after = ts > t_gnss
    if not mid:
        return {"all": after}
    a, b = mid
    first = np.zeros(ts.size, dtype=bool)
    for c in (a, b):
        first[np.flatnonzero(ts > c)[:POSTURE_FIRST_STEPS]] = True
    return {"all": after, "mid": after & (ts > a) & (ts < b), "back": after & (ts > b), "first": after & first}


def _errors_by_segment(ts: np.ndarray, hs: np.ndarray, truth: tuple[np.ndarray, np.ndarray],  # type: ignore[type-arg]
                       mid: list[float] | None, t_gnss: float) -> dict[str, list[float]]:  # type: ignore[type-arg]  # fmt: skip
    """|heading − true bearing| (degrees) of the steps of each :func:`_segments` segment (nearest true step
    within 0.3 s)."""
    tt, th = truth
    k = np.searchsorted(tt, ts).clip(1, tt.size - 1)
    k = np.where(np.abs(tt[k - 1] - ts) < np.abs(tt[k] - ts), k - 1, k)
    ok = np.abs(tt[k] - ts) < 0.3
    d = np.abs((hs - th[k] + 180.0) % 360.0 - 180.0)
    return {name: d[m & ok].tolist() for name, m in _segments(ts, mid, t_gnss).items()}


def posture_walk(path: Path) -> dict[str, Any]:
    """One walk of a stress set (``bench.evalset --stress``): the stream and batch PDRs' headings against the
    truth per segment (:func:`_segments`), step counts, and the live session (stream PDR + online matcher, 1 s
    batches of the walk's CSV) scored against the truth after GNSS (edge and street share, decisions)."""
    from bench.guidance_eval import _net
    from navpdr.matching.score import score_detail
    from navpdr.server.live import parse_batch
    from navpdr.server.replay import split_batches

    truth = json.loads(path.with_suffix("").with_suffix(".truth.json").read_text())
    name, t_gnss = Path(truth["map"]).stem, float(truth["gnss_until_s"])
    st = truth["steps"]
    ref = (np.array([s["t"] for s in st]), np.array([s["heading_deg"] for s in st]))
    mid = (truth["info"].get("stress") or {}).get("attitude_mid_s")
    live = _live_session(_net(name))
    for seq, body in enumerate(split_batches(path.read_text())):
        live.feed(seq, parse_batch(body))
    track = run(read_walk(path), matching_pdr_config()).track
    ts = np.array([s.t_s for s in live.pdr_steps])
    hs = np.array([s.heading_deg for s in live.pdr_steps])
    score = score_detail({"steps": live.rows, "decisions": live.decisions()}, truth, path.stem, t_gnss).score
    return {"name": path.stem, "map": name, "mid": mid, "truth": len(st), "batch": len(track),
            "stream": len(live.pdr_steps), "warnings": getattr(live.pdr, "warnings", []),
            "posture_offsets": live.pdr.to_json().get("posture_offsets", []),
            "stream_err": _errors_by_segment(ts, hs, ref, mid, t_gnss),
            "batch_err": _errors_by_segment(track.t_s, track.heading_deg, ref, mid, t_gnss),
            "live": {"edge": score.edge_correct, "street": score.street_correct, "steps": score.steps,
                     "correct": score.decisions_correct, "matched": score.decisions_matched,
                     "true": score.decisions_true}}  # fmt: skip


def posture_report(rows: list[dict[str, Any]]) -> None:
    """Per walk and per map (walks with a mid-walk posture and without): step counts, p50 / p95 heading error of
    each PDR per segment, the live session's edge share and decision precision / recall after GNSS."""
    for r in rows:
        e = r["stream_err"]
        seg = "  ".join(f"{k} {np.median(v):5.1f}/{np.percentile(v, 95):5.1f}" for k, v in e.items() if v)
        lv = r["live"]
        print(f"{r['name']:<18} mid {'-' if not r['mid'] else 'yes':<3} steps truth {r['truth']:5d} batch "
              f"{r['batch']:5d} stream {r['stream']:5d}  stream heading p50/p95 {seg}  live edge "
              f"{100 * lv['edge']:5.1f} %  dec {lv['correct']}/{lv['matched']}/{lv['true']}  "
              f"warn {len(r['warnings'])}")  # fmt: skip
    print(
        f"{'map':<14} {'walks':<9} {'live edge %':>11} {'dec P/R %':>11}  heading p50/p95 ° stream | batch: "
        "all · mid · back · first 20"
    )
    for m in sorted({r["map"] for r in rows}) + ["all"]:
        for kind in ("mid", "none"):
            rs = [r for r in rows if m in ("all", r["map"]) and bool(r["mid"]) == (kind == "mid")]
            if rs:
                print(f"{m:<14} {kind + ' ' + str(len(rs)):<9} {_live_pooled(rs)}  {_heading_pooled(rs)}")


def _live_pooled(rs: list[dict[str, Any]]) -> str:
    n = sum(r["live"]["steps"] for r in rs)
    edge = sum(r["live"]["edge"] * r["live"]["steps"] for r in rs) / max(n, 1)
    c, p, t = (sum(r["live"][k] for r in rs) for k in ("correct", "matched", "true"))
    return f"{100 * edge:11.1f} {100 * c / max(p, 1):5.1f}/{100 * c / max(t, 1):5.1f}"


def _heading_pooled(rs: list[dict[str, Any]]) -> str:
    parts = []
    for seg in ("all", "mid", "back", "first"):
        q = []
        for key in ("stream_err", "batch_err"):
            v = np.concatenate([np.asarray(r[key].get(seg, [])) for r in rs])
            q.append(f"{np.median(v):.1f}/{np.percentile(v, 95):.1f}" if v.size else "-")
        parts.append(" | ".join(q))
    return " · ".join(parts)


def posture_set(folder: Path, walks: int, jobs: int) -> None:
    """:func:`posture_walk` on the first ``walks`` walks per map of a stress set, then :func:`posture_report`."""
    paths = [p for d in sorted(x for x in folder.iterdir() if x.is_dir()) for p in sorted(d.glob("*.csv"))[:walks]]
    if not paths:
        raise SystemExit(f"bench.stream_pdr: no walks in {folder}; run python -m bench.evalset --stress first")
    with ProcessPoolExecutor(jobs) as ex:
        rows = list(ex.map(posture_walk, paths))
    posture_report(rows)


def summary(rows: list[dict[str, Any]]) -> None:
    """Per posture: median |step count error| of each PDR, and for the simulated walks the median over walks
    of the p50 and p95 heading error against the truth after GNSS."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["posture"]].append(r)
    print(
        f"{'posture':<8} {'walks':>5}  step count |error| % median (max): batch / stream   "
        "heading vs truth after GNSS, median walk p50 / p95: batch / stream"
    )
    for posture in ("hand", "pocket", "swing", "bag", "other"):
        rs = [r for r in by.get(posture, []) if r["truth"] > 0]
        if not rs:
            continue
        eb = [100 * abs(r["batch"] - r["truth"]) / r["truth"] for r in rs]
        es = [100 * abs(r["stream"] - r["truth"]) / r["truth"] for r in rs]
        line = (f"{posture:<8} {len(rs):>5}  {np.median(eb):5.2f} ({max(eb):5.2f}) / {np.median(es):5.2f} "
                f"({max(es):5.2f})")  # fmt: skip
        hs = [r for r in rs if r.get("batch_err") and r.get("stream_err")]
        if hs:

            def q(key: str, p: float, hs: list[dict[str, Any]] = hs) -> float:
                return float(np.median([np.percentile(r[key], p) for r in hs]))

            line += (f"   {len(hs)} walks: {q('batch_err', 50):5.1f} / {q('batch_err', 95):5.1f}° and "
                     f"{q('stream_err', 50):5.1f} / {q('stream_err', 95):5.1f}°")  # fmt: skip
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--gyro-tau", type=float, default=None, help="the stream PDR's gyro time constant (0: off)")
    ap.add_argument("--only", default="", help="walks whose name contains this")
    ap.add_argument("--sim", type=int, default=0, help="simulated guidance-style walks per map (0: none)")
    ap.add_argument("--sim-seed", type=int, default=2, help="which set of simulated walks")
    ap.add_argument("--oxford", action="store_true", help="also the Oxford step-count recordings")
    ap.add_argument("--no-shared", action="store_true", help="skip the shared real and independent walks")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--diverge",
        type=int,
        default=None,
        metavar="SET",
        help="the followed walks of bench.guidance_eval's --seed SET: where the stream departs from batch",
    )
    ap.add_argument("--walks", type=int, default=12, help="--diverge: followed walks per map")
    ap.add_argument(
        "--memory",
        type=float,
        default=None,
        metavar="METRES",
        help="the session's memory over one long simulated walk of this length (GNSS throughout)",
    )
    ap.add_argument("--cal-span", type=float, default=None, help="--memory: the stream PDR's cal_span_s")
    ap.add_argument(
        "--swap",
        type=int,
        default=None,
        metavar="SET",
        help="replay guidance set SET's followed walks with the stream's heading / length from batch",
    )
    ap.add_argument("--swap-only", default="", help="--swap: only these walks (map:seed,...)")
    ap.add_argument("--posture-set", type=Path, default=None, metavar="DIR",
                    help="a stress set (e.g. bench/out/evalset-stress-posture): per segment around the posture "
                         "changes, and the live session")  # fmt: skip
    args = ap.parse_args()
    if args.posture_set is not None:
        posture_set(args.posture_set, args.walks, args.jobs)
        return
    if args.swap is not None:
        swap(args.swap, args.walks, args.jobs, args.swap_only)
        return
    if args.memory is not None:
        memory(args.memory, args.cal_span)
        return
    if args.diverge is not None:
        diverge(args.diverge, args.walks, args.jobs, args.batch_s)
        return
    if not (0 <= args.sim <= 100 and 1 <= args.jobs <= 8):
        raise SystemExit("bench.stream_pdr: keep it bounded: --sim 0..100 per map, --jobs 1..8")
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.jobs) as ex:
        if args.sim:
            from bench.guidance_eval import MAPS, SEED_BASE

            jobs = [(m, SEED_BASE[m] + 1000 * args.sim_seed + i, args.batch_s) for m in MAPS for i in range(args.sim)]
            for r in ex.map(sim_walk, jobs):
                rows.append(r)
                b, s_ = np.asarray(r["batch_err"]), np.asarray(r["stream_err"])
                print(
                    f"{r['name']:<22} {r['attitude']:<7} truth {r['truth']:5d}  batch {r['batch']:5d}  stream "
                    f"{r['stream']:5d}  vs truth after GNSS p50/p95: batch {np.median(b):5.1f} / "
                    f"{np.percentile(b, 95):5.1f}°  stream {np.median(s_):5.1f} / {np.percentile(s_, 95):5.1f}°"
                )
        if args.oxford:
            opt = args.data / "walks" / "oxford" / "optimisation"
            paths = sorted(p for p in opt.iterdir() if p.is_dir()) if opt.is_dir() else []
            for r in ex.map(oxford_walk, [(p, args.batch_s) for p in paths]):
                rows.append(r)
                print(
                    f"oxford/{r['name']:<36} {r['posture']:<6} truth {r['truth']:5d}  batch {r['batch']:5d}  "
                    f"stream {r['stream']:5d}"
                )
    if rows:
        summary(rows)
    if args.no_shared:
        return
    items: list[tuple[str, Walk, Path | None]] = []
    for rel in WALKS:
        if args.only not in rel:
            continue
        try:
            items.append((rel, read_any(args.data / "walks" / rel)[0], None))
        except (NavpdrError, OSError) as exc:
            print(f"{rel:<44} error: {exc}")
    route = ROOT / "routes" / "kusatsu-bkc-walk.csv"
    paths = [route, *sorted((args.data / "sim-independent").glob("*.csv"))]
    items += [(f"{p.parent.name}/{p.name}", read_walk(p), p) for p in paths if args.only in p.name]
    for name, walk, path in items:
        truth = None if path is None else truth_heading(path)
        try:
            print(f"{name:<44} {compare(walk, args.batch_s, truth, args.gyro_tau)}")
        except NavpdrError as exc:
            print(f"{name:<44} error: {exc}")


if __name__ == "__main__":
    main()
