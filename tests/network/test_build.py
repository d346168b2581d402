"""Building walk graphs from OSM XML and line files: walk filter, truncation, components, graphml output."""

from __future__ import annotations

import bz2
import gzip
import json
import re
from pathlib import Path

import networkx as nx
import numpy as np
import osmnx as ox
import pytest

from navpdr.errors import ConfigError, MapError
from navpdr.network import WalkNetwork
from navpdr.network.build import OSM_ATTRIBUTION, Area, build_graph, build_map, is_walkable

from .conftest import FRAME

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("tags", "walkable"),
    [
        ({"highway": "footway"}, True),
        ({"highway": "residential", "name": "x"}, True),
        ({"highway": "service"}, True),
        ({"highway": "steps"}, True),
        ({"building": "yes"}, False),
        ({"landuse": "residential"}, False),
        ({"highway": "motorway"}, False),
        ({"highway": "motorway_link"}, False),
        ({"highway": "cycleway"}, False),
        ({"highway": "construction"}, False),
        ({"highway": "platform"}, False),
        ({"highway": "pedestrian", "area": "yes"}, False),
        ({"highway": "service", "access": "private"}, False),
        ({"highway": "service", "service": "private"}, False),
        ({"highway": "path", "foot": "no"}, False),
        ({"highway": "primary", "sidewalk": "separate"}, False),
        ({"highway": "primary", "sidewalk:left": "separate"}, False),
        ({"highway": "primary", "sidewalk": "both"}, True),
    ],
)
def test_walk_filter(tags: dict[str, str], walkable: bool) -> None:
    assert is_walkable(tags) is walkable


# A tiny OSM export: a named street 1-2-3 with a sidewalk 4-5 beside it and a footway 2-6 off it, plus
# things that must not become edges: a building, a motorway, a private road, a cycleway, and an unconnected
# footway pair 20-21 (dropped as a smaller component).
OSM_NODES = {
    1: (0.0, 0.0),
    2: (0.0, 100.0),
    3: (0.0, 200.0),
    4: (8.0, 20.0),
    5: (8.0, 180.0),
    6: (-80.0, 100.0),
    10: (30.0, 30.0),
    11: (60.0, 30.0),
    12: (60.0, 60.0),
    13: (300.0, 0.0),
    14: (300.0, 200.0),
    20: (-150.0, -150.0),
    21: (-150.0, -120.0),
    30: (100.0, 0.0),
}
OSM_WAYS: list[tuple[int, list[int], dict[str, str]]] = [
    (100, [1, 2, 3], {"highway": "residential", "name": "烏丸通", "oneway": "yes"}),
    (101, [4, 5], {"highway": "footway", "footway": "sidewalk"}),
    (102, [2, 6], {"highway": "footway"}),
    (103, [10, 11, 12, 10], {"building": "yes"}),
    (104, [13, 14], {"highway": "motorway"}),
    (105, [1, 30], {"highway": "service", "access": "private"}),
    (106, [3, 14], {"highway": "cycleway"}),
    (107, [20, 21], {"highway": "footway"}),
]


def osm_xml(ways: list[tuple[int, list[int], dict[str, str]]] = OSM_WAYS, bounds: bool = False) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="test">']
    if bounds:
        s, w = FRAME.to_latlon(-10.0, -10.0)
        n, e = FRAME.to_latlon(10.0, 150.0)
        out.append(f'<bounds minlat="{s:.7f}" minlon="{w:.7f}" maxlat="{n:.7f}" maxlon="{e:.7f}"/>')
    for k, (e_m, n_m) in OSM_NODES.items():
        lat, lon = FRAME.to_latlon(e_m, n_m)
        out.append(f'<node id="{k}" lat="{lat:.8f}" lon="{lon:.8f}" version="1"/>')
    for wid, refs, tags in ways:
        out.append(f'<way id="{wid}" version="1">')
        out += [f'<nd ref="{r}"/>' for r in refs]
        out += [f'<tag k="{k}" v="{v}"/>' for k, v in tags.items()]
        out.append("</way>")
    out.append("</osm>")
    return "\n".join(out) + "\n"


