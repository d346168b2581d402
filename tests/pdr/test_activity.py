"""Phone handling is not walking: the tilt rule, and a simulated walk with an undeclared figure-eight."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from navpdr.geo import LocalFrame, angle_diff_deg
from navpdr.pdr import PdrConfig, run
from navpdr.pdr.activity import HANDLING_TILT_DEG, detect_activity, tilt_deviation_deg
from navpdr.sim import SimConfig, simulate
from navpdr.sim.route import Route
from navpdr.walk import Stream

FRAME = LocalFrame(34.982, 135.964)
G = 9.80665


def _tilting_phone(seconds: float, amplitude_deg: float, period_s: float, rate_hz: float = 50.0) -> Stream:
    """A phone at rest rolled sinusoidally by ``amplitude_deg`` (gravity only)."""
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    roll = np.radians(amplitude_deg) * np.sin(2 * np.pi * t / period_s)
    acc = np.column_stack([G * np.sin(roll), np.zeros(t.size), G * np.cos(roll)])
    return Stream(t, acc, "acc")


def test_tilt_deviation_of_a_rolled_phone() -> None:
    # a 2-s window sees half of a 4-s roll of ±40°: its RMS about the window mean lies between the handling
    # threshold and the whole sinusoid's A/√2
    _, dev = tilt_deviation_deg(_tilting_phone(30.0, 40.0, 4.0))
    assert HANDLING_TILT_DEG < float(np.median(dev)) < 40.0 / np.sqrt(2)
    _, still = tilt_deviation_deg(_tilting_phone(30.0, 0.0, 4.0))
    assert float(still.max()) < 0.5


def test_handling_spans_and_rotation_window() -> None:
    waved = _tilting_phone(12.0, 60.0, 2.5)
    flat = Stream(np.arange(12.0, 40.0, 0.02), np.tile([0.0, 0.0, G], (1400, 1)), "acc")
    acc = Stream(np.concatenate([waved.t_s, flat.t_s]), np.vstack([waved.xyz, flat.xyz]), "acc")
    act = detect_activity(acc)
    assert len(act.handling_s) == 1
    a, b = act.handling_s[0]
    assert a <= 0.5 and 11.0 <= b <= 14.5
    assert act.rotation_s == act.handling_s[0]
    assert act.sustained(np.array([5.0, 20.0])).tolist() == [True, False]
    # a short tilt blip mid-walk is handling but not sustained: its steps stay
    assert HANDLING_TILT_DEG > 10.0


def _route() -> Route:
    return Route.from_polyline([[0, 0], [0, 140], [140, 140], [140, 0]], FRAME)


@pytest.mark.parametrize("attitude", ["flat", "pocket"])
def test_undeclared_figure_eight_is_not_walked(attitude: str) -> None:
    res = simulate(None, SimConfig(seed=5, calibration_s=10.0, attitude=attitude, gnss_until_s=60.0), route=_route())  # type: ignore[arg-type]
    walk = replace(res.walk, meta={k: v for k, v in res.walk.meta.items() if k != "mag_calibration_s"})
    assert "mag_calibration_s" not in walk.meta
    r = run(walk, PdrConfig(method="fusion"))
    start = res.gait.walk_start_s
    # walking (and the calibration window, the attitude filter, the offset) starts after the waving
    assert r.walking_span_s[0] == pytest.approx(start, abs=2.5)
    act = r.collection["activity"]
    assert act["handling_s"] and act["handling_s"][0][1] <= start + 1.0
    # no step is counted while the phone is waved
    first_true = float(res.truth.steps[0].t)
    assert float(r.track.t_s[0]) >= first_true - 1.0
    # headings stay with the truth: the failure this pins was 60-180° off for minutes
    true = np.array([s.heading_deg for s in res.truth.steps])
    tt = np.array([s.t for s in res.truth.steps])
    k = np.clip(np.searchsorted(tt, r.track.t_s), 0, tt.size - 1)
    err = np.abs(angle_diff_deg(r.track.heading_deg, true[k]))
    assert float(np.median(err)) < 15.0


def test_a_handling_that_leaves_the_phone_in_another_posture_is_a_posture_change() -> None:
    # flat in hand for 20 s, turned upright (a pocket) over 3 s, then held upright for 20 s
    t = np.arange(0.0, 43.0, 0.02)
    tilt = np.radians(np.clip((t - 20.0) / 3.0, 0.0, 1.0) * 80.0)
    acc = Stream(t, np.column_stack([np.zeros(t.size), G * np.sin(tilt), G * np.cos(tilt)]), "acc")
    act = detect_activity(acc)
    assert len(act.posture_changes_s) == 1
    a, b = act.posture_changes_s[0]
    assert 17.0 <= a <= 21.0 and 22.0 <= b <= 26.0
    # the same turn and back again (a glance at the screen) is handling but no posture change
    back = np.radians(np.clip(1.0 - np.abs(t - 21.5) / 1.5, 0.0, 1.0) * 80.0)
    glance = Stream(t, np.column_stack([np.zeros(t.size), G * np.sin(back), G * np.cos(back)]), "acc")
    act = detect_activity(glance)
    assert act.handling_s and act.posture_changes_s == ()
