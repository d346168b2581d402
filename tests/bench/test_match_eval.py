from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from bench.match_eval import (
    ORACLE_LENGTH_CONFIG,
    ORACLE_SCALE_CONFIG,
    calibrated_track,
    parse_oracle,
    true_length_track,
    true_scale_track,
)
from navpdr.geo import LocalFrame
from navpdr.matching import MatchConfig
from navpdr.track import Track

ROOT = Path(__file__).resolve().parents[2]


def test_scale_oracle_rescales_the_track_to_the_true_distance_walked() -> None:
    # truth: 10 steps of 0.8 m at 1 s spacing; the PDR saw 9 of them (one missed) at 0.7 m, heading east
    truth = {"steps": [{"t": float(k), "length_m": 0.8} for k in range(1, 11)]}
    t = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0])
    track = Track.from_steps(t, np.full(9, 0.7), np.full(9, 90.0), LocalFrame(35.0, 136.0), 0.5, 3.0, {"m": 1})
    scaled, r = true_scale_track(track, truth)
    assert r == pytest.approx(8.0 / 6.3, rel=1e-12)
    assert scaled.distance_m == pytest.approx(8.0, rel=1e-12)
    np.testing.assert_allclose(scaled.e_m[-1], 8.0, rtol=1e-12)
    np.testing.assert_allclose(scaled.n_m, 0.0, atol=1e-12)
    np.testing.assert_array_equal(scaled.t_s, track.t_s)
    assert (scaled.t0_s, scaled.start_acc_m, scaled.frame) == (track.t0_s, track.start_acc_m, track.frame)
    assert scaled.info == {"m": 1}


def test_scale_oracle_counts_only_truth_steps_within_the_track_span() -> None:
    truth = {"steps": [{"t": float(k), "length_m": 1.0} for k in range(0, 20)]}
    track = Track.from_steps([5.0, 6.0, 7.0], [0.5, 0.5, 0.5], [0.0, 0.0, 0.0], LocalFrame(35.0, 136.0), 4.0)
    # the truth steps after the start (4 s) up to the last PDR step (7 s): 3 m over 1.5 m of PDR
    assert true_scale_track(track, truth)[1] == pytest.approx(3.0 / 1.5, rel=1e-12)


def test_oracle_configs_are_valid_and_fix_the_scale() -> None:
    cfg = MatchConfig().updated(**ORACLE_SCALE_CONFIG)
    assert cfg.motion.scale_init_sigma == 0.0 and cfg.motion.scale_walk == 0.0 and cfg.particles.rough_scale == 0.0
    assert cfg.motion.gait_init_sigma == MatchConfig().motion.gait_init_sigma
    cfg = MatchConfig().updated(**ORACLE_LENGTH_CONFIG)
    assert cfg.motion.scale_init_sigma == 0.0 and cfg.motion.gait_init_sigma == 0.0


def test_length_oracle_gives_each_pdr_step_the_true_distance_covered_in_it() -> None:
    # truth: walking starts at 0.5 s, steps of 0.6, 0.8, 1.0, … m at 1, 2, … 10 s; the PDR missed the step at 9 s
    lengths = [0.6 + 0.2 * k for k in range(10)]
    truth = {"walk_start_s": 0.5, "steps": [{"t": float(k + 1), "length_m": v} for k, v in enumerate(lengths)]}
    t = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0])
    track = Track.from_steps(t, np.full(9, 0.7), np.full(9, 0.0), LocalFrame(35.0, 136.0), 0.5, 3.0)
    oracle = true_length_track(track, truth)
    np.testing.assert_allclose(oracle.step_length_m, lengths[:8] + [lengths[8] + lengths[9]], rtol=1e-12)
    np.testing.assert_allclose(oracle.n_m[-1], sum(lengths), rtol=1e-12)
    np.testing.assert_array_equal(oracle.heading_deg, track.heading_deg)
    # a start half-way through the first true step: half its length
    late = Track.from_steps([1.0], [0.7], [0.0], LocalFrame(35.0, 136.0), 0.75)
    assert true_length_track(late, truth).step_length_m[0] == pytest.approx(0.3, rel=1e-12)


def test_calibrated_oracle_is_off_by_one_draw_per_walk_of_the_given_sd() -> None:
    truth = {"steps": [{"t": float(k), "length_m": 0.8} for k in range(1, 101)]}
    track = Track.from_steps(np.arange(1.0, 101.0), np.full(100, 0.7), np.zeros(100), LocalFrame(35.0, 136.0), 0.5)
    a = calibrated_track(track, truth, 0.01, "kusatsu/kusatsu-001.csv")
    b = calibrated_track(track, truth, 0.01, "kusatsu/kusatsu-001.csv")
    np.testing.assert_array_equal(a.step_length_m, b.step_length_m)  # deterministic per walk
    ratio = a.step_length_m / 0.8
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)  # one factor for the whole walk
    eps = np.array([calibrated_track(track, truth, 0.01, f"m/w-{i:03d}.csv").distance_m / 80.0 - 1 for i in range(400)])
    assert abs(eps.mean()) < 0.002 and 0.008 < eps.std() < 0.012


def test_parse_oracle_accepts_the_three_forms_and_names_a_bad_one() -> None:
    assert parse_oracle("scale") == ("scale", 0.0) and parse_oracle("length") == ("length", 0.0)
    assert parse_oracle("calibrated:0.02") == ("calibrated", 0.02)
    for bad, msg in (("calibrated:0", "0 < SD"), ("calibrated:x", "0 < SD"), ("speed", "unknown oracle")):
        with pytest.raises(argparse.ArgumentTypeError, match=msg):
            parse_oracle(bad)


def test_one_walk_runs_for_match_eval_and_match_gait_prior_jobs(tmp_path: Path) -> None:
    # a short simulated walk, run through match_eval's worker as both benches build its jobs
    from bench.match_eval import _one
    from bench.match_gait_prior import _jobs
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import SimConfig, simulate
    from navpdr.walk import write_walk

    net = WalkNetwork.load(ROOT / "maps" / "hieizan.graphml")
    res = simulate(net, SimConfig(seed=30001, length_m=150.0, gnss_until_s=40.0), map_name="maps/hieizan.graphml")
    (tmp_path / "hieizan").mkdir()
    write_walk(res.walk, tmp_path / "hieizan" / "w.csv")
    res.truth.write(tmp_path / "hieizan" / "w.truth.json")
    row = {"map": "maps/hieizan.graphml", "walk": "hieizan/w.csv", "truth": "hieizan/w.truth.json"}
    jobs = [
        (str(tmp_path), row["map"], row["walk"], row["truth"], "default", "", None, 1, "length"),
        *_jobs(tmp_path, [row], "n_particles=500", 1),
    ]
    for job in jobs:
        (out,) = _one(job)
        assert "failed" not in out and out["whole"]["score"]["steps"] > 100
    # the length oracle: the track's distance is the truth's (up to parts of its first and last true step)
    assert _one(jobs[0])[0]["true_scale"] == pytest.approx(1.0, abs=0.005)
