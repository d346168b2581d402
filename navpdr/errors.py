"""The exceptions navpdr raises.

Every error a user can cause derives from :class:`NavpdrError`; the CLI prints its message on one line and
exits with status 2. Messages say what was wrong and how to fix it.
"""

from __future__ import annotations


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


def warn(message: str) -> None:
    """Issue a :class:`NavpdrWarning` (one line: what was doubtful and what navpdr did about it)."""
    import warnings

    warnings.warn(message, NavpdrWarning, stacklevel=2)
