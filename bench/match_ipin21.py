"""Real data: the IPIN21 figure-eight walk (HafenCity University Hamburg, 4th floor) matched on the walk graph
built from ``MapMaterial/Route4OG.geojson``, scored against its per-step ground truth.

    python -m bench.match_ipin21 [--data ../shared/data] [--gnss-s 30] [--acc-m 3] [--config key=value,...]

The recording is indoors and has no GNSS, but the paper PDR learns its step length from GNSS and starts from
the last good fix. As in the study's scenario (GNSS while it is good, then lost), the first ``--gnss-s``
seconds of the ground truth stand in for GNSS (1 Hz, accuracy ``--acc-m``); after that nothing but the
phone's sensors and the map. Reported: matched vs raw PDR position error (p50/p95/max, metres) over the
ground-truth steps after the PDR start (the track starts where walking starts, as ``navpdr match`` runs it) and
over those after the pseudo-GNSS ends, the heading bias and step scale the matcher found, and the
turn-by-turn text.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def path_lengths(net: Any, ref: Any, res: Any, t_s: Any) -> dict[str, float]:
    """Polyline lengths (metres, the graph's plane) of the ground-truth positions ``ref`` at times ``t_s``
    (seconds; interpolated), of the same points each moved to its nearest edge, and of the matched positions
    of ``res``: where the graph's ways are longer than the walked line (corners squared off, bends), the
    matcher's scale grows to cover them."""
    xy = net.from_latlon(np.interp(t_s, ref.t_s, ref.lat_deg), np.interp(t_s, ref.t_s, ref.lon_deg))
    edge, _ = net.nearest_edges(xy)
    off, _ = net.locate(xy, edge)
    snapped = net.interpolate(edge, off)
    matched = net.from_latlon(res.lat_deg, res.lon_deg)

    def length(p: Any) -> float:
        return float(np.hypot(*np.diff(np.asarray(p), axis=0).T).sum())

    return {"truth_m": length(xy), "snapped_m": length(snapped), "matched_m": length(matched)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--gnss-s", type=float, default=30.0, help="seconds of ground truth used as GNSS")
    ap.add_argument("--acc-m", type=float, default=3.0, help="accuracy given to those pseudo fixes, metres")
    ap.add_argument(
        "--method", default="fusion", help="PDR method as navpdr match runs it (fusion: one step length a walk; paper)"
    )
    ap.add_argument("--plot", type=Path, default=None, help="also draw the match (FILE.png or FILE.html)")
    ap.add_argument(
        "--seeds",
        type=int,
        default=5,
        help="also report the matched error for N filter seeds 0, 1000, … (apart from each run's re-run seeds)",
    )
    ap.add_argument("--config", default="", help="MatchConfig overrides for experiments: key=value,key=value")
    a = ap.parse_args(argv)

    from bench._config import parse_config
    from bench.match_eval import SEED_STRIDE
    from navpdr.matching import MatchConfig, error_vs_ref, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.text import format_instructions
    from navpdr.network.build import build_graph
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.readers import read_any
    from navpdr.walk import Positions

    ipin = a.data / "walks" / "ipin21"
    walk, _ = read_any(ipin)
    assert walk.ref is not None
    ref = walk.ref
    t1 = ref.t_s[0] + a.gnss_s
    tg = np.arange(ref.t_s[0], t1 + 1e-9, 1.0)
    glat = np.interp(tg, ref.t_s, ref.lat_deg)
    glon = np.interp(tg, ref.t_s, ref.lon_deg)
    walk = replace(walk, gnss=Positions(tg, glat, glon, np.full(tg.size, a.acc_m), "gnss"))

    g, _rep = build_graph(ipin / "MapMaterial" / "Route4OG.geojson", snap_m=0.5)
    net = WalkNetwork.from_graph(g)
    pdr = run(walk, matching_pdr_config(a.method))
    track = pdr.track
    t0 = time.perf_counter()
    cfg = MatchConfig().updated(**parse_config(a.config))
    res = match_track(track, net, walk.gnss, cfg)
    dt = time.perf_counter() - t0
    err = error_vs_ref(res, ref)
    err_lost = error_vs_ref(res, ref, since_s=t1)
    print(f"walk        {ipin} ({walk.duration_s:.0f} s), ground truth {len(ref)} steps")
    print(f"map         Route4OG.geojson -> {net}")
    print(f"pseudo-GNSS first {a.gnss_s:g} s of the ground truth at 1 Hz, accuracy {a.acc_m:g} m")
    print(
        f"PDR         {a.method}: start {track.t0_s:.1f} s, {len(track)} steps, "
        f"step {np.median(track.step_length_m):.3f} m, {track.distance_m:.1f} m"
    )
    print(
        f"matcher     {dt:.2f} s ({len(track) / dt:.0f} steps/s); "
        f"heading bias {res.heading_bias_deg:+.1f}°, scale {res.scale:.3f}"
    )
    if err is not None:
        m, r = err["matched"], err["raw_pdr"]
        print(f"error       over {err['steps']} steps after the PDR start (metres)")
        print(f"  matched   p50 {m['p50']:6.2f}  p95 {m['p95']:6.2f}  max {m['max']:6.2f}")
        print(f"  raw PDR   p50 {r['p50']:6.2f}  p95 {r['p95']:6.2f}  max {r['max']:6.2f}")
    if err_lost is not None:
        m, r = err_lost["matched"], err_lost["raw_pdr"]
        print(f"error       over {err_lost['steps']} steps after the pseudo-GNSS ends at {t1:.1f} s (metres)")
        print(f"  matched   p50 {m['p50']:6.2f}  p95 {m['p95']:6.2f}  max {m['max']:6.2f}")
        print(f"  raw PDR   p50 {r['p50']:6.2f}  p95 {r['p95']:6.2f}  max {r['max']:6.2f}")
    lengths = path_lengths(net, ref, res, np.r_[track.t0_s, track.t_s])
    print(
        f"path        ground truth {lengths['truth_m']:.1f} m, truth snapped to the graph "
        f"{lengths['snapped_m']:.1f} m, matched {lengths['matched_m']:.1f} m, PDR {track.distance_m:.1f} m: true scale "
        f"{lengths['truth_m'] / track.distance_m:.3f}, found {res.scale:.3f}"
    )
    if a.seeds > 1:
        rows = []
        seeds = [cfg.seed + SEED_STRIDE * i for i in range(a.seeds)]
        for seed in seeds:
            res_s = match_track(track, net, walk.gnss, replace(cfg, seed=seed))
            e, el = error_vs_ref(res_s, ref), error_vs_ref(res_s, ref, since_s=t1)
            assert e is not None and el is not None
            rows.append((e["matched"]["p50"], e["matched"]["p95"], el["matched"]["p50"], el["matched"]["p95"]))
        for name, i in (("whole", 0), ("after GNSS", 2)):
            p50s = ", ".join(f"{r[i]:.1f}" for r in rows)
            p95s = ", ".join(f"{r[i + 1]:.1f}" for r in rows)
            print(f"  by seed   {', '.join(map(str, seeds))} ({name}): matched p50 {p50s}; p95 {p95s}")
    text = format_instructions(res, net)
    print(f"turn-by-turn ({len(text.splitlines())} instructions):")
    print(text)
    if a.plot is not None:
        from navpdr.matching.export import plot

        plot(res, net, a.plot, ref)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
