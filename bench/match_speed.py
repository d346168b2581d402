"""Matching speed: map load + index, offline matching steps/s, online latency and agreement, one core.

    python -m bench.match_speed --map kusatsu [--walks N] [--peer-walks M] [--json]
    python -m bench.match_speed --hour [--json]       # the 1-hour walk file: read, PDR, match; peak memory
    python -m bench.match_speed --map kusatsu --walks 5 --profile   # cProfile of offline matching
    python -m bench.match_speed --cold-start [--map kusatsu]        # JIT compile cost of a first `navpdr match`
    python -m bench.match_speed --map kyoto-station --walks 5 --peer-walks 0 --causal-limit [--causal-lags 10,30]

Data: the Simulator's fixed evaluation set with the phone flat (``python -m bench.evalset --flat-only``,
``bench/out/evalset-flat/``; ~1 km walks, GNSS lost after 60 s), the first ``--walks`` walks of the map.
Per walk the PDR ``navpdr match`` runs (``navpdr.pdr.run`` with ``matching_pdr_config()``) makes the track
(timed apart), then, each timed (wall and CPU):

* ``offline``: ``match_track(track, net, walk.gnss)`` — what ``navpdr match`` does (GNSS while it lasts);
* ``gnss_free``: ``match_track(track, net)`` — the input the peers get (the PDR track alone);
* ``online``: the same steps pushed one at a time into a ``MatchSession`` (lag 3) with the fixes the
  offline matcher uses; each push's latency is measured (wall and thread CPU time), and its per-step
  edges are compared with ``offline``'s (agreement; the disagreeing steps split by where the two edges
  meet: at a node passed nearly straight on, < 30° — timing along the street —, at a turn, or nowhere);
* ``--causal-limit``: what any matcher answering with the same lag could reach with offline matching's
  own machinery: ``match_track`` on the walk's first k + lag steps (the same particles up to row k + lag,
  the alignment over that prefix), its edge at step k compared with the whole walk's, at every
  ``--causal-every``-th step (also at the longer lags of ``--causal-lags``: how much hindsight offline's
  answer needs); beside it the online session's agreement on the same steps.

Scores: ``navpdr.matching.score`` against the truth files (correct edge share, decision precision/recall).
The PDR tracks are written to ``bench/out/tracks/<map>.json`` for ``bench.peers``. Map load = the
graphml through ``WalkNetwork.load`` (osmnx parse, frame, STRtree, labels); index = the matcher's flat
arrays (``MatchGraph.from_network``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

from bench._measure import OUT, ROOT, emit, peak_rss_mib, pin_one_core, timed

EVALSET = OUT / "evalset-flat"
MAPS = {
    "kusatsu": "maps/kusatsu.graphml",
    "kyoto-station": "maps/kyoto-station.graphml",
    "hieizan": "maps/hieizan.graphml",
}


def match_all_runs(track: Any, net: Any, gnss: Any, cfg: Any) -> Any:
    """The offline rule the online session mirrors when it runs ``cfg.runs.max_runs`` filters: ``match_track``
    with ``min_runs`` raised to ``max_runs`` (every run made, the highest evidence kept, the later of equal
    ones; ``info["run_kept"]`` says which)."""

    from navpdr.matching import match_track

    return match_track(track, net, gnss, cfg.updated(min_runs=cfg.runs.max_runs))


def warm_kernels(net: Any) -> None:
    """Load (or, after a code change, compile) the matcher's numba kernels before anything is timed: a
    20-step walk from the map's first node, offline and online, with 10 particles."""
    from navpdr.geo import LocalFrame
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.online import match_track_online
    from navpdr.track import Track

    lat, lon = net.to_latlon(np.asarray(net.node_xy)[:1])
    frame = LocalFrame(float(lat[0]), float(lon[0]))
    t = np.arange(1, 21) * 0.5
    track = Track.from_steps(t, np.full(20, 0.7), np.zeros(20), frame, 0.0, 5.0)
    cfg = MatchConfig().updated(**{**OVERRIDES, "n_particles": 10, "max_runs": 1})
    match_track(track, net, None, cfg)
    match_track_online(track, net, None, cfg)


