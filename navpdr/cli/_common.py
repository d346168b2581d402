"""Helpers shared by the CLI commands: printing JSON and tables."""

from __future__ import annotations

import json
import math
import sys
from typing import Any


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if hasattr(v, "item") and callable(v.item):  # numpy scalar
        return _clean(v.item())
    return v


def json_text(obj: Any) -> str:
    """``obj`` as the indented UTF-8 JSON text :func:`print_json` prints (nan/inf become null), newline-ended."""
    return json.dumps(_clean(obj), ensure_ascii=False, indent=2) + "\n"


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented UTF-8 JSON on stdout (nan/inf become null)."""
    sys.stdout.write(json_text(obj))


def fmt(v: float | None, digits: int = 2) -> str:
    """A number for a table cell, '-' when missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}"
