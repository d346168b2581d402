"""Readers: phone-app exports and dataset layouts -> :class:`~navpdr.walk.Walk` (the walk format's units/axes).

Each reader is ``read_<format>(src: Path) -> Walk`` and records what it changed in ``walk.meta``
(``source``, ``device`` when known, ``t0_unix_s`` when the recording is dated, ``converted`` notes).
:data:`FORMATS` maps format names to readers, :func:`detect` names the format of a file, folder or zip,
and :func:`read_any` reads with a named format or ``"auto"``.
"""

from __future__ import annotations

import re
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path, PurePosixPath

from navpdr._io import require_file
from navpdr.errors import ConfigError, NavpdrError, WalkFormatError
from navpdr.readers._common import Source, head_text
from navpdr.readers.bjtu import HEADER_START as BJTU_HEADER
from navpdr.readers.bjtu import read_bjtu
from navpdr.readers.getsensordata import MARKER as GSD_MARKER
from navpdr.readers.getsensordata import read_getsensordata
from navpdr.readers.ipin21 import read_ipin21
from navpdr.readers.oxford import read_oxford
from navpdr.readers.phyphox import read_phyphox
from navpdr.readers.sensorlogger import read_sensorlogger
from navpdr.readers.shanghai import read_shanghai
from navpdr.walk import COLUMNS, Walk, read_walk, screen_gnss

Reader = Callable[[Path], Walk]


def _read_walk_file(src: Path) -> Walk:
    """A file already in the walk format (read and validated as is)."""
    return read_walk(src)


#: Format name -> reader.
FORMATS: dict[str, Reader] = {
    "sensorlogger": read_sensorlogger,
    "phyphox": read_phyphox,
    "getsensordata": read_getsensordata,
    "bjtu": read_bjtu,
    "shanghai": read_shanghai,
    "ipin21": read_ipin21,
    "oxford": read_oxford,
    "walk": _read_walk_file,
}

#: Other names accepted for a format (the shared datasets recorded with a phone app).
ALIASES: dict[str, str] = {
    "ethz": "sensorlogger",
    "aymdi": "phyphox",
    "ipin2023": "getsensordata",
    "ipin": "getsensordata",
}

#: One line per format: what it reads.
DESCRIPTIONS: dict[str, str] = {
    "sensorlogger": "Sensor Logger export, folder or zip (ethz)",
    "phyphox": "phyphox CSV export, folder or zip (aymdi)",
    "getsensordata": "IPIN GetSensorData logfile (ipin2023)",
    "bjtu": "BJTU campus logger CSV",
    "shanghai": "Shanghai ZTE space-separated log",
    "ipin21": "IPIN 2021 HafenCity folder (acc.csv, gyr.csv, mag.csv, GroundTruthEight.csv)",
    "oxford": "Oxford step-counter recording (optimisation folder or validation CSV)",
    "walk": "a navpdr walk CSV",
}


def format_names() -> list[str]:
    """Every accepted format name (canonical names, then aliases)."""
    return [*FORMATS, *ALIASES]


def canonical(fmt: str) -> str:
    """The canonical format name for ``fmt`` (an alias resolved); :class:`ConfigError` when unknown."""
    name = fmt.strip().lower()
    name = ALIASES.get(name, name)
    if name not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r}; use auto or one of: {', '.join(format_names())}")
    return name


#: How many CSVs of a folder or zip are opened to look for a phyphox header.
MAX_SNIFFED = 20


def _detect_container(src: Path) -> str:
    with Source(src) as s:
        acc = s.find("Accelerometer.csv")
        head = s.head(acc, 200).lstrip() if acc is not None else ""
        if s.find("TotalAcceleration.csv") or head.startswith("time,seconds_elapsed"):
            return "sensorlogger"
        if head.lstrip('"').startswith("Time (s)"):
            return "phyphox"
        csvs = [f for f in s.files if f.lower().endswith(".csv") and PurePosixPath(f).parent.name != "meta"]
        for rel in csvs[:MAX_SNIFFED]:
            if s.head(rel, 200).lstrip().lstrip('"').startswith("Time (s)"):
                return "phyphox"
        if acc is not None and s.find("stepcounter.csv"):
            return "oxford"
        if s.find("acc.csv") and (s.find("gyr.csv") or s.find("mag.csv")):
            return "ipin21"
        n = len(s.files)
    kind = "zip archive" if src.is_file() else "folder"
    raise WalkFormatError(
        f"{src}: no recognisable recording layout in this {kind} ({n} file(s)); import one recording at a time "
        f"or name the format ({', '.join(FORMATS)})"
    )


_SHANGHAI_ROW = re.compile(r"^[01](\s+-?[\d.eE+-]+){10}\s*$")
_NUMERIC_CSV = re.compile(r"^-?[\d.eE+-]+(,-?[\d.eE+-]+)*\s*$")


def _detect_file(src: Path) -> str:
    head = head_text(src)
    lines = [ln for ln in head.splitlines()[:-1] or head.splitlines() if ln.strip()]
    if not lines:
        raise WalkFormatError(f"{src}: the file holds no text lines (empty or binary)")
    if GSD_MARKER in head or any(re.match(r"^(ACCE|GYRO|MAGN);", ln) for ln in lines):
        return "getsensordata"
    if lines[0].startswith(BJTU_HEADER):
        return "bjtu"
    body = [ln for ln in lines if not ln.startswith("#")]
    if body and body[0].replace(" ", "").split(",")[:4] == list(COLUMNS[:4]):
        return "walk"
    if body and all(_SHANGHAI_ROW.match(ln) for ln in body[:5]):
        return "shanghai"
    if body and all(_NUMERIC_CSV.match(ln) for ln in body[:5]):
        n = body[0].count(",") + 1
        if n == 7 or (n == 5 and src.name.lower() == "accelerometer.csv"):
            return "oxford"
    raise WalkFormatError(
        f"{src}: cannot tell the recording format from its content; name it: navpdr import FORMAT "
        f"(one of {', '.join(FORMATS)})"
    )


def detect(src: str | Path) -> str:
    """The format name of the recording at ``src`` (file, folder or zip), from its names and content.

    Raises :class:`InputError` when ``src`` is missing or empty and :class:`WalkFormatError` when no
    known layout matches.
    """
    p = require_file(src, "recording", allow_dir=True)
    if p.is_dir() or zipfile.is_zipfile(p) or p.suffix.lower() == ".zip":
        return _detect_container(p)
    return _detect_file(p)


def read_any(src: str | Path, fmt: str = "auto") -> tuple[Walk, str]:
    """Read ``src`` with format ``fmt`` (a name from :data:`FORMATS`, an alias, or ``"auto"``).

    Returns the walk and the canonical format name used. Every failure is a :class:`NavpdrError` with a
    one-line message.
    """
    name = None if fmt.strip().lower() == "auto" else canonical(fmt)
    p = require_file(src, "recording", allow_dir=True)
    if name is None:
        name = detect(p)
    try:
        walk = FORMATS[name](p)
    except NavpdrError:
        raise
    except (ValueError, KeyError, IndexError, OSError, UnicodeError, zipfile.BadZipFile, zlib.error, EOFError) as exc:
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise WalkFormatError(f"{p}: cannot read it as {name} ({detail})") from None
    return screen_gnss(walk), name


__all__ = [
    "ALIASES",
    "DESCRIPTIONS",
    "FORMATS",
    "canonical",
    "detect",
    "format_names",
    "read_any",
]
