"""Failure classes found on the held-out real walks (issue 20), each pinned: the mechanism on synthetic data,
the real walk that showed it on ../shared (skipped without it). Figures: ``python -m bench.pdr_baseline``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from navpdr.pdr import PdrConfig, run
from navpdr.pdr.attitude import fuse_heading_deg
from navpdr.pdr.run import MIN_CALIBRATION_S, MIN_WALK_RUN_S, calibration_window
from navpdr.pdr.steps import magnitude, walking_span
from navpdr.walk import Stream, Walk

from .conftest import gait_acc, synthetic_walk


def test_a_blip_of_motion_before_the_walk_does_not_start_the_walking_span() -> None:
    t, acc = gait_acc(40, 2.0, 50.0, lead_s=20.0, tail_s=5.0)
    a = magnitude(acc)
    blip = (t >= 2.0) & (t < 3.2)  # a second of lifting the phone, long before walking
    a[blip] += 2.0 * np.sin(2 * np.pi * 3.0 * t[blip])
    old = walking_span(t, a)
    new = walking_span(t, a, min_run_s=MIN_WALK_RUN_S)
    assert old is not None and new is not None
    assert old[0] < 3.5  # the blip used to start the walk
    assert new[0] == pytest.approx(20.0, abs=0.6) and new[1] == pytest.approx(40.0, abs=0.6)
    # a recording that is all short blips keeps the plain rule
    assert walking_span(t[blip], a[blip], min_run_s=MIN_WALK_RUN_S) is not None


def test_the_heading_filter_forgets_the_gyro_after_handling() -> None:
    t = np.arange(0.0, 120.0, 0.02)
    mag = np.full(t.size, 40.0)  # the walker heads 40° throughout
    yaw = np.zeros(t.size)
    yaw[(t >= 10.0) & (t < 20.0)] = np.radians(12.0)  # handling: the integrated yaw gains 120° that never happened
    restart = np.zeros(t.size, dtype=bool)
    restart[np.searchsorted(t, 20.0)] = True
    kept = fuse_heading_deg(t, mag, yaw, time_constant_s=60.0, track_bias=False)
    forgot = fuse_heading_deg(t, mag, yaw, time_constant_s=60.0, track_bias=False, restart=restart)
    later = t >= 30.0
    err_kept = np.abs((kept[later] - 40.0 + 180.0) % 360.0 - 180.0)
    err_forgot = np.abs((forgot[later] - 40.0 + 180.0) % 360.0 - 180.0)
    assert err_forgot.max() < 1.0
    assert err_kept.min() > 10.0  # without the restart the 60-s filter still carries the handling at 120 s


def _standing_walk() -> tuple[Walk, float]:
    """The synthetic walk with 30 s of standing put before it; the time walking starts."""
    w = synthetic_walk()
    lead = 30.0
    acc = Stream(np.concatenate([np.arange(0.0, lead, 0.02), w.acc.t_s + lead]),
                 np.vstack([np.tile([0.0, 0.0, 9.80665], (1500, 1)), w.acc.xyz]), "acc")  # fmt: skip
    assert w.mag is not None and w.gnss is not None
    mag = Stream(np.concatenate([np.arange(0.0, lead, 0.02), w.mag.t_s + lead]),
                 np.vstack([np.tile(w.mag.xyz[0], (1500, 1)), w.mag.xyz]), "mag")  # fmt: skip
    g = w.gnss
    gnss = type(g)(
        np.concatenate([np.arange(0.0, lead, 1.0), g.t_s + lead]),
        np.concatenate([np.full(30, g.lat_deg[0]), g.lat_deg]), np.concatenate([np.full(30, g.lon_deg[0]), g.lon_deg]),
        np.full(30 + len(g), 3.0), "gnss",
    )  # fmt: skip
    return Walk(acc=acc, mag=mag, gnss=gnss, meta=dict(w.meta)), lead + 2.0


def test_a_calibration_window_the_walker_stood_through_falls_back_on_every_default() -> None:
    walk, w0 = _standing_walk()
    cfg = PdrConfig(method="fusion", calibrate_until_s=w0 - 1.0)
    with pytest.raises(Exception, match="calibration window is empty"):
        calibration_window(walk, cfg)  # the paper method still needs walking to learn its detector
    (a, b), _ = calibration_window(walk, cfg, allow_standing=True)
    assert (a, b) == pytest.approx((w0 - 1.0 - MIN_CALIBRATION_S, w0 - 1.0))
    r = run(walk, cfg)
    c = r.collection
    assert c["calibration_standing"] is True
    assert "not determined" in c["step_length_note"] and c["step_length_model"]["params"] == [0.7]
    assert c["walking_offset"] is None or c["walking_offset"]["applied"] is False
    assert r.error_m is not None and r.reference_path_m
    # 0.70-m default steps for 0.75-m true ones and the magnetometer's heading: measured 10.1 % of the path
    assert 100.0 * r.error_m["p95"] / r.reference_path_m < 15.0


def _ipin_pct(shared: Path, trial: str) -> tuple[float, dict[str, object]]:
    from bench.pdr_lodo import score_track, setup
    from navpdr.readers import read_any

    walk, _ = read_any(shared / "walks" / "ipin2023" / f"IPIN2023_T3_TrainingTrial{trial}.txt")
    todo = setup("ipin2023", walk)
    assert todo is not None
    r = run(*todo)
    return score_track("ipin2023", walk, r.track, math.nan), r.collection


def test_ipin_trial_standing_until_the_first_posi_is_dead_reckoned(shared_data: Path) -> None:
    # refused before ("calibration window is empty"): walking starts 2 s after the first POSI
    pct, c = _ipin_pct(shared_data, "21_repetition01")
    assert c["calibration_standing"] is True
    assert pct < 15.0  # measured 6.7 % of the POSI path at p75


def test_ipin_trial_with_a_figure_eight_after_a_blip_of_motion(shared_data: Path) -> None:
    # the walking span started in the second before the figure-eight, and the 60-s filter carried the waving's
    # integrated yaw into the walk: 150° off, 63 % of the path
    pct, _ = _ipin_pct(shared_data, "05_repetition01")
    assert pct < 20.0  # measured 10.8 %


def test_ipin_trial_whose_magnetometer_fits_are_all_refused_is_anchored_on_it(shared_data: Path) -> None:
    # every fit refused and no GNSS course indoors: the gyro alone gave a heading 150° off (55 % of the path)
    pct, c = _ipin_pct(shared_data, "01_repetition01")
    mag = c["magnetometer"]
    assert isinstance(mag, dict) and mag["fit"] is None
    assert any("as recorded anchors it" in n for n in mag["notes"])
    assert pct < 20.0  # measured 9.8 %


def test_gnss_fixes_too_inaccurate_to_measure_a_path_do_not_fit_the_step_length() -> None:
    from dataclasses import replace

    walk = synthetic_walk()
    assert walk.gnss is not None
    good = run(walk, PdrConfig(method="fusion"))
    assert good.collection["step_length_note"] == ""
    g = walk.gnss
    vague = replace(walk, gnss=type(g)(g.t_s, g.lat_deg, g.lon_deg, np.full(len(g), 35.0), "gnss"))
    r = run(vague, PdrConfig(method="fusion"))
    assert "fewer than two GNSS fixes within 20 m" in r.collection["step_length_note"]
    assert r.collection["step_length_model"]["params"] == [0.7]


def test_ipin_trial_whose_indoor_gnss_reports_33_m_keeps_the_default_step(shared_data: Path) -> None:
    # its indoor GNSS "walked" 92 m in the 60 s before the first POSI and fitted 0.94-m steps: 47 % of the path
    pct, c = _ipin_pct(shared_data, "21_repetition04")
    assert "not determined" in str(c["step_length_note"])
    assert pct < 30.0


def test_fidgeting_through_a_long_stop_is_not_counted_as_steps() -> None:
    from navpdr.pdr.robust_steps import RobustStepConfig, detect_steps_robust

    rate = 50.0
    t = np.arange(0.0, 60.0, 1.0 / rate)
    rng = np.random.default_rng(3)
    a = np.full(t.size, 9.80665) + rng.normal(0.0, 0.02, t.size)
    walking = (t < 20.0) | (t >= 40.0)
    a[walking] += 3.0 * np.sin(2 * np.pi * 1.8 * t[walking])  # steps of about 6 m/s² peak to peak
    stop = ~walking
    a[stop] += 0.35 * np.sin(2 * np.pi * 1.4 * t[stop])  # swaying at an exhibit: regular, a tenth as strong
    acc = Stream(t, np.column_stack([np.zeros(t.size), np.zeros(t.size), a]), "acc")
    steps = detect_steps_robust(acc)
    old = detect_steps_robust(acc, RobustStepConfig(weak_run_frac=0.0))
    in_stop = (steps.t_s > 21.0) & (steps.t_s < 39.0)
    assert int(((old.t_s > 21.0) & (old.t_s < 39.0)).sum()) > 15  # the ±2-s adaptive threshold let them through
    assert int(in_stop.sum()) == 0
    assert abs(steps.count - 2 * 20 * 1.8) <= 4
