"""The walk format: one CSV every stage of navpdr reads, and its typed in-memory form :class:`Walk`.

File layout (UTF-8 text)::

    # source: sensorlogger                 <- optional leading '#' lines: "key: value" metadata
    # converted: acc z,y,x -> x,y,z
    t,ax,ay,az,gx,gy,gz,mx,my,mz,lat,lon,acc_m,ref_lat,ref_lon,ref_step
    0.00,0.12,9.70,0.85,,,,,,,,,,,,
    0.01,,,,0.01,0.00,-0.02,,,,,,,,,

* ``t`` seconds since the start of the recording (float, non-decreasing down the file);
* ``ax ay az`` accelerometer **including gravity**, m/s²; ``gx gy gz`` gyroscope, rad/s;
  ``mx my mz`` magnetometer, µT; all in Android device axes (x to the right of the screen, y to its top,
  z out of the screen);
* ``lat lon`` a GNSS fix, WGS-84 degrees, with ``acc_m`` its horizontal accuracy in metres (may be empty);
* ``ref_lat ref_lon`` a ground-truth position at ``t``; ``ref_step`` = 1 at a ground-truth step.

Each row fills the groups sampled at ``t``; the other cells stay empty. Every group but ``t`` and the
accelerometer may be missing from a file altogether (its columns absent). Within one group timestamps are
strictly increasing. The metadata key ``t0_unix_s`` (Unix time of ``t`` = 0), or else ``date`` (YYYY-MM-DD),
dates the walk.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pandas as pd

from navpdr._io import atomic_write, require_file
from navpdr.errors import WalkFormatError
from navpdr.geo import check_latlon

FloatArray = npt.NDArray[np.float64]

COLUMNS: tuple[str, ...] = (
    "t", "ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz",
    "lat", "lon", "acc_m", "ref_lat", "ref_lon", "ref_step",
)  # fmt: skip
GROUPS: dict[str, tuple[str, ...]] = {
    "acc": ("ax", "ay", "az"),
    "gyro": ("gx", "gy", "gz"),
    "mag": ("mx", "my", "mz"),
    "gnss": ("lat", "lon"),
    "ref": ("ref_lat", "ref_lon"),
}
STANDARD_GRAVITY = 9.80665

#: Longest walk the reader accepts, seconds (a far-off time would make every stage allocate for it).
MAX_DURATION_S = 24 * 3600.0
#: Largest magnitude a cell may hold, per column, with its unit: far beyond what a phone sensor reports,
#: so that only a wrong unit or a corrupt cell trips it.
LIMITS: dict[str, tuple[float, str]] = {
    **{c: (2000.0, "m/s²") for c in ("ax", "ay", "az")},
    **{c: (10_000.0, "rad/s") for c in ("gx", "gy", "gz")},
    **{c: (1e6, "µT") for c in ("mx", "my", "mz")},
    "acc_m": (1e6, "m"),
}
#: Fastest a pedestrian moves between two GNSS fixes, m/s (a sprint), before the accuracy allowance.
MAX_PEDESTRIAN_SPEED_MPS = 12.0


def _as_float(a: npt.ArrayLike) -> FloatArray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


def _check_times(t_s: FloatArray, what: str) -> None:
    if t_s.ndim != 1:
        raise WalkFormatError(f"{what}: time must be a 1-D array")
    if not np.all(np.isfinite(t_s)):
        raise WalkFormatError(f"{what}: timestamps contain NaN or inf")
    if t_s.size > 1:
        dt = np.diff(t_s)
        if np.any(dt < 0):
            i = int(np.argmax(dt < 0))
            raise WalkFormatError(
                f"{what}: timestamps decrease at sample {i + 1} ({float(t_s[i])!r} -> {float(t_s[i + 1])!r} s)"
            )
        if np.any(dt == 0):
            i = int(np.argmax(dt == 0))
            raise WalkFormatError(f"{what}: duplicate timestamp {float(t_s[i])!r} s at sample {i + 1}")


#: A pause of a sensor stream longer than this (seconds: a phone that stopped its sensors, an app sent to the
#: background) is a pause, not a slow sample rate: nothing is bridged over it (no step counted, no rotation
#: integrated, no field read) and the matcher lets the walker walk on unseen through it.
SENSOR_GAP_S = 1.0
#: A stream sampled slowly (a magnetometer at 1 Hz) pauses only over more than this many of its median
#: sample intervals.
PAUSE_INTERVALS = 5.0


def join_spans(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The union of time spans (start, end seconds) as disjoint spans in time order (overlapping ones joined)."""
    out: list[tuple[float, float]] = []
    for a, b in sorted(spans):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


