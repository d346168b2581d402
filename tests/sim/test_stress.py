"""The simulator's stress options: each off by default (default walks keep their bytes), each with its effect."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.sim import SimConfig, simulate
from navpdr.sim.config import STRESS_FIELDS
from navpdr.sim.gnss import simulate_gnss
from navpdr.walk import STANDARD_GRAVITY, write_walk
from tests.sim.nets import grid_network

#: SHA-256 of the walk CSV and truth JSON of SimConfig(seed=3, length_m=120, attitude=..., gnss_until_s=30) on the
#: test grid, made by the simulator before the stress options existed (commit 660d750).
DEFAULT_HASHES = {
    "flat": ("8ab9c252802176be9353521b5b289640e3dfe88de2bf07592b3c9f261bee88b4",
             "ab911930df4014e4a027606ee7fb24e8ca9e96bb52c2c471ea6b62ee4dd53b4f"),
    "pocket": ("3506c0b4d1331c3472acaf72e3cda52cfe6f5487d93efd4b6570eeedcfc6ab1e",
               "8beefc9688f4d7f95d23415fb12e48e77b03b27752cc77880a7131cea1ff9ea3"),
}  # fmt: skip


@pytest.fixture(scope="module")
def net():  # type: ignore[no-untyped-def]
    return grid_network()


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize("attitude", ["flat", "pocket"])
def test_default_walk_keeps_its_bytes(net, attitude: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    res = simulate(net, SimConfig(seed=3, length_m=120.0, attitude=attitude, gnss_until_s=30.0))  # type: ignore[arg-type]
    write_walk(res.walk, tmp_path / "w.csv")
    res.truth.write(tmp_path / "t.json")
    assert (_sha(tmp_path / "w.csv"), _sha(tmp_path / "t.json")) == DEFAULT_HASHES[attitude]
    assert "stress" not in res.truth.info
    assert not set(STRESS_FIELDS) & set(json.loads((tmp_path / "t.json").read_text())["config"])


def test_stress_options_are_validated_and_recorded_only_when_set() -> None:
    for bad in (
        {"gyro_bias_dps": (0.0, 0.0, 6.0)},
        {"gyro_bias_dps": (0.0, 0.0)},
        {"handling_start_s": 0.5},
        {"handling_end_s": 31.0},
        {"gnss_lag_s": -0.1},
        {"gnss_smoothing_s": 121.0},
        {"attitude_mid": "upside-down"},
        {"attitude_mid_span": (0.6, 0.4)},
    ):
        with pytest.raises(ConfigError):
            SimConfig(**bad)  # type: ignore[arg-type]
    d = SimConfig(gnss_lag_s=1.0, attitude_mid="pocket").to_json()
    assert d["gnss_lag_s"] == 1.0 and d["attitude_mid"] == "pocket" and d["attitude_mid_span"] == [0.35, 0.65]
    assert "gyro_bias_dps" not in d and "calibration_declared" not in d
    assert SimConfig(gyro_bias_dps=(0.1, 0.0, -0.2)).to_json()["gyro_bias_dps"] == [0.1, 0.0, -0.2]


def test_undeclared_calibration_leaves_the_header_silent(net) -> None:  # type: ignore[no-untyped-def]
    declared = simulate(net, SimConfig(seed=4, length_m=100.0, handling_start_s=3.0))
    assert declared.walk.meta["mag_calibration_s"] == "3:13"  # the figure-eight follows the handling
    silent = simulate(net, SimConfig(seed=4, length_m=100.0, calibration_declared=False))
    assert "mag_calibration_s" not in silent.walk.meta and "walk_start_s" not in silent.walk.meta
    assert silent.truth.info["stress"]["calibration_s"] == [0.0, 10.0]
    # the waving still happens: the same sensor data as the declared walk
    plain = simulate(net, SimConfig(seed=4, length_m=100.0))
    assert plain.walk.meta["mag_calibration_s"] == "0:10"
    np.testing.assert_array_equal(silent.walk.gyro.xyz, plain.walk.gyro.xyz)


def test_gyro_bias_appears_in_a_still_spell(net) -> None:  # type: ignore[no-untyped-def]
    bias_dps = (0.4, -0.3, 0.5)
    plain = simulate(net, SimConfig(seed=7, length_m=100.0))
    biased = simulate(net, SimConfig(seed=7, length_m=100.0, gyro_bias_dps=bias_dps))
    t = biased.walk.gyro.t_s
    w0 = biased.gait.walk_start_s
    still = (t > w0 - 1.4) & (t < w0 - 0.1)  # standing between the figure-eight and the first step
    assert still.sum() > 50
    diff = biased.walk.gyro.xyz[still] - plain.walk.gyro.xyz[still]
    np.testing.assert_allclose(diff.mean(axis=0), np.radians(bias_dps), atol=2e-4)
    assert biased.truth.info["stress"]["gyro_bias_dps"] == list(bias_dps)


def test_gnss_lag_shifts_fixes_by_the_lag(net) -> None:  # type: ignore[no-untyped-def]
    lag_s = 2.0
    res = simulate(net, SimConfig(seed=8, length_m=300.0, gnss_sigma_m=0.0, gnss_dropouts_per_min=0.0,
                                  gnss_lag_s=lag_s))  # fmt: skip
    steps = res.truth.steps
    st = np.array([s.t for s in steps])
    e, n = np.array([s.e for s in steps]), np.array([s.n for s in steps])
    walking = (res.gnss.t_s > st[0] + lag_s + 1.0) & (res.gnss.t_s < st[-1] - 1.0)
    fix = res.gnss.xy_m[walking]
    tf = res.gnss.t_s[walking]

    def truth_at(tt: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(tt, st, e), np.interp(tt, st, n)])

    off_lagged = np.hypot(*(fix - truth_at(tf - lag_s)).T)
    off_now = np.hypot(*(fix - truth_at(tf)).T)
    assert np.median(off_lagged) < 0.5  # steps interpolated: within a step of the lagged truth
    assert np.median(off_now) > 0.8 * lag_s * 1.1  # walking at >= 1.1 m/s, the fix is a lag behind


def test_gnss_smoothing_lags_a_ramp_by_its_time_constant() -> None:
    def east_1mps(t: np.ndarray) -> np.ndarray:
        return np.column_stack([t, np.zeros_like(t)])

    g = simulate_gnss(east_1mps, 300.0, np.random.default_rng(2), sigma_m=0.0, tau_s=40.0, dropouts_per_min=0.0,
                      until_s=None, smoothing_s=10.0)  # fmt: skip
    late = g.t_s > 150.0
    behind = g.t_s[late] - g.xy_m[late, 0]
    np.testing.assert_allclose(behind, 1.0 / np.expm1(0.1), atol=1e-4)  # discrete first-order filter on a ramp
    lagged = simulate_gnss(east_1mps, 300.0, np.random.default_rng(2), sigma_m=0.0, tau_s=40.0,
                           dropouts_per_min=0.0, until_s=None, lag_s=1.5)  # fmt: skip
    np.testing.assert_allclose(lagged.t_s - lagged.xy_m[:, 0], 1.5, atol=1e-9)


def _gravity_dir(res, t0: float, t1: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Unit mean accelerometer vector (device axes) over [t0, t1): gravity's direction when the phone is held
    steadily."""
    t = res.walk.acc.t_s
    m = res.walk.acc.xyz[(t >= t0) & (t < t1)].mean(axis=0)
    return np.asarray(m / np.linalg.norm(m))