#: A disagreeing step this close (steps) to a change of the offline edge counts as "near a change".
NEAR_CHANGE_STEPS = 10


def _near_change(online_edge: np.ndarray, offline_edge: np.ndarray) -> int:
    """How many steps where the two edges differ lie within ``NEAR_CHANGE_STEPS`` of an offline edge change
    (a node passed a few steps early or late, as opposed to another branch for a stretch)."""
    bad = np.flatnonzero(online_edge != offline_edge)
    change = np.flatnonzero(offline_edge[1:] != offline_edge[:-1]) + 1
    if not bad.size or not change.size:
        return 0
    j = np.clip(np.searchsorted(change, bad), 1, change.size) - 1
    d = np.minimum(np.abs(bad - change[j]), np.abs(bad - change[np.minimum(j + 1, change.size - 1)]))
    return int(np.sum(d <= NEAR_CHANGE_STEPS))


#: A disagreement at a node where one edge continues the other within this angle (degrees) is "straight on".
STRAIGHT_DEG = 30.0


def _disagreement_kinds(g: Any, online_edge: np.ndarray, offline_edge: np.ndarray) -> dict[str, int]:
    """Disagreeing steps by where the two edges meet: ``straight_node`` (a shared node passed within
    ``STRAIGHT_DEG`` of straight on: a node passed earlier or later than offline), ``turn_node`` (a shared
    node with a sharper turn) or ``not_adjacent`` (no shared node: another branch, or several edges apart)."""
    from navpdr.matching._path import turn_angle_deg

    out = {"straight_node": 0, "turn_node": 0, "not_adjacent": 0}
    for k in np.flatnonzero(online_edge != offline_edge).tolist():
        a, b = int(online_edge[k]), int(offline_edge[k])
        common = {int(g.edge_u[a]), int(g.edge_v[a])} & {int(g.edge_u[b]), int(g.edge_v[b])}
        if not common:
            out["not_adjacent"] += 1
            continue
        node = min(common)
        leave_a = 1 if int(g.edge_u[a]) == node else -1  # direction leaving the node along a (and b)
        leave_b = 1 if int(g.edge_u[b]) == node else -1
        angle = turn_angle_deg(g, node, b, -leave_b, a, leave_a)  # walking in along b, out along a
        out["straight_node" if abs(angle) < STRAIGHT_DEG else "turn_node"] += 1
    return out


def _prefix(track: Any, n: int) -> Any:
    """The track's first ``n`` steps (same frame, start and accuracy)."""
    from navpdr.track import Track

    return Track(
        track.t_s[:n], track.step_length_m[:n], track.heading_deg[:n], track.e_m[:n], track.n_m[:n],
        track.frame, track.t0_s, track.start_acc_m,
    )  # fmt: skip


def _rel(path: Path) -> str:
    """``path`` relative to the project root when it lies inside it (else absolute), for bench.peers."""
    p = path.resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def _pct(x: np.ndarray, q: float) -> float:
    return round(float(np.percentile(x, q)) * 1e3, 4) if x.size else float("nan")


#: MatchConfig overrides of every match (``--config key=value,…``).
OVERRIDES: dict[str, Any] = {}


