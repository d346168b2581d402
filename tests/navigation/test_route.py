"""Routing: the shortest walkable route, its instructions at every decision node, and `navpdr route`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import MapError
from navpdr.navigation.route import instruction_text, route, say_distance, snap
from navpdr.network.walknetwork import WalkNetwork

from .routenets import at, latlon, network

ROOT = Path(__file__).resolve().parents[2]
KUSATSU = ROOT / "maps" / "kusatsu.graphml"


def test_shortest_route_and_its_instructions() -> None:
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    assert r.distance_m == pytest.approx(230.0, abs=1e-6)  # 80 east, 100 north, 50 east (not 330 via C, F)
    assert [net.edge_label[e] for e in r.edges] == ["East St", "五条通", "Top St"]
    assert [int(net.node_ids[n]) for n in r.nodes] == [2, 4]
    assert r.edge_start_m == pytest.approx((0.0, 80.0, 180.0))
    got = [(i.distance_m, i.turn, i.onto_street, i.text) for i in r.instructions]
    assert got == [
        (pytest.approx(80.0), "left", "五条通", "in 80 m turn left onto 五条通"),
        (pytest.approx(180.0), "right", "Top St", "in 100 m turn right onto Top St"),
    ]
    assert r.instructions[0].angle_deg == pytest.approx(-90.0, abs=1e-6)
    assert r.instructions[1].node == 4
    xy = net.from_latlon(*np.array(r.path_latlon).T)
    np.testing.assert_allclose(xy[[0, -1]], [[20, 0], [150, 100]], atol=1e-3)
    np.testing.assert_allclose(xy[1:-1], [[100, 0], [100, 100]], atol=1e-3)
    j = r.to_json()
    assert set(j) == {"distance_m", "path", "instructions"} and j["distance_m"] == 230.0
    assert {"distance_m", "turn", "onto_street", "text", "lat", "lon"} <= set(j["instructions"][0])


def test_straight_through_a_decision_node_is_an_instruction_and_degree_two_nodes_are_not() -> None:
    net = network()
    r = route(net, latlon(40, 0), latlon(180, 0))  # along East St through B (degree 4)
    assert r.distance_m == pytest.approx(140.0)
    assert [(i.turn, i.onto_street, i.text) for i in r.instructions] == [
        ("straight", "East St", "in 60 m continue straight onto East St")
    ]
    r = route(net, latlon(150, 0), latlon(200, 50))  # C has degree 2: no instruction there
    assert r.distance_m == pytest.approx(100.0) and r.instructions == ()


def test_route_on_one_edge_both_ways() -> None:
    net = network()
    fwd, back = route(net, latlon(10, 0), latlon(70, 0)), route(net, latlon(70, 0), latlon(10, 0))
    assert fwd.distance_m == pytest.approx(60.0) == back.distance_m
    assert fwd.edges == back.edges and fwd.forward != back.forward
    assert fwd.instructions == ()


def test_snap_refuses_far_points_and_non_positions() -> None:
    net = network()
    p = snap(net, *latlon(30, 4))
    assert p.snap_m == pytest.approx(4.0, abs=1e-6)
    with pytest.raises(MapError, match="more than 200 m"):
        snap(net, *latlon(1000, 1000))
    with pytest.raises(MapError, match="not a position"):
        snap(net, float("nan"), 0.0)


def test_disconnected_is_refused() -> None:
    import networkx as nx

    from .routenets import FRAME

    g = nx.MultiDiGraph()
    for n, (e, nn) in {1: (0, 0), 2: (100, 0), 3: (0, 50), 4: (100, 50)}.items():
        lat, lon = FRAME.to_latlon(e, nn)
        g.add_node(n, y=float(lat), x=float(lon))
    g.add_edge(1, 2, name="a")
    g.add_edge(3, 4, name="b")
    net = WalkNetwork.from_graph(g, frame=FRAME)
    with pytest.raises(MapError, match="no walkable route"):
        route(net, latlon(10, 0), latlon(10, 50))


def test_say_distance() -> None:
    said = [say_distance(d) for d in (1.0, 4.0, 42.4, 97.0, 123.0)]
    assert said == ["now", "in 5 m", "in 40 m", "in 95 m", "in 120 m"]
    assert instruction_text(41.0, "sharp_right", "X") == "in 40 m turn sharp right onto X"


def test_progress_along_the_route() -> None:
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    assert r.progress_m(*at(net, 50, 0)) == pytest.approx(30.0)
    assert r.progress_m(*at(net, 100, 30)) == pytest.approx(110.0)
    assert r.progress_m(*at(net, 180, 100)) == pytest.approx(230.0)  # clamped to the walked part
    assert r.progress_m(*at(net, 150, 0)) is None  # East St east of B is not on the route


@pytest.mark.skipif(not KUSATSU.is_file(), reason="maps/kusatsu.graphml is not in the checkout")
def test_route_on_a_shipped_map_is_the_dijkstra_distance() -> None:
    import networkx as nx

    net = WalkNetwork.load(KUSATSU)
    a, b = 0, net.n_nodes // 2
    la, lo = net.to_latlon(net.node_xy[[a, b]])
    r = route(net, (float(la[0]), float(lo[0])), (float(la[1]), float(lo[1])))
    # both ends are nodes: the route is the graph's shortest path between them
    want = nx.dijkstra_path_length(net.nx_graph(), a, b, weight="length")
    assert r.distance_m == pytest.approx(want, abs=1e-6)
    deg = net.degree()
    assert a not in r.nodes and b not in r.nodes  # the ends are no decisions
    assert [i.node_index for i in r.instructions] == [n for n in r.nodes if deg[n] >= 3]
    d = [i.distance_m for i in r.instructions]
    assert d == sorted(d) and all(0 < x < r.distance_m for x in d)


def test_cli_route_json_and_text(cli) -> None:  # type: ignore[no-untyped-def]
    if not KUSATSU.is_file():
        pytest.skip("maps/kusatsu.graphml is not in the checkout")
    net = WalkNetwork.load(KUSATSU)
    la, lo = net.to_latlon(net.node_xy[[0, net.n_nodes // 2]])
    frm, to = f"{la[0]},{lo[0]}", f"{la[1]},{lo[1]}"
    code, out, err = cli("route", "--map", KUSATSU, "--from", frm, "--to", to, "--json")
    assert code == 0, err
    j = json.loads(out)
    assert j["distance_m"] > 0 and len(j["path"]) >= 2 and all(len(p) == 2 for p in j["path"])
    code, out, _ = cli("route", "--map", KUSATSU, "--from", frm, "--to", to)
    assert code == 0 and "arrive" in out.splitlines()[-1]
    code, _, err = cli("route", "--map", KUSATSU, "--from", "35.0", "--to", to)
    assert code == 2 and "--from takes LAT,LON" in err
    code, _, err = cli("route", "--map", KUSATSU, "--from", "0,0", "--to", to)
    assert code == 2 and "from every way of the map" in err
