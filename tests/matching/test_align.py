"""Path-constrained alignment (navpdr.matching.align) and the lineage path it runs on (match.lineage_path).

Tolerances: the posterior mean arc is continuous, so "exact" turn steps mean the first step placed past the
node is the true one; along straights the placement is within a few grid cells (0.25 m) of scale × walked.
"""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.matching.align import PathLine, align
from navpdr.matching.graph import MatchGraph
from navpdr.matching.match import lineage_path


def l_graph() -> MatchGraph:
    """Nodes (0, 0), (100, 0), (100, 100), (100, −50) m; edge 0 east, edge 1 north, edge 2 south of node 1."""
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [100.0, -50.0]])
    u, v = np.array([0, 1, 1]), np.array([1, 2, 3])
    return MatchGraph.from_polylines(xy, u, v, [xy[[a, b]] for a, b in zip(u, v, strict=True)])


def steps_along(path_m: list[tuple[float, float]], step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """True arc (m) and heading (degrees) of steps of ``step_m`` along legs of (length m, bearing deg)."""
    total = sum(length for length, _ in path_m)
    arc = np.arange(1, int(total / step_m) + 1) * step_m
    ends = np.cumsum([length for length, _ in path_m])
    leg = np.minimum(np.searchsorted(ends, arc - 1e-9), len(path_m) - 1)
    return arc, np.array([path_m[i][1] for i in leg])


def test_a_straight_walk_is_placed_at_scale_times_walked() -> None:
    g = l_graph()
    path = PathLine.from_stays([0], [1], [0.0], [100.0])
    arc_true, heading = steps_along([(100.0, 90.0)], 0.7)
    k = arc_true.size
    for scale in (1.0, 1.1):
        pdr_len = np.full(k, 0.7 / scale)  # a PDR that under-reads by the scale
        arc = align(g, path, pdr_len, heading, np.zeros(k), np.full(k, scale), 0.0, 0.3)
        assert np.all(np.diff(arc) >= 0)
        np.testing.assert_allclose(arc[1:], np.minimum(arc_true, 100.0), atol=0.5)


def test_an_l_turn_with_a_scale_error_recovers_the_turn_step() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    arc_true, heading = steps_along([(100.0, 90.0), (100.0, 0.0)], 0.7)
    k = arc_true.size
    rng = np.random.default_rng(3)
    heading = heading + rng.normal(0.0, 3.0, k)
    pdr_len = np.full(k, 0.7 * 1.15)  # the PDR over-reads by 15 %; the filter's scale is 2 % off the truth
    arc = align(g, path, pdr_len, heading, np.zeros(k), np.full(k, 1.02 / 1.15), 0.0, 5.0)
    assert np.all(np.diff(arc) >= 0)
    turn_true = int(np.searchsorted(arc_true, 100.0)) + 1  # row of the first step past the node
    assert int(np.searchsorted(arc, 100.0)) == turn_true
    # the turn pins the walk: at the turn the placement is right, before it the scale error spreads
    assert abs(arc[turn_true] - arc_true[turn_true - 1]) < 1.0


def test_the_second_pass_rescales_a_wrong_step_scale() -> None:
    g = MatchGraph.from_polylines(
        np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 200.0], [400.0, 200.0]]),
        np.array([0, 1, 2]),
        np.array([1, 2, 3]),
        [np.array([[0.0, 0.0], [200.0, 0.0]]), np.array([[200.0, 0.0], [200.0, 200.0]]),
         np.array([[200.0, 200.0], [400.0, 200.0]])],
    )  # fmt: skip
    path = PathLine.from_stays([0, 1, 2], [1, 1, 1], [0.0, 0.0, 0.0], [200.0, 200.0, 200.0])
    arc_true, heading = steps_along([(200.0, 90.0), (200.0, 0.0), (200.0, 90.0)], 0.7)
    k = arc_true.size
    pdr_len = np.full(k, 0.7 / 0.9)
    args = (g, path, pdr_len, heading, np.zeros(k), np.full(k, 0.9 * 1.03), 0.0, 3.0)  # true 0.9, given 3 % off
    one = align(*args)
    two = align(*args, rescale_span_m=150.0)
    err1, err2 = np.abs(one[1:] - arc_true), np.abs(two[1:] - arc_true)
    end = arc_true > 420.0  # after the last turn a wrong scale drifts (3 % of up to 180 m); the re-measured
    assert err1[end].max() > 4.0 and err2[end].max() < 0.5 * err1[end].max()  # one (from the pins) far less
    assert err2[~end].max() < 1.5


def test_a_u_turn_mid_edge_is_placed_at_the_turn() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 0], [1, -1], [0.0, 60.0], [60.0, 0.0])
    assert path.total_m == pytest.approx(120.0)
    arc_true, heading = steps_along([(60.0, 90.0), (60.0, 270.0)], 0.7)
    k = arc_true.size
    arc = align(g, path, np.full(k, 0.7 * 0.9), heading, np.zeros(k), np.full(k, 1 / 0.9), 0.0, 5.0)
    back = int(np.searchsorted(arc_true, 60.0)) + 1
    assert int(np.searchsorted(arc, 60.0)) == back
    _, edge, direction, off = path.locate(g, arc)
    assert set(edge.tolist()) == {0} and direction[-1] == -1 and off[-1] < 1.0


def test_lineage_path_joins_a_flip_then_cross_and_cuts_the_wiggle() -> None:
    g = l_graph()
    # 100 rows along edge 0, onto edge 1 at node 1, a step back over node 1 (flip, then the filter's turn
    # at the node onto edge 1 again) and on along edge 1
    e = [0] * 100 + [1] * 52
    d = [1] * 152
    off = list(np.arange(100.0)) + [0.5, 1.0, 0.2] + list(1.2 + np.arange(49.0))
    via = [-1] * 100 + [1, -1, 1] + [-1] * 49
    path, crossings, arc = lineage_path(None, g, np.array(e), np.array(d), np.array(off), np.array(via))
    assert path.edge.tolist() == [0, 1] and path.dir.tolist() == [1, 1]
    assert crossings == [(100, 1, 0, 1, 1, 1)]
    assert np.all(np.diff(arc) >= 0)
    assert arc[-1] == pytest.approx(100.0 + off[-1])
    assert arc[50] == pytest.approx(50.0)


def test_a_long_walk_coarsens_the_grid_and_stays_placed(monkeypatch: pytest.MonkeyPatch) -> None:
    import navpdr.matching.align as align_mod

    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    arc_true, heading = steps_along([(100.0, 90.0), (100.0, 0.0)], 0.7)
    k = arc_true.size
    args = (g, path, np.full(k, 0.7), heading, np.zeros(k), np.ones(k), 0.0, 3.0)
    monkeypatch.setattr(align_mod, "MAX_CELLS", 100 * (k + 1))  # 100 cells: a 2 m grid instead of 0.25 m
    arc = align(*args)
    assert np.all(np.diff(arc) >= 0)
    assert np.abs(arc[1:] - arc_true).max() < 2 * 2.0 + 0.5  # within two cells of the coarse grid
    assert abs(int(np.searchsorted(arc, 100.0)) - (int(np.searchsorted(arc_true, 100.0)) + 1)) <= 1