def test_mid_walk_posture_shows_in_gravity(net) -> None:  # type: ignore[no-untyped-def]
    res = simulate(net, SimConfig(seed=9, length_m=400.0, attitude="flat", attitude_mid="pocket",
                                  attitude_mid_span=(0.4, 0.7)))  # fmt: skip
    a, b = res.truth.info["stress"]["attitude_mid_s"]
    w0 = res.gait.walk_start_s
    before = _gravity_dir(res, w0 + 2.0, a - 1.0)
    inside = _gravity_dir(res, a + 3.0, b - 3.0)
    after = _gravity_dir(res, b + 3.0, float(res.truth.walk_end_s) - 1.0)
    assert before[2] > 0.95 and after[2] > 0.95  # flat: gravity along the screen normal
    assert inside[1] > 0.9  # front trouser pocket: the device y axis points up along the thigh
    assert res.walk.meta["sim_attitude"] == "flat"


def test_handling_tilts_the_phone_at_the_start_and_end(net) -> None:  # type: ignore[no-untyped-def]
    cfg = SimConfig(seed=10, length_m=100.0, handling_start_s=3.0, handling_end_s=4.0)
    res = simulate(net, cfg)
    plain = simulate(net, SimConfig(seed=10, length_m=100.0))
    h0, h1 = res.truth.info["stress"]["handling_end_s"]
    end = res.walk.acc.t_s[-1]
    assert h1 - h0 == pytest.approx(4.0) and end == pytest.approx(h1 + 1.5, abs=0.05)
    assert end > plain.walk.acc.t_s[-1] + 5.0
    in_hand = _gravity_dir(res, h0 - 1.2, h0 - 0.1)
    put_away = _gravity_dir(res, h1 + 0.1, end)
    assert in_hand[2] > 0.95
    assert np.degrees(np.arccos(np.clip(put_away @ in_hand, -1, 1))) > 60.0
    taken_out = _gravity_dir(res, 0.0, 0.3)  # the recording starts with the phone still in the pocket
    assert np.degrees(np.arccos(np.clip(taken_out @ in_hand, -1, 1))) > 60.0
    # still at rest (1 g) once put away, and the walk itself was not moved: the same steps, 3 s later
    assert np.linalg.norm(res.walk.acc.xyz[res.walk.acc.t_s > h1 + 0.1].mean(axis=0)) == pytest.approx(
        STANDARD_GRAVITY, rel=0.02
    )
    np.testing.assert_allclose(res.gait.step_t_s - 3.0, plain.gait.step_t_s, atol=1e-9)
    assert res.walk.meta["mag_calibration_s"] == "3:13"
