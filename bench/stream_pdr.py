"""The causal stream PDR (navpdr.pdr.stream) against the batch fusion PDR: step counts and per-step heading.

``python -m bench.stream_pdr [--data ../shared/data] [--batch-s 1.0]``: on the six real outdoor walks (as
bench.pdr_real), the shipped route and the independent simulated walks, prints per walk the batch and stream
step counts (and the truth's when the walk has ``ref_step`` rows), and the heading difference stream − batch
over the steps of the two that pair up (nearest in time, within 0.25 s): median and p95 of |difference|, all
steps and after the stream's calibration froze; for walks with a truth JSON (the simulated ones), each PDR's
heading error against the true bearing between consecutive true steps, after GNSS ends.
``--gyro-tau 0`` runs the stream PDR on the magnetometer alone.

``--sim N``: also N walks per shipped map simulated by ``navpdr.sim`` as ``bench.guidance_eval`` makes them
(the shortest route between two random nodes, 300-500 m, GNSS lost after 60 s, the phone flat / tilted /
pocket in turn) from the set ``--sim-seed`` (default 2: a set neither the guide nor the stream PDR was
looked at on), each PDR's heading against the true walking direction after GNSS ends. ``--oxford``: step
counts of both PDRs against the Oxford benchmark's foot-contact truth (accelerometer only). The summary
gives both per posture: hand (flat, tilted, Oxford InHand), pocket, swing (SwingingArm), bag (Purse) and
other (Armband, NeckPouch).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.pdr_real import WALKS
from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame
from navpdr.matching.match import matching_pdr_config
from navpdr.pdr import run
from navpdr.pdr.fusion import count_steps_fusion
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


#: Oxford placement (folder name) → posture of the summary.
OXFORD_POSTURE = {"InHand": "hand", "BackPocket": "pocket", "FrontPocket": "pocket", "SwingingArm": "swing",
                  "Purse": "bag", "Armband": "other", "NeckPouch": "other"}  # fmt: skip
SIM_POSTURE = {"flat": "hand", "tilted": "hand", "pocket": "pocket"}


def _truth_errors(t_s: np.ndarray, heading: np.ndarray, truth: tuple[np.ndarray, np.ndarray, float]) -> np.ndarray:  # type: ignore[type-arg]
    """|heading − true bearing| (degrees) of the steps after GNSS ends (nearest true step within 0.3 s)."""
    tt, th, t_gnss = truth
    k = np.searchsorted(tt, t_s).clip(1, tt.size - 1)
    k = np.where(np.abs(tt[k - 1] - t_s) < np.abs(tt[k] - t_s), k - 1, k)
    ok = (np.abs(tt[k] - t_s) < 0.3) & (t_s > t_gnss)
    return np.asarray(np.abs((heading - th[k] + 180.0) % 360.0 - 180.0)[ok])


def sim_walk(job: tuple[str, int, float]) -> dict[str, Any]:
    """Simulate one guidance-style walk and compare the two PDRs on it (a row of the summary)."""
    from bench.guidance_eval import ATTITUDES, GNSS_UNTIL_S, _net, _shortest
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    name, seed, batch_s = job
    net = _net(name)
    planned = _shortest(net, np.random.default_rng([seed, 0x6775_6964]), 300.0, 500.0)
    cfg = SimConfig(seed=seed, attitude=ATTITUDES[seed % 3], gnss_until_s=GNSS_UNTIL_S)  # type: ignore[arg-type]
    sim = simulate(net, cfg, route=route_from_nodes(net, planned), map_name=name)
    st = sim.truth.steps
    truth = (np.array([s.t for s in st]), np.array([s.heading_deg for s in st]), GNSS_UNTIL_S)
    track = run(sim.walk, matching_pdr_config()).track
    steps = stream_walk(sim.walk, batch_s)
    ts, hs = np.array([s.t_s for s in steps]), np.array([s.heading_deg for s in steps])
    return {"name": f"{name}:{seed}", "attitude": cfg.attitude, "posture": SIM_POSTURE[cfg.attitude],
            "truth": len(st), "batch": len(track), "stream": len(steps),
            "batch_err": _truth_errors(track.t_s, track.heading_deg, truth).tolist(),
            "stream_err": _truth_errors(ts, hs, truth).tolist()}  # fmt: skip


def oxford_walk(job: tuple[Path, float]) -> dict[str, Any]:
    """Step counts of both PDRs on one Oxford optimisation recording."""
    path, batch_s = job
    walk, _ = read_any(path, "oxford")
    place = next((v for k, v in OXFORD_POSTURE.items() if f"_{k}_" in path.name + "_"), "other")
    truth = 0 if walk.ref_steps_t_s is None else int(walk.ref_steps_t_s.size)
    return {"name": path.name, "posture": place, "truth": truth, "batch": count_steps_fusion(walk).steps,
            "stream": len(stream_walk(walk, batch_s))}  # fmt: skip


def summary(rows: list[dict[str, Any]]) -> None:
    """Per posture: median |step count error| of each PDR, and for the simulated walks the median over walks
    of the p50 and p95 heading error against the truth after GNSS."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["posture"]].append(r)
    print(f"{'posture':<8} {'walks':>5}  step count |error| % median (max): batch / stream   "
          "heading vs truth after GNSS, median walk p50 / p95: batch / stream")
    for posture in ("hand", "pocket", "swing", "bag", "other"):
        rs = [r for r in by.get(posture, []) if r["truth"] > 0]
        if not rs:
            continue
        eb = [100 * abs(r["batch"] - r["truth"]) / r["truth"] for r in rs]
        es = [100 * abs(r["stream"] - r["truth"]) / r["truth"] for r in rs]
        line = (f"{posture:<8} {len(rs):>5}  {np.median(eb):5.2f} ({max(eb):5.2f}) / {np.median(es):5.2f} "
                f"({max(es):5.2f})")  # fmt: skip
        hs = [r for r in rs if r.get("batch_err") and r.get("stream_err")]
        if hs:
            def q(key: str, p: float, hs: list[dict[str, Any]] = hs) -> float:
                return float(np.median([np.percentile(r[key], p) for r in hs]))

            line += (f"   {len(hs)} walks: {q('batch_err', 50):5.1f} / {q('batch_err', 95):5.1f}° and "
                     f"{q('stream_err', 50):5.1f} / {q('stream_err', 95):5.1f}°")  # fmt: skip
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--gyro-tau", type=float, default=None, help="the stream PDR's gyro time constant (0: off)")
    ap.add_argument("--only", default="", help="walks whose name contains this")
    ap.add_argument("--sim", type=int, default=0, help="simulated guidance-style walks per map (0: none)")
    ap.add_argument("--sim-seed", type=int, default=2, help="which set of simulated walks")
    ap.add_argument("--oxford", action="store_true", help="also the Oxford step-count recordings")
    ap.add_argument("--no-shared", action="store_true", help="skip the shared real and independent walks")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    if not (0 <= args.sim <= 100 and 1 <= args.jobs <= 8):
        raise SystemExit("bench.stream_pdr: keep it bounded: --sim 0..100 per map, --jobs 1..8")
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.jobs) as ex:
        if args.sim:
            from bench.guidance_eval import MAPS, SEED_BASE

            jobs = [(m, SEED_BASE[m] + 1000 * args.sim_seed + i, args.batch_s) for m in MAPS for i in range(args.sim)]
            for r in ex.map(sim_walk, jobs):
                rows.append(r)
                b, s_ = np.asarray(r["batch_err"]), np.asarray(r["stream_err"])
                print(f"{r['name']:<22} {r['attitude']:<7} truth {r['truth']:5d}  batch {r['batch']:5d}  stream "
                      f"{r['stream']:5d}  vs truth after GNSS p50/p95: batch {np.median(b):5.1f} / "
                      f"{np.percentile(b, 95):5.1f}°  stream {np.median(s_):5.1f} / {np.percentile(s_, 95):5.1f}°")
        if args.oxford:
            opt = args.data / "walks" / "oxford" / "optimisation"
            paths = sorted(p for p in opt.iterdir() if p.is_dir()) if opt.is_dir() else []
            for r in ex.map(oxford_walk, [(p, args.batch_s) for p in paths]):
                rows.append(r)
                print(f"oxford/{r['name']:<36} {r['posture']:<6} truth {r['truth']:5d}  batch {r['batch']:5d}  "
                      f"stream {r['stream']:5d}")
    if rows:
        summary(rows)
    if args.no_shared:
        return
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
