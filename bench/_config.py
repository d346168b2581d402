"""The ``--config key=value,key=value`` option of the benchmarks: MatchConfig overrides for experiments.

One parser for every benchmark that takes it (``bench.match_eval``, ``bench.match_ipin21``,
``bench.seed_robustness``, ``bench.independent``, ``bench.match_speed``, ``bench.match_timeline``,
``bench.filter_split``): each value is typed as its field's default (a bool from true/yes/1, anything else
false); a name no part of :class:`~navpdr.matching.MatchConfig` has is a ConfigError.
"""

from __future__ import annotations

from typing import Any


def typed(default: Any, text: str) -> Any:
    """``text`` as the type of ``default`` (a bool from true/yes/1, case-insensitive)."""
    if isinstance(default, bool):
        return text.strip().lower() in ("1", "true", "yes")
    return type(default)(text)


def parse_config(text: str) -> dict[str, Any]:
    """``key=value,key=value`` MatchConfig overrides ({} for ""), each value typed as its field's default."""
    from navpdr.matching import MatchConfig

    default = MatchConfig().flat()
    out: dict[str, Any] = {}
    for kv in (t for t in text.split(",") if t):
        k, v = kv.split("=", 1)
        MatchConfig.part_of(k)  # ConfigError for a name no part has
        out[k] = typed(default[k], v)
    return out
