"""Axis and sign conventions of navpdr.pdr.attitude, pinned in Android device axes."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.pdr.attitude import (
    attitude_track,
    azimuth_of_axis_deg,
    forward_axis,
    fuse_heading_deg,
    gravity_up,
    yaw_rate_rad_s,
)
from navpdr.walk import Stream
from tests.pdr.synth_attitude import G, attitude, readings


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0, 33.0])
def test_flat_phone_azimuth_matches_the_study_formula(heading: float) -> None:
    acc, mag = readings(attitude(heading))
    up = acc / np.linalg.norm(acc)
    az = azimuth_of_axis_deg(up[None, :], mag[None, :])[0]
    assert az == pytest.approx(heading, abs=1e-9)
    study = np.degrees(np.arctan2(-mag[0], mag[1])) % 360
    assert az == pytest.approx(study, abs=1e-9)


def test_flat_phone_top_east_reads_field_on_minus_x() -> None:
    acc, mag = readings(attitude(90.0))
    np.testing.assert_allclose(acc, [0, 0, G], atol=1e-12)  # at rest the accelerometer reads +g up
    assert mag[0] < 0 and abs(mag[1]) < 1e-9  # right edge points south: north field along −x


@pytest.mark.parametrize("pitch", [20.0, 45.0, 70.0])
@pytest.mark.parametrize("heading", [10.0, 135.0, 250.0])
def test_tilt_compensated_azimuth_is_independent_of_pitch(heading: float, pitch: float) -> None:
    acc, mag = readings(attitude(heading, pitch))
    up = acc / np.linalg.norm(acc)
    assert azimuth_of_axis_deg(up[None], mag[None])[0] == pytest.approx(heading, abs=1e-9)
    # the plain 2-D formula is wrong once tilted (inclination 60°)
    assert abs((np.degrees(np.arctan2(-mag[0], mag[1])) - heading + 180) % 360 - 180) > 1.0


def test_upright_phone_uses_the_back_as_forward() -> None:
    acc, mag = readings(attitude(200.0, 90.0))  # y up, back (−z) pointing at 200°
    up = acc / np.linalg.norm(acc)
    ax = forward_axis(up[None])
    np.testing.assert_allclose(ax, [0, 0, -1])
    assert azimuth_of_axis_deg(up[None], mag[None], ax)[0] == pytest.approx(200.0, abs=1e-9)


def test_counter_clockwise_gyro_lowers_heading() -> None:
    up = np.array([[0.0, 0.0, 1.0]])
    assert yaw_rate_rad_s(np.array([[0.0, 0.0, 0.5]]), up)[0] == pytest.approx(-0.5)
    # upright phone (y up): rotation about device y is about the vertical
    assert yaw_rate_rad_s(np.array([[0.0, 0.3, 0.0]]), np.array([[0.0, 1.0, 0.0]]))[0] == pytest.approx(-0.3)


def _turning_phone(rate_hz: float = 50.0) -> tuple[Stream, Stream, Stream, np.ndarray]:
    """A flat phone: 10 s at 0°, a 90° right turn in 2 s, 10 s at 90° (y axis = heading)."""
    t = np.arange(0.0, 22.0, 1 / rate_hz)
    psi = np.clip((t - 10.0) / 2.0, 0, 1) * 90.0
    rate = np.gradient(np.radians(psi), t)
    acc = np.zeros((t.size, 3))
    mag = np.zeros((t.size, 3))
    for i, h in enumerate(psi):
        acc[i], mag[i] = readings(attitude(float(h)))
    gyro = np.column_stack([np.zeros(t.size), np.zeros(t.size), -rate])  # right turn = clockwise = −z
    return Stream(t, acc, "acc"), Stream(t, mag, "mag"), Stream(t, gyro, "gyro"), psi


def test_fusion_follows_turn_with_gyro_when_magnetometer_is_distrusted() -> None:
    acc, mag, gyro, psi = _turning_phone()
    # distrust the magnetometer from 9 s on: the heading through and after the turn comes from the gyro alone
    att = attitude_track(acc, mag, gyro, trusted_fn=lambda t, up, m: t < 9.0)
    assert att.fused
    err = (att.at(acc.t_s) - psi + 180) % 360 - 180
    assert np.abs(err).max() < 0.5
    assert att.at([21.0])[0] == pytest.approx(90.0, abs=0.5)


def test_fusion_pulls_towards_magnetometer_with_time_constant() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    z = np.full(t.size, 10.0)
    out = fuse_heading_deg(t, z, np.zeros(t.size), None, time_constant_s=5.0, initial_deg=0.0, track_bias=False)
    # first-order approach: 10·(1 − e^{−t/τ})
    assert out[np.searchsorted(t, 5.0)] == pytest.approx(10 * (1 - np.exp(-1)), abs=0.1)
    assert out[-1] == pytest.approx(10.0, abs=0.01)


def test_fusion_wraps_across_north() -> None:
    t = np.arange(0.0, 10.0, 0.02)
    out = fuse_heading_deg(t, np.full(t.size, 359.0), np.zeros(t.size), None, 1.0, initial_deg=1.0)
    assert min(out[-1], 360 - out[-1]) == pytest.approx(1.0, abs=0.05)


def test_gravity_up_ignores_walking_bounce() -> None:
    t = np.arange(0.0, 20.0, 0.02)
    acc = np.column_stack([np.zeros(t.size), 2.0 * np.sin(2 * np.pi * 1.9 * t), G + 3 * np.sin(2 * np.pi * 1.9 * t)])
    up = gravity_up(Stream(t, acc), t)
    assert np.abs(up[200:-200] - [0, 0, 1]).max() < 0.02


def test_bias_tracking_removes_a_constant_gyro_bias() -> None:
    t = np.arange(0.0, 400.0, 0.02)
    z = np.full(t.size, 50.0)  # phone does not turn
    bias = np.full(t.size, np.radians(0.1))  # 0.1 deg/s yaw bias
    plain = fuse_heading_deg(t, z, bias, None, 20.0, track_bias=False)
    pi = fuse_heading_deg(t, z, bias, None, 20.0)
    assert plain[-1] - 50.0 == pytest.approx(0.1 * 20.0, abs=0.1)  # first order lags by bias × τ
    assert pi[-1] == pytest.approx(50.0, abs=0.05)
    # once learned, the bias stays removed while the magnetometer is distrusted
    ok = t < 300.0
    held = fuse_heading_deg(t, z, bias, ok, 20.0)
    assert held[-1] == pytest.approx(50.0, abs=0.5)


def test_slow_bias_time_constant_learns_the_bias_more_slowly_but_fully() -> None:
    t = np.arange(0.0, 3000.0, 0.02)
    z = np.full(t.size, 50.0)  # phone does not turn
    bias = np.full(t.size, np.radians(0.1))  # 0.1 deg/s yaw bias
    crit = fuse_heading_deg(t, z, bias, None, 20.0)
    slow = fuse_heading_deg(t, z, bias, None, 20.0, bias_time_constant_s=300.0)
    i100 = int(np.searchsorted(t, 100.0))
    # overdamped (poles 1/20 s and 1/300 s): at 100 s most of the first-order lag (0.1 × 20 = 2°) remains
    assert 1.0 < slow[i100] - 50.0 < 2.0
    assert abs(crit[i100] - 50.0) < 0.3
    # after 10 τb the drift rate is learned: no lag, and it stays removed while the magnetometer is distrusted
    assert slow[-1] == pytest.approx(50.0, abs=0.01)
    held = fuse_heading_deg(t, z, bias, t < 2500.0, 20.0, bias_time_constant_s=300.0)
    assert held[-1] == pytest.approx(50.0, abs=0.5)
    with pytest.raises(ConfigError, match="bias time constant"):
        fuse_heading_deg(t, z, bias, None, 20.0, bias_time_constant_s=0.0)


def test_yaw_bias_from_reference_needs_span_and_size() -> None:
    from navpdr.pdr.attitude import yaw_bias_from_reference

    t = np.arange(0.0, 200.0, 0.02)
    rate = np.full(t.size, np.radians(0.2))  # gyro says turning 0.2 deg/s, truth: straight
    t_ref = np.arange(5.0, 195.0, 0.5)
    ref = np.full(t_ref.size, 123.0)
    fit = yaw_bias_from_reference(t, rate, t_ref, ref)
    assert fit.used and fit.bias_rad_s == pytest.approx(np.radians(0.2), rel=1e-3)
    short = yaw_bias_from_reference(t, rate, t_ref[:100], ref[:100])  # 50 s span: too short
    assert not short.used and short.bias_rad_s == 0.0 and "span" in short.reason
    small = np.full(t.size, np.radians(0.01))
    assert yaw_bias_from_reference(t, small, t_ref, ref).bias_rad_s == 0.0  # below the threshold


def test_fusion_start_ignores_waving_before_the_walk() -> None:
    acc, mag, gyro, psi = _turning_phone()
    w = gyro.xyz.copy()
    w[acc.t_s < 5.0, 2] += 3.0  # violent rotation reported before the walk (a figure-eight), magnetometer unmoved
    bad = Stream(gyro.t_s, w, "gyro")
    late = attitude_track(acc, mag, bad, trusted_fn=lambda t, up, m: t < 9.0, start_s=5.0)
    err = (late.at(acc.t_s) - psi + 180) % 360 - 180
    assert np.abs(err[acc.t_s >= 5.0]).max() < 0.5
    seeded = attitude_track(acc, mag, bad, trusted_fn=lambda t, up, m: t < 9.0)
    err0 = (seeded.at(acc.t_s) - psi + 180) % 360 - 180
    assert np.abs(err0[acc.t_s >= 12.0]).max() > 5.0  # without a start the waving leaks into the heading


def _slowly_turning_still_phone(
    bias_rad_s: np.ndarray, turn_deg_s: float, pitch_deg: float = 0.0, seconds: float = 8.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A phone held still (no walking bounce) whose heading drifts at ``turn_deg_s`` — a hand turning during a
    pause — read by a gyro with a constant ``bias_rad_s``: (t, gyro, acc, up, mag) on a 50 Hz grid."""
    t = np.arange(0.0, seconds, 0.02)
    psi = 30.0 + turn_deg_s * t
    acc = np.zeros((t.size, 3))
    mag = np.zeros((t.size, 3))
    for i, h in enumerate(psi):
        acc[i], mag[i] = readings(attitude(float(h), pitch_deg))
    up = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    # the heading changes at +turn (clockwise): body rate −turn about up (dψ/dt = −ω·up)
    omega = -np.radians(turn_deg_s) * up
    return t, omega + bias_rad_s, acc, up, mag


