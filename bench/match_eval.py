"""Map matching on the simulator's fixed evaluation set: per map, correct edge/street share, turn-decision
precision/recall, matched vs raw PDR position error, matcher throughput.

    python -m bench.evalset --flat-only          # once: writes bench/out/evalset-flat/ (100 walks x 3 maps)
    python -m bench.match_eval                   # PDR + matcher as `navpdr match` runs them, every walk
    python -m bench.match_eval --pdr paper       # the study's PDR behind the matcher
    python -m bench.match_eval --pdr fusion:step_model=auto   # a PDR method with options
    python -m bench.match_eval --pdr synthetic   # the matcher alone: truth steps + injected PDR errors
    python -m bench.match_eval --walks 10 --maps kusatsu --jobs 2 --config n_particles=1000
    python -m bench.match_eval --track-start calibration_end   # the PDR track from the calibration end
    python -m bench.match_eval --seeds 5 --jobs 2  # every walk with 5 filter seeds: pooled, and each seed's p95
    python -m bench.match_eval --oracle scale      # what knowing each walk's true step scale would give
    python -m bench.match_eval --oracle length     # ... and every step's true length
    python -m bench.match_eval --oracle calibrated:0.01   # a PDR step length calibrated to 1 %, the matcher told so

Each walk: ``navpdr.pdr.run`` (default: :func:`navpdr.matching.match.matching_pdr_config`, the fusion
method with one step length per walk) -> ``match_track`` with the walk's GNSS (good
only for the first 60 s) -> scored against its truth JSON with :func:`navpdr.matching.score.score_many`.
Two tables: the whole walk (every matched step) and the part after GNSS is lost (steps and decisions at
t >= the truth's ``gnss_until_s``, as ``navpdr score --since``). Walks where the PDR or the matcher fails
count as failures (listed, and excluded from the pooled figures).
As ``navpdr match`` (:func:`navpdr.matching.match.match_walk`), a walk whose PDR heading check failed is matched
with the widened heading prior (:func:`navpdr.matching.confidence.widen_for_pdr`), and every walk's match gets
its confidence and warnings (:func:`navpdr.matching.confidence.assess`): in the per-walk rows (``confidence``,
``warnings``, ``widened``), and under each map's rows how many walks below :data:`LOW_EDGE_SHARE` on the right
edge carry a warning (and how many above it do).
``--pdr synthetic`` replaces the PDR by the truth's steps with injected errors (see :func:`synthetic_track`):
the matcher's own figures, independent of the PDR's quality. One filter seed's p95 on a map can be luck
(kusatsu's ranged 3.6–6.0 m over 5 seeds), so ``--seeds N`` matches every walk N times, pools all runs in
the tables and prints each seed's p95 with their mean, sd and range. The JSON report goes to
bench/out/match_eval-<pdr>.json (``-oracle-NAME`` appended with ``--oracle NAME``, the set's folder name
for a set other than evalset-flat, and ``-config-`` with the first 8 hex digits of the overrides' SHA-1 for
``--config``, whose text the report keeps).
Under each map's whole-walk row: how far the step scale the matcher found (the median of its per-step scales)
is from the walk's true one (true distance / PDR distance, :func:`true_scale_track`), and how far the PDR's own
is from 1. ``--oracle scale`` measures how much of the error is the step scale: each walk's PDR track is rescaled to its
true distance and the matcher's scale is held at 1 (:data:`ORACLE_SCALE_CONFIG`), so what error remains comes
from elsewhere (the start, the PDR's missed and extra steps, the gait slope's per-step term, the headings);
``--oracle length`` gives every PDR step the distance the true walker covered in it (gait model off), so what
remains is the headings', the start's and the matcher's own. ``--oracle calibrated:SD`` is a PDR whose step
length is off by a relative N(0, SD) per walk (a better calibration than the GNSS minute's positions give) and
a matcher whose scale prior is N(1, SD), its usual drift kept. ``--config`` overrides the oracle's settings.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: ``--seeds N`` runs filter seeds seed, seed + SEED_STRIDE, …: apart from the re-runs' seeds (seed + run).
SEED_STRIDE = 1000
_NET: dict[str, Any] = {}


def synthetic_track(truth: dict[str, Any], gnss_until_s: float, seed: int) -> Any:
    """A PDR track made from the truth's steps with the errors the matcher must model, for measuring the matcher
    alone: one step-length scale error U(−20 %, +20 %) per walk, a heading bias starting U(−20°, 20°) and
    drifting (random walk 0.15°/step, kept within ±20°), 5° of per-step heading noise, 4 % per-step length
    noise, and a start 0–5 m off the true position (reported accuracy 5 m) at the last step before GNSS loss."""
    from navpdr.geo import LocalFrame
    from navpdr.track import Track

    rng = np.random.default_rng(seed)
    st = truth["steps"]
    t = np.array([s["t"] for s in st])
    k0 = int(np.searchsorted(t, gnss_until_s))
    e = np.array([s["e"] for s in st])
    n = np.array([s["n"] for s in st])
    steps = st[k0 + 1 :]
    length = np.array([s["length_m"] for s in steps])
    heading = np.array([s["heading_deg"] for s in steps])
    m = len(steps)
    bias = np.clip(rng.uniform(-20, 20) + np.cumsum(rng.normal(0.0, 0.15, m)), -20, 20)
    pdr_len = length * (1.0 + rng.uniform(-0.2, 0.2)) * (1.0 + 0.04 * rng.standard_normal(m))
    pdr_head = heading + bias + rng.normal(0.0, 5.0, m)
    origin = truth["frame_origin"]
    frame0 = LocalFrame(float(origin[0]), float(origin[1]))
    off = rng.normal(0.0, 2.5, 2)
    lat0, lon0 = frame0.to_latlon(e[k0] + off[0], n[k0] + off[1])
    frame = LocalFrame(float(lat0), float(lon0))
    return Track.from_steps(t[k0 + 1 :], pdr_len, pdr_head, frame, float(t[k0]), 5.0)


def _with_lengths(track: Any, step_length_m: Any) -> Any:
    """``track`` with new step lengths (metres): same times, headings, frame and start."""
    from navpdr.track import Track

    return Track.from_steps(
        track.t_s, step_length_m, track.heading_deg, track.frame, track.t0_s, track.start_acc_m, track.info
    )


def true_scale_track(track: Any, truth: dict[str, Any]) -> tuple[Any, float]:
    """``--oracle scale``: the PDR track with every step length multiplied by the walk's true ratio r (the
    truth's distance walked after the track's start time ``t0_s`` up to its last step, divided by the track's
    distance, both metres), and r.
    The step scale the matcher must find is then 1 exactly, up to the PDR's missed and extra steps."""

    t = np.array([s["t"] for s in truth["steps"]])
    length = np.array([s["length_m"] for s in truth["steps"]])
    walked = float(length[(t > track.t0_s) & (t <= track.t_s[-1] + 0.25)].sum())  # 0.25 s: detection lag
    r = walked / track.distance_m
    return _with_lengths(track, track.step_length_m * r), r


