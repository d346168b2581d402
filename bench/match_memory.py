"""Peak memory of a whole ``navpdr match --json`` process against walk length: the curve and its slope.

    python -m bench.match_memory [--minutes 10,30,60,120] [--map kusatsu] [--json]

Walks: ``navpdr simulate`` on a shipped map (phone flat, GNSS lost after 60 s, seed = the minutes), a
random route of ``minutes × WALK_M_PER_MIN`` metres, written once to ``bench/out/memory/`` and reused. Each
walk is matched by ``navpdr match WALK --map MAP --json`` as a fresh process on one core (stdout to a file
beside the walk); the process's peak resident memory is its ``ru_maxrss`` from ``os.wait4``, so it counts
everything: the interpreter, the imports, the map, the PDR, every filter run and the JSON. Beside it: a
fresh process that only imports the matcher and loads the map (the floor every walk pays), the least-squares
line through the points (MiB per minute walked, and what it gives for 60 min), and what two full filter
histories of the walk would take: steps × particles × bytes per particle-step, twice (what ``match_track``
kept alive before it pruned its histories, :mod:`navpdr.matching.history`). ``navpdr warmup`` runs first
(not measured), so no walk's figure includes numba compiling.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench._measure import ONE_CORE_ENV, OUT, ROOT, machine

MAPS = {
    "kusatsu": "maps/kusatsu.graphml",
    "kyoto-station": "maps/kyoto-station.graphml",
    "hieizan": "maps/hieizan.graphml",
}
#: Route metres per minute of walking asked of the simulator (its walkers average about this with pauses).
WALK_M_PER_MIN = 80.0
CACHE = OUT / "memory"
NAVPDR = [sys.executable, "-c", "from navpdr.cli import main; main()"]


def _child(cmd: list[str], stdout: Path | None = None) -> dict[str, float]:
    """Run ``cmd`` on one core; its wall and CPU seconds and peak RSS (MiB), from ``os.wait4``."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    env = {**os.environ, **ONE_CORE_ENV}
    out = stdout.open("wb") if stdout is not None else subprocess.DEVNULL
    try:
        w0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.PIPE)
        os.sched_setaffinity(p.pid, {cpu})
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - w0
    finally:
        if stdout is not None:
            out.close()  # type: ignore[union-attr]
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if status != 0:
        raise SystemExit(f"match_memory: {' '.join(cmd[3:])} failed: {err.strip()[-300:]}")
    return {"wall_s": round(wall, 2), "cpu_s": round(ru.ru_utime + ru.ru_stime, 2), "peak_rss_mib": ru.ru_maxrss / 1024}


def walk_file(map_name: str, minutes: int) -> Path:
    """The cached simulated walk of about ``minutes`` minutes on ``map_name`` (simulated when absent)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    walk = CACHE / f"{map_name}-{minutes}min.csv"
    if not walk.exists():
        cmd = [*NAVPDR, "simulate", "--map", str(ROOT / MAPS[map_name]), "-o", str(walk)]
        cmd += ["--truth", str(walk.with_suffix(".truth.json")), "--seed", str(minutes)]
        cmd += ["--length", str(minutes * WALK_M_PER_MIN), "--gnss-until", "60"]
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return walk


def _walk_minutes(walk: Path) -> float:
    """Minutes of walking in a simulated walk file: its last sample time less its ``walk_start_s``."""
    start = 0.0
    with walk.open(encoding="utf-8") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            if line.startswith("# walk_start_s:"):
                start = float(line.split(":", 1)[1])
    with walk.open("rb") as fh:
        fh.seek(max(0, walk.stat().st_size - 4096))
        last = fh.read().decode().strip().splitlines()[-1]
    return (float(last.split(",")[0]) - start) / 60.0


def history_bytes_per_particle_step() -> int | None:
    """Bytes one particle adds to the filter's history per step (None when the history cannot be sized)."""
    try:
        from navpdr.matching.filter import History

        h = History.empty(1, 1)
        return int(sum(v.nbytes for k, v in vars(h).items() if isinstance(v, np.ndarray) and k != "loglik"))
    except Exception:  # the matcher's internals move (refactor): the figure is optional
        return None


