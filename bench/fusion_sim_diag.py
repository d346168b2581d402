"""Why fusion loses to paper on the simulator: per-walk component errors on the evaluation set (issue 7).

For each walk (first ``--walks`` per map of bench/out/evalset-flat) both methods run with their defaults and
every PDR step after the calibration window is compared with the simulator's truth (the true step nearest in
time; the truth's ``heading_deg`` is the walking direction):

* ``hdg`` signed mean / median |error| of the track heading (degrees);
* ``dev`` signed mean of the fusion device heading (track heading − applied offset) against the truth — minus
  the offset an oracle would have learned; ``off`` the offset fusion applied (``-`` none or not applied) and its
  consistency R;
* ``scale`` PDR distance / true distance over the same time span (after the calibration window);
* ``steps`` PDR steps / true steps over that span;
* ``model`` the step-length model fusion picked, ``len`` the 5–95 % range of its step lengths after calibration
  (m) and ``true`` the mean true step length, ``mag`` the magnetometer fit kind (``-`` none; notes printed);
* ``p95`` raw PDR error vs the truth position at the same time (metres, every step after calibration).

Run: ``python -m bench.fusion_sim_diag [--walks 5] [--maps kusatsu,kyoto-station,hieizan] [--jobs 2]
[--options "walking_offset=false;step_model=kim"]`` (fusion options as in ``bench.gyro_bias_eval``).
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


def _parse_opts(text: str) -> dict[str, Any]:
    from bench.gyro_bias_eval import _parse

    return _parse("fusion:" + text)[1] if text else {}


def _one(job: tuple[str, str, str]) -> dict[str, Any]:
    from navpdr.errors import NavpdrError
    from navpdr.geo import angle_diff_deg
    from navpdr.pdr import PdrConfig, run
    from navpdr.walk import read_walk

    walk_path, truth_path, opt_text = job
    walk = read_walk(Path(walk_path))
    truth = json.loads(Path(truth_path).read_text(encoding="utf-8"))
    st = truth["steps"]
    t_true = np.array([s["t"] for s in st])
    h_true = np.array([s["heading_deg"] for s in st])
    out: dict[str, Any] = {"walk": Path(walk_path).stem}
    for method, opts in (("paper", {}), ("fusion", _parse_opts(opt_text))):
        try:
            r = run(walk, PdrConfig(method=method, options=opts))
        except NavpdrError as exc:
            out[method] = {"failed": str(exc)}
            continue
        tr = r.track
        t_c1 = r.calibration_window_s[1]
        k = (tr.t_s > t_c1) & (tr.t_s <= t_true[-1])
        j = np.clip(np.searchsorted(t_true, tr.t_s[k]), 1, t_true.size - 1)
        j = np.where(np.abs(t_true[j - 1] - tr.t_s[k]) < np.abs(t_true[j] - tr.t_s[k]), j - 1, j)
        d = angle_diff_deg(tr.heading_deg[k], h_true[j])
        e_t, n_t = tr.frame.to_enu(np.array([s["lat"] for s in st]), np.array([s["lon"] for s in st]))
        pe = np.hypot(np.interp(tr.t_s[k], t_true, e_t) - tr.e_m[k], np.interp(tr.t_s[k], t_true, n_t) - tr.n_m[k])
        span = (t_true > t_c1) & (t_true <= tr.t_s[k][-1] if k.any() else False)
        true_len = float(np.sum([s["length_m"] for s, m in zip(st, span, strict=True) if m]))
        res: dict[str, Any] = {
            "hdg_mean": float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(d)))))),
            "hdg_med": float(np.median(np.abs(d))),
            "scale": float(tr.step_length_m[k].sum() / true_len) if true_len > 0 else math.nan,
            "steps": float(k.sum() / max(1, int(span.sum()))),
            "p95": float(np.percentile(pe, 95)) if pe.size else math.nan,
        }
        if method == "fusion":
            c = r.collection
            off = c.get("walking_offset")
            delta = 0.0 if off is None or not off.get("applied", True) else float(off["offset_deg"])
            dd = angle_diff_deg(d, delta)
            res["dev_mean"] = float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(dd))))))
            res["off"] = None if off is None or not off.get("applied", True) else (delta, float(off["consistency"]))
            slm = c["step_length_model"]
            lens = tr.step_length_m
            res["model"] = slm["model"]
            res["len_after"] = (float(np.percentile(lens[k], 5)), float(np.percentile(lens[k], 95)))
            fit = c["magnetometer"]["fit"]
            res["mag"] = "-" if fit is None else f"{fit['kind']}({fit['source']})"
            res["mag_notes"] = c["magnetometer"]["notes"]
            res["true_len_mean"] = float(np.mean([s["length_m"] for s, m in zip(st, span, strict=True) if m]))
        out[method] = res
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "bench" / "out" / "evalset-flat")
    ap.add_argument("--walks", type=int, default=5, help="first N walks per map")
    ap.add_argument("--maps", default="kusatsu,kyoto-station,hieizan")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--options", default="", help="fusion options, k=v;k=v")
    a = ap.parse_args()
    manifest = json.loads((a.set / "manifest.json").read_text(encoding="utf-8"))
    rows = manifest["walks"] if "walks" in manifest else manifest
    jobs: list[tuple[str, str, str]] = []
    for name in a.maps.split(","):
        rs = [r for r in rows if Path(r["map"]).stem == name][: a.walks]
        jobs += [(str(a.set / r["walk"]), str(a.set / r["truth"]), a.options) for r in rs]
    print(f"fusion_sim_diag  set {a.set.name}, {len(jobs)} walks, fusion options {a.options or 'defaults'}")
    print(f"{'walk':<18} | {'paper hdg':>9} {'scale':>5} {'p95':>6} | {'fusion hdg':>10} {'dev':>6} "
          f"{'off (R)':>12} {'scale':>5} {'steps':>5} {'p95':>6} {'model':<8} {'len':>9} {'true':>4} mag")  # fmt: skip
    pooled: dict[str, list[float]] = {"paper": [], "fusion": []}
    with ProcessPoolExecutor(a.jobs) as pool:
        for out in pool.map(_one, jobs):
            p, f = out["paper"], out["fusion"]
            if "failed" in p or "failed" in f:
                print(f"{out['walk']:<18} failed: {p.get('failed', '')} {f.get('failed', '')}")
                continue
            off = "-" if f["off"] is None else f"{f['off'][0]:+.1f} ({f['off'][1]:.2f})"
            print(
                f"{out['walk']:<18} | {p['hdg_mean']:>+5.1f}/{p['hdg_med']:<3.1f} {p['scale']:>5.2f} "
                f"{p['p95']:>6.1f} | {f['hdg_mean']:>+6.1f}/{f['hdg_med']:<3.1f} {f['dev_mean']:>+6.1f} {off:>12} "
                f"{f['scale']:>5.2f} {f['steps']:>5.2f} {f['p95']:>6.1f} {f['model']:<8} "
                f"{f['len_after'][0]:.2f}-{f['len_after'][1]:.2f} {f['true_len_mean']:.2f} {f['mag']}"
                + (f"  notes: {'; '.join(f['mag_notes'])}" if f["mag_notes"] else ""),
                flush=True,
            )  # fmt: skip
            pooled["paper"].append(p["p95"])
            pooled["fusion"].append(f["p95"])
    for m, v in pooled.items():
        if v:
            print(f"{m:<7} per-walk p95 error: median {np.median(v):.1f} m, mean {np.mean(v):.1f} m ({len(v)} walks)")


if __name__ == "__main__":
    main()
