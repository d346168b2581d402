"""The causal stream PDR (navpdr.pdr.stream) against the batch fusion PDR: step counts and per-step heading.

``python -m bench.stream_pdr [--data ../shared/data] [--batch-s 1.0]``: on the six real outdoor walks (as
bench.pdr_real), the shipped route and the independent simulated walks, prints per walk the batch and stream
step counts (and the truth's when the walk has ``ref_step`` rows), and the heading difference stream − batch
over the steps of the two that pair up (nearest in time, within 0.25 s): median and p95 of |difference|, all
steps and after the stream's calibration froze; for walks with a truth JSON (the simulated ones), each PDR's
heading error against the true bearing between consecutive true steps, after GNSS ends.
``--gyro-tau 0`` runs the stream PDR on the magnetometer alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bench.pdr_real import WALKS
from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame
from navpdr.matching.match import matching_pdr_config
from navpdr.pdr import run
from navpdr.pdr.stream import StreamPdrConfig, stream_walk
from navpdr.readers import read_any
from navpdr.walk import Walk, read_walk

ROOT = Path(__file__).resolve().parents[1]


def truth_heading(path: Path) -> tuple[np.ndarray, np.ndarray, float] | None:  # type: ignore[type-arg]
    """(step times, true walking bearing of each step in degrees, GNSS end s) from a truth JSON beside a walk."""
    tj = path.with_suffix("").with_suffix(".truth.json") if path.suffix == ".csv" else None
    if tj is None or not tj.is_file():
        return None
    truth = json.loads(tj.read_text())
    steps = truth.get("steps")
    if not isinstance(steps, list) or len(steps) < 3 or "lat" not in steps[0]:
        return None
    t = np.array([s["t"] for s in steps])
    lat, lon = np.array([s["lat"] for s in steps]), np.array([s["lon"] for s in steps])
    e, n = LocalFrame(float(lat[0]), float(lon[0])).to_enu(lat, lon)
    bearing = np.degrees(np.arctan2(np.diff(e), np.diff(n))) % 360.0
    return t[1:], bearing, float(truth.get("gnss_until_s") or 0.0)


def vs_truth(t_s: np.ndarray, heading: np.ndarray, truth: tuple[np.ndarray, np.ndarray, float]) -> str:  # type: ignore[type-arg]
    """p50 / p95 of |heading − true bearing| over the steps after GNSS ends (nearest true step within 0.3 s)."""
    tt, th, t_gnss = truth
    k = np.searchsorted(tt, t_s).clip(1, tt.size - 1)
    k = np.where(np.abs(tt[k - 1] - t_s) < np.abs(tt[k] - t_s), k - 1, k)
    ok = (np.abs(tt[k] - t_s) < 0.3) & (t_s > t_gnss)
    d = np.abs((heading - th[k] + 180.0) % 360.0 - 180.0)[ok]
    return f"{np.median(d):5.1f} / {np.percentile(d, 95):5.1f}" if d.size else "    - /     -"


def compare(walk: Walk, batch_s: float, truth: tuple[np.ndarray, np.ndarray, float] | None = None,
            gyro_tau_s: float | None = None) -> str:  # fmt: skip
    """One report line for ``walk``."""
    track = run(walk, matching_pdr_config()).track
    cfg = None if gyro_tau_s is None else StreamPdrConfig(gyro_time_constant_s=gyro_tau_s)
    steps = stream_walk(walk, batch_s, cfg)
    ts = np.array([s.t_s for s in steps])
    hs = np.array([s.heading_deg for s in steps])
    frozen = np.array([s.frozen for s in steps])
    n_truth = "-" if walk.ref_steps_t_s is None or walk.ref_steps_t_s.size == 0 else str(walk.ref_steps_t_s.size)
    # batch steps counted from the stream's first step on: the batch track starts at the start of walking
    if ts.size < 2 or len(track) < 2:
        return f"batch {len(track):5d}  stream {ts.size:5d}  truth {n_truth:>5}"
    k = np.searchsorted(ts, track.t_s).clip(1, ts.size - 1)
    k = np.where(np.abs(ts[k - 1] - track.t_s) < np.abs(ts[k] - track.t_s), k - 1, k)
    ok = np.abs(ts[k] - track.t_s) < 0.25
    d = np.abs((hs[k] - track.heading_deg + 180.0) % 360.0 - 180.0)
    in_span = (ts >= track.t_s[0] - 0.25) & (ts <= track.t_s[-1] + 0.25)
    after = ok & frozen[k]

    def stat(m: np.ndarray) -> str:  # type: ignore[type-arg]
        return f"{np.median(d[m]):5.1f} / {np.percentile(d[m], 95):5.1f}" if m.any() else "    - /     -"

    line = (
        f"batch {len(track):5d}  stream {int(in_span.sum()):5d} ({ts.size:5d} all)  truth {n_truth:>5}  "
        f"paired {int(ok.sum()):5d}  |dheading| p50/p95 all {stat(ok)}°  frozen {stat(after)}°"
    )
    if truth is not None:
        line += (
            f"  vs truth after GNSS: batch {vs_truth(track.t_s, track.heading_deg, truth)}°"
            f"  stream {vs_truth(ts, hs, truth)}°"
        )
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--gyro-tau", type=float, default=None, help="the stream PDR's gyro time constant (0: off)")
    ap.add_argument("--only", default="", help="walks whose name contains this")
    args = ap.parse_args()
    items: list[tuple[str, Walk, Path | None]] = []
    for rel in WALKS:
        if args.only not in rel:
            continue
        try:
            items.append((rel, read_any(args.data / "walks" / rel)[0], None))
        except (NavpdrError, OSError) as exc:
            print(f"{rel:<44} error: {exc}")
    route = ROOT / "routes" / "kusatsu-bkc-walk.csv"
    paths = [route, *sorted((args.data / "sim-independent").glob("*.csv"))]
    items += [(f"{p.parent.name}/{p.name}", read_walk(p), p) for p in paths if args.only in p.name]
    for name, walk, path in items:
        truth = None if path is None else truth_heading(path)
        try:
            print(f"{name:<44} {compare(walk, args.batch_s, truth, args.gyro_tau)}")
        except NavpdrError as exc:
            print(f"{name:<44} error: {exc}")


if __name__ == "__main__":
    main()
