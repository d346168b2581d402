"""A live session's own work per batch, in thread-CPU time (little affected by other load on the machine).

``python -m bench.serve_cpu [--batches 300] [--repeat 2]``: the shipped walk (``routes/kusatsu-bkc-walk.csv``)
cut into 1 s batches and fed, in one thread, to a :class:`navpdr.server.live.LiveSession` with a destination
(stream PDR, online matcher, guide): parsing (``parse_batch``) plus feeding, per batch. A first session of
30 batches warms the process up (kernels, PROJ); each measured session is a new one, so its start (first
fix, matcher set-up) is in the figures. Prints p50 / p99 / max of the CPU per batch, of the parsing alone,
and the largest of the session's first 10 batches. No HTTP, SQLite or event loop: that is bench.serve_load.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from navpdr.network.walknetwork import WalkNetwork
from navpdr.server.live import LiveSession, parse_batch
from navpdr.server.replay import split_batches

ROOT = Path(__file__).resolve().parents[1]
DEST = (34.98857, 135.96610)  # near the shipped walk's end


def session_cpu_ms(net: WalkNetwork, batches: list[bytes]) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    """(CPU per batch of parse + feed, CPU of the parse alone), milliseconds, for one new session."""
    live = LiveSession("bench", net, DEST)
    total, parse = [], []
    for seq, body in enumerate(batches):
        c0 = time.thread_time()
        walk = parse_batch(body)
        c1 = time.thread_time()
        live.feed(seq, walk)
        total.append(time.thread_time() - c0)
        parse.append(c1 - c0)
    return 1e3 * np.array(total), 1e3 * np.array(parse)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    batches = split_batches((ROOT / "routes" / "kusatsu-bkc-walk.csv").read_text())[: max(args.batches, 10)]
    session_cpu_ms(net, batches[:30])
    print(f"load average {os.getloadavg()[0]:.1f}; {len(batches)} batches of 1 s of the shipped walk per session")
    for _ in range(max(args.repeat, 1)):
        tot, par = session_cpu_ms(net, batches)
        print(f"CPU per batch p50 {np.percentile(tot, 50):.2f} ms, p99 {np.percentile(tot, 99):.2f} ms, max "
              f"{tot.max():.1f} ms; parsing p50 {np.percentile(par, 50):.2f} ms, p99 {np.percentile(par, 99):.2f} ms; "
              f"largest of the first 10 batches {tot[:10].max():.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
