"""WalkNetwork: collapse of directed edges, geometry in the frame, vectorised queries vs brute force."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import shapely

from navpdr.errors import MapError
from navpdr.geo import LocalFrame
from navpdr.network import WalkNetwork

from .conftest import FRAME, NODES, make_graph

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "maps").glob("*.graphml"))


def _edge(net: WalkNetwork, u: int, v: int, osmid: int) -> int:
    a, b = net.node_index(u), net.node_index(v)
    for k in range(net.n_edges):
        if {int(net.edge_u[k]), int(net.edge_v[k])} == {a, b} and net.edge_osmid[k] == osmid:
            return k
    raise AssertionError(f"no edge {u}-{v} osmid {osmid}")


def test_directions_collapse_parallel_edges_stay(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    assert net.n_nodes == len(NODES)
    assert net.n_edges == 10  # 20 directed edges -> 10; the bent 1-3 footway stays beside Cross St 1-3
    assert sorted(net.node_ids.tolist()) == sorted(NODES)
    np.testing.assert_allclose(net.node_xy[net.node_index(7)], NODES[7], atol=1e-6)


def test_geometry_oriented_u_to_v_and_lengths(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    for k in range(net.n_edges):
        c = shapely.get_coordinates(net.edge_geoms[k])
        np.testing.assert_allclose(c[0], net.node_xy[net.edge_u[k]], atol=1e-6)
        np.testing.assert_allclose(c[-1], net.node_xy[net.edge_v[k]], atol=1e-6)
    k = _edge(net, 3, 10, 888)
    assert net.edge_length_m[k] == pytest.approx(200.0, abs=1e-3)  # 100 m east then 100 m north
    k = _edge(net, 1, 3, 303)
    assert net.edge_length_m[k] == pytest.approx(2 * np.hypot(50.0, 40.0), abs=1e-3)


def test_topology_helpers(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    c = net.node_index(1)
    inc = net.incident_edges(c)
    assert len(inc) == 5  # Main St x2, Cross St x2, bent footway
    others = sorted(int(net.node_ids[net.other_end(int(k), c)]) for k in inc)
    assert others == [2, 3, 3, 4, 5]
    with pytest.raises(ValueError):
        net.other_end(int(_edge(net, 6, 7, 555)), c)
    with pytest.raises(MapError):
        net.node_index(123456)


def test_bearings_and_intersections(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    k = _edge(net, 3, 10, 888)
    at_u = net.edge_u[k] == net.node_index(3)
    offs = np.array([0.0, 50.0, 99.9, 100.1, 150.0, 200.0, 500.0])
    b = net.edge_bearing_deg(np.full(offs.shape, k), offs if at_u else 200.0 - offs)
    expect = np.array([90, 90, 90, 0, 0, 0, 0]) if at_u else np.array([180, 180, 180, 270, 270, 270, 270])
    np.testing.assert_allclose(b, expect, atol=1e-6)
    inter = net.intersections()
    assert set(inter) == {net.node_index(1), net.node_index(3)}
    brg = [round(x) for _, x in inter[net.node_index(1)]]
    # N, E (Cross St), ENE towards the bend at (50, 40) seen 10 m out, S, W
    assert brg == [0, round(float(np.degrees(np.arctan2(50, 40)))), 90, 180, 270]


def test_shortest_path(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    path = net.shortest_path(net.node_index(2), net.node_index(10))
    assert [int(net.node_ids[i]) for i in path] == [2, 1, 3, 10]
    assert net.edge_osmid[net.path_edges(path)].tolist() == [101, 202, 888]  # the straight 1-3, not the bent one
    with pytest.raises(MapError, match="no walkable path"):
        net.shortest_path(net.node_index(2), net.node_index(8))


def test_labels(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    lab = {int(net.edge_osmid[k]): net.edge_label[k] for k in range(net.n_edges)}
    assert lab == {
        101: "Main St",
        202: "Cross St",
        303: "footway 303",
        555: "sidewalk of Main St",
        777: "footway 777",
        888: "service 888",
        999: "footway 999",
        404: "crossing of Cross St",
    }


def test_default_frame_is_bbox_centre(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph)
    s, w, n, e = net.bbox_latlon
    assert net.frame.lat0_deg == pytest.approx((s + n) / 2) and net.frame.lon0_deg == pytest.approx((w + e) / 2)
    xy = np.array([[10.0, -20.0], [150.0, 60.0]])
    lat, lon = net.to_latlon(xy)
    np.testing.assert_allclose(net.from_latlon(lat, lon), xy, atol=1e-6)
    lat_c, lon_c = net.to_latlon(np.array([[0.0, 0.0]]))
    assert net.covers(lat_c, lon_c).tolist() == [True]
    far_lat, far_lon = net.to_latlon(np.array([[5000.0, 0.0]]))
    assert net.covers(far_lat, far_lon).tolist() == [False]
    with pytest.raises(MapError, match="more than 100 m from the map"):
        net.require_covers(far_lat, far_lon)


def _brute(net: WalkNetwork, xy: np.ndarray) -> np.ndarray:
    pts = shapely.points(xy)
    return np.asarray(shapely.distance(pts[:, None], net.edge_geoms[None, :]))  # (m, E)


@pytest.mark.parametrize("which", range(1 + len(SHIPPED)))
def test_queries_match_brute_force(which: int) -> None:
    net = WalkNetwork.from_graph(make_graph(), frame=FRAME) if which == 0 else WalkNetwork.load(SHIPPED[which - 1])
    rng = np.random.default_rng(42 + which)
    lo, hi = net.node_xy.min(axis=0) - 50, net.node_xy.max(axis=0) + 50
    xy = rng.uniform(lo, hi, size=(300, 2))
    d_all = _brute(net, xy)
    edge, dist = net.nearest_edges(xy)
    np.testing.assert_allclose(dist, d_all.min(axis=1), atol=1e-9)
    np.testing.assert_allclose(d_all[np.arange(len(xy)), edge], dist, atol=1e-9)
    radius = 40.0
    pi, ei, dw = net.edges_within(xy, radius)
    want = set(zip(*np.nonzero(d_all <= radius), strict=True))
    assert set(zip(pi.tolist(), ei.tolist(), strict=True)) == {(int(a), int(b)) for a, b in want}
    np.testing.assert_allclose(dw, d_all[pi, ei], atol=1e-9)
    assert np.all(np.diff(pi) >= 0)
    off, dl = net.locate(xy, edge)
    np.testing.assert_allclose(dl, dist, atol=1e-9)
    foot = net.interpolate(edge, off)
    np.testing.assert_allclose(np.hypot(*(xy - foot).T), dist, atol=1e-6)
    assert np.all((off >= 0) & (off <= net.edge_length_m[edge] + 1e-9))
    # bearing at random offsets matches the direction of a small step along the edge (away from vertices)
    e = rng.integers(0, net.n_edges, 500)
    o = rng.uniform(0.0, 1.0, 500) * net.edge_length_m[e]
    vert, vidx = shapely.get_coordinates(net.edge_geoms[e], return_index=True)
    v_off = shapely.line_locate_point(net.edge_geoms[e][vidx], shapely.points(vert))
    near_vertex = np.zeros(len(e), dtype=bool)
    np.logical_or.at(near_vertex, vidx, np.abs(v_off - o[vidx]) < 0.05)
    ok = ~near_vertex
    a = net.interpolate(e[ok], o[ok] - 0.01)
    b = net.interpolate(e[ok], o[ok] + 0.01)
    step_brg = np.degrees(np.arctan2(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])) % 360
    d_brg = (net.edge_bearing_deg(e[ok], o[ok]) - step_brg + 180) % 360 - 180
    assert ok.sum() > 400
    np.testing.assert_allclose(d_brg, 0.0, atol=1e-3)


def test_empty_queries(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    e, d = net.nearest_edges(np.zeros((0, 2)))
    assert e.shape == (0,) and d.shape == (0,)
    pi, ei, dw = net.edges_within(np.zeros((0, 2)), 10.0)
    assert pi.shape == ei.shape == dw.shape == (0,)
    with pytest.raises(ValueError):
        net.nearest_edges(np.zeros((3, 3)))


def test_edges_in_box_is_the_brute_force_bounding_box_test(graph: nx.MultiDiGraph) -> None:
    net = WalkNetwork.from_graph(graph, frame=FRAME)
    bounds = shapely.bounds(net.edge_geoms)  # (E, 4) xmin, ymin, xmax, ymax
    for box in [(-10.0, -10.0, 10.0, 10.0), (40.0, 30.0, 60.0, 45.0), (150.0, 50.0, 250.0, 150.0), (500.0, 0, 600, 1)]:
        x_meets = (bounds[:, 0] <= box[2]) & (bounds[:, 2] >= box[0])
        meets = x_meets & (bounds[:, 1] <= box[3]) & (bounds[:, 3] >= box[1])
        got = net.edges_in_box(box)
        assert got.dtype == np.int64
        assert sorted(got.tolist()) == np.flatnonzero(meets).tolist()
    assert net.edges_in_box((500.0, 0.0, 600.0, 1.0)).shape == (0,)


def test_load_round_trip_through_graphml(tmp_path: Path, graph: nx.MultiDiGraph) -> None:
    import osmnx as ox

    p = tmp_path / "g.graphml"
    ox.save_graphml(graph, p)
    net = WalkNetwork.load(p, frame=FRAME)
    ref = WalkNetwork.from_graph(graph, frame=FRAME)
    assert net.n_edges == ref.n_edges
    np.testing.assert_allclose(np.sort(net.edge_length_m), np.sort(ref.edge_length_m), atol=1e-6)
    assert sorted(net.edge_label) == sorted(ref.edge_label)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "not found"),
        ("", "empty"),
        ("this is not xml at all\n", "not a readable graphml"),
        ('<?xml version="1.0"?><osm version="0.6"></osm>', "not a readable graphml"),
        (
            '<?xml version="1.0"?><graphml xmlns="http://graphml.graphdrawing.org/xmlns">'
            '<graph edgedefault="directed"><node id="a"/><node id="b"/><edge source="a" target="b"/></graph></graphml>',
            "not a readable graphml",
        ),
        (
            '<?xml version="1.0"?><graphml xmlns="http://graphml.graphdrawing.org/xmlns">'
            '<graph edgedefault="directed"></graph></graphml>',
            "has no edges",
        ),
    ],
)
def test_load_bad_input(tmp_path: Path, content: str | None, match: str) -> None:
    p = tmp_path / "bad.graphml"
    if content is not None:
        p.write_text(content)
    with pytest.raises(MapError, match=match) as err:
        WalkNetwork.load(p)
    assert "\n" not in str(err.value)


def test_from_graph_rejects_non_graphs() -> None:
    with pytest.raises(MapError):
        WalkNetwork.from_graph(nx.MultiDiGraph())
    g = nx.MultiDiGraph()
    g.add_edge(1, 2)
    with pytest.raises(MapError, match="lack numeric"):
        WalkNetwork.from_graph(g)
    with pytest.raises(MapError):
        WalkNetwork.from_graph("not a graph", frame=LocalFrame(0.0, 0.0))  # type: ignore[arg-type]


def test_many_random_bent_ways_collapse_exactly() -> None:
    """Both directions of every way collapse to one edge, whatever the coordinates (no rounding splits)."""
    from shapely.geometry import LineString

    rng = np.random.default_rng(7)
    g = nx.MultiDiGraph(crs="epsg:4326")
    n_ways = 600
    pos = rng.uniform([135.9, 34.9], [136.0, 35.0], size=(n_ways + 1, 2))
    for k, (lon, lat) in enumerate(pos):
        g.add_node(k, x=float(lon), y=float(lat))
    for k in range(n_ways):
        u, v = k, k + 1
        inner = rng.uniform([135.9, 34.9], [136.0, 35.0], size=(int(rng.integers(1, 4)), 2))
        coords = [tuple(pos[u]), *map(tuple, inner), tuple(pos[v])]
        g.add_edge(u, v, geometry=LineString(coords), osmid=k)
        g.add_edge(v, u, geometry=LineString(coords[::-1]), osmid=k)
    loop = [tuple(pos[0]), (135.95, 34.95), (135.96, 34.95), tuple(pos[0])]
    g.add_edge(0, 0, geometry=LineString(loop), osmid=-5)
    g.add_edge(0, 0, geometry=LineString(loop[::-1]), osmid=-5)
    net = WalkNetwork.from_graph(g)
    assert net.n_edges == n_ways + 1
    assert sorted(net.edge_osmid.tolist()) == [-5, *range(n_ways)]


@pytest.mark.parametrize("which", range(1 + len(SHIPPED)))
def test_fast_graphml_reader_matches_osmnx(tmp_path: Path, which: int) -> None:
    """WalkNetwork.load reads osmnx graphml directly; the result equals from_graph(osmnx.load_graphml(...))."""
    import osmnx as ox

    if which == 0:
        path = tmp_path / "g.graphml"
        ox.save_graphml(make_graph(), path)
    else:
        path = SHIPPED[which - 1]
    a = WalkNetwork.load(path)
    g = ox.load_graphml(path)
    b = WalkNetwork.from_graph(g)
    np.testing.assert_array_equal(a.node_ids, b.node_ids)
    np.testing.assert_array_equal(a.node_xy, b.node_xy)
    np.testing.assert_array_equal(a.edge_u, b.edge_u)
    np.testing.assert_array_equal(a.edge_v, b.edge_v)
    np.testing.assert_array_equal(a.edge_length_m, b.edge_length_m)
    np.testing.assert_array_equal(a.edge_osmid, b.edge_osmid)
    assert all(shapely.equals_exact(a.edge_geoms, b.edge_geoms, 0.0))
    assert (a.edge_label, a.edge_name, a.edge_highway) == (b.edge_label, b.edge_name, b.edge_highway)
    assert a.graph_attrs == b.graph_attrs == g.graph
    assert a.graph.number_of_edges() == g.number_of_edges()  # the networkx graph, loaded on first use


def test_non_osmnx_graphml_goes_through_osmnx(tmp_path: Path) -> None:
    g = nx.MultiDiGraph()
    g.add_node("a", x=136.0, y=35.0)
    g.add_node("b", x=136.001, y=35.0)
    g.add_edge("a", "b")
    p = tmp_path / "strings.graphml"
    nx.write_graphml(g, p)
    with pytest.raises(MapError, match="not a readable graphml"):  # osmnx wants integer OSM node ids
        WalkNetwork.load(p)


def test_loop_leaves_a_node_twice() -> None:
    from .conftest import to_ll

    g = nx.MultiDiGraph(crs="epsg:4326")
    for k, (e, n) in {1: (0.0, 0.0), 2: (-50.0, 0.0)}.items():
        lon, lat = to_ll(e, n)
        g.add_node(k, x=lon, y=lat)
    ring = [(0.0, 0.0), (0.0, 20.0), (20.0, 20.0), (20.0, 0.0), (0.0, 0.0)]
    from shapely.geometry import LineString

    g.add_edge(1, 1, geometry=LineString([to_ll(*p) for p in ring]), osmid=1)
    g.add_edge(1, 1, geometry=LineString([to_ll(*p) for p in ring[::-1]]), osmid=1)
    g.add_edge(1, 2, osmid=2)
    g.add_edge(2, 1, osmid=2)
    net = WalkNetwork.from_graph(g, frame=FRAME)
    assert net.n_edges == 2 and net.degree().tolist() == [3, 1]
    inter = net.intersections()
    c = net.node_index(1)
    # the ring leaves north along its first side and east along its last one (10 m look-ahead either way)
    assert [(int(net.edge_osmid[k]), round(b, 6)) for k, b in inter[c]] == [(1, 0.0), (1, 90.0), (2, 270.0)]


def test_a_projected_graph_is_read_in_wgs84(tmp_path: Path) -> None:
    """osmnx.project_graph keeps x/y and geometry in metres of its crs (UTM here): the network is the same."""
    import osmnx as ox

    graph = make_graph()
    graph.graph["crs"] = "epsg:4326"
    projected = ox.project_graph(graph)
    assert not ox.projection.is_projected("epsg:4326") and ox.projection.is_projected(projected.graph["crs"])
    path = tmp_path / "utm.graphml"
    ox.save_graphml(projected, path)
    ref = WalkNetwork.from_graph(graph, frame=FRAME)
    for net in (WalkNetwork.load(path, frame=FRAME), WalkNetwork.from_graph(projected, frame=FRAME)):
        a, b = np.argsort(net.node_ids), np.argsort(ref.node_ids)  # projecting may reorder the nodes
        np.testing.assert_array_equal(net.node_ids[a], ref.node_ids[b])
        np.testing.assert_allclose(net.node_xy[a], ref.node_xy[b], atol=1e-6)
        np.testing.assert_allclose(np.sort(net.edge_length_m), np.sort(ref.edge_length_m), atol=1e-6)
        assert sorted(net.edge_label) == sorted(ref.edge_label)
        assert net.graph_attrs["crs"] == "epsg:4326"
        assert net.graph_attrs["projected_from"].upper().startswith("EPSG:326")


def test_an_unknown_crs_is_refused_with_the_fix(tmp_path: Path) -> None:
    graph = make_graph()
    graph.graph["crs"] = "not a crs"
    with pytest.raises(MapError, match=r"crs 'not a crs' is not a CRS pyproj knows; save the graph in WGS-84"):
        WalkNetwork.from_graph(graph)