def test_still_spell_bias_subtracts_the_rotation_the_magnetometer_sees() -> None:
    from navpdr.pdr.attitude import gyro_bias_rad_s, reference_rate_rad_s, still_spells

    bias = np.array([0.001, -0.002, 0.0012])
    t, w, acc, up, mag = _slowly_turning_still_phone(bias, turn_deg_s=-0.7)  # a simulated pause: 0.7°/s drift
    # the 1-s σ window is not still within 0.5 s of the record's ends; then 0.5 s more is trimmed at both ends
    assert still_spells(t, w, acc) == [(50, 351)]
    # the rotation from gravity and field: −0.7°/s of heading = +0.7°/s counter-clockwise about up (= z, flat)
    np.testing.assert_allclose(np.degrees(reference_rate_rad_s(t, up, mag)), [0.0, 0.0, 0.7], atol=1e-3)
    np.testing.assert_allclose(gyro_bias_rad_s(t, w, acc, mag_ut=mag), bias, atol=2e-5)
    # without the reference the turning hand is taken for bias (0.7°/s = 0.0122 rad/s on z)
    naive = gyro_bias_rad_s(t, w, acc)
    assert naive[2] == pytest.approx(bias[2] + np.radians(0.7), abs=1e-5)


def test_still_spell_reference_rate_of_a_tilted_phone_is_about_up() -> None:
    from navpdr.pdr.attitude import gyro_bias_rad_s, reference_rate_rad_s

    bias = np.array([-0.003, 0.0005, 0.002])
    t, w, acc, up, mag = _slowly_turning_still_phone(bias, turn_deg_s=0.5, pitch_deg=40.0)
    ref = reference_rate_rad_s(t, up, mag)
    np.testing.assert_allclose(ref, np.radians(-0.5) * up.mean(axis=0), atol=2e-5)
    np.testing.assert_allclose(gyro_bias_rad_s(t, w, acc, mag_ut=mag), bias, atol=3e-5)


