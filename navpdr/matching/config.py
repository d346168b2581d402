"""Configuration of the map matcher: :class:`MatchConfig`, a seed and one frozen part per model.

Each part (:class:`Particles`, :class:`Heading`, :class:`Motion`, :class:`Corners`, :class:`Gnss`,
:class:`Pauses`, :class:`Runs`, :class:`Alignment`, :class:`Decoding`, :class:`Hmm`) holds the parameters of
one piece of the model, validates itself when built (a :class:`~navpdr.errors.ConfigError` "match config
(part): …"), prints itself (``part: field=value, …``) and, where the filter's compiled kernels use it, hands
them its own entries (:meth:`Part.kernel`, merged into :class:`navpdr.matching._kernels.KernelParams`). A new
model term is a field of its part (with its check and, for the kernels, its ``kernel`` entry) and the kernel
that reads it.

Build a configuration by part, ``MatchConfig(seed=1, motion=Motion(scale_min=0.6))``, or change named fields
of a whole one with :meth:`MatchConfig.updated` (``MatchConfig().updated(n_particles=500, min_runs=1)``;
every field name is in exactly one part). Angles in degrees, distances in metres, times in seconds, "per
step" = per detected PDR step; the same defaults for every walk.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

from navpdr.errors import ConfigError


def _need(ok: bool, part: str, msg: str) -> None:
    """Raise :class:`ConfigError` ("match config (part): msg") unless ``ok``."""
    if not ok:
        raise ConfigError(f"match config ({part}): {msg}")


class Part:
    """What every part of a :class:`MatchConfig` does: check its fields (finite numbers, then its own
    :meth:`check`) when built, print itself, list its values and give the kernels their entries."""

    NAME: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for name, value in self.values().items():
            if isinstance(value, float):
                _need(math.isfinite(value), self.NAME, f"{name} must be a finite number, got {value!r}")
        self.check()

    def check(self) -> None:
        """Raise :class:`ConfigError` for a value out of range (each part its own rules)."""

    def values(self) -> dict[str, object]:
        """{field: value} in declaration order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]

    def kernel(self) -> dict[str, float]:
        """This part's entries of :class:`~navpdr.matching._kernels.KernelParams` (none by default)."""
        return {}

    def __str__(self) -> str:
        """``part: field=value, …``."""
        return f"{self.NAME}: " + ", ".join(f"{k}={v!r}" for k, v in self.values().items())


@dataclass(frozen=True)
class Particles(Part):
    """The particle cloud: ``n_particles``; ``resample_ess`` resample (systematic) when the effective sample
    size drops below this share of ``n_particles``; after resampling, copies are roughened (Gordon et al.
    1993) by ``rough_scale`` (step scale), ``rough_bias_deg``, ``rough_offset_m`` and ``rough_gait`` (per Hz)
    standard deviations, so a collapse at a turn does not leave only identical hypotheses;
    ``start_sigma_m`` start uncertainty (metres) when the track gives none; ``init_radius_min_m`` the least
    radius around the start searched for edges (the search radius is max(this, 3 σ_start)). ``adapt_min`` > 0: an
    adaptive particle count — only that many particles are stepped while the walk is simple (99 % of the weight
    on one edge and direction, no particle there within ``adapt_near_m`` metres of the node ahead), all
    ``n_particles`` at junctions and while hypotheses spread over edges (:func:`navpdr.matching._kernels.target_count`);
    0 (or at least ``n_particles``) steps all of them every step."""

    NAME: ClassVar[str] = "particles"
    n_particles: int = 2000
    resample_ess: float = 0.5
    rough_scale: float = 0.003
    rough_bias_deg: float = 1.0
    rough_offset_m: float = 0.0
    rough_gait: float = 0.02
    start_sigma_m: float = 10.0
    init_radius_min_m: float = 20.0
    adapt_min: int = 0
    adapt_near_m: float = 10.0

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.n_particles >= 10, msg=f"n_particles must be at least 10, got {self.n_particles}")
        need(0.0 < self.resample_ess <= 1.0, msg="resample_ess must be in (0, 1]")
        rough = min(self.rough_scale, self.rough_bias_deg, self.rough_offset_m, self.rough_gait)
        need(rough >= 0, msg="roughening must be >= 0")
        need(self.start_sigma_m > 0 and self.init_radius_min_m > 0, msg="start sigma and radius must be positive")
        adapt_ok = self.adapt_min == 0 or self.adapt_min >= 10
        need(adapt_ok and self.adapt_near_m >= 0, msg="adapt_min must be 0 or at least 10, adapt_near_m >= 0")

    def kernel(self) -> dict[str, float]:
        return {
            "rough_scale": self.rough_scale,
            "rough_bias": self.rough_bias_deg,
            "rough_off": self.rough_offset_m,
            "rough_gait": self.rough_gait,
            "adapt_min": float(self.adapt_min),
            "adapt_near": self.adapt_near_m,
        }