def measure(map_name: str, minutes_list: list[int]) -> dict[str, Any]:
    from navpdr.matching import MatchConfig

    map_path = str(ROOT / MAPS[map_name])
    floor_code = (
        "import sys, navpdr.matching, navpdr.pdr, navpdr.cli.match; "
        "from navpdr.network.walknetwork import WalkNetwork; WalkNetwork.load(sys.argv[1])"
    )
    floor_cmd = [sys.executable, "-c", floor_code, map_path]
    _child([*NAVPDR, "warmup"])  # numba's cache filled: no walk below pays the compiling
    floor = _child(floor_cmd)
    per_ps = history_bytes_per_particle_step()
    particles = MatchConfig().particles.n_particles
    rows = []
    for m in minutes_list:
        walk = walk_file(map_name, m)
        out = walk.with_suffix(".match.json")
        r = _child([*NAVPDR, "match", str(walk), "--map", map_path, "--json"], stdout=out)
        res = json.loads(out.read_text(encoding="utf-8"))
        steps = len(res["positions"])
        row = {"minutes_asked": m, "minutes": round(_walk_minutes(walk), 1), "steps": steps,
               "runs": res["info"].get("runs"), **r}  # fmt: skip
        if per_ps is not None:
            row["history_two_mib"] = round(2 * steps * particles * per_ps / 2**20, 1)
        rows.append(row)
    x = np.array([r["minutes"] for r in rows])
    y = np.array([r["peak_rss_mib"] for r in rows])
    fit: dict[str, Any] = {}
    if len(rows) >= 2:
        slope, intercept = np.polyfit(x, y, 1)
        fit = {"mib_per_min": round(float(slope), 2), "intercept_mib": round(float(intercept), 1),
               "at_60_min_mib": round(float(intercept + 60 * slope), 1)}  # fmt: skip
    return {
        "measure": "match_memory",
        "map": MAPS[map_name],
        "machine": machine(),
        "floor_imports_and_map": floor,
        "particles": particles,
        "history_bytes_per_particle_step": per_ps,
        "walks": rows,
        "fit": fit,
        "target_60_min_mib": 500,
    }


def report(r: dict[str, Any]) -> str:
    lines = [f"peak RSS of `navpdr match --json` (whole process, one core), {r['map']}, {r['particles']} particles"]
    f = r["floor_imports_and_map"]
    lines.append(f"  floor (python, imports, map loaded): {f['peak_rss_mib']:.0f} MiB")
    lines.append("  minutes  steps  runs   wall s   cpu s   peak RSS MiB   MiB/min   2 full histories MiB")
    for w in r["walks"]:
        hist = f"{w['history_two_mib']:>10.0f}" if "history_two_mib" in w else "         -"
        lines.append(
            f"  {w['minutes']:>7.1f} {w['steps']:>6} {w['runs']!s:>5} {w['wall_s']:>8.1f} {w['cpu_s']:>7.1f} "
            f"{w['peak_rss_mib']:>14.0f} {w['peak_rss_mib'] / w['minutes']:>9.1f}            {hist}"
        )
    if r["fit"]:
        fit = r["fit"]
        lines.append(
            f"  fit: {fit['intercept_mib']:.0f} MiB + {fit['mib_per_min']:.2f} MiB per minute walked; "
            f"60 min -> {fit['at_60_min_mib']:.0f} MiB (target {r['target_60_min_mib']} MB)"
        )
    if r["history_bytes_per_particle_step"]:
        lines.append(
            f"  a full filter history: {r['history_bytes_per_particle_step']} B per particle-step x {r['particles']} "
            "particles (the matcher keeps pruned ones: navpdr.matching.history)"
        )
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1min']} (shared with other work)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.match_memory", description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", default="10,30,60,120", help="walk lengths in minutes, comma-separated")
    ap.add_argument("--map", default="kusatsu", choices=sorted(MAPS))
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    r = measure(a.map, [int(v) for v in a.minutes.split(",")])
    print(json.dumps(r, indent=2) if a.json else report(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
