"""navpdr.pdr.fieldcheck: the horizontal intensity of a turning walk, and latitude/longitude swapped."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from datetime import UTC, datetime

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navpdr.errors import NavpdrWarning
from navpdr.pdr import fieldcheck
from navpdr.pdr.declination import wmm_field
from navpdr.walk import Positions, Stream, Walk

WHEN = datetime(2023, 3, 17, tzinfo=UTC)
ZURICH = (47.4072, 8.5112)


def turning_walk(
    lat: float = ZURICH[0],
    lon: float = ZURICH[1],
    duration_s: float = 240.0,
    corners: int = 12,
    scale: float = 1.0,
    seed: int = 0,
) -> Walk:
    """A flat phone (z up) walking a square: ``corners`` left turns of 90° in 2 s, one every 15 s, reading the
    WMM field at (lat, lon) times ``scale`` plus a 30 µT hard-iron offset and 1 µT noise; gyroscope; GNSS there."""
    rng = np.random.default_rng(seed)
    rate = 50.0
    t = np.arange(0.0, duration_s, 1.0 / rate)
    turning = (t % 15.0 >= 13.0) & (t < 15.0 * corners)
    omega = np.where(turning, (math.pi / 2) / 2.0, 0.0)  # rad/s, counter-clockwise seen from above
    psi = np.cumsum(omega) / rate
    _, inc, f_ut, h_ut = wmm_field(lat, lon, WHEN)
    z_ut = f_ut * math.sin(math.radians(inc))
    h = scale * np.column_stack([h_ut * np.cos(-psi), h_ut * np.sin(-psi), -z_ut * np.ones_like(t)])
    mag = h + np.array([30.0, -12.0, 25.0]) + rng.normal(0.0, 1.0, h.shape)
    acc = np.column_stack([np.zeros_like(t), np.zeros_like(t), 9.81 * np.ones_like(t)]) + rng.normal(0, 0.3, h.shape)
    gyro = np.column_stack([np.zeros_like(t), np.zeros_like(t), omega])
    tg = t[:: int(rate)]
    gnss = Positions(tg, np.full(tg.size, lat), np.full(tg.size, lon), np.full(tg.size, 5.0), "gnss")
    return Walk(
        acc=Stream(t, acc, "acc"), gyro=Stream(t, gyro, "gyro"), mag=Stream(t, mag, "mag"), gnss=gnss,
        meta={"t0_unix_s": str(WHEN.timestamp())},
    )  # fmt: skip


def swap(walk: Walk) -> Walk:
    g = walk.gnss
    assert g is not None
    return replace(walk, gnss=Positions(g.t_s, g.lon_deg, g.lat_deg, g.acc_m, "gnss"))


def test_horizontal_intensity_is_the_circle_radius_whatever_the_offset() -> None:
    f = fieldcheck.horizontal_field(turning_walk())
    assert f is not None and f.determined
    h_true = wmm_field(*ZURICH, WHEN)[3]
    assert f.h_ut == pytest.approx(h_true, rel=0.02)
    assert f.heading_bins == 12 and f.gyro_ratio == pytest.approx(1.0, abs=0.1)


def test_a_walk_that_does_not_turn_round_is_not_determined() -> None:
    f = fieldcheck.horizontal_field(turning_walk(corners=1))
    assert f is not None and not f.determined and f.heading_bins < fieldcheck.MIN_HEADING_BINS


def test_without_gyroscope_or_magnetometer_nothing_is_judged() -> None:
    w = turning_walk()
    f = fieldcheck.horizontal_field(replace(w, gyro=None))
    assert f is not None and not f.determined and math.isnan(f.gyro_ratio)
    assert fieldcheck.horizontal_field(replace(w, mag=None)) is None
    assert fieldcheck.place_fit(replace(w, gyro=None)) is None


def test_swapped_latlon_warns_and_the_true_place_does_not() -> None:
    w = turning_walk()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        right = fieldcheck.screen_swapped_latlon(w)
        wrong = fieldcheck.screen_swapped_latlon(swap(w))
    assert right is not None and not right.swapped
    assert wrong is not None and wrong.swapped
    msgs = [str(c.message) for c in caught if issubclass(c.category, NavpdrWarning)]
    assert len(msgs) == 1
    assert msgs[0].startswith("latitude and longitude look swapped")
    assert "fits lat,lon = (47.4072, 8.5112)" in msgs[0] and "not (8.5112, 47.4072)" in msgs[0]
    assert msgs[0].endswith("check the column order")


def test_a_swap_off_the_globe_or_a_field_that_fits_neither_place_is_not_judged_swapped() -> None:
    beijing = turning_walk(39.95, 116.33)
    assert fieldcheck.place_fit(beijing) is None  # (116.33, 39.95) is no place
    far_off = fieldcheck.place_fit(swap(turning_walk(scale=0.4)))  # H 0.4 × the true one fits neither place
    assert far_off is not None and not far_off.swapped


def test_a_phone_reading_within_the_tolerance_of_its_place_does_not_warn() -> None:
    for scale in (1.0 / 1.3, 1.3):
        fit = fieldcheck.place_fit(turning_walk(scale=scale))
        assert fit is not None and not fit.swapped, scale


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    mag_scale=st.sampled_from([0.0, 1e-3, 1.0, 57.3, 1e3]),
    gyro_scale=st.sampled_from([0.0, -1.0, 1.0, 57.3]),
    offset=st.floats(-1e4, 1e4),
    keep=st.floats(0.05, 1.0),
    constant=st.booleans(),
)
def test_odd_walks_are_judged_or_left_alone_never_raise(
    mag_scale: float, gyro_scale: float, offset: float, keep: float, constant: bool
) -> None:
    """Scaled, offset, frozen or cut magnetometers and gyroscopes give a finite H or no judgement, never an error."""
    w = turning_walk(duration_s=60.0, corners=4)
    assert w.mag is not None and w.gyro is not None
    n = max(2, int(len(w.mag) * keep))
    xyz = w.mag.xyz[:n] * mag_scale + offset
    if constant:
        xyz = np.repeat(xyz[:1], n, axis=0)
    odd = replace(w, mag=Stream(w.mag.t_s[:n], xyz, "mag"), gyro=Stream(w.gyro.t_s, w.gyro.xyz * gyro_scale, "gyro"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = fieldcheck.horizontal_field(odd)
        fit = fieldcheck.place_fit(odd)
    assert f is None or (math.isfinite(f.h_ut) and f.h_ut >= 0)
    assert fit is None or isinstance(fit.swapped, bool)