@dataclass(frozen=True)
class Heading(Part):
    """The heading model: the PDR heading ψ = true heading + bias b + noise.

    ``heading_sigma_deg`` spread of the von Mises heading likelihood (PDR heading noise + walking wiggle);
    ``offgraph_floor`` likelihood floor, 0..1, so walking across a square or off the mapped ways degrades
    the weights instead of annihilating every particle; ``bias_init_sigma_deg``, ``bias_max_deg`` prior of
    the bias b (PDR heading − true heading), ``bias_walk_deg`` its random walk per step; re-lock: when the
    particles' weighted mean heading agreement stays below ``relock_lik`` (0..1) for ``relock_steps`` steps
    in a row, nothing explains the PDR headings (the bias has drifted away from every hypothesis), so a
    share ``relock_share`` of the particles redraw their bias to agree with the edge they are on (the PDR
    heading minus the edge's bearing, plus noise)."""

    NAME: ClassVar[str] = "heading"
    heading_sigma_deg: float = 14.0
    offgraph_floor: float = 0.02
    bias_init_sigma_deg: float = 20.0
    bias_max_deg: float = 40.0
    bias_walk_deg: float = 0.3
    relock_lik: float = 0.25
    relock_steps: int = 3
    relock_share: float = 0.3

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.heading_sigma_deg > 0, msg="heading_sigma_deg must be positive")
        need(0.0 <= self.offgraph_floor < 1.0, msg="offgraph_floor must be in [0, 1)")
        need(self.bias_init_sigma_deg >= 0 and self.bias_walk_deg >= 0, msg="bias sigmas must be >= 0")
        need(0 < self.bias_max_deg <= 90, msg="bias_max_deg must be in (0, 90]")
        ok = 0 < self.relock_lik < 1 and self.relock_steps >= 1 and 0 <= self.relock_share <= 1
        need(ok, msg="need 0 < relock_lik < 1, relock_steps >= 1 and 0 <= relock_share <= 1")

    def kernel(self) -> dict[str, float]:
        return {
            "k_head": 1.0 / math.radians(self.heading_sigma_deg) ** 2,  # von Mises κ, 1/rad²
            "bias_walk": self.bias_walk_deg,
            "bias_max": self.bias_max_deg,
            "relock_lik": self.relock_lik,
            "relock_steps": float(self.relock_steps),
            "relock_share": self.relock_share,
            "off_floor": self.offgraph_floor,
            # a heading spread evenly over a half circle, relative to the peak of this likelihood's density
            "tr_height": math.radians(self.heading_sigma_deg) * math.sqrt(2.0 / math.pi),
        }


