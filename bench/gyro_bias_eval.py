"""Fusion PDR gyro-bias variants vs the paper method on the simulator's evaluation set (issue 7), PDR only.

Per walk: ``navpdr.pdr.run`` with each variant; the raw PDR position at each detected step is compared with
the truth position at the same time (interpolated over the truth steps), pooled per map into p50/p95 metres.
No map matching, so it is fast; the figures track ``bench.match_eval``'s raw PDR columns but are not the same
numbers (that one scores the matcher's step alignment).

Run: ``python -m bench.gyro_bias_eval [--set bench/out/evalset-flat] [--walks 10] [--jobs 2]
[--variants "paper,fusion,fusion:gyro_bias=track;bias_time_constant_s=300"] [--real]`` (a variant is
METHOD[:key=value;...] with fusion options; numbers are parsed as floats; ``true_gyro_bias=true`` is no
fusion option but removes the simulator's exact gyro bias first, an oracle). ``--real`` instead runs the
variants on the six real outdoor walks of ``bench.pdr_compare`` (p95 error after the calibration window as %
of the GNSS path, and the median).
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_VARIANTS = "paper,fusion,fusion:gyro_bias=track,fusion:gyro_bias=track;bias_time_constant_s=300"


def _parse(variant: str) -> tuple[str, dict[str, Any]]:
    method, _, rest = variant.partition(":")
    opts: dict[str, Any] = {}
    for kv in rest.split(";") if rest else []:
        k, _, v = kv.partition("=")
        try:
            opts[k] = float(v)
        except ValueError:
            opts[k] = {"true": True, "false": False}.get(v.lower(), v)
    return method, opts


def _one(job: tuple[str, str, str]) -> dict[str, Any]:
    from navpdr.errors import NavpdrError
    from navpdr.pdr import PdrConfig, run
    from navpdr.walk import read_walk

    walk_path, truth_path, variant = job
    walk = read_walk(Path(walk_path))
    truth = json.loads(Path(truth_path).read_text(encoding="utf-8"))
    method, opts = _parse(variant)
    if opts.pop("true_gyro_bias", False) and walk.gyro is not None:
        # oracle: remove the simulator's exact gyro bias (redrawn from the walk's seed as navpdr.sim does)
        import dataclasses

        from navpdr.sim.sensors import draw_errors
        from navpdr.sim.simulate import _rngs
        from navpdr.walk import Stream

        errs = draw_errors(_rngs(int(truth["seed"]))["errors"], float(truth["config"].get("noise_scale", 1.0)))
        walk = dataclasses.replace(walk, gyro=Stream(walk.gyro.t_s, walk.gyro.xyz - errs.gyro_bias, "gyro"))
    try:
        r = run(walk, PdrConfig(method=method, options=opts))
    except NavpdrError as exc:
        return {"failed": str(exc)}
    tr = r.track
    st = truth["steps"]
    t_true = np.array([s["t"] for s in st])
    frame = tr.frame
    e_true, n_true = frame.to_enu(np.array([s["lat"] for s in st]), np.array([s["lon"] for s in st]))
    k = (tr.t_s >= t_true[0]) & (tr.t_s <= t_true[-1])
    e = np.interp(tr.t_s[k], t_true, e_true) - tr.e_m[k]
    n = np.interp(tr.t_s[k], t_true, n_true) - tr.n_m[k]
    return {"err": np.hypot(e, n).tolist(), "method": method}


def real(data: Path, variants: list[str]) -> None:
    """p95 error after the calibration window, % of the GNSS path, per outdoor walk and variant."""
    from bench.pdr_compare import CAL_FRACTION, OUTDOOR
    from navpdr.errors import NavpdrError
    from navpdr.pdr import PdrConfig, run
    from navpdr.readers import read_any

    print(f"gyro_bias_eval --real: p95 error after the calibration window, % of GNSS path ({len(OUTDOOR)} walks)")
    print(f"{'variant':<44} " + " ".join(f"{n.split('/')[0][:8]:>8}" for n in OUTDOOR) + f" {'median':>7}")
    walks = [read_any(data / "walks" / n)[0] for n in OUTDOOR]
    for v in variants:
        method, opts = _parse(v)
        pct = []
        for walk in walks:
            try:
                r = run(walk, PdrConfig(method=method, calibrate_fraction=CAL_FRACTION, options=opts))
                assert r.error_m is not None and r.reference_path_m
                pct.append(100.0 * r.error_m["p95"] / r.reference_path_m)
            except NavpdrError:
                pct.append(math.nan)
        print(f"{v:<44} " + " ".join(f"{p:>8.1f}" for p in pct) + f" {np.nanmedian(pct):>7.2f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "bench" / "out" / "evalset-flat")
    ap.add_argument("--walks", type=int, default=10, help="first N walks per map")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variants", default=DEFAULT_VARIANTS, help="comma-separated METHOD[:k=v;k=v]")
    ap.add_argument("--real", action="store_true", help="the six real outdoor walks instead of the simulator")
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    a = ap.parse_args()
    if a.real:
        real(a.data, a.variants.split(","))
        return
    manifest = json.loads((a.set / "manifest.json").read_text(encoding="utf-8"))
    rows = manifest["walks"] if "walks" in manifest else manifest
    by_map: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_map.setdefault(r["map"], []).append(r)
    variants = a.variants.split(",")
    print(f"gyro_bias_eval  set {a.set.name}, first {a.walks} walks per map; raw PDR error vs truth, metres")
    print(f"{'map':<14} {'variant':<40} {'walks':>5} {'fail':>4} {'p50 m':>7} {'p95 m':>7}")
    with ProcessPoolExecutor(a.jobs) as pool:
        for name, rs in by_map.items():
            rs = rs[: a.walks]
            for v in variants:
                jobs = [(str(a.set / r["walk"]), str(a.set / r["truth"]), v) for r in rs]
                res = list(pool.map(_one, jobs))
                ok = [x for x in res if "err" in x]
                err = np.concatenate([np.asarray(x["err"]) for x in ok]) if ok else np.zeros(0)
                p50 = float(np.percentile(err, 50)) if err.size else math.nan
                p95 = float(np.percentile(err, 95)) if err.size else math.nan
                print(f"{name:<14} {v:<40} {len(rs):>5} {len(rs) - len(ok):>4} {p50:>7.1f} {p95:>7.1f}", flush=True)


if __name__ == "__main__":
    main()
