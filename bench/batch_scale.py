"""Batch matching throughput on dask.distributed: walks per second at 1 and 2 workers, parallel efficiency,
the cluster's per-walk overhead against serial in-process matching, and the workers 100 k walks a day need.

    python -m bench.batch_scale [--walks 8] [--length 600] [--map kyoto-station] [--workers 1,2] [--json]

Walks: ``--walks`` simulated walks of ``--length`` metres on the map (phone flat, GNSS lost after 60 s,
seeds 0, 1, …), written once to ``bench/out/batch-scale/`` and reused. Three measurements, one after the
other, all with the matcher's defaults (what ``navpdr match --json`` does, :func:`navpdr.batch.match_json`):

* ``serial``: this process, map loaded and kernels warmed by one untimed walk, then every walk matched in
  turn — the floor a cluster is compared with (no files written);
* ``batch`` at each ``--workers`` count: a ``LocalCluster`` of that many single-threaded worker processes
  (its start timed apart), every worker warmed the same way (``client.run``: map loaded, one walk matched,
  untimed), then :func:`navpdr.batch.run_batch` over all walks into a temporary folder — wall from the first
  task submitted to the last file written.

Walks per second = walks / wall. Parallel efficiency at N workers = rate(N) / (N × rate(1)) by wall clock,
and by CPU: CPU seconds per walk at 1 worker / at N workers (CPU = the workers' process CPU, read with
``client.run(time.process_time)`` before and after, plus this process's, which runs the scheduler and
writes the files). Per-walk overhead = (batch at 1 worker − serial) / walks, in wall and in CPU seconds:
what the scheduler, the worker's own threads, the transfer of each JSON and its atomic write add per walk.
On a shared machine the wall figures measure the other tenants as much as the code; the CPU figures do not.
The estimate for 100 k walks a day (100 000 / 86 400 walks/s) is given twice: CPU seconds per walk of the
largest batch × walks/s (workers on dedicated cores), and walks/s / (one worker's measured walks/s × the
wall efficiency at 2 workers); both for the bench's walk and scaled by steps to walks of 10 and 60 minutes
(matching time is linear in steps).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench._measure import OUT, ROOT, machine

MAPS = {
    "kusatsu": "maps/kusatsu.graphml",
    "kyoto-station": "maps/kyoto-station.graphml",
    "hieizan": "maps/hieizan.graphml",
}
CACHE = OUT / "batch-scale"
WALKS_PER_DAY = 100_000
#: steps per minute of walking, for scaling the estimate to 10- and 60-minute walks (the simulator's
#: walkers take about 1.8 steps/s; bench.match_memory prints the steps of each walk it makes)
STEPS_PER_MIN = 110.0


def make_walks(map_name: str, n: int, length_m: float) -> list[Path]:
    """``n`` cached simulated walks of ``length_m`` metres on ``map_name`` (simulated when absent)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    out = []
    for seed in range(n):
        walk = CACHE / f"{map_name}-{length_m:.0f}m-{seed:03d}.csv"
        if not walk.exists():
            cmd = [sys.executable, "-c", "from navpdr.cli import main; main()", "simulate"]
            cmd += [
                "--map",
                str(ROOT / MAPS[map_name]),
                "-o",
                str(walk),
                "--truth",
                str(walk.with_suffix(".truth.json")),
            ]
            cmd += ["--seed", str(seed), "--length", str(length_m), "--gnss-until", "60"]
            subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        out.append(walk)
    return out


def _warm(map_path: str, walk: str) -> int:
    """On a worker (or here): load the map into the worker's cache and match one walk (kernels loaded)."""
    from navpdr.batch import match_json, worker_network

    return len(match_json(walk, worker_network(map_path)))


def measure_serial(map_path: str, walks: list[Path]) -> dict[str, Any]:
    from navpdr.batch import match_json, worker_network

    t0 = time.perf_counter()
    net = worker_network(map_path)
    load_s = time.perf_counter() - t0
    _warm(map_path, str(walks[0]))
    steps = 0
    w0, c0 = time.perf_counter(), time.process_time()
    for w in walks:
        steps += len(json.loads(match_json(w, net))["positions"])
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"walks": len(walks), "steps": steps, "map_load_s": round(load_s, 2), "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2), "walks_per_s": round(len(walks) / wall, 3)}  # fmt: skip


def measure_batch(map_path: str, walks: list[Path], workers: int) -> dict[str, Any]:
    import csv

    from navpdr.batch import open_client, run_batch

    t0 = time.perf_counter()
    with open_client(workers=workers) as client:
        start_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        client.run(_warm, map_path, str(walks[0]))
        warm_s = time.perf_counter() - t1
        with tempfile.TemporaryDirectory(prefix="batch-scale-") as tmp:
            cpu0 = client.run(time.process_time)
            w0, c0 = time.perf_counter(), time.process_time()
            rep = run_batch(walks, map_path, Path(tmp), client)
            wall, client_cpu = time.perf_counter() - w0, time.process_time() - c0
            cpu1 = client.run(time.process_time)
            with (Path(tmp) / "summary.csv").open(encoding="utf-8") as fh:
                task_s = sum(float(r["seconds"]) for r in csv.DictReader(fh))
    if rep.failed:
        raise SystemExit(f"batch_scale: {rep.failed} walks failed: {rep.failures}")
    return {"workers": workers, "cluster_start_s": round(start_s, 2), "warm_s": round(warm_s, 2),
            "wall_s": round(wall, 2), "task_s_sum": round(task_s, 2),
            "workers_cpu_s": round(sum(cpu1[k] - cpu0[k] for k in cpu1), 2),
            "client_scheduler_cpu_s": round(client_cpu, 2),
            "walks_per_s": round(len(walks) / wall, 3)}  # fmt: skip