def true_length_track(track: Any, truth: dict[str, Any]) -> Any:
    """``--oracle length``: the PDR track with each step's length replaced by the distance (metres) the true
    walker covered between the previous step's time (the track's ``t0_s`` for the first) and its own, the
    truth's arc length being linear within each true step; headings and times are the PDR's."""

    t = np.array([s["t"] for s in truth["steps"]])
    cum = np.cumsum([s["length_m"] for s in truth["steps"]])
    t_from = float(truth.get("walk_start_s", t[0] - 0.6))
    arc = np.interp(np.r_[track.t0_s, track.t_s], np.r_[t_from, t], np.r_[0.0, cum])
    return _with_lengths(track, np.diff(arc))


#: MatchConfig overrides of ``--oracle scale``: the step scale is known (prior N(1, 0)) and does not wander.
ORACLE_SCALE_CONFIG = {"scale_init_sigma": 0.0, "scale_walk": 0.0, "rough_scale": 0.0}
#: ``--oracle length``: besides, no gait slope (each step's length is already the true one).
ORACLE_LENGTH_CONFIG = {**ORACLE_SCALE_CONFIG, "gait_init_sigma": 0.0}


def parse_oracle(text: str) -> tuple[str, float]:
    """``--oracle`` value: "scale", "length" or "calibrated:SD" (0 < SD <= 0.2, a relative step-length error)."""
    name, _, arg = text.partition(":")
    if name in ("scale", "length") and not arg:
        return name, 0.0
    if name == "calibrated":
        try:
            sd = float(arg)
        except ValueError:
            sd = math.nan
        if 0.0 < sd <= 0.2:
            return name, sd
        raise argparse.ArgumentTypeError(f"calibrated:SD needs 0 < SD <= 0.2, got {arg!r}")
    raise argparse.ArgumentTypeError(f"unknown oracle {text!r}: use scale, length or calibrated:SD")


