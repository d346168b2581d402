"""``navpdr route --map MAP --from LAT,LON --to LAT,LON``: the shortest walking route and its instructions."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from navpdr.cli._common import print_json
from navpdr.cli.app import app


def parse_latlon(text: str, what: str) -> tuple[float, float]:
    """``"LAT,LON"`` (degrees) -> (lat, lon); ConfigError naming ``what`` otherwise."""
    from navpdr.errors import ConfigError

    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} takes LAT,LON in degrees, e.g. 35.0345,135.9621; got {text!r}") from None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ConfigError(f"{what}: {text!r} is not a latitude, longitude in degrees")
    return lat, lon


@app.command("route")
def route_cmd(
    map_path: Annotated[Path, typer.Option("--map", help="A walk graph (.graphml), e.g. maps/kusatsu.graphml.")],
    from_: Annotated[str, typer.Option("--from", help="Start as LAT,LON (degrees).")],
    to: Annotated[str, typer.Option("--to", help="Destination as LAT,LON (degrees).")],
    json_out: Annotated[
        bool, typer.Option("--json", help="Print {distance_m, path, instructions} as JSON (as GET /v1/route).")
    ] = False,
) -> None:
    """The shortest walking route on MAP between two positions, with an instruction at every decision node."""
    from navpdr.navigation.route import route
    from navpdr.network.walknetwork import WalkNetwork

    a, b = parse_latlon(from_, "--from"), parse_latlon(to, "--to")
    net = WalkNetwork.load(map_path)
    r = route(net, a, b)
    if json_out:
        print_json(r.to_json())
        return
    print(f"start on {net.edge_label[r.start.edge]}")
    for ins in r.instructions:
        print(f"{ins.distance_m:7.1f} m  {ins.text}")
    print(f"{r.distance_m:7.1f} m  arrive ({len(r.instructions)} decision nodes)")