def test_short_or_moving_spells_give_no_bias() -> None:
    from navpdr.pdr.attitude import gyro_bias_rad_s

    t, w, acc, _up, mag = _slowly_turning_still_phone(np.array([0.0, 0.0, 0.01]), 0.0, seconds=2.5)
    assert np.all(gyro_bias_rad_s(t, w, acc, mag_ut=mag) == 0.0)  # 1.5 s after trimming: under 2 s
    t, w, acc, _up, mag = _slowly_turning_still_phone(np.array([0.0, 0.0, 0.01]), 0.0)
    walking = acc + np.column_stack([np.zeros((t.size, 2)), 2.0 * np.sin(2 * np.pi * 1.9 * t)])
    assert np.all(gyro_bias_rad_s(t, w, walking, mag_ut=mag) == 0.0)


def test_yaw_bias_parts_must_agree() -> None:
    from navpdr.pdr.attitude import yaw_bias_from_reference

    t = np.arange(0.0, 600.0, 0.02)
    rate = np.full(t.size, np.radians(0.1))  # 0.1 deg/s gyro bias, walker straight
    t_ref = np.arange(5.0, 595.0, 0.5)
    ref = np.full(t_ref.size, 200.0) + np.random.default_rng(0).normal(0, 3.0, t_ref.size)
    assert yaw_bias_from_reference(t, rate, t_ref, ref, parts=3).bias_rad_s == pytest.approx(np.radians(0.1), rel=0.03)
    # a reference whose error grows in the first third only (a half-circle through a badly calibrated field):
    # the same overall slope, but the parts disagree, so no bias
    no_bias = np.zeros(t.size)
    bent = ref - np.clip(t_ref, 0, 200.0) * 0.3
    assert yaw_bias_from_reference(t, no_bias, t_ref, bent).bias_rad_s > np.radians(0.05)  # one slope: a "bias"
    split = yaw_bias_from_reference(t, no_bias, t_ref, bent, parts=3)
    assert split.bias_rad_s == 0.0 and not split.used and "disagree" in split.reason
    assert len(split.part_slopes_deg_s) == 3


