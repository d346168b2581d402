"""The typer application, command registration and the error boundary (NavpdrError -> one line, exit 2)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

import typer

from navpdr.errors import NavpdrError

app = typer.Typer(
    name="navpdr",
    help="Pedestrian dead reckoning from phone sensors, matched onto OpenStreetMap walkways.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _print_version(value: bool) -> None:
    if value:
        from navpdr import __version__

        print(f"navpdr {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", is_eager=True, callback=_print_version, help="Print the navpdr version and exit."
    ),
) -> None:
    """Pedestrian dead reckoning from phone sensors, matched onto OpenStreetMap walkways."""


#: Modules under navpdr.cli that register commands on ``app`` when imported.
COMMAND_MODULES: tuple[str, ...] = (
    "info", "track", "importer", "map", "match", "simulate", "route", "serve", "batch",
)  # fmt: skip

_loaded = False


def _load_commands() -> None:
    global _loaded
    if not _loaded:
        for name in COMMAND_MODULES:
            importlib.import_module(f"navpdr.cli.{name}")
        _loaded = True


def run(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default: sys.argv[1:]) and return the exit status instead of exiting."""
    _load_commands()
    try:
        app(args=list(argv) if argv is not None else None, prog_name="navpdr")
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except NavpdrError as exc:
        print(f"navpdr: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("navpdr: interrupted", file=sys.stderr)
        return 130
    return 0


def main() -> None:
    """Console entry point."""
    sys.exit(run())
