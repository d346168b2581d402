"""Are u-turn decisions missed when the walker turns round gradually? Walk by walk, over simulated sets.

    python -m bench.evalset --stress --stress-only turns --walks 5 --jobs 1      # gradual turns round
    python -m bench.evalset --stress --stress-only turnback --walks 5 --jobs 1   # same routes, 1-3-step turns
    python -m bench.turn_rounds --walks 5                                        # both sets, walk by walk
    python -m bench.turn_rounds --walks 10 --seed 1 --config uturn_proposal=0.2  # another filter seed, overrides

Each walk is matched as ``navpdr match`` does (:func:`navpdr.matching.match.match_walk`, filter seed 0: the
same matches as ``bench.match_eval``'s first seed) and scored against its truth (decisions paired as
``navpdr score`` does: same node, same class, within 20 s). Per walk and set: P / R of every decision, then
the true u-turn decisions (class ``u_turn``) and how many the match got, the true decisions within
:data:`NEAR_S` seconds of a turn round (``info.turn_rounds`` of the gradual twin: the same route, the same
decisions) and how many it got, and the false matched decisions within NEAR_S s of a turn round (in the
control, of the time its walker passes the twin's turn round). Matches go to ``bench/out/turn-rounds/<set>/``
(``--reuse`` scores them again without matching).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "out"
#: Seconds either side of a turn round within which a true decision counts as "near" it.
NEAR_S = 20.0
SETS = ("evalset-stress-turns", "evalset-stress-turnback")


#: MatchConfig overrides and filter seed of every match (``--config``, ``--seed``).
_CONFIG: dict[str, Any] = {}


def _match(set_dir: Path, row: dict[str, Any], cache: Path, reuse: bool) -> dict[str, Any]:
    """The match JSON of one walk (cached), with the :data:`_CONFIG` overrides."""
    out = cache / (row["walk"].replace("/", "__") + ".match.json")
    if reuse and out.exists():
        loaded: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
        return loaded
    from navpdr.matching import MatchConfig
    from navpdr.matching.match import match_walk
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    net = WalkNetwork.load(ROOT / row["map"])
    cfg = MatchConfig().updated(**_CONFIG) if _CONFIG else None
    res, _ = match_walk(read_walk(set_dir / row["walk"]), net, cfg)
    js: dict[str, Any] = res.to_json()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(js), encoding="utf-8")
    return js


def _hits(true: list[dict[str, Any]], matched: list[dict[str, Any]]) -> list[bool]:
    """For each true decision: is it paired with a matched one (as ``navpdr score`` pairs them)?"""
    return _pairs(true, matched)[0]


def _pairs(true: list[dict[str, Any]], matched: list[dict[str, Any]]) -> tuple[list[bool], list[bool]]:
    """(paired flags of the true decisions, of the matched decisions in time order), paired as ``navpdr
    score`` pairs them (:func:`navpdr.matching.score.decision_pairs`)."""
    from navpdr.matching.score import decision_pairs

    def key(d: dict[str, Any]) -> tuple[float, int, str]:
        return float(d["t"]), int(d["node"]), str(d["turn"])

    pred = [key(m) for m in sorted(matched, key=lambda d: float(d["t"]))]
    pairs = decision_pairs(pred, [key(d) for d in true])
    paired = set(pairs.values())
    return [i in paired for i in range(len(true))], [k in pairs for k in range(len(pred))]


def _round_times(truth: dict[str, Any], twin: dict[str, Any]) -> list[list[float]]:
    """The times (s) at which this walk passes the arc lengths of its twin's turns round (same route)."""
    s = np.cumsum([st["length_m"] for st in truth["steps"]])
    t = np.array([st["t"] for st in truth["steps"]])
    return [[float(np.interp(tr["s_m"], s, t))] * 2 for tr in twin["info"].get("turn_rounds", [])]


def _cache_dir() -> Path:
    """Where the matches of this configuration go: ``bench/out/turn-rounds/`` for the default."""
    if not _CONFIG:
        return OUT / "turn-rounds"
    label = ",".join(f"{k}={v}" for k, v in sorted(_CONFIG.items()))
    return OUT / "turn-rounds" / label


