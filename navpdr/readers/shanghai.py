"""Shanghai Zhangjiang ZTE logs: space-separated rows tagged by type.

* type ``1``: ``1 t_ms ax ay az gx gy gz mx my mz`` (m/s², rad/s, µT) at ~50 Hz;
* type ``0``: ``0 t_ms lat_rad lon_rad alt vE vN vU heading_rad 0 0`` GNSS at 1 Hz.

``t_ms`` is milliseconds on the logger's own clock (not Unix), so the walk is undated (``t0_unix_s`` absent;
a date in the file name is kept as ``date``). The log's sensor frame is x forward, y right, z down (gravity
reads ≈ −9.8 on z for a phone held flat): in Android device axes (x, y, z) = (y, x, −z) of the log, applied
to all three sensors (a proper rotation, so the gyroscope's axial vector turns the same way). Latitude and
longitude are radians -> degrees. The GNSS east/north velocity is often exactly 0 while the position moves,
so velocity, heading and altitude are not kept; there is no accuracy column.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from navpdr._io import require_file
from navpdr.errors import WalkFormatError, warn
from navpdr.readers._common import WalkBuilder, read_table
from navpdr.walk import FloatArray, Walk

N_COLUMNS = 11
#: Android axes from the log's axes: android[:, k] = SIGN[k] * log[:, PERM[k]]
PERM = (1, 0, 2)
SIGN = np.array([1.0, 1.0, -1.0])


def to_android(log_xyz: FloatArray) -> FloatArray:
    """Log frame (x forward, y right, z down) -> Android device axes (x right, y top, z out of the screen)."""
    return np.asarray(log_xyz[:, PERM] * SIGN, dtype=np.float64)


def read_shanghai(src: Path) -> Walk:
    """Read a Shanghai ZTE log into a walk (see the module docstring)."""
    path = require_file(src, "Shanghai log")
    df = read_table(path, str(path), sep=r"\s+", header=None)
    if df.shape[1] != N_COLUMNS:
        raise WalkFormatError(f"{path}: expected {N_COLUMNS} space-separated columns, found {df.shape[1]}")
    a = df.to_numpy(dtype=np.float64)
    kind = a[:, 0]
    ms = a[:, 1]
    if not np.isfinite(ms).any():
        raise WalkFormatError(f"{path}: no readable time values")
    t0_ms = float(np.nanmin(ms))
    t = (ms - t0_ms) / 1000.0
    b = WalkBuilder("shanghai", path, meta={"device": "ZTE"})
    m = re.search(r"(20\d\d)_(\d{1,2})_(\d{1,2})", path.name)
    if m:
        b.meta["date"] = f"{int(m.group(1)):04d}-{int(m.group(2)):02d}-{int(m.group(3)):02d}"
    b.note(f"time: logger ms -> s since the first row (t_ms {t0_ms:.0f}, not a Unix time)")
    imu = kind == 1
    b.note("acc/gyro/mag: log axes x forward, y right, z down -> Android (x, y, z) = (y, x, -z)")
    acc = b.stream(t[imu], to_android(a[imu, 2:5]), "acc")
    gyro = b.stream(t[imu], to_android(a[imu, 5:8]), "gyro")
    mag = b.stream(t[imu], to_android(a[imu, 8:11]), "mag")
    fix = kind == 0
    lat_raw, lon_raw = a[fix, 2], a[fix, 3]
    ok = np.isfinite(lat_raw) & np.isfinite(lon_raw)
    beyond = ok & ((np.abs(lat_raw) > math.pi / 2) | (np.abs(lon_raw) > math.pi))
    if ok.any() and beyond.sum() > ok.sum() / 2:  # the log holds degrees where radians belong
        warn(
            f"{path}: {int(beyond.sum())} of {int(ok.sum())} GNSS fixes are beyond radians (|lat| > pi/2 or "
            "|lon| > pi): read as degrees"
        )
        b.note("gnss: lat/lon read as degrees (values beyond radians); velocity and heading dropped")
        gnss = b.positions(t[fix], lat_raw, lon_raw, None, "gnss")
    else:
        gnss = b.positions(t[fix], np.degrees(lat_raw), np.degrees(lon_raw), None, "gnss")
        if fix.any():
            b.note("gnss: lat/lon radians -> degrees; velocity and heading dropped (east/north often stuck at 0)")
    other = ~(imu | fix)
    if other.any():
        b.note(f"dropped {int(other.sum())} row(s) of an unknown type")
    return b.build(acc, gyro, mag, gnss)
