"""Robust step detection: exact counts on synthetic gaits in several placements; standing still counts 0."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.pdr.robust_steps import RobustStepConfig, detect_steps_robust, uniform_magnitude
from navpdr.walk import Stream

G = 9.80665


def _gait(n_steps: int, step_hz: float, rate_hz: float, amp: float, asym: float = 0.0, seed: int = 0) -> Stream:
    """Standing 5 s, n_steps steps (|a| bumps; ``asym`` adds a stride-rate component as in a pocket), standing 5 s."""
    rng = np.random.default_rng(seed)
    walk_s = n_steps / step_hz
    t = np.arange(0.0, 10.0 + walk_s, 1.0 / rate_hz)
    x = t - 5.0
    on = (x >= 0) & (x < walk_s)
    mag = G + rng.normal(0, 0.03, t.size)
    phase = 2 * np.pi * step_hz * x[on]
    mag[on] += amp * (-np.cos(phase) + asym * np.cos(phase / 2))
    tilt = np.radians(35.0)
    acc = np.column_stack([np.zeros(t.size), mag * np.sin(tilt), mag * np.cos(tilt)])
    return Stream(t, acc, "acc")


@pytest.mark.parametrize(
    ("step_hz", "rate_hz", "amp", "asym"),
    [
        (1.9, 50.0, 3.0, 0.0),
        (1.6, 100.0, 1.5, 0.0),
        (2.1, 405.0, 4.0, 0.0),
        (1.8, 100.0, 3.0, 0.6),
        (1.4, 50.0, 1.0, 0.0),
    ],
)
def test_counts_synthetic_gait_exactly(step_hz: float, rate_hz: float, amp: float, asym: float) -> None:
    res = detect_steps_robust(_gait(120, step_hz, rate_hz, amp, asym))
    assert res.count == 120
    assert res.bouts == 1
    assert res.walking_s == pytest.approx(119 / step_hz, rel=0.02)


def test_standing_still_counts_zero() -> None:
    t = np.arange(0.0, 60.0, 0.01)
    rng = np.random.default_rng(1)
    acc = np.column_stack([rng.normal(0, 0.05, t.size), rng.normal(0, 0.05, t.size), G + rng.normal(0, 0.05, t.size)])
    assert detect_steps_robust(Stream(t, acc)).count == 0


def test_isolated_bumps_are_not_steps() -> None:
    t = np.arange(0.0, 30.0, 0.02)
    mag = np.full(t.size, G)
    for t_bump in (5.0, 12.0, 20.0):  # three knocks far apart
        mag += 4.0 * np.exp(-(((t - t_bump) / 0.05) ** 2))
    acc = np.column_stack([np.zeros(t.size), np.zeros(t.size), mag])
    assert detect_steps_robust(Stream(t, acc)).count == 0


def test_uniform_magnitude_box_averages() -> None:
    t = np.arange(0.0, 2.0, 0.001)
    acc = np.column_stack([np.zeros(t.size), np.zeros(t.size), 10 + np.sin(2 * np.pi * 100 * t)])  # 100 Hz ripple
    tg, m = uniform_magnitude(Stream(t, acc), 50.0)
    assert tg[1] - tg[0] == pytest.approx(0.02)
    assert np.abs(m[1:-1] - 10).max() < 0.05  # the ripple averages out in each 20 ms bin


def test_config_validated() -> None:
    with pytest.raises(ConfigError):
        RobustStepConfig(lowpass_hz=30.0)


def _impacts(t_steps: np.ndarray, duration_s: float, rate_hz: float, amp: np.ndarray, seed: int = 0) -> Stream:
    """|a| = g + an impact bump (60 ms wide, ``amp`` m/s² each) at every time in ``t_steps``, plus noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    mag = G + rng.normal(0, 0.03, t.size)
    for ts, a in zip(t_steps, amp, strict=True):  # a test fixture: a few hundred bumps
        mag += a * np.exp(-(((t - ts) / 0.06) ** 2))
    return Stream(t, np.column_stack([np.zeros(t.size), np.zeros(t.size), mag]), "acc")


def test_bouncy_armband_counts_one_per_step() -> None:
    # armband / swinging arm: each step's impact is followed 0.18 s later by a weaker rebound of the arm, and
    # the arm swings at the stride rate (half the step rate); neither may add steps
    n, step_s = 150, 0.54
    t_steps = 5.0 + step_s * np.arange(n)
    rebound = t_steps + 0.18
    times = np.concatenate([t_steps, rebound])
    amp = np.concatenate([np.full(n, 3.0), np.full(n, 1.6)])
    order = np.argsort(times)
    s = _impacts(times[order], 5.0 + n * step_s + 5.0, 100.0, amp[order])
    t = s.t_s
    on = (t > 5.0) & (t < 5.0 + n * step_s)
    swing = np.where(on, 1.0 * np.sin(np.pi * (t - 5.0) / step_s), 0.0)  # stride-rate arm swing
    s = Stream(t, s.xyz + np.column_stack([swing, np.zeros(t.size), np.zeros(t.size)]), "acc")
    res = detect_steps_robust(s)
    assert res.count == n
    assert np.abs(res.t_s - t_steps).max() < 0.1  # each detection is on its step's impact, not the rebound


