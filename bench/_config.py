"""The ``--config key=value,key=value`` option of the benchmarks: MatchConfig overrides for experiments.

The same parser as ``navpdr match --config`` (:func:`navpdr.matching.config.parse_overrides`), for every
benchmark that takes it (``bench.match_eval``, ``bench.match_ipin21``, ``bench.seed_robustness``,
``bench.independent``, ``bench.match_speed``, ``bench.match_timeline``, ``bench.filter_split``, …).
:func:`add_run_args` and :func:`run_config`: the one filter run the step-by-step timelines show
(``bench.match_timeline``, ``bench.turn_round_timeline``).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from navpdr.matching import MatchConfig


def parse_config(text: str) -> dict[str, Any]:
    """``key=value,key=value`` MatchConfig overrides ({} for ""), each value typed as its field's default."""
    from navpdr.matching.config import parse_overrides

    return parse_overrides(text)


def add_run_args(ap: argparse.ArgumentParser) -> None:
    """``--seed`` (the matcher's), ``--run`` (which filter run) and ``--config`` (MatchConfig overrides): the
    filter run :func:`run_config` builds."""
    ap.add_argument("--seed", type=int, default=0, help="matcher seed")
    ap.add_argument("--run", type=int, default=0, help="filter run (0 .. max_runs - 1)")
    ap.add_argument("--config", default="", help="MatchConfig overrides: key=value,key=value")


def run_config(args: argparse.Namespace, pdr_collection: dict[str, Any] | None) -> tuple[MatchConfig, bool]:
    """(config, widened): the MatchConfig of run ``args.run`` of seed ``args.seed`` with ``args.config``'s
    overrides (:func:`add_run_args`; ``MatchConfig.for_run``), the heading prior widened as ``match_walk`` widens
    it when the PDR's heading check failed (``pdr_collection``, :func:`navpdr.matching.confidence.widen_for_pdr`)."""
    from navpdr.matching import MatchConfig
    from navpdr.matching.confidence import widen_for_pdr

    cfg, widened = widen_for_pdr(MatchConfig(seed=args.seed).updated(**parse_config(args.config)), pdr_collection)
    return cfg.for_run(args.run), widened
