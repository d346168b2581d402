"""Build walk graphs (osmnx graphml, WGS-84) from OSM XML, line shapefiles or GeoJSON lines, or online.

OSM XML (``.osm``, ``.osm.gz``, ``.osm.bz2``) is first filtered to the walkable ``highway=*`` ways (osmnx's
"walk" network rules, :func:`is_walkable`) and the nodes they use; only that reaches
``osmnx.graph_from_xml`` (which would otherwise turn buildings and landuse outlines into edges). Line files
become a graph with a node at every vertex, vertices closer than ``snap_m`` metres merged (so lines whose
ends meet, or cross at a shared vertex, connect), then osmnx-simplified like OSM.

Every build: optional bbox / around-point truncation, osmnx simplification (nodes where the name or
highway type changes are kept), the largest connected component
(what was dropped is reported), ``oneway`` ignored (every edge both ways), ``length`` (metres) and
``bearing`` (degrees) on every edge, and graph attributes ``attribution`` / ``build_command`` / ``source``.
"""

from __future__ import annotations

import bz2
import contextlib
import gzip
import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import networkx as nx
import numpy as np
import numpy.typing as npt

from navpdr._io import atomic_path, require_file
from navpdr.errors import ConfigError, DownloadError, MapError
from navpdr.geo import LocalFrame, haversine_m

OSM_ATTRIBUTION = "© OpenStreetMap contributors, ODbL 1.0"

#: Way tags kept on edges (besides osmid and the geometry).
KEEP_WAY_TAGS: tuple[str, ...] = (
    "name",
    "highway",
    "footway",
    "service",
    "access",
    "oneway",
    "ref",
    "bridge",
    "tunnel",
    "layer",
)

# osmnx's "walk" network: way["highway"] and none of these (Overpass `!~` = absent or no regex match).
_WALK_EXCLUDE: tuple[tuple[str, str], ...] = (
    ("area", "yes"),
    ("access", "private"),
    (
        "highway",
        "abandoned|bus_guideway|construction|cycleway|motor|no|planned|platform|proposed|raceway|razed|"
        "rest_area|services",
    ),
    ("foot", "no"),
    ("service", "private"),
    ("sidewalk", "separate"),
    ("sidewalk:both", "separate"),
    ("sidewalk:left", "separate"),
    ("sidewalk:right", "separate"),
)
_WALK_EXCLUDE_RE = tuple((k, re.compile(v)) for k, v in _WALK_EXCLUDE)

LINE_SUFFIXES = (".shp", ".geojson", ".json", ".gpkg")
OSM_SUFFIXES = (".osm", ".osm.gz", ".osm.bz2", ".xml")


def is_walkable(tags: Mapping[str, str]) -> bool:
    """True when an OSM way with ``tags`` belongs to osmnx's walk network (highway=*, not private, not
    motorway/cycleway/construction..., not foot=no, not a road whose sidewalks are mapped separately)."""
    if "highway" not in tags:
        return False
    return not any(k in tags and rx.search(tags[k]) for k, rx in _WALK_EXCLUDE_RE)