@dataclass(frozen=True, eq=False)
class Stream:
    """Samples of a 3-axis sensor on its own time base: ``t_s`` (n,) seconds, ``xyz`` (n, 3) device axes."""

    t_s: FloatArray
    xyz: FloatArray
    name: str = "stream"

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _as_float(self.t_s))
        object.__setattr__(self, "xyz", _as_float(self.xyz).reshape(-1, 3))
        _check_times(self.t_s, self.name)
        if self.xyz.shape[0] != self.t_s.size:
            raise WalkFormatError(f"{self.name}: {self.t_s.size} timestamps but {self.xyz.shape[0]} samples")
        if not np.all(np.isfinite(self.xyz)):
            raise WalkFormatError(f"{self.name}: values contain NaN or inf")

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def rate_hz(self) -> float:
        """Mean sampling rate in Hz (samples − 1 over the time span); nan for fewer than two samples."""
        span = self.duration_s
        return (len(self) - 1) / span if span > 0 else math.nan

    @property
    def duration_s(self) -> float:
        """Time from first to last sample, seconds."""
        return float(self.t_s[-1] - self.t_s[0]) if len(self) else 0.0

    @property
    def norm(self) -> FloatArray:
        """Magnitude of each sample (n,), in the stream's unit."""
        return np.asarray(np.linalg.norm(self.xyz, axis=1), dtype=np.float64)

    def interp(self, t_s: npt.ArrayLike) -> FloatArray:
        """Linearly interpolate the stream at times ``t_s`` (held constant outside its span); (m, 3)."""
        t = _as_float(t_s)
        return np.stack([np.interp(t, self.t_s, self.xyz[:, k]) for k in range(3)], axis=-1)

    def _pause_s(self, longer_than_s: float) -> float:
        """The interval (seconds) over which consecutive samples make a pause: ``longer_than_s``, or
        :data:`PAUSE_INTERVALS` of the stream's median interval for a stream sampled that slowly."""
        dt = np.diff(self.t_s)
        return max(float(longer_than_s), PAUSE_INTERVALS * float(np.median(dt))) if dt.size else math.inf

    def gaps(self, longer_than_s: float) -> list[tuple[float, float]]:
        """The pauses between consecutive samples longer than ``longer_than_s`` seconds (and than
        :data:`PAUSE_INTERVALS` median intervals): (last sample before, first after), seconds."""
        i = np.flatnonzero(np.diff(self.t_s) > self._pause_s(longer_than_s))
        return [(float(self.t_s[k]), float(self.t_s[k + 1])) for k in i]

    def inside_gaps(self, t_s: npt.ArrayLike, longer_than_s: float) -> npt.NDArray[np.bool_]:
        """(n,) per time of ``t_s`` (seconds): it falls strictly inside one of the pauses of :meth:`gaps`
        (where :meth:`interp` only joins the samples either side)."""
        t = np.asarray(t_s, dtype=np.float64)
        n = self.t_s.size
        if n < 2:
            return np.zeros(t.shape, dtype=bool)
        i = np.clip(np.searchsorted(self.t_s, t, side="right"), 1, n - 1)  # the first sample after t
        before, after = self.t_s[i - 1], self.t_s[i]
        out: npt.NDArray[np.bool_] = (after - before > self._pause_s(longer_than_s)) & (t > before) & (t < after)
        return out

    def resample(self, rate_hz: float) -> Stream:
        """A copy on a uniform time base at ``rate_hz`` over the stream's span (linear interpolation)."""
        if rate_hz <= 0:
            raise WalkFormatError(f"resample rate must be positive, got {rate_hz} Hz")
        n = math.floor(self.duration_s * rate_hz) + 1
        t = self.t_s[0] + np.arange(n) / rate_hz
        return Stream(t, self.interp(t), self.name)

    def window(self, t0_s: float, t1_s: float) -> Stream:
        """Samples with t0_s <= t < t1_s."""
        i0, i1 = np.searchsorted(self.t_s, [t0_s, t1_s])
        return Stream(self.t_s[i0:i1], self.xyz[i0:i1], self.name)


