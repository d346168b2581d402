"""The exceptions navpdr raises.

Every error a user can cause derives from :class:`NavpdrError`; the CLI prints its message on one line and
exits with status 2. Messages say what was wrong and how to fix it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class NavpdrError(Exception):
    """Base class of every error navpdr raises on purpose."""


class InputError(NavpdrError):
    """An input file is missing, unreadable or malformed (walk, map, recording, truth)."""


class WalkFormatError(InputError):
    """A walk CSV or an imported recording breaks the walk format (columns, values, timestamps, units)."""


class MapError(InputError):
    """A map source or graph file is missing, corrupt, empty, or does not cover the walk."""


class ConfigError(NavpdrError):
    """An option or configuration value is out of range or inconsistent."""


class CalibrationError(NavpdrError):
    """The data cannot determine a calibration (too few steps, no GNSS, a degenerate sphere fit)."""


class MatchError(NavpdrError):
    """A track cannot be matched (no steps, walk off the map)."""


class DownloadError(NavpdrError):
    """An online download (OpenStreetMap) failed or no network is available."""


class NavpdrWarning(UserWarning):
    """Something in the input was doubtful and navpdr went on (e.g. GNSS fixes dropped); the CLI prints each as
    one ``navpdr: warning: ...`` line on stderr and lists them under ``warnings`` in ``--json`` output."""


@contextlib.contextmanager
def collect_warnings(into: list[str] | None = None) -> Iterator[list[str]]:
    """Within the block, every :class:`NavpdrWarning` is appended to ``into`` (a new list when None, yielded)
    on one line, once, in the order issued; other Python warnings are silenced. What the CLI prints on stderr
    and lists first under a result's ``warnings``. Not thread-safe (it replaces the process's warning hook,
    as :class:`warnings.catch_warnings` does): one collecting block per process at a time."""
    import warnings

    found: list[str] = [] if into is None else into

    def show(message: Warning | str, category: type[Warning], *_a: object, **_k: object) -> None:
        text = " ".join(str(message).split())
        if issubclass(category, NavpdrWarning) and text not in found:
            found.append(text)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.simplefilter("always", NavpdrWarning)
        warnings.showwarning = show
        yield found


def warn(message: str) -> None:
    """Issue a :class:`NavpdrWarning` (one line: what was doubtful and what navpdr did about it)."""
    import warnings

    warnings.warn(message, NavpdrWarning, stacklevel=2)