def measure_map(
    name: str,
    n_walks: int,
    peer_walks: int,
    evalset: Path = EVALSET,
    all_runs: bool = False,
    particles: int | None = None,
    online: dict[str, Any] | None = None,
    causal_every: int = 0,
    causal_lags: tuple[int, ...] = (),
) -> dict[str, Any]:
    """Everything for one map of the evaluation set; a JSON-ready dict (``particles``: a non-default
    particle count, for speed/accuracy trade-off studies; ``online``: MatchSession options;
    ``causal_every`` > 0: also the lag-limited offline reference at every so many steps, at the session's
    lag and at ``causal_lags``, see the module docstring)."""
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.network import graph_of
    from navpdr.matching.online import match_track_online
    from navpdr.matching.score import score_many
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    cpu_no = pin_one_core()
    manifest = json.loads((evalset / "manifest.json").read_text())
    rows = [r for r in manifest["walks"] if r["map"] == MAPS[name]][:n_walks]
    if not rows:
        raise SystemExit(f"match_speed: no walks of {name} in {evalset}/manifest.json")
    rss0 = peak_rss_mib()
    with timed() as t_load:
        net = WalkNetwork.load(ROOT / MAPS[name])
    with timed() as t_index:
        graph_of(net)  # builds the network's MatchGraph and caches it on the network
    rss_map = peak_rss_mib() - rss0
    warm_kernels(net)
    cfg = MatchConfig().updated(**OVERRIDES)
    cfg = cfg if particles is None else cfg.updated(n_particles=particles)
    res: dict[str, dict[str, Any]] = {
        k: {"wall_s": 0.0, "cpu_s": 0.0, "pairs": []} for k in ("offline", "offline_all_runs", "gnss_free", "online")
    }
    sub: dict[str, Any] = {"wall_s": 0.0, "cpu_s": 0.0, "steps": 0, "pairs": []}
    pdr = {"wall_s": 0.0, "cpu_s": 0.0}
    lat_wall: list[np.ndarray] = []
    lat_cpu: list[np.ndarray] = []
    agree = steps = agree_sure = n_sure = agree_1 = steps_1 = agree_all = agree_street = agree_street_all = 0
    off_near = 0  # disagreeing steps within NEAR_CHANGE_STEPS of an offline edge change
    kinds = {"straight_node": 0, "turn_node": 0, "not_adjacent": 0}
    lag = int((online or {}).get("lag_steps", 3))
    lags = sorted({lag, *causal_lags})
    causal = {"samples": 0, "online_agree": 0, "online_street_agree": 0}
    prefix_agree = {n: [0, 0] for n in lags}  # per lag: edge, street agreement of the prefix match
    failures: list[dict[str, str]] = []
    tracks_out = []
    for i, r in enumerate(rows):
        walk = read_walk(evalset / r["walk"])
        truth = json.loads((evalset / r["truth"]).read_text())
        stem = Path(r["walk"]).stem
        with timed() as t:
            track = run(walk, matching_pdr_config()).track
        pdr["wall_s"] += t["wall_s"]
        pdr["cpu_s"] += t["cpu_s"]
        lat, lon = track.latlon()
        tracks_out.append(
            {
                "name": stem,
                "truth": _rel(evalset / r["truth"]),
                "t": track.t_s.tolist(),
                "lat": lat.tolist(),
                "lon": lon.tolist(),
            }
        )
        try:
            with timed() as t:
                off = match_track(track, net, walk.gnss, cfg)
            res["offline"]["wall_s"] += t["wall_s"]
            res["offline"]["cpu_s"] += t["cpu_s"]
            res["offline"]["pairs"].append((stem, off.to_json(), truth))
            if all_runs:
                with timed() as t:
                    off_all = match_all_runs(track, net, walk.gnss, cfg)
                res["offline_all_runs"]["wall_s"] += t["wall_s"]
                res["offline_all_runs"]["cpu_s"] += t["cpu_s"]
                res["offline_all_runs"]["pairs"].append((stem, off_all.to_json(), truth))
            with timed() as t:
                free = match_track(track, net, None, cfg)
            res["gnss_free"]["wall_s"] += t["wall_s"]
            res["gnss_free"]["cpu_s"] += t["cpu_s"]
            res["gnss_free"]["pairs"].append((stem, free.to_json(), truth))
            if i < peer_walks:
                sub["wall_s"] += t["wall_s"]
                sub["cpu_s"] += t["cpu_s"]
                sub["steps"] += len(track)
                sub["pairs"].append((stem, free.to_json(), truth))
            with timed() as t:
                replay = match_track_online(track, net, walk.gnss, cfg, **(online or {}))
                onl, lw, lc = replay.result, replay.latency_s, replay.cpu_s
            res["online"]["wall_s"] += t["wall_s"]
            res["online"]["cpu_s"] += t["cpu_s"]
            res["online"]["pairs"].append((stem, onl.to_json(), truth))
            lat_wall.append(lw)
            lat_cpu.append(lc)
            agree += int(np.sum(onl.edge == off.edge))
            off_near += _near_change(onl.edge, off.edge)
            for kind, n_kind in _disagreement_kinds(graph_of(net), onl.edge, off.edge).items():
                kinds[kind] += n_kind
            if causal_every > 0:  # untimed: offline on the first k + lag steps, its step k vs the whole walk's
                for k in range(causal_every, len(track) + 1, causal_every):
                    for n in lags:
                        pre = match_track(_prefix(track, min(k + n, len(track))), net, walk.gnss, cfg)
                        prefix_agree[n][0] += int(pre.edge[k - 1] == off.edge[k - 1])
                        prefix_agree[n][1] += int(pre.street[k - 1] == off.street[k - 1])
                    causal["samples"] += 1
                    causal["online_agree"] += int(onl.edge[k - 1] == off.edge[k - 1])
                    causal["online_street_agree"] += int(onl.street[k - 1] == off.street[k - 1])
            agree_street += int(np.sum(np.asarray(onl.street) == np.asarray(off.street)))
            if all_runs:
                agree_all += int(np.sum(onl.edge == off_all.edge))
                agree_street_all += int(np.sum(np.asarray(onl.street) == np.asarray(off_all.street)))
            if off.info["run_kept"] == 0:  # offline kept its first filter run: the online one's
                agree_1 += int(np.sum(onl.edge == off.edge))
                steps_1 += len(track)
            sure = off.support >= 0.9
            agree_sure += int(np.sum((onl.edge == off.edge) & sure))
            n_sure += int(sure.sum())
            steps += len(track)
        except Exception as exc:  # a refused walk is reported, not fatal
            failures.append({"walk": stem, "error": f"{type(exc).__name__}: {exc}"[:200]})
    tracks_dir = OUT / "tracks"
    tracks_dir.mkdir(parents=True, exist_ok=True)
    (tracks_dir / f"{name}.json").write_text(json.dumps({"map": MAPS[name], "walks": tracks_out}))
    out: dict[str, Any] = {
        "measure": "match",
        "map": MAPS[name],
        "cpu_pinned": cpu_no,
        "walks": len(rows),
        "steps": steps,
        "failures": failures,
        "particles": cfg.particles.n_particles,
        "map_load_s": round(t_load["wall_s"], 3),
        "map_index_s": round(t_index["wall_s"], 3),
        "map_load_rss_mib": round(rss_map, 1),
        "nodes": int(net.n_nodes),
        "edges": int(net.n_edges),
        "pdr_wall_s": round(pdr["wall_s"], 3),
    }
    for key, v in res.items():
        if key == "offline_all_runs" and not all_runs:
            continue
        rep = score_many(v["pairs"]) if v["pairs"] else None
        out[key] = {
            "wall_s": round(v["wall_s"], 3),
            "cpu_s": round(v["cpu_s"], 3),
            "steps_per_s_wall": round(steps / v["wall_s"], 1) if v["wall_s"] else None,
            "steps_per_s_cpu": round(steps / v["cpu_s"], 1) if v["cpu_s"] else None,
            "edge_correct": round(rep.edge_correct, 4) if rep else None,
            "street_correct": round(rep.street_correct, 4) if rep else None,
            "precision": round(rep.precision, 4) if rep else None,
            "recall": round(rep.recall, 4) if rep else None,
            "error_p95_m": round(rep.error_p95_m, 2) if rep else None,
            "raw_error_p95_m": round(rep.raw_error_p95_m, 2) if rep else None,
        }
    lw_all = np.concatenate(lat_wall) if lat_wall else np.zeros(0)
    lc_all = np.concatenate(lat_cpu) if lat_cpu else np.zeros(0)
    out["online"].update(
        {
            "agreement_with_offline": round(agree / steps, 4) if steps else None,
            "disagreement_near_edge_change": round(off_near / (steps - agree), 4) if steps > agree else None,
            "disagreement_kinds": {k: round(v / steps, 4) for k, v in kinds.items()} if steps else None,
            "session": {k: v for k, v in (online or {}).items()},
            "agreement_with_offline_all_runs": round(agree_all / steps, 4) if steps and all_runs else None,
            "street_agreement_with_offline": round(agree_street / steps, 4) if steps else None,
            "street_agreement_with_offline_all_runs": round(agree_street_all / steps, 4)
            if steps and all_runs
            else None,
            "offline_sure_share": round(n_sure / steps, 4) if steps else None,
            "agreement_same_run": round(agree_1 / steps_1, 4) if steps_1 else None,
            "same_run_share": round(steps_1 / steps, 4) if steps else None,
            "agreement_where_offline_sure": round(agree_sure / n_sure, 4) if n_sure else None,
            "latency_wall_ms": {"p50": _pct(lw_all, 50), "p99": _pct(lw_all, 99), "max": _pct(lw_all, 100)},
            "latency_cpu_ms": {"p50": _pct(lc_all, 50), "p99": _pct(lc_all, 99), "max": _pct(lc_all, 100)},
        }
    )
    if causal_every > 0:
        n_c = causal["samples"]
        out["online"]["causal_limit"] = {
            "session_lag_steps": lag,
            "every_steps": causal_every,
            "samples": n_c,
            "online_agreement_same_steps": round(causal["online_agree"] / n_c, 4) if n_c else None,
            "online_street_agreement_same_steps": round(causal["online_street_agree"] / n_c, 4) if n_c else None,
            "prefix_offline_by_lag": {
                str(n): {
                    "agreement": round(a[0] / n_c, 4) if n_c else None,
                    "street_agreement": round(a[1] / n_c, 4) if n_c else None,
                }
                for n, a in prefix_agree.items()
            },
        }
    srep = score_many(sub["pairs"]) if sub["pairs"] else None
    out["peer_subset"] = {
        "walks": len(sub["pairs"]),
        "steps": sub["steps"],
        "steps_per_s_wall": round(sub["steps"] / sub["wall_s"], 1) if sub["wall_s"] else None,
        "steps_per_s_cpu": round(sub["steps"] / sub["cpu_s"], 1) if sub["cpu_s"] else None,
        "edge_correct": round(srep.edge_correct, 4) if srep else None,
        "street_correct": round(srep.street_correct, 4) if srep else None,
    }
    return out


