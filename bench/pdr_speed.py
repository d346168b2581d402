"""PDR throughput: sensor samples per second of the paper PDR on a simulated 1-hour 100 Hz walk, one core.

    python -m bench.pdr_speed            # human-readable report
    python -m bench.pdr_speed --json     # one JSON object (what bench.run_all reads)

The walk: ``navpdr.sim.simulate`` on maps/kusatsu.graphml, seed 1, phone flat, 100 Hz accelerometer,
gyroscope and magnetometer, GNSS all along (the paper PDR calibrates on the first half of the walking
time), a random route long enough for at least one hour of recording (the route length is grown by 10 %
until it is). ``navpdr.pdr.run(walk, PdrConfig(method="paper"))`` is timed ``--repeat`` times (best run reported, wall
and CPU); sensor samples = accelerometer + gyroscope + magnetometer samples of the walk (3 per 10 ms);
the 100 Hz timestamps per second are reported beside. Peak memory: ``ru_maxrss`` of this process and the
``tracemalloc`` peak of one extra, traced run (Python + numpy allocations of the PDR itself).
"""

from __future__ import annotations

import argparse
import json
import tracemalloc
from pathlib import Path
from typing import Any

from bench._measure import ROOT, emit, pin_one_core, timed

MAP = ROOT / "maps" / "kusatsu.graphml"
HOUR_S = 3600.0
RATE_HZ = 100.0


def hour_walk(min_duration_s: float = HOUR_S, rate_hz: float = RATE_HZ, seed: int = 1) -> Any:
    """A simulated walk of at least ``min_duration_s`` seconds at ``rate_hz`` on maps/kusatsu (SimResult)."""
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import SimConfig, simulate

    net = WalkNetwork.load(MAP)
    length_m = 5500.0 * min_duration_s / HOUR_S
    while True:
        res = simulate(net, SimConfig(seed=seed, length_m=length_m, rate_hz=rate_hz), map_name="maps/kusatsu.graphml")
        if res.walk.duration_s >= min_duration_s:
            return res
        length_m *= 1.1


def measure(repeat: int = 3, min_duration_s: float = HOUR_S) -> dict[str, Any]:
    """Simulate the walk, then time the paper PDR on it; a JSON-ready dict."""
    from navpdr.pdr import PdrConfig, run

    cpu = pin_one_core()
    with timed() as t_sim:
        sim = hour_walk(min_duration_s)
    walk = sim.walk
    n_ts = len(walk.acc)
    n_samples = n_ts + (len(walk.gyro) if walk.gyro is not None else 0) + (len(walk.mag) if walk.mag is not None else 0)
    runs = []
    steps = 0
    for _ in range(repeat):
        with timed() as t:
            res = run(walk, PdrConfig(method="paper"))
        runs.append(t)
        steps = len(res.track)
    tracemalloc.start()
    run(walk, PdrConfig(method="paper"))
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    best_wall = min(r["wall_s"] for r in runs)
    best_cpu = min(r["cpu_s"] for r in runs)
    return {
        "measure": "pdr",
        "cpu_pinned": cpu,
        "walk": {
            "map": "maps/kusatsu.graphml",
            "seed": 1,
            "duration_s": round(walk.duration_s, 2),
            "rate_hz": RATE_HZ,
            "route_m": round(sim.truth.length_m, 1),
            "true_steps": len(sim.truth.steps),
            "timestamps": n_ts,
            "sensor_samples": n_samples,
            "simulate_s": round(t_sim["wall_s"], 2),
        },
        "pdr_steps": steps,
        "runs": [{k: round(v, 4) for k, v in r.items()} for r in runs],
        "best_wall_s": round(best_wall, 4),
        "best_cpu_s": round(best_cpu, 4),
        "samples_per_s_wall": round(n_samples / best_wall),
        "samples_per_s_cpu": round(n_samples / best_cpu),
        "timestamps_per_s_wall": round(n_ts / best_wall),
        "tracemalloc_peak_mib": round(traced_peak / 2**20, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed runs (best reported)")
    ap.add_argument("--minutes", type=float, default=60.0, help="walk duration, minutes (default 60)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--write-walk", type=Path, default=None, help="only write the walk (walk format) to this file")
    a = ap.parse_args(argv)
    if a.write_walk is not None:
        from navpdr.walk import write_walk

        write_walk(hour_walk(a.minutes * 60.0).walk, a.write_walk)
        return 0
    r = measure(a.repeat, a.minutes * 60.0)
    if a.json:
        emit(r)
        return 0
    w = r["walk"]
    print(
        f"walk      {w['duration_s'] / 60:.1f} min at {w['rate_hz']:g} Hz on {w['map']} (seed {w['seed']}), "
        f"{w['timestamps']} timestamps, {w['sensor_samples']} sensor samples (acc+gyro+mag)"
    )
    print(f"PDR       {r['pdr_steps']} steps (truth {w['true_steps']}); runs " + json.dumps(r["runs"]))
    print(
        f"speed     {r['samples_per_s_wall'] / 1e6:.2f} M samples/s wall, {r['samples_per_s_cpu'] / 1e6:.2f} M/s CPU "
        f"({r['timestamps_per_s_wall'] / 1e6:.2f} M timestamps/s wall), one core"
    )
    from bench._measure import peak_rss_mib

    print(f"memory    tracemalloc peak {r['tracemalloc_peak_mib']} MiB, process peak RSS {peak_rss_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