@dataclass(frozen=True, eq=False)
class Positions:
    """Timed WGS-84 positions: ``t_s`` seconds, ``lat_deg``/``lon_deg`` degrees, ``acc_m`` metres (nan = unknown)."""

    t_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    acc_m: FloatArray | None = None
    name: str = "positions"

    def __post_init__(self) -> None:
        t = _as_float(self.t_s)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "lat_deg", _as_float(self.lat_deg))
        object.__setattr__(self, "lon_deg", _as_float(self.lon_deg))
        acc = np.full(t.size, np.nan) if self.acc_m is None else _as_float(self.acc_m)
        object.__setattr__(self, "acc_m", acc)
        _check_times(t, self.name)
        if not (self.lat_deg.size == self.lon_deg.size == acc.size == t.size):
            raise WalkFormatError(f"{self.name}: time, latitude, longitude and accuracy lengths differ")
        try:
            check_latlon(self.lat_deg, self.lon_deg, self.name)
        except Exception as exc:
            raise WalkFormatError(str(exc)) from None
        if np.any(np.isinf(acc)) or np.any(acc[np.isfinite(acc)] < 0):
            raise WalkFormatError(f"{self.name}: accuracy must be a non-negative number of metres")

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def rate_hz(self) -> float:
        """Mean fix rate in Hz; nan for fewer than two fixes."""
        span = float(self.t_s[-1] - self.t_s[0]) if len(self) else 0.0
        return (len(self) - 1) / span if span > 0 else math.nan

    def window(self, t0_s: float, t1_s: float) -> Positions:
        """Positions with t0_s <= t < t1_s."""
        i0, i1 = np.searchsorted(self.t_s, [t0_s, t1_s])
        assert self.acc_m is not None
        return Positions(self.t_s[i0:i1], self.lat_deg[i0:i1], self.lon_deg[i0:i1], self.acc_m[i0:i1], self.name)


@dataclass(frozen=True, eq=False)
class Walk:
    """One recording: sensor streams on their own time bases, optional GNSS and ground truth, and metadata.

    ``acc`` (m/s², including gravity), ``gyro`` (rad/s) and ``mag`` (µT) are in Android device axes.
    ``ref`` holds ground-truth positions, ``ref_steps_t_s`` ground-truth step times (seconds). ``part``: a part
    of a walk (a :meth:`window`, a live session's batch), which may hold no accelerometer sample (a second of
    GNSS fixes only, a gap in the accelerometer stream); a whole walk must hold some.
    """

    acc: Stream
    gyro: Stream | None = None
    mag: Stream | None = None
    gnss: Positions | None = None
    ref: Positions | None = None
    ref_steps_t_s: FloatArray | None = None
    meta: Mapping[str, str] = field(default_factory=dict)
    part: bool = False

    def __post_init__(self) -> None:
        if len(self.acc) == 0 and not self.part:
            raise WalkFormatError("walk has no accelerometer samples")
        if self.ref_steps_t_s is not None:
            steps = _as_float(self.ref_steps_t_s)
            _check_times(steps, "ref_step")
            object.__setattr__(self, "ref_steps_t_s", steps)
        object.__setattr__(self, "meta", dict(self.meta))

    @property
    def t_start_s(self) -> float:
        """Earliest timestamp of any stream, seconds."""
        return min(float(s.t_s[0]) for s in self._timed())

    @property
    def t_end_s(self) -> float:
        """Latest timestamp of any stream, seconds."""
        return max(float(s.t_s[-1]) for s in self._timed())

    @property
    def duration_s(self) -> float:
        """Span from the earliest to the latest timestamp of any stream, seconds."""
        return self.t_end_s - self.t_start_s

    @property
    def start_time(self) -> datetime | None:
        """UTC date-time of t = 0: from ``t0_unix_s`` metadata, else midnight UTC of a ``date: YYYY-MM-DD`` item."""
        raw = self.meta.get("t0_unix_s")
        if raw is not None:
            try:
                return datetime.fromtimestamp(float(raw), tz=UTC)
            except (ValueError, OverflowError, OSError):
                return None
        day = self.meta.get("date")
        if day is not None:
            try:
                return datetime.strptime(day.strip()[:10], "%Y-%m-%d").replace(tzinfo=UTC)
            except ValueError:
                return None
        return None

    def _timed(self) -> list[Stream | Positions]:
        """The streams that hold samples; WalkFormatError for a part of a walk that holds none."""
        out = [s for s in (self.acc, self.gyro, self.mag, self.gnss, self.ref) if s is not None and len(s)]
        if not out:
            raise WalkFormatError("this part of the walk holds no samples: it has no time span")
        return out

    def with_meta(self, **items: str) -> Walk:
        """A copy with metadata items added or replaced."""
        return replace(self, meta={**self.meta, **items})

    def sensor_gaps(self) -> list[tuple[float, float]]:
        """The pauses (seconds: from the first stream's last sample before to the last one's first after) of the
        accelerometer or the gyro longer than :data:`SENSOR_GAP_S`, overlapping ones joined (a phone that stops
        its sensors stops both), in time order; no steps are counted and no rotation is seen over them."""
        streams = [s for s in (self.acc, self.gyro) if s is not None]
        return join_spans([g for s in streams for g in s.gaps(SENSOR_GAP_S)])

    def window(self, t0_s: float, t1_s: float) -> Walk:
        """The part of the walk with t0_s <= t < t1_s (all streams; ``part``: it may hold no accelerometer
        sample)."""

        def cut(s: Stream | None) -> Stream | None:
            return None if s is None else s.window(t0_s, t1_s)

        def cutp(p: Positions | None) -> Positions | None:
            return None if p is None else p.window(t0_s, t1_s)

        steps = self.ref_steps_t_s
        if steps is not None:
            steps = steps[(steps >= t0_s) & (steps < t1_s)]
        return replace(
            self,
            acc=self.acc.window(t0_s, t1_s),
            gyro=cut(self.gyro),
            mag=cut(self.mag),
            gnss=cutp(self.gnss),
            ref=cutp(self.ref),
            ref_steps_t_s=steps,
            part=True,
        )


