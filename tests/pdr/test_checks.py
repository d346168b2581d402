"""The heading self-check and the fallbacks of estimates that are not determined."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.pdr.checks import MAX_P95_DEG, MIN_STRAIGHT_S, PERSISTENT_WINDOWS, SMOOTH_S, heading_check
from navpdr.pdr.step_models import DEFAULT_STEP_LENGTH_M, StepFeatures, default_step_model


def _grid(seconds: float = 300.0) -> np.ndarray:
    return np.arange(0.0, seconds, 0.1)


def test_heading_check_passes_when_fused_follows_the_magnetometer() -> None:
    t = _grid()
    mag = np.where(t < 150, 10.0, 100.0) + np.random.default_rng(0).normal(0, 3, t.size)
    fused = np.where(t < 150, 10.0, 100.0)
    c = heading_check(t, fused, mag % 360, np.ones(t.size, bool))
    assert c.verdict == "pass" and c.p95_deg < 2.0 and c.median_deg == pytest.approx(2.0, abs=1.0)


def test_heading_check_fails_on_a_gyro_bias_lag() -> None:
    # a bias b through a complementary filter of time constant τ leaves the fused heading τ·b off
    t = _grid()
    mag = np.full(t.size, 45.0)
    fused = mag + 0.4 * 60.0  # 0.4 °/s × 60 s
    c = heading_check(t, fused, mag, np.ones(t.size, bool))
    assert c.failed and c.p95_deg == pytest.approx(24.0, abs=0.01) and c.p95_deg > MAX_P95_DEG


def test_a_failure_is_persistent_only_over_enough_independent_windows() -> None:
    # the same 24° lag over 150 s and over 300 s of straight walking: 7.5 and 15 smoothing windows
    for seconds, persistent in ((150.0, False), (300.0, True)):
        t = _grid(seconds)
        c = heading_check(t, np.full(t.size, 69.0), np.full(t.size, 45.0), np.ones(t.size, bool))
        assert c.failed
        assert c.windows == pytest.approx(seconds / SMOOTH_S, rel=1e-9)
        assert c.persistent is persistent
    assert PERSISTENT_WINDOWS * SMOOTH_S == 200.0
    # a passing check is never persistent, however long
    t = _grid(600.0)
    assert not heading_check(t, np.full(t.size, 45.0), np.full(t.size, 45.0), np.ones(t.size, bool)).persistent


def test_heading_check_undetermined_without_straight_walking() -> None:
    t = _grid(MIN_STRAIGHT_S / 2)
    c = heading_check(t, np.zeros(t.size), np.zeros(t.size), np.ones(t.size, bool))
    assert c.verdict == "undetermined" and not c.failed
    # a disturbed magnetometer everywhere leaves nothing to compare with
    t = _grid()
    c = heading_check(t, np.zeros(t.size), np.full(t.size, 30.0), np.ones(t.size, bool), np.zeros(t.size, bool))
    assert c.verdict == "undetermined"


def test_default_step_model_is_the_constant_fallback() -> None:
    m = default_step_model()
    f = StepFeatures(*(np.arange(4.0) for _ in range(5)))
    np.testing.assert_array_equal(m.predict(f), np.full(4, DEFAULT_STEP_LENGTH_M))
    j = m.to_json()
    assert j["model"] == "constant" and j["cv_rmse_m"] is None and j["rejected"] == {"fit": "not determined"}


def test_a_fitted_step_that_is_no_walking_step_falls_back_on_the_default() -> None:
    from dataclasses import replace

    from navpdr.geo import LocalFrame
    from navpdr.pdr import PdrConfig, run
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import Route
    from navpdr.walk import Positions

    route = Route.from_polyline([[0, 0], [0, 150], [150, 150]], LocalFrame(34.982, 135.964))
    res = simulate(None, SimConfig(seed=3, pause_prob=0.0, gnss_until_s=80.0), route=route)
    g = res.walk.gnss
    assert g is not None and g.acc_m is not None
    # a GNSS track shrunk to a quarter about its first fix (as a heavily low-passed, lagging one shortens it)
    lat = g.lat_deg[0] + 0.25 * (g.lat_deg - g.lat_deg[0])
    lon = g.lon_deg[0] + 0.25 * (g.lon_deg - g.lon_deg[0])
    walk = replace(res.walk, gnss=Positions(g.t_s, lat, lon, g.acc_m, "gnss"))
    r = run(walk, PdrConfig(method="fusion"))
    assert "not a walking step" in r.collection["step_length_note"]
    np.testing.assert_allclose(r.track.step_length_m, DEFAULT_STEP_LENGTH_M)
