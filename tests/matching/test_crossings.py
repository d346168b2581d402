"""The one crossings builder (navpdr.matching.crossings): the rule on each case offline and online meet, and its
two forms (offline: every row at once, then flush; online: one row at a time) giving the same crossings.

The network: a 3 × 3 grid of 20 m blocks (nodes.node(i, j)), a 40 m loop way leaving and rejoining node
(2, 1), and a dead-end spur west of node (0, 1): 6 m to a bend (a node of degree 2), 4 m on to the dead end.
"""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString

from navpdr.errors import ConfigError
from navpdr.matching._path import Crossing
from navpdr.matching.config import Decoding
from navpdr.matching.crossings import CrossingBuilder
from navpdr.matching.network import graph_of
from navpdr.network.walknetwork import WalkNetwork
from tests.matching.nets import _FRAME, grid_graph, node

SPUR_M = Decoding().spur_m

DEAD_END, BEND = 999, 998
Row = tuple[int, int, float, int]


@pytest.fixture(scope="module")
def net() -> WalkNetwork:
    g = grid_graph(3, 3, 20.0)
    loop = [(40.0, 20.0), (50.0, 20.0), (50.0, 30.0), (40.0, 30.0), (40.0, 20.0)]
    lonlat = [(lon, lat) for lat, lon in (_FRAME.to_latlon(x, y) for x, y in loop)]
    g.add_edge(node(2, 1), node(2, 1), highway="footway", osmid=9, name="loop", geometry=LineString(lonlat))
    for n, x_m in ((BEND, -6.0), (DEAD_END, -10.0)):
        lat, lon = _FRAME.to_latlon(x_m, 20.0)
        g.add_node(n, y=float(lat), x=float(lon))
    for a, b in ((node(0, 1), BEND), (BEND, DEAD_END)):
        g.add_edge(a, b, highway="footway", osmid=8, name="spur")
        g.add_edge(b, a, highway="footway", osmid=8, name="spur")
    return WalkNetwork.from_graph(g)  # type: ignore[arg-type]


def way(net: WalkNetwork, a: int, b: int) -> tuple[int, int]:
    """The (edge, direction) walking from OSM node ``a`` to ``b``."""
    g = graph_of(net)
    ia, ib = net.node_index(a), net.node_index(b)
    for i in range(g.n_edges):
        if (int(g.edge_u[i]), int(g.edge_v[i])) == (ia, ib):
            return i, 1
        if (int(g.edge_u[i]), int(g.edge_v[i])) == (ib, ia):
            return i, -1
    raise AssertionError(f"no edge {a}-{b}")


def at(net: WalkNetwork, a: int, b: int, m: float, via: int | None = None) -> Row:
    """A row ``m`` metres along the way from ``a`` to ``b``, having crossed OSM node ``via`` (None: none)."""
    g = graph_of(net)
    e, d = way(net, a, b)
    off = m if d > 0 else float(g.edge_length_m[e]) - m
    return e, d, off, -1 if via is None else net.node_index(via)


def build(
    net: WalkNetwork, rows: list[Row], decoding: Decoding | None = None
) -> tuple[CrossingBuilder, list[tuple[int, int, int, int]]]:
    """Both forms of the builder on ``rows`` (row 0 first); they must agree on every crossing, stay and row.
    Returns the builder and its crossings as (row, OSM node or -1, onto edge, onto dir)."""
    g = graph_of(net)
    e, d, off, via = (np.array(x) for x in zip(*rows, strict=True))
    batch = CrossingBuilder(net, g, int(e[0]), int(d[0]), float(off[0]), decoding=decoding)
    batch.feed_many(e, d, off, via)
    one = CrossingBuilder(net, g, int(e[0]), int(d[0]), float(off[0]), decoding=decoding)
    for k in range(1, len(rows)):
        one.feed(k, int(e[k]), int(d[k]), float(off[k]), int(via[k]))
    assert one.crossings == batch.crossings
    assert one.flush() == batch.flush()
    np.testing.assert_array_equal(one.row_stays(), batch.row_stays())
    ids = net.node_ids
    return batch, [(c.row, int(ids[c.node]) if c.node >= 0 else -1, c.onto_edge, c.onto_dir) for c in batch.crossings]


def test_through_a_node_and_on_along_an_edge(net: WalkNetwork) -> None:
    a, b, c = node(0, 0), node(1, 0), node(1, 1)
    rows = [at(net, a, b, 2.0), at(net, a, b, 10.0), at(net, a, b, 19.5), at(net, b, c, 0.4, via=b)]
    rows += [at(net, b, c, 5.0), at(net, b, c, 6.0, via=a)]  # same edge and way with a node: no crossing
    _, got = build(net, rows)
    assert got == [(3, b, *way(net, b, c))]


def test_a_loop_walked_round_is_a_crossing_of_its_node(net: WalkNetwork) -> None:
    """Same edge and direction after crossing a node: once round the loop, through its node."""
    a, n = node(1, 1), node(2, 1)
    rows = [at(net, a, n, 18.0), at(net, n, n, 0.5, via=n), at(net, n, n, 20.0), at(net, n, n, 39.5)]
    rows += [at(net, n, n, 0.3, via=n), at(net, n, node(2, 2), 0.2, via=n)]
    _, got = build(net, rows)
    loop = way(net, n, n)
    assert got == [(1, n, *loop), (4, n, *loop), (5, n, *way(net, n, node(2, 2)))]