def measure_cold_start(name: str, evalset: Path = EVALSET) -> dict[str, Any]:
    """The matcher's JIT compile cost: ``navpdr match WALK --map MAP`` (the map's first evaluation walk)
    as a fresh process, first with an empty numba cache (``NUMBA_CACHE_DIR`` a new temporary folder:
    every kernel is compiled), then again with that cache filled (kernels loaded from it), then with
    ``--online``; wall and CPU (the child's user + system) of each whole run, one core."""
    import os
    import resource
    import subprocess
    import sys
    import tempfile

    from bench._measure import ONE_CORE_ENV

    cpu_no = pin_one_core()
    manifest = json.loads((evalset / "manifest.json").read_text())
    row = next(r for r in manifest["walks"] if r["map"] == MAPS[name])
    cmd = [sys.executable, "-c", "from navpdr.cli import main; main()", "match", str(evalset / row["walk"])]
    cmd += ["--map", str(ROOT / MAPS[name])]
    out: dict[str, Any] = {"measure": "cold_start", "map": MAPS[name], "walk": row["walk"], "cpu_pinned": cpu_no}
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = {**os.environ, **ONE_CORE_ENV, "NUMBA_CACHE_DIR": cache}
        for label, extra in (("cold_cache", []), ("warm_cache", []), ("warm_cache_online", ["--online"])):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            w0 = time.perf_counter()
            p = subprocess.run(cmd + extra, cwd=ROOT, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - w0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            if p.returncode != 0:
                raise SystemExit(f"match_speed: {' '.join(cmd + extra)} failed: {p.stderr.strip()[-300:]}")
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            out[label] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}
    out["compile_cpu_s"] = round(out["cold_cache"]["cpu_s"] - out["warm_cache"]["cpu_s"], 2)
    return out


