from __future__ import annotations

import numpy as np
import pytest

from bench.gait_slope_real import Segments, between_repetitions, centred, landmark_segments, pooled, route_slope, slope


def _walk(name: str, counts: list[int], cadence_hz: list[float], dist_m: list[float]) -> Segments:
    """A straight walk east: segment k has counts[k] steps at a constant cadence and is dist_m[k] long; each
    landmark is passed half a step after the segment's last step."""
    t_ref, t_steps, t = [0.0], [], 0.0
    for n, f in zip(counts, cadence_hz, strict=True):
        t_steps += [t + (j + 0.5) / f for j in range(n)]
        t += n / f
        t_ref.append(t)
    e = np.concatenate([[0.0], np.cumsum(dist_m)])
    return landmark_segments(name, np.array(t_ref), e, np.zeros_like(e), np.array(t_steps), 8, 5.0)


def test_segments_recover_cadence_step_length_and_the_gait_slope_exactly() -> None:
    f = [1.6, 1.8, 2.0, 1.7, 1.9]
    step = [0.7 * (1 + 0.3 * (x - 1.8)) for x in f]  # gait slope 0.3 per Hz around 1.8 Hz (the mean cadence)
    s = _walk("T01_repetition01", [20] * 5, f, [20 * v for v in step])
    np.testing.assert_allclose(s.cadence_hz, f, rtol=1e-12)
    np.testing.assert_allclose(s.step_m, step, rtol=1e-12)
    assert s.n.tolist() == [20.0] * 5 and s.total_steps == 100
    assert slope(*centred(s)) == pytest.approx(0.3, abs=1e-9)
    # a second walker with longer steps: the per-trial intercept keeps the pooled slope
    s2 = _walk("T02_repetition01", [20] * 5, f, [20 * 1.1 * v for v in step])
    assert pooled([s, s2]) == pytest.approx(0.3, abs=1e-9)


def test_short_segments_and_constant_cadence_give_no_slope() -> None:
    s = _walk("T01_repetition01", [20, 5, 20, 20], [1.8] * 4, [14.0, 3.5, 14.0, 14.0])
    assert s.n.size == 3  # the 5-step segment is dropped
    assert np.isnan(slope(*centred(s)))  # no cadence variation to fit


def test_repetitions_of_a_route_compare_whole_runs() -> None:
    a = _walk("R_repetition01", [30, 30, 30], [1.6] * 3, [19.8] * 3)
    b = _walk("R_repetition02", [27, 27, 27], [2.0] * 3, [19.8] * 3)
    other = _walk("Q_repetition01", [30, 30, 30], [1.6] * 3, [25.0] * 3)  # a route walked once: not used
    routes = between_repetitions([a, b, other])
    assert len(routes) == 1
    la, lb = 19.8 / 30, 19.8 / 27
    assert route_slope(routes) == pytest.approx((lb - la) / ((la + lb) / 2) / 0.4, rel=1e-9)
