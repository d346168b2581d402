"""The pieces shared by the offline and online matchers, on a hand-made grid (80 m blocks)."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.geo import LocalFrame
from navpdr.matching._path import (
    bridge_crossings,
    edge_head,
    edge_tail,
    fixes_per_step,
    path_segments,
    step_scale_centre,
    turn_angle_deg,
    usable_fixes,
)
from navpdr.matching.config import MatchConfig
from navpdr.matching.network import graph_of
from navpdr.track import Track
from navpdr.walk import Positions
from tests.matching.nets import LAT0, LON0, grid_network, node


def _idx(net: object, osm: int) -> int:
    return int(np.flatnonzero(np.asarray(net.node_ids) == osm)[0])  # type: ignore[attr-defined]


def _edge(net: object, a: int, b: int) -> tuple[int, int]:
    """Edge index and direction (+1 when walked u -> v) from OSM node ``a`` to ``b``."""
    g = graph_of(net)
    ia, ib = _idx(net, a), _idx(net, b)
    fwd = np.flatnonzero((g.edge_u == ia) & (g.edge_v == ib))
    if fwd.size:
        return int(fwd[0]), 1
    return int(np.flatnonzero((g.edge_u == ib) & (g.edge_v == ia))[0]), -1


def test_a_walk_network_is_a_match_network_and_serves_the_text_layer() -> None:
    """WalkNetwork implements every member of the MatchNetwork Protocol (also those the turn-by-turn text
    reads: names, kinds, node index, leaving bearing)."""
    from navpdr.matching.network import MatchNetwork

    net = grid_network()
    assert isinstance(net, MatchNetwork)
    members = {"edge_name", "edge_highway", "node_index", "outgoing_bearing_deg", "match_graph", "nearest_edges"}
    assert members <= set(dir(net))
    assert net.node_index(int(net.node_ids[1])) == 1


def test_graph_is_built_once_per_network() -> None:
    net = grid_network()
    assert graph_of(net) is graph_of(net)


def test_tail_head_and_turn_angles() -> None:
    net = grid_network()
    g = graph_of(net)
    east, de = _edge(net, node(0, 0), node(1, 0))
    assert edge_tail(g, east, de) == _idx(net, node(0, 0))
    assert edge_head(g, east, de) == _idx(net, node(1, 0))
    assert edge_head(g, east, -de) == _idx(net, node(0, 0))
    mid = _idx(net, node(1, 0))
    north, dn = _edge(net, node(1, 0), node(1, 1))
    ahead, da = _edge(net, node(1, 0), node(2, 0))
    back, db = _edge(net, node(1, 0), node(0, 0))
    assert turn_angle_deg(g, mid, east, de, north, dn) == pytest.approx(-90.0, abs=0.5)  # east -> north: left
    assert turn_angle_deg(g, mid, east, de, ahead, da) == pytest.approx(0.0, abs=0.5)
    assert abs(turn_angle_deg(g, mid, east, de, back, db)) == pytest.approx(180.0, abs=0.5)
    centre = _idx(net, node(1, 1))
    into, di = _edge(net, node(1, 0), node(1, 1))
    right, dr = _edge(net, node(1, 1), node(2, 1))
    assert turn_angle_deg(g, centre, into, di, right, dr) == pytest.approx(90.0, abs=0.5)  # north -> east


def test_bridge_crossings_follow_the_shortest_path() -> None:
    net = grid_network()
    g = graph_of(net)
    e01, d01 = _edge(net, node(0, 0), node(1, 0))
    e12, d12 = _edge(net, node(1, 0), node(2, 0))
    e23, d23 = _edge(net, node(2, 0), node(3, 0))
    e34, d34 = _edge(net, node(3, 0), node(4, 0))
    out = bridge_crossings(net, g, 7, _idx(net, node(1, 0)), _idx(net, node(3, 0)), e01, d01, e34, d34)
    assert out == [
        (7, _idx(net, node(1, 0)), e01, d01, e12, d12),
        (7, _idx(net, node(2, 0)), e12, d12, e23, d23),
        (7, _idx(net, node(3, 0)), e23, d23, e34, d34),
    ]


def test_path_segments_split_at_crossings_and_turn_backs() -> None:
    net = grid_network()
    g = graph_of(net)
    ids = np.asarray(net.node_ids, dtype=np.int64)
    labels = list(net.edge_label)
    e01, d01 = _edge(net, node(0, 0), node(1, 0))
    e11, d11 = _edge(net, node(1, 0), node(1, 1))
    t_rows = np.arange(11, dtype=np.float64) * 0.5
    crossings = [(4, _idx(net, node(1, 0)), e01, d01, e11, d11), (8, -1, e11, d11, e11, -d11)]
    path = path_segments(g, labels, ids, t_rows, e01, d01, crossings, 10)
    assert [(p.edge, p.from_node, p.to_node, p.step_from, p.step_to) for p in path] == [
        (e01, node(0, 0), node(1, 0), 0, 3),
        (e11, node(1, 0), -1, 4, 7),
        (e11, -1, node(1, 0), 8, 10),
    ]
    assert [p.street for p in path] == ["row 0", "col 1", "col 1"]
    assert (path[1].t_from_s, path[1].t_to_s) == (2.0, 3.5)
    assert path[0].length_m == pytest.approx(80.0, abs=0.5)


def test_fixes_are_filtered_and_assigned_to_their_steps() -> None:
    net = grid_network()
    cfg = MatchConfig()
    track = Track.from_steps([1.0, 2.0, 3.0, 4.0], [0.7] * 4, [90.0] * 4, LocalFrame(LAT0, LON0), t0_s=0.0)
    lat = LAT0 + np.array([0.0, 1e-5, 2e-5, 3e-5, 4e-5, 5e-5])
    lon = np.full(6, LON0)
    #          before start, step 2 (two fixes: the later wins), too inaccurate, unknown acc -> default, after end
    t = np.array([0.0, 1.5, 1.9, 2.5, 3.0, 4.5])
    acc = np.array([5.0, 2.0, 8.0, 40.0, np.nan, 5.0])
    fixes = fixes_per_step(track, Positions(t, lat, lon, acc), net, cfg)
    np.testing.assert_array_equal(fixes.step, [-1, 1, 2, -1])
    np.testing.assert_array_equal(fixes.lat_deg, lat[[1, 2, 4]])
    np.testing.assert_array_equal(fixes.acc_m, [2.0, 8.0, cfg.gnss.gnss_default_acc_m])
    np.testing.assert_array_equal(fixes.sigma_m, [cfg.gnss.gnss_min_sigma_m, 8.0, cfg.gnss.gnss_default_acc_m])
    np.testing.assert_allclose(fixes.xy, net.from_latlon(lat[[1, 2, 4]], lon[[1, 2, 4]]))
    use = usable_fixes(track, Positions(t, lat, lon, acc), cfg)
    t_u, lat_u, acc_u = use.t_s, use.lat_deg, use.acc_m
    np.testing.assert_array_equal(t_u, [1.5, 1.9, 3.0])
    np.testing.assert_array_equal(lat_u, fixes.lat_deg)
    np.testing.assert_array_equal(acc_u, fixes.acc_m)
    none = fixes_per_step(track, None, net, cfg)
    np.testing.assert_array_equal(none.step, [-1] * 4)
    assert none.xy.shape == (0, 2)


def test_step_scale_centre_moves_the_median_into_the_human_range() -> None:
    cfg = MatchConfig()
    assert step_scale_centre([0.7, 0.6, 0.8], cfg) == 1.0
    assert step_scale_centre([0.25, 0.25, 0.3], cfg) == pytest.approx(cfg.motion.gait_step_min_m / 0.25)
    assert step_scale_centre([1.8], cfg) == pytest.approx(cfg.motion.gait_step_max_m / 1.8)
    assert step_scale_centre([], cfg) == 1.0
    assert step_scale_centre([0.0, 0.0], cfg) == 1.0