@pytest.fixture()
def osm_file(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.osm"
    p.write_text(osm_xml(), encoding="utf-8")
    return p


def test_osm_build_keeps_walkable_ways_only(osm_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "tiny.graphml"
    rep = build_map(osm_file, out, build_command="navpdr map build tiny.osm -o tiny.graphml")
    assert (rep.ways_total, rep.ways_walkable) == (8, 4)
    # dropped: the unconnected sidewalk 4-5 and footway 20-21
    assert (rep.dropped_components, rep.dropped_nodes, rep.dropped_edges) == (2, 4, 2)
    g = ox.load_graphml(out)
    way_ids = {int(d["osmid"]) for _, _, d in g.edges(data=True)}
    assert way_ids == {100, 102}  # no building, motorway, private service or cycleway
    assert g.graph["attribution"] == OSM_ATTRIBUTION
    assert g.graph["build_command"] == "navpdr map build tiny.osm -o tiny.graphml"
    assert g.graph["source"] == "tiny.osm"


def test_osm_build_bidirectional_simplified_with_bearings(tmp_path: Path) -> None:
    ways = [*OSM_WAYS, (108, [5, 3], {"highway": "footway"})]  # connect the sidewalk at its north end
    p = tmp_path / "t.osm"
    p.write_text(osm_xml(ways))
    g, rep = build_graph(p)
    assert rep.components == 2 and rep.dropped_components == 1
    # 5 is a degree-2 node inside the merged sidewalk 4-5-3; 3 stays a node: the name and highway change there
    assert set(g.nodes) == {1, 2, 3, 4, 6}
    for u, v, d in g.edges(data=True):
        assert g.has_edge(v, u)  # oneway=yes ignored for walking
        assert d["length"] > 0 and 0 <= d["bearing"] < 360
    names = {d.get("name") for _, _, d in g.edges(data=True)}
    assert names == {"烏丸通", None}
    net = WalkNetwork.from_graph(g, frame=FRAME)
    assert net.n_edges == 4  # 1-2, 2-3, 2-6, 4-(5)-3
    lab = dict(zip(net.edge_osmid.tolist(), net.edge_label, strict=True))
    assert lab[100] == "烏丸通"
    assert lab[102] == "footway 102"
    assert lab[101] == "sidewalk of 烏丸通"  # merged 101+108: 160 m alongside, 22 m diagonal
    np.testing.assert_allclose(net.edge_length_m.sum(), 100 + 100 + 80 + 160 + np.hypot(8, 20), atol=0.01)


@pytest.mark.parametrize("opener", [gzip.open, bz2.open])
def test_compressed_osm(tmp_path: Path, opener: object) -> None:
    suffix = ".osm.gz" if opener is gzip.open else ".osm.bz2"
    p = tmp_path / f"tiny{suffix}"
    with opener(p, "wt", encoding="utf-8") as fh:  # type: ignore[operator]
        fh.write(osm_xml())
    _, rep = build_graph(p)
    assert (rep.nodes, rep.edges, rep.ways_walkable) == (4, 3, 4)  # street 1-2-3 split at 2, footway 2-6


def test_bounds_clip_and_areas(tmp_path: Path) -> None:
    p = tmp_path / "b.osm"
    p.write_text(osm_xml(bounds=True))
    g, rep = build_graph(p)
    assert set(g.nodes) == {1, 2}  # the <bounds> box is 10 m wide around the street's south half
    assert any("<bounds>" in n for n in rep.notes)
    g2, _ = build_graph(p, clip_to_bounds=False)
    assert set(g2.nodes) == {1, 2, 3, 6}
    lat, lon = FRAME.to_latlon(0.0, 180.0)
    g3, rep3 = build_graph(p, Area(around=(float(lat), float(lon), 100.0)))
    assert set(g3.nodes) == {2, 3} and "around" in rep3.area  # an explicit area replaces the bounds
    s, w = FRAME.to_latlon(-5.0, 90.0)
    n, e = FRAME.to_latlon(5.0, 210.0)
    g4, _ = build_graph(p, Area(bbox=(float(s), float(w), float(n), float(e))))
    assert set(g4.nodes) == {2, 3}


def test_empty_area_and_bad_areas(osm_file: Path) -> None:
    with pytest.raises(MapError, match="contains no walkable edges"):
        build_graph(osm_file, Area(bbox=(10.0, 10.0, 10.1, 10.1)))
    with pytest.raises(MapError, match="contains no walkable edges; the source covers"):
        build_graph(osm_file, Area(around=(0.0, 0.0, 100.0)))  # a point far outside the map
    with pytest.raises(ConfigError):
        Area(bbox=(35.1, 136.0, 35.0, 136.1))
    with pytest.raises(ConfigError):
        Area(around=(35.0, 136.0, -5.0))
    with pytest.raises(ConfigError):
        Area(bbox=(35.0, 136.0, 35.1, 136.1), around=(35.0, 136.0, 5.0))


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("missing.osm", None, "not found"),
        ("empty.osm", "", "empty"),
        ("broken.osm", '<?xml version="1.0"?><osm version="0.6"><node id="1" lat="35" lon=', "not valid OSM XML"),
        ("other.osm", '<?xml version="1.0"?><kml><node id="1" lat="35" lon="136"/></kml>', "not OpenStreetMap XML"),
        ("houses.osm", osm_xml([OSM_WAYS[3]]), "no walkable highway"),
        ("roads.txt", "x", "unknown map source type"),
        ("bad.geojson", "{not json", "cannot read line file"),
    ],
)
def test_bad_sources(tmp_path: Path, name: str, content: str | None, match: str) -> None:
    p = tmp_path / name
    if content is not None:
        p.write_text(content)
    with pytest.raises(MapError, match=match) as err:
        build_graph(p)
    assert "\n" not in str(err.value)


