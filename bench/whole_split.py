"""Where a whole ``navpdr match WALK --map MAP --json`` process spends its CPU time, phase by phase.

    python -m bench.whole_split [--walk bench/out/memory/kusatsu-60min.csv] [--map maps/kusatsu.graphml]
                                [--config KEY=VALUE,…] [--json]

A fresh child process on one core (single-threaded BLAS) does what the command does, with a CPU timer
(``time.process_time``, seconds) around each phase: the interpreter's start-up (before the first line runs,
from ``os.times``), the CLI's imports (``navpdr.cli`` with every command module), reading and validating
the walk, loading the map, the PDR, the filter runs and the decoding (``match_track``), the walk-level
confidence and error (``match_walk``'s rest), building the JSON object (``MatchResult.to_json``) and
encoding it (``json_text``). The child's JSON text is compared with a real ``navpdr match --json`` of the
same walk (run once, not timed) so the split measures the same work. Default walk: ``bench.match_memory``'s
60-minute walk (simulated on first use). ``navpdr warmup`` first: no phase includes numba compiling.
``--config`` sets matcher fields as ``navpdr match --config`` does (e.g. ``method=hmm``), in both processes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from bench._measure import ONE_CORE_ENV, OUT, ROOT, machine

CHILD = r"""
import json, os, sys, time
t = os.times(); c0 = t.user + t.system
out = {"startup": c0}
def lap(name):
    global c0
    c = time.process_time(); out[name] = c - c0; c0 = c
walk_path, map_path, text_path, overrides = sys.argv[1:5]
import importlib
importlib.import_module("navpdr.cli.app")._load_commands()
lap("imports (navpdr.cli, all commands)")
from navpdr.walk import read_walk
w = read_walk(walk_path); lap("read + validate walk")
from navpdr.network.walknetwork import WalkNetwork
net = WalkNetwork.load(map_path); lap("map load")
from navpdr.matching import MatchConfig, match_track
from navpdr.matching.match import match_walk_with, matching_pdr_config
from navpdr.pdr import run
pdr_cfg = matching_pdr_config()
pdr = run(w, pdr_cfg); lap("PDR")
def matcher(track, gnss, cfg):
    global c0
    lap("match_walk: confidence prep")
    r = match_track(track, net, gnss, cfg); lap("match_track (filter runs, decode, align)")
    return r
import navpdr.pdr as pdr_mod
orig = pdr_mod.run
pdr_mod.run = lambda walk, cfg: pdr  # the PDR above, not twice
cfg = MatchConfig().overridden(overrides)
res, _ = match_walk_with(w, cfg, pdr_cfg, matcher); lap("match_walk: confidence, error vs ref")
pdr_mod.run = orig
obj = res.to_json(); lap("MatchResult.to_json")
from navpdr.cli._common import json_text
text = json_text(obj); lap("json_text (encode)")
open(text_path, "w", encoding="utf-8").write(text); lap("write")
out["steps"] = len(res)
print(json.dumps(out))
"""


def measure(walk: Path, map_path: Path, overrides: str = "") -> dict[str, Any]:
    """The phases' CPU seconds of one fresh process matching ``walk`` on ``map_path`` with the matcher fields
    ``overrides`` (``navpdr match --config``'s text, "" for none); checked against the CLI."""
    env = {**os.environ, **ONE_CORE_ENV}
    cpu = sorted(os.sched_getaffinity(0))[0]
    navpdr = [sys.executable, "-c", "from navpdr.cli import main; main()"]
    subprocess.run([*navpdr, "warmup"], cwd=ROOT, env=env, check=False, capture_output=True)
    ref = OUT / "whole_split.cli.json"
    with ref.open("wb") as fh:
        cmd = [*navpdr, "match", str(walk), "--map", str(map_path), "--json", "--config", overrides]
        subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=fh, stderr=subprocess.DEVNULL)
    text = OUT / "whole_split.child.json"
    child = [sys.executable, "-c", CHILD, str(walk), str(map_path), str(text), overrides]
    p = subprocess.Popen(child, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    os.sched_setaffinity(p.pid, {cpu})
    _, status, ru = os.wait4(p.pid, 0)
    stdout = p.stdout.read().decode() if p.stdout else ""
    if status != 0:
        err = p.stderr.read().decode(errors="replace") if p.stderr else ""
        raise SystemExit(f"whole_split: the child failed: {err.strip()[-400:]}")
    phases = json.loads(stdout.strip().splitlines()[-1])
    steps = phases.pop("steps")
    # the CLI adds the input warnings to the JSON; the child's text has the result's own: compare the rest
    same = _without_warnings(ref.read_text(encoding="utf-8")) == _without_warnings(text.read_text(encoding="utf-8"))
    return {"measure": "whole_split", "walk": str(walk), "map": str(map_path), "config": overrides, "steps": steps,
            "phases_cpu_s": {k: round(v, 3) for k, v in phases.items()},
            "process_cpu_s": round(ru.ru_utime + ru.ru_stime, 3), "peak_rss_mib": round(ru.ru_maxrss / 1024, 1),
            "same_json_as_cli": same, "machine": machine()}  # fmt: skip


def _without_warnings(text: str) -> Any:
    obj = json.loads(text)
    obj.pop("warnings", None)
    return obj


def report(r: dict[str, Any]) -> str:
    """The split as a table, the steps per CPU second of the whole process beside it."""
    total = r["process_cpu_s"]
    config = f" with --config {r['config']}" if r.get("config") else ""
    lines = [f"{r['walk']} on {r['map']}{config}: {r['steps']:,} steps; whole process {total:.2f} s CPU "
             f"({r['steps'] / total:,.0f} steps/s CPU), peak RSS {r['peak_rss_mib']:.0f} MiB; "
             f"JSON as the CLI's: {r['same_json_as_cli']}", "", "| phase | CPU s | share |",
             "|---|---|---|"]  # fmt: skip
    for k, v in r["phases_cpu_s"].items():
        lines.append(f"| {k} | {v:.2f} | {100 * v / total:.0f} % |")
    lines.append(f"\n1-min load average at start {r['machine']['load_avg_1min']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from bench import match_memory

    ap = argparse.ArgumentParser(prog="python -m bench.whole_split", description=__doc__.splitlines()[0])
    ap.add_argument("--walk", type=Path, default=None, help="walk CSV (default: bench.match_memory's 60-min walk)")
    ap.add_argument("--map", type=Path, default=ROOT / "maps" / "kusatsu.graphml")
    ap.add_argument("--config", default="", help="matcher fields KEY=VALUE,… as navpdr match --config")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON line")
    a = ap.parse_args(argv)
    walk = a.walk or match_memory.walk_file("kusatsu", 60)
    r = measure(walk.resolve(), a.map.resolve(), a.config)
    print(json.dumps(r) if a.json else report(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
