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


def test_a_pause_of_the_sensors_is_counted_before_the_step_after_it() -> None:
    from navpdr.matching.pauses import unseen_s

    t = np.array([1.0, 1.5, 2.0, 12.5, 13.0])
    got = unseen_s(t, [(0.2, 0.9), (2.02, 12.3), (13.5, 14.0)])  # before the walk, between steps 3-4, after it
    np.testing.assert_allclose(got, [0.0, 0.0, 0.0, 10.28, 0.0])
    # the step before it is no standing pause: the 10.5 s to the next step were the sensors' pause
    np.testing.assert_array_equal(pause_rows(t, 2.0, got), [False] * 5)
    np.testing.assert_array_equal(pause_rows(t, 2.0), [False, False, True, False, False])


def test_the_walker_walks_on_unseen_at_their_cadence_and_step_length() -> None:
    from navpdr.matching.pauses import UNSEEN_CADENCE_HZ, unseen_walk_m, unseen_walk_per_step

    t = np.arange(20) * 0.5  # 2 Hz
    length = np.full(20, 0.7)
    length[:5] = 0.1  # older than the last 10 steps: not counted
    assert unseen_walk_m(10.0, t, length) == pytest.approx(10.0 * 2.0 * 0.7)
    assert unseen_walk_m(0.0, t, length) == 0.0 and unseen_walk_m(10.0, [], []) == 0.0
    # no interval that looks like walking (a first step, a stand): the usual cadence
    assert unseen_walk_m(10.0, [3.0], [0.6]) == pytest.approx(10.0 * UNSEEN_CADENCE_HZ * 0.6)
    per = unseen_walk_per_step(np.append(t, 20.0), np.append(length, 0.7), np.append(np.zeros(20), 10.0))
    assert per[:20].tolist() == [0.0] * 20 and per[20] == pytest.approx(14.0)