# --------------------------------------------------------------------------------------------- units


def check_units(walk: Walk) -> None:
    """Raise :class:`WalkFormatError` when a stream's magnitude says it is in the wrong unit.

    Accelerometer: the median |a| must be near gravity (7–13 m/s²): ~1 means g units, ~0 means gravity was
    removed. Magnetometer: median |m| 5–1000 µT (~0.5 means gauss, ~50 000 means nT). Gyroscope: a median
    |ω| above 20 rad/s means degrees per second.
    """
    g = float(np.median(walk.acc.norm)) if len(walk.acc) else math.nan  # a part of a walk may hold none
    if not (math.isnan(g) or 7.0 <= g <= 13.0):
        if 0.7 <= g <= 1.3:
            hint = "it looks like units of g: multiply by 9.80665"
        elif g < 3.0:
            hint = "it looks like user acceleration with gravity removed: use total acceleration"
        else:
            hint = "expected about 9.8 m/s² including gravity"
        raise WalkFormatError(f"accelerometer median magnitude is {g:.3g} m/s²; {hint}")
    if walk.mag is not None and len(walk.mag):
        m = float(np.median(walk.mag.norm))
        if m < 1e-3:
            raise WalkFormatError(
                "magnetometer reads 0 µT (all zero: the phone has none or it was off); "
                "remove the mx,my,mz columns or leave their cells empty"
            )
        if not 5.0 <= m <= 1000.0:
            hint = "gauss: multiply by 100" if m < 5.0 else "nT: divide by 1000"
            raise WalkFormatError(f"magnetometer median magnitude is {m:.3g} µT; it looks like {hint}")
    if walk.gyro is not None and len(walk.gyro):
        w = float(np.median(walk.gyro.norm))
        if w > 20.0:
            raise WalkFormatError(
                f"gyroscope median magnitude is {w:.3g} rad/s; it looks like degrees/s: multiply by pi/180"
            )
    if walk.gyro is not None and walk.mag is not None and len(walk.gyro) > 1 and len(walk.mag) > 1:
        ratio, windows = gyro_mag_turn_ratio(walk.gyro, walk.mag)
        if ratio > MAX_GYRO_MAG_RATIO:
            raise WalkFormatError(
                f"the gyroscope turns {ratio:.3g} times as far as the magnetometer's field direction (median of "
                f"{windows} turning seconds; about 1 in rad/s, 57 in degrees/s); it looks like degrees/s: "
                "multiply gx,gy,gz by pi/180"
            )


#: Largest median ratio of gyroscope rotation to magnetometer direction change :func:`check_units` accepts (real
#: walks: 0.15-2.2; a gyroscope in degrees/s multiplies the ratio by 57).
MAX_GYRO_MAG_RATIO = 8.0


