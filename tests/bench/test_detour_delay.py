"""bench.detour_delay's classes: the first that applies, on constructed timelines; the detour's geometry."""

from __future__ import annotations

from dataclasses import replace

import pytest

from bench.detour_delay import Timeline, classify, straight_before_m
from navpdr.navigation.guidance import GuideConfig
from navpdr.navigation.route import route
from tests.navigation.routenets import latlon, network

#: A detour the filter followed at once, alarmed on its streak.
QUICK = Timeline("w", 7, False, 4, 5, 7, True, -0.5, 1.0, {}, 6, 100.0, 90.0, 0.0)


def test_in_time_whatever_came_before() -> None:
    cfg = GuideConfig()
    assert classify(QUICK, cfg) == "in time"
    assert classify(replace(QUICK, false_before=True), cfg) == "in time"  # as bench.guidance_eval counts it
    assert classify(replace(QUICK, delay=33, false_before=True), cfg) == "false alarm before"


def test_late_classes_in_order() -> None:
    cfg = GuideConfig()
    late = replace(QUICK, delay=37)
    assert classify(replace(late, half=22, err10_m=15.0), cfg) == "lost"
    assert classify(replace(late, half=None, err10_m=2.0, along_m=-5.0), cfg) == "filter behind"
    assert classify(replace(late, half=14, err10_m=2.0, along_m=4.0), cfg) == "filter ahead"
    assert classify(replace(late, half=14, along_m=0.0), cfg) == "filter lag"
    assert classify(replace(late, mass=15, grace0_mass=12), cfg) == "share"
    assert classify(replace(late, mass=15, grace0_mass=9), cfg) == "share+grace"
    assert classify(replace(late, streak=12), cfg) == "streak"
    assert classify(replace(late, onset_ok=False), cfg) == "onset"
    assert classify(late, cfg) == "other"


def test_straight_before_m_runs_from_the_last_route_turn() -> None:
    """The hand-made route turns left at B (80 m from its start) and right at D: 80 m of straight route before B,
    100 m before D."""
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    assert [straight_before_m(net, r, k) for k in range(len(r.nodes))] == pytest.approx([80.0, 100.0])
