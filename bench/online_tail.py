"""Where the online matcher's slow pushes go (issue 22, i22o): each push's thread-CPU time split by phase and
tagged by what happened in it, for the pushes around the 99th percentile against the median ones.

    python -m bench.online_tail [--map kusatsu] [--walks 4] [--evalset DIR] [--kernel-split] [--json]
    python -m bench.online_tail --crossing-cost       # the move of 2000 particles all past a node vs none

Data and session as ``bench.match_speed``'s online measure (the first ``--walks`` walks of the map in the flat
evaluation set, the PDR ``navpdr match`` runs, the fixes offline uses, lag 3, the default runs). First the
plain replay (each push's thread-CPU time, as ``match_track_online`` times it), then the same replay with
every phase wrapped in a ``time.perf_counter`` timer (wall time of a push pinned to one core, each push's
phases then scaled by its CPU / wall time, so a preemption is spread over its phases; the classes of pushes are
by thread-CPU time; the wrappers add ~1 µs each; the phases are module
or class attributes looked up at call time, so the package is unchanged):

* ``filter kernel`` (``ParticleFilter.step``, all runs; with ``--kernel-split`` its phases too: resampling,
  move, re-lock, likelihood, called one by one as ``_kernels.step`` calls them, the same draws and result),
  ``row copy`` (``ParticleFilter.record``);
* ``step feed`` (``StepFeed.next_input``), ``run start`` (the first push that starts the runs);
* in the answer (``MatchSession._emit``): ``ancestors`` (since i22o ``_kernels.answer_row``: the ancestors,
  the branch reported and the gathers of its particles in one compiled pass), ``branch`` (``_choose``:
  ``reported_branch``, before i22o),
  ``crossings builder`` (``CrossingBuilder.feed``, without the spur judge), ``spur judge``
  (``_spur_walked``), ``decision`` (``turn_decision``), ``confidence`` (``_confidence``), ``answer: rest``;
* ``garbage collector``: Python's cyclic collector running within the push (``gc.callbacks``; also counted
  in the phase it ran in);
* ``push: rest``: the push minus all of those (input checks, GNSS fix conversion, the loop).

Tags per push: filter steps made, runs that resampled, particles (all runs) that crossed a node, a GNSS
fix, decisions judged (``_decision`` calls), a spur judged, the run answered from changed. Prints the
percentiles and per class of push the mean ms per phase and the share of pushes with each tag; ``--json``
one JSON object. The 1-min load average is printed (the machine is shared; the figures are CPU time).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench._measure import OUT, ROOT, pin_one_core
from bench.match_speed import EVALSET, MAPS, warm_kernels

PHASES = (
    "filter kernel", "  kernel: resample", "  kernel: move", "  kernel: re-lock", "  kernel: likelihood",
    "row copy", "step feed", "run start", "ancestors", "branch", "crossings builder", "spur judge", "decision",
    "confidence", "answer: rest", "garbage collector", "push: rest",
)  # fmt: skip
#: the phases' clock: wall time (``time.perf_counter``, ~0.1 µs a call; ``thread_time`` costs ~4 µs a call here,
#: which inflated the phases it wrapped); the push totals are thread-CPU time as ``match_speed``'s
_clock = time.perf_counter
#: phases also counted in another one
_OVERLAP = ("push: rest", "garbage collector")
#: per-push accumulators, reset before each push
CUR: defaultdict[str, float] = defaultdict(float)
TAGS: defaultdict[str, int] = defaultdict(int)


def _wrap(name: str, fn: Callable[..., Any], child_of: str | None = None) -> Callable[..., Any]:
    """``fn`` with its thread-CPU time added to ``CUR[name]`` (and taken off ``CUR[child_of]``'s own share)."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = _clock()
        try:
            return fn(*args, **kwargs)
        finally:
            dt = _clock() - t0
            CUR[name] += dt
            if child_of is not None:
                CUR["_child:" + child_of] += dt

    return wrapper


def _split_step(fs: Any, st: Any, ctr: Any, gf: Any, gi: Any, dims: Any, par: Any, rs: Any, length_m: float,
                heading_deg: float, ahead_deg: float, fix_x: float, fix_y: float, fix_var_m2: float,
                fix_gain: float, fix_decay: float, fix_aniso: Any, cadence_dev_hz: float,
                pause: bool) -> float:  # fmt: skip
    """``_kernels.step`` (default, non-adaptive path) phase by phase, each phase timed into ``CUR``."""
    from navpdr.matching import _kernels as _k

    n = fs.shape[1]
    t0 = _clock()
    _k._resample(fs, st, gf[: dims[0]], par, rs, n, n)
    t1 = _clock()
    trav, vm = np.empty(n), np.empty(n)
    poor = _k._move(fs, st, gf, gi, dims, par, rs, length_m, heading_deg, ahead_deg, cadence_dev_hz, trav, vm)
    t2 = _clock()
    ctr[0] = ctr[0] + 1 if poor < par.relock_lik else 0
    if ctr[0] >= par.relock_steps and par.relock_share > 0.0:
        _k._relock(fs, par, rs, heading_deg, trav, vm)
        ctr[0] = 0
        TAGS["re-locks"] += 1
    t3 = _clock()
    out = _k._weigh(fs, st, gf, gi, dims, par, vm, fix_x, fix_y, fix_var_m2, fix_gain, fix_decay, fix_aniso, pause)
    t4 = _clock()
    CUR["  kernel: resample"] += t1 - t0
    CUR["  kernel: move"] += t2 - t1
    CUR["  kernel: re-lock"] += t3 - t2
    CUR["  kernel: likelihood"] += t4 - t3
    return float(out)


def instrument(kernel_split: bool) -> None:
    """Wrap the session's phases in timers and taggers (class and module attributes); ``kernel_split``: the
    filter kernel's phases too (called one by one, :func:`_split_step`)."""
    from navpdr.matching import _kernels as _k
    from navpdr.matching import core as _core
    from navpdr.matching import crossings as _cr
    from navpdr.matching import online as _on
    from navpdr.matching.filter import ParticleFilter

    patch: Any = setattr
    pf_step = ParticleFilter.step

    def step(self: ParticleFilter, *args: Any, **kwargs: Any) -> Any:
        t0 = _clock()
        out = pf_step(self, *args, **kwargs)
        CUR["filter kernel"] += _clock() - t0
        parent = self._st[_k.PARENT]
        n = parent.size
        TAGS["filter steps"] += 1
        TAGS["runs resampled"] += int(parent[1] != 1 or parent[n // 2] != n // 2 or parent[n - 2] != n - 2)
        TAGS["particles crossing a node"] += int(np.count_nonzero(self._st[_k.VIA] >= 0))
        TAGS["GNSS fix"] = max(TAGS["GNSS fix"], int(len(args) > 3 and args[3] is not None))
        return out

    patch(ParticleFilter, "step", step)
    if kernel_split:
        patch(_k, "step", _split_step)
    patch(ParticleFilter, "record", _wrap("row copy", ParticleFilter.record))
    patch(_core.StepFeed, "next_input", _wrap("step feed", _core.StepFeed.next_input))
    patch(_on.MatchSession, "_start_runs", _wrap("run start", _on.MatchSession._start_runs))
    emit = _on.MatchSession._emit

    def emit_(self: Any, j: int, top: int) -> Any:
        run0 = self._run
        t0 = _clock()
        out = emit(self, j, top)
        CUR["_answer"] += _clock() - t0
        TAGS["run changed"] = max(TAGS["run changed"], int(self._run != run0))
        TAGS["rows answered"] += 1
        return out

    patch(_on.MatchSession, "_emit", emit_)
    if hasattr(_on.MatchSession, "_ancestors"):  # before i22o: numpy
        patch(_on.MatchSession, "_ancestors", _wrap("ancestors", _on.MatchSession._ancestors, "answer"))
    if hasattr(_k, "answer_row"):  # i22o: compiled (ancestors, branch and the particles' sums together)
        patch(_k, "answer_row", _wrap("ancestors", _k.answer_row, "answer"))
    if hasattr(_on.MatchSession, "_choose"):
        patch(_on.MatchSession, "_choose", _wrap("branch", _on.MatchSession._choose, "answer"))
    patch(_cr.CrossingBuilder, "feed", _wrap("crossings builder", _cr.CrossingBuilder.feed, "answer"))
    spur = _on.MatchSession._spur_walked

    def spur_(self: Any, *args: Any) -> Any:
        TAGS["spur judged"] = 1
        t0 = _clock()
        out = spur(self, *args)
        dt = _clock() - t0
        CUR["spur judge"] += dt
        CUR["crossings builder"] -= dt  # called from within the builder's feed
        return out

    patch(_on.MatchSession, "_spur_walked", spur_)
    dec = _on.MatchSession._decision

    def dec_(self: Any, *args: Any) -> Any:
        TAGS["decisions judged"] += 1
        return dec(self, *args)

    patch(_on.MatchSession, "_decision", dec_)
    patch(_on, "turn_decision", _wrap("decision", _on.turn_decision, "answer"))  # type: ignore[attr-defined]
    patch(_on.MatchSession, "_confidence", _wrap("confidence", _on.MatchSession._confidence, "answer"))
    gc.callbacks.append(_gc_timer)


_GC_T0 = [0.0]


def _gc_timer(phase: str, info: dict[str, Any]) -> None:
    """A ``gc.callbacks`` hook: the cyclic garbage collector's time within the push (a phase of its own)."""
    if phase == "start":
        _GC_T0[0] = _clock()
        TAGS["garbage collections"] += 1
        TAGS["  of which full (gen 2)"] += int(info.get("generation") == 2)
    else:
        CUR["garbage collector"] += _clock() - _GC_T0[0]


def replay(track: Any, net: Any, gnss: Any, cfg: Any, timed_phases: bool) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Push ``track`` through a session as ``match_track_online`` does; per push its thread-CPU seconds and,
    with ``timed_phases``, its phases (seconds) and tags."""
    from navpdr.matching._path import fixes_per_step
    from navpdr.matching.online import MatchSession

    fixes = fixes_per_step(track, gnss, net, cfg)
    s = MatchSession(net, track.frame.lat0_deg, track.frame.lon0_deg, t0_s=track.t0_s,
                     start_acc_m=track.start_acc_m, config=cfg)  # fmt: skip
    t_s, length, head = track.t_s.tolist(), track.step_length_m.tolist(), track.heading_deg.tolist()
    cpu = np.zeros(len(track))
    rows: list[dict[str, Any]] = []
    for k in range(len(track)):
        f = int(fixes.step[k])
        CUR.clear()
        TAGS.clear()
        w0, c0 = _clock(), time.thread_time()
        if f >= 0:
            s.push(t_s[k], length[k], head[k], float(fixes.lat_deg[f]), float(fixes.lon_deg[f]), float(fixes.acc_m[f]))
        else:
            s.push(t_s[k], length[k], head[k])
        cpu[k], wall = time.thread_time() - c0, _clock() - w0
        if timed_phases:
            ph = {p: CUR.get(p, 0.0) for p in PHASES}
            ph["answer: rest"] = CUR.get("_answer", 0.0) - CUR.get("_child:answer", 0.0) - ph["spur judge"]
            ph["push: rest"] = wall - sum(v for p, v in ph.items() if p not in _OVERLAP and not p.startswith(" "))
            rows.append({"phases": ph, "tags": dict(TAGS), "fix": f >= 0, "wall": wall})
    s.finish()
    return cpu, rows


def _summary(cpu: np.ndarray, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per class of push (all, the median band 45–55 %, the band 98–99.5 % that sets the p99, the slowest 1 %,
    whose mean the rare very slow pushes dominate): mean ms per phase, tag shares and means."""
    order = np.argsort(cpu)
    n = cpu.size
    classes = {
        "all": np.arange(n),
        "p45-p55": order[int(0.45 * n) : int(0.55 * n)],
        "p98-p99.5": order[int(0.98 * n) : int(0.995 * n)],
        "slowest 1%": order[int(0.99 * n) :],
    }
    out: dict[str, Any] = {}
    tag_names = sorted({t for r in rows for t in r["tags"]} | {"fix"})
    for name, idx in classes.items():
        sel = [rows[i] for i in idx.tolist()]
        scale = [float(cpu[i]) / rows[i]["wall"] for i in idx.tolist()]
        out[name] = {
            "pushes": int(idx.size),
            "cpu_ms_mean": round(1e3 * float(cpu[idx].mean()), 3),
            "wall_ms_mean": round(1e3 * float(np.mean([r["wall"] for r in sel])), 3),
            # each push's wall-time phases scaled to its CPU time (preemption spread over the phases)
            "phase_ms": {
                p: round(1e3 * float(np.dot([r["phases"][p] for r in sel], scale)) / len(sel), 3) for p in PHASES
            },
            "tag_mean": {
                t: round(float(np.mean([r["fix"] if t == "fix" else r["tags"].get(t, 0) for r in sel])), 3)
                for t in tag_names
            },
        }
    return out


def crossing_cost(map_name: str, repeats: int = 7, calls: int = 30) -> dict[str, float]:
    """CPU µs of the filter's move (``_kernels._move``) of 2000 particles on random edges of the map, all of
    them 0.2 m before their edge's end (each crosses a node) and all at mid-edge (none does): best of
    ``repeats`` means over ``calls`` moves from the same state; the difference per particle is a crossing's
    cost."""
    from navpdr.matching import MatchConfig
    from navpdr.matching import _kernels as _k
    from navpdr.matching.filter import ParticleFilter
    from navpdr.matching.network import graph_of
    from navpdr.network.walknetwork import WalkNetwork

    g = graph_of(WalkNetwork.load(ROOT / MAPS[map_name]))
    pf = ParticleFilter(g, MatchConfig(), np.asarray(g.node_xy[100], dtype=np.float64), 5.0)
    n = pf._fs.shape[1]
    edge = np.random.default_rng(0).integers(0, g.edge_u.size, n)
    length = g.edge_length_m[edge]
    out: dict[str, float] = {}
    for label, off in (("all_cross_us", np.maximum(length - 0.2, 0.0)), ("none_cross_us", 0.5 * length)):
        fs0, st0 = pf._fs.copy(), pf._st.copy()
        st0[_k.EDGE], st0[_k.DIR], fs0[_k.OFF] = edge, 1, off
        trav, vm = np.empty(n), np.empty(n)
        best = math.inf
        for _ in range(repeats):
            spent = 0.0
            for _ in range(calls):
                fs, st, rs = fs0.copy(), st0.copy(), pf._rs.copy()
                t0 = time.thread_time()
                _k._move(fs, st, pf._gf, pf._gi, pf._dims, pf._par, rs, 0.7, 45.0, 45.0, 0.0, trav, vm)
                spent += time.thread_time() - t0
            best = min(best, spent / calls)
        out[label] = round(1e6 * best, 1)
    out["per_crossing_ns"] = round(1e3 * (out["all_cross_us"] - out["none_cross_us"]) / n, 1)
    return out


def main(argv: list[str] | None = None) -> int:
    from navpdr.matching import MatchConfig
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.network import graph_of
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", choices=sorted(MAPS), default="kusatsu")
    ap.add_argument("--walks", type=int, default=4)
    ap.add_argument("--evalset", type=Path, default=EVALSET)
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--kernel-split",
        action="store_true",
        help="also split the filter kernel into its phases (four compiled calls instead of one: each adds its "
        "dispatch, ~15-25 us a run-step, to the instrumented pushes)",
    )
    ap.add_argument(
        "--crossing-cost", action="store_true", help="only time the move of 2000 particles all past a node vs none"
    )
    a = ap.parse_args(argv)
    pin_one_core()
    if a.crossing_cost:
        print(json.dumps({"measure": "crossing_cost", "map": MAPS[a.map], **crossing_cost(a.map),
                          "load_avg_1min": round(os.getloadavg()[0], 2)}))  # fmt: skip
        return 0
    load0 = os.getloadavg()[0]
    manifest = json.loads((a.evalset / "manifest.json").read_text())
    walks = [r for r in manifest["walks"] if r["map"] == MAPS[a.map]][: a.walks]
    net = WalkNetwork.load(ROOT / MAPS[a.map])
    graph_of(net)
    warm_kernels(net)
    cfg = MatchConfig()
    work = []
    for r in walks:
        walk = read_walk(a.evalset / r["walk"])
        work.append((run(walk, matching_pdr_config()).track, walk.gnss))
    plain = np.concatenate([replay(t, net, g, cfg, False)[0] for t, g in work])
    instrument(a.kernel_split)
    cpus, rows = [], []
    for t, g in work:
        c, rr = replay(t, net, g, cfg, True)
        cpus.append(c)
        rows += rr
    cpu = np.concatenate(cpus)
    pct = {q: round(1e3 * float(np.percentile(plain, q)), 3) for q in (50, 90, 98, 99)}
    rep: dict[str, Any] = {
        "measure": "online_tail",
        "map": MAPS[a.map],
        "walks": len(walks),
        "pushes": int(cpu.size),
        "plain_cpu_ms": {**{f"p{q}": v for q, v in pct.items()}, "max": round(1e3 * float(plain.max()), 3)},
        "instrumented_cpu_ms": {q: round(1e3 * float(np.percentile(cpu, int(q[1:]))), 3) for q in ("p50", "p99")},
        "classes": _summary(cpu, rows),
        "load_avg_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
    }
    (OUT).mkdir(parents=True, exist_ok=True)
    if a.json:
        print(json.dumps(rep))
        return 0
    print(f"{rep['pushes']} pushes of {len(walks)} walks ({MAPS[a.map]}); 1-min load {rep['load_avg_1min']}")
    print("plain replay, CPU ms per push:", rep["plain_cpu_ms"], " instrumented:", rep["instrumented_cpu_ms"])
    cl = rep["classes"]
    names = list(cl)
    print(f"{'mean ms per push':28s}" + "".join(f"{n:>12s}" for n in names))
    print(f"{'push CPU (instrumented)':28s}" + "".join(f"{cl[n]['cpu_ms_mean']:12.3f}" for n in names))
    print(f"{'push wall (instrumented)':28s}" + "".join(f"{cl[n]['wall_ms_mean']:12.3f}" for n in names))
    print("phases: each push's wall-time split scaled to its CPU time")
    for p in PHASES:
        print(f"{'  ' + p:28s}" + "".join(f"{cl[n]['phase_ms'][p]:12.3f}" for n in names))
    print("tags (mean per push)")
    for t in cl["all"]["tag_mean"]:
        print(f"{'  ' + t:28s}" + "".join(f"{cl[n]['tag_mean'][t]:12.3f}" for n in names))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
