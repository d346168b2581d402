"""Latitude and longitude swapped: does the magnetic field tell a walk's true place from its swapped one?

For every shared real walk with a magnetometer (bjtu 2, ethz 1, shanghai 3, aymdi 1, ipin21 1, ipin2023 28)
this measures the horizontal intensity H (:func:`navpdr.pdr.fieldcheck.horizontal_field`: the radius of the
circle the field traces as the walker turns) and compares it with the World Magnetic Model's at the walk's
place (the median GNSS fix; ipin21, without GNSS, its reference positions) and at the swapped place (lon, lat)
when that is on the globe. ``e = ln(H / H_wmm)`` at the true place is the measurement's error.

The tolerance of :data:`~navpdr.pdr.fieldcheck.H_TOLERANCE` is chosen as ``SAFETY`` × the largest exp|e| over
the determined walks; held out by dataset, each dataset's walks are judged with the tolerance chosen on the
*other* datasets: a correct walk that would warn is a false warning, a swapped walk (GNSS columns exchanged,
judged by the shipped code path :func:`~navpdr.pdr.fieldcheck.place_fit`) that warns is a detection.

Run: ``python -m bench.swapped_latlon [--data ../shared/data] [--json OUT]``; about 1 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from navpdr.pdr import fieldcheck
from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field
from navpdr.readers import read_any
from navpdr.walk import Positions, Walk

ROOT = Path(__file__).resolve().parents[1]
#: Factor over the largest error factor exp|e| of the walks that choose the tolerance.
SAFETY = 1.25


def recordings(data: Path) -> list[tuple[str, Path]]:
    """(dataset, source) of every shared real walk with a magnetometer."""
    w = data / "walks"
    out = [("bjtu", p) for p in sorted((w / "bjtu").glob("*.csv"))]
    out += [("ethz", w / "ethz"), ("aymdi", w / "aymdi" / "data"), ("ipin21", w / "ipin21")]
    out += [("shanghai", p) for p in sorted((w / "shanghai").glob("*.log"))]
    out += [("ipin2023", p) for p in sorted((w / "ipin2023").glob("*.txt"))]
    return out


def swapped(walk: Walk) -> Walk:
    """The walk with the GNSS latitude and longitude columns exchanged (a valid walk only if |lon| <= 90)."""
    g = walk.gnss
    assert g is not None
    return replace(walk, gnss=Positions(g.t_s, g.lon_deg, g.lat_deg, g.acc_m, g.name))


def measure(dataset: str, src: Path) -> dict[str, Any]:
    """One walk's row: H, how it was determined, the WMM at its place and its swapped place."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        walk, _ = read_any(src)
    pos = walk.gnss if walk.gnss is not None and len(walk.gnss) else walk.ref
    row: dict[str, Any] = {"dataset": dataset, "walk": src.name, "gnss": walk.gnss is not None}
    f = fieldcheck.horizontal_field(walk)
    row["field"] = None if f is None else f.to_json()
    if pos is None or f is None:
        return row
    lat, lon = float(np.median(pos.lat_deg)), float(np.median(pos.lon_deg))
    when = walk.start_time or UNDATED_EPOCH
    dec, inc, f_ut, h = wmm_field(lat, lon, when)
    row.update(lat=lat, lon=lon, wmm_h_ut=h, wmm_dip_deg=inc, wmm_f_ut=f_ut, wmm_decl_deg=dec)
    row.update(e=math.log(f.h_ut / h), circle_dip_deg=math.degrees(math.atan2(f.vertical_ut, f.h_ut)))
    row.update(other_signals(walk))
    if abs(lon) <= 90.0:
        dec_s, inc_s, f_s, h_s = wmm_field(lon, lat, when)
        row.update(swapped_h_ut=h_s, swapped_dip_deg=inc_s, swapped_f_ut=f_s, swapped_decl_deg=dec_s)
        row.update(e_swapped=math.log(f.h_ut / h_s))
        if walk.gnss is not None:
            for tag, w in (("correct", walk), ("swapped", swapped(walk))):
                fit = fieldcheck.place_fit(w)
                row[f"warns_{tag}"] = bool(fit is not None and fit.swapped)
    return row


def other_signals(walk: Walk) -> dict[str, float]:
    """The signals left unused: an unconstrained sphere fit's radius and median dip (degrees, positive down),
    and the dip of the circle fit's own vertical part (:attr:`~navpdr.pdr.fieldcheck.HorizontalField.vertical_ut`)."""
    from navpdr.errors import NavpdrError
    from navpdr.pdr.attitude import gravity_up
    from navpdr.pdr.calibration import fit_sphere
    from navpdr.pdr.magcal import decimate_index

    mag = walk.mag
    assert mag is not None
    idx = decimate_index(mag.t_s, fieldcheck.FIT_RATE_HZ)
    m, up = mag.xyz[idx], gravity_up(walk.acc, mag.t_s[idx])
    try:
        fit = fit_sphere(m)
    except NavpdrError:
        return {}
    h = m - fit.offset_ut
    dip = np.degrees(np.arcsin(np.clip(-(h * up).sum(axis=1) / np.linalg.norm(h, axis=1), -1.0, 1.0)))
    return {"sphere_f_ut": fit.radius_ut, "sphere_dip_deg": float(np.median(dip))}


def tolerance(rows: list[dict[str, Any]]) -> float:
    """SAFETY × the largest exp|e| over the determined rows."""
    es = [abs(r["e"]) for r in rows if "e" in r and r["field"]["determined"]]
    return SAFETY * math.exp(max(es))