@dataclass(frozen=True)
class Motion(Part):
    """How a particle moves: step length and the way it takes at a node.

    ``scale_prior`` "uniform" over [``scale_min``, ``scale_max``] or "normal" N(1, ``scale_init_sigma``)
    clipped to them: prior and bounds of the step-length scale s (true length / PDR length), relative to a
    centre that is 1 unless the PDR's median step length lies outside the human range [``gait_step_min_m``,
    ``gait_step_max_m``] (then it is moved to the nearest end of that range); ``scale_walk`` its random walk
    per step; ``step_noise`` independent relative noise of every step length. Gait slope γ (per Hz): a
    step's length is PDR length × s × (1 + γ (f − ``cadence_ref_hz``)), f the cadence of the last
    ``cadence_window_steps`` steps (Hz), so a PDR with one fixed step length (the paper method) is corrected
    where the walker speeds up or slows down (people take longer steps at higher cadence); prior
    N(``gait_init_mean``, ``gait_init_sigma``) within ±``gait_max``; ``gait_init_sigma`` = 0 turns the
    model off. At a node: ``turn_sigma_deg`` spread of the heading agreement used to choose the next edge,
    ``turn_floor`` the least share any exit gets, ``uturn_prob`` the prior of turning back (and
    ``uturn_mid_prob`` per step anywhere on an edge); ``lookahead_steps`` how many of the next steps'
    headings inform the choice. Turn-back proposals (importance sampling: the model is unchanged, the weight
    is multiplied by prior / proposal of the move drawn): ``uturn_mid_proposal`` > ``uturn_mid_prob`` draws
    a mid-edge turn back with up to that per-step probability, reached when the corrected look-ahead heading
    points straight back along the edge (:func:`navpdr.matching._kernels._mid_proposal`); ``uturn_proposal``
    > 0 draws the exit at a node with that turn-back prior instead of ``uturn_prob``. 0: drawn from the
    prior (off).

    Turning round (``turn_round_steps`` > 0; 0: off, turn backs are taken at a point in no time): a turn
    back — the exit back along the arrival edge at a node (always at a dead end) or the mid-edge one — starts
    a turn in progress instead of reversing the particle at once. For at most ``turn_round_steps`` steps the
    particle advances ``turn_round_advance`` of each step (0: on the spot) along its arrival direction, and its
    heading likelihood is that of the nearest bearing on the sweep from the arrival bearing round to the
    reverse one (either side until the corrected heading has turned 45° off the arrival bearing, then that
    side), so a side way it sweeps past does not judge it. It leaves the turn reversed once the corrected
    heading is within ``turn_round_tol_deg`` of the reverse bearing (then walks that step back), else
    after ``turn_round_steps`` steps it goes on as it arrived (reversed at a dead end). With the mode on, the
    turn-back exit's heading agreement is that of the nearest bearing turned at least 90° off the arrival
    bearing (a walker starting to turn round heads sideways first); ``turn_round_mid_prob`` adds a per-step
    probability of starting a turn round mid-edge, times the same agreement of the corrected look-ahead
    heading (the model's own transition, no weight correction), except within ``turn_round_mid_clear_m``
    metres of the node ahead (0: everywhere), where the node's exit rule, reading the same look-ahead
    heading, takes the turn back at the node. The settling end
    (``turn_round_settle_steps`` S > 0; 0: off, the end above): the turn ends only once the corrected heading
    has turned 45° off the arrival bearing and then less than ``turn_round_settle_rate_deg`` (degrees per
    step) for S steps, and the particle leaves by the way the settled heading is within
    ``turn_round_tol_deg`` of — at a node any of its ways (back, a side way, on), mid-edge back or on — walking
    on the settled steps but the first; after ``turn_round_steps`` steps by the way the heading agrees with,
    else as it arrived. ``turn_round_settle_stride`` 1 takes that rate over a stride (two steps: the heading
    turned at most twice the rate since the step before the last), so the sway of a walker's step-by-step
    heading from one foot to the other does not count as turning; 0: step to step.
    ``turn_round_quick_steps`` Q > 0 ends a turn whose corrected heading is within ``turn_round_tol_deg`` of
    the reverse bearing in its first Q steps (the step it started on the first) at once, by the way that
    heading agrees with (a quick turn back: the walker is already walking back, there is nothing to wait
    for); 0: off. ``turn_round_settle_give_up`` 1: a turn whose heading has settled on no way ends there, the
    particle going on as it arrived (it was no turn round here; it no longer explains every heading by the
    sweep until ``turn_round_steps``); 0: it goes on turning. ``turn_round_give_up_walk`` 1 (with the give-up
    on): a particle so given up also walks on the steps it spent turning, at the step's length (m), since
    the walker was walking on; 0: off, it resumes where it waited."""

    NAME: ClassVar[str] = "motion"
    scale_prior: str = "normal"
    scale_init_sigma: float = 0.1
    scale_min: float = 0.75
    scale_max: float = 1.35
    scale_walk: float = 0.0005
    step_noise: float = 0.04
    gait_init_mean: float = 0.0
    gait_init_sigma: float = 0.3
    gait_max: float = 0.8
    cadence_ref_hz: float = 1.8
    cadence_window_steps: int = 4
    gait_step_min_m: float = 0.5
    gait_step_max_m: float = 0.9
    turn_sigma_deg: float = 35.0
    turn_floor: float = 0.03
    uturn_prob: float = 0.02
    uturn_mid_prob: float = 0.0003
    lookahead_steps: int = 3
    uturn_mid_proposal: float = 0.0
    uturn_proposal: float = 0.0
    turn_round_steps: int = 0
    turn_round_advance: float = 0.0
    turn_round_tol_deg: float = 30.0
    turn_round_mid_prob: float = 0.0
    turn_round_mid_clear_m: float = 0.0
    turn_round_settle_steps: int = 0
    turn_round_settle_rate_deg: float = 8.0
    turn_round_settle_stride: int = 0
    turn_round_quick_steps: int = 0
    turn_round_settle_give_up: int = 0
    turn_round_give_up_walk: int = 0

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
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
        proposal = 0.0 <= self.uturn_mid_proposal < 1.0 and 0.0 <= self.uturn_proposal < 1.0
        need(proposal, msg="u-turn proposals in [0, 1)")
        need(self.uturn_mid_prob > 0 or self.uturn_mid_proposal == 0, msg="uturn_mid_proposal needs uturn_mid_prob > 0")
        need(self.uturn_prob > 0 or self.uturn_proposal == 0, msg="uturn_proposal needs uturn_prob > 0")
        need(self.lookahead_steps >= 1, msg="lookahead_steps must be >= 1")
        need(0 <= self.turn_round_steps <= 60, msg="turn_round_steps must be in [0, 60] (0: off)")
        need(0.0 <= self.turn_round_advance <= 1.0, msg="turn_round_advance must be in [0, 1]")
        need(0.0 < self.turn_round_tol_deg <= 90.0, msg="turn_round_tol_deg must be in (0, 90]")
        need(0.0 <= self.turn_round_mid_prob < 1.0, msg="turn_round_mid_prob must be in [0, 1)")
        need(self.turn_round_mid_clear_m >= 0.0, msg="turn_round_mid_clear_m must be >= 0 (metres)")
        need(0 <= self.turn_round_settle_steps <= 20, msg="turn_round_settle_steps must be in [0, 20] (0: off)")
        need(0.0 < self.turn_round_settle_rate_deg <= 45.0, msg="turn_round_settle_rate_deg must be in (0, 45]")
        need(self.turn_round_settle_stride in (0, 1), msg="turn_round_settle_stride must be 0 or 1")
        need(0 <= self.turn_round_quick_steps <= 10, msg="turn_round_quick_steps must be in [0, 10] (0: off)")
        need(self.turn_round_settle_give_up in (0, 1), msg="turn_round_settle_give_up must be 0 or 1")
        need(self.turn_round_give_up_walk in (0, 1), msg="turn_round_give_up_walk must be 0 or 1")

    def kernel(self) -> dict[str, float]:
        return {
            "k_turn": 1.0 / math.radians(self.turn_sigma_deg) ** 2,  # von Mises κ, 1/rad²
            "scale_walk": self.scale_walk,
            "step_noise": self.step_noise,
            "uturn_mid": self.uturn_mid_prob,
            "uturn": self.uturn_prob,
            "uturn_mid_q": self.uturn_mid_proposal,
            "uturn_q": self.uturn_proposal,
            "turn_floor": self.turn_floor,
            "gait_max": self.gait_max,
            "tr_steps": float(self.turn_round_steps),
            "tr_adv": self.turn_round_advance,
            "tr_tol": self.turn_round_tol_deg,
            "tr_mid": self.turn_round_mid_prob,
            "tr_mid_clear": self.turn_round_mid_clear_m,
            "tr_settle": float(self.turn_round_settle_steps),
            "tr_rate": self.turn_round_settle_rate_deg,
            "tr_stride": float(self.turn_round_settle_stride),
            "tr_quick": float(self.turn_round_quick_steps),
            "tr_give_up": float(self.turn_round_settle_give_up),
            "tr_give_up_walk": float(self.turn_round_give_up_walk),
        }


