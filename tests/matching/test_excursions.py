"""Short out-and-back excursions (issue 20): a walker turns into a short side way, turns back at its far
intersection and comes out again. The filter follows them; the decoder keeps those the PDR's own headings
show walked and still cuts a hypothesis wiggling at a node (match.lineage_path, _cut_spurs)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from navpdr.geo import LocalFrame
from navpdr.matching import MatchConfig
from navpdr.matching.graph import MatchGraph
from navpdr.matching.match import SpurEvidence, lineage_path, match_walk
from navpdr.network.walknetwork import WalkNetwork
from tests.matching.nets import LAT0, LON0

#: Nodes (east, north) metres: a street W–A–E, a 10-m side way north from A to C, and two ways on from C.
SPUR_XY = {1: (0.0, 0.0), 2: (120.0, 0.0), 3: (240.0, 0.0), 4: (120.0, 10.0), 5: (60.0, 70.0), 6: (180.0, 70.0)}
SPUR_EDGES = ((1, 2), (2, 3), (2, 4), (4, 5), (4, 6))


def spur_network() -> WalkNetwork:
    """:data:`SPUR_XY` as an osmnx-style walk graph (both directions, named ways)."""
    frame = LocalFrame(LAT0, LON0)
    g = nx.MultiDiGraph()
    g.graph["crs"] = "epsg:4326"
    for n, (e, north) in SPUR_XY.items():
        lat, lon = frame.to_latlon(e, north)
        g.add_node(n, y=float(lat), x=float(lon))
    for a, b in SPUR_EDGES:
        for u, v in ((a, b), (b, a)):
            g.add_edge(u, v, highway="footway", osmid=10 * a + b, name=f"way {a}-{b}")
    return WalkNetwork.from_graph(g)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def excursion():  # type: ignore[no-untyped-def]
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.route import route_from_nodes

    net = spur_network()
    nodes = [net.node_index(n) for n in (1, 2, 4, 2, 3)]  # east, left into the side way, back at C, left
    sim = simulate(net, SimConfig(seed=3, gnss_until_s=60.0, pause_prob=0.0), route=route_from_nodes(net, nodes))
    return net, sim


def test_a_10_m_excursion_to_an_intersection_gives_its_three_decisions(excursion) -> None:  # type: ignore[no-untyped-def]
    net, sim = excursion
    true = [(d.node, d.turn) for d in sim.truth.decisions]
    assert true == [(2, "left"), (4, "u_turn"), (2, "left")]
    res, _track = match_walk(sim.walk, net, MatchConfig(seed=0))
    got = [(d.node, d.turn) for d in res.decisions]
    assert got == true
    # each within a few seconds of the walker's
    for d, t in zip(res.decisions, sim.truth.decisions, strict=True):
        assert abs(d.t - t.t) < 3.0


def test_the_online_session_keeps_a_walked_excursion_as_offline_does(excursion) -> None:  # type: ignore[no-untyped-def]
    """The session's crossings builder judges a short out-and-back to a node with offline's evidence (the PDR's
    headings): the 10-m excursion gives offline's three decisions online too, at the default lag and with a
    lag covering the walk (every row answered from the final particles)."""
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.online import match_track_online
    from navpdr.pdr import run

    net, sim = excursion
    cfg = MatchConfig(seed=0)
    track = run(sim.walk, matching_pdr_config()).track
    off, _track = match_walk(sim.walk, net, cfg)
    want = [(d.node, d.turn) for d in off.decisions]
    assert want == [(2, "left"), (4, "u_turn"), (2, "left")]
    for lag in (3, len(track)):
        on = match_track_online(track, net, sim.walk.gnss, cfg, lag_steps=lag).result
        assert [(d.node, d.turn) for d in on.decisions] == want, lag


def stub_graph() -> MatchGraph:
    """Nodes (0, 0), (100, 0), (100, 100), (100, -10), (60, -50), (140, -50) m: edge 0 east to node 1, edge 1
    north from it, edge 2 a 10-m side way south from it to node 3, edges 3 and 4 on from node 3 (nodes 1 and
    3 have degree 3)."""
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [100.0, -10.0], [60.0, -50.0], [140.0, -50.0]])
    u, v = np.array([0, 1, 1, 3, 3]), np.array([1, 2, 3, 4, 5])
    return MatchGraph.from_polylines(xy, u, v, [xy[[a, b]] for a, b in zip(u, v, strict=True)])


def lineage_into_the_side_way(to_node: bool) -> tuple[np.ndarray, ...]:
    """A lineage east along edge 0, into the side way (edge 2) and back via node 1, then north along edge 1:
    out to its far node 3 and back through it (``to_node``), or turning back mid-edge 6.3 m in."""
    n_in = 15 if to_node else 9
    out = list(10.0 / n_in * np.arange(1, n_in + 1)) if to_node else list(0.7 * np.arange(1, 10))
    top = out[-1]
    back = list(top - (top / n_in) * np.arange(1, n_in + 1))
    e = [0] * 100 + [2] * (2 * n_in) + [1] * 40
    d = [1] * 100 + [1] * n_in + [-1] * n_in + [1] * 40
    off = list(np.arange(100.0)) + out + back + list(0.7 * np.arange(1, 41))
    turn = [3] if to_node else [-1]  # the far node crossed (a u-turn there), or a flip mid-edge
    via = [-1] * 100 + [1] + [-1] * (n_in - 1) + turn + [-1] * (n_in - 1) + [1] + [-1] * 39
    if to_node:
        off[100 + n_in - 1] = 10.0
    return tuple(np.array(x) for x in (e, d, off, via))


@pytest.mark.parametrize(
    ("to_node", "pdr"), [(True, "walked"), (True, "straight on"), (True, "turned away"), (False, "walked")]
)
def test_the_pdr_headings_decide_whether_a_short_side_way_walked_to_its_end_is_kept(to_node: bool, pdr: str) -> None:
    g = stub_graph()
    e, d, off, via = lineage_into_the_side_way(to_node)
    rows = e.size
    n_in = (rows - 140) // 2
    # the PDR after 99 steps east: "walked" south into the side way and north out of it; "straight on" north
    # from the node (a wiggle of the hypothesis); "turned away" south and on south (the walker turned there
    # and did not come back: the way back does not fit); then north
    heading = np.full(rows - 1, 90.0)
    heading[99:] = 0.0
    if pdr != "straight on":
        heading[99 : 99 + (n_in if pdr == "walked" else 2 * n_in)] = 180.0
    ev = SpurEvidence(np.concatenate([[np.nan], heading]), np.zeros(rows), 1.0 / np.radians(14.0) ** 2, 0.02)
    walked = lineage_path(None, g, e, d, off, via, ev)
    path, crossings, arc = walked.line, walked.crossings, walked.arc_m
    if to_node and pdr == "walked":
        assert path.edge.tolist() == [0, 2, 2, 1] and [c.node for c in crossings] == [1, 3, 1]
    else:  # a wiggle, a turn the way back does not fit, or a turn back mid-edge past the node: cut
        assert path.edge.tolist() == [0, 1] and [c.node for c in crossings] == [1]
    assert np.all(np.diff(arc) >= 0)
    # without evidence the old rule: every short out-and-back at no dead end is cut
    path0 = lineage_path(None, g, e, d, off, via).line
    assert path0.edge.tolist() == [0, 1]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_slow_turn_round_at_a_crossing_is_a_u_turn_not_the_side_way(seed: int) -> None:
    """Issue 20 (kyoto-station-102): a walker who turns round at a crossing over 12 steps (7 s) sweeps the PDR
    heading through the bearing of the side way there (south, turning clockwise). After 160 m of straight
    the cloud is spread along the street and the match still gives the u-turn at the crossing, close to its
    time (the independent walk loses it where turns have just drawn the cloud tight: docs/robustness.md)."""
    from navpdr.geo import LocalFrame
    from navpdr.matching import match_track
    from navpdr.track import Track
    from tests.matching.nets import grid_network, node

    net = grid_network()
    a, c = net.node_xy[net.node_index(node(0, 2))], net.node_xy[net.node_index(node(2, 2))]
    step_m, n_in, n_turn = 0.7, int((c[0] - a[0]) / 0.7), 12
    sweep = 90.0 + 180.0 * (np.arange(1, n_turn + 1) - 0.5) / n_turn  # east, south, west
    heading = np.concatenate([np.full(n_in, 90.0), sweep, np.full(int(100 / step_m), 270.0)])
    heading += np.random.default_rng(1).normal(0.0, 3.0, heading.size)
    t = (np.arange(heading.size) + 1) * 0.55
    lat0, lon0 = net.to_latlon(a[None, :])
    frame = LocalFrame(float(lat0[0]), float(lon0[0]))
    track = Track.from_steps(t, np.full(heading.size, step_m), heading, frame, t0_s=0.0, start_acc_m=3.0)
    res = match_track(track, net, config=MatchConfig(seed=seed))
    at_crossing = [d for d in res.decisions if d.node == node(2, 2)]
    assert [d.turn for d in at_crossing] == ["u_turn"]
    assert abs(at_crossing[0].t - t[n_in + n_turn // 2]) < 3.0


def test_a_u_turn_row_answered_before_the_far_node_reads_as_a_turn_back_mid_edge() -> None:
    """The class of kyoto-station-103 (docs/matcher-core.md, fifth round): offline decodes one lineage, whose
    row at the u-turn has crossed the far node; a session reports each row's weight mode, which at that row
    can still be the hypotheses short of it (not yet crossed), and the next row's mode has turned without a
    node crossed in its own step. The same builder and judge then see a turn back mid-edge and cut the
    excursion: the rows differ, not the decoder."""
    g = stub_graph()
    e, d, off, via = lineage_into_the_side_way(True)
    rows = e.size
    n_in = (rows - 140) // 2
    heading = np.full(rows - 1, 90.0)
    heading[99:] = 0.0
    heading[99 : 99 + n_in] = 180.0
    ev = SpurEvidence(np.concatenate([[np.nan], heading]), np.zeros(rows), 1.0 / np.radians(14.0) ** 2, 0.02)
    kept = lineage_path(None, g, e, d, off, via, ev)
    assert kept.line.edge.tolist() == [0, 2, 2, 1] and [c.node for c in kept.crossings] == [1, 3, 1]
    turn = 100 + n_in  # the lineage's row crossing node 3 (the u-turn)
    assert via[turn] == 3
    e2, d2, off2, via2 = e.copy(), d.copy(), off.copy(), via.copy()
    d2[turn], off2[turn], via2[turn] = 1, 9.9, -1  # the mode at that row: still out, 0.1 m short of node 3
    modes = lineage_path(None, g, e2, d2, off2, via2, ev)
    assert modes.line.edge.tolist() == [0, 1] and [c.node for c in modes.crossings] == [1]
