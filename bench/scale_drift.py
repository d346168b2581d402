"""Why the live matcher's step scale drifts: which evidence moves it, step by step, on one followed walk.

``python -m bench.scale_drift MAP SEED [MAP SEED ...] [--every-s 10] [--config key=value,...]``

Simulates the followed walk of ``bench.guidance_eval`` (map, walk seed) again and wraps every filter run's
step so that, per step, it records the run's particles before and after the update. Per run and step:

* ``pull``: the weighted mean step scale after the step's likelihood minus the same particles' mean under
  their prior weights (uniform after a resampling, else the previous weights): how much this step's evidence
  moved the scale (true / PDR length, dimensionless);
* ``drift``: the mean after resampling and the random walk minus the weighted mean before them: the
  resampling's and the walk's share (zero in expectation);
* ``gait``: the weighted mean gait slope γ (per Hz; the effective scale is scale × (1 + γ (cadence −
  ``cadence_ref_hz``)));
* the kind of step: ``gnss`` (a fix was used), ``node`` (>= 10 % of the weight crossed a node), ``plain``.

Every ``--every-s`` seconds it prints, for the run being answered from (``MatchSession._run``): the
weighted mean and spread of the scale and of the effective scale (scale × the gait-slope factor, which is
what moves the particles), the true/PDR ratio over the interval, the summed pulls by kind and the drift
over the interval, the GNSS error mean's norm (metres, the filter's estimate), the simulated fixes' true error
along the direction of travel (metres, + ahead of the walker), and which run answers with each run's evidence;
per walk, how often the answering run switched, each run's scale mean and spread at its last GNSS step and
its spread at the end, and each run's pulls summed by kind.

``python -m bench.scale_drift --summary SEED [--walks N] [--jobs J] [--config ...]`` instead runs the first N
followed walks per map of ``bench.guidance_eval --seed SEED`` and prints, per walk and over all of them, the
**scale error at GNSS loss**: |the answering run's effective scale at its last GNSS step − the true/PDR
length ratio over the rest of the walk| (dimensionless), the scale the filter has to walk the GNSS-free
stretch on; its median, mean, p90 and how many walks are off by more than 0.05.
"""

from __future__ import annotations

import argparse
import itertools
import math
import tempfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navpdr.matching import _kernels as _k
from navpdr.matching.core import FilterRun

#: A step counts as a node step when at least this share of the weight crossed a node in it.
NODE_SHARE = 0.1


@dataclass
class StepTrace:
    """One run's record of one step (see the module docstring)."""

    t_s: float
    kind: str
    pull: float
    drift: float
    mean: float
    sd: float
    eff_mean: float
    eff_sd: float
    gait: float
    gnss_err_m: float


@dataclass
class Traces:
    """Per run (by its seed offset), its steps' records; per pushed answer, the run answered from."""

    runs: dict[int, list[StepTrace]] = field(default_factory=dict)
    answered: list[tuple[float, int, tuple[float, ...]]] = field(default_factory=list)
    sims: list[Any] = field(default_factory=list)  # the walk's simulation (its GNSS fixes' true errors)


TRACES = Traces()


def _wmean(w: np.ndarray, x: np.ndarray) -> float:
    return float(np.dot(w, x) / max(float(w.sum()), 1e-300))


def _traced_step(self: FilterRun, s: Any, _orig: Any = FilterRun.step) -> None:
    """FilterRun.step, recording the trace of the module docstring for this run."""
    fs = self.pf._fs
    w0 = fs[_k.W].astype(np.float64).copy()
    s0 = fs[_k.SCALE].astype(np.float64).copy()
    _orig(self, s)
    fs, st = self.pf._fs, self.pf._st
    w1, s1 = fs[_k.W].astype(np.float64), fs[_k.SCALE].astype(np.float64)
    eff = fs[_k.EFF].astype(np.float64)
    parent = st[_k.PARENT].astype(np.int64)
    n = w1.size
    resampled = not np.array_equal(parent, np.arange(n))
    prior = np.full(n, 1.0 / n) if resampled else w0
    kind = "gnss" if s.fix_xy is not None else ("node" if float(w1[st[_k.VIA] >= 0].sum()) >= NODE_SHARE else "plain")
    err = math.hypot(_wmean(w1, fs[_k.GBX].astype(np.float64)), _wmean(w1, fs[_k.GBY].astype(np.float64)))
    mean, eff_mean = _wmean(w1, s1), _wmean(w1, eff)
    trace = StepTrace(
        t_s=float(s.t_s),
        kind=kind,
        pull=mean - _wmean(prior, s1),
        drift=_wmean(prior, s1) - _wmean(w0, s0),
        mean=mean,
        sd=math.sqrt(max(_wmean(w1, (s1 - mean) ** 2), 0.0)),
        eff_mean=eff_mean,
        eff_sd=math.sqrt(max(_wmean(w1, (eff - eff_mean) ** 2), 0.0)),
        gait=_wmean(w1, fs[_k.GAIT].astype(np.float64)),
        gnss_err_m=err,
    )
    if self.rows == 2:  # this run's first step: a new session (a re-match replays the walk from its start)
        TRACES.runs[int(self.config.seed)] = []
    TRACES.runs.setdefault(int(self.config.seed), []).append(trace)