@dataclass(frozen=True)
class Corners(Part):
    """``corner_radius_m``: walkers round the bends a path makes at a node, on an arc of about this radius
    (metres), so they walk r (2 tan(θ/2) − θ) less than the graph's ways through a bend of θ (θ capped at
    120°; none for a turn back beyond 160°): a particle crossing a node moves on that much further (the
    filter), and the alignment's arc length is shortened by it across each bend of the path; 0 walks the
    graph's corners as drawn."""

    NAME: ClassVar[str] = "corners"
    corner_radius_m: float = 0.0

    def check(self) -> None:
        _need(0.0 <= self.corner_radius_m <= 10.0, self.NAME, "corner_radius_m must be in [0, 10] metres")

    def kernel(self) -> dict[str, float]:
        return {"corner_r": self.corner_radius_m}


@dataclass(frozen=True)
class Gnss(Part):
    """The GNSS fixes: ``gnss_max_acc_m`` fixes with a larger reported accuracy are ignored;
    ``gnss_min_sigma_m`` floor of the fix standard deviation; ``gnss_default_acc_m`` accuracy assumed when a
    fix has none; ``gnss_floor`` likelihood floor of a fix (an outlier fix cannot wipe out the right
    particles). ``gnss_bias_share``, ``gnss_bias_tau_s``: GNSS error is mostly slow (multipath, atmosphere:
    tens of seconds to minutes), not white. This share of each fix's variance σ² is modelled as a
    first-order Gauss-Markov error with correlation time ``gnss_bias_tau_s`` seconds, which every particle
    estimates with its own Kalman mean (Rao-Blackwellised; the variance is common to all particles), the
    rest as white noise. Many fixes off by the same error then pin the walk no more than a few independent
    fixes would, and the turns the walk makes decide where it is. 0 treats every fix as independent.

    An opt-in guard keeps one fix's along-track error out of the step scale (docs/server.md, i21m):
    ``gnss_along_inflate`` k > 1 (1: off) makes the slow error's stationary variance k times larger along
    the travel direction while the walk is straight — the mean PDR bearings of the older and the newer
    ``gnss_straight_steps`` of the last 2 × that many steps differ by less than ``gnss_straight_deg`` degrees
    (:class:`navpdr.matching.gnss_along.AlongTrackGnss`).

    ``gnss_undo_receiver``: a walk's fixes are matched with the receiver lag and smoothing its PDR learned
    undone, when that is determined (:func:`navpdr.matching.receiver.undo_receiver`; off: the fixes as
    recorded)."""

    NAME: ClassVar[str] = "gnss"
    gnss_max_acc_m: float = 25.0
    gnss_min_sigma_m: float = 3.0
    gnss_default_acc_m: float = 15.0
    gnss_floor: float = 1e-3
    gnss_bias_share: float = 0.8
    gnss_bias_tau_s: float = 60.0
    gnss_along_inflate: float = 1.0
    gnss_undo_receiver: bool = True
    gnss_straight_steps: int = 10
    gnss_straight_deg: float = 20.0

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.gnss_max_acc_m > 0 and self.gnss_min_sigma_m > 0, msg="GNSS accuracies must be positive")
        need(self.gnss_along_inflate >= 1.0, msg="gnss_along_inflate must be >= 1 (1: off)")
        need(self.gnss_straight_steps >= 1, msg="gnss_straight_steps must be >= 1")
        need(0.0 < self.gnss_straight_deg <= 180.0, msg="gnss_straight_deg must be in (0, 180] degrees")
        need(self.gnss_default_acc_m > 0, msg="gnss_default_acc_m must be positive")
        need(0.0 < self.gnss_floor < 1.0, msg="gnss_floor must be in (0, 1)")
        need(0.0 <= self.gnss_bias_share < 1.0, msg="gnss_bias_share must be in [0, 1)")
        need(self.gnss_bias_tau_s > 0, msg="gnss_bias_tau_s must be positive seconds")

    def kernel(self) -> dict[str, float]:
        return {"gnss_floor": self.gnss_floor}