def test_an_edge_change_without_a_node_enters_at_the_tail(net: WalkNetwork) -> None:
    """A jump (no node crossed) onto an edge leaving the node ahead: through that node; onto one elsewhere:
    re-acquired at its tail, not a turn-back mid-edge."""
    a, b = node(0, 0), node(1, 0)
    _, got = build(net, [at(net, a, b, 12.0), at(net, b, node(1, 1), 3.0)])
    assert got == [(1, b, *way(net, b, node(1, 1)))]
    far = node(2, 1)
    _, got = build(net, [at(net, a, b, 12.0), at(net, far, node(2, 2), 3.0)])
    assert got == [(1, far, *way(net, far, node(2, 2)))]


def test_several_nodes_within_a_step_are_bridged_when_near(net: WalkNetwork) -> None:
    a, b, c, e = node(0, 0), node(1, 0), node(2, 0), node(2, 1)
    _, got = build(net, [at(net, a, b, 19.8), at(net, c, e, 0.5, via=c)])
    assert got == [(1, b, *way(net, b, c)), (1, c, *way(net, c, e))]
    # 45 m from the node ahead: no path is invented, the walk is re-acquired there
    far, onto = node(2, 2), node(1, 2)
    _, got = build(net, [at(net, a, b, 19.8), at(net, far, onto, 0.5, via=far)])
    assert got == [(1, far, *way(net, far, onto))]


def test_a_turn_back_after_a_dead_end_u_turn_keeps_it(net: WalkNetwork) -> None:
    """Back the first way mid-edge right after the dead end's U-turn: the dead end was reached, so the U-turn
    stays (it is not undone as a premature crossing); the short wiggle after it, back to the dead end, is cut
    by the spur rule into one visit."""
    n, x = BEND, DEAD_END
    rows = [at(net, n, x, 1.0), at(net, n, x, 3.6), at(net, x, n, 0.3, via=x), at(net, n, x, 3.4)]
    rows += [at(net, x, n, 0.5, via=x), at(net, x, n, 3.0), at(net, n, node(0, 1), 0.5, via=n)]
    _, got = build(net, rows)
    assert got == [(2, x, *way(net, x, n)), (6, n, *way(net, n, node(0, 1)))]


def test_a_turn_through_a_bend_is_no_wiggle(net: WalkNetwork) -> None:
    """A reported U-turn through a node of degree 2 (the turn was at the dead end beyond it, out of the
    report's sight): the short out-and-back is kept; turning back mid-edge instead, it is cut (a wiggle)."""
    a, j = node(1, 1), node(0, 1)
    rows = [at(net, a, j, 18.0), at(net, j, BEND, 0.5, via=j), at(net, j, BEND, 5.8), at(net, BEND, j, 0.3, via=BEND)]
    rows += [at(net, BEND, j, 5.8), at(net, j, node(0, 2), 0.5, via=j)]
    _, got = build(net, rows)
    onto = way(net, j, node(0, 2))
    assert got == [(1, j, *way(net, j, BEND)), (3, BEND, *way(net, BEND, j)), (5, j, *onto)]
    # out of the junction j towards (0, 0), back mid-edge after 5.8 m: cut, joined at j
    rows = [at(net, a, j, 10.0), at(net, j, node(0, 0), 0.5, via=j), at(net, j, node(0, 0), 5.8)]
    rows += [at(net, node(0, 0), j, 14.5), at(net, j, node(0, 2), 0.5, via=j)]
    _, got = build(net, rows)
    assert got == [(1, j, *onto)]


def test_a_turn_just_short_of_a_bend_counts_as_at_it_with_the_tolerance(net: WalkNetwork) -> None:
    """Out of junction j to 0.15 m short of the bend (degree 2) and back: by default a mid-edge wiggle, cut;
    with ``spur_head_tol_m`` 0.5 m the turn is at the bend, so the out-and-back is kept; 0.1 m is too
    little."""
    a, j = node(1, 1), node(0, 1)
    rows = [at(net, a, j, 18.0), at(net, j, BEND, 0.5, via=j), at(net, j, BEND, 5.85), at(net, BEND, j, 0.3)]
    rows += [at(net, BEND, j, 5.8), at(net, j, node(0, 2), 0.5, via=j)]
    onto = way(net, j, node(0, 2))
    _, got = build(net, rows)
    assert got == [(1, j, *onto)]
    _, got_01 = build(net, rows, Decoding(spur_head_tol_m=0.1))
    assert got_01 == [(1, j, *onto)]
    _, kept = build(net, rows, Decoding(spur_head_tol_m=0.5))
    assert kept == [(1, j, *way(net, j, BEND)), (3, -1, *way(net, BEND, j)), (5, j, *onto)]
    with pytest.raises(ConfigError, match="spur_head_tol_m"):
        Decoding(spur_head_tol_m=-0.5).check()


