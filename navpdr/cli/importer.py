"""``navpdr import FORMAT SRC -o walk.csv``: convert a phone-app export or dataset recording to a walk CSV."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from navpdr._io import check_outputs
from navpdr.cli.app import app
from navpdr.pdr.fieldcheck import screen_swapped_latlon
from navpdr.readers import format_names, read_any
from navpdr.walk import write_walk


@app.command("import")
def import_cmd(
    fmt: Annotated[str, typer.Argument(metavar="FORMAT", help=f"auto or one of: {', '.join(format_names())}.")],
    src: Annotated[
        Path, typer.Argument(metavar="SRC", help="The recording: a file, a folder or a zip, as the format has it.")
    ],
    out: Annotated[Path, typer.Option("-o", "--output", help="The walk CSV to write (atomically).")],
) -> None:
    """Convert a recording to the walk format (units, Android axes); 'auto' detects the format."""
    check_outputs(("--output", out), inputs=(src,))
    walk, name = read_any(src, fmt)
    if name != "walk":  # read_walk has judged a walk file already
        screen_swapped_latlon(walk)
    write_walk(walk, out)
    if fmt.strip().lower() == "auto":
        print(f"navpdr: detected format {name} for {src}", file=sys.stderr)
    n = len(walk.acc)
    print(f"wrote {out}: {walk.duration_s:.2f} s, {n} accelerometer samples ({name})")