def walk_rows(set_name: str, walks: int, reuse: bool, rounds_from: str | None = None) -> dict[str, dict[str, Any]]:
    """Per walk of ``set_name`` (first ``walks`` per map): decision counts overall, for u-turns and near turns
    round (of this set's truth, or of the set ``rounds_from``'s twin)."""
    set_dir = OUT / set_name
    manifest = json.loads((set_dir / "manifest.json").read_text(encoding="utf-8"))
    per_map: dict[str, int] = {}
    rows: dict[str, dict[str, Any]] = {}
    for row in manifest["walks"]:
        per_map[row["map"]] = per_map.get(row["map"], 0) + 1
        if per_map[row["map"]] > walks:
            continue
        truth = json.loads((set_dir / row["truth"]).read_text(encoding="utf-8"))
        src = truth if rounds_from is None else json.loads((OUT / rounds_from / row["truth"]).read_text("utf-8"))
        rounds = [tr["t_s"] for tr in src["info"].get("turn_rounds", [])]
        match = _match(set_dir, row, _cache_dir() / set_name, reuse)
        true, matched = truth["decisions"], match.get("decisions", [])
        hit, m_ok = _pairs(true, matched)
        # near a turn round: judged on the gradual twin (the same route: the same decisions in the same order)
        near = [any(a - NEAR_S <= float(d["t"]) <= b + NEAR_S for a, b in rounds) for d in src["decisions"]]
        if len(near) != len(true):
            raise SystemExit(f"turn_rounds: {row['walk']} has other decisions than its twin in {rounds_from}")
        own = [tr["t_s"] for tr in truth["info"].get("turn_rounds", [])] or _round_times(truth, src)
        t_m = sorted(float(d["t"]) for d in matched)
        false_near = sum(
            (not ok) and any(a - NEAR_S <= tm <= b + NEAR_S for a, b in own) for tm, ok in zip(t_m, m_ok, strict=True)
        )
        uturn = [d["turn"] == "u_turn" for d in true]
        correct = sum(hit)
        rows[row["walk"]] = {
            "rounds": len(rounds),
            "true": len(true),
            "matched": len(matched),
            "correct": correct,
            "P": correct / len(matched) if matched else float("nan"),
            "R": correct / len(true) if true else float("nan"),
            "uturn_true": sum(uturn),
            "uturn_hit": sum(h and u for h, u in zip(hit, uturn, strict=True)),
            "near_true": sum(near),
            "near_hit": sum(h and n for h, n in zip(hit, near, strict=True)),
            "false_near": false_near,
        }
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--walks", type=int, default=5, help="first N walks per map (default 5)")
    ap.add_argument("--reuse", action="store_true", help="score the cached matches again without matching")
    ap.add_argument("--seed", type=int, default=0, help="filter seed (default 0)")
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")
    a = ap.parse_args(argv)
    from bench._config import parse_config

    _CONFIG.clear()
    _CONFIG.update(parse_config(a.config))
    if a.seed:
        _CONFIG["seed"] = a.seed
    for s in SETS:
        if not (OUT / s / "manifest.json").exists():
            print(f"turn_rounds: {OUT / s} is missing; see the module docstring", flush=True)
            return 2
    grad = walk_rows(SETS[0], a.walks, a.reuse)
    ctrl = walk_rows(SETS[1], a.walks, a.reuse, rounds_from=SETS[0])
    print("per walk, gradual turns round (turns) | the same routes, 1-3-step turns (turnback)")
    print(f"{'walk':<32} {'rounds':>6} | {'P%':>6} {'R%':>6} {'u-turn':>7} {'near':>7} {'false':>5} | "
          f"{'P%':>6} {'R%':>6} {'u-turn':>7} {'near':>7} {'false':>5}")  # fmt: skip
    tot = {k: [0, 0] for k in ("g_u", "g_n", "g_c", "g_f", "c_u", "c_n", "c_c", "c_f")}
    for w, g in grad.items():
        c = ctrl[w]
        print(f"{w:<32} {g['rounds']:>6} | {100 * g['P']:>6.1f} {100 * g['R']:>6.1f} "
              f"{g['uturn_hit']:>3}/{g['uturn_true']:<3} {g['near_hit']:>3}/{g['near_true']:<3} {g['false_near']:>5} | "
              f"{100 * c['P']:>6.1f} {100 * c['R']:>6.1f} {c['uturn_hit']:>3}/{c['uturn_true']:<3} "
              f"{c['near_hit']:>3}/{c['near_true']:<3} {c['false_near']:>5}")  # fmt: skip
        for pre, r in (("g", g), ("c", c)):
            for key, (h, n) in (("u", ("uturn_hit", "uturn_true")), ("n", ("near_hit", "near_true")),
                                ("c", ("correct", "true"))):  # fmt: skip
                tot[f"{pre}_{key}"][0] += r[h]
                tot[f"{pre}_{key}"][1] += r[n]
            tot[f"{pre}_f"][0] += r["false_near"]
            tot[f"{pre}_f"][1] += r["matched"] - r["correct"]
    for label, p in (("gradual", "g"), ("1-3-step", "c")):
        print(f"{label:<9} all: recall {tot[p + '_c'][0]}/{tot[p + '_c'][1]}; u-turn decisions hit "
              f"{tot[p + '_u'][0]}/{tot[p + '_u'][1]}; decisions within {NEAR_S:g} s of a turn round hit "
              f"{tot[p + '_n'][0]}/{tot[p + '_n'][1]}; false decisions within it {tot[p + '_f'][0]} of "
              f"{tot[p + '_f'][1]} false")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
