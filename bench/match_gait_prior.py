"""A walker's gait-slope prior learned from their earlier walks, then used on new ones (simulator set).

    python -m bench.match_gait_prior --jobs 2                 # learn on walks 0-49 of every map, test 50-99
    python -m bench.match_gait_prior --maps kusatsu --train 30 --rounds 2 --jobs 2
    python -m bench.match_gait_prior --prior 0.3,0.1 --jobs 2   # skip learning: test walks with this prior
    python -m bench.match_gait_prior --oracle --jobs 2          # also: each test walk's own true gait slope
    python -m bench.match_gait_prior --seeds 5 --jobs 2         # each test walk with 5 filter seeds

Why: after the walk's last turn only the step scale places the walker along the street, and the scale
follows cadence by the gait slope γ (relative step-length change per Hz, see ``MatchConfig``). One walk's
cadence varies too little to tell γ (its estimate scatters by ~0.15/Hz), but a person's γ is the same from
walk to walk, so an app can learn it from the walks it has matched.

Protocol: the first ``--train`` walks of each chosen map are the training walks (pooled over the maps: the
gait is the walker's, not the map's), the rest of each map are the test walks, never seen while learning.

1. Learning, ``--rounds`` rounds: match every training walk with the gait prior N(μ, ``gait_init_sigma``)
   (μ = 0 in the first round), then set μ to the mean of the walks' estimates
   (``info.gait_slope_per_hz``), as :func:`navpdr.matching.gait.learn_gait_prior` does (here in parallel).
   This is the EM update of a population mean (each walk's posterior mean, averaged); it converges where
   the walks' own evidence puts it. σ is the spread of the last round's estimates (it includes their
   estimation noise, so it is wider than the walker's true spread).
2. Test: the test walks matched twice, with the defaults and under the learned prior N(μ, σ) as
   :func:`navpdr.matching.gait.with_gait_prior` sets it (``navpdr match --gait-prior μ,σ``: the filter's
   gait prior and the alignment's scale refit before the first and after the last turn), scored as
   ``bench.match_eval`` does (whole walk and after GNSS loss; ``--seeds N`` runs each test walk with N filter
   seeds and prints each seed's p95). ``--oracle`` adds a third run with each test walk's true gait slope
   (from its truth: the fit of true over PDR step length to s (1 + γ x)) as a tight prior N(γ, 0.02): what
   knowing γ exactly would give. The JSON report goes to bench/out/match_gait_prior.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.match_eval import _map_row, _one
from navpdr.matching.gait import pool_gait_slopes

ROOT = Path(__file__).resolve().parents[1]


Job = tuple[str, str, str, str, str, str, None, int, None]  # match_eval._one: no track start, no oracle


def _run(jobs: list[Job], n_jobs: int) -> list[dict[str, Any]]:
    if n_jobs > 1:
        with ProcessPoolExecutor(n_jobs) as ex:
            return [r for rs in ex.map(_one, jobs, chunksize=2) for r in rs]
    return [r for j in jobs for r in _one(j)]


def _jobs(set_dir: Path, rows: list[dict[str, str]], overrides: str, seeds: int = 1) -> list[Job]:
    return [(str(set_dir), r["map"], r["walk"], r["truth"], "default", overrides, None, seeds, None) for r in rows]


def prior_overrides(mean: float, sd: float) -> str:
    """The ``MatchConfig`` overrides (key=value,…) that :func:`navpdr.matching.gait.with_gait_prior` makes
    for the prior N(mean, sd) per Hz: the bench tests what the library and ``navpdr match --gait-prior`` run."""
    from navpdr.matching import MatchConfig
    from navpdr.matching.gait import with_gait_prior

    base, cfg = MatchConfig().flat(), with_gait_prior(MatchConfig(), mean, sd).flat()
    changed = [k for k, v in cfg.items() if v != base[k]]
    return ",".join(f"{k}={str(cfg[k]).lower() if isinstance(cfg[k], bool) else repr(cfg[k])}" for k in changed)


def true_gait_slope(row: tuple[str, dict[str, str]]) -> float | None:
    """The gait slope (per Hz) of a walk's truth relative to the default PDR's step lengths: the ratio true /
    PDR length of each PDR step (the true step nearest in time) fitted as the matcher fits its own per-step
    scales (:func:`navpdr.matching.match.gait_slope`)."""
    from navpdr.matching import MatchConfig
    from navpdr.matching.match import gait_slope, matching_pdr_config
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    set_dir, r = row
    track = run(read_walk(Path(set_dir) / r["walk"]), matching_pdr_config()).track
    truth = json.loads((Path(set_dir) / r["truth"]).read_text(encoding="utf-8"))
    t_true = np.array([s["t"] for s in truth["steps"]])
    l_true = np.array([s["length_m"] for s in truth["steps"]])
    ratio = l_true[np.clip(np.searchsorted(t_true, track.t_s), 0, t_true.size - 1)] / track.step_length_m
    return gait_slope(track.t_s, ratio, MatchConfig())


def learn(
    set_dir: Path, rows: list[dict[str, str]], rounds: int, prior_sd: float, n_jobs: int
) -> tuple[float, float, list[dict[str, float]]]:
    """(μ, σ, per-round log) of the gait slope (per Hz) learned on the walks ``rows`` in ``rounds`` rounds."""
    mu, sd, log = 0.0, prior_sd, []
    for k in range(rounds):
        t0 = time.perf_counter()
        res = _run(_jobs(set_dir, rows, f"gait_init_mean={mu!r}"), n_jobs)
        pooled = pool_gait_slopes([r.get("gait_slope_per_hz") for r in res])
        mu_next, sd, count = pooled.mean_per_hz, pooled.sd_per_hz, pooled.count
        log.append({"round": k + 1, "prior_mean": mu, "mean": mu_next, "sd": sd, "walks": count})
        print(
            f"round {k + 1}: prior N({mu:+.3f}, {prior_sd:.2f}) -> {count} walks' gait slopes mean {mu_next:+.3f}, "
            f"sd {sd:.3f} /Hz ({time.perf_counter() - t0:.0f} s)"
        )
        mu = mu_next
    return mu, sd, log


def main(argv: list[str] | None = None) -> int:
    from navpdr.matching import MatchConfig

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--set", type=Path, default=ROOT / "bench" / "out" / "evalset-flat", help="evaluation set folder")
    ap.add_argument("--maps", default=None, help="comma-separated map names (default: all in the set)")
    ap.add_argument("--train", type=int, default=50, help="training walks per map (the first N; the rest are tested)")
    ap.add_argument("--rounds", type=int, default=3, help="learning rounds")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--prior", default=None, help="MEAN,SD of the gait slope (per Hz): skip learning, test with it")
    ap.add_argument("--oracle", action="store_true", help="also test with each walk's true gait slope")
    ap.add_argument("--seeds", type=int, default=1, help="filter seeds per test walk (as bench.match_eval --seeds)")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print("match_gait_prior: --seeds must be >= 1", file=sys.stderr)
        return 2
    man_path = a.set / "manifest.json"
    if not man_path.exists():
        print(f"match_gait_prior: no manifest in {a.set}; run `python -m bench.evalset --flat-only`", file=sys.stderr)
        return 2
    by_map: dict[str, list[dict[str, str]]] = {}
    for row in json.loads(man_path.read_text(encoding="utf-8"))["walks"]:
        by_map.setdefault(Path(row["map"]).stem, []).append(row)
    names = [m.strip() for m in a.maps.split(",")] if a.maps else list(by_map)
    train = [r for m in names for r in by_map[m][: a.train]]
    test = {m: by_map[m][a.train :] for m in names}
    if not train or not all(test.values()):
        print("match_gait_prior: need training and test walks on every map; lower --train", file=sys.stderr)
        return 2
    prior_sd = MatchConfig().motion.gait_init_sigma
    print(f"match_gait_prior  set {a.set.name}: {len(train)} training walks, {sum(map(len, test.values()))} test walks")
    if a.prior:
        mu, sd = (float(v) for v in a.prior.split(","))
        log: list[dict[str, float]] = []
    else:
        mu, sd, log = learn(a.set, train, a.rounds, prior_sd, a.jobs)
    learned = prior_overrides(mu, sd)
    report: dict[str, Any] = {"set": str(a.set), "train_per_map": a.train, "rounds": log, "learned": learned}
    head = (
        f"{'map':<14} {'walks':>5} {'fail':>4} {'steps':>7} {'edge%':>6} {'street%':>7} {'P%':>6} {'R%':>6} "
        f"{'p50 m':>6} {'p95 m':>6} {'max m':>6} {'raw p50':>7} {'raw p95':>7} {'steps/s':>8}"
    )
    runs = {
        "defaults": [j for m in names for j in _jobs(a.set, test[m], "", a.seeds)],
        f"gait prior N({mu:+.3f}, {sd:.3f})": [j for m in names for j in _jobs(a.set, test[m], learned, a.seeds)],
    }
    if a.oracle:
        rows = [(str(a.set), r) for m in names for r in test[m]]
        with ProcessPoolExecutor(max(a.jobs, 1)) as ex:
            slopes = [0.0 if g is None else g for g in ex.map(true_gait_slope, rows)]  # None: cadence constant
        print(f"true gait slopes of the test walks: mean {np.mean(slopes):+.3f}, sd {np.std(slopes, ddof=1):.3f} /Hz")
        runs["each walk's true gait slope N(γ, 0.02)"] = [
            _jobs(a.set, [r], prior_overrides(g, 0.02), a.seeds)[0] for (_, r), g in zip(rows, slopes, strict=True)
        ]
    for label, jobs in runs.items():
        results = _run(jobs, a.jobs)
        report[label] = {}
        for part, title in (("whole", "whole walk"), ("lost", "after GNSS loss")):
            print(f"test walks, {label}, {title}")
            print(head)
            report[label][part] = {
                m: _map_row(m, [r for r in results if r["walk"].startswith(f"{m}/")], part) for m in names
            }
    out = ROOT / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "match_gait_prior.json").write_text(json.dumps(report, indent=1, default=float) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
