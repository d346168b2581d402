"""BJTU campus logger CSV: one row per ~52 Hz tick with every sensor, columns by position.

The header repeats ``y,z`` names, so columns are taken by position: ``Sys_time`` (Unix ms), linear
acceleration, gravity, gyroscope (rad/s), accelerometer **with gravity** (m/s²), magnetometer (µT), rotation
vectors, then ``lon, lat, speed, bearing, gps_time, step``. All in Android device axes. The GNSS columns repeat
the last fix on every row; a new fix is a row whose ``gps_time`` changes, stamped at that row's ``Sys_time``
(when the phone logged it; ``gps_time`` itself runs a fraction of a second earlier). There is no GNSS
accuracy column, and ``step`` is always 0 (not used).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navpdr._io import require_file
from navpdr.errors import WalkFormatError, warn
from navpdr.readers._common import WalkBuilder, read_table
from navpdr.walk import Walk

HEADER_START = "Sys_time,laccx,y,z,lacc_accu,grax"
N_COLUMNS = 39
#: Column positions (0-based) in a BJTU row.
COL = {"t_ms": 0, "gyro": 9, "acc": 13, "mag": 17, "lon": 33, "lat": 34, "gps_time": 37}


def read_bjtu(src: Path) -> Walk:
    """Read a BJTU logger CSV into a walk (see the module docstring)."""
    path = require_file(src, "BJTU log")
    df = read_table(path, str(path), header=None)
    first = df.iloc[0]
    if first.isna().sum() > N_COLUMNS // 2:  # the header row, parsed as non-numbers
        df = df.iloc[1:]
    if df.shape[1] != N_COLUMNS:
        raise WalkFormatError(f"{path}: expected {N_COLUMNS} BJTU columns, found {df.shape[1]}")
    a = df.to_numpy(dtype=np.float64)
    short = int(np.isnan(a[:, -1]).sum())
    if short:
        warn(
            f"{path}: {short} of {len(a)} rows have fewer than the {N_COLUMNS} BJTU fields (or an empty last "
            "field); their missing cells are read as empty"
        )
    ms = a[:, COL["t_ms"]]
    if not np.isfinite(ms).any():
        raise WalkFormatError(f"{path}: no readable Sys_time values")
    t0_ms = float(np.nanmin(ms))
    t = (ms - t0_ms) / 1000.0
    b = WalkBuilder("bjtu", path, meta={"t0_unix_s": f"{t0_ms / 1000:.3f}"})
    b.note("time: Sys_time Unix ms -> s since the first row")

    def xyz(name: str) -> np.ndarray:  # type: ignore[type-arg]
        i = COL[name]
        return a[:, i : i + 3]

    acc = b.stream(t, xyz("acc"), "acc")
    b.note("acc: accx,y,z (with gravity); gyro: gyrx,y,z; mag: magx,y,z (columns by position)")
    gyro = b.stream(t, xyz("gyro"), "gyro")
    mag = b.stream(t, xyz("mag"), "mag")

    fix = a[:, COL["gps_time"]]
    lat, lon = a[:, COL["lat"]], a[:, COL["lon"]]
    valid = np.isfinite(fix) & (fix > 0)
    new = valid & np.concatenate([[True], fix[1:] != fix[:-1]])
    gnss = b.positions(t[new], lat[new], lon[new], None, "gnss")
    if not new.any():
        warn(f"{path}: no GNSS fixes (gps_time is empty or 0 in every row); the walk has no GNSS")
    if new.any():
        lag = float(np.median(ms[new] - fix[new])) / 1000.0
        b.note(f"gnss: one fix per change of gps_time, at the Sys_time it first appears (median {lag:.2f} s later)")
    return b.build(acc, gyro, mag, gnss)
