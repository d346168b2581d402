"""A walker's gait-slope prior learned from their earlier walks (the filter's gait prior and the alignment refit).

The gait slope γ is the relative change of step length per Hz of cadence (see :class:`MatchConfig`). One
walk's cadence varies too little to tell it, but a person's γ is the same from walk to walk. Each walk's
matched estimate (``MatchResult.info["gait_slope_per_hz"]``) is a posterior mean under the filter's prior
N(μ, ``gait_init_sigma``), pulled towards μ; matching the walks again with μ set to the mean of their
estimates is the EM update of the population mean, and a few rounds converge where the walks' own evidence
puts it (``bench/match_gait_prior.py`` measures it on held-out walks). A learned prior N(μ, σ) is then used
twice: as the filter's own gait prior (``gait_init_mean``, ``gait_init_sigma``, which the online matcher uses
too) and by the offline alignment's scale refit (``align_refit``, ``align_gait_mean``, ``align_gait_sigma``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navpdr.errors import ConfigError, MatchError
from navpdr.matching.config import MatchConfig
from navpdr.matching.match import match_track
from navpdr.track import Track

#: Least spread (per Hz) given to a learned prior: a handful of walks can agree by chance.
MIN_SD_PER_HZ = 0.05


@dataclass(frozen=True)
class GaitPrior:
    """Gait-slope prior N(``mean_per_hz``, ``sd_per_hz``) learned from ``walks`` walks; ``round_means`` the
    mean estimate after each round (per Hz)."""

    mean_per_hz: float
    sd_per_hz: float
    walks: int
    round_means: tuple[float, ...]

    def config(self, base: MatchConfig | None = None) -> MatchConfig:
        """``base`` (default ``MatchConfig()``) matching under this prior (see :func:`with_gait_prior`)."""
        return with_gait_prior(base if base is not None else MatchConfig(), self.mean_per_hz, self.sd_per_hz)


def with_gait_prior(cfg: MatchConfig, mean_per_hz: float, sd_per_hz: float) -> MatchConfig:
    """``cfg`` with the gait prior N(mean, sd) per Hz as the filter's prior and the alignment refit's
    (``align_refit`` on). ConfigError (from :class:`MatchConfig`) for sd <= 0 or a mean beyond ±``gait_max``."""
    mean, sd = float(mean_per_hz), float(sd_per_hz)
    return cfg.updated(
        gait_init_mean=mean,
        gait_init_sigma=sd,
        align_refit=True,
        align_gait_mean=mean,
        align_gait_sigma=sd,
    )


@dataclass(frozen=True)
class PooledSlopes:
    """The walks' gait-slope estimates pooled: ``mean_per_hz`` and ``sd_per_hz`` (step-scale change per Hz of
    cadence deviation) and ``count``, the walks that gave an estimate."""

    mean_per_hz: float
    sd_per_hz: float
    count: int


def pool_gait_slopes(estimates: Sequence[float | None]) -> PooledSlopes:
    """The mean, sd and count (:class:`PooledSlopes`) of the walks' gait-slope estimates per Hz (None: a walk
    whose cadence hardly varied); sd with Bessel's correction, at least :data:`MIN_SD_PER_HZ`. Raises
    MatchError with fewer than two."""
    est = np.array([e for e in estimates if e is not None and np.isfinite(e)], dtype=np.float64)
    if est.size < 2:
        raise MatchError(f"a gait prior needs at least two walks whose cadence varies, got {est.size}; give more walks")
    return PooledSlopes(float(est.mean()), max(float(est.std(ddof=1)), MIN_SD_PER_HZ), int(est.size))


def learn_gait_prior(
    walks: Sequence[tuple[Track, Any, Any]],
    config: MatchConfig | None = None,
    rounds: int = 3,
    progress: Callable[[int, int], None] | None = None,
) -> GaitPrior:
    """Learn a gait prior from ``walks`` = (track, WalkNetwork, GNSS fixes or None) by ``rounds`` rounds of
    matching (see the module); ``progress(round, walk)`` (1-based) is called before each match."""
    if rounds < 1:
        raise ConfigError(f"rounds must be at least 1, got {rounds}")
    if len(walks) < 2:
        raise MatchError(f"a gait prior needs at least two walks, got {len(walks)}; give more walks")
    cfg = config if config is not None else MatchConfig()
    if cfg.motion.gait_init_sigma <= 0:
        raise MatchError("the gait model is off (gait_init_sigma = 0): nothing to learn a gait prior from")
    mu, means = cfg.motion.gait_init_mean, []
    for r in range(1, rounds + 1):
        est = []
        for i, (track, network, gnss) in enumerate(walks, 1):
            if progress is not None:
                progress(r, i)
            res = match_track(track, network, gnss, cfg.updated(gait_init_mean=mu))
            est.append(res.info.get("gait_slope_per_hz"))
        pooled = pool_gait_slopes(est)
        mu = float(np.clip(pooled.mean_per_hz, -cfg.motion.gait_max, cfg.motion.gait_max))
        means.append(mu)
    return GaitPrior(mu, pooled.sd_per_hz, pooled.count, tuple(means))