@dataclass(frozen=True)
class Pauses(Part):
    """Standing pauses: a gap between consecutive steps longer than ``pause_min_s`` seconds is a pause, and
    pedestrians mostly stop at crossings (a traffic light, a kerb, a look before crossing), so the filter
    and the alignment weigh where the walker stood by (floor + exp(−d²/2σ²)) / (1 + floor), d the distance
    (metres) from the point ``pause_before_m`` before the nearest intersection (a node of degree ≥ 3),
    σ = ``pause_sigma_m``; ``pause_node_share`` is the prior share of pauses made at an intersection (the
    rest spread evenly over the street), which sets the floor (:func:`navpdr.matching.pauses.pause_floor`);
    0 turns the cue off. A pause of the phone's sensors (``Track.sensor_gaps_s``) is no standing pause: the
    walker may have walked on through it at their cadence, unseen, which the step after it adds with a
    relative spread ``unseen_walk_sd`` (:func:`navpdr.matching.pauses.unseen_walk_m`)."""

    NAME: ClassVar[str] = "pauses"
    pause_min_s: float = 2.0
    pause_node_share: float = 0.5
    pause_sigma_m: float = 3.0
    pause_before_m: float = 1.0
    unseen_walk_sd: float = 0.5

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.pause_min_s > 0, msg="pause_min_s must be positive seconds")
        need(self.unseen_walk_sd >= 0, msg="unseen_walk_sd must be 0 or more")
        need(0.0 <= self.pause_node_share < 1.0, msg="pause_node_share must be in [0, 1)")
        ok = self.pause_sigma_m > 0 and self.pause_before_m >= 0
        need(ok, msg="need pause_sigma_m > 0 and pause_before_m >= 0")

    def kernel(self) -> dict[str, float]:
        from navpdr.matching.pauses import pause_floor

        return {
            "pause_sigma": self.pause_sigma_m,
            "pause_before": self.pause_before_m,
            "pause_floor": pause_floor(self.pause_node_share, self.pause_sigma_m),  # nan: cue off
            "unseen_sd": self.unseen_walk_sd,
        }


@dataclass(frozen=True)
class Runs(Part):
    """Filter runs and the run rule: the filter runs ``min_runs`` times (never more than ``max_runs``; seeds
    ``seed``, ``seed + 1``, …) and the run with the highest evidence — the mean over steps of the log of the
    weighted mean likelihood — is kept: with a few thousand particles which hypotheses survive a turn is
    partly luck, and the evidence tells the lucky runs (docs/matcher-core.md has the measurements). A filter
    that lost the walk (its hypotheses collapsed onto a wrong street) explains the PDR headings badly from
    then on, so its evidence drops far below a good run's: while the best is below ``rerun_below_loglik``
    (per step) further runs follow, up to ``max_runs`` (offline; the online session runs them side by
    side); the odd runs (1, 3, …) widen the step-scale prior to N(1, ``rerun_scale_sigma``) within
    [``rerun_scale_min``, ``rerun_scale_max``], for a PDR whose step length is off by more than the default
    prior allows (see :meth:`MatchConfig.for_run`), and such a run replaces a default-prior one only with an
    evidence at least ``rerun_wide_margin`` (per step) higher; ``confidence_lag_steps`` how many steps after a
    decision its confidence (the weight of particles that took the same branch within that many steps of
    it) is read, ``confidence_window_steps`` how many steps before it that weight's ancestry is searched for
    the node (the online session keeps that many rows more of each run)."""

    NAME: ClassVar[str] = "runs"
    min_runs: int = 3
    max_runs: int = 4
    rerun_below_loglik: float = -0.2
    rerun_scale_sigma: float = 0.25
    rerun_scale_min: float = 0.6
    rerun_scale_max: float = 1.7
    rerun_wide_margin: float = 0.0
    confidence_lag_steps: int = 5
    confidence_window_steps: int = 40

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.min_runs >= 1 and self.max_runs >= 1, msg="min_runs and max_runs must be >= 1")
        need(
            self.rerun_scale_sigma >= 0 and 0 < self.rerun_scale_min < 1.0 < self.rerun_scale_max,
            msg="need rerun_scale_sigma >= 0 and 0 < rerun_scale_min < 1 < rerun_scale_max",
        )
        need(self.rerun_below_loglik <= 0, msg="rerun_below_loglik must be <= 0 (a log-likelihood per step)")
        need(self.rerun_wide_margin >= 0, msg="rerun_wide_margin must be >= 0 (a log-likelihood per step)")
        need(self.confidence_lag_steps >= 0, msg="confidence_lag_steps must be >= 0")
        need(self.confidence_window_steps >= 1, msg="confidence_window_steps must be >= 1")


