from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import CalibrationError, ConfigError
from navpdr.pdr import PdrConfig, count_steps, run
from navpdr.walk import Positions, Stream, Walk
from tests.pdr.conftest import sphere_points, synthetic_walk

FIXED0 = PdrConfig(method="paper", declination="fixed", declination_west_deg=0.0, mag_calibration="none")


def test_config_validation() -> None:
    assert PdrConfig().method == "fusion"  # the library and the CLI share one default
    for bad in (
        {"method": "nope"},
        {"calibrate_until_s": -1.0},
        {"calibrate_fraction": 1.5},
        {"mag_window_s": (5.0, 2.0)},
        {"declination": "fixed"},
        {"declination": "gsi"},
        {"declination": "fixed", "declination_west_deg": 120.0},
        {"acc_rate_hz": 0.0},
        {"mag_calibration": "magic"},
        {"track_start": "somewhere"},
    ):
        with pytest.raises(ConfigError):
            PdrConfig(**bad)  # type: ignore[arg-type]
    assert "method=fusion" in str(PdrConfig())


def test_whole_chain_on_a_synthetic_walk(synth_walk: Walk) -> None:
    r = run(synth_walk, FIXED0)
    assert r.calibration_window_s[0] == pytest.approx(2.0, abs=0.6)
    assert r.calibration_window_s[1] == pytest.approx(62.0, abs=1.0)
    assert r.step_length.step_length_m == pytest.approx(0.75, abs=0.01)  # 1.425 m/s / 1.9 Hz
    assert r.calibration_steps == pytest.approx(114, abs=2)
    assert len(r.steps) == 228
    # PDR starts about a second before the turn at 62 s (north), then walks east: ~116 steps of 0.75 m
    np.testing.assert_allclose(r.track.heading_deg, np.where(r.track.t_s < 62.0, 0.0, 90.0))
    assert r.track.t0_s == 61.0  # the last fix before the window ends
    assert len(r.track) == pytest.approx((2.0 + 228 / 1.9 - 61.0) * 1.9, abs=1.5)  # every step after t0
    assert r.track.distance_m == pytest.approx(0.75 * len(r.track), rel=0.01)
    assert r.reference == "gnss" and r.error_m is not None
    assert r.error_m["final"] < 1.0 and r.error_m["p95"] < 1.0
    j = r.to_json()
    assert {"steps", "step_length_m", "distance_m", "duration_s", "error_m"} <= set(j)
    assert set(j["error_m"]) == {"final", "p50", "p95", "rmse"}
    json.dumps(j)


def test_hard_iron_from_a_calibration_walk() -> None:
    offset = (20.0, -15.0, 8.0)
    walk = synthetic_walk(offset_ut=offset)
    biased = run(walk, FIXED0)
    cal = Walk(acc=walk.acc, mag=Stream(np.arange(2000) * 0.02, sphere_points(2000, offset, 47.0, 0.3), "mag"))
    fixed = run(walk, replace(FIXED0, mag_calibration_walk=cal))
    assert fixed.mag_fit is not None
    np.testing.assert_allclose(fixed.mag_fit.centre_ut, offset, atol=0.1)
    assert fixed.error_m is not None and biased.error_m is not None
    assert fixed.error_m["final"] < 1.0 < biased.error_m["final"]


def test_declination_rotates_the_track(synth_walk: Walk) -> None:
    r = run(synth_walk, replace(FIXED0, declination_west_deg=7.83))
    np.testing.assert_allclose(r.track.heading_deg, np.where(r.track.t_s < 62.0, 360.0, 90.0) - 7.83)
    w = run(synth_walk, replace(FIXED0, declination="wmm"))
    assert 7.5 < w.declination.west_deg < 8.5  # WMM-2020 at the study's point, June 2022


def test_ground_truth_reference_wins(synth_walk: Walk) -> None:
    g = synth_walk.gnss
    assert g is not None
    walk = replace(synth_walk, ref=Positions(g.t_s, g.lat_deg, g.lon_deg, None, "ref"))
    assert run(walk, FIXED0).reference == "ref"


def test_bad_inputs(synth_walk: Walk) -> None:
    with pytest.raises(CalibrationError, match="no GNSS"):
        run(replace(synth_walk, gnss=None), FIXED0)
    with pytest.raises(CalibrationError, match="no magnetometer"):
        run(replace(synth_walk, mag=None), FIXED0)
    with pytest.raises(ConfigError, match="outside the walk"):
        run(synth_walk, replace(FIXED0, calibrate_until_s=500.0))
    with pytest.raises(ConfigError, match="empty"):
        run(synth_walk, replace(FIXED0, calibrate_until_s=2.0))
    with pytest.raises(CalibrationError, match="outside"):
        run(synth_walk, replace(FIXED0, mag_window_s=(300.0, 400.0)))
    with pytest.raises(CalibrationError, match="degenerate"):  # the phone only yaws: all samples on one circle
        run(synth_walk, replace(FIXED0, mag_window_s=(0.0, 100.0)))
    still = Walk(acc=Stream(np.arange(1000) * 0.02, np.tile([0.0, 0.0, 9.81], (1000, 1)), "acc"))
    with pytest.raises(CalibrationError, match="no walking"):
        count_steps(still)
    late = synth_walk.gnss
    assert late is not None
    with pytest.raises(CalibrationError, match="needs GNSS"):
        run(replace(synth_walk, gnss=late.window(100.0, 200.0)), FIXED0)


