"""The shipped demo walk matched with MatchConfig overrides and scored, as the README's two commands do.

    python -m bench.demo_walk                                   # = navpdr match ... --json, then navpdr score
    python -m bench.demo_walk --config uturn_mid_proposal=0.03  # the same with overrides

Matches ``routes/kusatsu-bkc-walk.csv`` on ``maps/kusatsu.graphml`` with ``navpdr match``'s pipeline
(:func:`navpdr.matching.match.match_walk`, the default PDR) and scores it against
``routes/kusatsu-bkc-walk.truth.json`` with :func:`navpdr.matching.score.score_walk` (what ``navpdr score``
prints): share of steps on the right edge, decision P / R, position p95. Without overrides the figures are
those of the two CLI commands.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")
    ap.add_argument("--seed", type=int, default=0, help="matcher seed (default 0, as navpdr match)")
    a = ap.parse_args(argv)
    from bench._config import parse_config
    from navpdr.matching import MatchConfig
    from navpdr.matching.match import match_walk
    from navpdr.matching.score import score_walk
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    cfg = MatchConfig(seed=a.seed).updated(**parse_config(a.config))
    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    res, _ = match_walk(read_walk(ROOT / "routes" / "kusatsu-bkc-walk.csv"), net, cfg)
    truth = json.loads((ROOT / "routes" / "kusatsu-bkc-walk.truth.json").read_text(encoding="utf-8"))
    match = json.loads(json.dumps(res.to_json()))  # as navpdr match --json writes it
    w = score_walk(match, truth, "kusatsu-bkc-walk")
    print(f"edge {100 * w.edge_correct:.1f} %, P / R {100 * w.precision:.1f} / {100 * w.recall:.1f} % "
          f"({w.decisions_correct} of {w.decisions_matched} matched, {w.decisions_true} true), "
          f"p50 / p95 {w.error_p50_m:.2f} / {w.error_p95_m:.2f} m")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
