"""Held-out PDR figures: fusion's defaults chosen by leave-one-dataset-out over the real walks in shared/.

Datasets (every real recording with a position reference): ``bjtu`` (2 walks), ``ethz`` (1), ``shanghai`` (3),
each scored as the p95 error after the calibration window (the first 40 % of walking) against the phone's GNSS,
in % of the GNSS path walked after it; ``ipin2023`` (28 trials), scored as the 75th-percentile error at the
surveyed POSI points (origin = the first POSI, as in ``bench.pdr_compare``) in % of the POSI path; ``ipin21``
(1 indoor walk, no GNSS), its per-step truth over the first 40 % of the walk given as 1-Hz GNSS and the p95
error against that truth after it, in % of the truth's path. Aymdi (a distance and a step count, no positions)
and Oxford (accelerometer only, step counts) have no position reference and are not scored. A dataset's
score is the median over its walks; a walk the setting cannot run counts as 100 %. (Fusion against the paper
method and a plain baseline on the same walks: ``python -m bench.pdr_baseline``.)

For every candidate setting of :data:`GRID` each dataset is scored. Then for each dataset D the setting with
the lowest mean *relative* score over the other datasets is chosen (each dataset's score divided by its best
over the grid, so that a dataset with large errors does not decide alone), and D's score under it is D's
**held-out** figure, beside its in-sample figure (the best setting for D itself) and the shipped default's.
The shipped default should be the setting chosen with all datasets (printed last); the docs say which data
chose it.

Run: ``python -m bench.pdr_lodo [--data ../shared/data] [--jobs 2]``; about 10 min on 2 cores.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from bench.pdr_compare import CAL_FRACTION, OUTDOOR, _ipin_walk
from navpdr.errors import NavpdrError
from navpdr.geo import LocalFrame
from navpdr.pdr import PdrConfig, run
from navpdr.pdr.fusion import DEFAULT_OPTIONS
from navpdr.pdr.run import position_errors, track_error
from navpdr.pdr.step_length import path_length_m
from navpdr.readers import read_any
from navpdr.track import Track
from navpdr.walk import Positions, Walk

ROOT = Path(__file__).resolve().parents[1]
#: Candidate fusion settings: the fusion time constant, and how disturbed the magnetometer may be for a failed
#: heading check to fall back on it (1.0: always). (The yaw-bias rule, "walk" or "none", scored alike on every
#: real walk: its slope is never determined there.)
GRID: dict[str, tuple[Any, ...]] = {"time_constant_s": (15.0, 30.0, 60.0, 120.0), "fallback_max_disturbed": (0.25, 1.0)}
#: Score of a walk the setting cannot run, %.
FAILED_PCT = 100.0
#: Accuracy given to the IPIN 2021 pseudo-GNSS fixes taken from its per-step truth, metres.
PSEUDO_GNSS_ACC_M = 3.0


def settings() -> list[dict[str, Any]]:
    """Every combination of :data:`GRID`."""
    keys = list(GRID)
    return [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*(GRID[k] for k in keys))]


def _dataset(rel: str) -> str:
    return rel.split("/")[0]


def walks(data: Path) -> list[tuple[str, str]]:
    """(dataset, path) of every scored walk."""
    out = [(_dataset(rel) if "/" in rel else rel, str(data / "walks" / rel)) for rel in OUTDOOR]
    out += [("ipin2023", str(p)) for p in sorted((data / "walks" / "ipin2023").glob("*.txt"))]
    if (data / "walks" / "ipin21").is_dir():
        out.append(("ipin21", str(data / "walks" / "ipin21")))
    return out


def _ipin21_walk(walk: Walk) -> tuple[Walk, float]:
    """The IPIN 2021 walk with its per-step truth of the first :data:`CAL_FRACTION` of the walk as 1-Hz GNSS
    (accuracy :data:`PSEUDO_GNSS_ACC_M`), and the time that pseudo-GNSS ends (the end of calibration)."""
    assert walk.ref is not None
    ref = walk.ref
    t1 = float(ref.t_s[0] + CAL_FRACTION * (ref.t_s[-1] - ref.t_s[0]))
    tg = np.arange(float(ref.t_s[0]), t1 + 1e-9, 1.0)
    lat, lon = np.interp(tg, ref.t_s, ref.lat_deg), np.interp(tg, ref.t_s, ref.lon_deg)
    return replace(walk, gnss=Positions(tg, lat, lon, np.full(tg.size, PSEUDO_GNSS_ACC_M), "gnss")), t1


def setup(dataset: str, walk: Walk, opts: dict[str, Any] | None = None) -> tuple[Walk, PdrConfig] | None:
    """(the walk to run, the fusion config) of the protocol for ``dataset`` (module docstring); None when the
    walk has no reference to be scored against."""
    if dataset == "ipin2023":
        if walk.ref is None or len(walk.ref) < 3 or walk.gnss is None:
            return None
        w2, t_p = _ipin_walk(walk)
        return w2, PdrConfig(method="fusion", calibrate_until_s=t_p, options=opts or {})
    if dataset == "ipin21":
        if walk.ref is None or len(walk.ref) < 10:
            return None
        w2, t1 = _ipin21_walk(walk)
        return w2, PdrConfig(method="fusion", calibrate_until_s=t1, options=opts or {})
    return walk, PdrConfig(method="fusion", calibrate_fraction=CAL_FRACTION, options=opts or {})


def score_track(dataset: str, walk: Walk, track: Track, t_until_s: float) -> float:
    """The protocol's error % of ``track`` dead-reckoned on ``walk`` (its reference; calibration ended at
    ``t_until_s``): p75 at the POSI points for IPIN 2023, else p95 against the reference (per-step truth for
    IPIN 2021, GNSS after ``t_until_s`` for the outdoor walks), in % of the reference path."""
    if dataset == "ipin2023":
        assert walk.ref is not None
        ref = walk.ref.window(track.t0_s + 1e-9, math.inf)
        frame: LocalFrame = track.frame
        e, n = frame.to_enu(ref.lat_deg, ref.lon_deg)
        p75 = float(np.percentile(position_errors(track, ref.t_s, e, n), 75))
        path_m = path_length_m(walk.ref)[0]
        return 100.0 * p75 / path_m if path_m > 0 else FAILED_PCT
    err, _, path = track_error(walk, track, t_until_s)
    return FAILED_PCT if err is None or not path else 100.0 * err["p95"] / path


def score_walk(job: tuple[str, str, dict[str, Any]]) -> float:
    """One walk's error % under one setting (see the module docstring)."""
    dataset, path, opts = job
    walk, _ = read_any(Path(path))
    todo = setup(dataset, walk, opts)
    if todo is None:
        return math.nan
    try:
        r = run(*todo)
        return score_track(dataset, walk, r.track, r.calibration_window_s[1])
    except NavpdrError:
        return FAILED_PCT