@dataclass(frozen=True)
class Alignment(Part):
    """The path-constrained alignment (:mod:`navpdr.matching.align`): ``align`` place the steps along the
    chosen path by it (else at the filter's smoothed distance walked); grid spacing ``align_grid_m``,
    relative step-length noise ``align_step_noise`` and absolute ``align_step_sigma_m`` (metres) per step,
    heading likelihood spread ``align_heading_sigma_deg``; ``align_refit`` a second pass whose step scale
    before the first and after the last pinned step (a turn) is refitted to all the pins as
    s (1 + γ (f − ``cadence_ref_hz``)) with the prior γ ~ N(``align_gait_mean``, ``align_gait_sigma``) per
    Hz (off by default: one walk hardly tells γ, so the refit is only as good as that prior — one learned
    from the walker's earlier walks, see :mod:`navpdr.matching.gait`); ``align_slip`` the probability per
    step of not moving along the path, and the same of any move up to three step lengths;
    ``align_guide_sigma_m`` > 0 the spread (metres) of the leash to the filter's own placement;
    ``align_pin_sigma_m`` the first pass's posterior spread (metres) under which a step counts as pinned (by
    a turn) for the refit."""

    NAME: ClassVar[str] = "alignment"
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
    align_pin_sigma_m: float = 0.6

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(0 < self.align_grid_m <= 5.0, msg="align_grid_m must be in (0, 5] metres")
        ok = self.align_step_noise >= 0 and self.align_step_sigma_m >= 0
        need(ok, msg="align step noises must be >= 0")
        need(self.align_guide_sigma_m >= 0, msg="align_guide_sigma_m must be >= 0")
        need(0 <= self.align_slip < 0.5, msg="align_slip must be in [0, 0.5)")
        need(self.align_heading_sigma_deg > 0, msg="align_heading_sigma_deg must be positive")
        need(self.align_gait_sigma > 0, msg="align_gait_sigma must be positive (per Hz)")
        need(self.align_pin_sigma_m > 0, msg="align_pin_sigma_m must be positive (metres)")


#: The values of :attr:`Decoding.scale_estimate`.
SCALE_ESTIMATES = ("draw", "mean")


@dataclass(frozen=True)
class Decoding(Part):
    """How the kept run is read into a path and turn decisions (:mod:`navpdr.matching.crossings`,
    :func:`navpdr.matching.core.is_decision`, the online session's report): out-and-back excursions of the
    decoded path shorter than ``spur_m`` (metres) that turn mid-edge or at a junction are cut; several nodes
    passed within one step are bridged by a path when at most ``bridge_max_m`` apart (straight line,
    metres); a node crossed before the walk has gone ``start_settle_m`` (metres) is no decision and an edge
    left before then is no path segment (the start is not yet certain); the online session keeps reporting
    a hypothesis that continues its last answer along the graph while that holds at least ``keep_share``
    (0..1) of the weight mode's weight (:func:`navpdr.matching.online.reported_branch`).

    ``scale_estimate``: how offline matching's smoother (:func:`navpdr.matching.match._smooth`) weighs the
    final particles whose ancestry gives each row's step scale, heading bias and distance walked (which the
    reported scale and bias and the alignment use): ``"draw"`` those whose ancestors were on the kept
    lineage's edge and direction at its start (row 0) and in the middle of each of its stays — in practice
    one ancestral family, one draw from the posterior; ``"mean"`` the same check without row 0, each
    particle's start taken where its ancestor first joins the lineage's path — the posterior mean over the
    hypotheses that walked the lineage's path.

    ``spur_head_tol_m`` (metres; 0: off, an excursion turns at its edge's far node only when it reached it
    exactly): an excursion that turns back within this distance short of its edge's far node counts as
    turning at that node for the spur rule (kept through a node of degree 1 or 2, judged by the PDR's
    headings at a junction) — a turn in progress (``Motion.turn_round_steps``) can turn a lineage round on
    the spot just short of a bend the walker walked past."""

    NAME: ClassVar[str] = "decoding"
    spur_m: float = 15.0
    bridge_max_m: float = 30.0
    start_settle_m: float = 5.0
    keep_share: float = 0.5
    scale_estimate: str = "draw"
    spur_head_tol_m: float = 0.0

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.spur_head_tol_m >= 0, msg="spur_head_tol_m must be >= 0 (metres; 0: off)")
        need(self.spur_m >= 0 and self.bridge_max_m >= 0, msg="spur_m and bridge_max_m must be >= 0 (metres)")
        need(self.start_settle_m >= 0, msg="start_settle_m must be >= 0 (metres)")
        need(0 <= self.keep_share <= 1, msg="keep_share must be in [0, 1]")
        need(self.scale_estimate in SCALE_ESTIMATES, msg=f"scale_estimate must be one of {SCALE_ESTIMATES}")


