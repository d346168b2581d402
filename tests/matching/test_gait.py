"""Gait-slope prior learned across walks (navpdr.matching.gait)."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import ConfigError, MatchError
from navpdr.matching import MatchConfig
from navpdr.matching.gait import MIN_SD_PER_HZ, GaitPrior, learn_gait_prior, pool_gait_slopes


def test_pool_takes_mean_and_sample_sd_of_the_walks_that_gave_one() -> None:
    pooled = pool_gait_slopes([0.1, None, 0.3, float("nan"), 0.2])
    mean, sd, count = pooled.mean_per_hz, pooled.sd_per_hz, pooled.count
    assert count == 3
    assert mean == pytest.approx(0.2, abs=1e-12)
    assert sd == pytest.approx(0.1, abs=1e-12)  # sqrt(((0.1)^2 + 0 + (0.1)^2) / 2)
    assert pool_gait_slopes([0.25, 0.25]).sd_per_hz == MIN_SD_PER_HZ  # walks that agree by chance


def test_pool_needs_two_estimates() -> None:
    with pytest.raises(MatchError, match="at least two walks"):
        pool_gait_slopes([0.3, None])


def test_learning_refuses_what_it_cannot_learn_from() -> None:
    track = object()
    with pytest.raises(MatchError, match="at least two walks"):
        learn_gait_prior([(track, None, None)])  # type: ignore[list-item]
    with pytest.raises(MatchError, match="gait model is off"):
        learn_gait_prior([(track, None, None)] * 2, MatchConfig().updated(gait_init_sigma=0.0))  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="rounds"):
        learn_gait_prior([(track, None, None)] * 2, rounds=0)  # type: ignore[list-item]


def test_a_prior_configures_the_filter_and_the_refit() -> None:
    cfg = GaitPrior(0.31, 0.12, 40, (0.22, 0.3, 0.31)).config(MatchConfig(seed=4))
    assert (cfg.motion.gait_init_mean, cfg.motion.gait_init_sigma) == (0.31, 0.12)
    al = cfg.alignment
    assert (al.align_refit, al.align_gait_mean, al.align_gait_sigma, cfg.seed) == (True, 0.31, 0.12, 4)
    assert np.isclose(MatchConfig().motion.gait_init_mean, 0.0)  # the defaults are untouched


def test_a_prior_out_of_range_is_refused() -> None:
    with pytest.raises(ConfigError, match="align_gait_sigma"):
        GaitPrior(0.3, 0.0, 2, (0.3,)).config()
    with pytest.raises(ConfigError, match="gait_init_mean"):
        GaitPrior(1.5, 0.1, 2, (1.5,)).config()
