"""Helpers shared by the CLI commands: printing JSON and tables, the warnings of a run, option checks."""

from __future__ import annotations

import contextvars
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from navpdr._io import json_ready

#: The :class:`~navpdr.errors.NavpdrWarning` messages of the running command (set by ``navpdr.cli.run``).
WARNINGS: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("navpdr_warnings", default=None)


def json_text(obj: Any) -> str:
    """``obj`` as the indented UTF-8 JSON text :func:`print_json` prints (nan/inf become null), newline-ended."""
    return json.dumps(json_ready(obj), ensure_ascii=False, indent=2) + "\n"


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented UTF-8 JSON on stdout (nan/inf become null).

    A dict gets the command's input warnings (each also printed on stderr) at the head of its ``warnings``
    list, before any of its own (a match's)."""
    found = WARNINGS.get()
    if found and isinstance(obj, dict):
        obj = {**obj, "warnings": warning_list(found, obj.get("warnings"))}
    sys.stdout.write(json_text(obj))


def warning_list(found: Sequence[str] | None, own: Sequence[str] | None) -> list[str]:
    """The one list of a command's warnings, as its ``--json`` and its text output show them: the input
    warnings ``found`` (:func:`navpdr.errors.collect_warnings`; each also on a ``navpdr: warning:`` line on
    stderr), then the result's ``own`` (a match's)."""
    return list(found or []) + list(own or [])


def fmt(v: float | None, digits: int = 2) -> str:
    """A number for a table cell, '-' when missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}"


#: Largest seed an option takes (numpy and the matcher take any 32-bit unsigned seed).
MAX_SEED = 2**32 - 1


def finite(value: float | None) -> float | None:
    """Typer callback: refuse nan and inf (typer's min/max let them through)."""
    import typer

    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"{value} is not a finite number")
    return value