@dataclass(frozen=True)
class Hmm(Part):
    """Which matcher runs offline, and the HMM matcher's own parameters (:mod:`navpdr.matching.hmm`).

    ``method`` "particle" (the particle filter, the default) or "hmm" (a beam Viterbi over (edge, direction,
    offset cell) states; it reads the heading, motion, GNSS, runs and decoding parts for what they share
    with the filter: heading σ and floor, bias prior, u-turn prior, GNSS floor, start radius). ``hmm_beam``
    states kept per step, merged within ``hmm_cell_m`` metres of offset (same edge, direction and grid
    indices), none more than ``hmm_prune_nats`` below the best; step scale: a grid of ``hmm_scales``
    values from ``hmm_scale_lo`` to ``hmm_scale_hi`` times the scale centre (one value: the centre), each
    a state's fixed scale; heading bias: a grid of ``hmm_biases`` initial values within
    ±``hmm_bias_span_deg`` (one: 0), each state's bias then following its heading residual with gain
    ``hmm_bias_gain`` per step; ``hmm_slip_m`` > 0: a step may also move that many metres less or more,
    with probability ``hmm_slip_p`` each; ``hmm_refits`` outer passes that re-centre the scale on the
    decoded path (its walked arc between its first and last turn over the scaled PDR length there) and
    the initial bias on the decoded bias; ``hmm_uturn_mid_p`` > 0: a state may also turn back mid-edge, with
    that probability per step (at a node the turn back is always an exit, with the filter's prior
    ``uturn_prob``); ``hmm_gnss_share`` > 0: that share of each fix's variance is a slow GNSS error that every
    state estimates, the particle filter's slow-error model with the GNSS part's correlation time
    ``gnss_bias_tau_s`` (the HMM's own share in place of ``gnss_bias_share``); 0: independent fixes."""

    NAME: ClassVar[str] = "hmm"
    method: str = "particle"
    hmm_beam: int = 300
    hmm_cell_m: float = 0.5
    hmm_prune_nats: float = 1000.0
    hmm_scales: int = 21
    hmm_scale_lo: float = 0.85
    hmm_scale_hi: float = 1.15
    hmm_biases: int = 1
    hmm_bias_span_deg: float = 20.0
    hmm_bias_gain: float = 0.02
    hmm_slip_m: float = 0.3
    hmm_slip_p: float = 0.1
    hmm_refits: int = 0
    hmm_uturn_mid_p: float = 0.0
    hmm_gnss_share: float = 0.0

    def check(self) -> None:
        need = functools.partial(_need, part=self.NAME)
        need(self.method in ("particle", "hmm"), msg=f"method must be 'particle' or 'hmm', got {self.method!r}")
        need(self.hmm_beam >= 1 and self.hmm_cell_m > 0, msg="need hmm_beam >= 1 and hmm_cell_m > 0")
        need(self.hmm_prune_nats > 0, msg="hmm_prune_nats must be positive")
        ok = self.hmm_scales >= 1 and 0 < self.hmm_scale_lo <= 1.0 <= self.hmm_scale_hi
        need(ok, msg="need hmm_scales >= 1 and 0 < hmm_scale_lo <= 1 <= hmm_scale_hi")
        need(self.hmm_biases >= 1 and 0 <= self.hmm_bias_span_deg <= 90, msg="need hmm_biases >= 1, span 0..90")
        need(0 <= self.hmm_bias_gain < 1, msg="hmm_bias_gain must be in [0, 1)")
        need(self.hmm_slip_m >= 0 and 0 <= self.hmm_slip_p < 0.5, msg="need hmm_slip_m >= 0, 0 <= hmm_slip_p < 0.5")
        need(self.hmm_refits >= 0, msg="hmm_refits must be >= 0")
        need(0 <= self.hmm_uturn_mid_p < 0.5, msg="hmm_uturn_mid_p must be in [0, 0.5)")
        need(0 <= self.hmm_gnss_share < 1, msg="hmm_gnss_share must be in [0, 1)")


