"""The HMM matcher's numba Viterbi alone, CPU per walk step, on the simulator's flat evaluation set.

    python -m bench.hmm_kernel --walks 4 [--maps kusatsu,hieizan] [--config key=value,...] [--json]

Per walk: the PDR ``navpdr match`` runs (``matching_pdr_config()``), the filter's per-step inputs
(``offline_inputs``, GNSS while good) and start, then :func:`navpdr.matching.hmm.decode` once to compile
(or load) the kernels, then timed (process CPU, ``time.process_time``): the kernel
(:func:`navpdr.matching._hmm_kernel.viterbi` + ``backtrack``) alone and the whole ``match_track`` with
``method=hmm`` (kernel + inputs + crossings + alignment + result). Also the mean number of states kept per
step. ``--config`` overrides the HMM's settings (``method=hmm`` is always set). Data: ``bench/out/evalset-flat``
(``python -m bench.evalset --flat-only``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench._measure import OUT, ROOT

EVALSET = OUT / "evalset-flat"


def one_walk(net: Any, walk_path: Path, cfg: Any) -> dict[str, Any]:
    """Kernel and whole-match CPU seconds of one walk, its steps and mean states kept per step."""
    from navpdr.matching import _hmm_kernel, hmm, match_track
    from navpdr.matching.match import filter_start, matching_pdr_config, offline_inputs
    from navpdr.matching.network import graph_of
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    walk = read_walk(walk_path)
    track = run(walk, matching_pdr_config()).track
    g = graph_of(net)
    start = filter_start(track, net, cfg)
    steps = hmm.StepArrays.of(offline_inputs(track, net, walk.gnss, cfg))
    args = hmm.viterbi_args(g, start, steps, cfg, start.scale_centre).args
    hmm.decode(g, start, steps, cfg, start.scale_centre)  # compile or load
    c0 = time.process_time()
    out = _hmm_kernel.viterbi(*args)
    _hmm_kernel.backtrack(out[0], out[1], out[5], out[7], out[8], out[10])
    kernel_s = time.process_time() - c0
    c0 = time.process_time()
    match_track(track, net, walk.gnss, cfg)
    whole_s = time.process_time() - c0
    return {"walk": walk_path.name, "steps": len(track), "kernel_cpu_s": kernel_s, "match_cpu_s": whole_s,
            "states_mean": float(np.mean(out[8][1:]))}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--walks", type=int, default=4, help="first N walks per map")
    ap.add_argument("--maps", default="kusatsu,kyoto-station,hieizan")
    ap.add_argument("--config", default="", help="HMM overrides: key=value,key=value (method=hmm always)")
    ap.add_argument("--set", type=Path, default=EVALSET)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from bench._config import parse_config
    from navpdr.matching import MatchConfig
    from navpdr.network.walknetwork import WalkNetwork

    cfg = MatchConfig().updated(**{**parse_config(a.config), "method": "hmm"})
    rows = []
    for m in a.maps.split(","):
        net = WalkNetwork.load(ROOT / "maps" / f"{m}.graphml")
        walks = sorted((a.set / m).glob(f"{m}-*.csv"))[: a.walks]
        rows += [{"map": m, **one_walk(net, w, cfg)} for w in walks]
    steps = sum(r["steps"] for r in rows)
    kernel = sum(r["kernel_cpu_s"] for r in rows)
    whole = sum(r["match_cpu_s"] for r in rows)
    summary = {
        "walks": len(rows), "steps": steps, "kernel_us_per_step": round(1e6 * kernel / steps, 1),
        "kernel_steps_per_s": round(steps / kernel), "match_steps_per_s": round(steps / whole),
        "states_mean": round(float(np.mean([r["states_mean"] for r in rows])), 1),
        "load_avg_1m": round(os.getloadavg()[0], 2), "config": str(cfg.hmm),
    }  # fmt: skip
    if a.json:
        print(json.dumps({"summary": summary, "walks": rows}))
    else:
        for r in rows:
            print(f"{r['walk']:24s} {r['steps']:6d} steps  kernel {1e6 * r['kernel_cpu_s'] / r['steps']:7.1f} µs/step"
                  f"  match {r['steps'] / r['match_cpu_s']:7.0f} steps/s  states {r['states_mean']:6.1f}")  # fmt: skip
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
