"""Which step scale the HMM matcher keeps on one walk, against the PDR's true scale and the filter's.

    python -m bench.hmm_scale_diag [--walk ../shared/data/sim-independent/kusatsu-104.csv] [--map kusatsu]

A diagnosis, not a tuning tool: it chooses nothing. On the walk (matched blind, as ``bench.independent``
matches it) it prints

* the true scale (true / PDR step length): the truth file's arc ``s_m`` walked over the PDR's summed step
  length, over the whole walk and after the last GNSS fix;
* the HMM's scale grid (``scale_grid`` around ``FilterStart.scale_centre``) and whether the true scale lies
  in it; the decoded (Viterbi) path's scale; the scales the beam still holds at a few rows (their range and
  the forward-weight mean);
* the particle filter's decoded step scale (``MatchResult.step_scale``) on the same track, also with every
  fix treated as independent (``gnss_bias_share=0``, as the HMM treats them);
* for each matcher (and for two oracle runs of the HMM: the grid centred on the true scale, and one scale
  equal to the true scale): the along-route error at the last step (matched minus true metres walked since
  the last fix) and the walk's p95 (``navpdr.matching.score``, as ``bench.independent`` scores it).

The oracle runs replace ``filter_start``'s scale centre by the truth: they say whether a right scale would
fix the walk, they are not a method.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from bench._config import parse_config

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_WALK = ROOT.parent / "shared" / "data" / "sim-independent" / "kusatsu-104.csv"


def true_arc_m(truth: dict[str, Any], t_s: np.ndarray) -> np.ndarray:
    """The truth's metres walked along the route (``steps[].s_m``) at times ``t_s`` (linear in time)."""
    tt = np.array([s["t"] for s in truth["steps"]], dtype=np.float64)
    ss = np.array([s["s_m"] for s in truth["steps"]], dtype=np.float64)
    arc: np.ndarray = np.interp(t_s, tt, ss)
    return arc


def last_fix_step(track: Any, walk: Any) -> int:
    """Index of the last track step at or before the walk's last GNSS fix (0 when none)."""
    if walk.gnss is None or len(walk.gnss.t_s) == 0:
        return 0
    k = int(np.searchsorted(track.t_s, float(np.max(walk.gnss.t_s)), side="right"))
    return max(k - 1, 0)


def beam_scales(track: Any, net: Any, walk: Any, cfg: Any, centre: float, rows: list[int]) -> list[dict[str, Any]]:
    """The scales the HMM's beam holds at ``rows``: min, max and forward-weighted mean."""
    from navpdr.matching import _hmm_kernel, hmm
    from navpdr.matching.match import filter_start, offline_inputs
    from navpdr.matching.network import graph_of

    g = graph_of(net)
    start = filter_start(track, net, cfg)
    steps = hmm.StepArrays.of(offline_inputs(track, net, walk.gnss, cfg))
    kin = hmm.viterbi_args(g, start, steps, cfg, centre)
    scales, out = kin.scales, _hmm_kernel.viterbi(*kin.args)
    h_sc, h_fw, h_n = out[3], out[7], out[8]
    res = []
    for r in rows:
        n = int(h_n[r])
        sc = scales[h_sc[r, :n].astype(np.int64)]
        w = np.exp(h_fw[r, :n].astype(np.float64) - float(h_fw[r, :n].max()))
        res.append({"row": r, "kept": n, "min": float(sc.min()), "max": float(sc.max()),
                    "mean_fw": float(np.sum(w * sc) / np.sum(w)), "distinct": int(np.unique(sc).size)})  # fmt: skip
    return res