def _swaying_phone(turn_in_pause_deg: float = 0.0) -> tuple[Stream, Stream, Stream, np.ndarray]:
    """A flat phone swaying ±5° at 0.9 Hz about 20° for 60 s, every sensor paused over (30, 40) s — its
    gyro at its fastest (28°/s) either side — and turned by ``turn_in_pause_deg`` during the pause."""
    t = np.arange(0.0, 60.0, 0.02)
    w = 2 * np.pi * 0.9
    psi = 20.0 + 5.0 * np.sin(w * t) + np.where(t >= 35.0, turn_in_pause_deg, 0.0)
    keep = (t <= 30.0) | (t >= 40.0)
    t, psi = t[keep], psi[keep]
    acc, mag = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    for i, h in enumerate(psi):
        acc[i], mag[i] = readings(attitude(float(h)))
    rate = np.radians(5.0) * w * np.cos(w * t)  # dψ/dt, clockwise: body rate −dψ/dt about z
    gyro = np.column_stack([np.zeros(t.size), np.zeros(t.size), -rate])
    return Stream(t, acc, "acc"), Stream(t, mag, "mag"), Stream(t, gyro, "gyro"), psi


def test_no_rotation_is_integrated_over_a_pause_of_the_gyro() -> None:
    # the magnetometer distrusted from 25 s: after the pause the heading is the gyro's alone; joining the
    # rates either side of the pause would have integrated 28°/s for 10 s
    acc, mag, gyro, psi = _swaying_phone()
    att = attitude_track(acc, mag, gyro, trusted_fn=lambda t, up, m: t < 25.0)
    after = acc.t_s >= 40.0
    err = (att.at(acc.t_s[after]) - psi[after] + 180) % 360 - 180
    assert np.abs(err).max() < 1.0


def test_the_heading_starts_again_from_the_field_after_a_pause_of_the_gyro() -> None:
    # the walker turned 90° while the sensors paused: the field says so at once, a 60-s fusion would not
    acc, mag, gyro, psi = _swaying_phone(turn_in_pause_deg=90.0)
    att = attitude_track(acc, mag, gyro)
    later = acc.t_s >= 42.0
    err = (att.at(acc.t_s[later]) - psi[later] + 180) % 360 - 180
    assert np.abs(err).max() < 1.0
    assert Stream(mag.t_s, mag.xyz, "mag").inside_gaps([35.0], 1.0).tolist() == [True]
