"""The typer application, command registration and the error boundary (NavpdrError -> one line, exit 2)."""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Sequence

import typer
from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError

from navpdr.cli._common import WARNINGS
from navpdr.errors import NavpdrError, collect_warnings

app = typer.Typer(
    name="navpdr",
    help="Pedestrian dead reckoning from phone sensors, matched onto OpenStreetMap walkways.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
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
    "info", "track", "importer", "map", "match", "simulate", "route", "serve", "batch", "warmup",
)  # fmt: skip

_loaded = False


def _load_commands() -> None:
    global _loaded
    if not _loaded:
        for name in COMMAND_MODULES:
            importlib.import_module(f"navpdr.cli.{name}")
        _loaded = True


def _usage_hint(exc: UsageError) -> str:
    ctx = exc.ctx
    if ctx is None:
        return "try 'navpdr --help'"
    pieces = " ".join(ctx.command.collect_usage_pieces(ctx))
    pieces = re.sub(r"\{(\w+)\}", lambda m: m.group(1).upper(), pieces)
    return f"usage: {ctx.command_path} {pieces}; try '{ctx.command_path} --help'"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _error(message: str) -> int:
    print(f"navpdr: error: {_one_line(message)}", file=sys.stderr)
    return 2


def run(argv: Sequence[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default: sys.argv[1:]) and return the exit status instead of exiting.

    The error boundary: a :class:`NavpdrError`, a usage error (unknown option, missing argument, bad value)
    or an operating-system error prints one line ``navpdr: error: ...`` on stderr and returns 2 (every output
    is written atomically; a command with several outputs writes them in one
    :func:`~navpdr._io.output_transaction`, so on an error none of them is left behind).
    Python warnings are silenced; :class:`NavpdrWarning` messages are printed as ``navpdr: warning: ...`` lines
    after a command succeeds (and listed in its ``--json``)."""
    args = list(argv) if argv is not None else sys.argv[1:]
    collected: list[str] = []
    token = WARNINGS.set(collected)
    try:
        with collect_warnings(collected):
            _load_commands()
            rv = app(args=args, prog_name="navpdr", standalone_mode=False)
    except NoArgsIsHelpError as exc:
        exc.show()
        return 2
    except UsageError as exc:
        return _error(f"{exc.format_message().rstrip('.')} ({_usage_hint(exc)})")
    except ClickException as exc:
        return _error(exc.format_message())
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except NavpdrError as exc:
        return _error(str(exc))
    except (KeyboardInterrupt, typer.Abort):
        print("navpdr: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        return _error("out of memory: the input asks for more than this machine has; check its sizes and options")
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(f"{where}{exc.strerror or exc}")
    finally:
        WARNINGS.reset(token)
    for w in collected:
        print(f"navpdr: warning: {w}", file=sys.stderr)
    return rv if isinstance(rv, int) else 0


def main() -> None:
    """Console entry point."""
    sys.exit(run())