def run_one(walk: Any, net: Any, cfg: Any, truth: dict[str, Any], stem: str) -> tuple[dict[str, Any], Any]:
    """Match ``walk`` blind with ``cfg``; its p95, decoded scales and along-route error after the last fix."""
    from navpdr.matching.match import match_walk, matching_pdr_config
    from navpdr.matching.score import score_walk

    blind = replace(walk, ref=None, ref_steps_t_s=None)
    res, track = match_walk(blind, net, cfg, matching_pdr_config("fusion"))
    s = score_walk(res.to_json(), truth, stem)
    k0 = last_fix_step(track, walk)
    arc = true_arc_m(truth, track.t_s)
    walked = res.distance_m
    along = float((walked[-1] - walked[k0]) - (arc[-1] - arc[k0]))
    sc = np.asarray(res.step_scale, dtype=np.float64)
    row = {"p95_m": round(s.error_p95_m, 2), "edge": round(s.edge_correct, 4),
           "along_error_end_m": round(along, 2), "scale_after_fix_median": round(float(np.median(sc[k0:])), 4),
           "scale_after_fix_range": [round(float(sc[k0:].min()), 4), round(float(sc[k0:].max()), 4)]}  # fmt: skip
    return row, track


def _oracle(centre: float) -> Any:
    """A ``filter_start`` whose scale centre is ``centre`` (the oracle runs)."""
    from navpdr.matching import match as match_mod

    real = match_mod.filter_start

    def start(track: Any, network: Any, cfg: Any) -> Any:
        return replace(real(track, network, cfg), scale_centre=centre)

    return start


def main() -> None:
    from navpdr.matching import MatchConfig, hmm
    from navpdr.matching.match import filter_start
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walk", type=Path, default=DEFAULT_WALK)
    ap.add_argument("--map", default=None, help="map name (default: the walk's name before its number)")
    ap.add_argument("--config", default="", help="MatchConfig overrides of the HMM runs: key=value,…")
    a = ap.parse_args()
    stem = a.walk.stem
    net = WalkNetwork.load(ROOT / "maps" / f"{a.map or stem.rsplit('-', 1)[0]}.graphml")
    walk = read_walk(a.walk)
    truth = json.loads(a.walk.with_suffix(".truth.json").read_text(encoding="utf-8"))
    cfg_pf = MatchConfig()
    cfg_hmm = MatchConfig().updated(method="hmm", **parse_config(a.config))
    out: dict[str, Any] = {"walk": stem}
    out["particle"], track = run_one(walk, net, cfg_pf, truth, stem)
    out["particle_fixes_independent"], _ = run_one(walk, net, cfg_pf.updated(gnss_bias_share=0.0), truth, stem)
    out["hmm"], _ = run_one(walk, net, cfg_hmm, truth, stem)
    k0 = last_fix_step(track, walk)
    arc = true_arc_m(truth, track.t_s)
    steps = track.step_length_m
    true_all = float((arc[-1] - arc[0]) / np.sum(steps[1:]))
    true_after = float((arc[-1] - arc[k0]) / np.sum(steps[k0 + 1 :]))
    centre = filter_start(track, net, cfg_hmm).scale_centre
    grid = hmm.scale_grid(cfg_hmm, centre)
    out["truth"] = {
        "scale_whole": round(true_all, 4),
        "scale_after_fix": round(true_after, 4),
        "last_fix_step": k0,
        "steps": len(track),
        "after_fix_m": round(float(arc[-1] - arc[k0]), 1),
    }
    out["grid"] = {"centre": round(centre, 4), "lo": round(float(grid[0]), 4), "hi": round(float(grid[-1]), 4),
                   "step": round(float(grid[1] - grid[0]), 4) if grid.size > 1 else 0.0,
                   "true_inside": bool(grid[0] <= true_after <= grid[-1])}  # fmt: skip
    rows = sorted({1, k0, (k0 + len(track)) // 2, len(track)})
    out["beam"] = beam_scales(track, net, walk, cfg_hmm, centre, rows)
    real = hmm.filter_start  # type: ignore[attr-defined]
    try:
        hmm.filter_start = _oracle(true_after)  # type: ignore[attr-defined]
        out["hmm_oracle_grid_centre"], _ = run_one(walk, net, cfg_hmm, truth, stem)
        out["hmm_oracle_one_scale"], _ = run_one(walk, net, cfg_hmm.updated(hmm_scales=1), truth, stem)
    finally:
        hmm.filter_start = real  # type: ignore[attr-defined]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