def test_a_premature_crossing_is_undone_and_a_revised_exit_reissued(net: WalkNetwork) -> None:
    a, b = node(0, 0), node(1, 0)
    north, east = node(1, 1), node(2, 0)
    # crossed b too early: the next row is back before it, no node crossed
    _, got = build(net, [at(net, a, b, 19.0), at(net, b, north, 0.2, via=b), at(net, a, b, 19.6)])
    assert got == []
    # the exit at b changes its mind (a jump onto another edge leaving b): the crossing is re-issued
    builder, got = build(net, [at(net, a, b, 19.0), at(net, b, north, 0.2, via=b), at(net, b, east, 1.0)])
    assert got == [(1, b, *way(net, b, east))]
    assert builder.crossings[0] == Crossing(1, net.node_index(b), *way(net, a, b), *way(net, b, east))


def test_short_out_and_back_is_cut_long_one_kept(net: WalkNetwork) -> None:
    """Node A, a few metres out, back through A: one crossing at A (a wiggle); out and back further than
    SPUR_M: the walker did go there."""
    a, b, c = node(0, 0), node(1, 0), node(2, 0)
    for out_m, kept in ((4.0, False), (SPUR_M + 2.0, True)):
        rows = [at(net, a, b, 18.0), at(net, b, c, 0.5, via=b), at(net, b, c, out_m), at(net, c, b, 20.0 - out_m)]
        rows += [at(net, b, node(1, 1), 0.5, via=b), at(net, b, node(1, 1), 5.0)]
        builder, got = build(net, rows)
        wiggle = [(1, b, *way(net, b, c)), (3, -1, *way(net, c, b)), (4, b, *way(net, b, node(1, 1)))]
        assert got == (wiggle if kept else [(1, b, *way(net, b, node(1, 1)))])
        if not kept:  # the rows of the cut stays are placed at the start of the stay that goes on
            assert builder.row_stays()[2].tolist() == [builder.stays[1].sid, 1]
        # the spur length is the config's: shorter than the 4-m excursion, it keeps it
        _b, got_3m = build(net, rows, Decoding(spur_m=3.0))
        assert got_3m == wiggle


def test_feed_says_from_which_crossing_on_things_changed(net: WalkNetwork) -> None:
    a, b = node(0, 0), node(1, 0)
    g = graph_of(net)
    r0, r1, r2 = at(net, a, b, 19.0), at(net, b, node(1, 1), 0.2, via=b), at(net, a, b, 19.6)
    builder = CrossingBuilder(net, g, r0[0], r0[1], r0[2])
    assert builder.feed(1, *r1) == 0 and len(builder.crossings) == 1  # crossing 0 is new
    assert builder.feed(2, *r2) == 0 and builder.crossings == []  # crossing 0 is gone
    assert builder.feed(3, *at(net, a, b, 19.8)) == 0  # nothing changed: the end of the list


def test_a_u_turn_at_a_junction_then_a_turn_back_is_not_undone(net: WalkNetwork) -> None:
    """Unlike a dead end's forced U-turn, a U-turn at a junction followed by a turn-back mid-edge is kept for
    the spur cut to judge: the node was reached (here the out-and-back is longer than SPUR_M, so it stays)."""
    a, b = node(0, 0), node(1, 0)
    rows = [at(net, a, b, 2.0), at(net, a, b, 19.8), at(net, b, a, 0.3, via=b), at(net, b, a, 18.0)]
    rows += [at(net, a, b, 2.5)]
    _, got = build(net, rows)
    assert got == [(2, b, *way(net, b, a)), (4, -1, *way(net, a, b))]


@pytest.mark.parametrize(("block_m", "kept"), [(6.0, False), (10.0, True)])
def test_an_out_and_back_over_several_edges_is_judged_by_its_whole_reach(block_m: float, kept: bool) -> None:
    """Out of junction (1, 0), on through junction (2, 0), back mid-edge 80 % along the next block: the inner
    wiggle is cut at (2, 0), then the whole excursion is judged by its reach, one block plus the part cut
    (6 + 4.8 m < SPUR_M: cut, joined at (1, 0); 10 + 8 m > SPUR_M: kept, a U-turn at (2, 0))."""
    from tests.matching.nets import grid_network

    comb = grid_network(nx_=4, ny=2, spacing_m=block_m)
    a, b, c, d = node(0, 0), node(1, 0), node(2, 0), node(3, 0)
    far = 0.8 * block_m
    rows = [at(comb, a, b, 1.0), at(comb, b, c, 0.2, via=b), at(comb, c, d, 0.2, via=c), at(comb, c, d, far)]
    rows += [at(comb, d, c, block_m - far + 0.3), at(comb, c, b, 0.2, via=c), at(comb, b, node(1, 1), 0.2, via=b)]
    _, got = build(comb, rows)
    onto = way(comb, b, node(1, 1))
    assert got == ([(1, b, *way(comb, b, c)), (2, c, *way(comb, c, b)), (6, b, *onto)] if kept else [(1, b, *onto)])
