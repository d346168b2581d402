"""Configuration of the map matcher: one frozen, validated dataclass in parts (:data:`PARTS`); the same defaults
for every walk."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

from navpdr.errors import ConfigError

#: The parts of a :class:`MatchConfig` (what each field is about), in the order :meth:`MatchConfig.__str__`
#: prints them; each part validates its own fields (``MatchConfig._check_<part>``). Every field is in one.
PARTS: dict[str, tuple[str, ...]] = {
    "particles": (
        "n_particles", "seed", "resample_ess", "rough_scale", "rough_bias_deg", "rough_offset_m", "rough_gait",
        "start_sigma_m", "init_radius_min_m",
    ),
    "heading": (
        "heading_sigma_deg", "offgraph_floor", "bias_init_sigma_deg", "bias_max_deg", "bias_walk_deg",
        "relock_lik", "relock_steps", "relock_share",
    ),
    "motion": (
        "scale_prior", "scale_init_sigma", "scale_min", "scale_max", "scale_walk", "step_noise",
        "gait_init_mean", "gait_init_sigma", "gait_max", "cadence_ref_hz", "cadence_window_steps",
        "gait_step_min_m", "gait_step_max_m", "turn_sigma_deg", "turn_floor", "uturn_prob", "uturn_mid_prob",
        "lookahead_steps",
    ),
    "corners": ("corner_radius_m",),
    "gnss": (
        "gnss_max_acc_m", "gnss_min_sigma_m", "gnss_default_acc_m", "gnss_floor", "gnss_bias_share",
        "gnss_bias_tau_s",
    ),
    "pauses": ("pause_min_s", "pause_node_share", "pause_sigma_m", "pause_before_m"),
    "runs": (
        "min_runs", "max_runs", "rerun_below_loglik", "rerun_scale_sigma", "rerun_scale_min", "rerun_scale_max",
        "confidence_lag_steps",
    ),
    "alignment": (
        "align", "align_grid_m", "align_step_noise", "align_step_sigma_m", "align_heading_sigma_deg",
        "align_refit", "align_gait_mean", "align_gait_sigma", "align_slip", "align_guide_sigma_m",
    ),
}  # fmt: skip


def _need(ok: bool, part: str, msg: str) -> None:
    """Raise :class:`ConfigError` ("match config (part): msg") unless ``ok``."""
    if not ok:
        where = f" ({part})" if part else ""
        raise ConfigError(f"match config{where}: {msg}")


@dataclass(frozen=True)
class MatchConfig:
    """Parameters of the graph-constrained particle filter (see :mod:`navpdr.matching.filter`).

    Angles in degrees, distances in metres, "per step" = per detected PDR step.

    * ``n_particles``; ``seed`` of the filter's random generator (results are deterministic for a seed);
    * ``heading_sigma_deg`` spread of the von Mises heading likelihood (PDR heading noise + walking wiggle);
    * ``offgraph_floor`` likelihood floor, 0..1, so walking across a square or off the mapped ways degrades
      the weights instead of annihilating every particle;
    * ``bias_init_sigma_deg``, ``bias_max_deg``: prior of the heading bias b (PDR heading − true heading);
      ``bias_walk_deg`` its random walk per step;
    * re-lock: when the particles' weighted mean heading agreement stays below ``relock_lik`` (0..1) for
      ``relock_steps`` steps in a row, nothing explains the PDR headings (the bias has drifted away from
      every hypothesis), so a share ``relock_share`` of the particles redraw their bias to agree with the
      edge they are on (the PDR heading minus the edge's bearing, plus noise);
    * ``scale_prior`` "uniform" over [``scale_min``, ``scale_max``] or "normal" N(1, ``scale_init_sigma``)
      clipped to them: prior and bounds of the step-length scale s
      (true length / PDR length), relative to a centre that is 1 unless the PDR's median step length lies
      outside the human range [``gait_step_min_m``, ``gait_step_max_m``] (then it is moved to the nearest
      end of that range); ``scale_walk`` its random walk per step; ``step_noise`` independent relative noise
      of every step length;
    * gait slope γ (per Hz): a step's length is PDR length × s × (1 + γ (f − ``cadence_ref_hz``)), f the
      cadence of the last ``cadence_window_steps`` steps (Hz), so a PDR with one fixed step length (the
      paper method) is corrected where the walker speeds up or slows down (people take longer steps at
      higher cadence); prior N(``gait_init_mean``, ``gait_init_sigma``) within ±``gait_max``, roughened by
      ``rough_gait`` at resampling; ``gait_init_sigma`` = 0 turns the model off;
    * ``turn_sigma_deg`` spread of the heading agreement used to choose the next edge at a node,
      ``turn_floor`` the minimum share any exit gets, ``uturn_prob`` the prior of turning back at a node
      (and ``uturn_mid_prob`` per step anywhere on an edge); ``lookahead_steps`` how many of the next steps'
      headings (offline) inform the choice;
    * ``corner_radius_m``: walkers round the bends a path makes at a node, on an arc of about this radius
      (metres), so they walk r (2 tan(θ/2) − θ) less than the graph's ways through a bend of θ (θ capped
      at 120°; none for a turn back beyond 160°): a particle crossing a node moves on that much further
      (the filter), and the alignment's arc length is shortened by it across each bend of the path;
      0 walks the graph's corners as drawn;
    * ``gnss_max_acc_m`` fixes with a larger reported accuracy are ignored; ``gnss_min_sigma_m`` floor of the
      fix standard deviation; ``gnss_default_acc_m`` accuracy assumed when a fix has none; ``gnss_floor``
      likelihood floor of a fix (an outlier fix cannot wipe out the right particles);
    * ``gnss_bias_share``, ``gnss_bias_tau_s``: GNSS error is mostly slow (multipath, atmosphere: tens of
      seconds to minutes), not white. This share of each fix's variance σ² is modelled as a first-order
      Gauss-Markov error with correlation time ``gnss_bias_tau_s`` seconds, which every particle estimates
      with its own Kalman mean (Rao-Blackwellised; the variance is common to all particles), the rest as
      white noise. Sixty fixes 10 m off by the same error then pin the walk no more than one or two
      independent fixes would, and the turns the walk makes decide where it is. 0 treats every fix as
      independent;
    * ``start_sigma_m`` start uncertainty when the track does not give one; ``init_radius_min_m`` the least
      radius around the start searched for edges (the search radius is max(this, 3 σ_start));
    * ``resample_ess`` resample (systematic) when the effective sample size drops below this share of
      ``n_particles``; after resampling, copies are roughened (Gordon et al. 1993) by ``rough_scale``,
      ``rough_bias_deg`` and ``rough_offset_m`` (standard deviations) so a collapse at a turn does not leave
      only identical hypotheses;
    * ``min_runs``, ``max_runs``, ``rerun_below_loglik``: the filter runs ``min_runs`` times (never more
      than ``max_runs``; seeds ``seed``, ``seed + 1``, …) and the run with the highest evidence — the mean
      over steps of the log of the weighted mean likelihood — is kept: with a few thousand particles which
      hypotheses survive a turn is partly luck, and the evidence tells the lucky runs (three runs of 2000
      particles go as far as one run of several times as many, without their memory; measured in
      docs/matcher-core.md). A filter that lost the walk
      (its hypotheses collapsed onto a wrong street) explains the PDR headings badly from then on, so its
      evidence drops far below a good run's (≈ −0.1): while the best is below ``rerun_below_loglik``
      further runs follow, up to ``max_runs`` (offline; the online session runs them side by side); the
      odd runs (1, 3, …) widen the step-scale prior to N(1, ``rerun_scale_sigma``) within
      [``rerun_scale_min``, ``rerun_scale_max``], for a PDR whose step length is off by more than the
      default prior allows (see :meth:`for_run`);
    * ``confidence_lag_steps`` how many steps after a decision its confidence (the weight of particles that
      took the same branch within that many steps of it) is read;
    * ``align`` place the steps along the chosen path by the path-constrained alignment of
      :mod:`navpdr.matching.align` (else at the filter's smoothed distance walked): grid spacing
      ``align_grid_m``, relative step-length noise ``align_step_noise`` and absolute ``align_step_sigma_m``
      (metres) per step, heading likelihood spread ``align_heading_sigma_deg``; ``align_refit`` a second
      pass whose step scale before the first and after the last pinned step (a turn) is refitted to all the
      pins as s (1 + γ (f − ``cadence_ref_hz``)) with the prior γ ~ N(``align_gait_mean``,
      ``align_gait_sigma``) per Hz (off by default: one walk hardly tells γ, so the refit is only as good as
      that prior — one learned from the walker's earlier walks, see ``bench/match_gait_prior.py``);
      ``align_slip`` the probability per step of not moving along the path, and the same of any move up
      to three step lengths (see the module);
      ``align_guide_sigma_m`` > 0 the spread (metres) of the leash to the filter's own placement;
    * pauses: a gap between consecutive steps longer than ``pause_min_s`` seconds is a standing pause, and
      pedestrians mostly stop at crossings (a traffic light, a kerb, a look before crossing), so the filter
      and the alignment weigh where the walker stood by (floor + exp(−d²/2σ²)) / (1 + floor), d the distance
      (metres) from the point ``pause_before_m`` before the nearest intersection (a node of degree ≥ 3),
      σ = ``pause_sigma_m``; ``pause_node_share`` is the prior share of pauses made at an intersection
      (the rest spread evenly over the street), which sets the floor (:func:`navpdr.matching.pauses.pause_floor`);
      0 turns the cue off.
    """

    n_particles: int = 2000
    seed: int = 0
    heading_sigma_deg: float = 14.0
    offgraph_floor: float = 0.02
    bias_init_sigma_deg: float = 20.0
    bias_max_deg: float = 40.0
    bias_walk_deg: float = 0.3
    relock_lik: float = 0.25
    relock_steps: int = 3
    relock_share: float = 0.3
    scale_prior: str = "normal"
    scale_init_sigma: float = 0.1
    scale_min: float = 0.75
    scale_max: float = 1.35
    scale_walk: float = 0.0005
    step_noise: float = 0.04
    gait_init_mean: float = 0.0
    gait_init_sigma: float = 0.3
    gait_max: float = 0.8
    rough_gait: float = 0.02
    cadence_ref_hz: float = 1.8
    cadence_window_steps: int = 4
    gait_step_min_m: float = 0.5
    gait_step_max_m: float = 0.9
    turn_sigma_deg: float = 35.0
    turn_floor: float = 0.03
    uturn_prob: float = 0.02
    uturn_mid_prob: float = 0.0003
    lookahead_steps: int = 3
    corner_radius_m: float = 0.0
    gnss_max_acc_m: float = 25.0
    gnss_min_sigma_m: float = 3.0
    gnss_default_acc_m: float = 15.0
    gnss_floor: float = 1e-3
    gnss_bias_share: float = 0.8
    gnss_bias_tau_s: float = 60.0
    start_sigma_m: float = 10.0
    init_radius_min_m: float = 20.0
    resample_ess: float = 0.5
    rough_scale: float = 0.003
    rough_bias_deg: float = 1.0
    rough_offset_m: float = 0.0
    confidence_lag_steps: int = 5
    min_runs: int = 3
    max_runs: int = 4
    rerun_below_loglik: float = -0.2
    rerun_scale_sigma: float = 0.25
    rerun_scale_min: float = 0.6
    rerun_scale_max: float = 1.7
    align: bool = True
    align_grid_m: float = 0.25
    align_step_noise: float = 0.05
    align_step_sigma_m: float = 0.05
    align_heading_sigma_deg: float = 14.0
    align_refit: bool = False
    align_gait_mean: float = 0.0
    align_gait_sigma: float = 0.3
    align_slip: float = 0.02
    align_guide_sigma_m: float = 10.0
    pause_min_s: float = 2.0
    pause_node_share: float = 0.5
    pause_sigma_m: float = 3.0
    pause_before_m: float = 1.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, float):
                _need(math.isfinite(value), "", f"{name} must be a finite number, got {value!r}")
        for part in PARTS:
            getattr(self, f"_check_{part}")()

    # ---------------------------------------------------------------------------------- the parts
    def parts(self) -> dict[str, dict[str, object]]:
        """The configuration by part (:data:`PARTS`): part name -> {field: value}."""
        return {part: {name: getattr(self, name) for name in names} for part, names in PARTS.items()}

    def __str__(self) -> str:
        """One line per part: ``part: field=value, …``."""
        return "\n".join(
            f"{part}: " + ", ".join(f"{k}={v!r}" for k, v in values.items()) for part, values in self.parts().items()
        )

    def _check_particles(self) -> None:
        need = functools.partial(_need, part="particles")
        need(self.n_particles >= 10, msg=f"n_particles must be at least 10, got {self.n_particles}")
        need(0.0 < self.resample_ess <= 1.0, msg="resample_ess must be in (0, 1]")
        rough = min(self.rough_scale, self.rough_bias_deg, self.rough_offset_m, self.rough_gait)
        need(rough >= 0, msg="roughening must be >= 0")
        need(self.start_sigma_m > 0 and self.init_radius_min_m > 0, msg="start sigma and radius must be positive")

    def _check_heading(self) -> None:
        need = functools.partial(_need, part="heading")
        need(self.heading_sigma_deg > 0, msg="heading_sigma_deg must be positive")
        need(0.0 <= self.offgraph_floor < 1.0, msg="offgraph_floor must be in [0, 1)")
        need(self.bias_init_sigma_deg >= 0 and self.bias_walk_deg >= 0, msg="bias sigmas must be >= 0")
        need(0 < self.bias_max_deg <= 90, msg="bias_max_deg must be in (0, 90]")
        ok = 0 < self.relock_lik < 1 and self.relock_steps >= 1 and 0 <= self.relock_share <= 1
        need(ok, msg="need 0 < relock_lik < 1, relock_steps >= 1 and 0 <= relock_share <= 1")

    def _check_motion(self) -> None:
        need = functools.partial(_need, part="motion")
        need(0 < self.scale_min < 1.0 < self.scale_max, msg="need 0 < scale_min < 1 < scale_max")
        sig = min(self.scale_init_sigma, self.scale_walk, self.step_noise)
        need(sig >= 0, msg="scale sigmas must be >= 0")
        need(self.scale_prior in ("uniform", "normal"), msg="scale_prior must be 'uniform' or 'normal'")
        need(self.gait_init_sigma >= 0, msg="gait sigmas must be >= 0")
        need(abs(self.gait_init_mean) <= self.gait_max, msg="gait_init_mean must be within ±gait_max")
        need(0 < self.gait_max <= 2.0, msg="gait_max must be in (0, 2] per Hz")
        need(0.5 <= self.cadence_ref_hz <= 3.5, msg="cadence_ref_hz must be a walking cadence, 0.5..3.5 Hz")
        need(self.cadence_window_steps >= 1, msg="cadence_window_steps must be >= 1")
        need(0 < self.gait_step_min_m < self.gait_step_max_m, msg="need 0 < gait_step_min_m < gait_step_max_m")
        need(self.turn_sigma_deg > 0, msg="turn_sigma_deg must be positive")
        need(0.0 <= self.turn_floor < 1.0, msg="turn_floor must be in [0, 1)")
        uturn = 0.0 <= self.uturn_prob < 1.0 and 0.0 <= self.uturn_mid_prob < 1.0
        need(uturn, msg="u-turn probabilities in [0, 1)")
        need(self.lookahead_steps >= 1, msg="lookahead_steps must be >= 1")

    def _check_corners(self) -> None:
        _need(0.0 <= self.corner_radius_m <= 10.0, "corners", "corner_radius_m must be in [0, 10] metres")

    def _check_gnss(self) -> None:
        need = functools.partial(_need, part="gnss")
        need(self.gnss_max_acc_m > 0 and self.gnss_min_sigma_m > 0, msg="GNSS accuracies must be positive")
        need(self.gnss_default_acc_m > 0, msg="gnss_default_acc_m must be positive")
        need(0.0 < self.gnss_floor < 1.0, msg="gnss_floor must be in (0, 1)")
        need(0.0 <= self.gnss_bias_share < 1.0, msg="gnss_bias_share must be in [0, 1)")
        need(self.gnss_bias_tau_s > 0, msg="gnss_bias_tau_s must be positive seconds")

    def _check_pauses(self) -> None:
        need = functools.partial(_need, part="pauses")
        need(self.pause_min_s > 0, msg="pause_min_s must be positive seconds")
        need(0.0 <= self.pause_node_share < 1.0, msg="pause_node_share must be in [0, 1)")
        ok = self.pause_sigma_m > 0 and self.pause_before_m >= 0
        need(ok, msg="need pause_sigma_m > 0 and pause_before_m >= 0")

    def _check_runs(self) -> None:
        need = functools.partial(_need, part="runs")
        need(self.min_runs >= 1 and self.max_runs >= 1, msg="min_runs and max_runs must be >= 1")
        need(
            self.rerun_scale_sigma >= 0 and 0 < self.rerun_scale_min < 1.0 < self.rerun_scale_max,
            msg="need rerun_scale_sigma >= 0 and 0 < rerun_scale_min < 1 < rerun_scale_max",
        )
        need(self.rerun_below_loglik <= 0, msg="rerun_below_loglik must be <= 0 (a log-likelihood per step)")
        need(self.confidence_lag_steps >= 0, msg="confidence_lag_steps must be >= 0")

    def _check_alignment(self) -> None:
        need = functools.partial(_need, part="alignment")
        need(0 < self.align_grid_m <= 5.0, msg="align_grid_m must be in (0, 5] metres")
        ok = self.align_step_noise >= 0 and self.align_step_sigma_m >= 0
        need(ok, msg="align step noises must be >= 0")
        need(self.align_guide_sigma_m >= 0, msg="align_guide_sigma_m must be >= 0")
        need(0 <= self.align_slip < 0.5, msg="align_slip must be in [0, 0.5)")
        need(self.align_heading_sigma_deg > 0, msg="align_heading_sigma_deg must be positive")
        need(self.align_gait_sigma > 0, msg="align_gait_sigma must be positive (per Hz)")

    def for_run(self, run: int) -> MatchConfig:
        """The configuration of filter run ``run`` (0 = this one): seed ``seed + run``; odd runs with the
        wider step-scale prior ``rerun_scale_*`` (a walk the first run could not explain may be one whose
        PDR step length is off by 30 % or more)."""
        if run == 0:
            return self
        if run % 2 == 1:
            return replace(
                self,
                seed=self.seed + run,
                scale_init_sigma=self.rerun_scale_sigma,
                scale_min=self.rerun_scale_min,
                scale_max=self.rerun_scale_max,
            )
        return replace(self, seed=self.seed + run)