def _geojson(lines: list[list[tuple[float, float]]], crs: str, names: list[str | None] | None = None) -> str:
    feats = [
        {
            "type": "Feature",
            "properties": {"name": (names or [None] * len(lines))[i]},
            "geometry": {"type": "LineString", "coordinates": [list(p) for p in line]},
        }
        for i, line in enumerate(lines)
    ]
    return json.dumps(
        {"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": crs}}, "features": feats}
    )


def test_lines_graph_t_junction_snap_and_shared_vertex(tmp_path: Path) -> None:
    # UTM 32N lines: a corridor A (0,0)-(20,0)-(40,0); B from (20, 10) down to 0.3 m above A's vertex at 20;
    # C from (30, 10) to 0.2 m above the middle of A's second segment (no vertex there: a T-junction);
    # D crosses A exactly at A's vertex (40, 0) from (40, -10) to (40, 10)
    x0, y0 = 566500.0, 5932800.0
    pts = [
        [(x0, y0), (x0 + 20, y0), (x0 + 40, y0)],
        [(x0 + 20, y0 + 10), (x0 + 20, y0 + 0.3)],
        [(x0 + 30, y0 + 10), (x0 + 30, y0 + 0.2)],
        [(x0 + 40, y0 - 10), (x0 + 40, y0), (x0 + 40, y0 + 10)],
    ]
    p = tmp_path / "route.geojson"
    p.write_text(_geojson(pts, "urn:ogc:def:crs:EPSG::32632", ["Corridor", None, None, None]))
    g, rep = build_graph(p)
    assert rep.components == 1 and rep.dropped_components == 0
    net = WalkNetwork.from_graph(g)
    # nodes: A ends, B top, C top, D ends, junctions at A@20, A@30 (inserted), A@40
    assert net.n_nodes == 8 and net.n_edges == 7
    # B's end joins A's vertex (B becomes 10 m); A bends 0.2 m through C's end; UTM distances are scaled by k
    from pyproj import Proj

    lat_c, lon_c = net.to_latlon(np.zeros((1, 2)))
    k = Proj("EPSG:32632").get_factors(lon_c[0], lat_c[0]).meridional_scale
    np.testing.assert_allclose(net.edge_length_m.sum(), (2 * np.hypot(10, 0.2) + 20 + 10 + 9.8 + 20) / k, atol=0.005)
    assert sorted(set(net.edge_label)) == ["Corridor", "line 2", "line 3", "line 4"]
    lat, lon = net.to_latlon(net.node_xy)
    assert 53.5 < lat.min() < lat.max() < 53.6 and 9.9 < lon.min() < lon.max() < 10.1  # Hamburg
    # the same file with its CRS mislabelled as CRS84: refused with a hint, fixed by --crs
    bad = tmp_path / "mislabelled.geojson"
    bad.write_text(_geojson(pts, "urn:ogc:def:crs:OGC:1.3:CRS84"))
    with pytest.raises(MapError, match="pass the real one with --crs"):
        build_graph(bad)
    g2, _ = build_graph(bad, crs="EPSG:32632")
    assert WalkNetwork.from_graph(g2).n_edges == 7
    with pytest.raises(ConfigError):
        build_graph(bad, crs="EPSG:99999999")
    osm = tmp_path / "x.osm"
    osm.write_text(osm_xml())
    with pytest.raises(ConfigError, match="line files only"):
        build_graph(osm, crs="EPSG:4326")


