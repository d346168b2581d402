"""The fixed evaluation set: simulated ~1 km walks on every shipped map, GNSS lost after 60 s.

    python -m bench.evalset                  # 100 walks x 3 maps, mixed attitudes -> bench/out/evalset/
    python -m bench.evalset --flat-only      # the same routes and gaits, phone flat -> bench/out/evalset-flat/
    python -m bench.evalset --walks 5        # a quick subset (the first 5 of each map: identical files)
    python -m bench.evalset --flat-only --step-law 0.798,0   # same seeds, step length independent of cadence
                                             # -> bench/out/evalset-flat-step0.798_0/
    python -m bench.evalset --flat-only --pauses-elsewhere 3  # also 3 pauses per km away from intersections
                                             # -> bench/out/evalset-flat-else3/
    python -m bench.evalset --stress         # the mixed set's routes, walkers drawn outside the defaults
                                             # -> bench/out/evalset-stress/ (see docs/stress-set.md)

Walk i of map m uses seed ``SEED_BASE[m] + i`` and, in the mixed set, attitude ATTITUDES[i % 3] (flat, tilted,
pocket), so the set is fixed and regenerates byte for byte. Each walk is ``<map>/<map>-NNN.csv`` plus
``<map>-NNN.truth.json``; ``manifest.json`` lists every file with its SHA-256, and the printed manifest hash
(SHA-256 of manifest.json) identifies the whole set. ``--step-law L0,L1`` sets the simulated walkers' step
length L0 + L1 · cadence (``SimConfig.step_l0_m``, ``step_l1_m_per_hz``; default 0.33, 0.26, a gait slope of
0.326 per Hz; 0.798, 0 keeps the mean step and removes the slope). ``--pauses-elsewhere R`` adds R pauses per
km at random points of the route (``SimConfig.pause_elsewhere_per_km``; default 0: the simulated walkers
stop only just before intersections, which the matcher's pause cue assumes of most pauses).
``--stress``: the mixed set's seeds (so its routes, attitudes and pause points) with each walker's stress
options drawn per walk from its seed (:func:`stress_options`); the drawn values are in the manifest rows.
``--stress --stress-only turns`` (its own set, not part of ``--stress`` alone: it changes the routes): routes
with out-and-backs and walkers who turn round gradually (:func:`turn_options`); ``--stress-only turnback``:
the same routes with the simulator's default 1–3-step turns, the control.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAPS: dict[str, str] = {
    "kusatsu": "maps/kusatsu.graphml",
    "kyoto-station": "maps/kyoto-station.graphml",
    "hieizan": "maps/hieizan.graphml",
}
SEED_BASE: dict[str, int] = {"kusatsu": 10_000, "kyoto-station": 20_000, "hieizan": 30_000}
ATTITUDE_CYCLE = ("flat", "tilted", "pocket")
GNSS_UNTIL_S = 60.0
LENGTH_M = 1000.0

#: Mixed into each walk's seed for its stress draw (``--stress``): independent of the simulator's own streams.
STRESS_TAG = 0x5354_5253
#: ``--stress``: the mean step length kept while the gait slope L1 is drawn (L0 = this - 1.8 Hz x L1), metres.
STRESS_MEAN_STEP_M = 0.798
#: ``--stress``: share of walks that change posture for a stretch mid-walk.
STRESS_MID_ATTITUDE_SHARE = 0.5

#: ``--stress-only`` groups: which drawn options each keeps (the others stay at their defaults).
STRESS_GROUPS: dict[str, tuple[str, ...]] = {
    "gyro": ("gyro_bias_dps", "gyro_scale_error"),
    "handling": ("calibration_declared", "calibration_s", "handling_start_s", "handling_end_s"),
    "gait": ("step_l0_m", "step_l1_m_per_hz"),
    "gnss": ("gnss_lag_s", "gnss_smoothing_s"),
    "mag": ("mag_disturbance_scale",),
    "posture": ("attitude_mid", "attitude_mid_span"),
    "turns": ("turn_round_steps", "turn_round_step_m", "turn_back_prob"),
    "turnback": ("turn_back_prob",),
}
#: Groups left out of ``--stress`` without ``--stress-only`` (they change the routes: their own sets).
STRESS_OWN_SETS = ("turns", "turnback")
#: Mixed into each walk's seed for its turn draw (``turns``): a stream of its own, so no other draw shifts.
TURNS_TAG = 0x5455_524E
#: ``turns``: the walker's pace of turning round, steps per 180°, drawn per walk (docs/stress-set.md).
TURN_ROUND_STEPS = (4.0, 15.0)
#: ``turns``, ``turnback``: chance of an out-and-back at each node the random route passes.
TURN_BACK_PROB = 0.05

_NET: dict[str, Any] = {}


def stress_options(seed: int, attitude: str) -> dict[str, Any]:
    """The ``SimConfig`` stress options of the walk with ``seed`` (deterministic), outside today's defaults:
    a gyro bias U(−0.5, 0.5) °/s per axis; an undeclared figure-eight of U(6, 15) s; taking the phone out of a
    pocket (U(2, 5) s) before it and putting it away (U(2, 5) s) after the walk; a gait slope L1 U(−0.2, 0.4)
    m/Hz at a mean step of :data:`STRESS_MEAN_STEP_M`; GNSS fixes U(0.5, 2) s late and low-passed over U(5, 20)
    s; magnetic disturbances × 3; and in :data:`STRESS_MID_ATTITUDE_SHARE` of the walks another posture than
    ``attitude`` for U(15, 30) % of the walking time, starting U(20, 55) % of the way; a gyro scale error
    U(−0.04, 0.04) per axis (drawn last, so the earlier draws are those of the set without it)."""
    rng = np.random.default_rng([seed, STRESS_TAG])
    l1 = round(float(rng.uniform(-0.2, 0.4)), 3)
    opts: dict[str, Any] = {
        "gyro_bias_dps": tuple(round(float(v), 3) for v in rng.uniform(-0.5, 0.5, 3)),
        "calibration_declared": False,
        "calibration_s": round(float(rng.uniform(6.0, 15.0)), 2),
        "handling_start_s": round(float(rng.uniform(2.0, 5.0)), 2),
        "handling_end_s": round(float(rng.uniform(2.0, 5.0)), 2),
        "step_l0_m": round(STRESS_MEAN_STEP_M - 1.8 * l1, 4),
        "step_l1_m_per_hz": l1,
        "gnss_lag_s": round(float(rng.uniform(0.5, 2.0)), 2),
        "gnss_smoothing_s": round(float(rng.uniform(5.0, 20.0)), 2),
        "mag_disturbance_scale": 3.0,
    }
    mid_on = rng.random() < STRESS_MID_ATTITUDE_SHARE
    other = [a for a in ATTITUDE_CYCLE if a != attitude]
    mid = other[int(rng.integers(len(other)))]
    start = float(rng.uniform(0.2, 0.55))
    span = (round(start, 3), round(start + float(rng.uniform(0.15, 0.3)), 3))
    if mid_on:
        opts["attitude_mid"] = mid
        opts["attitude_mid_span"] = span
    opts["gyro_scale_error"] = tuple(round(float(v), 4) for v in rng.uniform(-0.04, 0.04, 3))
    return opts


def turn_options(seed: int) -> dict[str, Any]:
    """The ``turns`` group's options of the walk with ``seed`` (deterministic, from its own stream): a pace of
    U(:data:`TURN_ROUND_STEPS`) steps per 180° of turning round, short steps U(0.25, 0.45) m while turning,
    and out-and-backs with chance :data:`TURN_BACK_PROB` per node."""
    rng = np.random.default_rng([seed, TURNS_TAG])
    pace = round(float(rng.uniform(*TURN_ROUND_STEPS)), 2)
    step = round(float(rng.uniform(0.25, 0.45)), 3)
    return {"turn_round_steps": (pace, pace), "turn_round_step_m": (step, step), "turn_back_prob": TURN_BACK_PROB}


def first_walks_per_map(manifest: dict[str, Any], walks: int | None = None, skip: int = 0) -> list[dict[str, Any]]:
    """The rows of ``manifest["walks"]`` (as :func:`main` writes them), in their order, that are walks
    ``skip`` .. ``skip + walks − 1`` of their map (all from ``skip`` when ``walks`` is None)."""
    seen: dict[str, int] = {}
    out = []
    for row in manifest["walks"]:
        m = row["walk"].split("/")[0]
        k = seen[m] = seen.get(m, 0) + 1
        if k > skip and (walks is None or k <= skip + walks):
            out.append(row)
    return out


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _one(job: tuple[str, int, bool, str, float, float, tuple[float, float], float, str]) -> dict[str, Any]:
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import DisturbanceField, SimConfig, simulate
    from navpdr.walk import write_walk

    name, i, flat_only, out_dir, length_m, rate_hz, (l0, l1), elsewhere, stress = job
    if name not in _NET:  # one network and disturbance field per map and worker process
        net = WalkNetwork.load(ROOT / MAPS[name])
        _NET[name] = (net, DisturbanceField.for_network(net))
    net, field = _NET[name]
    attitude = "flat" if flat_only else ATTITUDE_CYCLE[i % len(ATTITUDE_CYCLE)]
    seed = SEED_BASE[name] + i
    extra: dict[str, Any] = {"step_l0_m": l0, "step_l1_m_per_hz": l1}
    if stress:  # "all" or the --stress-only groups
        extra = stress_options(seed, attitude)
        if any(g in STRESS_OWN_SETS for g in stress.split(",")):
            extra.update(turn_options(seed))
        if stress != "all":
            keep = {k for g in stress.split(",") for k in STRESS_GROUPS[g]}
            extra = {k: v for k, v in extra.items() if k in keep}
    cfg = SimConfig(seed=seed, length_m=length_m, attitude=attitude,  # type: ignore[arg-type]
                    gnss_until_s=GNSS_UNTIL_S, rate_hz=rate_hz, pause_elsewhere_per_km=elsewhere, **extra)  # fmt: skip
    res = simulate(net, cfg, field=field, map_name=MAPS[name])
    d = Path(out_dir) / name
    stem = f"{name}-{i:03d}"
    write_walk(res.walk, d / f"{stem}.csv")
    res.truth.write(d / f"{stem}.truth.json")
    t = res.truth
    row = {
        "map": MAPS[name],
        "walk": f"{name}/{stem}.csv",
        "truth": f"{name}/{stem}.truth.json",
        "seed": cfg.seed,
        "attitude": attitude,
        "length_m": round(t.length_m, 3),
        "duration_s": round(res.walk.duration_s, 3),
        "steps": len(t.steps),
        "decisions": len(t.decisions),
        "turns": sum(x.turn != "straight" for x in t.decisions),
        "walk_sha256": _sha256(d / f"{stem}.csv"),
        "truth_sha256": _sha256(d / f"{stem}.truth.json"),
    }
    if stress:  # only then: the other sets' rows keep their keys
        row["stress"] = {k: list(v) if isinstance(v, tuple) else v for k, v in extra.items()}
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="output folder (default bench/out/evalset[-flat])")
    ap.add_argument("--walks", type=int, default=100, help="walks per map (default 100)")
    ap.add_argument("--maps", default=",".join(MAPS), help="comma-separated map names")
    ap.add_argument("--flat-only", action="store_true", help="every walk with the phone flat (same routes)")
    ap.add_argument("--length", type=float, default=LENGTH_M, help="route length, metres (default 1000)")
    ap.add_argument("--rate", type=float, default=50.0, help="sensor rate, Hz (default 50)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--step-law", default=None, help="L0,L1: step length L0 + L1 * cadence metres (default 0.33,0.26)")
    ap.add_argument(
        "--pauses-elsewhere", type=float, default=0.0, help="pauses per km away from intersections (default 0)"
    )
    ap.add_argument("--stress", action="store_true", help="walkers drawn outside the defaults (docs/stress-set.md)")
    ap.add_argument(
        "--stress-only",
        default=None,
        help=f"with --stress: keep only these groups of the draws ({', '.join(STRESS_GROUPS)}), comma-separated",
    )
    a = ap.parse_args(argv)
    groups = [g.strip() for g in a.stress_only.split(",") if g.strip()] if a.stress_only else []
    if groups and (not a.stress or any(g not in STRESS_GROUPS for g in groups)):
        print(f"evalset: --stress-only wants --stress and groups from {', '.join(STRESS_GROUPS)}", file=sys.stderr)
        return 2
    stress = ",".join(groups) if groups else ("all" if a.stress else "")
    if a.stress and (a.flat_only or a.step_law or a.pauses_elsewhere):
        print("evalset: --stress draws its own attitudes and gaits; drop --flat-only, --step-law, --pauses-elsewhere",
              file=sys.stderr)  # fmt: skip
        return 2
    from navpdr.errors import ConfigError
    from navpdr.sim import SimConfig

    default_law = (SimConfig.step_l0_m, SimConfig.step_l1_m_per_hz)
    try:
        law = tuple(float(v) for v in a.step_law.split(",")) if a.step_law else default_law
        if len(law) != 2:
            raise ValueError
        SimConfig(step_l0_m=law[0], step_l1_m_per_hz=law[1])
    except ValueError:
        print(f"evalset: --step-law wants two numbers L0,L1 (m, m per Hz), got {a.step_law!r}", file=sys.stderr)
        return 2
    except ConfigError as exc:
        print(f"evalset: --step-law: {exc}", file=sys.stderr)
        return 2
    try:
        SimConfig(pause_elsewhere_per_km=a.pauses_elsewhere)
    except ConfigError as exc:
        print(f"evalset: --pauses-elsewhere: {exc}", file=sys.stderr)
        return 2
    names = [m.strip() for m in a.maps.split(",") if m.strip()]
    for m in names:
        if m not in MAPS:
            print(f"evalset: unknown map {m!r}; choose from {', '.join(MAPS)}", file=sys.stderr)
            return 2
        if not (ROOT / MAPS[m]).exists():
            print(f"evalset: {MAPS[m]} is missing; build it with `navpdr map build`", file=sys.stderr)
            return 2
    suffix = ("" if law == default_law else f"-step{law[0]:g}_{law[1]:g}") + (
        f"-else{a.pauses_elsewhere:g}" if a.pauses_elsewhere else ""
    )
    base = (
        ("evalset-stress" + "".join(f"-{g}" for g in groups))
        if a.stress
        else ("evalset-flat" if a.flat_only else "evalset")
    )
    out = a.out or ROOT / "bench" / "out" / (base + suffix)
    for m in names:
        (out / m).mkdir(parents=True, exist_ok=True)
    jobs = [
        (m, i, a.flat_only, str(out), a.length, a.rate, law, a.pauses_elsewhere, stress)
        for m in names
        for i in range(a.walks)
    ]
    t0 = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            rows = list(ex.map(_one, jobs, chunksize=4))
    else:
        rows = [_one(j) for j in jobs]
    elapsed = time.perf_counter() - t0
    manifest = {
        "schema": "navpdr-evalset/1",
        "generator": "python -m bench.evalset"
        + (" --flat-only" if a.flat_only else "")
        + (" --stress" if a.stress else "")
        + (f" --stress-only {','.join(groups)}" if groups else "")
        + (f" --step-law {law[0]:g},{law[1]:g}" if law != default_law else "")
        + (f" --pauses-elsewhere {a.pauses_elsewhere:g}" if a.pauses_elsewhere else ""),
        "gnss_until_s": GNSS_UNTIL_S,
        "length_m": a.length,
        "rate_hz": a.rate,
        "step_law_m": list(law),
        "walks": rows,
    }
    if a.pauses_elsewhere:  # only then: the default manifest keeps its keys
        manifest["pauses_elsewhere_per_km"] = a.pauses_elsewhere
    if a.stress:
        manifest["stress"] = stress
        del manifest["step_law_m"]  # drawn per walk: in each row's "stress"
    text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    (out / "manifest.json").write_text(text, encoding="utf-8")
    digest = hashlib.sha256(text.encode()).hexdigest()
    print(f"evalset   {out}  ({len(rows)} walks, {elapsed:.1f} s with {a.jobs} job(s))")
    print(f"{'map':<14} {'walks':>5} {'km':>6} {'steps':>7} {'h':>5} {'decisions':>9} {'turns':>6}  attitudes")
    for m in names:
        r = [x for x in rows if x["map"] == MAPS[m]]
        att = {k: sum(x["attitude"] == k for x in r) for k in ATTITUDE_CYCLE}
        print(
            f"{m:<14} {len(r):>5} {sum(x['length_m'] for x in r) / 1000:>6.1f} {sum(x['steps'] for x in r):>7} "
            f"{sum(x['duration_s'] for x in r) / 3600:>5.1f} {sum(x['decisions'] for x in r):>9} "
            f"{sum(x['turns'] for x in r):>6}  " + " ".join(f"{k}={v}" for k, v in att.items() if v)
        )
    print(f"manifest  {out / 'manifest.json'}  sha256 {digest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
