"""IPIN "GetSensorData" logfile (LOPSI, CAR-CSIC; the IPIN competition format): one ``;``-separated line per sample.

Used lines: ``ACCE``/``GYRO``/``MAGN;AppTimestamp;SensorTimestamp;x;y;z;Accuracy`` (m/s² incl. gravity,
rad/s, µT, Android device axes), ``GNSS;AppTimestamp;FixTime(Unix s);Lat;Lon;Alt;Bearing;Accuracy(m);…`` and
``POSI;Timestamp;Counter;Lat;Lon;Floor;Building`` (surveyed ground-truth positions -> ``ref``).

Time: the app timestamp (s since the app started logging) is the common clock of all lines but jitters by
the read-out latency; the sensor timestamp dates each sample exactly but on its own clock. Inertial samples
are placed on the app clock as ``SensorTimestamp + median(AppTimestamp - SensorTimestamp)`` (one offset from
the accelerometer, applied to all three, which share the sensor clock). GNSS and POSI use the app timestamp.
"""

from __future__ import annotations

import re
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from navpdr._io import require_file
from navpdr.errors import WalkFormatError
from navpdr.readers._common import WalkBuilder, to_float
from navpdr.walk import FloatArray, Walk

MARKER = "GetSensorData"
_TYPES = ("ACCE", "GYRO", "MAGN", "GNSS", "POSI")


def _rows(lines: dict[str, list[str]], kind: str, n_cols: int, path: Path) -> FloatArray:
    """The numeric fields 1..n_cols of every ``kind`` line, as an (n, n_cols) float array (NaN if bad)."""
    body = lines.get(kind)
    if not body:
        return np.empty((0, n_cols))
    # split by hand: a line with more fields than expected must not shift the columns of the others
    fields = [ln.split(";", n_cols + 1)[1 : n_cols + 1] for ln in body]
    fields = [f + [""] * (n_cols - len(f)) for f in fields]
    df = pd.DataFrame(fields, columns=range(1, n_cols + 1), dtype=object)
    return np.asarray(to_float(df).to_numpy(dtype=np.float64))


def _header_meta(header: list[str], b: WalkBuilder) -> float | None:
    """Device from the ``%`` header; returns the creation date as Unix seconds when it parses."""
    info: dict[str, str] = {}
    for h in header:
        m = re.match(r"%\s*([A-Za-z ]+?):\s*(.*\S)\s*$", h)
        if m:
            info.setdefault(m.group(1).strip().lower(), m.group(2).strip())
    device = " ".join(v for v in (info.get("manufacturer"), info.get("model")) if v)
    if device:
        b.meta["device"] = device
    created = info.get("date of creation")
    if created:
        m = re.match(r"\w+ (\w+ \d+ \d+:\d+:\d+) GMT([+-]\d\d:\d\d) (\d{4})", created)
        if m:
            try:
                dt = datetime.strptime(f"{m.group(1)} {m.group(3)} {m.group(2)}", "%b %d %H:%M:%S %Y %z")
                return dt.timestamp()
            except ValueError:
                return None
    return None


def read_getsensordata(src: Path) -> Walk:
    """Read a GetSensorData logfile into a walk (see the module docstring)."""
    path = require_file(src, "logfile")
    text = path.read_bytes().decode("utf-8", errors="replace")
    header: list[str] = []
    lines: dict[str, list[str]] = {k: [] for k in _TYPES}
    for line in text.splitlines():
        if line.startswith("%"):
            header.append(line)
        else:
            bucket = lines.get(line[:4])
            if bucket is not None and line[4:5] == ";":
                bucket.append(line)
    if not lines["ACCE"]:
        raise WalkFormatError(f"{path}: no ACCE lines (accelerometer) in this GetSensorData logfile")
    b = WalkBuilder("getsensordata", path)
    created_unix = _header_meta(header, b)

    acc_raw = _rows(lines, "ACCE", 5, path)
    offset = float(np.nanmedian(acc_raw[:, 0] - acc_raw[:, 1]))
    b.note(f"acc/gyro/mag: sensor timestamps {offset:+.4f} s (median app - sensor time of ACCE) -> app clock")

    def inertial(kind: str, name: str) -> tuple[FloatArray, FloatArray]:
        r = _rows(lines, kind, 5, path)
        return r[:, 1] + offset, r[:, 2:5]

    acc = b.stream(*inertial("ACCE", "acc"), "acc")
    gyro = b.stream(*inertial("GYRO", "gyro"), "gyro") if lines["GYRO"] else None
    mag = b.stream(*inertial("MAGN", "mag"), "mag") if lines["MAGN"] else None

    gnss = None
    t0_unix = created_unix
    if lines["GNSS"]:
        g = _rows(lines, "GNSS", 7, path)  # app t, fix time, lat, lon, alt, bearing, accuracy
        fix_t = g[:, 1]
        keep = np.concatenate([[True], np.diff(fix_t) != 0]) if fix_t.size else np.ones(0, bool)
        n_rep = int((~keep).sum())
        if n_rep:
            b.note(f"gnss: dropped {n_rep} line(s) repeating the previous fix (same fix time)")
        g = g[keep]
        gnss = b.positions(g[:, 0], g[:, 2], g[:, 3], g[:, 6], "gnss")
        b.note("gnss: GNSS lines, app timestamp, Latit/Long (deg), Accuracy (m)")
        d = g[:, 1] - g[:, 0]
        if np.isfinite(d).any() and np.nanmedian(g[:, 1]) > 1e9:
            t0_unix = float(np.nanmedian(d))
    if t0_unix is not None:
        b.meta["t0_unix_s"] = f"{t0_unix:.3f}"
    ref = None
    if lines["POSI"]:
        p = _rows(lines, "POSI", 4, path)  # t, counter, lat, lon
        ref = b.positions(p[:, 0], p[:, 2], p[:, 3], None, "ref")
        b.note(f"ref: {len(p)} POSI lines (surveyed positions; floor and building ids not kept)")
    return b.build(acc, gyro, mag, gnss, ref)
