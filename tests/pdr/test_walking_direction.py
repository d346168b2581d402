"""Walking-direction offset learned against GNSS."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import CalibrationError
from navpdr.geo import LocalFrame
from navpdr.pdr.walking_direction import gnss_course_deg, learn_heading_offset
from navpdr.walk import Positions

LAT0, LON0 = 31.2, 121.58


def _square_walk() -> tuple[Positions, np.ndarray, np.ndarray]:
    """1.4 m/s around a 60 m square (N, E, S, W legs), GNSS at 1 Hz; returns gnss, times, true course."""
    frame = LocalFrame(LAT0, LON0)
    t = np.arange(0.0, 172.0, 1.0)
    s = 1.4 * t
    leg = np.minimum((s // 60).astype(int), 3)
    r = s - 60 * leg
    e = np.select([leg == 0, leg == 1, leg == 2, leg == 3], [0 * r, r, 60 + 0 * r, 60 - r])
    n = np.select([leg == 0, leg == 1, leg == 2, leg == 3], [r, 60 + 0 * r, 60 - r, 0 * r])
    course = np.array([0.0, 90.0, 180.0, 270.0])[leg]
    lat, lon = frame.to_latlon(e, n)
    return Positions(t, lat, lon), t, course


def test_course_of_straight_legs() -> None:
    gnss, t, _ = _square_walk()
    c, d = gnss_course_deg(gnss, t[5:35], LocalFrame(LAT0, LON0))
    np.testing.assert_allclose(c, 0.0, atol=0.5)
    np.testing.assert_allclose(d, 4 * 1.4, rtol=0.05)


@pytest.mark.parametrize("offset", [-90.0, 12.0, 175.0])
def test_offset_learned_on_a_square(offset: float) -> None:
    gnss, t, course = _square_walk()
    dev = (course - offset) % 360  # phone turned by −offset relative to walking direction
    res = learn_heading_offset(t, dev, gnss, LocalFrame(LAT0, LON0))
    assert ((res.offset_deg - offset + 180) % 360 - 180) == pytest.approx(0.0, abs=2.0)
    assert res.consistency > 0.9


def test_inconsistent_offset_is_refused() -> None:
    gnss, t, _ = _square_walk()
    dev = np.random.default_rng(0).uniform(0, 360, t.size)
    with pytest.raises(CalibrationError, match="not consistent"):
        learn_heading_offset(t, dev, gnss, LocalFrame(LAT0, LON0))


def _walking_acc(axis_deg: float, up: np.ndarray, rate_hz: float = 50.0, seconds: float = 30.0) -> np.ndarray:
    """Device-axis accelerometer (m/s²) of a walker whose braking/push-off (1.5 m/s² at 1.8 Hz) acts along a
    horizontal direction ``axis_deg`` clockwise from the device's horizontal forward (y for a flat phone), with a
    weaker lateral sway (0.5 m/s² at 0.9 Hz) across it; ``up`` the constant unit up in device axes."""
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    y = np.array([0.0, 1.0, 0.0])
    fh = y - (up @ y) * up
    fh /= np.linalg.norm(fh)
    right = np.cross(fh, up)
    a = np.radians(axis_deg)
    walk_dir = np.cos(a) * fh + np.sin(a) * right
    side = np.cross(walk_dir, up)
    fwd = 1.5 * np.cos(2 * np.pi * 1.8 * t)
    sway = 0.5 * np.sin(2 * np.pi * 0.9 * t)
    return np.asarray(9.81 * up + fwd[:, None] * walk_dir + sway[:, None] * side)


@pytest.mark.parametrize("axis_deg", [0.0, 12.0, -35.0, 90.0])
def test_walking_axis_of_a_flat_and_a_tilted_phone(axis_deg: float) -> None:
    from navpdr.pdr.walking_direction import walking_axis

    for up in (np.array([0.0, 0.0, 1.0]), np.array([0.0, np.sin(np.radians(40)), np.cos(np.radians(40))])):
        acc = _walking_acc(axis_deg, up)
        ax = walking_axis(acc, np.tile(up, (acc.shape[0], 1)), (0.0, 1.0, 0.0), 50.0)
        assert ((ax.angle_deg - axis_deg + 90) % 180 - 90) == pytest.approx(0.0, abs=0.5)
        assert 8.0 < ax.ratio < 12.0  # (1.5 / 0.5)² = 9 of the variances, the band-pass weighs 0.9 Hz a bit less
        assert ax.pointing_forward is (abs(axis_deg) <= 20.0)
        assert ax.to_json()["pointing_forward"] is ax.pointing_forward


def test_walking_axis_of_a_round_cloud_says_nothing() -> None:
    from navpdr.pdr.walking_direction import walking_axis

    t = np.arange(0.0, 30.0, 0.02)
    acc = np.column_stack([np.cos(2 * np.pi * 1.8 * t), np.sin(2 * np.pi * 1.8 * t), np.full(t.size, 9.81)])
    ax = walking_axis(acc, np.tile([0.0, 0.0, 1.0], (t.size, 1)), (0.0, 1.0, 0.0), 50.0)
    assert ax.ratio < 1.1 and not ax.pointing_forward
    with pytest.raises(CalibrationError, match="4 s"):
        walking_axis(acc[:100], np.tile([0.0, 0.0, 1.0], (100, 1)), (0.0, 1.0, 0.0), 50.0)