def gyro_mag_turn_ratio(gyro: Stream, mag: Stream, window_s: float = 1.0) -> tuple[float, int]:
    """Median, over the ``window_s`` windows in which the magnetometer's direction turns by more than 0.15 rad,
    of the gyroscope's rotation angle (|integral of ω dt|) over that turn; (nan, n) with fewer than 5 windows.

    The field direction sees only rotation across the field and hard iron shrinks it, so the ratio is about
    1 (0.15-2.2 on real walks) when the gyroscope is in rad/s, and 57 times that in degrees/s."""
    t0, t1 = max(gyro.t_s[0], mag.t_s[0]), min(gyro.t_s[-1], mag.t_s[-1])
    if not t1 - t0 >= 5 * window_s:
        return math.nan, 0
    edges = np.arange(t0, t1, window_s)
    if edges.size > 200_000:
        return math.nan, 0
    m = mag.interp(edges)
    n = np.linalg.norm(m, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = m / np.where(n > 0, n, np.nan)[:, None]
        turn = np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0))
    dt = np.diff(gyro.t_s)
    inc = 0.5 * (gyro.xyz[1:] + gyro.xyz[:-1]) * np.where(dt < 0.5, dt, 0.0)[:, None]  # gaps add nothing
    cum = np.vstack([np.zeros(3), np.cumsum(inc, axis=0)])
    at = np.stack([np.interp(edges, gyro.t_s, cum[:, k]) for k in range(3)], axis=1)
    rot = np.linalg.norm(np.diff(at, axis=0), axis=1)
    sel = np.isfinite(turn) & (turn > 0.15) & np.isfinite(rot)
    if sel.sum() < 5:
        return math.nan, int(sel.sum())
    return float(np.median(rot[sel] / turn[sel])), int(sel.sum())


# ---------------------------------------------------------------------------------------------- GNSS


def _gnss_keep(gnss: Positions) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(placeholder mask, speed mask): fixes at 0,0 or a pole; fixes a pedestrian could not have reached."""
    from navpdr.geo import haversine_m

    lat, lon, t = gnss.lat_deg, gnss.lon_deg, gnss.t_s
    assert gnss.acc_m is not None
    placeholder = ((lat == 0.0) & (lon == 0.0)) | (np.abs(lat) >= 89.9)
    speed_ok = ~placeholder
    idx = np.flatnonzero(speed_ok)
    if idx.size < 2:
        return placeholder, speed_ok
    la, lo = lat[idx], lon[idx]
    anchor = int(np.argmin(haversine_m(la, lo, float(np.median(la)), float(np.median(lo)))))
    acc = np.where(np.isfinite(gnss.acc_m[idx]), gnss.acc_m[idx], 20.0)
    keep = np.zeros(idx.size, dtype=bool)
    keep[anchor] = True
    for order in (range(anchor + 1, idx.size), range(anchor - 1, -1, -1)):
        last = anchor
        for i in order:
            d = float(haversine_m(la[last], lo[last], la[i], lo[i]))
            if d <= MAX_PEDESTRIAN_SPEED_MPS * abs(t[idx[i]] - t[idx[last]]) + 2.0 * (acc[i] + acc[last]) + 30.0:
                keep[i] = True
                last = i
    speed_ok[idx[~keep]] = False
    return placeholder, speed_ok


def screen_gnss(walk: Walk) -> Walk:
    """``walk`` without GNSS fixes that cannot be real, with a :class:`~navpdr.errors.NavpdrWarning` saying
    how many were dropped: fixes at 0,0 or within 0.1° of a pole (placeholders of a receiver without a fix),
    and fixes that a pedestrian could not have reached from the walk's other fixes (faster than
    :data:`MAX_PEDESTRIAN_SPEED_MPS` plus twice the fixes' accuracy plus 30 m)."""
    from navpdr.errors import warn

    g = walk.gnss
    if g is None or len(g) == 0:
        return walk
    placeholder, keep = _gnss_keep(g)
    if keep.all():
        return walk
    n_place = int(placeholder.sum())
    n_fast = int((~keep).sum()) - n_place
    parts = []
    if n_place:
        parts.append(f"{n_place} at 0,0 or a pole (no fix)")
    if n_fast:
        first = float(g.t_s[np.flatnonzero(~keep & ~placeholder)[0]])
        parts.append(
            f"{n_fast} that imply faster than {MAX_PEDESTRIAN_SPEED_MPS:g} m/s from the others "
            f"(the first at t = {first:.1f} s)"
        )
    warn(f"dropped {int((~keep).sum())} of {len(g)} GNSS fixes: {' and '.join(parts)}")
    assert g.acc_m is not None
    kept = Positions(g.t_s[keep], g.lat_deg[keep], g.lon_deg[keep], g.acc_m[keep], g.name) if keep.any() else None
    return replace(walk, gnss=kept)


