"""The causal stream PDR (navpdr.pdr.stream) against the batch fusion PDR: step counts and per-step heading.

``python -m bench.stream_pdr [--data ../shared/data] [--batch-s 1.0]``: on the six real outdoor walks (as
bench.pdr_real), the shipped route and the independent simulated walks, prints per walk the batch and stream
step counts (and the truth's when the walk has ``ref_step`` rows), and the heading difference stream − batch
over the steps of the two that pair up (nearest in time, within 0.25 s): median and p95 of |difference|, all
steps and after the stream's calibration froze.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bench.pdr_real import WALKS
from navpdr.errors import NavpdrError
from navpdr.matching.match import matching_pdr_config
from navpdr.pdr import run
from navpdr.pdr.stream import stream_walk
from navpdr.readers import read_any
from navpdr.walk import Walk, read_walk

ROOT = Path(__file__).resolve().parents[1]


def compare(walk: Walk, batch_s: float) -> str:
    """One report line for ``walk``."""
    track = run(walk, matching_pdr_config()).track
    steps = stream_walk(walk, batch_s)
    ts = np.array([s.t_s for s in steps])
    hs = np.array([s.heading_deg for s in steps])
    frozen = np.array([s.frozen for s in steps])
    truth = "-" if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else str(walk.ref_steps_t_s.size)
    # batch steps counted from the stream's first step on: the batch track starts at the start of walking
    if ts.size < 2 or len(track) < 2:
        return f"batch {len(track):5d}  stream {ts.size:5d}  truth {truth:>5}"
    k = np.searchsorted(ts, track.t_s).clip(1, ts.size - 1)
    k = np.where(np.abs(ts[k - 1] - track.t_s) < np.abs(ts[k] - track.t_s), k - 1, k)
    ok = np.abs(ts[k] - track.t_s) < 0.25
    d = np.abs((hs[k] - track.heading_deg + 180.0) % 360.0 - 180.0)
    in_span = (ts >= track.t_s[0] - 0.25) & (ts <= track.t_s[-1] + 0.25)
    after = ok & frozen[k]

    def stat(m: np.ndarray) -> str:  # type: ignore[type-arg]
        return f"{np.median(d[m]):5.1f} / {np.percentile(d[m], 95):5.1f}" if m.any() else "    - /     -"

    return (
        f"batch {len(track):5d}  stream {int(in_span.sum()):5d} ({ts.size:5d} all)  truth {truth:>5}  "
        f"paired {int(ok.sum()):5d}  |dheading| p50/p95 all {stat(ok)}°  frozen {stat(after)}°"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--batch-s", type=float, default=1.0)
    args = ap.parse_args()
    items: list[tuple[str, Walk]] = []
    for rel in WALKS:
        try:
            items.append((rel, read_any(args.data / "walks" / rel)[0]))
        except (NavpdrError, OSError) as exc:
            print(f"{rel:<44} error: {exc}")
    items.append(("routes/kusatsu-bkc-walk.csv", read_walk(ROOT / "routes" / "kusatsu-bkc-walk.csv")))
    for p in sorted((args.data / "sim-independent").glob("*.csv")):
        items.append((f"sim-independent/{p.name}", read_walk(p)))
    for name, walk in items:
        try:
            print(f"{name:<44} {compare(walk, args.batch_s)}")
        except NavpdrError as exc:
            print(f"{name:<44} error: {exc}")


if __name__ == "__main__":
    main()