def _oracle_arg(text: str) -> str:
    """argparse type of ``--oracle``: the text, once :func:`parse_oracle` accepts it."""
    parse_oracle(text)
    return text


def calibrated_track(track: Any, truth: dict[str, Any], sd: float, walk_name: str) -> Any:
    """``--oracle calibrated:SD``: the PDR track rescaled to the true distance times (1 + ε), ε ~ N(0, SD) drawn
    once per walk (seeded by ``walk_name``): a PDR whose step length was calibrated to a relative SD, e.g. from a
    better speed source than GNSS positions; the matcher's step-scale prior is then N(1, SD)."""

    scaled, _ = true_scale_track(track, truth)
    eps = float(np.random.default_rng(zlib.crc32(walk_name.encode())).normal(0.0, sd))
    return _with_lengths(scaled, scaled.step_length_m * (1.0 + eps))


def _option(text: str) -> Any:
    """A PDR option value from the command line: bool, int, float or the string itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


#: Stretches of a walk a scored step can lie on (see :func:`_stretches`).
STRETCHES = ("before the first turn", "between turns", "after the last turn", "walk without a turn")
#: Steps with a larger matched error count as "far" in the split by stretch, metres (the issue's p95 target).
FAR_M = 2.5
#: A walk with a smaller share of steps on the right edge counts as badly matched (should carry a warning).
LOW_EDGE_SHARE = 0.8


def _stretches(t_s: np.ndarray, truth: dict[str, Any], since_s: float | None) -> np.ndarray:  # type: ignore[type-arg]
    """For each scored step time ``t_s`` (seconds) the index into :data:`STRETCHES` of where it lies relative
    to the true turns (decisions other than "straight") at or after ``since_s``: where they pin the walk
    along the way, and where nothing does."""
    turns = np.array([float(d["t"]) for d in truth.get("decisions", []) if d["turn"] != "straight"])
    if since_s is not None:
        turns = turns[turns >= since_s]
    if turns.size == 0:
        return np.full(t_s.size, 3, dtype=np.int64)
    return np.where(t_s < turns.min(), 0, np.where(t_s > turns.max(), 2, 1)).astype(np.int64)


def _scored(res_json: dict[str, Any], truth: dict[str, Any], name: str, since_s: float | None) -> dict[str, Any]:
    """Score arrays of one walk (from ``since_s`` seconds on when given) in a picklable dict."""
    from navpdr.matching.score import score_detail

    ws, err, raw, edge_ok, street_ok, counts, t_scored = score_detail(res_json, truth, name, since_s)
    stretch = _stretches(t_scored, truth, since_s)
    return {
        "score": ws.to_json(),
        "stretch": stretch.tolist(),
        "err": err.tolist(),
        "raw": raw.tolist(),
        "edge_ok": edge_ok.tolist(),
        "street_ok": street_ok.tolist(),
        "counts": counts,
    }


def _one(job: tuple[str, str, str, str, str, str, str | None, int, str | None]) -> list[dict[str, Any]]:
    """PDR of one walk once, then the matcher with each of ``n_seeds`` filter seeds (the configured seed plus
    :data:`SEED_STRIDE` × i); one result per seed, or one ``failed`` row when the PDR fails. ``oracle``
    "scale": the track rescaled to the true distance and the step scale held at 1 (:func:`true_scale_track`);
    "length": every step its true length (:func:`true_length_track`); "calibrated:SD" (:func:`calibrated_track`)."""
    from bench._config import parse_config
    from navpdr.errors import NavpdrError
    from navpdr.matching import match_track
    from navpdr.matching.confidence import assess, widen_for_pdr
    from navpdr.matching.match import matcher_gnss, matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    set_dir, map_path, walk_rel, truth_rel, pdr_mode, overrides, track_start, n_seeds, oracle = job
    from navpdr.matching import MatchConfig

    given = parse_config(overrides)
    o_name, o_sd = parse_oracle(oracle) if oracle else ("", 0.0)
    oracle_cfg = {"scale": ORACLE_SCALE_CONFIG, "length": ORACLE_LENGTH_CONFIG}.get(o_name, {})
    if o_name == "calibrated":
        oracle_cfg = {"scale_init_sigma": o_sd}
    cfg = MatchConfig().updated(**{**oracle_cfg, **given})  # --config overrides the oracle's settings
    if map_path not in _NET:
        _NET[map_path] = WalkNetwork.load(ROOT / map_path)
    net = _NET[map_path]
    walk = read_walk(Path(set_dir) / walk_rel)
    truth = json.loads((Path(set_dir) / truth_rel).read_text(encoding="utf-8"))
    collection: dict[str, Any] | None = None  # the PDR's collection table (its heading check), not synthetic's
    try:
        if pdr_mode == "synthetic":
            seed = int(Path(walk_rel).stem.rsplit("-", 1)[-1])
            track = synthetic_track(truth, float(truth.get("gnss_until_s") or 60.0), seed)
        elif pdr_mode == "default":
            pdr = run(walk, matching_pdr_config(track_start=track_start))
            track, collection = pdr.track, pdr.collection
        else:
            method, _, opts = pdr_mode.partition(":")
            options = {k: _option(v) for k, v in (kv.split("=") for kv in opts.split(",") if kv)}
            pdr = run(walk, replace(matching_pdr_config(method, track_start=track_start), options=options))
            track, collection = pdr.track, pdr.collection
    except NavpdrError as exc:
        return [{"walk": walk_rel, "seed": cfg.seed, "failed": f"pdr: {exc}"}]
    if o_name == "scale":
        track, _ = true_scale_track(track, truth)
    elif o_name == "length":
        track = true_length_track(track, truth)
    elif o_name == "calibrated":
        track = calibrated_track(track, truth, o_sd, walk_rel)
    true_scale = true_scale_track(track, truth)[1]
    lost_s = float(truth.get("gnss_until_s") or 60.0)
    cfg, widened = widen_for_pdr(cfg, collection)  # as navpdr match: a failed heading check widens the prior
    last_fix = float(walk.gnss.t_s[-1]) if walk.gnss is not None and len(walk.gnss) else None
    gnss, receiver = matcher_gnss(walk.gnss, collection, track, cfg)  # as navpdr match: the receiver lag undone
    out = []
    for i in range(n_seeds):
        seed = cfg.seed + SEED_STRIDE * i
        t0 = time.perf_counter()
        try:
            res = match_track(track, net, gnss, replace(cfg, seed=seed))
        except NavpdrError as exc:
            out.append({"walk": walk_rel, "seed": seed, "failed": f"match: {exc}"})
            continue
        dt = time.perf_counter() - t0
        verdict = assess(res, collection, last_fix)
        res = replace(res, confidence=verdict.confidence, warnings=verdict.warnings)
        res_json = res.to_json()
        out.append({
            "walk": walk_rel,
            "seed": seed,
            **{part: _scored(res_json, truth, walk_rel, since) for part, since in (("whole", None), ("lost", lost_s))},
            "match_s": dt,
            "steps": len(track),
            "bias_deg": res.heading_bias_deg,
            "scale": res.scale,
            "true_scale": true_scale,
            "gait_slope_per_hz": res.info.get("gait_slope_per_hz"),
            "confidence": verdict.confidence,
            "warnings": list(verdict.warnings),
            "widened": widened,
            "gnss_undone": receiver["undone"],
        })  # fmt: skip
    return out


def _pool(parts: list[dict[str, Any]]) -> Any:
    """The :class:`navpdr.matching.score.ScoreReport` pooling the ``_scored`` dicts ``parts``."""
    from navpdr.matching.score import WalkScore, pooled

    return pooled(
        [WalkScore(**p["score"]) for p in parts],
        [np.asarray(p["err"]) for p in parts],
        [np.asarray(p["raw"]) for p in parts],
        [np.asarray(p["edge_ok"], bool) for p in parts],
        [np.asarray(p["street_ok"], bool) for p in parts],
        (_count(parts, 0), _count(parts, 1), _count(parts, 2)),
    )


def _count(parts: list[dict[str, Any]], i: int) -> int:
    """The sum over ``parts`` of their ``counts[i]`` (decision counts: correct, matched, true)."""
    return int(sum(p["counts"][i] for p in parts))


def _map_row(m: str, res: list[dict[str, Any]], part: str) -> dict[str, Any]:
    """Print and return the pooled figures of one map's results for score ``part`` ("whole" or "lost")."""
    ok = [r for r in res if part in r]
    parts = [r[part] for r in ok]
    rep = _pool(parts)
    sps = sum(r["steps"] for r in ok) / max(sum(r["match_s"] for r in ok), 1e-9)
    print(
        f"{m:<14} {len(res):>5} {len(res) - len(ok):>4} {rep.steps:>7} {100 * rep.edge_correct:>6.2f} "
        f"{100 * rep.street_correct:>7.2f} {100 * rep.precision:>6.2f} {100 * rep.recall:>6.2f} "
        f"{rep.error_p50_m:>6.2f} {rep.error_p95_m:>6.2f} {rep.error_max_m:>6.1f} {rep.raw_error_p50_m:>7.1f} "
        f"{rep.raw_error_p95_m:>7.1f} {sps:>8.0f}"
    )
    stretch = np.concatenate([np.asarray(p["stretch"], dtype=np.int64) for p in parts]) if parts else np.zeros(0)
    err = rep.errors_m
    by_stretch = {
        name: {
            "steps_share": float(np.mean(stretch == i)) if stretch.size else math.nan,
            "far_share_of_all": float(np.mean((stretch == i) & (err > FAR_M))) if err.size else math.nan,
        }
        for i, name in enumerate(STRETCHES)
    }
    print(
        f"{'':<14} steps over {FAR_M:g} m, % of all steps [% of steps on the stretch]: "
        + "; ".join(
            f"{name} {100 * v['far_share_of_all']:.2f} [{100 * v['steps_share']:.1f}]" for name, v in by_stretch.items()
        )
    )
    if part == "whole" and ok:
        found = np.array([r["scale"] for r in ok])
        true = np.array([r["true_scale"] for r in ok])
        miss = np.abs(found / true - 1.0)
        print(
            f"{'':<14} step scale found / true - 1, |%|: median {100 * np.median(miss):.2f}, p90 "
            f"{100 * np.percentile(miss, 90):.2f}; the PDR's own (true - 1): median "
            f"{100 * np.median(np.abs(true - 1.0)):.2f}, p90 {100 * np.percentile(np.abs(true - 1.0), 90):.2f}"
        )
    flags = warning_counts(ok, part)
    print(
        f"{'':<14} walks under {100 * LOW_EDGE_SHARE:.0f} % on the right edge: {flags['low']}, "
        f"{flags['low_warned']} of them with a warning; at or above: {flags['high']}, "
        f"{flags['high_warned']} with a warning; heading prior widened on {flags['widened']}; receiver lag undone on "
        f"{flags['gnss_undone']}"
    )
    per_seed = _per_seed(ok, part)
    if len(per_seed) > 1:
        p95 = np.array([r["error_p95_m"] for r in per_seed])
        print(
            f"{'':<14} p95 m by filter seed: "
            + ", ".join(f"{r['seed']}: {r['error_p95_m']:.2f}" for r in per_seed)
            + f"  (mean {p95.mean():.2f}, sd {p95.std(ddof=1):.2f}, range {p95.min():.2f}–{p95.max():.2f})"
        )
    return {
        **{k: v for k, v in rep.to_json().items() if k != "walks"},
        "by_stretch": by_stretch,
        "per_seed": per_seed,
        "walks": len(res),
        "failed": {r["walk"]: r["failed"] for r in res if "failed" in r},
        "steps_per_s": sps,
        "warnings": flags,
        "per_walk": [
            {
                **r[part]["score"],
                "seed": r["seed"],
                "track_steps": r["steps"],
                "bias_deg": r["bias_deg"],
                "scale": r["scale"],
                "true_scale": r["true_scale"],
                "confidence": r.get("confidence"),
                "warnings": r.get("warnings", []),
                "widened": r.get("widened", False),
                "gnss_undone": r.get("gnss_undone", False),
            }
            for r in ok
        ],
    }