def rerun(name: str, seed: int, config: str) -> dict[str, Any]:
    """Simulate and replay the followed walk, tracing every run; the recorded walk (as ``--record`` pickles)."""
    import pickle
    from pathlib import Path

    import navpdr.sim as nsim
    from bench import guidance_eval as ge

    TRACES.runs.clear()
    TRACES.answered.clear()
    TRACES.sims.clear()
    saved_sim = nsim.simulate

    def _kept_sim(*a: Any, **k: Any) -> Any:
        out = saved_sim(*a, **k)
        TRACES.sims.append(out)
        return out

    class _RunRecorder(ge._Recorder):
        def _answer(self, a: Any, post: Any = None) -> None:
            m = self.match
            if m is not None and m._runs:
                TRACES.answered.append((self.t_push, m._run, tuple(r.evidence for r in m._runs)))
            super()._answer(a, post)

    saved_step, saved_rec = FilterRun.step, ge._Recorder
    FilterRun.step = _traced_step  # type: ignore[method-assign]
    ge._Recorder = _RunRecorder  # type: ignore[misc]
    nsim.simulate = _kept_sim  # type: ignore[assignment]
    try:
        with tempfile.TemporaryDirectory() as d:
            ge.run_walk(("follow", name, seed, False, "stream", d, False, 0.0, 0.0, config))
            with (Path(d) / f"follow-{name}-{seed}.pkl").open("rb") as f:
                rec: dict[str, Any] = pickle.load(f)
    finally:
        FilterRun.step = saved_step  # type: ignore[method-assign]
        ge._Recorder = saved_rec  # type: ignore[misc]
        nsim.simulate = saved_sim  # type: ignore[assignment]
    return rec


def gnss_along_m(rec: dict[str, Any], t: np.ndarray) -> np.ndarray:
    """The simulated GNSS fixes' true error (metres) along the walker's direction of travel at times ``t``
    (positive: the fix ahead of the walker); NaN after the last fix."""
    fx = TRACES.sims[-1].gnss
    ts, sxy = rec["steps_t"], rec["steps_xy"]
    d = np.gradient(sxy, axis=0)
    u = d / np.maximum(np.hypot(*d.T), 1e-9)[:, None]
    k = np.clip(np.searchsorted(ts, fx.t_s), 0, len(ts) - 1)
    along = np.einsum("ij,ij->i", fx.err_m, u[k])
    out = np.interp(t, fx.t_s, along)
    return np.where(t <= fx.t_s[-1] + 1.0, out, np.nan)


def report(name: str, seed: int, every_s: float, config: str) -> None:
    """Print the table of the module docstring for one walk, and the walk's totals by kind of step."""
    rec = rerun(name, seed, config)
    pdr, ts, sxy = rec["pdr_steps"], rec["steps_t"], rec["steps_xy"]
    cum_true = np.r_[0.0, np.cumsum(np.hypot(*np.diff(sxy, axis=0).T))]
    cum_pdr = np.cumsum(pdr[:, 2])
    ans = TRACES.answered
    t_ans = np.array([a[0] for a in ans])
    seeds = sorted(TRACES.runs)
    print(f"follow-{name}-{seed}: runs {seeds}; per interval for the run answering at its end")
    print("     t_s run  scale  sd     eff   eff_sd  gait  true/PDR  pull:gnss  node  plain  drift  gnss_err  "
          "gnss_along  evidence")  # fmt: skip
    t0 = TRACES.runs[seeds[0]][0].t_s
    for t in np.arange(t0 + every_s, float(ts[-1]), every_s):
        k = int(np.clip(np.searchsorted(t_ans, t), 0, len(ans) - 1))
        r = ans[k][1]
        tr = [x for x in TRACES.runs[seeds[r]] if t - every_s < x.t_s <= t]
        if not tr:
            continue
        tt, pp = np.interp([t - every_s, t], ts, cum_true), np.interp([t - every_s, t], pdr[:, 0], cum_pdr)
        pulls = {kd: sum(x.pull for x in tr if x.kind == kd) for kd in ("gnss", "node", "plain")}
        last = tr[-1]
        evid = " ".join(f"{e:.2f}" for e in ans[k][2])
        along = gnss_along_m(rec, np.array([t]))[0]
        print(f"  {t:7.1f} {r:2d} {last.mean:6.3f} {last.sd:5.3f} {last.eff_mean:6.3f} {last.eff_sd:5.3f}"
              f" {last.gait:+5.2f} {(tt[1] - tt[0]) / (pp[1] - pp[0]):7.3f}  {pulls['gnss']:+6.3f}"
              f" {pulls['node']:+6.3f} {pulls['plain']:+6.3f} {sum(x.drift for x in tr):+6.3f}"
              f" {last.gnss_err_m:6.1f} {along:+8.1f}    {evid}")  # fmt: skip
    switches = sum(a[1] != b[1] for a, b in itertools.pairwise(ans))
    at_loss = [next((x for x in reversed(TRACES.runs[s_]) if x.kind == "gnss"), None) for s_ in seeds]
    print(f"  answering run switched {switches} times; scale mean/sd at each run's last GNSS step: "
          + ", ".join("-" if x is None else f"{x.mean:.3f}/{x.sd:.3f}" for x in at_loss)
          + "; at the walk's end: " + ", ".join(f"{TRACES.runs[s_][-1].sd:.3f}" for s_ in seeds))  # fmt: skip
    for s_ in seeds:
        tr = TRACES.runs[s_]
        tot = {kd: (sum(x.pull for x in tr if x.kind == kd), sum(x.kind == kd for x in tr))
               for kd in ("gnss", "node", "plain")}  # fmt: skip
        print(f"  run seed {s_}: pulls " + ", ".join(f"{kd} {v:+.3f} over {c} steps" for kd, (v, c) in tot.items())
              + f"; drift {sum(x.drift for x in tr):+.3f}")  # fmt: skip


