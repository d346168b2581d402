"""Step-length models fitted to GNSS segments and chosen by cross-validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.errors import CalibrationError
from navpdr.geo import LocalFrame
from navpdr.pdr.step_models import StepFeatures, fit_step_length, step_features
from navpdr.walk import Positions

LAT0, LON0 = 47.4, 8.5


def _features(freq_hz: np.ndarray) -> StepFeatures:
    t = np.cumsum(1 / freq_hz)
    rng = np.random.default_rng(0)
    return StepFeatures(t, 1 / freq_hz, freq_hz, 4.0 + rng.uniform(0, 4, t.size), 1.0 + rng.uniform(0, 1, t.size))


def _gnss_along(t_steps: np.ndarray, lengths: np.ndarray) -> Positions:
    frame = LocalFrame(LAT0, LON0)
    tg = np.arange(0.0, t_steps[-1] + 1.0, 1.0)
    n = np.interp(tg, t_steps, np.cumsum(lengths))
    lat, lon = frame.to_latlon(np.zeros(tg.size), n)
    return Positions(tg, lat, lon)


def test_linear_frequency_model_is_recovered_and_chosen() -> None:
    f = np.concatenate([np.full(80, 1.5), np.full(80, 2.1), np.full(80, 1.7)])
    feats = _features(f)
    lengths = 0.1 + 0.35 * f
    gnss = _gnss_along(feats.t_s, lengths)
    m = fit_step_length(feats, gnss, (0.0, float(feats.t_s[-1])), LocalFrame(LAT0, LON0))
    assert m.name == "linear"
    np.testing.assert_allclose(m.params, [0.1, 0.35], atol=0.05)
    assert m.cv_rmse_m < min(v for k, v in m.all_cv_rmse_m.items() if k != "linear")
    np.testing.assert_allclose(m.predict(feats), lengths, atol=0.02)


def test_weinberg_model_is_recovered() -> None:
    feats = _features(np.full(300, 1.8))
    lengths = 0.48 * feats.range_ms2**0.25
    gnss = _gnss_along(feats.t_s, lengths)
    m = fit_step_length(feats, gnss, (0.0, float(feats.t_s[-1])), LocalFrame(LAT0, LON0), ("constant", "weinberg"))
    assert m.name == "weinberg"
    assert m.params[0] == pytest.approx(0.48, rel=0.02)


def test_step_features_from_signal() -> None:
    t = np.arange(0.0, 10.0, 0.02)
    x = 2.0 * np.sin(2 * np.pi * 2.0 * t)  # steps every 0.5 s, range 4 m/s²
    ts = np.arange(1.0, 9.0, 0.5)
    f = step_features(ts, t, x)
    np.testing.assert_allclose(f.interval_s, 0.5)
    np.testing.assert_allclose(f.freq_hz, 2.0)
    np.testing.assert_allclose(f.range_ms2, 4.0, atol=0.05)
    np.testing.assert_allclose(f.mean_abs_ms2, 4 / np.pi, atol=0.05)


def test_too_few_steps_is_a_calibration_error() -> None:
    feats = _features(np.full(3, 1.8))
    gnss = _gnss_along(np.array([0.0, 5.0, 10.0]), np.array([0.7, 0.7, 0.7]))
    with pytest.raises(CalibrationError):
        fit_step_length(feats, gnss, (0.0, 10.0), LocalFrame(LAT0, LON0))


def test_steep_linear_fit_is_rejected_and_predictions_stay_in_the_fitted_range() -> None:
    from navpdr.pdr.step_models import MAX_LINEAR_SLOPE_M_PER_HZ

    # cadence alternating 1.75 / 1.85 Hz every 20 s while GNSS says 0.9 / 0.6 m steps: β = −3 m/Hz
    f = np.concatenate([np.full(36, 1.75), np.full(37, 1.85)] * 3)
    feats = _features(f)
    lengths = np.where(f < 1.8, 0.9, 0.6)
    gnss = _gnss_along(feats.t_s, lengths)
    window = (0.0, float(feats.t_s[-1]))
    m = fit_step_length(feats, gnss, window, LocalFrame(LAT0, LON0), ("constant", "linear"))
    assert m.name == "constant"
    assert "linear" in m.rejected and "linear" not in m.all_cv_rmse_m
    assert m.to_json()["rejected"]["linear"].startswith("slope -3.0")
    assert MAX_LINEAR_SLOPE_M_PER_HZ == 2.5
    # a plausible linear model fitted on 1.6–2.0 Hz does not extrapolate to a cadence of 1.2 Hz
    f2 = np.concatenate([np.full(80, 1.6), np.full(80, 2.0), np.full(80, 1.8)])
    feats2 = _features(f2)
    m2 = fit_step_length(feats2, _gnss_along(feats2.t_s, 0.1 + 0.35 * f2), (0.0, float(feats2.t_s[-1])),
                         LocalFrame(LAT0, LON0), ("linear",))  # fmt: skip
    lo, hi = m2.fitted_range_m
    assert lo == pytest.approx(0.1 + 0.35 * 1.6, abs=0.02) and hi == pytest.approx(0.1 + 0.35 * 2.0, abs=0.02)
    slow = _features(np.full(20, 1.2))
    np.testing.assert_allclose(m2.predict(slow), lo)


@pytest.mark.parametrize("lag_s", [0.0, 8.0])
def test_gnss_delay_behind_the_steps_is_found_from_the_onset_of_walking(lag_s: float) -> None:
    from navpdr.geo import LocalFrame
    from navpdr.pdr.step_models import delayed, gnss_delay_s
    from navpdr.walk import Positions

    frame = LocalFrame(34.982, 135.964)
    steps = np.arange(5.0, 70.0, 0.5)  # 2 steps a second from 5 s on
    t = np.arange(0.0, 70.0, 1.0)
    north = 0.7 * np.searchsorted(steps, t - lag_s)  # the GNSS track: 0.7-m steps, lag_s late
    lat, lon = frame.to_latlon(np.zeros(t.size), north)
    gnss = Positions(t, lat, lon, np.full(t.size, 3.0), "gnss")
    d = gnss_delay_s(steps, gnss, (5.0, 60.0), frame)
    assert d.used == (lag_s > 0) and d.delay_s == pytest.approx(lag_s, abs=0.5)
    assert delayed(gnss, d.delay_s).t_s[0] == pytest.approx(-d.delay_s)


def _low_passed_straight(tau_s: float) -> tuple[np.ndarray, Positions, LocalFrame]:
    """(step times, fixes, frame): 2 steps a second of 0.7 m north from 5 s on, seen by a receiver whose position
    filter is a first-order low-pass of ``tau_s`` seconds (1 Hz, from rest)."""
    frame = LocalFrame(34.982, 135.964)
    steps = np.arange(5.0, 70.0, 0.5)
    t = np.arange(0.0, 70.0, 1.0)
    distance = 0.7 * np.searchsorted(steps, t).astype(float)
    a = math.exp(-1.0 / tau_s)
    north = np.zeros(t.size)
    for k in range(t.size):  # the receiver's filter, from rest
        north[k] = a * (north[k - 1] if k else 0.0) + (1.0 - a) * distance[k]
    lat, lon = frame.to_latlon(np.zeros(t.size), north)
    return steps, Positions(t, lat, lon, np.full(t.size, 3.0), "gnss"), frame


def test_a_low_passed_gnss_track_is_found_and_unfiltered() -> None:
    # a receiver whose position filter is a first-order low-pass of 12 s: a plain delay fitted to it leaves the
    # walk's start too slow (the step length short); the low-pass is found and undone
    from navpdr.pdr.step_models import gnss_delay_s

    steps, gnss, frame = _low_passed_straight(12.0)
    t = gnss.t_s
    d = gnss_delay_s(steps, gnss, (5.0, 60.0), frame)
    assert d.used and d.smoothing_s == pytest.approx(12.0, abs=1.0) and d.delay_s == pytest.approx(0.0, abs=1.0)
    assert d.residual_m < 0.5 * d.residual_delay_m  # it explains the path far better than any plain delay
    undone = d.undo(gnss, frame)
    _, n = frame.to_enu(undone.lat_deg, undone.lon_deg)
    walked = np.interp(60.0, t, n) - np.interp(20.0, t, n)  # 80 steps of 0.7 m
    assert walked == pytest.approx(56.0, rel=0.05)
    assert "smoothing_s" in d.to_json()


def test_a_low_passed_winding_walk_is_found_on_the_steps_track_not_their_count() -> None:
    # a walk that zigzags (a right angle every 16 steps) seen by a receiver low-passing at 6 s: the filter cuts
    # every corner, so the GNSS path is shorter than the steps' and grows unevenly, which a low-pass of the step
    # count explains only roughly (τ 4 s); the arc length of the low-passed track of the steps' headings exactly
    from navpdr.geo import LocalFrame
    from navpdr.pdr.step_models import gnss_delay_s
    from navpdr.walk import Positions

    frame = LocalFrame(34.982, 135.964)
    steps = np.arange(5.0, 70.0, 0.5)
    heading = np.where((np.arange(steps.size) // 16) % 2 == 0, 0.0, 90.0)  # north, east, north, …
    t = np.arange(0.0, 70.0, 1.0)
    k = np.searchsorted(steps, t)
    east = 0.7 * np.concatenate([[0.0], np.cumsum(np.sin(np.radians(heading)))])[k]
    north = 0.7 * np.concatenate([[0.0], np.cumsum(np.cos(np.radians(heading)))])[k]
    a = math.exp(-1.0 / 6.0)
    for x in (east, north):  # the receiver's filter, from rest, in place
        for i in range(t.size):
            x[i] = a * (x[i - 1] if i else 0.0) + (1.0 - a) * x[i]
    lat, lon = frame.to_latlon(east, north)
    gnss = Positions(t, lat, lon, np.full(t.size, 3.0), "gnss")
    on_count = gnss_delay_s(steps, gnss, (5.0, 60.0), frame)
    on_track = gnss_delay_s(steps, gnss, (5.0, 60.0), frame, heading + 37.0)  # any constant offset
    assert on_track.used and (on_track.delay_s, on_track.smoothing_s) == (0.0, 6.0)
    assert on_track.residual_m < 1e-6  # the model is the receiver's: exact
    assert on_count.smoothing_s != 6.0 and on_count.residual_m > 0.1


def test_on_a_straight_walk_the_steps_track_is_their_count() -> None:
    from navpdr.geo import LocalFrame
    from navpdr.pdr.step_models import gnss_delay_s
    from navpdr.walk import Positions

    frame = LocalFrame(34.982, 135.964)
    steps = np.arange(5.0, 70.0, 0.5)
    t = np.arange(0.0, 70.0, 1.0)
    north = 0.7 * np.searchsorted(steps, t - 3.0)
    lat, lon = frame.to_latlon(np.zeros(t.size), north)
    gnss = Positions(t, lat, lon, np.full(t.size, 3.0), "gnss")
    a, b = (
        gnss_delay_s(steps, gnss, (5.0, 60.0), frame),
        gnss_delay_s(steps, gnss, (5.0, 60.0), frame, np.full(steps.size, 12.0)),
    )
    assert (a.used, a.delay_s, a.smoothing_s) == (b.used, b.delay_s, b.smoothing_s) == (True, 3.0, 0.0)


def test_headings_that_do_not_match_the_path_leave_the_fit_on_the_count() -> None:
    # a straight walk seen through a 12-s low-pass, with step headings that swing ±60° (a phone being handled):
    # their track's path explains the GNSS path worse than the count does, so the count's fit is kept
    from navpdr.pdr.step_models import gnss_delay_s

    steps, gnss, frame = _low_passed_straight(12.0)
    swinging = np.random.default_rng(1).uniform(-60.0, 60.0, steps.size)
    assert gnss_delay_s(steps, gnss, (5.0, 60.0), frame, swinging) == gnss_delay_s(steps, gnss, (5.0, 60.0), frame)


def test_a_fit_on_one_segment_with_steps_is_not_determined() -> None:
    # IPIN 2023: a walker who stands most of the calibration window steps in one 10-s segment only; a constant
    # fitted to that segment alone is checked by no left-out segment (its GNSS "walked" 984 m in 60 s)
    feats = _features(np.full(14, 1.8))  # 7.8 s of steps, then standing
    gnss = _gnss_along(feats.t_s, np.full(14, 0.7))
    gnss = Positions(np.append(gnss.t_s, 60.0), np.append(gnss.lat_deg, gnss.lat_deg[-1]),
                     np.append(gnss.lon_deg, gnss.lon_deg[-1]))  # fmt: skip
    with pytest.raises(CalibrationError, match="too few segments to cross-validate"):
        fit_step_length(feats, gnss, (0.0, 60.0), LocalFrame(LAT0, LON0))


def _straight_walk_fixes(seed: int, lag_s: float, first_fix_s: float = 0.0) -> tuple[np.ndarray, Positions, LocalFrame]:
    """(step times, fixes, frame): a walk north from rest at 5 s, a step of 0.7 m every 0.55 s, seen by the
    simulator's GNSS (its second-order Gauss-Markov error, σ 3 m, 40 s; no dropouts) ``lag_s`` late, with no
    fixes before ``first_fix_s``."""
    from navpdr.sim.gnss import simulate_gnss

    frame = LocalFrame(34.982, 135.964)
    steps = np.arange(5.0, 70.0, 0.55)

    def true_xy(t: np.ndarray) -> np.ndarray:
        return np.column_stack([np.zeros(np.size(t)), 0.7 * np.searchsorted(steps, t)])

    g = simulate_gnss(true_xy, 70.0, np.random.default_rng(seed), sigma_m=3.0, tau_s=40.0, dropouts_per_min=0.0,
                      until_s=None, lag_s=lag_s)  # fmt: skip
    keep = g.t_s >= first_fix_s
    lat, lon = frame.to_latlon(g.xy_m[keep, 0], g.xy_m[keep, 1])
    return steps, Positions(g.t_s[keep], lat, lon, g.acc_m[keep], "gnss"), frame


def test_a_wandering_gnss_error_without_lag_gets_no_delay() -> None:
    # the GNSS error's slow wander can halve the residual with a delay of 1-4 s (the old rule's only test), but
    # it does not hold the fixes still while the steps count, as a lag does at the walking onset: refused
    from navpdr.pdr.step_models import MIN_DELAY_GAIN, gnss_delay_s

    fits = [gnss_delay_s(*_straight_walk_fixes(seed, 0.0)[:2], (5.0, 60.0), LocalFrame(34.982, 135.964))
            for seed in range(100, 250)]  # fmt: skip
    by_ratio = [f for f in fits if f.fitted_delay_s > 0 and f.residual_m < MIN_DELAY_GAIN * f.residual_none_m]
    assert len(by_ratio) >= 5  # the walks the residual ratio alone took (10 of 150)
    assert not any(f.used for f in fits)
    for f in by_ratio:
        assert f.onset_residual_m >= MIN_DELAY_GAIN * f.onset_residual_none_m
        assert f.to_json()["reason"].startswith("the walking onset does not pin the delay")
        assert f.to_json()["fitted_delay_s"] == f.fitted_delay_s and f.to_json()["delay_s"] == 0.0


def test_a_real_lag_under_the_same_wander_keeps_its_delay() -> None:
    from navpdr.pdr.step_models import gnss_delay_s

    fits = [gnss_delay_s(*_straight_walk_fixes(seed, 5.0)[:2], (5.0, 60.0), LocalFrame(34.982, 135.964))
            for seed in range(100, 250)]  # fmt: skip
    plain = [f.delay_s for f in fits if f.used and f.smoothing_s == 0]
    assert sum(f.used for f in fits) >= 0.9 * len(fits)  # 137 of 150 (121 plain, 16 low-pass), 2 refused
    assert sum(bool(f.reason) for f in fits) <= 0.05 * len(fits)
    assert abs(float(np.median(plain)) - 5.0) <= 1.0


def test_fixes_that_start_after_the_walking_onset_pin_no_delay_and_measure_no_held_path() -> None:
    # a dropout over the onset: the first fix 8 s after walking started. Before it the GNSS path is the first fix
    # held still, which looked like an 8-s delay and made the step short; only the fixes' span is used now
    from navpdr.pdr.step_models import gnss_delay_s

    steps, gnss, frame = _straight_walk_fixes(3, 0.0, first_fix_s=13.0)
    d = gnss_delay_s(steps, gnss, (5.0, 60.0), frame)
    assert not d.used and d.delay_s == 0.0
    iv = np.full(steps.size, 0.55)
    feats = StepFeatures(steps, iv, 1 / iv, np.zeros(steps.size), np.zeros(steps.size))
    m = fit_step_length(feats, gnss, (5.0, 60.0), frame, ("constant",))
    assert m.params[0] == pytest.approx(0.7, rel=0.05)
