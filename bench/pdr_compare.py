"""Paper PDR vs the issue-7 method ("fusion") on real and simulated data, the figures issue 7 asks for.

Same defaults for every file (PdrConfig defaults; calibrate_fraction 0.4 for both methods where GNSS calibrates):

1. Oxford step counter (all placements): the study's detector (``count_steps``) vs ``detect_steps_robust``;
   median and 90th percentile |step error| % against the reference as given, plus standing-still counts (the
   still lead-in before the first ground-truth step of each optimisation recording, and a synthetic still
   phone); per file the placement, the robust steps before the first / after the last reference step, and
   (supplementary) the error against the reference less its foot-switch bounces (re-contacts after a one-row
   dropout, see :func:`foot_bounces`);
2. outdoor walks (bjtu ×2, ethz, shanghai ×3): p95 error after the calibration window (first 40 % of the
   walking time) vs GNSS, as % of the GNSS path walked after it;
3. IPIN 2023 (indoor, POSI truth): origin = the first POSI (as a fix with 0 m accuracy at its time, ending the
   calibration window, which otherwise uses the phone's own indoor GNSS); 75th-percentile error at the later
   POSI points;
4. simulated walks (navpdr.sim, bare 4-leg polyline route, seeds 0-2 pooled) per attitude, after the
   calibration window: heading error (per PDR step, |track heading − the simulator's true walking heading at
   the nearest true step|, median and 95th percentile in degrees) and position p95 error (m and % of the
   path); also fusion with ``gyro_bias="gnss"`` (the simulator's gyro is uncalibrated);
5. the simulator's evaluation set (bench/out/evalset-flat, first 10 walks per map): robust step count vs the
   true steps, and steps counted while the phone is waved in the calibration figure-eight.

Run: ``python -m bench.pdr_compare [--data ../shared/data] [--only oxford,outdoor,magcal,ipin,sim,evalsteps]``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

import numpy as np

from bench.pdr_real import WALKS
from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame, angle_diff_deg
from navpdr.pdr.magcal import MagFit
from navpdr.pdr.robust_steps import detect_steps_robust
from navpdr.pdr.run import PdrConfig, count_steps, position_errors, run
from navpdr.readers import read_any
from navpdr.sim.truth import Truth
from navpdr.walk import FloatArray, Positions, Stream, Walk

ROOT = Path(__file__).resolve().parents[1]
OUTDOOR = WALKS  # the six real outdoor walks, as in bench.pdr_real
CAL_FRACTION = 0.4
METHODS = ("paper", "fusion")


def _stats(v: list[float]) -> str:
    a = np.abs(np.asarray(v, dtype=float))
    a = a[np.isfinite(a)]
    if not a.size:
        return "n=0"
    return f"n={a.size:>2}  median {np.median(a):5.2f} %  P90 {np.percentile(a, 90):5.2f} %"


def _paper_steps(walk: Walk) -> str:
    try:
        return str(count_steps(walk).steps)
    except NavpdrError as exc:
        return f"refused: {exc}"


def foot_bounces(folder: Path) -> int:
    """Re-contacts in an optimisation recording's foot-contact log after a single-row dropout (1, 0, 1 on one
    foot: contact lost for less than two rows, ~0.1-0.2 s, in mid-stance): switch bounces, not steps."""
    s = np.loadtxt(folder / "stepcounter.csv", delimiter=",", ndmin=2)
    s = s[np.isfinite(s).all(axis=1)]
    s = s[np.argsort(s[:, 0], kind="stable")]
    n = 0
    for f in (s[:, 1] > 0.5, s[:, 2] > 0.5):
        up = np.flatnonzero(f[1:] & ~f[:-1]) + 1  # rows where the foot touches down
        n += int(np.sum((up >= 2) & f[np.maximum(up - 2, 0)]))
    return n


def oxford(data: Path) -> None:
    print("== Oxford step counter: study detector vs robust detector (|error| % against the reference as given) ==")
    print("lead/tail: robust steps more than 0.3 s before the first / after the last reference step;")
    print("bounce: reference re-contacts after a one-row dropout (optimisation logs); err-b%: vs reference − bounces")
    base = data / "walks" / "oxford"
    paths = sorted(p for p in (base / "optimisation").iterdir() if p.is_dir())
    paths += sorted((base / "validation").glob("*.csv"))
    print(f"{'recording':<38} {'place':<11} {'truth':>5} {'paper':>5} {'err%':>6} {'robust':>6} {'err%':>6} "
          f"{'lead':>4} {'tail':>4} {'bounce':>6} {'err-b%':>6} {'still0':>6}")  # fmt: skip
    err: dict[str, dict[str, list[float]]] = {m: {"opt": [], "val": []} for m in ("paper", "robust", "bounce-free")}
    still_counts: list[int] = []
    for p in paths:
        kind = "opt" if p.is_dir() else "val"
        walk, _ = read_any(p, "oxford")
        ref = walk.ref_steps_t_s if walk.ref_steps_t_s is not None else np.zeros(0)
        truth = int(ref.size)
        try:
            paper = count_steps(walk).steps
        except NavpdrError:
            paper = 0
        robust = detect_steps_robust(walk.acc)
        place = (p.name.split("_")[3] if kind == "opt" else p.name.split("_")[1]).lower()
        lead = int((robust.t_s < ref[0] - 0.3).sum()) if truth else robust.count
        tail = int((robust.t_s > ref[-1] + 0.3).sum()) if truth else 0
        still = "-"
        if kind == "opt" and truth:
            # the lead-in before the first true step (phone being put in place): must count 0 when still
            lead_in = walk.acc.window(walk.acc.t_s[0], float(ref[0]) - 0.5)
            if len(lead_in) > 50:
                n0 = int((robust.t_s < float(ref[0]) - 0.5).sum())
                still_counts.append(n0)
                still = str(n0)
        bounce = foot_bounces(p) if kind == "opt" else 0
        ep = 100.0 * (paper - truth) / truth
        er = 100.0 * (robust.count - truth) / truth
        eb = 100.0 * (robust.count - (truth - bounce)) / (truth - bounce)
        err["paper"][kind].append(ep)
        err["robust"][kind].append(er)
        err["bounce-free"][kind].append(eb)
        print(f"{p.name[:38]:<38} {place:<11} {truth:>5} {paper:>5} {ep:>+6.1f} {robust.count:>6} {er:>+6.1f} "
              f"{lead:>4} {tail:>4} {bounce:>6} {eb:>+6.1f} {still:>6}")  # fmt: skip
    for m in ("paper", "robust"):
        e = err[m]
        both = e["opt"] + e["val"]
        print(f"{m:<7} optimisation {_stats(e['opt'])} | validation {_stats(e['val'])} | all {_stats(both)}")
    worst = sorted(zip(err["robust"]["opt"] + err["robust"]["val"], [p.name for p in paths], strict=True),
                   key=lambda x: -abs(x[0]))[:6]  # fmt: skip
    print("robust worst files: " + ", ".join(f"{n[:30]} {e:+.1f}" for e, n in worst))
    # supplementary: switch bounces (a contact split in two by a one-row dropout in mid-stance) are not steps
    e = err["bounce-free"]
    print(f"robust vs reference without bounces (supplementary): all {_stats(e['opt'] + e['val'])}")
    ethz, _ = read_any(data / "walks" / "ethz")
    at_rest = ethz.window(0.0, 190.0)
    print(f"standing still: ethz 0-190 s (phone at rest before the walk) -> "
          f"{detect_steps_robust(at_rest.acc).count} steps (study detector: {_paper_steps(at_rest)})")  # fmt: skip
    t = np.arange(0.0, 120.0, 0.01)
    rng = np.random.default_rng(0)
    acc = np.column_stack(
        [rng.normal(0, 0.05, t.size), rng.normal(0, 0.05, t.size), 9.81 + rng.normal(0, 0.05, t.size)]
    )
    print(f"standing still: synthetic 120 s still phone -> {detect_steps_robust(Stream(t, acc)).count} steps; "
          f"lead-ins before the first true step (optimisation set): steps counted {still_counts}")  # fmt: skip
    print()


def _run_pct(walk: Walk, method: str) -> tuple[float, float, float, str]:
    r = run(walk, PdrConfig(method=method, calibrate_fraction=CAL_FRACTION))
    assert r.error_m is not None and r.reference_path_m
    p95 = r.error_m["p95"]
    extra = ""
    if method == "fusion":
        c = r.collection
        fit = c["magnetometer"]["fit"]
        off = c["walking_offset"]
        gated = c["gating"]["gated_share"] if c["gating"] else "-"
        extra = (f"mag={'none' if fit is None else fit['kind'] + '@' + fit['source']}, gated={gated}, "
                 f"model={c['step_length_model']['model']}, "
                 f"offset={'-' if off is None else round(off['offset_deg'], 1)}")  # fmt: skip
    return p95, 100.0 * p95 / r.reference_path_m, r.reference_path_m, extra


def outdoor(data: Path) -> None:
    print(f"== Outdoor walks: p95 error after the calibration window (first {CAL_FRACTION:.0%} of walking) ==")
    print(f"{'walk':<44} {'path m':>7} {'paper m':>8} {'paper %':>8} {'fusion m':>9} {'fusion %':>9}  fusion detail")
    pct: dict[str, list[float]] = {m: [] for m in METHODS}
    for name in OUTDOOR:
        walk, _ = read_any(data / "walks" / name)
        row = []
        detail = ""
        path = math.nan
        for m in METHODS:
            try:
                p95, p, path, extra = _run_pct(walk, m)
            except NavpdrError as exc:
                p95 = p = math.nan
                extra = f"error: {exc}"
            pct[m].append(p)
            row += [p95, p]
            detail = extra or detail
        print(f"{name:<44} {path:>7.0f} {row[0]:>8.1f} {row[1]:>8.1f} {row[2]:>9.1f} {row[3]:>9.1f}  {detail}")
    for m in METHODS:
        print(f"{m:<7} median {np.nanmedian(pct[m]):5.2f} %  worst {np.nanmax(pct[m]):6.2f} %")
    worse = [n for n, a, b in zip(OUTDOOR, pct["paper"], pct["fusion"], strict=True) if not b <= a]
    print(f"walks where fusion is worse than paper: {worse or 'none'}")
    print(f"walks where fusion is worse than paper by more than 20 %: {_worse_by(OUTDOOR, pct) or 'none'}")
    print()


def _worse_by(names: Sequence[str], res: dict[str, list[float]], margin: float = 1.2) -> list[str]:
    """The walks where fusion's error exceeds ``margin`` × paper's (walks paper cannot run are not compared)."""
    return [n for n, a, b in zip(names, res["paper"], res["fusion"], strict=True)
            if math.isfinite(a) and not b <= margin * a]  # fmt: skip


def magcal(data: Path) -> None:
    """Each calibration on each outdoor walk's calibration window: what it found, its conditioning, or why it
    was refused (plus the simulator's figure-eight, the one recording here with enough rotation)."""
    from navpdr.errors import CalibrationError
    from navpdr.pdr.calibration import fit_stream_window
    from navpdr.pdr.declination import wmm_field
    from navpdr.pdr.fusion import _up_at, calibrate_from_heading
    from navpdr.pdr.magcal import decimate_index, fit_ellipsoid, fit_hard_iron_wmm
    from navpdr.pdr.run import calibration_window, origin_fix

    print("== Magnetometer calibration on the calibration window (first 40 % of walking) ==")
    cfg = PdrConfig(method="paper", calibrate_fraction=CAL_FRACTION)
    for name in OUTDOOR:
        walk, _ = read_any(data / "walks" / name)
        assert walk.mag is not None and walk.gnss is not None
        (t0, t1), _ = calibration_window(walk, cfg)
        i0 = origin_fix(walk.gnss, t1, cfg.origin_max_acc_m)
        lat, lon = float(walk.gnss.lat_deg[i0]), float(walk.gnss.lon_deg[i0])
        when = walk.start_time
        assert when is not None
        d_east, incl, f_ut, _ = wmm_field(lat, lon, when)
        print(f"{name}  (WMM F {f_ut:.1f} µT, I {incl:.1f}°)")
        try:
            sp = fit_stream_window(walk.mag, t0, t1, "calibration window")
            print(f"  paper sphere     r {sp.radius_ut:6.1f} µT, residual {sp.residual_ut:5.2f} µT, "
                  f"cond {sp.condition:9.3g}")  # fmt: skip
        except CalibrationError as exc:
            print(f"  paper sphere     refused: {exc}")
        m = walk.mag.window(t0, t1)
        k = decimate_index(m.t_s, 5.0)
        up = _up_at(walk.acc, m.t_s[k])
        fits: dict[str, Callable[[], MagFit]] = {
            "WMM hard iron": partial(fit_hard_iron_wmm, m.xyz[k], up, f_ut, incl),
            "GNSS heading": partial(calibrate_from_heading, walk, (t0, t1), LocalFrame(lat, lon), f_ut, incl, d_east),
            "ellipsoid": partial(fit_ellipsoid, m.xyz[k], f_ut, up, incl),
        }
        for label, fn in fits.items():
            try:
                f = fn()
                sig = "/".join(f"{v:.2f}" for v in f.sigma_ut)
                print(f"  {label:<16} |b| {np.linalg.norm(f.offset_ut):6.1f} µT, σ {sig} µT, "
                      f"cond {f.condition:6.1f}, |h|-F rms {f.residual_ut:5.2f} µT, "
                      f"dip rms {f.dip_residual_deg:5.2f}°, spread {f.spread:.3f}")  # fmt: skip
            except CalibrationError as exc:
                print(f"  {label:<16} refused: {exc}")
    from navpdr.sim import SimConfig
    from navpdr.sim.route import Route
    from navpdr.sim.simulate import simulate

    frame = LocalFrame(35.0, 135.96)
    s = simulate(
        None, SimConfig(seed=0, start_latlon=(35.0, 135.96)), route=Route.from_polyline([[0, 0], [0, 100]], frame)
    )
    w = s.walk.window(0.0, s.truth.calibration_s)
    assert w.mag is not None
    k = decimate_index(w.mag.t_s, 25.0)
    d_east, incl, f_ut, _ = wmm_field(35.0, 135.96, s.walk.start_time or __import__("datetime").datetime.now())
    try:
        f = fit_ellipsoid(w.mag.xyz[k], f_ut, _up_at(w.acc, w.mag.t_s[k]), incl)
        from navpdr.sim.sensors import draw_errors
        from navpdr.sim.simulate import _rngs  # the simulator's own per-walk error draw (its truth)

        true_b = draw_errors(_rngs(0)["errors"], SimConfig().noise_scale).hard_iron_ut
        print(f"simulated figure-eight ({s.truth.calibration_s:.0f} s, seed 0): ellipsoid b error "
              f"{np.linalg.norm(f.offset_ut - true_b):.2f} µT (|b| {np.linalg.norm(true_b):.1f} µT), "
              f"|h|-F rms {f.residual_ut:.2f} µT, spread {f.spread:.3f}, cond {f.condition:.1f}")  # fmt: skip
    except CalibrationError as exc:
        print(f"simulated figure-eight: ellipsoid refused: {exc}")
    print()


def _ipin_walk(walk: Walk) -> tuple[Walk, float]:
    """The walk with the first POSI appended to GNSS as a 0-m fix (the origin) and calibration ending there."""
    assert walk.ref is not None and walk.gnss is not None
    t_p = float(walk.ref.t_s[0])
    g = walk.gnss.window(-math.inf, t_p)
    assert g.acc_m is not None
    gnss = Positions(
        np.append(g.t_s, t_p), np.append(g.lat_deg, walk.ref.lat_deg[0]), np.append(g.lon_deg, walk.ref.lon_deg[0]),
        np.append(g.acc_m, 0.0), "gnss",
    )  # fmt: skip
    from dataclasses import replace

    return replace(walk, gnss=gnss), t_p


def ipin(data: Path) -> None:
    print("== IPIN 2023: 75th-percentile error at POSI points (origin = first POSI) ==")
    print(f"{'trial':<46} {'POSI':>4} {'paper p75 m':>11} {'fusion p75 m':>12}")
    res: dict[str, list[float]] = {m: [] for m in METHODS}
    names: list[str] = []
    for p in sorted((data / "walks" / "ipin2023").glob("*.txt")):
        walk, _ = read_any(p)
        if walk.ref is None or len(walk.ref) < 3 or walk.gnss is None:
            continue
        names.append(p.stem)
        w2, t_p = _ipin_walk(walk)
        row = []
        for m in METHODS:
            try:
                r = run(w2, PdrConfig(method=m, calibrate_until_s=t_p))
                ref = walk.ref.window(r.track.t0_s + 1e-9, math.inf)
                frame: LocalFrame = r.track.frame
                e, n = frame.to_enu(ref.lat_deg, ref.lon_deg)
                v = float(np.percentile(position_errors(r.track, ref.t_s, e, n), 75))
            except NavpdrError:
                v = math.nan
            res[m].append(v)
            row.append(v)
        print(f"{p.stem:<46} {len(walk.ref):>4} {row[0]:>11.1f} {row[1]:>12.1f}")
    for m in METHODS:
        a = np.asarray(res[m])
        print(f"{m:<7} trials ok {np.isfinite(a).sum()}/{a.size}  median of p75 {np.nanmedian(a):6.1f} m  "
              f"mean {np.nanmean(a):6.1f} m")  # fmt: skip
    print(f"trials where fusion is worse than paper by more than 20 %: {_worse_by(names, res) or 'none'}")
    print()


def heading_errors_deg(
    track_t_s: FloatArray, track_heading_deg: FloatArray, truth: Truth, after_s: float
) -> FloatArray:
    """|track heading − true walking heading| (degrees) for each track step after ``after_s`` (the end of the
    calibration window): the truth is the simulator's route bearing at the true step nearest in time."""
    t_true = np.array([x.t for x in truth.steps])
    h_true = np.array([x.heading_deg for x in truth.steps])
    keep = track_t_s > after_s
    t, h = track_t_s[keep], track_heading_deg[keep]
    j = np.clip(np.searchsorted(t_true, t), 1, t_true.size - 1)
    j = np.where(np.abs(t_true[j - 1] - t) < np.abs(t_true[j] - t), j - 1, j)
    return np.asarray(np.abs(angle_diff_deg(h, h_true[j])), dtype=np.float64)


def sim(_: Path) -> None:
    from navpdr.sim import ATTITUDES, SimConfig
    from navpdr.sim.route import Route
    from navpdr.sim.simulate import simulate

    print("== Simulated walks per attitude (4-leg route, 3 seeds pooled): heading and position error after the "
          "calibration window ==")  # fmt: skip
    print("heading: per PDR step, |track heading − simulator's true walking heading| (degrees, turns included)")
    lat0, lon0 = 35.0, 135.96
    frame = LocalFrame(lat0, lon0)
    route = Route.from_polyline([[0, 0], [0, 150], [120, 150], [120, 40], [240, 40]], frame)
    print(f"{'attitude':<8} {'method':<9} {'steps':>5} {'hdg med deg':>11} {'hdg p95 deg':>11} "
          f"{'p95 err m':>10} {'p95 % path':>10}")  # fmt: skip
    variants: list[tuple[str, str, dict[str, object]]] = [
        ("paper", "paper", {}),
        ("fusion", "fusion", {}),
        ("fusion+gb", "fusion", {"gyro_bias": "gnss"}),  # option: gyro yaw bias vs the GNSS course
    ]
    for att in ATTITUDES:
        for label, m, opts in variants:
            herr: list[FloatArray] = []
            perr: list[float] = []
            pct: list[float] = []
            for seed in range(3):
                cfg = SimConfig(seed=seed, attitude=att, start_latlon=(lat0, lon0))  # type: ignore[arg-type]
                s = simulate(None, cfg, route=route)
                try:
                    r = run(s.walk, PdrConfig(method=m, calibrate_fraction=CAL_FRACTION, options=opts))
                except NavpdrError:
                    continue
                herr.append(heading_errors_deg(r.track.t_s, r.track.heading_deg, s.truth, r.calibration_window_s[1]))
                if r.error_m is not None:
                    perr.append(r.error_m["p95"])
                    if r.reference_path_m:
                        pct.append(100 * r.error_m["p95"] / r.reference_path_m)
            h = np.concatenate(herr) if herr else np.zeros(0)
            hm, hp = (float(np.median(h)), float(np.percentile(h, 95))) if h.size else (math.nan, math.nan)
            pe = np.mean(perr) if perr else math.nan
            pp = np.mean(pct) if pct else math.nan
            print(f"{att:<8} {label:<9} {h.size:>5} {hm:>11.1f} {hp:>11.1f} {pe:>10.1f} {pp:>10.1f}")
    print()


def evalsteps(_: Path, walks_per_map: int = 10) -> None:
    """Robust step count on the simulator's evaluation set (bench/out/evalset-flat, ``python -m bench.evalset``):
    |count − true steps| % per walk, and steps counted during the figure-eight calibration (must be 0)."""
    import json

    from navpdr.sim.truth import read_truth

    base = ROOT / "bench" / "out" / "evalset-flat"
    manifest = base / "manifest.json"
    print(f"== Simulated evaluation set: robust step count vs the simulator's steps (first {walks_per_map} per map) ==")
    if not manifest.is_file():
        print(f"(no {manifest}: run python -m bench.evalset --flat-only)")
        print()
        return
    taken: dict[str, int] = {}
    err: list[float] = []
    waving: list[int] = []
    for w in json.loads(manifest.read_text())["walks"]:
        name = w["walk"].split("/")[0]
        if taken.get(name, 0) >= walks_per_map:
            continue
        taken[name] = taken.get(name, 0) + 1
        walk = read_any(base / w["walk"])[0]
        truth = read_truth(base / w["truth"])
        n = len(truth["steps"])
        res = detect_steps_robust(walk.acc)
        err.append(100.0 * (res.count - n) / n)
        waving.append(int((res.t_s < float(truth["steps"][0]["t"]) - 0.3).sum()))
    e = np.asarray(err)
    print(f"walks {e.size} ({', '.join(f'{k} {v}' for k, v in taken.items())}): |error| {_stats(err)}, "
          f"mean signed {e.mean():+.2f} %; steps before the first true step (figure-eight waving) "
          f"total {sum(waving)}, max {max(waving)} per walk")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--only", default="oxford,outdoor,magcal,ipin,sim,evalsteps", help="comma-separated parts")
    args = ap.parse_args()
    parts = {"oxford": oxford, "outdoor": outdoor, "magcal": magcal, "ipin": ipin, "sim": sim, "evalsteps": evalsteps}
    for name in args.only.split(","):
        parts[name.strip()](args.data)


if __name__ == "__main__":
    main()