def test_weak_steps_restored_by_the_gap_rule() -> None:
    # every 6th step is a weak footfall (under the adaptive threshold): the period constraint puts it back
    n, step_s = 120, 0.5
    t_steps = 5.0 + step_s * np.arange(n)
    amp = np.where(np.arange(n) % 6 == 3, 0.6, 3.0)
    s = _impacts(t_steps, 5.0 + n * step_s + 5.0, 100.0, amp)
    assert detect_steps_robust(s).count == n
    # without the gap rule (tolerance 0: off) the weak ones are lost
    no_fill = detect_steps_robust(s, RobustStepConfig(gap_fill_tol=0.0))
    assert no_fill.count == n - n // 6


def test_handling_before_and_after_the_walk_is_trimmed() -> None:
    # the phone is put in place (bumps 1.1-1.3 s apart) before, and taken out after, a steady walk
    handling_before = np.array([1.0, 2.2, 3.3, 4.6])
    n, step_s = 100, 0.55
    t_walk = 5.5 + step_s * np.arange(n)
    handling_after = t_walk[-1] + np.array([1.2, 2.4, 3.5])
    times = np.concatenate([handling_before, t_walk, handling_after])
    s = _impacts(times, times[-1] + 3.0, 100.0, np.full(times.size, 3.0))
    res = detect_steps_robust(s)
    assert res.count == n
    assert res.t_s[0] == pytest.approx(t_walk[0], abs=0.05)
    assert res.t_s[-1] == pytest.approx(t_walk[-1], abs=0.05)


def test_cadence_change_and_a_stop_in_the_middle() -> None:
    # 60 steps at 1.6 Hz, 60 at 2.2 Hz, standing 20 s, 50 at 1.8 Hz: every step counted, two bouts
    a = 3.0 + np.arange(60) / 1.6
    b = a[-1] + 1 / 1.9 + np.arange(60) / 2.2
    c = b[-1] + 20.0 + np.arange(50) / 1.8
    times = np.concatenate([a, b, c])
    res = detect_steps_robust(_impacts(times, times[-1] + 4.0, 50.0, np.full(times.size, 2.5)))
    assert res.count == 170
    assert res.bouts == 2
    standing = (res.t_s > b[-1] + 0.3) & (res.t_s < c[0] - 0.3)
    assert not standing.any()


def test_bag_swinging_on_after_the_stop_is_not_counted() -> None:
    # a steady walk whose last steps soften as the walker stops, then the bag swings on at 0.6 s with a
    # decaying amplitude: strong enough for the adaptive threshold, too weak for the walk's own steps
    n, step_s = 100, 0.55
    t_walk = 3.0 + step_s * np.arange(n)
    t_swing = t_walk[-1] + 0.6 * np.arange(1, 7)
    walk_amp = np.concatenate([np.full(n - 3, 3.0), [2.0, 1.5, 1.2]])
    amp = np.concatenate([walk_amp, 0.6 * 0.9 ** np.arange(6)])
    times = np.concatenate([t_walk, t_swing])
    acc = _impacts(times, times[-1] + 3.0, 100.0, amp)
    res = detect_steps_robust(acc)
    assert res.count == n
    assert res.t_s[-1] == pytest.approx(t_walk[-1], abs=0.05)
    kept = detect_steps_robust(acc, RobustStepConfig(edge_prom_frac=0.0))
    assert kept.count > n  # without the prominence trim the swing chains onto the walk


def test_figure_eight_waving_is_not_walking() -> None:
    # 10 s of waving the phone (regular bumps 1.1 s apart, as in a magnetometer figure-eight), then a walk
    waving = 1.0 + 1.1 * np.arange(8)
    n, step_s = 80, 0.52
    t_walk = 12.0 + step_s * np.arange(n)
    times = np.concatenate([waving, t_walk])
    acc = _impacts(times, times[-1] + 3.0, 50.0, np.full(times.size, 3.0))
    res = detect_steps_robust(acc)
    assert res.count == n
    assert res.bouts == 1
    assert detect_steps_robust(acc, RobustStepConfig(max_run_interval_s=2.0)).count == n + waving.size
