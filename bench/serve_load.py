"""Load on `navpdr serve`: concurrent sessions replaying simulated walks in real time against 127.0.0.1.

``python -m bench.serve_load [--sessions 50] [--duration 120] [--batch-s 1.0] [--data ../shared/data]``

Starts ``navpdr serve --map maps/kusatsu.graphml --map maps/kyoto-station.graphml --map maps/hieizan.graphml``
on a free port of 127.0.0.1 with a temporary data folder, warms it up with one short session (numba kernels,
map caches), then opens ``--sessions`` sessions at once, each replaying a simulated walk (the independent
simulated walks of ``../shared/data/sim-independent`` and the shipped ``routes/`` walk, in turn) from its
start, one ``--batch-s`` batch per ``--batch-s`` seconds of wall time, for ``--duration`` seconds (bounded:
at most duration / batch_s batches per session, and a 60 s timeout per request).

Reports the latency per batch (client wall time of the POST, p50/p99/max), the server's own work per batch
(its ``Server-Timing`` header: wall and thread CPU, and each stage: waiting, queueing for a worker, parsing,
PDR, matching, storing), errors (anything but 200; a batch is resent once after a
dropped connection, which its seq makes safe, and counted), batches that could not be sent on time, the
server's CPU (user + system seconds over the run of its process and its worker processes, as a share of one
core and per session), its memory (resident set of them all before the sessions and at the end, the
difference per session) and the machine's load
average, since the load generator shares the machine. Linux only (reads /proc).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from navpdr.server.replay import split_batches

ROOT = Path(__file__).resolve().parents[1]
MAPS = ("kusatsu", "kyoto-station", "hieizan")


@dataclass
class Tally:
    """What the clients saw."""

    latency_s: list[float] = field(default_factory=list)
    seq: list[int] = field(default_factory=list)
    work_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    stages_ms: dict[str, list[float]] = field(default_factory=dict)  # every Server-Timing entry, per batch
    errors: list[str] = field(default_factory=list)
    late: int = 0
    retries: int = 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _tree(pid: int) -> list[int]:
    """``pid`` and its descendants (the server's worker processes)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*/children"):
            todo += [int(c) for c in task.read_text().split()]
    return out


def _cpu_s(pid: int, tree: bool = True) -> float:
    """User + system CPU seconds of ``pid`` and (``tree``) its descendants."""
    total = 0.0
    for p in _tree(pid) if tree else [pid]:
        parts = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        total += (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _rss_mb(pid: int) -> float:
    """Resident set (MB) of ``pid`` and its descendants."""
    total = 0.0
    for p in _tree(pid):
        for line in Path(f"/proc/{p}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1]) / 1024
    return total


def walks(data: Path) -> list[tuple[str, list[bytes]]]:
    """(map name, batches) of every simulated walk available."""
    out = []
    for p in sorted((data / "sim-independent").glob("*.csv")):
        name = next((m for m in MAPS if p.name.startswith(m)), None)
        if name is not None:
            out.append((name, split_batches(p.read_text())))
    out.append(("kusatsu", split_batches((ROOT / "routes" / "kusatsu-bkc-walk.csv").read_text())))
    return out


async def replay(
    c: httpx.AsyncClient, map_name: str, batches: list[bytes], n: int, batch_s: float, t0: float, tally: Tally
) -> None:
    """One session: create it, then batch k at t0 + k·batch_s (wall), at most n batches."""
    try:
        r = await c.post("/v1/sessions", json={"map": map_name})
        if r.status_code != 201:
            tally.errors.append(f"create: {r.status_code} {r.text[:100]}")
            return
        j = r.json()
        sid, headers = j["session_id"], {"Authorization": f"Bearer {j['token']}", "Content-Type": "text/csv"}
        for seq, body in enumerate(batches[:n]):
            delay = t0 + seq * batch_s - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            elif delay < -batch_s:
                tally.late += 1
            start = time.perf_counter()
            for attempt in range(2):  # batches are idempotent by seq: a client may resend after a dropped connection
                try:
                    r = await c.post(f"/v1/sessions/{sid}/samples", params={"seq": seq}, content=body, headers=headers)
                    break
                except httpx.TransportError:
                    if attempt:
                        raise
                    tally.retries += 1
            tally.latency_s.append(time.perf_counter() - start)
            tally.seq.append(seq)
            if r.status_code != 200:
                tally.errors.append(f"batch {seq}: {r.status_code} {r.text[:100]}")
                continue
            timing = dict(p.strip().split(";dur=") for p in r.headers.get("server-timing", "").split(",") if p)
            if "work" in timing:
                tally.work_ms.append(float(timing["work"]))
                tally.cpu_ms.append(float(timing["cpu"]))
                for k, v in timing.items():
                    tally.stages_ms.setdefault(k, []).append(float(v))
    except httpx.HTTPError as exc:
        tally.errors.append(f"{type(exc).__name__}: {exc}")


async def run_load(url: str, items: list[tuple[str, list[bytes]]], sessions: int, n: int, batch_s: float) -> Tally:
    """All sessions at once; their tally."""
    tally = Tally()
    limits = httpx.Limits(max_connections=sessions + 4, max_keepalive_connections=sessions + 4)
    async with httpx.AsyncClient(base_url=url, timeout=60.0, limits=limits) as c:
        t0 = time.perf_counter() + 1.0
        # staggered over the first batch interval, as phones would be
        jobs = [
            replay(c, *items[k % len(items)], n, batch_s, t0 + batch_s * k / sessions, tally) for k in range(sessions)
        ]
        await asyncio.gather(*jobs)
    return tally


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=50)
    ap.add_argument("--duration", type=float, default=120.0, help="seconds of walk replayed per session")
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)), help="the server's --workers")
    args = ap.parse_args()
    if not (1 <= args.sessions <= 200 and 0 < args.duration <= 900 and args.batch_s > 0):
        raise SystemExit("bench.serve_load: keep it bounded: 1..200 sessions, duration up to 900 s")
    items = walks(args.data)
    n = int(args.duration / args.batch_s)
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as tmp:
        maps = [a for m in MAPS for a in ("--map", str(ROOT / "maps" / f"{m}.graphml"))]
        cmd = [str(Path(sys.executable).parent / "navpdr"), "serve", *maps, "--port", str(port), "--data-dir",
               str(Path(tmp) / "data"), "--workers", str(args.workers)]  # fmt: skip
        log = Path(tmp) / "serve.log"
        with log.open("wb") as f:
            proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT)
        try:
            for _ in range(600):
                try:
                    if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.2)
            warm = asyncio.run(run_load(url, items[-1:], 1, 20, 0.0))  # compile and cache, not measured
            if warm.errors:
                raise SystemExit(f"bench.serve_load: warm-up failed: {warm.errors[:3]}")
            load0 = os.getloadavg()[0]
            rss0, cpu0, wall0 = _rss_mb(proc.pid), _cpu_s(proc.pid), time.perf_counter()
            http0 = _cpu_s(proc.pid, tree=False)
            client0 = time.process_time()
            tally = asyncio.run(run_load(url, items, args.sessions, n, args.batch_s))
            wall, cpu = time.perf_counter() - wall0, _cpu_s(proc.pid) - cpu0
            http = _cpu_s(proc.pid, tree=False) - http0
            client = time.process_time() - client0
            rss1, load1 = _rss_mb(proc.pid), os.getloadavg()[0]
        finally:
            proc.terminate()
            proc.wait(timeout=30)
        tb = log.read_text().count("Traceback")
    ms = 1e3 * np.array(tally.latency_s) if tally.latency_s else np.zeros(1)
    print(f"navpdr serve under load: {args.sessions} sessions × {n} batches of {args.batch_s:g} s, real time, "
          f"{len(items)} simulated walks, server --workers {args.workers}, {os.cpu_count()} cores")  # fmt: skip
    print(f"machine load average (1 min) {load0:.1f} at the start, {load1:.1f} at the end")
    print(f"batches sent {len(tally.latency_s)}, errors {len(tally.errors)}, resent after a dropped connection "
          f"{tally.retries}, sent over a batch late {tally.late}, server tracebacks {tb}")  # fmt: skip
    if tally.work_ms:
        w, c = np.array(tally.work_ms), np.array(tally.cpu_ms)
        print(f"server work per batch (parse, PDR, match, store): wall p50 {np.percentile(w, 50):.1f} ms, "
              f"p99 {np.percentile(w, 99):.1f} ms; thread CPU p50 {np.percentile(c, 50):.1f} ms, "
              f"p99 {np.percentile(c, 99):.1f} ms")  # fmt: skip
    if tally.stages_ms:
        print(
            "server-side stages per batch, wall ms p50 / p99 / max (wait: behind the session's previous batch; "
            "queue: to the worker and back on the event loop; rebuild, parse, pdr, match, store: the work):"
        )
        for k, v in tally.stages_ms.items():
            a = np.array(v)
            print(f"  {k:<8} {np.percentile(a, 50):7.2f} / {np.percentile(a, 99):7.2f} / {a.max():7.1f}")
    print(f"latency per batch: p50 {np.percentile(ms, 50):.1f} ms, p99 {np.percentile(ms, 99):.1f} ms, "
          f"max {ms.max():.1f} ms")  # fmt: skip
    print(f"server CPU {cpu:.1f} s over {wall:.1f} s = {100 * cpu / wall:.0f} % of one core, "
          f"{100 * cpu / wall / args.sessions:.2f} % per session; of it the HTTP process {http:.1f} s "
          f"({1e3 * http / max(len(tally.latency_s), 1):.2f} ms per batch)")  # fmt: skip
    print(f"load generator (this process) CPU {client:.1f} s = {100 * client / wall:.0f} % of one core")
    if "queue" in tally.stages_ms:
        inside = np.array(tally.stages_ms["wait"]) + np.array(tally.stages_ms["queue"]) + np.array(tally.work_ms)
        print(
            f"inside the handler (wait + queue + work): p50 {np.percentile(inside, 50):.1f} ms, p99 "
            f"{np.percentile(inside, 99):.1f} ms; the rest of the latency is HTTP on the server's event loop and "
            "the load generator's own loop"
        )
    print(f"server memory: {rss0:.0f} MB before the sessions, {rss1:.0f} MB with them, "
          f"{(rss1 - rss0) / args.sessions:.2f} MB per session")  # fmt: skip
    steady = ms[np.array(tally.seq) >= 10] if len(tally.seq) == ms.size else np.zeros(0)
    if steady.size:
        print(f"latency per batch from each session's 10th batch on (the start — first fix, matcher set-up — "
              f"left out): p50 {np.percentile(steady, 50):.1f} ms, p99 {np.percentile(steady, 99):.1f} ms, "
              f"max {steady.max():.1f} ms")  # fmt: skip
    for e in tally.errors[:10]:
        print("error:", e)


if __name__ == "__main__":
    main()
