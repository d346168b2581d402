"""The issue-7 pipeline (method "fusion") end to end: synthetic walk and a real walk in a documented band."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.pdr.fusion import DEFAULT_OPTIONS
from navpdr.pdr.run import PdrConfig, run
from navpdr.walk import Walk


def test_fusion_is_registered_and_options_validated(synth_walk: Walk) -> None:
    PdrConfig(method="fusion")
    with pytest.raises(ConfigError, match="unknown fusion option"):
        run(synth_walk, PdrConfig(method="fusion", options={"bogus": 1}))
    with pytest.raises(ConfigError, match="mag_fit"):
        run(synth_walk, PdrConfig(method="fusion", options={"mag_fit": "sphere"}))


def test_fusion_on_synthetic_walk(synth_walk: Walk) -> None:
    r = run(synth_walk, PdrConfig(method="fusion"))
    assert r.config.method == "fusion"
    j = r.to_json()
    assert j["method"] == "fusion"
    # the synthetic walk has 228 steps; PDR covers the ones after the start fix at half the walking time
    assert r.steps.t_s.size == 228
    # heading east after the turn, 0.75 m steps, no magnetometer offset: the track ends near the GNSS end
    assert np.median(r.track.heading_deg[-50:]) == pytest.approx(90.0, abs=3.0)
    assert np.median(r.track.step_length_m) == pytest.approx(0.75, abs=0.05)
    assert r.error_m is not None and r.error_m["p95"] < 5.0
    c = r.collection
    assert c["magnetometer"]["fit"] is not None or c["magnetometer"]["notes"]
    assert c["step_length_model"]["model"] in ("constant", "weinberg", "kim", "linear")


def test_fusion_on_real_bjtu_walk_in_band(shared_data: Path) -> None:
    from navpdr.readers import read_any

    walk, _ = read_any(shared_data / "walks" / "bjtu" / "2022-04-08_15-47-51.csv")
    paper = run(walk, PdrConfig(method="paper", calibrate_fraction=0.4))
    new = run(walk, PdrConfig(method="fusion", calibrate_fraction=0.4))
    assert paper.error_m is not None and new.error_m is not None and new.reference_path_m
    pct = 100 * new.error_m["p95"] / new.reference_path_m
    # measured 3.8 % (bench/pdr_compare); paper 9.2 %. The band catches regressions, not noise.
    assert 1.0 < pct < 5.0
    assert new.error_m["p95"] < paper.error_m["p95"]


def test_fusion_honours_the_paper_settings(synth_walk: Walk) -> None:
    r = run(synth_walk, PdrConfig(method="fusion", declination="fixed", declination_west_deg=7.83))
    assert r.declination.west_deg == 7.83 and r.declination.source == "fixed"
    r = run(synth_walk, PdrConfig(method="fusion", mag_calibration="none"))
    assert r.collection["magnetometer"]["fit"] is None and r.mag_fit is None
    r = run(synth_walk, PdrConfig(method="fusion", mag_window_s=(0.0, 60.0)))
    m = r.collection["magnetometer"]
    # the synthetic phone only turns once (north, then east): a window before the turn cannot determine a fit;
    # the refusal is reported and the default calibration chain is used instead of an uncalibrated field
    assert "walk 0-60 s refused, falling back on mag_fit=auto_gnss" in m["notes"][0]
    assert m["fit"] == run(synth_walk, PdrConfig(method="fusion")).collection["magnetometer"]["fit"]


def test_fusion_bias_time_constant_option_is_validated_and_used(
    synth_walk: Walk, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dataclasses

    import navpdr.pdr.attitude as attitude
    from navpdr.walk import Stream

    with pytest.raises(ConfigError, match="bias_time_constant_s"):
        run(synth_walk, PdrConfig(method="fusion", options={"bias_time_constant_s": -1.0}))
    seen: list[object] = []
    real = attitude.fuse_heading_deg

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(kwargs.get("bias_time_constant_s"))
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(attitude, "fuse_heading_deg", spy)
    t = synth_walk.acc.t_s
    walk = dataclasses.replace(synth_walk, gyro=Stream(t, np.zeros((t.size, 3)), "gyro"))  # a still gyro
    r = run(walk, PdrConfig(method="fusion", options={"gyro_bias": "track", "bias_time_constant_s": 300.0}))
    with_option, seen[:] = list(seen), []
    run(walk, PdrConfig(method="fusion", options={"gyro_bias": "track"}))
    # one filter run, or two when the heading check sends it back with the magnetometer leading
    assert set(with_option) == {300.0} and set(seen) == {None} and len(with_option) == len(seen) >= 1
    assert r.collection["attitude"]["fused_gyro"] is True


def test_fusion_removes_a_gyro_yaw_bias_against_the_magnetometer(synth_walk: Walk) -> None:
    import dataclasses

    from navpdr.walk import Stream

    t = synth_walk.acc.t_s
    psi = np.where(t < 2.0 + 228 / 1.9 / 2, 0.0, 90.0)  # the synthetic walk's heading (its magnetometer)
    rate = np.gradient(np.radians(psi), t)
    bias = np.radians(0.3)  # an uncalibrated gyro: 0.3°/s on the (vertical) z axis
    gyro = np.column_stack([np.zeros(t.size), np.zeros(t.size), -rate + bias])
    walk = dataclasses.replace(synth_walk, gyro=Stream(t, gyro, "gyro"))
    with pytest.raises(ConfigError, match="gyro_bias"):
        run(walk, PdrConfig(method="fusion", options={"gyro_bias": "bogus"}))
    r = run(walk, PdrConfig(method="fusion"))  # default gyro_bias "walk"
    # heading rate = −ω·up: a +z bias reads as −0.3°/s of heading
    assert r.collection["attitude"]["yaw_bias_deg_s"] == pytest.approx(-0.3, abs=0.02)
    assert np.median(r.track.heading_deg[-50:]) == pytest.approx(90.0, abs=2.0)
    lagging = run(walk, PdrConfig(method="fusion", options={"gyro_bias": "none"}))
    assert lagging.collection["attitude"]["yaw_bias_deg_s"] == 0.0
    # the first-order fusion lags by bias × τ (0.3°/s × 60 s = 18° once settled): the heading check sees the
    # fused heading leave the magnetometer and falls back on τ = 15 s, which lags by at most 0.3 × 15 = 4.5°
    assert lagging.collection["heading_check_first"]["verdict"] == "fail"
    assert lagging.collection["heading_check"]["verdict"] == "pass"
    assert lagging.collection["heading_fallback"]["time_constant_s"] == 15.0
    err = np.abs(np.median(lagging.track.heading_deg[-50:]) - 90.0)
    assert err < 4.5


def test_weak_walking_offset_of_a_forward_phone_calibrated_on_a_figure_eight_is_not_applied() -> None:
    from navpdr.geo import LocalFrame
    from navpdr.sim import SimConfig
    from navpdr.sim.route import Route
    from navpdr.sim.simulate import simulate

    lat0, lon0 = 35.0, 135.96
    route = Route.from_polyline([[0, 0], [0, 150], [120, 150], [120, 40]], LocalFrame(lat0, lon0))
    cfg = SimConfig(seed=1, attitude="flat", start_latlon=(lat0, lon0), gnss_until_s=60.0)
    short = run(simulate(None, cfg, route=route).walk, PdrConfig(method="fusion"))
    c = short.collection
    assert c["walking_axis"]["pointing_forward"] is True
    assert c["walking_offset"]["applied"] is False
    assert "not applied" in c["walking_offset_note"] and "calibrated on a rotation" in c["walking_offset_note"]
    # the track's heading is then the device heading itself
    raw = run(simulate(None, cfg, route=route).walk, PdrConfig(method="fusion", options={"walking_offset": False}))
    np.testing.assert_allclose(short.track.heading_deg, raw.track.heading_deg)
    # with GNSS all along, the 40 % calibration window holds minutes of course: the offset is evidence, applied
    long = run(
        simulate(None, SimConfig(seed=1, attitude="flat", start_latlon=(lat0, lon0)), route=route).walk,
        PdrConfig(method="fusion", calibrate_fraction=0.4),
    )
    assert long.collection["walking_offset"]["applied"] is True
    assert long.collection["walking_offset"]["samples"] * 0.5 >= 60.0


def test_without_a_magnetometer_the_gyro_carries_the_heading_and_gnss_fixes_it() -> None:
    from navpdr.errors import CalibrationError
    from navpdr.geo import LocalFrame, angle_diff_deg
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import Route

    # GNSS all along: the first half of the walking calibrates (the gyro's yaw bias against the GNSS course and
    # the offset of its relative heading), the second half is dead-reckoned
    route = Route.from_polyline([[0, 0], [0, 200], [200, 200], [200, 100]], LocalFrame(34.982, 135.964))
    res = simulate(None, SimConfig(seed=2, calibration_s=0.0, pause_prob=0.0), route=route)
    walk = replace(res.walk, mag=None)
    r = run(walk, PdrConfig(method="fusion"))
    assert r.mag_fit is None and "no magnetometer" in r.collection["magnetometer"]["notes"][0]
    assert r.collection["walking_offset"]["applied"] is True
    true = np.array([s.heading_deg for s in res.truth.steps])
    tt = np.array([s.t for s in res.truth.steps])
    k = np.clip(np.searchsorted(tt, r.track.t_s), 0, tt.size - 1)
    assert float(np.median(np.abs(angle_diff_deg(r.track.heading_deg, true[k])))) < 10.0
    with pytest.raises(CalibrationError, match="neither magnetometer nor gyroscope"):
        run(replace(walk, gyro=None), PdrConfig(method="fusion"))


def test_a_persistent_heading_failure_falls_back_though_the_gate_calls_the_magnetometer_disturbed(
    shared_data: Path,
) -> None:
    # an independent simulator's walk (not navpdr's): its gyro carries the fused heading 20-30° off the
    # magnetometer for minutes while the disturbance gate marks a third of the samples disturbed
    from navpdr.walk import read_walk

    walk = read_walk(shared_data / "sim-independent" / "kyoto-station-104.csv")
    r = run(replace(walk, ref=None, ref_steps_t_s=None), PdrConfig(method="fusion"))
    c = r.collection
    first, fb = c["heading_check_first"], c["heading_fallback"]
    assert first["verdict"] == "fail" and first["straight_s"] >= 200.0
    assert fb["persistent"] is True and fb["disturbed_share"] > DEFAULT_OPTIONS["fallback_max_disturbed"]
    assert c["heading_check"]["p95_deg"] < first["p95_deg"]


def test_the_still_spell_after_a_figure_eight_measures_the_gyro_bias(shared_data: Path) -> None:
    # the phone is put down after an undeclared figure-eight: a low-passed gravity still turns there and was
    # read as a 1.4°/s rotation (a bias 1.2°/s off on z); the accelerometer's own direction measures it
    import json

    from navpdr.walk import read_walk

    folder = shared_data / "sim-independent"
    for name in ("kusatsu-104", "kyoto-station-103"):
        walk = read_walk(folder / f"{name}.csv")
        true_deg_s = np.degrees(json.loads((folder / f"{name}.truth.json").read_text())["params"]["gyro_bias"])
        r = run(replace(walk, ref=None, ref_steps_t_s=None), PdrConfig(method="fusion"))
        still = np.asarray(r.collection["attitude"]["still_bias_deg_s"])
        np.testing.assert_allclose(still, true_deg_s, atol=0.25)


def test_a_pocket_walk_whose_magnetometer_fits_are_refused_is_not_steered_by_a_dip_free_fit() -> None:
    """A simulated pocket walk (phone out of the pocket for 4 s, a declared figure-eight, GNSS lost at 60 s) whose
    figure-eight and GNSS-heading fits are refused: the calibration window's readings are spread by the thigh,
    the WMM fit is refused on its dip, and the intensity-only fit (dip 87° off) steered the heading 108° off at
    the median after GNSS loss. Carried steadily, that fit is not tried and a later fit of the chain is used."""
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import SimConfig, simulate

    path = Path(__file__).resolve().parents[2] / "maps" / "kusatsu.graphml"
    if not path.is_file():
        pytest.skip("maps/kusatsu.graphml is not in the checkout")
    cfg = SimConfig(seed=5, length_m=300.0, attitude="pocket", handling_start_s=4.0, gnss_until_s=60.0)
    sim = simulate(WalkNetwork.load(path), cfg, map_name="kusatsu")
    res = run(sim.walk, matching_pdr_config())
    assert res.collection["magnetometer"]["fit"]["kind"] != "intensity_hard_iron"
    t_true = np.array([s.t for s in sim.truth.steps])
    h_true = np.array([s.heading_deg for s in sim.truth.steps])
    k = np.abs(res.track.t_s[:, None] - t_true[None, :]).argmin(axis=1)
    err = np.abs((res.track.heading_deg - h_true[k] + 180.0) % 360.0 - 180.0)
    assert np.median(err[res.track.t_s > 65.0]) < 15.0


def test_a_phone_pocketed_mid_walk_keeps_the_walking_direction() -> None:
    """Hand to pocket at a fifth of the walk and back at three quarters, on a straight north leg and an east leg
    after a corner (the pocket stretch takes the corner). The pocket points elsewhere: with one offset learned in
    the GNSS minute, the pocket stretch was 120-165° off (stress-set class 2). The offset is carried across the
    first change (the walker goes straight through it; this seed's pocket points backwards) and the hand's offset
    is reused after the return."""
    from navpdr.geo import LocalFrame
    from navpdr.sim import SimConfig
    from navpdr.sim.route import Route
    from navpdr.sim.simulate import simulate

    lat0, lon0 = 35.0, 135.96
    route = Route.from_polyline([[0, 0], [0, 260], [220, 260]], LocalFrame(lat0, lon0))
    cfg = SimConfig(seed=6, attitude="flat", attitude_mid="pocket", attitude_mid_span=(0.2, 0.75),
                    start_latlon=(lat0, lon0), gnss_until_s=60.0, pause_prob=0.0)  # fmt: skip
    sim = simulate(None, cfg, route=route)
    res = run(sim.walk, PdrConfig(method="fusion"))
    recs = res.collection["posture_offsets"]
    assert len(recs) == 2 and all(r["determined"] for r in recs)
    assert recs[1]["note"].startswith("back in a posture held before")
    t_true = np.array([s.t for s in sim.truth.steps])
    h_true = np.array([s.heading_deg for s in sim.truth.steps])
    tr = res.track
    k = np.clip(np.searchsorted(t_true, tr.t_s), 0, t_true.size - 1)
    err = np.abs((tr.heading_deg - h_true[k] + 180.0) % 360.0 - 180.0)
    (_, b0), (a1, b1) = (r["span_s"] for r in recs)
    pocket = (tr.t_s > b0) & (tr.t_s < a1)
    hand_after = tr.t_s > b1
    assert np.median(err[pocket]) < 15.0 and np.median(err[hand_after]) < 10.0
    off = run(sim.walk, PdrConfig(method="fusion", options={"walking_offset": False}))  # one offset: none here
    assert off.collection["posture_offsets"] == []
    assert np.median(np.abs((off.track.heading_deg - h_true[k] + 180.0) % 360.0 - 180.0)[pocket]) > 150.0
