"""``navpdr map build|info|fetch``: build walk graphs offline, summarise them, download them online."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from navpdr._io import check_outputs
from navpdr.cli._common import finite, print_json
from navpdr.cli._progress import progress
from navpdr.cli.app import app
from navpdr.errors import ConfigError
from navpdr.network.build import Area, BuildReport, build_map, fetch_graph, save_graph
from navpdr.network.info import map_info

map_app = typer.Typer(
    name="map",
    help="Walk graphs: build from OSM XML / line files, summarise, download.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
app.add_typer(map_app, name="map")


def _floats(text: str, n: int, what: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != n:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return vals


def _print_report(r: BuildReport) -> None:
    used = f"{r.ways_walkable} of {r.ways_total} ways used; " if r.kind != "download" else "downloaded; "
    print(f"wrote {r.output}: {r.nodes} nodes, {r.edges} edges, {r.length_km:.2f} km ({used}{r.area})")
    for note in r.notes:
        print(f"note: {note}")


@map_app.command("build")
def build_cmd(
    src: Annotated[Path, typer.Argument(help="OSM XML (.osm, .osm.gz, .osm.bz2), a line shapefile or GeoJSON.")],
    out: Annotated[Path, typer.Option("-o", "--output", help="The graphml file to write (atomically).")],
    bbox: Annotated[str | None, typer.Option("--bbox", metavar="S,W,N,E", help="Keep only this box (degrees).")] = None,
    around: Annotated[
        str | None, typer.Option("--around", metavar="LAT,LON", help="Keep only a circle around this point.")
    ] = None,
    radius: Annotated[
        float | None,
        typer.Option("--radius", min=1.0, max=100_000.0, callback=finite, help="Radius of --around, 1..100000 m."),
    ] = None,
    crs: Annotated[
        str | None, typer.Option("--crs", help="CRS of a line file when its own label is wrong, e.g. EPSG:32632.")
    ] = None,
    snap_m: Annotated[
        float,
        typer.Option(
            "--snap-m", min=0.0, max=100.0, callback=finite, help="Line files: join line ends this close, 0..100 m."
        ),
    ] = 0.5,
    attribution: Annotated[
        str | None, typer.Option("--attribution", help="Attribution stored in the graph (OSM XML: OSM's).")
    ] = None,
    no_clip: Annotated[
        bool, typer.Option("--no-clip", help="OSM XML: keep ways beyond the export's <bounds> (clipped by default).")
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the build report as JSON.")] = False,
) -> None:
    """Build a walk graph: walkable ways only, simplified, largest connected component, lengths and bearings."""
    check_outputs(("--output", out), inputs=(src,))
    area = _area(bbox, around, radius)
    cmd = ["navpdr", "map", "build", str(src), "-o", str(out)]
    if bbox is not None:
        cmd += ["--bbox", bbox]
    if around is not None:
        cmd += ["--around", around, "--radius", f"{radius:g}"]
    if crs is not None:
        cmd += ["--crs", crs]
    if snap_m != 0.5:
        cmd += ["--snap-m", f"{snap_m:g}"]
    if attribution is not None:
        cmd += ["--attribution", attribution]
    if no_clip:
        cmd += ["--no-clip"]
    with progress("map build", 1) as step:
        step(f"reading {src.name} and building the walk graph")
        report = build_map(
            src,
            out,
            area,
            crs=crs,
            snap_m=snap_m,
            build_command=shlex.join(cmd),
            attribution=attribution,
            clip_to_bounds=not no_clip,
        )
    if json_out:
        print_json(report.to_json())
    else:
        _print_report(report)


def _area(bbox: str | None, around: str | None, radius: float | None) -> Area:
    if around is not None and radius is None:
        raise ConfigError("--around needs --radius (metres)")
    if radius is not None and around is None:
        raise ConfigError("--radius needs --around LAT,LON")
    b = _floats(bbox, 4, "--bbox") if bbox is not None else None
    a = _floats(around, 2, "--around") if around is not None else None
    return Area(
        bbox=(b[0], b[1], b[2], b[3]) if b else None,
        around=(a[0], a[1], float(radius)) if a and radius is not None else None,
    )


@map_app.command("info")
def info_cmd(
    map_file: Annotated[Path, typer.Argument(metavar="MAP", help="A graphml walk graph.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print a JSON object instead of text.")] = False,
) -> None:
    """Nodes, edges, total length, bounding box, highway-type mix, named share, connected components."""
    info = map_info(map_file)
    if json_out:
        print_json(info.to_json())
        return
    b = info.bbox
    print(f"map          {info.path} ({info.file_mb:.2f} MB)")
    print(f"nodes        {info.nodes}  ({info.intersections} intersections, {info.dead_ends} dead ends)")
    print(f"edges        {info.edges}  ({info.length_km:.2f} km)")
    print(f"bbox         {b['south']:.6f}..{b['north']:.6f} N, {b['west']:.6f}..{b['east']:.6f} E")
    print(f"components   {info.components}  (largest holds {100 * info.largest_component_share:.1f} % of the length)")
    print(
        f"named        {100 * info.named_edge_share:.1f} % of edges, {100 * info.named_length_share:.1f} % of length"
        f"; {info.sidewalk_edges} unnamed edges labelled as sidewalks"
    )
    print("highway      " + ", ".join(f"{k} {v:.2f} km" for k, v in list(info.highway_km.items())[:8]))
    if info.top_streets_km:
        print("streets      " + ", ".join(f"{k} {v:.2f} km" for k, v in list(info.top_streets_km.items())[:6]))
    if info.source:
        print(f"source       {info.source}")
    if info.build_command:
        print(f"built by     {info.build_command}")
    if info.attribution:
        print(f"attribution  {info.attribution}")


@map_app.command("fetch")
def fetch_cmd(
    out: Annotated[Path, typer.Option("-o", "--output", help="The graphml file to write (atomically).")],
    place: Annotated[str | None, typer.Option("--place", help='A place name, e.g. "Kusatsu, Shiga, Japan".')] = None,
    point: Annotated[str | None, typer.Option("--point", metavar="LAT,LON", help="Centre point, degrees.")] = None,
    dist: Annotated[
        float,
        typer.Option("--dist", min=10.0, max=20_000.0, callback=finite, help="Half-size around --point, 10..20000 m."),
    ] = 1000.0,
    timeout_s: Annotated[
        float,
        typer.Option(
            "--timeout", min=1.0, max=600.0, callback=finite, help="Network timeout per request, 1..600 seconds."
        ),
    ] = 20.0,
) -> None:
    """Download the OSM walk network (osmnx, Overpass); needs an internet connection."""
    check_outputs(("--output", out))
    pt = _floats(point, 2, "--point") if point is not None else None
    cmd = ["navpdr", "map", "fetch", "-o", str(out)]
    cmd += ["--place", place] if place is not None else []
    cmd += ["--point", point or "", "--dist", f"{dist:g}"] if point is not None else []
    g, report = fetch_graph(
        place=place,
        point=(pt[0], pt[1]) if pt else None,
        dist_m=dist,
        timeout_s=timeout_s,
        build_command=shlex.join(cmd),
    )
    save_graph(g, out)
    report.output = str(out)
    _print_report(report)
