"""``navpdr serve --map MAP [--map …]``: the navigation backend over HTTP (FastAPI on uvicorn)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from navpdr.cli.app import app


@app.command("serve")
def serve_cmd(
    maps: Annotated[
        list[Path],
        typer.Option("--map", help="A walk graph (.graphml) to serve; repeat for more. Its name is its stem."),
    ],
    host: Annotated[str, typer.Option("--host", help="Address to bind (loopback by default).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="TCP port.")] = 8000,
    data_dir: Annotated[
        Path, typer.Option("--data-dir", help="Folder of the SQLite store of sessions and their batches.")
    ] = Path("navpdr-data"),
    idle_timeout: Annotated[
        float, typer.Option("--idle-timeout", help="Seconds after which an idle session is closed (data kept).")
    ] = 1800.0,
    max_sessions: Annotated[
        int, typer.Option("--max-sessions", help="Open sessions at most; a new one beyond is refused with 503.")
    ] = 1000,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="Worker processes holding the live sessions (parsing, PDR, matching); default: the CPUs.",
        ),
    ] = None,
) -> None:
    """Serve live navigation sessions, routes and whole-walk matching on MAP(s) (see docs/server.md)."""
    import logging

    import uvicorn

    from navpdr.errors import ConfigError
    from navpdr.server.app import ServerConfig, create_app

    named: dict[str, Path] = {}
    for m in maps:
        if m.stem in named:
            raise ConfigError(f"two maps are named {m.stem!r} ({named[m.stem]} and {m}); map names are file stems")
        named[m.stem] = m
    if not (0 < port < 65536):
        raise ConfigError(f"--port must be 1..65535, got {port}")
    if not idle_timeout > 0:
        raise ConfigError(f"--idle-timeout must be a positive number of seconds, got {idle_timeout}")
    import os

    if workers is None:
        workers = len(os.sched_getaffinity(0))
    if max_sessions < 1 or workers < 1:
        raise ConfigError("--max-sessions and --workers must be at least 1")
    logging.basicConfig(level=logging.WARNING, format="navpdr serve: %(levelname)s %(message)s")
    application = create_app(ServerConfig(named, data_dir, idle_timeout, max_sessions, workers))
    print(f"navpdr serve: http://{host}:{port} maps {', '.join(sorted(named))}, data in {data_dir}", flush=True)
    uvicorn.run(
        application, host=host, port=port, log_level="warning", access_log=False, ws="websockets", timeout_keep_alive=30
    )
