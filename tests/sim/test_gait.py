from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.sim.config import SimConfig
from navpdr.sim.gait import STAND_AFTER_S, STAND_BEFORE_S, simulate_gait


def test_steps_cover_the_length_exactly_with_realistic_cadence() -> None:
    cfg = SimConfig(pause_prob=0.0)
    g = simulate_gait(800.0, [], cfg, np.random.default_rng(1), t_start_s=10.0)
    assert g.step_s_m[-1] == 800.0
    assert g.step_length_m.sum() == pytest.approx(800.0, rel=1e-12)
    assert np.all((g.cadence_hz >= 1.5) & (g.cadence_hz <= 2.1))
    assert g.cadence_hz.std() > 0.02  # cadence varies over the walk
    # step length follows cadence (linear model + 3 % scatter)
    assert np.corrcoef(g.cadence_hz, g.step_length_m)[0, 1] > 0.5
    assert 0.55 < g.step_length_m.mean() < 0.95
    assert g.walk_start_s == 10.0 + STAND_BEFORE_S and g.end_s == pytest.approx(g.step_t_s[-1] + STAND_AFTER_S)
    assert np.all(np.diff(g.step_t_s) > 0.4) and np.all(np.round(g.step_t_s, 3) == g.step_t_s)
    assert len(g.pauses_s) == 0 and g.bout_start.sum() == 1


def test_pauses_before_intersections_stop_the_walker() -> None:
    cfg = SimConfig(pause_prob=1.0, pause_s=(4.0, 4.0))
    g = simulate_gait(400.0, [100.0, 250.0], cfg, np.random.default_rng(2))
    assert g.pauses_s.shape == (2, 2)
    np.testing.assert_allclose(g.pauses_s[:, 1] - g.pauses_s[:, 0], 4.0, atol=2e-3)
    for a, b in g.pauses_s:
        s = g.s_at(np.linspace(a, b, 20))
        assert np.ptp(s) == 0.0  # standing still
        assert np.all(g.envelope_at(np.linspace(a + 0.5, b - 0.1, 10)) == 0.0)
        assert float(s[0]) < 250.0
    assert g.bout_start.sum() == 3
    # the phase advances by exactly one per step and is constant while standing
    np.testing.assert_allclose(g.phase_at(g.step_t_s), np.arange(1, len(g) + 1))
    a, b = g.pauses_s[0]
    assert np.ptp(g.phase_at(np.linspace(a, b, 7))) == 0.0


def test_same_seed_same_gait() -> None:
    cfg = SimConfig()
    a = simulate_gait(300.0, [50.0, 120.0], cfg, np.random.default_rng(7))
    b = simulate_gait(300.0, [50.0, 120.0], cfg, np.random.default_rng(7))
    np.testing.assert_array_equal(a.step_t_s, b.step_t_s)
    np.testing.assert_array_equal(a.step_length_m, b.step_length_m)


def test_step_law_sets_the_gait_slope() -> None:
    """L = height · (L0 + L1 f): the relative slope of step length on cadence is L1 / (L0 + L1 f̄); L1 = 0
    leaves only the 3 % scatter, uncorrelated with cadence."""
    rng_seed = 3
    slopes = {}
    for l0, l1 in ((0.33, 0.26), (0.798, 0.0)):
        g = simulate_gait(3000.0, [], SimConfig(pause_prob=0.0, step_l0_m=l0, step_l1_m_per_hz=l1),
                          np.random.default_rng(rng_seed))  # fmt: skip
        rel = g.step_length_m / g.step_length_m.mean() - 1.0
        x = g.cadence_hz - g.cadence_hz.mean()
        slopes[l1] = float(np.sum(x * rel) / np.sum(x * x))
    assert slopes[0.26] == pytest.approx(0.26 / (0.33 + 0.26 * 1.8), abs=0.05)
    assert abs(slopes[0.0]) < 0.05


def test_step_law_outside_human_step_lengths_is_refused() -> None:
    from navpdr.errors import ConfigError

    with pytest.raises(ConfigError, match=r"step length L0 \+ L1·cadence must be 0\.2–1\.5 m"):
        SimConfig(step_l0_m=1.2, step_l1_m_per_hz=0.26)


def test_pauses_elsewhere_stop_the_walker_away_from_intersections_too() -> None:
    cand = [100.0, 250.0]
    base = simulate_gait(2000.0, cand, SimConfig(pause_prob=1.0), np.random.default_rng(4))
    more = simulate_gait(2000.0, cand, SimConfig(pause_prob=1.0, pause_elsewhere_per_km=5.0), np.random.default_rng(4))
    # the same steps (the extra draws come after the gait's), a Poisson(10) number of extra pauses
    np.testing.assert_array_equal(base.step_length_m, more.step_length_m)
    assert base.pauses_s.shape[0] == 2 and 2 + 3 <= more.pauses_s.shape[0] <= 2 + 20
    where = np.array([float(more.s_at(np.array([a]))[0]) for a, _ in more.pauses_s])
    far = np.min(np.abs(where[:, None] - np.array(cand)[None, :]), axis=1) > 5.0
    assert far.sum() >= 3  # most stand nowhere near an intersection
    # off (the default) draws nothing more: the gait is the one without the option
    np.testing.assert_array_equal(
        simulate_gait(300.0, cand, SimConfig(), np.random.default_rng(7)).step_t_s,
        simulate_gait(300.0, cand, SimConfig(pause_elsewhere_per_km=0.0), np.random.default_rng(7)).step_t_s,
    )
    with pytest.raises(ConfigError, match="pause_elsewhere_per_km"):
        SimConfig(pause_elsewhere_per_km=-1.0)