def dataset_scores(todo: list[tuple[str, str]], pct: list[float], datasets: list[str]) -> dict[str, float]:
    """Median error % per dataset over its walks (walks that have no reference, nan, left out)."""
    out = {}
    for d in datasets:
        vals = [v for (dd, _), v in zip(todo, pct, strict=True) if dd == d and math.isfinite(v)]
        out[d] = statistics.median(vals) if vals else math.nan
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data", help="the shared data folder")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--rescore", action="store_true", help="reuse bench/out/pdr-lodo.json's per-walk scores")
    args = ap.parse_args()
    todo = walks(args.data)
    grid = settings()
    out = ROOT / "bench" / "out" / "pdr-lodo.json"
    if args.rescore:
        pct = json.loads(out.read_text(encoding="utf-8"))["per_walk_pct"]
    else:
        jobs = [(d, p, s) for s in grid for d, p in todo]
        with ProcessPoolExecutor(args.jobs) as ex:
            pct = list(ex.map(score_walk, jobs, chunksize=4))
    datasets = sorted({d for d, _ in todo})
    # score[setting][dataset] = median over the dataset's walks
    score = [dataset_scores(todo, pct[i * len(todo) : (i + 1) * len(todo)], datasets) for i in range(len(grid))]
    name = [", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in s.items()) for s in grid]
    default = next(i for i, s in enumerate(grid) if all(DEFAULT_OPTIONS[k] == v for k, v in s.items()))
    print(f"{'setting':<40} " + " ".join(f"{d:>9}" for d in datasets))
    for i in range(len(grid)):
        mark = " (default)" if i == default else ""
        print(f"{name[i] + mark:<40} " + " ".join(f"{score[i][d]:9.2f}" for d in datasets))
    print("\nleave one dataset out (median error % of path per dataset):")
    print(f"{'held out':<10} {'chosen on the others':<40} {'held-out %':>10} {'in-sample %':>11} {'default %':>9}")
    report = []
    best_of = {d: min(score[i][d] for i in range(len(grid))) for d in datasets}

    def relative(i: int, among: list[str]) -> float:
        return statistics.fmean(score[i][o] / best_of[o] for o in among)

    for d in datasets:
        others = [o for o in datasets if o != d]
        chosen = min(range(len(grid)), key=lambda i: relative(i, others))
        best = min(range(len(grid)), key=lambda i: score[i][d])
        print(f"{d:<10} {name[chosen]:<40} {score[chosen][d]:10.2f} {score[best][d]:11.2f} {score[default][d]:9.2f}")
        report.append({"held_out": d, "chosen": grid[chosen], "held_out_pct": score[chosen][d],
                       "in_sample_pct": score[best][d], "default_pct": score[default][d]})  # fmt: skip
    overall = min(range(len(grid)), key=lambda i: relative(i, datasets))
    print(f"\nchosen on all datasets: {name[overall]}; shipped default: {name[default]}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"grid": grid, "score": score, "lodo": report, "overall": grid[overall],
                               "per_walk_pct": pct}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