def test_lines_without_snap_stay_apart(tmp_path: Path) -> None:
    x0, y0 = 566500.0, 5932800.0
    pts = [[(x0, y0), (x0 + 40, y0)], [(x0 + 20, y0 + 10), (x0 + 20, y0 + 0.3)]]
    p = tmp_path / "r.geojson"
    p.write_text(_geojson(pts, "EPSG:32632"))
    _, rep = build_graph(p, snap_m=0.1)
    assert rep.components == 2 and rep.dropped_nodes == 2
    _, rep2 = build_graph(p, snap_m=0.5)
    assert rep2.components == 1


# ---------------------------------------------------------------------------------------- real data
def _counts(path: Path) -> tuple[int, int, float]:
    net = WalkNetwork.load(path)
    return net.n_nodes, net.n_edges, round(float(net.edge_length_m.sum()), 1)


@pytest.mark.parametrize(
    ("shipped", "src", "extra"),
    [
        ("kyoto-station.graphml", "osm/kyoto-station.osm", {}),
        ("kusatsu.graphml", "osm/kusatsu-roads.shp", {"attribution": OSM_ATTRIBUTION}),
    ],
)
def test_shipped_maps_rebuild_reproducibly(
    shared_data: Path, tmp_path: Path, shipped: str, src: str, extra: dict[str, str]
) -> None:
    committed = ROOT / "maps" / shipped
    g = ox.load_graphml(committed)
    assert g.graph["attribution"] == OSM_ATTRIBUTION
    assert g.graph["build_command"].startswith(f"navpdr map build ../shared/data/{src} -o maps/{shipped}")
    out = tmp_path / shipped
    build_map(shared_data / src, out, build_command=g.graph["build_command"], **extra)  # type: ignore[arg-type]
    assert _counts(out) == _counts(committed)
    if g.graph.get("created_with") in (None, f"OSMnx {ox.__version__}"):
        # line for line with the osmnx that built it; floats may differ in the last digit with another
        # numpy/shapely (1e-12 relative), nothing else may
        _assert_same_text(out.read_text(encoding="utf-8"), committed.read_text(encoding="utf-8"))


_NUMBER = re.compile(r"-?\d+\.\d+(?:[eE][-+]?\d+)?")


def _assert_same_text(got: str, want: str) -> None:
    """``got`` equals ``want`` line for line, except decimal numbers, which must agree to 1e-12 relative."""
    a, b = got.splitlines(), want.splitlines()
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        if x == y:
            continue
        assert _NUMBER.sub("#", x) == _NUMBER.sub("#", y), f"line {i + 1}: {x!r} != {y!r}"
        for u, v in zip(_NUMBER.findall(x), _NUMBER.findall(y), strict=True):
            assert float(u) == pytest.approx(float(v), rel=1e-12), f"line {i + 1}: {u} != {v}"


def test_shipped_maps_load_with_osmnx() -> None:
    for name in ("kyoto-station", "kusatsu", "hieizan"):
        p = ROOT / "maps" / f"{name}.graphml"
        g = ox.load_graphml(p)
        assert nx.is_weakly_connected(g)
        assert p.stat().st_size < 5_000_000
        assert all("length" in d and ("bearing" in d or u == v) for u, v, d in g.edges(data=True))  # loops: none


def test_kusatsu_labels_are_stable_line_ids() -> None:
    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    assert all(n is None for n in net.edge_name)
    assert all(lab.startswith("line ") for lab in net.edge_label)
    assert net.edge_osmid.min() >= 1


def test_route4og_builds_connected_in_the_right_place(shared_data: Path) -> None:
    """The IPIN21 4th-floor routing graph: connected, and the per-step ground truth lies on it."""
    ipin = shared_data / "walks" / "ipin21"
    g, rep = build_graph(ipin / "MapMaterial" / "Route4OG.geojson")
    assert rep.components == 1
    net = WalkNetwork.from_graph(g)
    gt = np.loadtxt(ipin / "GroundTruthEight.csv")  # t_ms, E, N, height (UTM 32N)
    from pyproj import Transformer

    lon, lat = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(gt[:, 1], gt[:, 2])
    _, dist = net.nearest_edges(net.from_latlon(lat, lon))
    assert np.median(dist) < 0.3 and np.percentile(dist, 95) < 1.0 and dist.max() < 1.5
    # its sibling files carry the wrong CRS label (CRS84 on UTM coordinates): refused, fixed by --crs
    with pytest.raises(MapError, match="--crs"):
        build_graph(ipin / "MapMaterial" / "Route1OG.geojson")
    g1, _ = build_graph(ipin / "MapMaterial" / "Route1OG.geojson", crs="EPSG:32632")
    assert abs(WalkNetwork.from_graph(g1).bbox_latlon[0] - net.bbox_latlon[0]) < 0.001
