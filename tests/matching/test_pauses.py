from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.matching.pauses import pause_floor, pause_likelihood, pause_rows


def test_pause_rows_flag_the_step_before_a_long_gap() -> None:
    t = np.array([0.0, 0.5, 1.0, 4.0, 4.5, 5.0, 7.5])
    np.testing.assert_array_equal(pause_rows(t, 2.0), [False, False, True, False, False, True, False])
    np.testing.assert_array_equal(pause_rows(t, 3.0), [False] * 7)  # gaps of 3.0 and 2.5 s: not longer
    assert pause_rows([1.0], 2.0).tolist() == [False] and pause_rows([], 2.0).size == 0


def test_pause_likelihood_peaks_before_the_node_over_its_floor() -> None:
    s = np.array([0.0, 48.0, 49.0, 52.0, 200.0])
    lik = pause_likelihood(s, np.array([50.0, 400.0]), 1.0, 3.0, 0.5)
    floor = 0.5 * 3.0 * math.sqrt(2 * math.pi) / (0.5 * 100.0)  # (1 − share) σ √(2π) / (share · 100 m)
    assert floor == pytest.approx(0.07520, abs=1e-5)
    expect = (floor + np.exp(-0.5 * (np.array([49.0, 1.0, 0.0, 3.0, 151.0]) / 3.0) ** 2)) / (1.0 + floor)
    np.testing.assert_allclose(lik, expect, rtol=1e-12)
    assert lik.argmax() == 2  # 1 m before the node
    np.testing.assert_array_equal(pause_likelihood(s, np.array([50.0]), 1.0, 3.0, 0.0), np.ones(5))  # cue off
    np.testing.assert_array_equal(pause_likelihood(s, np.zeros(0), 1.0, 3.0, 0.5), np.ones(5))  # no node


def test_pause_floor_is_the_odds_of_a_stop_elsewhere() -> None:
    assert pause_floor(0.5, 3.0) == pytest.approx(3.0 * math.sqrt(2 * math.pi) / 100.0, rel=1e-12)
    assert pause_floor(0.9, 3.0) == pytest.approx(pause_floor(0.5, 3.0) / 9.0, rel=1e-12)
    assert pause_floor(1.0, 3.0) == 0.0 and pause_floor(0.0, 3.0) == math.inf