# ----------------------------------------------------------------------------------------------- read


def _read_header(path: Path) -> tuple[dict[str, str], int]:
    lines: list[str] = []
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            lines.append(line)
    return _parse_header(lines), len(lines)


def _parse_header(lines: list[str]) -> dict[str, str]:
    """The ``# key: value`` metadata lines (others are notes)."""
    meta: dict[str, str] = {}
    for line in lines:
        body = line[1:].strip()
        key, sep, value = body.partition(":")
        if sep and key.strip() and " " not in key.strip():
            k = key.strip()
            meta[k] = f"{meta[k]}; {value.strip()}" if k in meta else value.strip()
        elif body:
            meta["note"] = f"{meta['note']}; {body}" if "note" in meta else body
    return meta


def _bad_cell(path: Path, skip: int, df: pd.DataFrame, col: str) -> WalkFormatError:
    raw = df[col]
    as_num = pd.to_numeric(raw, errors="coerce")
    bad = raw.notna() & as_num.isna()
    i = int(np.argmax(bad.to_numpy()))
    value = str(raw.iloc[i])
    line = skip + 2 + i
    kind = (
        "NaN/inf value" if value.strip().lower() in {"nan", "inf", "-inf", "+inf", "infinity"} else "non-numeric value"
    )
    return WalkFormatError(f"{path}: {kind} {value!r} in column {col!r} at line {line}")