def test_count_steps_with_truth(synth_walk: Walk) -> None:
    truth = 2.0 + np.arange(228) / 1.9 + 0.4
    r = count_steps(replace(synth_walk, ref_steps_t_s=truth))
    assert r.steps == 228 and r.truth == 228 and r.error_pct == 0.0
    assert count_steps(synth_walk).truth is None


#: Documented band for the whole chain on BJTU walk 2022-04-08_15-47-51 with the defaults (measured: final
#: 9.9 m, p95 11.0 m vs GNSS, 188 PDR steps of 0.74 m). A change outside it is a regression to look at.
BJTU_P95_BAND_M = (6.0, 16.0)
BJTU_FINAL_BAND_M = (5.0, 15.0)


def test_whole_chain_on_a_real_walk(shared_data: Path) -> None:
    from navpdr.readers import read_any

    walk, _ = read_any(shared_data / "walks" / "bjtu" / "2022-04-08_15-47-51.csv")
    r = run(walk, PdrConfig(method="paper"))
    assert r.error_m is not None and r.reference == "gnss"
    assert BJTU_P95_BAND_M[0] <= r.error_m["p95"] <= BJTU_P95_BAND_M[1]
    assert BJTU_FINAL_BAND_M[0] <= r.error_m["final"] <= BJTU_FINAL_BAND_M[1]
    assert 0.65 <= r.step_length.step_length_m <= 0.80
    assert 170 <= len(r.track) <= 205
    assert 7.0 < r.declination.west_deg < 7.8  # Beijing: ~7.4° W
    assert abs(r.track.frame.lat0_deg - 39.951) < 0.001 and abs(r.track.frame.lon0_deg - 116.332) < 0.001


def test_window_declared_by_the_walk_calibrates_the_magnetometer() -> None:
    offset = (20.0, -15.0, 8.0)
    walk = synthetic_walk(offset_ut=offset)
    # prepend a 10 s "figure-eight": the magnetometer sweeps the sphere while the phone stands
    t_cal = np.arange(0.0, 10.0, 0.02)
    mag = np.vstack([sphere_points(t_cal.size, offset, 47.0, 0.3), walk.mag.xyz])
    acc = np.vstack([np.tile([0.0, 0.0, 9.80665], (t_cal.size, 1)), walk.acc.xyz])
    assert walk.gnss is not None
    shifted = Walk(
        acc=Stream(np.r_[t_cal, walk.acc.t_s + 10.0], acc, "acc"),
        mag=Stream(np.r_[t_cal, walk.mag.t_s + 10.0], mag, "mag"),
        gnss=Positions(walk.gnss.t_s + 10.0, walk.gnss.lat_deg, walk.gnss.lon_deg, walk.gnss.acc_m, "gnss"),
        meta={**walk.meta, "mag_calibration_s": "0:10"},
    )
    r = run(shifted, replace(FIXED0, mag_calibration="window"))
    assert r.config.mag_window_s == (0.0, 10.0) and r.mag_fit is not None
    np.testing.assert_allclose(r.mag_fit.centre_ut, offset, atol=0.2)
    assert r.error_m is not None and r.error_m["final"] < 1.0
    # an explicit choice wins over the walk's declaration
    assert run(shifted, replace(FIXED0, mag_calibration="none")).config.mag_window_s is None
    with pytest.raises(ConfigError, match="mag_calibration_s"):
        run(replace(shifted, meta={"mag_calibration_s": "ten"}), FIXED0)


def test_the_track_can_start_where_walking_starts(synth_walk: Walk) -> None:
    r = run(synth_walk, replace(FIXED0, track_start="walk_start"))
    t_c0 = r.calibration_window_s[0]
    assert synth_walk.gnss is not None
    assert r.track.t0_s == float(synth_walk.gnss.t_s[synth_walk.gnss.t_s <= t_c0][-1])  # last fix before walking
    assert len(r.track) == len(r.steps)  # every detected step, the calibration window's too
    np.testing.assert_allclose(r.track.heading_deg, np.where(r.track.t_s < 62.0, 0.0, 90.0))
    assert r.step_length.step_length_m == pytest.approx(0.75, abs=0.01)
    assert r.error_m is not None and r.error_m["p95"] < 1.5
    assert r.config.to_json()["track_start"] == "walk_start"
    # without a good fix before walking starts: the first good one inside the window
    g = synth_walk.gnss
    assert g.acc_m is not None
    worse = replace(g, acc_m=np.where(g.t_s <= t_c0 + 3.0, 50.0, g.acc_m))
    r2 = run(replace(synth_walk, gnss=worse), replace(FIXED0, track_start="walk_start"))
    assert r2.track.t0_s == float(g.t_s[g.t_s > t_c0 + 3.0][0])


def test_default_window_ends_where_gnss_is_lost(synth_walk: Walk) -> None:
    assert synth_walk.gnss is not None
    lost = replace(synth_walk, gnss=synth_walk.gnss.window(0.0, 40.5))
    r = run(lost, FIXED0)
    assert r.calibration_window_s[1] == pytest.approx(40.0)
    assert r.track.t0_s == 40.0
    assert r.step_length.step_length_m == pytest.approx(0.75, abs=0.01)
