"""Simulated vs real walks, side by side: accelerometer |A| statistics and the paper PDR's errors.

    python -m bench.sim_vs_real            # real outdoor walks in ../shared/data/walks vs simulated ones
    python -m bench.sim_vs_real --sims 4   # simulated walks per real walk (default 3)

Real: the outdoor walks with GNSS (bjtu x2, ethz, shanghai x3), read with navpdr.readers.read_any.
Simulated: for each real walk, ``--sims`` walks on maps/kusatsu.graphml of the same walked distance (the real
walk's detected steps x learned step length), phone flat, GNSS on throughout (no outage, as in the real
walks), the default 10 s figure-eight before walking; plus one per real walk without the figure-eight
(``sim0``: the sphere is then fitted on walking data, as it must be on the real walks).
3. |A| statistics by attitude: Oxford step-counter recordings held in hand and in trouser pockets vs
   simulated flat, tilted and pocket walks, with the paper step detector's count error on each.

1. |A| while walking (the walking span of navpdr.pdr.steps.walking_span), on the signal resampled to 50 Hz:
   mean, std, 1st/99th percentile, and the study's per-step extrema (the highest |A| between an upward and
   the next downward crossing of the mean, the lowest between a downward and the next upward one): mean and
   σ of maxima and minima, at 50 Hz and block-averaged to 10 Hz (the study's and the detector's rate); and
   the median gyroscope magnitude (rad/s) over the same span.
2. The paper PDR (``navpdr.pdr.run`` with the default PdrConfig: calibrate on the first half of the walking
   time, error against GNSS after it). Real walks: error vs their GNSS. Simulated: the same against their
   simulated GNSS (ref rows dropped so both are scored the same way) and, beside it, against the exact truth;
   the sphere fit uses the figure-eight window the walk's metadata names (``mag_calibration_s``), the study's
   procedure (the real walks have no figure-eight and are fitted on the calibration window).
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import itertools
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "walks"
REAL = [
    "bjtu/2022-04-08_15-47-51.csv", "bjtu/2022-04-08_16-05-16.csv", "ethz",
    "shanghai/2017_4_13_test_ZTE_halfcirlce.log", "shanghai/2017_4_28_1.log", "shanghai/2017_4_28_3.log",
]  # fmt: skip


OXFORD = [
    f"Pixel_Jamie_Hard_{k}"
    for k in ("InHand_1", "InHand_2", "InHand_3", "FrontPocket_1", "FrontPocket_2", "BackPocket_1", "BackPocket_2")
]


def extrema_stats(a: np.ndarray) -> tuple[float, float, float, float]:
    """(max mean, max σ, min mean, min σ) of the extrema between mean crossings of ``a`` (m/s²)."""
    avg = float(a.mean())
    above = a > avg
    idx = np.flatnonzero(np.diff(above.astype(np.int8))) + 1
    mx: list[float] = []
    mn: list[float] = []
    for i0, i1 in itertools.pairwise(idx):
        seg = a[i0:i1]
        (mx if above[i0] else mn).append(float(seg.max() if above[i0] else seg.min()))
    x, y = np.asarray(mx), np.asarray(mn)
    return float(x.mean()), float(x.std()), float(y.mean()), float(y.std())


def acc_stats(walk: Any) -> dict[str, float]:
    """|A| statistics over the walking span of ``walk`` (see the module docstring)."""
    from navpdr.pdr.steps import walking_span

    t, a = walk.acc.t_s, walk.acc.norm
    span = walking_span(t, a)
    if span is None:
        return {}
    tt = np.arange(span[0], span[1], 0.02)
    a50 = np.interp(tt, t, a)
    n10 = a50.size // 5
    a10 = a50[: n10 * 5].reshape(n10, 5).mean(axis=1)
    x50, x10 = extrema_stats(a50), extrema_stats(a10)
    gyro = math.nan
    if walk.gyro is not None and len(walk.gyro):
        gyro = float(np.median(walk.gyro.window(span[0], span[1]).norm))
    return {
        "gyro": gyro,
        "walk_s": float(span[1] - span[0]), "mean": float(a50.mean()), "std": float(a50.std()),
        "p1": float(np.percentile(a50, 1)), "p99": float(np.percentile(a50, 99)),
        "max50": x50[0], "max50_sd": x50[1], "min50": x50[2], "min50_sd": x50[3],
        "max10": x10[0], "max10_sd": x10[1], "min10": x10[2], "min10_sd": x10[3],
    }  # fmt: skip


def pdr_errors(walk: Any, mag_window: tuple[float, float] | None = None) -> dict[str, Any]:
    """Paper PDR errors (metres) of ``walk`` with the default config (and an optional sphere-fit window)."""
    from navpdr.errors import NavpdrError
    from navpdr.pdr import PdrConfig, run

    try:
        r = run(walk, PdrConfig(method="paper", mag_window_s=mag_window) if mag_window else PdrConfig(method="paper"))
    except NavpdrError as exc:
        return {"error": str(exc)}
    e = r.error_m or {}
    return {
        "steps": len(r.steps), "W": r.step_length.step_length_m, "dist": len(r.steps) * r.step_length.step_length_m,
        "pdr_m": r.track.distance_m, "p50": e.get("p50", math.nan), "p95": e.get("p95", math.nan),
        "final": e.get("final", math.nan), "ref": r.reference,
        "truth": None if walk.ref_steps_t_s is None else int(walk.ref_steps_t_s.size),
    }  # fmt: skip


def _step_error(walk: Any) -> float:
    """The paper step detector's count error in % against the walk's ref_step rows (nan when it fails)."""
    from navpdr.errors import NavpdrError
    from navpdr.pdr import count_steps

    try:
        r = count_steps(walk)
    except NavpdrError:
        return math.nan
    return math.nan if r.error_pct is None else float(r.error_pct)


def _acc_row(label: str, s: dict[str, float]) -> str:
    return (
        f"{label:<44} {s['walk_s']:>6.0f} {s['mean']:>6.2f} {s['std']:>5.2f} {s['p1']:>5.1f} {s['p99']:>5.1f}  "
        f"{s['max50']:>5.2f}±{s['max50_sd']:<5.2f} {s['min50']:>5.2f}±{s['min50_sd']:<5.2f}  "
        f"{s['max10']:>5.2f}±{s['max10_sd']:<5.2f} {s['min10']:>5.2f}±{s['min10_sd']:<5.2f}  {_fmt(s['gyro'])}"
    )


def _fmt(v: Any, d: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{d}f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sims", type=int, default=3, help="simulated walks per real walk")
    ap.add_argument("--map", default=str(ROOT / "maps" / "kusatsu.graphml"))
    a = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"sim_vs_real: {SHARED} is absent (the real walks ship beside the repo as ../shared)", file=sys.stderr)
        return 2
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.readers import read_any
    from navpdr.sim import DisturbanceField, SimConfig, simulate

    net = WalkNetwork.load(a.map)
    field = DisturbanceField.for_network(net)
    rows: list[tuple[str, str, dict[str, float], dict[str, Any], dict[str, Any] | None]] = []
    for k, rel in enumerate(REAL):
        paths = glob.glob(str(SHARED / rel))
        if not paths:
            continue
        walk, _ = read_any(paths[0])
        st, pe = acc_stats(walk), pdr_errors(walk)
        rows.append(("real", rel, st, pe, None))
        dist = float(pe.get("dist", 200.0)) if "error" not in pe else 200.0
        for j in range(a.sims):
            cfg = SimConfig(seed=1000 * k + j, length_m=max(50.0, dist), attitude="flat")
            res = simulate(net, cfg, field=field)
            w = res.walk
            lo, _, hi = w.meta["mag_calibration_s"].partition(":")
            no_ref = dataclasses.replace(w, ref=None)
            ps_g = pdr_errors(no_ref, (float(lo), float(hi)))
            ps_t = pdr_errors(w, (float(lo), float(hi)))
            rows.append(("sim", f"  seed {cfg.seed} ({cfg.length_m:.0f} m)", acc_stats(w), ps_g, ps_t))
        # one more without the figure-eight: the sphere is fitted on walking data, as on the real walks
        cfg = SimConfig(seed=1000 * k + 99, length_m=max(50.0, dist), attitude="flat", calibration_s=0.0)
        w = simulate(net, cfg, field=field).walk
        rows.append(("sim0", f"  seed {cfg.seed} no figure-eight", acc_stats(w),
                     pdr_errors(dataclasses.replace(w, ref=None)), pdr_errors(w)))  # fmt: skip

    print(
        "1. |A| while walking (m/s²): 50 Hz mean, std, p1/p99; per-step extrema mean±σ at 50 Hz and at 10 Hz;"
        " median |gyro| rad/s"
    )
    print(f"{'walk':<44} {'walk s':>6} {'mean':>6} {'std':>5} {'p1':>5} {'p99':>5}  {'max 50Hz':>11} "
          f"{'min 50Hz':>11}  {'max 10Hz':>11} {'min 10Hz':>11}  gyro")  # fmt: skip
    for kind, name, s, _, _ in rows:
        if not s:
            continue
        label = f"{kind} {name}" if kind == "real" else name
        print(_acc_row(label, s))
    print()
    print("2. Paper PDR (default PdrConfig), error in metres after the calibration window")
    print(f"{'walk':<44} {'steps':>5} {'truth':>5} {'W m':>5} {'PDR m':>6}  {'p50':>6} {'p95':>6} {'final':>6}  vs     "
          f"{'p50 tr':>6} {'p95 tr':>6}")  # fmt: skip
    for kind, name, _, p, pt in rows:
        label = f"{kind} {name}" if kind == "real" else name
        if "error" in p:
            print(f"{label:<44} failed: {p['error']}")
            continue
        extra = "" if pt is None or "error" in pt else f"{_fmt(pt['p50'], 1):>6} {_fmt(pt['p95'], 1):>6}"
        print(
            f"{label:<44} {p['steps']:>5} {p['truth'] or '-':>5} {p['W']:>5.2f} {p['pdr_m']:>6.0f}  "
            f"{_fmt(p['p50'], 1):>6} {_fmt(p['p95'], 1):>6} {_fmt(p['final'], 1):>6}  {p['ref']:<6} {extra}"
        )
    print()
    print("3. |A| by attitude: Oxford step-counter recordings (Pixel, one walker, hard floor) vs simulated walks;")
    print("   last column: the paper step detector's count error vs the true steps (navpdr.pdr.count_steps), %")
    oxford = SHARED / "oxford" / "optimisation"
    att_rows: list[tuple[str, dict[str, float], float]] = []
    for name in OXFORD:
        if (oxford / name).is_dir():
            w = read_any(oxford / name)[0]
            att_rows.append((f"real oxford {name}", acc_stats(w), _step_error(w)))
    for att in ("flat", "tilted", "pocket"):
        for j in range(a.sims):
            cfg = SimConfig(seed=7000 + j, length_m=200.0, attitude=att)  # type: ignore[arg-type]
            w = simulate(net, cfg, field=field).walk
            att_rows.append((f"  sim {att} seed {cfg.seed}", acc_stats(w), _step_error(w)))
    for label, s, err in att_rows:
        if s:
            print(f"{_acc_row(label, s)}  {_fmt(err, 1):>6}")
    print()
    for kind in ("real", "sim", "sim0"):
        ss = [s for k, _, s, _, _ in rows if k == kind and s]
        pp = [p for k, _, _, p, _ in rows if k == kind and "error" not in p]
        if not ss:
            continue

        def med(key: str, xs: list[dict[str, Any]]) -> float:
            return float(np.median([x[key] for x in xs]))

        print(f"median {kind:<5} |A| mean {med('mean', ss):.2f} std {med('std', ss):.2f} max10 {med('max10', ss):.2f} "
              f"min10 {med('min10', ss):.2f}   PDR p50 {med('p50', pp):.1f} m, p95 {med('p95', pp):.1f} m "
              f"(vs GNSS, {len(pp)} walks)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
