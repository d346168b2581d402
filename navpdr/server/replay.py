"""Cut a walk-format CSV into batches as a phone would send them: rows of ``batch_s`` seconds each, every batch
with the header row (the ``#`` metadata lines go with the first)."""

from __future__ import annotations

import math


def split_batches(text: str, batch_s: float = 1.0) -> list[bytes]:
    """Batches of ``text`` (a walk CSV) by time: batch k holds the rows with k·batch_s <= t − t_first <
    (k + 1)·batch_s; empty spans are skipped."""
    if not batch_s > 0:
        raise ValueError(f"batch_s must be positive, got {batch_s}")
    lines = text.splitlines(keepends=True)
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        i += 1
    meta, header, rows = lines[:i], lines[i], lines[i + 1 :]
    groups: dict[int, list[str]] = {}
    t_first: float | None = None
    for r in rows:
        if not r.strip():
            continue
        t = float(r.split(",", 1)[0])
        t_first = t if t_first is None else t_first
        groups.setdefault(math.floor((t - t_first) / batch_s + 1e-9), []).append(r)
    out = []
    for n, k in enumerate(sorted(groups)):
        out.append("".join([*(meta if n == 0 else []), header, *groups[k]]).encode())
    return out
