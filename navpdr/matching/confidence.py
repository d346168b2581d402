"""When the matcher does not know: a per-walk confidence and the warnings behind it.

Four signals, each from what the match and the PDR already carry:

* the PDR's heading self-check (:func:`navpdr.pdr.checks.heading_check`) failed, or could not be made (too
  little straight, undisturbed walking to judge on): the track's headings are suspect or unverified, so the
  matcher ran with a wider heading prior (:func:`widen_for_pdr`);
* the phone changed posture while walking (:mod:`navpdr.pdr.activity`) and the PDR could not determine the
  walking offset after it (:func:`navpdr.pdr.walking_direction.posture_offsets`): the offset learned before
  the change may not hold after it;
* the particle weight is split: ``support`` (share of weight on the matched edge and direction, per step) is
  below :data:`LOW_SUPPORT` on more than :data:`MAX_LOW_SUPPORT_SHARE` of the steps, i.e. the evidence is flat
  between hypotheses;
* the PDR headings are left unexplained by the matched path on many steps (``info.unexplained_steps``);
* a long stretch has no pin: after GNSS is lost only turns place the walker along a street, and more than
  :data:`MAX_UNPINNED_M` metres walked without a turn leave the along-street position to the step length alone;
* the phone's sensors paused for more than :data:`MAX_SENSOR_PAUSE_S` seconds (the PDR's ``sensor_gaps_s``): no
  step was counted over the pause, so the position after it is short by the metres walked meanwhile;
* a decision the particles do not hold: under :data:`LOW_DECISION_CONFIDENCE` of the weight is on the branch the
  matched path takes a few steps after it (:attr:`~navpdr.matching.result.TurnDecision.confidence`), so the
  decoded path and the filter disagree there and the path may be wrong from that node on.

``confidence`` is the mean support over the steps, times the share of explained steps, in [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from navpdr.matching.config import MatchConfig
from navpdr.matching.result import MatchResult, TurnDecision
from navpdr.navigation.turns import TURN_CLASSES

#: Support below which a step counts as split between hypotheses.
LOW_SUPPORT = 0.5
#: Share of split steps above which the walk is flagged.
MAX_LOW_SUPPORT_SHARE = 0.2
#: Share of unexplained steps above which the walk is flagged.
MAX_UNEXPLAINED_SHARE = 0.05
#: Fewest unexplained steps flagged, whatever their share: over the first steps of a live session a few make
#: 5 % (at 10, the share is over at least 200 steps, past the GNSS minute's ~120). Chosen live on the first 10
#: walks per map of the own and the stress sets (bench.live_set): well-matched walks (>= 80 % on the right edge)
#: with an informative doubt up at some time after GNSS loss, 15 of 53 without it, 4 with it. Offline walks
#: warned have far more steps.
MIN_UNEXPLAINED_STEPS = 10
#: Decision confidence (share of particle weight on the branch taken) below which a decision is not held.
LOW_DECISION_CONFIDENCE = 0.1
#: A pause of the phone's sensors (seconds, ``sensor_gaps_s`` of the PDR) above which the walk is flagged: no
#: step is counted over it (a 10-s pause after GNSS loss took a third of a map's walks off the right street).
MAX_SENSOR_PAUSE_S = 2.0
#: Metres walked without GNSS and without a turn above which the walk is flagged.
MAX_UNPINNED_M = 300.0
#: Heading prior spread (degrees) used when the PDR heading check failed, at least this × the default.
WIDEN_FACTOR = 1.5
#: Turn classes that pin the walker along the path: every class but straight on.
PINS = tuple(c for c in TURN_CLASSES if c != "straight")


@dataclass(frozen=True)
class Assessment:
    """``confidence`` in [0, 1] and the ``warnings`` (one line each) of a matched walk."""

    confidence: float
    warnings: tuple[str, ...]


def heading_unverified(pdr_collection: dict[str, Any] | None) -> dict[str, Any] | None:
    """The PDR's heading check (its JSON) from ``PdrResult.collection`` when it failed or was undetermined; None
    when it passed or did not run (no gyro, or no magnetometer in use)."""
    check = (pdr_collection or {}).get("heading_check")
    return check if check and check.get("verdict") in ("fail", "undetermined") else None


def widen_for_pdr(config: MatchConfig, pdr_collection: dict[str, Any] | None) -> tuple[MatchConfig, bool]:
    """(config, widened): the heading likelihood and bias prior made :data:`WIDEN_FACTOR` wider when the PDR's
    heading check failed (its headings are less to be trusted), else ``config`` unchanged."""
    if heading_unverified(pdr_collection) is None:
        return config, False
    return (
        config.updated(
            heading_sigma_deg=config.heading.heading_sigma_deg * WIDEN_FACTOR,
            align_heading_sigma_deg=config.alignment.align_heading_sigma_deg * WIDEN_FACTOR,
            bias_init_sigma_deg=config.heading.bias_init_sigma_deg * WIDEN_FACTOR,
        ),
        True,
    )


def longest_unpinned_m(result: MatchResult, gnss_until_s: float | None) -> float:
    """Longest distance (metres, along the matched path) walked after ``gnss_until_s`` without a turn decision."""
    if len(result) == 0:
        return 0.0
    after = result.t_s > (gnss_until_s if gnss_until_s is not None else -np.inf)
    if not after.any():
        return 0.0
    d = result.distance_m
    k0 = int(np.argmax(after))
    pins = [d[k0 - 1] if k0 > 0 else 0.0]
    pins += [float(d[min(dec.step, len(d)) - 1]) for dec in result.decisions if dec.turn in PINS and dec.step > k0]
    pins.append(float(d[-1]))
    return float(np.max(np.diff(np.asarray(pins)))) if len(pins) > 1 else 0.0


def _posture_warnings(pdr_collection: dict[str, Any]) -> list[str]:
    """One warning per posture change whose walking offset after it the PDR did not determine (its
    ``posture_offsets`` record says why; a change without a record, e.g. in the calibration window, is warned
    as such)."""
    learned = {tuple(p["span_s"]): p for p in pdr_collection.get("posture_offsets", [])}
    out = []
    for a, b in pdr_collection.get("posture_changes_s", []):
        rec = learned.get((a, b))
        if rec is None:
            out.append(f"the phone changed posture at {a:.0f}-{b:.0f} s: headings after it may be offset")
        elif not rec["determined"]:
            out.append(f"the phone changed posture at {a:.0f}-{b:.0f} s and the walking offset after it is not "
                       f"determined ({rec['note']}): headings after it may be offset")  # fmt: skip
    return out


def sensor_pause_warnings(gaps_s: Sequence[Sequence[float]]) -> list[str]:
    """One warning naming the first of the sensor pauses ``gaps_s`` ((start, end) seconds, the PDR's
    ``sensor_gaps_s``) longer than :data:`MAX_SENSOR_PAUSE_S`, and how many there are; none without such a
    pause (offline and in the live session)."""
    long = [(a, b) for a, b in gaps_s if b - a > MAX_SENSOR_PAUSE_S]
    if not long:
        return []
    a, b = long[0]
    more = f" ({len(long)} such pauses)" if len(long) > 1 else ""
    return [f"the phone's sensors paused for {b - a:.0f} s at {a:.0f} s{more}: no steps were counted over it "
            "(the walker was taken to walk on unseen at their pace), the position after it may be off"]  # fmt: skip


def unheld_decision_warnings(decisions: Sequence[TurnDecision]) -> list[str]:
    """One warning naming the first of ``decisions`` held by under :data:`LOW_DECISION_CONFIDENCE` of the particle
    weight, and how many there are; none when every decision is held (offline and in the live session)."""
    unheld = [d for d in decisions if d.confidence < LOW_DECISION_CONFIDENCE]
    if not unheld:
        return []
    d = unheld[0]
    more = f" ({len(unheld)} such decisions)" if len(unheld) > 1 else ""
    return [f"the {d.turn.replace('_', '-')} at {d.t:.0f} s is held by {100 * d.confidence:.0f} % of the particle "
            f"weight{more}: the path may be wrong from there"]  # fmt: skip


def evidence_warnings(low_support_share: float, unexplained: int, steps: int) -> list[str]:
    """The match's own doubts over ``steps`` matched steps: the evidence flat between hypotheses (a share
    ``low_support_share`` of steps with support under :data:`LOW_SUPPORT`, above :data:`MAX_LOW_SUPPORT_SHARE`)
    and PDR headings the matched path leaves unexplained (``unexplained`` steps, a share above
    :data:`MAX_UNEXPLAINED_SHARE` and at least :data:`MIN_UNEXPLAINED_STEPS`); offline over the walk and in the
    live session over the steps so far."""
    out = []
    if low_support_share > MAX_LOW_SUPPORT_SHARE:
        out.append(f"the evidence is flat between hypotheses on {100 * low_support_share:.0f} % of steps")
    share = unexplained / steps if steps else 0.0
    if share > MAX_UNEXPLAINED_SHARE and unexplained >= MIN_UNEXPLAINED_STEPS:
        out.append(f"{100 * share:.0f} % of steps are not explained by the matched path")
    return out


def unpinned_warnings(unpinned_m: float) -> list[str]:
    """A warning when ``unpinned_m`` metres were walked without GNSS and without a turn (over
    :data:`MAX_UNPINNED_M`): the longest such stretch offline, the one being walked in the live session."""
    if unpinned_m <= MAX_UNPINNED_M:
        return []
    return [f"{unpinned_m:.0f} m walked without GNSS and without a turn to pin the position along it"]


def assess(
    result: MatchResult, pdr_collection: dict[str, Any] | None = None, gnss_until_s: float | None = None
) -> Assessment:
    """Confidence and warnings of ``result`` (see the module docstring); ``pdr_collection`` is the PDR's
    ``collection`` table, ``gnss_until_s`` the time of the last GNSS fix (seconds)."""
    warnings: list[str] = []
    check = heading_unverified(pdr_collection)
    if check is not None and check.get("verdict") == "fail":
        warnings.append(
            f"PDR heading check failed (fused vs magnetometer p95 {check.get('p95_deg')}°): the heading prior was "
            "widened"
        )
    elif check is not None:
        warnings.append(
            f"PDR heading could not be checked (only {check.get('straight_s')} s of straight, undisturbed walking): "
            "the heading prior was widened"
        )
    warnings.extend(_posture_warnings(pdr_collection or {}))
    warnings.extend(sensor_pause_warnings((pdr_collection or {}).get("sensor_gaps_s") or []))
    n = len(result)
    support = result.support if n else np.zeros(0)
    low = float((support < LOW_SUPPORT).mean()) if n else 0.0
    unexplained = int(result.info.get("unexplained_steps", 0) or 0)
    warnings.extend(evidence_warnings(low, unexplained, n))
    warnings.extend(unpinned_warnings(longest_unpinned_m(result, gnss_until_s)))
    warnings.extend(unheld_decision_warnings(result.decisions))
    return Assessment(confidence_of(float(np.mean(support)) if n else 0.0, unexplained, n), tuple(warnings))


def confidence_of(mean_support: float, unexplained: int, steps: int) -> float:
    """The match's confidence: ``mean_support`` (the mean over its ``steps`` matched steps of the share of
    particle weight on the matched edge and direction, 0..1) times the share of explained steps (``unexplained``
    of them not), rounded to 3 decimals; 0 without steps."""
    return round(mean_support * (1.0 - unexplained / steps), 3) if steps else 0.0