def read_walk(path: str | os.PathLike[str], *, part: bool = False) -> Walk:
    """Read a walk CSV (see the module docstring), validating columns, values, timestamps and units; GNSS fixes
    that cannot be real are dropped (:func:`screen_gnss`), and latitude and longitude that look swapped against
    the walk's magnetic field are warned about (:func:`navpdr.pdr.fieldcheck.screen_swapped_latlon`). ``part``:
    the file is a part of a walk (a live batch), whose rows may all be GNSS fixes (:attr:`Walk.part`)."""
    p = require_file(path, "walk file")
    meta, skip = _read_header(p)
    try:
        df = pd.read_csv(
            p, skiprows=skip, keep_default_na=False, na_values=[""], skipinitialspace=True, encoding="utf-8-sig"
        )
    except pd.errors.EmptyDataError:
        raise WalkFormatError(f"{p}: no header row or data (empty walk file)") from None
    except UnicodeDecodeError:
        raise WalkFormatError(f"{p}: not UTF-8 text; save the walk CSV as UTF-8") from None
    except (pd.errors.ParserError, ValueError, OverflowError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise WalkFormatError(f"{p}: not a readable CSV ({first})") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    _check_columns(p, cols, df.empty)
    for c in cols:
        if not pd.api.types.is_numeric_dtype(df[c]):
            raise _bad_cell(p, skip, df, c)
    data = {c: df[c].to_numpy(dtype=np.float64) for c in cols}
    return _walk_from_data(p, skip, data, meta, part)


def _check_columns(p: Path | str, cols: list[str], empty: bool) -> None:
    unknown = [c for c in cols if c not in COLUMNS]
    if unknown:
        raise WalkFormatError(f"{p}: unknown column(s) {', '.join(unknown)}; the walk format has {','.join(COLUMNS)}")
    missing = [c for c in ("t", *GROUPS["acc"]) if c not in cols]
    if missing:
        raise WalkFormatError(f"{p}: missing required column(s) {', '.join(missing)}")
    if empty:
        raise WalkFormatError(f"{p}: header but no data rows")


def _walk_from_data(
    p: Path | str, skip: int, data: dict[str, FloatArray], meta: dict[str, str], part: bool = False
) -> Walk:
    """The checks of :func:`read_walk` after parsing (values, times, groups, units, GNSS screening) and the Walk;
    ``p`` names the source in the messages, ``skip`` the lines before the header row."""
    for c, v in data.items():
        if np.any(np.isinf(v)):
            i = int(np.argmax(np.isinf(v)))
            raise WalkFormatError(f"{p}: NaN/inf value {float(v[i])!r} in column {c!r} at line {skip + 2 + i}")
        limit = LIMITS.get(c)
        if limit is not None and np.any(np.abs(v) > limit[0]):
            i = int(np.argmax(np.abs(v) > limit[0]))
            raise WalkFormatError(
                f"{p}: value {float(v[i]):.6g} in column {c!r} at line {skip + 2 + i} is beyond any phone's range "
                f"(|{c}| <= {limit[0]:g} {limit[1]}); check the column's unit"
            )
    t = data["t"]
    if np.any(np.isnan(t)):
        raise WalkFormatError(f"{p}: empty time cell at line {skip + 2 + int(np.argmax(np.isnan(t)))}")
    dt = np.diff(t)
    if np.any(dt < 0):
        i = int(np.argmax(dt < 0)) + 1
        raise WalkFormatError(
            f"{p}: timestamps decrease at line {skip + 2 + i} ({float(t[i - 1])!r} -> {float(t[i])!r} s); "
            "sort the rows by t"
        )
    span = float(t[-1] - t[0])
    if span > MAX_DURATION_S:
        raise WalkFormatError(
            f"{p}: the walk spans {span:.6g} s (t {float(t[0]):.6g} to {float(t[-1]):.6g}), over the "
            f"{MAX_DURATION_S / 3600:g} h a walk may last; t must be seconds since the start of the recording "
            "(not milliseconds), and a far-off time is a typo"
        )
    try:
        walk = _walk_from_columns(p, skip, data, meta, part)
    except WalkFormatError as exc:
        msg = str(exc)
        raise WalkFormatError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    try:
        check_units(walk)
    except WalkFormatError as exc:
        raise WalkFormatError(f"{p}: {exc}") from None
    walk = screen_gnss(walk)
    from navpdr.pdr.fieldcheck import screen_swapped_latlon

    screen_swapped_latlon(walk)
    return walk


def walk_from_text(text: str, name: str = "batch", *, part: bool = False) -> Walk | None:
    """A walk-format CSV held in memory (a server's batch) as a Walk, with :func:`read_walk`'s checks and
    messages (``name`` in place of a path), parsed without pandas; None when the text is anything but plain
    comma-separated numbers and empty cells under one header row (quotes, ragged or non-numeric rows, a
    NaN or inf cell, no data rows): :func:`read_walk` then gives its verdict. A quick path only: where it
    answers, it answers exactly as :func:`read_walk` would (``tests/test_walk.py``)."""
    if text.startswith("\ufeff"):
        text = text[1:]
    if not text.isascii() or "\r" in text.replace("\r\n", "\n"):
        return None  # what pandas splits or reads differently from Python (lone CR, non-ASCII digits)
    lines = text.replace("\r\n", "\n").split("\n")
    skip, meta = 0, {}
    while skip < len(lines) and lines[skip].startswith("#"):
        skip += 1
    if skip:
        meta = _parse_header(lines[:skip])
    if skip >= len(lines) or '"' in text:
        return None
    cols = [c.strip() for c in lines[skip].split(",")]
    rows = [r for r in lines[skip + 1 :] if r.strip()]
    if any("_" in r for r in rows):
        return None  # Python reads 1_000 as a number, pandas does not
    if not rows or len(set(cols)) != len(cols) or not all(cols):
        return None
    n = len(cols)
    if any(r.count(",") != n - 1 for r in rows):
        return None  # short rows (pandas pads them) or long ones (pandas refuses them)
    cells = [x.strip() for r in rows for x in r.split(",")]
    try:
        flat = np.array([float(x) if x else math.nan for x in cells], dtype=np.float64)
    except ValueError:
        return None
    table = flat.reshape(len(rows), n)
    empty = np.fromiter((not x for x in cells), dtype=bool, count=len(cells)).reshape(len(rows), n)
    if not np.all(np.isfinite(table) | empty):
        return None  # a NaN or inf written out: read_walk's message names it
    _check_columns(name, cols, False)
    return _walk_from_data(name, skip, {c: np.ascontiguousarray(table[:, k]) for k, c in enumerate(cols)}, meta, part)


def _group_rows(p: Path | str, skip: int, data: dict[str, FloatArray], group: str) -> npt.NDArray[np.bool_] | None:
    cols = GROUPS[group]
    present = [c for c in cols if c in data]
    if not present:
        return None
    if len(present) != len(cols):
        raise WalkFormatError(f"{p}: group {group} needs columns {','.join(cols)}; only {','.join(present)} present")
    filled = np.stack([~np.isnan(data[c]) for c in cols])
    partial = filled.any(axis=0) & ~filled.all(axis=0)
    if partial.any():
        i = int(np.argmax(partial))
        raise WalkFormatError(f"{p}: line {skip + 2 + i} fills only part of {','.join(cols)} (NaN or empty cell)")
    return np.asarray(filled.all(axis=0))


def _walk_from_columns(
    p: Path | str, skip: int, data: dict[str, FloatArray], meta: dict[str, str], part: bool = False
) -> Walk:
    t = data["t"]
    rows = {g: _group_rows(p, skip, data, g) for g in GROUPS}

    def stream(group: str) -> Stream | None:
        r = rows[group]
        if r is None or not r.any():
            return None
        return Stream(t[r], np.stack([data[c][r] for c in GROUPS[group]], axis=1), group)

    acc = stream("acc")
    if acc is None and part:
        acc = Stream(np.empty(0), np.empty((0, 3)), "acc")
    if acc is None:
        raise WalkFormatError(f"{p}: no accelerometer samples (columns ax, ay, az are all empty)")
    gnss = ref = None
    if rows["gnss"] is not None and rows["gnss"].any():
        r = rows["gnss"]
        acc_m = data["acc_m"][r] if "acc_m" in data else None
        gnss = Positions(t[r], data["lat"][r], data["lon"][r], acc_m, "gnss")
    if rows["ref"] is not None and rows["ref"].any():
        r = rows["ref"]
        ref = Positions(t[r], data["ref_lat"][r], data["ref_lon"][r], None, "ref")
    steps = None
    if "ref_step" in data:
        s = data["ref_step"]
        bad = ~np.isnan(s) & (s != 0) & (s != 1)
        if bad.any():
            i = int(np.argmax(bad))
            raise WalkFormatError(f"{p}: ref_step must be 0, 1 or empty; got {float(s[i])!r} at line {skip + 2 + i}")
        steps = t[s == 1]
    return Walk(acc=acc, gyro=stream("gyro"), mag=stream("mag"), gnss=gnss, ref=ref, ref_steps_t_s=steps, meta=meta,
                part=part)  # fmt: skip


# ---------------------------------------------------------------------------------------------- write


def _columns_for(walk: Walk) -> list[str]:
    cols = ["t", *GROUPS["acc"]]
    if walk.gyro is not None:
        cols += GROUPS["gyro"]
    if walk.mag is not None:
        cols += GROUPS["mag"]
    if walk.gnss is not None:
        cols += [*GROUPS["gnss"], "acc_m"]
    if walk.ref is not None:
        cols += GROUPS["ref"]
    if walk.ref_steps_t_s is not None:
        cols.append("ref_step")
    return cols


def walk_table(walk: Walk) -> pd.DataFrame:
    """The walk as the rows of its CSV: one row per distinct timestamp, empty cells as NaN."""
    parts: list[tuple[FloatArray, dict[str, FloatArray]]] = [
        (walk.acc.t_s, dict(zip(GROUPS["acc"], walk.acc.xyz.T, strict=True)))
    ]
    for name in ("gyro", "mag"):
        s: Stream | None = getattr(walk, name)
        if s is not None and len(s):
            parts.append((s.t_s, dict(zip(GROUPS[name], s.xyz.T, strict=True))))
    if walk.gnss is not None and len(walk.gnss):
        g = walk.gnss
        assert g.acc_m is not None
        parts.append((g.t_s, {"lat": g.lat_deg, "lon": g.lon_deg, "acc_m": g.acc_m}))
    if walk.ref is not None and len(walk.ref):
        parts.append((walk.ref.t_s, {"ref_lat": walk.ref.lat_deg, "ref_lon": walk.ref.lon_deg}))
    if walk.ref_steps_t_s is not None and walk.ref_steps_t_s.size:
        parts.append((walk.ref_steps_t_s, {"ref_step": np.ones(walk.ref_steps_t_s.size)}))
    t_all = np.unique(np.concatenate([tp for tp, _ in parts]))
    cols = _columns_for(walk)
    table = {c: np.full(t_all.size, np.nan) for c in cols}
    table["t"] = t_all
    for tp, values in parts:
        idx = np.searchsorted(t_all, tp)
        for c, v in values.items():
            table[c][idx] = v
    return pd.DataFrame(table, columns=cols)


def write_walk(walk: Walk, path: str | os.PathLike[str]) -> None:
    """Write ``walk`` as a walk CSV (lossless: floats are written with round-trip precision), atomically."""
    df = walk_table(walk)
    with atomic_write(path) as fh:
        for k, v in walk.meta.items():
            for piece in v.split("; ") if k == "note" else [v]:
                fh.write(f"# {piece}\n" if k == "note" else f"# {k}: {v}\n")
        df.to_csv(fh, index=False, na_rep="", float_format=None, lineterminator="\n")
