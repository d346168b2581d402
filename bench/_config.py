"""The ``--config key=value,key=value`` option of the benchmarks: MatchConfig overrides for experiments.

The same parser as ``navpdr match --config`` (:func:`navpdr.matching.config.parse_overrides`), for every
benchmark that takes it (``bench.match_eval``, ``bench.match_ipin21``, ``bench.seed_robustness``,
``bench.independent``, ``bench.match_speed``, ``bench.match_timeline``, ``bench.filter_split``, …).
"""

from __future__ import annotations

from typing import Any


def parse_config(text: str) -> dict[str, Any]:
    """``key=value,key=value`` MatchConfig overrides ({} for ""), each value typed as its field's default."""
    from navpdr.matching.config import parse_overrides

    return parse_overrides(text)