def _cpu_per_walk(b: dict[str, Any], walks: int) -> float:
    return float(b["workers_cpu_s"] + b["client_scheduler_cpu_s"]) / walks


def estimate(serial: dict[str, Any], batches: list[dict[str, Any]], efficiency: float | None) -> dict[str, Any]:
    """Workers for 100 k walks a day, for the bench walk and walks of 10 and 60 minutes (scaled by steps).

    ``cpu``: from the CPU seconds per walk of the largest batch measured (workers, client and scheduler
    together): the workers a cluster of dedicated cores needs. ``wall``: from one worker's walks per second
    as measured here, divided by the parallel efficiency at 2 workers: what this shared machine's wall clock
    says (an upper bound)."""
    n = serial["walks"]
    need = WALKS_PER_DAY / 86_400.0
    steps_per_walk = serial["steps"] / n
    big = max(batches, key=lambda b: int(b["workers"]))
    cpu_walk = _cpu_per_walk(big, n)
    one = next((b for b in batches if b["workers"] == 1), None)
    rate1 = one["walks_per_s"] if one else serial["walks_per_s"]
    eff = efficiency if efficiency else 1.0
    out: dict[str, Any] = {"walks_per_s_needed": round(need, 3), "cpu_s_per_walk": round(cpu_walk, 3),
                           "efficiency_wall": round(eff, 3)}  # fmt: skip
    for label, steps in (
        ("bench_walk", steps_per_walk),
        ("10_min", 10 * STEPS_PER_MIN),
        ("60_min", 60 * STEPS_PER_MIN),
    ):
        k = steps / steps_per_walk
        out[label] = {"steps": round(steps), "workers_cpu": math.ceil(need * cpu_walk * k),
                      "workers_wall": math.ceil(need * k / (rate1 * eff))}  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.batch_scale", description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, default=8)
    ap.add_argument("--length", type=float, default=600.0, help="metres per walk")
    ap.add_argument("--map", default="kyoto-station", choices=sorted(MAPS))
    ap.add_argument("--workers", default="1,2", help="worker counts, comma-separated (1 among them)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    walks = make_walks(a.map, a.walks, a.length)
    map_path = str(ROOT / MAPS[a.map])
    load_before = os.getloadavg()[0]
    serial = measure_serial(map_path, walks)
    batches = [measure_batch(map_path, walks, int(n)) for n in a.workers.split(",")]
    by_n = {b["workers"]: b for b in batches}
    eff = {n: round(b["walks_per_s"] / (n * by_n[1]["walks_per_s"]), 3) for n, b in by_n.items() if 1 in by_n and n > 1}
    eff_cpu = {n: round(_cpu_per_walk(by_n[1], a.walks) / _cpu_per_walk(b, a.walks), 3)
               for n, b in by_n.items() if 1 in by_n and n > 1}  # fmt: skip
    overhead = overhead_cpu = None
    if 1 in by_n:
        overhead = round((by_n[1]["wall_s"] - serial["wall_s"]) / a.walks, 3)
        overhead_cpu = round(_cpu_per_walk(by_n[1], a.walks) - serial["cpu_s"] / a.walks, 3)
    r = {"measure": "batch_scale", "map": MAPS[a.map], "walk_length_m": a.length, "machine": machine(),
         "load_avg_before": round(load_before, 2), "serial": serial, "batch": batches, "efficiency_wall": eff,
         "efficiency_cpu": eff_cpu, "overhead_s_per_walk_wall": overhead, "overhead_s_per_walk_cpu": overhead_cpu,
         "estimate": estimate(serial, batches, eff.get(2))}  # fmt: skip
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    print(report(r, a.walks))
    return 0


def report(r: dict[str, Any], n: int) -> str:
    s = r["serial"]
    lines = [f"batch matching, {n} walks of {r['walk_length_m']:.0f} m on {r['map']} ({s['steps']} steps in all)"]
    lines.append(
        f"  serial in-process: {s['wall_s']:.1f} s wall, {s['cpu_s']:.1f} s CPU, {s['walks_per_s']:.3f} walks/s"
    )
    for b in r["batch"]:
        lines.append(
            f"  batch, {b['workers']} worker(s): {b['wall_s']:.1f} s wall, {b['walks_per_s']:.3f} walks/s; CPU "
            f"{b['workers_cpu_s']:.1f} s workers + {b['client_scheduler_cpu_s']:.1f} s client and scheduler "
            f"(cluster start {b['cluster_start_s']:.1f} s, warm-up {b['warm_s']:.1f} s)"
        )
    for k, e in r["efficiency_wall"].items():
        lines.append(f"  parallel efficiency at {k} workers: {100 * e:.0f} % by wall clock, "
                     f"{100 * r['efficiency_cpu'][k]:.0f} % by CPU per walk")  # fmt: skip
    if r["overhead_s_per_walk_wall"] is not None:
        lines.append(f"  cluster overhead per walk (1 worker vs serial): {r['overhead_s_per_walk_wall']:+.3f} s wall, "
                     f"{r['overhead_s_per_walk_cpu']:+.3f} s CPU")  # fmt: skip
    est = r["estimate"]
    lines.append(f"  100 k walks/day = {est['walks_per_s_needed']} walks/s; workers (one core each) needed, from "
                 f"{est['cpu_s_per_walk']} CPU s per walk / from this machine's wall clock:")  # fmt: skip
    for label in ("bench_walk", "10_min", "60_min"):
        e = est[label]
        lines.append(f"    {label:>10} ({e['steps']} steps): {e['workers_cpu']} / {e['workers_wall']}")
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']}, {m['cores']} cores, load {r['load_avg_before']:.1f} before, "
                 f"{m['load_avg_1min']} after (shared with other work: wall figures are pessimistic)")  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