def judge(row: dict[str, Any], tol: float) -> tuple[bool, bool]:
    """(correct walk warns, swapped walk warns) under tolerance ``tol`` (the rule of fieldcheck.place_fit)."""
    lim = math.log(tol)
    e, es = row["e"], row["e_swapped"]
    return abs(e) > lim >= abs(es), abs(es) > lim >= abs(e)


def report(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Print the per-walk table and the held-out summary; return the summary."""
    print(f"{'dataset':9} {'walk':40} {'H µT':>6} {'±':>4} {'bins':>4} {'gyro':>5} {'det':>3} {'WMM H':>6} "
          f"{'e':>6} {'swap H':>6} {'e_sw':>6} {'dip':>5} {'dip_sw':>6} warns(c/s)")  # fmt: skip
    for r in rows:
        f = r["field"]
        if f is None:
            print(f"{r['dataset']:9} {r['walk'][:40]:40} (no magnetometer fit)")
            continue
        sw = f"{r['swapped_h_ut']:6.1f} {r['e_swapped']:6.2f}" if "e_swapped" in r else f"{'-':>6} {'-':>6}"
        dips = f"{r.get('wmm_dip_deg', math.nan):5.1f} {r.get('swapped_dip_deg', math.nan):6.1f}"
        warns = f"{r['warns_correct']}/{r['warns_swapped']}" if "warns_correct" in r else "-"
        print(f"{r['dataset']:9} {r['walk'][:40]:40} {f['h_ut']:6.1f} {f['sigma_ut']:4.1f} {f['heading_bins']:4d} "
              f"{f['gyro_ratio']:5.2f} {'yes' if f['determined'] else 'no':>3} {r.get('wmm_h_ut', math.nan):6.1f} "
              f"{r.get('e', math.nan):6.2f} {sw} {dips} {warns}")  # fmt: skip
    datasets = sorted({r["dataset"] for r in rows})
    summary: dict[str, Any] = {"shipped_tolerance": fieldcheck.H_TOLERANCE, "chosen_on_all": tolerance(rows)}
    print(f"\ntolerance chosen on all walks: x{summary['chosen_on_all']:.3f} (shipped x{fieldcheck.H_TOLERANCE})")
    print(f"{'held out':9} {'tolerance':>9} {'determined':>10} {'swappable':>9} {'false warnings':>14} {'detected':>8}")
    held: dict[str, Any] = {}
    for d in datasets:
        tol = tolerance([r for r in rows if r["dataset"] != d])
        mine = [r for r in rows if r["dataset"] == d and r["field"] is not None and "e" in r]
        det = [r for r in mine if r["field"]["determined"]]
        swappable = [r for r in det if "e_swapped" in r and r["gnss"]]
        verdicts = [judge(r, tol) for r in swappable]
        false = sum(c for c, _ in verdicts)
        found = sum(s for _, s in verdicts)
        held[d] = {"tolerance": tol, "walks": len([r for r in rows if r["dataset"] == d]), "determined": len(det),
                   "swappable": len(swappable), "false_warnings": false, "detected": found}  # fmt: skip
        print(f"{d:9} {tol:9.3f} {len(det):>4} of {held[d]['walks']:<3} {len(swappable):>9} {false:>14} "
              f"{found:>4} of {len(swappable)}")  # fmt: skip
    print("\nsignals left unused (determined walks with a swapped place on the globe):")
    print(f"{'dataset':9} {'WMM dip':>7} {'swap dip':>8} {'circle dip':>10} {'sphere dip':>11} {'sphere F':>9} "
          f"{'WMM F':>6} {'decl':>5} {'swap decl':>9}")  # fmt: skip
    for d in datasets:
        sel = [r for r in rows if r["dataset"] == d and "e_swapped" in r and r["field"]["determined"]]
        if not sel:
            continue

        def rng(key: str, sel: list[dict[str, Any]] = sel) -> str:
            v = [r[key] for r in sel if key in r]
            return (
                "-" if not v else f"{min(v):.0f}" if round(min(v)) == round(max(v)) else f"{min(v):.0f}..{max(v):.0f}"
            )

        print(f"{d:9} {rng('wmm_dip_deg'):>7} {rng('swapped_dip_deg'):>8} {rng('circle_dip_deg'):>10} "
              f"{rng('sphere_dip_deg'):>11} {rng('sphere_f_ut'):>9} {rng('wmm_f_ut'):>6} {rng('wmm_decl_deg'):>5} "
              f"{rng('swapped_decl_deg'):>9}")  # fmt: skip
    code = [r for r in rows if "warns_correct" in r]
    summary["held_out"] = held
    summary["shipped"] = {"correct_walks": len(code), "false_warnings": sum(r["warns_correct"] for r in code),
                          "swapped_detected": sum(r["warns_swapped"] for r in code)}  # fmt: skip
    summary["shipped"]["by_dataset"] = {
        d: f"{sum(r['warns_swapped'] for r in code if r['dataset'] == d)} of {sum(r['dataset'] == d for r in code)}"
        for d in datasets
        if any(r["dataset"] == d for r in code)
    }
    s = summary["shipped"]
    print(
        f"\nshipped code ({fieldcheck.H_TOLERANCE}) on the {s['correct_walks']} walks with GNSS and a swapped place "
        f"on the globe: {s['false_warnings']} false warnings, {s['swapped_detected']} swapped walks detected"
        f" ({', '.join(f'{d} {v}' for d, v in s['by_dataset'].items())})"
    )
    return summary


def main(argv: list[str] | None = None) -> None:
    """Measure every walk, print the table and the held-out summary (``--json`` writes both)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    rows = [measure(d, p) for d, p in recordings(args.data)]
    summary = report(rows)
    if args.json is not None:
        args.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