def warning_counts(ok: list[dict[str, Any]], part: str) -> dict[str, int]:
    """How many matched walks (runs) are below :data:`LOW_EDGE_SHARE` on the right edge in score ``part``
    (``low``) and how many of those carry at least one warning (``low_warned``); the same above it (``high``,
    ``high_warned``: false alarms); ``widened``: runs matched with the widened heading prior; ``gnss_undone``: runs
    matched on fixes with the receiver's learned lag undone."""
    low = [r for r in ok if r[part]["score"]["edge_correct"] < LOW_EDGE_SHARE]
    high = [r for r in ok if r[part]["score"]["edge_correct"] >= LOW_EDGE_SHARE]
    return {
        "low": len(low),
        "low_warned": sum(bool(r.get("warnings")) for r in low),
        "high": len(high),
        "high_warned": sum(bool(r.get("warnings")) for r in high),
        "widened": sum(bool(r.get("widened")) for r in ok),
        "gnss_undone": sum(bool(r.get("gnss_undone")) for r in ok),
    }


def _per_seed(ok: list[dict[str, Any]], part: str) -> list[dict[str, Any]]:
    """Pooled edge share, decision P/R and matched p50/p95 of each filter seed's runs (the spread a single
    seed's figure hides)."""
    rows = []
    for seed in sorted({r["seed"] for r in ok}):
        parts = [r[part] for r in ok if r["seed"] == seed]
        rep = _pool(parts)
        rows.append({
            "seed": seed,
            "walks": len(parts),
            "edge_correct": rep.edge_correct,
            "precision": rep.precision,
            "recall": rep.recall,
            "error_p50_m": rep.error_p50_m,
            "error_p95_m": rep.error_p95_m,
        })  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "bench" / "out" / "evalset-flat", help="evaluation set folder")
    ap.add_argument("--walks", type=int, default=None, help="first N walks per map (default: all)")
    ap.add_argument("--maps", default=None, help="comma-separated map names (default: all in the set)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (throughput is per process)")
    ap.add_argument("--config", default="", help="MatchConfig overrides for experiments: key=value,key=value")
    ap.add_argument(
        "--track-start",
        default=None,
        choices=("walk_start", "calibration_end"),
        help="where the PDR track starts (default: as navpdr match, by PDR method)",
    )
    ap.add_argument(
        "--seeds",
        type=int,
        default=1,
        help=f"filter seeds per walk (seed, seed+{SEED_STRIDE}, ...): pooled tables plus each seed's p95 (default 1)",
    )
    ap.add_argument("--scan", action="store_true", help="use every walk in the folder, not the manifest's list")
    ap.add_argument(
        "--pdr",
        default="default",
        help="PDR: 'default' (what navpdr match runs), METHOD[:option=value,...] (paper, fusion) or 'synthetic' "
        "(truth steps with injected errors)",
    )
    ap.add_argument(
        "--oracle",
        default=None,
        type=_oracle_arg,
        help="give the matcher what it cannot know, to measure what that is worth: 'scale' rescales each PDR track "
        "to the true distance and holds the step scale at 1; 'length' gives every step its true length as well "
        "(gait model off); 'calibrated:SD' a PDR step length off by N(0, SD) per walk, and the matcher told SD",
    )
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print("match_eval: --seeds must be >= 1", file=sys.stderr)
        return 2
    man_path = a.set / "manifest.json"
    if man_path.exists() and not a.scan:
        manifest = json.loads(man_path.read_text(encoding="utf-8"))
    else:  # a set still being written: every walk with its truth so far
        rows = [
            {"map": f"maps/{p.parent.name}.graphml", "walk": f"{p.parent.name}/{p.name}",
             "truth": f"{p.parent.name}/{p.stem}.truth.json"}
            for p in sorted(a.set.glob("*/*.csv")) if p.with_suffix(".truth.json").exists()
        ]  # fmt: skip
        if not rows:
            print(f"match_eval: no walks in {a.set}; run `python -m bench.evalset --flat-only` first", file=sys.stderr)
            return 2
        manifest = {"generator": "partial set (no manifest yet)", "walks": rows}
    by_map: dict[str, list[dict[str, Any]]] = {}
    for row in manifest["walks"]:
        name = Path(row["map"]).stem
        by_map.setdefault(name, []).append(row)
    names = [m.strip() for m in a.maps.split(",")] if a.maps else list(by_map)
    jobs = []
    for m in names:
        rows = by_map.get(m, [])[: a.walks] if a.walks else by_map.get(m, [])
        jobs += [(str(a.set), r["map"], r["walk"], r["truth"], a.pdr, a.config, a.track_start, a.seeds, a.oracle)
                 for r in rows]  # fmt: skip
    t0 = time.perf_counter()
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            results = [r for rs in ex.map(_one, jobs, chunksize=2) for r in rs]
    else:
        results = [r for j in jobs for r in _one(j)]
    wall = time.perf_counter() - t0
    print(
        f"match_eval  set {a.set.name} ({manifest.get('generator', '?')}), PDR {a.pdr}, {len(jobs)} walks"
        + (f", oracle {a.oracle}" if a.oracle else "")
        + (f" x {a.seeds} filter seeds (tables pool every run)" if a.seeds > 1 else "")
        + f", {wall:.0f} s wall"
    )
    head = (
        f"{'map':<14} {'walks':>5} {'fail':>4} {'steps':>7} {'edge%':>6} {'street%':>7} {'P%':>6} {'R%':>6} "
        f"{'p50 m':>6} {'p95 m':>6} {'max m':>6} {'raw p50':>7} {'raw p95':>7} {'steps/s':>8}"
    )
    report: dict[str, Any] = {"set": str(a.set), "maps": {}, "maps_after_gnss_loss": {}}
    for part, title, key in (
        ("whole", "whole walk (every matched step; GNSS good for the first 60 s)", "maps"),
        ("lost", "after GNSS loss (steps and decisions at t >= the truth's gnss_until_s)", "maps_after_gnss_loss"),
    ):
        print(title)
        print(head)
        for m in names:
            res = [r for r in results if r["walk"].startswith(f"{m}/")]
            report[key][m] = _map_row(m, res, part)
    worst = sorted((r for r in results if "whole" in r), key=lambda r: r["whole"]["score"]["edge_correct"])[:5]
    print("worst walks (edge%, P/R%, p95 m, est. scale vs true/PDR length):")
    for r in worst:
        s = r["whole"]["score"]
        label = f"{r['walk']} seed {r['seed']}" if a.seeds > 1 else r["walk"]
        print(
            f"  {label:<28} {100 * s['edge_correct']:6.1f}  {100 * s['precision']:5.1f}/{100 * s['recall']:5.1f}  "
            f"{s['error_p95_m']:7.1f}  scale {r['scale']:.3f} vs {r['true_scale']:.3f}, bias {r['bias_deg']:+.1f}°, "
            f"confidence {r['confidence']:.2f}, warnings: {'; '.join(r['warnings']) or 'none'}"
        )
    for r in results:
        if "failed" in r:
            print(f"  failed {r['walk']} (seed {r['seed']}): {r['failed']}")
    out = ROOT / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    report["pdr"] = a.pdr
    report["oracle"] = a.oracle
    tag = a.pdr + (f"-oracle-{a.oracle}" if a.oracle else "")
    tag += "" if a.set.name == "evalset-flat" else f"-{a.set.name}"  # another set's report does not overwrite
    tag = tag.replace(":", "-").replace("=", "-").replace(",", "-")
    if a.config:  # an experiment's report does not overwrite the default's
        report["config"] = a.config
        tag += "-config-" + hashlib.sha1(a.config.encode("utf-8")).hexdigest()[:8]
    (out / f"match_eval-{tag}.json").write_text(json.dumps(report, indent=1, default=float) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