HOUR_WALK = OUT / "walk-1h-100hz.csv"


def measure_hour() -> dict[str, Any]:
    """Match the 1-hour 100 Hz walk of ``bench.pdr_speed`` (GNSS all along) as ``navpdr match`` would:
    read the walk file, the PDR navpdr match runs, match; time and peak memory of this process (the walk file
    is written once, by another process, to bench/out/walk-1h-100hz.csv)."""
    import subprocess
    import sys

    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    if not HOUR_WALK.exists():
        cmd = [sys.executable, "-m", "bench.pdr_speed", "--write-walk", str(HOUR_WALK)]
        subprocess.run(cmd, cwd=ROOT, check=True)
    cpu_no = pin_one_core()
    walk = read_walk(HOUR_WALK)
    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    warm_kernels(net)
    track = run(walk, matching_pdr_config()).track
    rss_before = peak_rss_mib()
    with timed() as t:
        match_track(track, net, walk.gnss, MatchConfig().updated(**OVERRIDES))
    rss_after = peak_rss_mib()
    tracemalloc.start()
    match_track(track, net, walk.gnss, MatchConfig().updated(**OVERRIDES))
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # the PDR track holds about half the true steps of this walk; a track of every true step (from the
    # walk's ref_* rows: one per true step) shows the memory of a full hour of steps
    from navpdr.geo import LocalFrame
    from navpdr.track import Track

    assert walk.ref is not None
    frame = LocalFrame(float(walk.ref.lat_deg[0]), float(walk.ref.lon_deg[0]))
    e, n = frame.to_enu(walk.ref.lat_deg, walk.ref.lon_deg)
    de, dn = np.diff(e), np.diff(n)
    full = Track.from_steps(
        walk.ref.t_s[1:], np.hypot(de, dn), np.degrees(np.arctan2(de, dn)), frame, float(walk.ref.t_s[0]), 5.0
    )
    with timed() as t_full:
        match_track(full, net, None, MatchConfig().updated(**OVERRIDES))
    rss_full = peak_rss_mib()
    tracemalloc.start()
    match_track(full, net, None, MatchConfig().updated(**OVERRIDES))
    _, traced_full = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "measure": "match_hour",
        "true_steps_track": {
            "steps": len(full),
            "wall_s": round(t_full["wall_s"], 3),
            "cpu_s": round(t_full["cpu_s"], 3),
            "rss_peak_mib": round(rss_full, 1),
            "tracemalloc_peak_mib": round(traced_full / 2**20, 1),
        },
        "cpu_pinned": cpu_no,
        "walk": str(HOUR_WALK.relative_to(ROOT)),
        "walk_duration_s": round(walk.duration_s, 1),
        "steps": len(track),
        "wall_s": round(t["wall_s"], 3),
        "cpu_s": round(t["cpu_s"], 3),
        "steps_per_s_wall": round(len(track) / t["wall_s"], 1),
        "rss_before_match_mib": round(rss_before, 1),
        "rss_peak_mib": round(rss_after, 1),
        "tracemalloc_peak_mib": round(traced / 2**20, 1),
    }


