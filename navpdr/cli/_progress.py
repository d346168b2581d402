"""A progress bar on stderr for long commands: shown only when the work outlasts :data:`DELAY_S` and stderr is a
terminal, so pipes, logs and ``--json`` output stay exactly as they were.

    with progress("matching", total=4) as step:
        step("reading the walk")
        ...
        step("the PDR")

``step(label)`` marks the start of the next stage (advancing the bar by the stages done so far); ``step(label,
done=i)`` sets the count directly, for loops (``navpdr gait-prior``: one unit per walk matched).
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import IO, Any

#: Seconds of work before the bar appears (short commands never show one); the environment variable
#: ``NAVPDR_PROGRESS_DELAY_S`` overrides it (the tests set 0).
DELAY_S = 2.0


def delay_s() -> float:
    """:data:`DELAY_S`, or ``NAVPDR_PROGRESS_DELAY_S`` when set to a number of seconds."""
    try:
        return float(os.environ["NAVPDR_PROGRESS_DELAY_S"])
    except (KeyError, ValueError):
        return DELAY_S


def stderr_is_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default ``sys.stderr``) is an interactive terminal."""
    s = sys.stderr if stream is None else stream
    try:
        return bool(s.isatty())
    except (AttributeError, ValueError):
        return False


@contextmanager
def progress(
    what: str,
    total: int,
    *,
    delay: float | None = None,
    enabled: bool | None = None,
    file: IO[str] | None = None,
) -> Iterator[Callable[..., None]]:
    """A rich progress bar for ``what`` with ``total`` units, started ``delay`` seconds (default
    :func:`delay_s`) after entering if the block is still running; ``enabled`` None means "when stderr (or
    ``file``) is a terminal". The bar is removed when the block ends. Yields ``step(label, done=None)``."""
    on = stderr_is_terminal(file) if enabled is None else enabled
    if not on:

        def quiet(label: str = "", done: int | None = None) -> None:
            return None

        yield quiet
        return

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(file=file if file is not None else sys.stderr, force_terminal=enabled or None)
    bar = Progress(
        TextColumn("[bold]{task.fields[what]}[/bold] {task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )
    task = bar.add_task("", total=total, what=what)
    lock = threading.Lock()
    state: dict[str, Any] = {"started": False, "done": False, "stage": -1}

    def start() -> None:
        with lock:
            if not state["done"]:
                bar.start()
                state["started"] = True

    timer = threading.Timer(delay_s() if delay is None else delay, start)
    timer.daemon = True
    timer.start()

    def step(label: str = "", done: int | None = None) -> None:
        if done is None:
            state["stage"] += 1
            done = max(state["stage"], 0)
        bar.update(task, description=label, completed=min(done, total))

    try:
        yield step
    finally:
        timer.cancel()
        with lock:
            state["done"] = True
            if state["started"]:
                bar.update(task, completed=total)
                bar.stop()
