"""When the matcher does not know: confidence and warnings from the match and the PDR's self-check."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from navpdr.matching import MatchConfig, match_track
from navpdr.matching.confidence import (
    LOW_DECISION_CONFIDENCE,
    LOW_SUPPORT,
    MAX_UNEXPLAINED_SHARE,
    MAX_UNPINNED_M,
    MIN_UNEXPLAINED_STEPS,
    WIDEN_FACTOR,
    assess,
    evidence_warnings,
    longest_unpinned_m,
    widen_for_pdr,
)
from tests.matching.nets import grid_network, node, walk_path

FAILED = {"heading_check": {"verdict": "fail", "p95_deg": 25.0}}
PASSED = {"heading_check": {"verdict": "pass", "p95_deg": 4.0}}


@pytest.fixture(scope="module")
def l_walk():  # type: ignore[no-untyped-def]
    net = grid_network()
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    return match_track(tr.track, net)


def test_a_clean_match_is_confident_and_unwarned(l_walk) -> None:  # type: ignore[no-untyped-def]
    a = assess(l_walk, PASSED, gnss_until_s=None)
    assert a.warnings == ()
    explained = 1.0 - l_walk.info["unexplained_steps"] / len(l_walk)
    assert a.confidence == pytest.approx(float(np.mean(l_walk.support)) * explained, abs=1e-3) and a.confidence > 0.8


def test_split_evidence_and_a_failed_heading_check_are_warned(l_walk) -> None:  # type: ignore[no-untyped-def]
    split = replace(l_walk, support=np.full(len(l_walk), LOW_SUPPORT / 2))
    a = assess(split, FAILED)
    assert len(a.warnings) == 2
    assert a.warnings[0].startswith("PDR heading check failed") and "flat between hypotheses on 100 %" in a.warnings[1]
    explained = 1.0 - l_walk.info["unexplained_steps"] / len(l_walk)
    assert a.confidence == pytest.approx(LOW_SUPPORT / 2 * explained, abs=1e-3)


def test_unpinned_distance_counts_from_the_gnss_loss(l_walk) -> None:  # type: ignore[no-untyped-def]
    # the L walk: 160 m north, the right turn, 160 m east; GNSS until the start leaves the longer leg unpinned
    total = float(l_walk.distance_m[-1])
    turn = next(d for d in l_walk.decisions if d.turn == "right")
    at_turn = float(l_walk.distance_m[turn.step - 1])
    assert longest_unpinned_m(l_walk, None) == pytest.approx(max(at_turn, total - at_turn), abs=1e-6)
    assert longest_unpinned_m(l_walk, float(l_walk.t_s[-1]) + 1.0) == 0.0
    assert longest_unpinned_m(l_walk, None) < MAX_UNPINNED_M < total  # each leg is pinned by the turn


def test_widen_for_pdr_only_when_the_check_failed() -> None:
    cfg = MatchConfig()
    same, widened = widen_for_pdr(cfg, PASSED)
    assert same is cfg and not widened
    wide, widened = widen_for_pdr(cfg, FAILED)
    assert widened and wide.heading.heading_sigma_deg == pytest.approx(cfg.heading.heading_sigma_deg * WIDEN_FACTOR)
    assert wide.heading.bias_init_sigma_deg == pytest.approx(cfg.heading.bias_init_sigma_deg * WIDEN_FACTOR)


def test_an_unverified_heading_and_a_posture_change_are_warned(l_walk) -> None:  # type: ignore[no-untyped-def]
    pdr = {"heading_check": {"verdict": "undetermined", "straight_s": 4.0}, "posture_changes_s": [[120.0, 123.5]]}
    a = assess(l_walk, pdr)
    assert a.warnings == (
        "PDR heading could not be checked (only 4.0 s of straight, undisturbed walking): the heading prior was widened",
        "the phone changed posture at 120-124 s: headings after it may be offset",
    )
    assert widen_for_pdr(MatchConfig(), pdr)[1]


def test_a_posture_change_with_a_learned_offset_is_not_warned(l_walk) -> None:  # type: ignore[no-untyped-def]
    learned = {"span_s": [120.0, 123.5], "offset_deg": -150.0, "determined": True, "steps": [9, 9],
               "spread_deg": [2.0, 3.0], "note": "carried across"}  # fmt: skip
    kept = {**learned, "span_s": [300.0, 302.0], "determined": False, "note": "a turn through the change"}
    pdr = {"posture_changes_s": [[120.0, 123.5], [300.0, 302.0]], "posture_offsets": [learned, kept]}
    assert assess(l_walk, pdr).warnings == (
        "the phone changed posture at 300-302 s and the walking offset after it is not determined (a turn through "
        "the change): headings after it may be offset",
    )


def test_a_decision_the_particles_do_not_hold_is_warned(l_walk) -> None:  # type: ignore[no-untyped-def]
    assert all(d.confidence >= LOW_DECISION_CONFIDENCE for d in l_walk.decisions)  # the clean L walk: none
    turn = next(i for i, d in enumerate(l_walk.decisions) if d.turn == "right")
    low = [replace(d, confidence=0.04) if i >= turn else d for i, d in enumerate(l_walk.decisions)]
    a = assess(replace(l_walk, decisions=low), PASSED)
    t = l_walk.decisions[turn].t
    n = len(low) - turn
    more = f" ({n} such decisions)" if n > 1 else ""
    assert a.warnings == (
        f"the right at {t:.0f} s is held by 4 % of the particle weight{more}: the path may be wrong from there",
    )
    just = [replace(d, confidence=LOW_DECISION_CONFIDENCE) for d in l_walk.decisions]  # at the bound: held
    assert assess(replace(l_walk, decisions=just), PASSED).warnings == ()


def test_a_pause_of_the_sensors_is_warned(l_walk) -> None:  # type: ignore[no-untyped-def]
    from navpdr.matching.confidence import MAX_SENSOR_PAUSE_S

    pauses = {**PASSED, "sensor_gaps_s": [[40.0, 40.0 + MAX_SENSOR_PAUSE_S], [200.2, 210.4], [300.0, 303.0]]}
    assert assess(l_walk, pauses).warnings == (
        "the phone's sensors paused for 10 s at 200 s (2 such pauses): no steps were counted over it (the walker "
        "was taken to walk on unseen at their pace), the position after it may be off",
    )  # the pause of exactly the bound is not counted
    assert assess(l_walk, {**PASSED, "sensor_gaps_s": []}).warnings == ()


def test_unexplained_steps_are_warned_over_a_share_and_a_count(l_walk) -> None:  # type: ignore[no-untyped-def]
    n = len(l_walk)
    many = int(MAX_UNEXPLAINED_SHARE * n) + 1
    lost = replace(l_walk, info={**l_walk.info, "unexplained_steps": many})
    assert assess(lost, PASSED).warnings == (f"{100 * many / n:.0f} % of steps are not explained by the matched path",)
    # a share over 5 % of a few steps (the start of a live session) is not yet a reason
    assert evidence_warnings(0.0, MIN_UNEXPLAINED_STEPS - 1, 2 * MIN_UNEXPLAINED_STEPS) == []
    assert evidence_warnings(0.0, MIN_UNEXPLAINED_STEPS, 2 * MIN_UNEXPLAINED_STEPS) == [
        "50 % of steps are not explained by the matched path"
    ]