def loss_error(name: str, seed: int, config: str) -> tuple[str, int, float, float, float]:
    """(map, walk seed, answering run's effective scale at its last GNSS step, the true/PDR ratio after that
    step, their absolute difference) of one followed walk (see the module docstring)."""
    rec = rerun(name, seed, config)
    pdr, ts, sxy = rec["pdr_steps"], rec["steps_t"], rec["steps_xy"]
    seeds = sorted(TRACES.runs)
    t_fix = max(x.t_s for s_ in seeds for x in TRACES.runs[s_] if x.kind == "gnss")
    ans = [a for a in TRACES.answered if a[0] <= t_fix + 1e-9] or TRACES.answered[:1]
    run = TRACES.runs[seeds[ans[-1][1]]]
    last = next(x for x in reversed(run) if x.kind == "gnss")
    cum_true = np.r_[0.0, np.cumsum(np.hypot(*np.diff(sxy, axis=0).T))]
    cum_pdr = np.cumsum(pdr[:, 2])
    true_m = float(cum_true[-1] - np.interp(last.t_s, ts, cum_true))
    pdr_m = float(cum_pdr[-1] - np.interp(last.t_s, pdr[:, 0], cum_pdr))
    ratio = true_m / max(pdr_m, 1e-9)
    return name, seed, last.eff_mean, ratio, abs(last.eff_mean - ratio)


def _loss_job(job: tuple[str, int, str]) -> tuple[str, int, float, float, float]:
    return loss_error(*job)


def summary(set_seed: int, walks: int, jobs: int, config: str) -> None:
    """Print the scale error at GNSS loss (module docstring) of the first ``walks`` followed walks per map of
    ``bench.guidance_eval --seed set_seed``."""
    from concurrent.futures import ProcessPoolExecutor

    from bench import guidance_eval as ge

    todo = [(m, ge.SEED_BASE[m] + 1000 * set_seed + i, config) for m in ge.MAPS for i in range(walks)]
    with ProcessPoolExecutor(jobs) as ex:
        rows = list(ex.map(_loss_job, todo))
    print(f"scale error at GNSS loss: guidance set --seed {set_seed}, {walks} followed walks per map, "
          f"config '{config}'")  # fmt: skip
    for name, seed, eff, ratio, err in rows:
        print(f"  {name:13s} {seed:6d}  scale {eff:6.3f}  true/PDR after {ratio:6.3f}  error {err:6.3f}")
    e = np.array([r[4] for r in rows])
    print(f"  all {e.size}: median {np.median(e):.4f}  mean {e.mean():.4f}  p90 {np.percentile(e, 90):.4f}  "
          f"> 0.05: {int((e > 0.05).sum())}")  # fmt: skip
    for m in ge.MAPS:
        em = np.array([r[4] for r in rows if r[0] == m])
        print(f"  {m:13s}: median {np.median(em):.4f}  mean {em.mean():.4f}  > 0.05: {int((em > 0.05).sum())}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("walks", nargs="*", help="MAP SEED pairs")
    ap.add_argument("--every-s", type=float, default=10.0)
    ap.add_argument("--config", default="", help="MatchConfig overrides key=value,... (as bench.guidance_eval)")
    ap.add_argument("--summary", type=int, metavar="SEED", help="the scale error at GNSS loss over a guidance set")
    ap.add_argument("--walks", dest="n_walks", type=int, default=12, help="with --summary: followed walks per map")
    ap.add_argument("--jobs", type=int, default=2, help="with --summary: worker processes")
    args = ap.parse_args()
    if args.summary is not None:
        summary(args.summary, args.n_walks, args.jobs, args.config)
        return
    pairs = list(zip(args.walks[::2], args.walks[1::2], strict=True))
    for name, seed in pairs:
        report(name, int(seed), args.every_s, args.config)


if __name__ == "__main__":
    main()
