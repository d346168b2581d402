"""The run rule's choice (:func:`navpdr.matching.core.choose_run`) and the wide-prior runs' margin."""

from __future__ import annotations

import pytest

from navpdr.errors import ConfigError
from navpdr.matching import MatchConfig
from navpdr.matching.core import choose_run


def test_the_highest_evidence_is_kept_the_last_of_equal_ones() -> None:
    cfg = MatchConfig()
    assert choose_run([-0.05, -0.04, -0.06], cfg) == 1
    assert choose_run([-0.05, -0.05, -0.05], cfg) == 2


def test_a_wide_prior_run_needs_the_margin_to_replace_a_default_prior_one() -> None:
    cfg = MatchConfig().updated(rerun_wide_margin=0.003)
    # run 1 (wide prior) is 0.002 per step better than run 0: not enough; run 2 (default prior) wins by any amount
    assert choose_run([-0.0500, -0.0480, -0.0510], cfg) == 0
    assert choose_run([-0.0500, -0.0480, -0.0499], cfg) == 2
    # decisively better (by the margin or more): kept
    assert choose_run([-0.0500, -0.0470, -0.0510], cfg) == 1
    # a lost first run (far below the rest) is still replaced by the wide one
    assert choose_run([-0.5, -0.05, -0.06], cfg) == 1


def test_the_margin_does_not_apply_between_default_prior_runs_or_after_a_wide_one_is_kept() -> None:
    cfg = MatchConfig().updated(rerun_wide_margin=0.01, min_runs=4, max_runs=4)
    assert choose_run([-0.06, -0.05, -0.059, -0.045], cfg) == 3  # run 3 (wide) beats run 0 by 0.015
    assert choose_run([-0.06, -0.055, -0.0595, -0.058], cfg) == 2  # runs 1 and 3 short of the margin


def test_the_margin_default_is_zero_and_it_is_validated() -> None:
    assert MatchConfig().runs.rerun_wide_margin == 0.0
    with pytest.raises(ConfigError):
        MatchConfig().updated(rerun_wide_margin=-0.001)