@dataclass(frozen=True)
class Area:
    """An optional truncation: a bbox (south, west, north, east degrees) or a circle (lat, lon, radius_m)."""

    bbox: tuple[float, float, float, float] | None = None
    around: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.bbox is not None and self.around is not None:
            raise ConfigError("give either --bbox or --around/--radius, not both")
        if self.bbox is not None:
            s, w, n, e = self.bbox
            if not all(math.isfinite(v) for v in self.bbox):
                raise ConfigError(f"bbox {self.bbox} contains a non-number")
            if not (-90 <= s < n <= 90 and -180 <= w < e <= 180):
                raise ConfigError(
                    f"bbox {s},{w},{n},{e} is not south,west,north,east with south < north and west < east (degrees)"
                )
        if self.around is not None:
            lat, lon, r = self.around
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise ConfigError(f"--around {lat},{lon} is not a latitude,longitude in degrees")
            if not (r > 0 and math.isfinite(r)):
                raise ConfigError(f"--radius must be a positive number of metres, got {r}")

    def mask(self, lat: npt.NDArray[np.float64], lon: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Bool per node: inside the area."""
        if self.bbox is not None:
            s, w, n, e = self.bbox
            return np.asarray((lat >= s) & (lat <= n) & (lon >= w) & (lon <= e))
        if self.around is not None:
            la, lo, r = self.around
            return np.asarray(haversine_m(lat, lon, la, lo) <= r)
        return np.ones(lat.shape, dtype=bool)

    def describe(self) -> str:
        """Human-readable form for messages."""
        if self.bbox is not None:
            return "bbox {:.6f},{:.6f},{:.6f},{:.6f}".format(*self.bbox)
        if self.around is not None:
            return f"{self.around[2]:.0f} m around {self.around[0]:.6f},{self.around[1]:.6f}"
        return "whole source"


@dataclass
class BuildReport:
    """What a build did: counts (undirected edges), components, what was dropped."""

    source: str
    output: str | None
    kind: str  # "osm" | "lines" | "download"
    ways_total: int = 0
    ways_walkable: int = 0
    nodes: int = 0
    edges: int = 0
    length_km: float = 0.0
    components: int = 0
    dropped_components: int = 0
    dropped_nodes: int = 0
    dropped_edges: int = 0
    area: str = "whole source"
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


# ----------------------------------------------------------------------------------------------- OSM XML
def _open_text(path: Path) -> IO[bytes]:
    name = path.name.lower()
    if name.endswith(".gz"):
        return gzip.open(path, "rb")  # type: ignore[return-value]
    if name.endswith(".bz2"):
        return bz2.open(path, "rb")
    return open(path, "rb")


def _iter_osm(path: Path) -> Iterator[ET.Element]:
    """Yield complete top-level bounds/node/way elements of an OSM XML file (streaming, memory freed as we go)."""
    with _open_text(path) as fh:
        try:
            depth = 0
            root_tag: str | None = None
            for event, elem in ET.iterparse(fh, events=("start", "end")):
                if event == "start":
                    depth += 1
                    if depth == 1:
                        root_tag = elem.tag
                    continue
                depth -= 1
                if depth == 1 and elem.tag in ("bounds", "node", "way"):
                    yield elem
                    elem.clear()
            if root_tag != "osm":
                raise MapError(f"{path} is XML but not OpenStreetMap XML (root <{root_tag}>, expected <osm>)")
        except ET.ParseError as exc:
            raise MapError(f"{path} is not valid OSM XML ({exc}); export it again from OpenStreetMap") from None
        except (OSError, EOFError, zlib.error, ValueError) as exc:
            raise MapError(
                f"cannot read {path}: {exc or type(exc).__name__}; the compressed file is corrupt or truncated"
                if path.name.lower().endswith((".gz", ".bz2"))
                else f"cannot read {path}: {exc or type(exc).__name__}"
            ) from None


@dataclass(frozen=True)
class FilteredOsm:
    """What :func:`filter_osm_xml` kept: ``ways`` in the source, ``walkable`` ways written, and the export's
    ``<bounds>`` as (S, W, N, E) in WGS-84 degrees, or None when it has none (or they are not numbers)."""

    ways: int
    walkable: int
    bounds: tuple[float, float, float, float] | None


def filter_osm_xml(src: Path, dst: IO[bytes]) -> FilteredOsm:
    """Write to ``dst`` an OSM XML holding only the walkable ways of ``src`` and their nodes; what it kept
    (:class:`FilteredOsm`)."""
    nodes: dict[str, tuple[str, str, list[tuple[str, str]]]] = {}
    ways: list[tuple[str, list[str], dict[str, str]]] = []
    n_ways = 0
    bounds: tuple[float, float, float, float] | None = None
    for elem in _iter_osm(src):
        if elem.tag == "bounds":
            try:
                bounds = tuple(float(elem.get(k, "nan")) for k in ("minlat", "minlon", "maxlat", "maxlon"))  # type: ignore[assignment]
            except ValueError:
                bounds = None
            if bounds is not None and not all(math.isfinite(v) for v in bounds):
                bounds = None
        elif elem.tag == "node":
            nid, lat, lon = elem.get("id"), elem.get("lat"), elem.get("lon")
            if nid is None or lat is None or lon is None:
                continue
            tags = [(t.get("k", ""), t.get("v", "")) for t in elem.iter("tag")]
            nodes[nid] = (lat, lon, [kv for kv in tags if kv[0] in ("highway", "junction", "railway", "ref")])
        else:
            n_ways += 1
            tags_d = {t.get("k", ""): t.get("v", "") for t in elem.iter("tag")}
            if not is_walkable(tags_d):
                continue
            refs = [r for r in (nd.get("ref") for nd in elem.iter("nd")) if r is not None and r in nodes]
            if len(refs) < 2:
                continue
            wid = elem.get("id")
            if wid is None:
                continue
            ways.append((wid, refs, tags_d))
    used = sorted({r for _, refs, _ in ways for r in refs}, key=int)
    root = ET.Element("osm", version="0.6", generator="navpdr walk filter")
    for nid in used:
        lat, lon, ntags = nodes[nid]
        el = ET.SubElement(root, "node", id=nid, lat=lat, lon=lon, version="1")
        for k, v in ntags:
            ET.SubElement(el, "tag", k=k, v=v)
    for wid, refs, tags_d in ways:
        el = ET.SubElement(root, "way", id=wid, version="1")
        for r in refs:
            ET.SubElement(el, "nd", ref=r)
        for k, v in tags_d.items():
            ET.SubElement(el, "tag", k=k, v=v)
    ET.ElementTree(root).write(dst, encoding="utf-8", xml_declaration=True)
    return FilteredOsm(n_ways, len(ways), bounds)


@contextlib.contextmanager
def _osmnx_way_tags() -> Iterator[None]:
    import osmnx as ox

    old = ox.settings.useful_tags_way
    ox.settings.useful_tags_way = list(KEEP_WAY_TAGS)
    try:
        yield
    finally:
        ox.settings.useful_tags_way = old


def graph_from_osm_xml(
    path: Path,
) -> tuple[nx.MultiDiGraph, int, int, tuple[float, float, float, float] | None]:
    """Unsimplified, bidirectional osmnx graph of the walkable ways in an OSM XML file.

    Returns (graph, ways in the file, walkable ways, the export's <bounds> (S, W, N, E) or None)."""
    import osmnx as ox

    fd, tmp = tempfile.mkstemp(suffix=".osm", prefix="navpdr-walk-")
    try:
        with os.fdopen(fd, "wb") as fh:
            kept = filter_osm_xml(path, fh)
        n_ways, n_walk, bounds = kept.ways, kept.walkable, kept.bounds
        if n_walk == 0:
            raise MapError(
                f"{path} has no walkable highway=* ways ({n_ways} ways in all); "
                "give an OSM export that contains streets or footpaths"
            )
        with _osmnx_way_tags():
            g = ox.graph_from_xml(tmp, bidirectional=True, simplify=False, retain_all=True)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return g, n_ways, n_walk, bounds


# ----------------------------------------------------------------------------------------------- line files
def _read_lines(path: Path, crs: str | None) -> tuple[list[npt.NDArray[np.float64]], list[dict[str, Any]]]:
    """Lines of a shapefile / GeoJSON as lon/lat coordinate arrays plus their attribute dicts."""
    import geopandas as gpd
    import shapely
    from pyproj import CRS

    try:
        gdf = gpd.read_file(path)
    except Exception as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MapError(f"cannot read line file {path}: {msg[:160]}") from None
    if crs is not None:
        try:
            target = CRS.from_user_input(crs)
        except Exception:
            raise ConfigError(f"--crs {crs!r} is not a CRS pyproj knows (use e.g. EPSG:32632)") from None
        gdf = gdf.set_crs(target, allow_override=True)
    if gdf.crs is None:
        raise MapError(f"{path} has no CRS; pass --crs (e.g. EPSG:4326 or EPSG:32632)")
    gdf = gdf[gdf.geometry.notna() & ~gdf.geometry.is_empty]
    gdf = gdf[gdf.geometry.geom_type.isin(["LineString", "MultiLineString"])]
    if len(gdf) == 0:
        raise MapError(f"{path} contains no LineString features to build a walk graph from")
    if gdf.crs.is_geographic:
        b = gdf.total_bounds
        if np.abs(b[[1, 3]]).max() > 90 or np.abs(b[[0, 2]]).max() > 180:
            raise MapError(
                f"{path} says its CRS is {gdf.crs.to_string()} (degrees) but its coordinates reach "
                f"{b[0]:.0f}, {b[1]:.0f}: they are projected; pass the real one with --crs (e.g. EPSG:32632)"
            )
    gdf = gdf.to_crs("EPSG:4326").explode(index_parts=False)
    attrs_cols = [c for c in gdf.columns if c != gdf.geometry.name]
    lines: list[npt.NDArray[np.float64]] = []
    attrs: list[dict[str, Any]] = []
    for row_no, (geom, rec) in enumerate(zip(gdf.geometry.values, gdf[attrs_cols].to_dict("records"), strict=True)):
        c = np.asarray(shapely.get_coordinates(geom), dtype=float)
        if len(c) < 2:
            continue
        a = {k: v for k, v in rec.items() if v is not None and not (isinstance(v, float) and math.isnan(v))}
        a["_row"] = row_no
        lines.append(c)
        attrs.append(a)
    return lines, attrs


@dataclass(frozen=True)
class _Vertices:
    """Every vertex of the lines, in file order: ``coords`` (V, 2) lon/lat degrees, ``line_of`` (V,) the line
    each belongs to, ``cluster`` (V,) the node it is part of (an arbitrary id per node)."""

    coords: npt.NDArray[np.float64]
    line_of: npt.NDArray[np.int64]
    cluster: npt.NDArray[np.int64]


def graph_from_lines(
    lines: Sequence[npt.NDArray[np.float64]], attrs: Sequence[Mapping[str, Any]], snap_m: float = 0.5
) -> nx.MultiDiGraph:
    """Unsimplified bidirectional osmnx-style graph from lon/lat polylines.

    Every vertex becomes a node; identical vertices (shared by lines) are one node. Each line end is also
    joined to every vertex within ``snap_m`` metres, and a line end still dangling after that to the
    nearest segment of another line within ``snap_m`` (a vertex is inserted there: a T-junction). Node
    ids are 1, 2, ... in the order vertices first appear (stable for a given file); edges carry
    ``line_id`` (1 + the feature's row), ``name``/``highway`` when the file has such columns, and
    ``length`` in metres."""
    if not lines:
        raise MapError("no lines to build a walk graph from")
    coords = np.vstack(lines)
    line_of = np.repeat(np.arange(len(lines)), [len(c) for c in lines])
    lat0 = float((coords[:, 1].min() + coords[:, 1].max()) / 2)
    lon0 = float((coords[:, 0].min() + coords[:, 0].max()) / 2)
    e, n = LocalFrame(lat0, lon0).to_enu(coords[:, 1], coords[:, 0])
    xy = np.column_stack([e, n])
    is_end = np.r_[True, line_of[1:] != line_of[:-1]] | np.r_[line_of[1:] != line_of[:-1], True]
    ends = np.flatnonzero(is_end)
    cluster = _snapped_ends(coords, xy, ends, snap_m)
    v = _Vertices(coords, line_of, cluster)
    if snap_m > 0:
        v = _t_junctions(v, xy, ends, snap_m)
    return _graph_of_vertices(v, attrs)


def _snapped_ends(
    coords: npt.NDArray[np.float64], xy: npt.NDArray[np.float64], ends: npt.NDArray[np.int64], snap_m: float
) -> npt.NDArray[np.int64]:
    """Per vertex its node: identical coordinates are one node, and each line end (indices ``ends``) is one
    node with every vertex within ``snap_m`` metres of it (``xy`` (V, 2) local east/north metres)."""
    from scipy.cluster.hierarchy import DisjointSet
    from scipy.spatial import cKDTree

    # exact duplicates are one node
    _, inv = np.unique(np.round(coords * 1e9).astype(np.int64), axis=0, return_inverse=True)
    cluster = inv.ravel()
    ds = DisjointSet(range(int(cluster.max()) + 1))
    tree = cKDTree(xy)
    if snap_m > 0:
        for a, near in zip(ends.tolist(), tree.query_ball_point(xy[ends], r=snap_m), strict=True):
            for b in near:
                ds.merge(int(cluster[a]), int(cluster[b]))
    return np.array([ds[int(c)] for c in cluster])


def _t_junctions(v: _Vertices, xy: npt.NDArray[np.float64], ends: npt.NDArray[np.int64], snap_m: float) -> _Vertices:
    """The vertices with each line end whose node touches only one segment inserted, as a vertex of its node,
    into the nearest segment of another node within ``snap_m`` metres (a T-junction); ``xy`` (V, 2) the
    vertices' local metres, ``ends`` the line ends' indices."""
    import shapely

    coords, line_of, cluster = v.coords, v.line_of, v.cluster
    seg_a = np.flatnonzero(line_of[1:] == line_of[:-1])  # segment = vertex a -> a + 1
    if not len(seg_a):
        return v
    seg_cl = np.r_[cluster[seg_a], cluster[seg_a + 1]]
    cl_ids, cl_deg = np.unique(seg_cl, return_counts=True)
    deg = dict(zip(cl_ids.tolist(), cl_deg.tolist(), strict=True))
    dangling = np.array([a for a in ends.tolist() if deg.get(int(cluster[a]), 0) == 1], dtype=np.int64)
    if not len(dangling):
        return v
    segs = shapely.linestrings(np.stack([xy[seg_a], xy[seg_a + 1]], axis=1))
    pts = shapely.points(xy[dangling])
    pi, si = shapely.STRtree(segs).query(pts, predicate="dwithin", distance=snap_m)
    own = (cluster[seg_a[si]] == cluster[dangling[pi]]) | (cluster[seg_a[si] + 1] == cluster[dangling[pi]])
    pi, si = pi[~own], si[~own]
    if not len(pi):
        return v
    dist = shapely.distance(pts[pi], segs[si])
    order = np.lexsort((si, dist, pi))
    pi, si = pi[order], si[order]
    _, first = np.unique(pi, return_index=True)
    pi, si = pi[first], si[first]
    t = shapely.line_locate_point(segs[si], pts[pi], normalized=True)
    inner = (t > 1e-9) & (t < 1 - 1e-9)
    pi, si, t = pi[inner], si[inner], t[inner]
    # insert each dangling end's exact coordinate into its segment, as a vertex of its node
    key = np.r_[np.arange(len(coords), dtype=float), seg_a[si] + np.clip(t, 1e-6, 1 - 1e-6)]
    order2 = np.argsort(key, kind="stable")
    return _Vertices(
        np.vstack([coords, coords[dangling[pi]]])[order2],
        np.r_[line_of, line_of[seg_a[si]]][order2],
        np.r_[cluster, cluster[dangling[pi]]][order2],
    )


def _graph_of_vertices(v: _Vertices, attrs: Sequence[Mapping[str, Any]]) -> nx.MultiDiGraph:
    """The graph of the vertices' nodes (ids 1..N by first appearance, at their first vertex) and of every
    segment of a line between two nodes (both directions; one per line and node pair)."""
    coords, line_of = v.coords, v.line_of
    # renumber clusters by first appearance -> stable node ids 1..N
    _, first_idx, cinv = np.unique(v.cluster, return_index=True, return_inverse=True)
    rank = np.empty(len(first_idx), dtype=np.int64)
    rank[np.argsort(first_idx, kind="stable")] = np.arange(len(first_idx))
    node_of = rank[cinv.ravel()] + 1
    node_pos = coords[np.sort(first_idx)]  # position of node k+1 = first vertex of its cluster

    g = nx.MultiDiGraph(crs="epsg:4326")
    for k, (lon, lat) in enumerate(node_pos):
        g.add_node(k + 1, x=float(lon), y=float(lat))
    same_line = line_of[1:] == line_of[:-1]
    a_idx = np.flatnonzero(same_line)
    u, w = node_of[a_idx], node_of[a_idx + 1]
    seg_len = haversine_m(node_pos[u - 1, 1], node_pos[u - 1, 0], node_pos[w - 1, 1], node_pos[w - 1, 0])
    for uu, vv, li, ln in zip(u.tolist(), w.tolist(), line_of[a_idx].tolist(), seg_len.tolist(), strict=True):
        if uu == vv:
            continue
        src = attrs[li]
        d: dict[str, Any] = {"line_id": int(src.get("_row", li)) + 1, "length": float(ln)}
        for key in ("name", "highway"):
            if key in src and str(src[key]) != "":
                d[key] = str(src[key])
        if g.has_edge(uu, vv) and any(dd.get("line_id") == d["line_id"] for dd in g[uu][vv].values()):
            continue
        g.add_edge(uu, vv, **d)
        g.add_edge(vv, uu, **d)
    g.remove_nodes_from([k for k in list(g.nodes) if g.degree(k) == 0])
    if g.number_of_edges() == 0:
        raise MapError("the lines collapse to no edges (all shorter than the snap tolerance)")
    return g


# ----------------------------------------------------------------------------------------------- finishing
def _truncate(g: nx.MultiDiGraph, area: Area) -> nx.MultiDiGraph:
    if area.bbox is None and area.around is None:
        return g
    nodes = list(g.nodes)
    lat = np.array([g.nodes[k]["y"] for k in nodes], dtype=float)
    lon = np.array([g.nodes[k]["x"] for k in nodes], dtype=float)
    inside = area.mask(lat, lon)
    sub = g.subgraph([k for k, m in zip(nodes, inside, strict=True) if m]).copy()
    sub.remove_nodes_from([k for k in list(sub.nodes) if sub.degree(k) == 0])
    if sub.number_of_edges() == 0:
        s, n = lat.min(), lat.max()
        w, e = lon.min(), lon.max()
        raise MapError(
            f"{area.describe()} contains no walkable edges; the source covers {s:.5f}..{n:.5f} N, {w:.5f}..{e:.5f} E"
        )
    return sub


def _undirected_count(g: nx.MultiDiGraph) -> int:
    """Undirected edges as :class:`WalkNetwork` counts them (u -> v and v -> u of one way are one edge)."""
    from navpdr.network.walknetwork import WalkNetwork

    return WalkNetwork.from_graph(g).n_edges if g.number_of_edges() else 0


def finish_graph(g: nx.MultiDiGraph, report: BuildReport, area: Area, *, simplify: bool = True) -> nx.MultiDiGraph:
    """Truncate, simplify, keep the largest component, add bearings; fills ``report``."""
    import osmnx as ox

    g = _truncate(g, area)
    report.area = area.describe()
    if simplify and not g.graph.get("simplified", False):
        # a node where the street name or highway type changes stays a node (labels and turns need it)
        g = ox.simplify_graph(g, edge_attrs_differ=["name", "highway"])
    comps = sorted(nx.weakly_connected_components(g), key=len, reverse=True)
    report.components = len(comps)
    if len(comps) > 1:
        before_n, before_e = g.number_of_nodes(), _undirected_count(g)
        g = g.subgraph(comps[0]).copy()
        report.dropped_components = len(comps) - 1
        report.dropped_nodes = before_n - g.number_of_nodes()
        report.dropped_edges = before_e - _undirected_count(g)
        report.notes.append(
            f"dropped {report.dropped_components} smaller components ({report.dropped_nodes} nodes, "
            f"{report.dropped_edges} edges) to keep the largest connected one"
        )
    g = ox.add_edge_bearings(g)
    for _, _, d in g.edges(data=True):
        d.pop("reversed", None)  # direction flags are meaningless on a bidirectional walk graph
        for k, v in d.items():
            if isinstance(v, list):  # osmnx merges differing values into lists in set order: make it stable
                d[k] = sorted(v, key=lambda x: (str(type(x)), x))
    g.graph.pop("created_date", None)
    from navpdr.network.walknetwork import WalkNetwork

    net = WalkNetwork.from_graph(g)
    report.nodes = net.n_nodes
    report.edges = net.n_edges
    report.length_km = round(float(net.edge_length_m.sum()) / 1000.0, 3)
    return g


def save_graph(g: nx.MultiDiGraph, out: str | os.PathLike[str]) -> None:
    """Write ``g`` as graphml atomically (temp file next to ``out``, then renamed; the umask's permissions)."""
    import osmnx as ox

    with atomic_path(out) as tmp:
        ox.save_graphml(g, tmp)


def source_kind(path: Path) -> str:
    """ "osm" or "lines" from the file name."""
    name = path.name.lower()
    if any(name.endswith(s) for s in OSM_SUFFIXES):
        return "osm"
    if any(name.endswith(s) for s in LINE_SUFFIXES):
        return "lines"
    raise MapError(
        f"{path}: unknown map source type; give OSM XML (.osm, .osm.gz, .osm.bz2), a line shapefile (.shp) "
        "or GeoJSON lines (.geojson)"
    )


def build_graph(
    src: str | os.PathLike[str],
    area: Area | None = None,
    *,
    crs: str | None = None,
    snap_m: float = 0.5,
    build_command: str | None = None,
    attribution: str | None = None,
    clip_to_bounds: bool = True,
) -> tuple[nx.MultiDiGraph, BuildReport]:
    """Build a simplified walk graph (osmnx MultiDiGraph, WGS-84) from an OSM XML or line file.

    OSM XML with a ``<bounds>`` element is clipped to it unless ``clip_to_bounds`` is False or an area
    is given. ``attribution`` is stored as the graph's ``attribution`` attribute (default for OSM XML:
    :data:`OSM_ATTRIBUTION`; line files have none unless given, e.g. for OSM-derived shapefiles)."""
    path = require_file(src, "map source", MapError)
    if path.is_dir():
        raise MapError(f"map source {path} is a folder; give an .osm, .shp or .geojson file")
    area = area or Area()
    if not (snap_m >= 0 and math.isfinite(snap_m)):
        raise ConfigError(f"snap tolerance must be >= 0 metres, got {snap_m}")
    kind = source_kind(path)
    report = BuildReport(source=path.name, output=None, kind=kind)
    if kind == "osm":
        if crs is not None:
            raise ConfigError("--crs applies to line files only; OSM XML is always WGS-84")
        g, report.ways_total, report.ways_walkable, bounds = graph_from_osm_xml(path)
        if clip_to_bounds and bounds is not None and area.bbox is None and area.around is None:
            area = Area(bbox=bounds)
            report.notes.append(
                "clipped to the export's <bounds> (ways reach beyond it, but the network there is incomplete)"
            )
    else:
        lines, attrs = _read_lines(path, crs)
        report.ways_total = report.ways_walkable = len(lines)
        g = graph_from_lines(lines, attrs, snap_m=snap_m)
        if not any("name" in a for a in attrs):
            report.notes.append("the source has no street names: edges are labelled by line id")
        if not any("highway" in a for a in attrs):
            report.notes.append("the source has no highway tags: every line is taken as walkable")
    g = finish_graph(g, report, area)
    if attribution is None and kind == "osm":
        attribution = OSM_ATTRIBUTION
    if attribution:
        g.graph["attribution"] = attribution
    g.graph["source"] = path.name
    g.graph["source_kind"] = kind
    if build_command:
        g.graph["build_command"] = build_command
    return g, report


def build_map(
    src: str | os.PathLike[str],
    out: str | os.PathLike[str],
    area: Area | None = None,
    *,
    crs: str | None = None,
    snap_m: float = 0.5,
    build_command: str | None = None,
    attribution: str | None = None,
    clip_to_bounds: bool = True,
) -> BuildReport:
    """Build a walk graph from ``src`` and write it to ``out`` (graphml); returns the report."""
    g, report = build_graph(
        src,
        area,
        crs=crs,
        snap_m=snap_m,
        build_command=build_command,
        attribution=attribution,
        clip_to_bounds=clip_to_bounds,
    )
    save_graph(g, out)
    report.output = str(out)
    return report


# ----------------------------------------------------------------------------------------------- download
def fetch_graph(
    *,
    place: str | None = None,
    point: tuple[float, float] | None = None,
    dist_m: float = 1000.0,
    timeout_s: float = 20.0,
    build_command: str | None = None,
) -> tuple[nx.MultiDiGraph, BuildReport]:
    """Download the walk network for a place name or around a (lat, lon) point (``dist_m`` metres) via
    osmnx / Overpass; :class:`DownloadError` (one line) when offline or the service fails."""
    import osmnx as ox

    if (place is None) == (point is None):
        raise ConfigError("give exactly one of --place or --point")
    if point is not None and not (-90 <= point[0] <= 90 and -180 <= point[1] <= 180):
        raise ConfigError(f"--point {point[0]},{point[1]} is not a latitude,longitude in degrees")
    if not (dist_m > 0 and math.isfinite(dist_m)):
        raise ConfigError(f"--dist must be a positive number of metres, got {dist_m}")
    what = f"place {place!r}" if place is not None else f"{dist_m:.0f} m around {point}"
    old = (ox.settings.requests_timeout, ox.settings.use_cache, ox.settings.overpass_rate_limit)
    ox.settings.requests_timeout = timeout_s
    ox.settings.use_cache = False  # no ./cache folder of HTTP responses in the caller's directory
    ox.settings.overpass_rate_limit = False  # one query: skip the status probe (it sleeps 60 s when offline)
    try:
        with _osmnx_way_tags():
            if place is not None:
                g = ox.graph_from_place(place, network_type="walk", simplify=True, retain_all=True)
            else:
                assert point is not None
                g = ox.graph_from_point(point, dist=dist_m, network_type="walk", simplify=True, retain_all=True)
    except Exception as exc:  # requests / osmnx / geocoder errors: one line
        msg = str(exc).splitlines()[0] if str(exc) else ""
        raise DownloadError(
            f"could not download the walk network for {what} from OpenStreetMap ({type(exc).__name__}: {msg[:140]}); "
            "check the network connection, or build offline from an OSM file with `navpdr map build`"
        ) from None
    finally:
        ox.settings.requests_timeout, ox.settings.use_cache, ox.settings.overpass_rate_limit = old
    report = BuildReport(source=what, output=None, kind="download")
    g = finish_graph(g, report, Area(), simplify=False)
    g.graph["attribution"] = OSM_ATTRIBUTION
    g.graph["source"] = f"OpenStreetMap via osmnx: {what}"
    g.graph["source_kind"] = "osm"
    if build_command:
        g.graph["build_command"] = build_command
    return g, report