def profile_map(name: str, n_walks: int, evalset: Path = EVALSET) -> str:
    """cProfile of offline matching (``match_track`` with GNSS) over the first walks; the top entries."""
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    pin_one_core()
    manifest = json.loads((evalset / "manifest.json").read_text())
    rows = [r for r in manifest["walks"] if r["map"] == MAPS[name]][:n_walks]
    net = WalkNetwork.load(ROOT / MAPS[name])
    work = []
    for r in rows:
        walk = read_walk(evalset / r["walk"])
        work.append((run(walk, matching_pdr_config()).track, walk.gnss))
    cfg = MatchConfig().updated(**OVERRIDES)
    match_track(work[0][0], net, work[0][1], cfg)  # warm caches (MatchGraph, nx graph) and kernels
    prof = cProfile.Profile()
    prof.enable()
    for track, gnss in work:
        match_track(track, net, gnss, cfg)
    prof.disable()
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("tottime").print_stats(18)
    st.sort_stats("cumulative").print_stats(14)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", choices=sorted(MAPS), default=None)
    ap.add_argument("--walks", type=int, default=100, help="first N walks of the map (default 100)")
    ap.add_argument("--peer-walks", type=int, default=10, help="walks also scored GNSS-free for the peer table")
    ap.add_argument("--hour", action="store_true", help="match the 1-hour 100 Hz walk instead")
    ap.add_argument(
        "--cold-start", action="store_true", help="time `navpdr match` with an empty, then a filled numba cache"
    )
    ap.add_argument("--profile", action="store_true", help="print a cProfile of offline matching")
    ap.add_argument("--evalset", type=Path, default=EVALSET, help="evaluation set folder (with manifest.json)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--particles", type=int, default=None, help="particles (default: MatchConfig's, 2000)")
    ap.add_argument("--config", default="", help="MatchConfig overrides of every match: key=value,key=value")
    ap.add_argument(
        "--online-runs",
        type=int,
        default=None,
        help="filter runs of the online session (default: as many of MatchConfig.runs.max_runs as "
        "the online particle budget allows, three at 2000 particles)",
    )
    ap.add_argument("--online-choose", choices=("rerun", "best"), default=None, help="the session's run choice")
    ap.add_argument(
        "--causal-limit",
        action="store_true",
        help="also match each walk's first k + lag steps offline at every --causal-every-th step k: the "
        "agreement with the whole walk's offline match that the offline machinery itself reaches at that lag",
    )
    ap.add_argument("--causal-every", type=int, default=25, help="sample spacing (steps) of --causal-limit")
    ap.add_argument(
        "--causal-lags", default="", help="more lags (steps, comma-separated) for --causal-limit, e.g. 10,30"
    )
    ap.add_argument(
        "--all-runs",
        action="store_true",
        help="also time offline matching that always runs max_runs filters and keeps the best evidence "
        "(the rule the online session mirrors) and the online agreement with it",
    )
    a = ap.parse_args(argv)
    from bench._config import parse_config

    OVERRIDES.update(parse_config(a.config))
    if a.profile:
        print(profile_map(a.map or "kusatsu", a.walks, a.evalset))
        return 0
    if a.cold_start:
        r = measure_cold_start(a.map or "kusatsu", a.evalset)
    elif a.hour:
        r = measure_hour()
    elif a.map is None:
        ap.error("give --map NAME or --hour")
    else:
        if not (a.evalset / "manifest.json").exists():
            raise SystemExit(
                f"match_speed: {a.evalset}/manifest.json is missing; run `python -m bench.evalset --flat-only`"
            )
        session: dict[str, Any] = {}
        if a.online_runs is not None:
            session["runs"] = a.online_runs
        if a.online_choose is not None:
            session["choose"] = a.online_choose
        every = max(a.causal_every, 1) if a.causal_limit else 0
        more = tuple(int(x) for x in a.causal_lags.split(",") if x.strip())
        r = measure_map(a.map, a.walks, a.peer_walks, a.evalset, a.all_runs, a.particles, session, every, more)
    if a.json:
        emit(r)
    else:
        print(json.dumps({**r, "peak_rss_mib": round(peak_rss_mib(), 1)}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
