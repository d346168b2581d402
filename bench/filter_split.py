"""Where the time of offline matching goes: CPU time per phase of ``navpdr match`` on one walk.

    python -m bench.filter_split                                  # the demo walk, default config
    python -m bench.filter_split --walk W.csv --map M.graphml --config n_particles=500

Runs ``match_walk`` twice (the first compiles or loads the kernels, untimed) with every phase wrapped in a
``time.process_time`` timer: the PDR; the filter kernel's phases (resampling, move with node exits, re-lock,
likelihood) called one by one exactly as :func:`navpdr.matching._kernels.step` calls them (same draws, same
result); the history writes (:meth:`PrunedHistory.record`: the row copy, the lag support, the compactions);
the state checkpoints; the decode (:func:`navpdr.matching.match.extract`, with the alignment apart). The
node exits' share of the move is estimated by regressing each step's move time on the number of
particles that crossed a node in it (seconds = a·P + b·crossings; b·Σ crossings is their time). Prints
each phase's CPU seconds, share and µs per step, and the 1-min load average (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from bench._config import parse_config
from navpdr.matching import MatchConfig
from navpdr.matching import _kernels as _k
from navpdr.matching import history as _hist
from navpdr.matching import match as _match
from navpdr.matching.match import match_walk
from navpdr.network import WalkNetwork
from navpdr.walk import read_walk

TIMES: defaultdict[str, float] = defaultdict(float)
MOVES: list[tuple[float, int, int]] = []  # (move CPU s, particles, particles that crossed a node)
COUNTS: list[int] = []  # particles stepped per filter step


def _timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMES[name] += time.process_time() - t0

    return wrapper


def _split_step(fs: Any, st: Any, ctr: Any, gf: Any, gi: Any, dims: Any, par: Any, rs: Any, length_m: float,
                heading_deg: float, ahead_deg: float, fix_x: float, fix_y: float, fix_var_m2: float,
                fix_gain: float, fix_decay: float, fix_aniso: Any, cadence_dev_hz: float,
                pause: bool) -> float:  # fmt: skip
    """:func:`navpdr.matching._kernels.step`, phase by phase, each phase timed."""
    n_all = fs.shape[1]
    t0 = time.process_time()
    n_from = int(ctr[1]) if ctr.size > 1 else n_all
    n = int(_k.target_count(fs, st, gf[: dims[0]], par, n_from))
    if ctr.size > 1:
        ctr[1] = n
    _k._resample(fs, st, gf[: dims[0]], par, rs, n_from, n)
    t1 = time.process_time()
    trav = np.empty(n)
    vm = np.empty(n)
    fa, sa = (fs, st) if n == n_all else (fs[:, :n], st[:, :n])
    poor = _k._move(fa, sa, gf, gi, dims, par, rs, length_m, heading_deg, ahead_deg, cadence_dev_hz, trav, vm)
    t2 = time.process_time()
    ctr[0] = ctr[0] + 1 if poor < par.relock_lik else 0
    if ctr[0] >= par.relock_steps and par.relock_share > 0.0:
        _k._relock(fa, par, rs, heading_deg, trav, vm)
        ctr[0] = 0
    t3 = time.process_time()
    out = _k._weigh(fa, sa, gf, gi, dims, par, vm, fix_x, fix_y, fix_var_m2, fix_gain, fix_decay, fix_aniso, pause)
    t4 = time.process_time()
    TIMES["filter: resample (+ count)"] += t1 - t0
    TIMES["filter: move + node exits"] += t2 - t1
    TIMES["filter: re-lock"] += t3 - t2
    TIMES["filter: likelihood"] += t4 - t3
    MOVES.append((t2 - t1, n, int(np.count_nonzero(st[_k.VIA, :n] >= 0))))
    COUNTS.append(n)
    return float(out)


def instrument() -> None:
    """Wrap the phases (module attributes, looked up at call time) in timers."""
    import navpdr.pdr as _pdr
    from navpdr.matching.filter import ParticleFilter

    patch: Any = setattr
    patch(_k, "step", _split_step)
    patch(ParticleFilter, "record", _timed("history: row copy", ParticleFilter.record))
    patch(_hist, "_row_support", _timed("history: lag support", _hist._row_support))
    patch(_hist.PrunedHistory, "_compact", _timed("history: compaction", _hist.PrunedHistory._compact))
    snap_of: Any = _hist._Snapshot.of
    patch(_hist._Snapshot, "of", classmethod(_timed("checkpoints", snap_of.__func__)))
    patch(_match, "_aligned", _timed("decode: alignment", _match._aligned))
    patch(_match, "extract", _timed("decode (all)", _match.extract))
    patch(_hist.PrunedRun, "_rows", _timed("decode: rows recomputed", _hist.PrunedRun._rows))
    patch(_pdr, "run", _timed("PDR", _pdr.run))


def exits_share() -> float:
    """CPU seconds of the node exits, by least squares of move time on (particles, crossings)."""
    m = np.asarray(MOVES, dtype=np.float64)
    a = np.column_stack([m[:, 1], m[:, 2]])
    coef, *_ = np.linalg.lstsq(a, m[:, 0], rcond=None)
    return float(max(coef[1], 0.0) * m[:, 2].sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walk", default="routes/kusatsu-bkc-walk.csv")
    ap.add_argument("--map", default="maps/kusatsu.graphml")
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")
    a = ap.parse_args()
    cfg = MatchConfig(seed=0).updated(**parse_config(a.config))
    net, walk = WalkNetwork.load(a.map), read_walk(a.walk)
    match_walk(walk, net, cfg)  # compile / load the kernels
    instrument()
    print(f"1-min load average at start {os.getloadavg()[0]:.1f}")
    t0 = time.process_time()
    res, _track = match_walk(walk, net, cfg)
    total = time.process_time() - t0
    steps = len(res) * int(res.info["runs"])
    times = dict(TIMES)
    times["filter: node exits (in move, regression)"] = exits_share()
    decode = times.pop("decode (all)")
    times["decode: lineage, path, rest"] = (
        decode - times.get("decode: alignment", 0.0) - times.get("decode: rows recomputed", 0.0)
    )
    times["everything else"] = total - sum(v for k, v in times.items() if "(in move" not in k)
    print(f"{len(res)} steps x {res.info['runs']} runs = {steps} filter steps; {total:.2f} s CPU, "
          f"{len(res) / total:.0f} steps/s")  # fmt: skip
    print(f"{'phase':44s} {'CPU s':>7s} {'share':>6s} {'us/filter step':>15s}")
    for name, s in times.items():
        print(f"{name:44s} {s:7.3f} {100 * s / total:5.1f}% {1e6 * s / steps:15.1f}")
    m = np.asarray(MOVES)
    print(f"stepped particles that crossed a node in their step: {100 * m[:, 2].sum() / m[:, 1].sum():.2f} %")
    print(f"particles stepped per filter step: mean {np.mean(COUNTS):.0f}, at the full count on "
          f"{100 * np.mean(np.asarray(COUNTS) == max(COUNTS)):.1f} % of steps")  # fmt: skip
    print(f"1-min load average at end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