@dataclass(frozen=True)
class MatchConfig:
    """Parameters of the graph-constrained particle filter (see :mod:`navpdr.matching.filter`) and of the
    decoding after it: ``seed`` of the filter's random generator (results are deterministic for a seed) and
    one part per model (each part's docstring says what its fields mean)."""

    seed: int = 0
    particles: Particles = field(default_factory=Particles)
    heading: Heading = field(default_factory=Heading)
    motion: Motion = field(default_factory=Motion)
    corners: Corners = field(default_factory=Corners)
    gnss: Gnss = field(default_factory=Gnss)
    pauses: Pauses = field(default_factory=Pauses)
    runs: Runs = field(default_factory=Runs)
    alignment: Alignment = field(default_factory=Alignment)
    decoding: Decoding = field(default_factory=Decoding)
    hmm: Hmm = field(default_factory=Hmm)

    def __post_init__(self) -> None:
        for name, kind in _PART_TYPES.items():
            _need(isinstance(getattr(self, name), kind), name, f"must be a {kind.__name__}")

    def parts(self) -> dict[str, Part]:
        """The parts by name, in the order they print."""
        return {name: getattr(self, name) for name in _PART_TYPES}

    def __str__(self) -> str:
        """``seed=…``, then one line per part: ``part: field=value, …``."""
        return "\n".join([f"seed={self.seed!r}", *(str(p) for p in self.parts().values())])

    @classmethod
    def part_of(cls, name: str) -> str:
        """The part holding field ``name`` ("" for ``seed``); ConfigError for a name no part has."""
        if name == "seed":
            return ""
        for part, kind in _PART_TYPES.items():
            if name in _FIELDS[kind]:
                return part
        raise ConfigError(f"match config: no field {name!r}")

    def flat(self) -> dict[str, object]:
        """Every field by its name, ``seed`` first: {name: value} (names are unique across the parts)."""
        out: dict[str, object] = {"seed": self.seed}
        for p in self.parts().values():
            out.update(p.values())
        return out

    def updated(self, **changes: Any) -> MatchConfig:
        """A copy with the named fields changed, each in its own part (``cfg.updated(n_particles=500,
        min_runs=1)``); the changed parts are validated again."""
        by_part: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            by_part.setdefault(self.part_of(name), {})[name] = value
        top = by_part.pop("", {})
        return replace(self, **top, **{part: replace(getattr(self, part), **kw) for part, kw in by_part.items()})

    def overridden(self, text: str) -> MatchConfig:
        """A copy with the fields of ``text`` (``"key=value,key=value"``, "" for none) changed, each value
        read as its field's type (a bool from true/yes/1 or false/no/0, case-insensitive); ConfigError for a
        malformed pair, a name no part has or a value its field cannot take."""
        return self.updated(**parse_overrides(text))

    def for_run(self, run: int) -> MatchConfig:
        """The configuration of filter run ``run`` (0 = this one): seed ``seed + run``; odd runs with the
        wider step-scale prior ``runs.rerun_scale_*`` (a walk the first run could not explain may be one
        whose PDR step length is off by more than the default prior allows)."""
        if run == 0:
            return self
        if run % 2 == 1:
            wide = replace(
                self.motion,
                scale_init_sigma=self.runs.rerun_scale_sigma,
                scale_min=self.runs.rerun_scale_min,
                scale_max=self.runs.rerun_scale_max,
            )
            return replace(self, seed=self.seed + run, motion=wide)
        return replace(self, seed=self.seed + run)


#: The parts of a :class:`MatchConfig`: attribute name -> its dataclass, in the order they print.
_PART_TYPES: dict[str, type[Part]] = {
    f.name: f.default_factory  # type: ignore[misc]
    for f in dataclasses.fields(MatchConfig)
    if f.default_factory is not dataclasses.MISSING
}
#: Part name -> its field names (derived from the part dataclasses; every field but ``seed`` is in one).
PARTS: dict[str, tuple[str, ...]] = {
    name: tuple(f.name for f in fields(k))  # type: ignore[arg-type]
    for name, k in _PART_TYPES.items()
}
_FIELDS: dict[type[Part], frozenset[str]] = {_PART_TYPES[name]: frozenset(names) for name, names in PARTS.items()}


_TRUE, _FALSE = ("1", "true", "yes"), ("0", "false", "no")


def _typed(name: str, default: Any, text: str) -> Any:
    """``text`` as the type of field ``name``'s ``default``; ConfigError when it cannot be read as one."""
    t = text.strip()
    if isinstance(default, bool):
        if t.lower() not in _TRUE + _FALSE:
            raise ConfigError(f"match config: {name} takes true or false, got {text!r}")
        return t.lower() in _TRUE
    try:
        return type(default)(t)
    except ValueError:
        kind = {int: "an integer", float: "a number"}.get(type(default), f"a {type(default).__name__}")
        raise ConfigError(f"match config: {name} takes {kind}, got {text!r}") from None


def parse_overrides(text: str) -> dict[str, Any]:
    """``"key=value,key=value"`` as {field name: typed value} for :meth:`MatchConfig.updated` ({} for "");
    each value typed as its field's default. ConfigError for a pair without ``=``, a name no part has, or a
    value of the wrong type (the ranges are checked when the parts are built)."""
    default = MatchConfig().flat()
    out: dict[str, Any] = {}
    for pair in (t.strip() for t in text.split(",")):
        if not pair:
            continue
        name, eq, value = pair.partition("=")
        name = name.strip()
        if not eq:
            raise ConfigError(f"match config: {pair!r} is not key=value (e.g. n_particles=500,min_runs=1)")
        MatchConfig.part_of(name)  # ConfigError for a name no part has
        out[name] = _typed(name, default[name], value)
    return out
