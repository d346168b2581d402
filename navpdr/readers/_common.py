"""Helpers shared by the readers: folder-or-zip sources, numeric table parsing and walk-format cleaning.

Every reader turns a recording into a :class:`~navpdr.walk.Walk` and says what it changed in ``walk.meta``
(``source``, ``device``, ``t0_unix_s`` and one ``converted`` item per change). :class:`WalkBuilder` does the
cleaning the walk format requires — rows with NaN dropped, a stream sorted by time, repeated timestamps
dropped (the first sample at a timestamp is kept), all streams shifted together when one would start
before t = 0 — and records each such fix as a ``converted`` note.
"""

from __future__ import annotations

import io
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import numpy as np
import numpy.typing as npt
import pandas as pd

from navpdr.errors import InputError, WalkFormatError, warn
from navpdr.walk import FloatArray, Positions, Stream, Walk, check_units

#: How deep below a folder source the readers look for files (the export's own folder and one below).
MAX_DEPTH = 2


# ---------------------------------------------------------------------------------------------- sources


class Source:
    """A recording given as a folder or a zip archive: its files by relative POSIX path, read as bytes."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._zip: zipfile.ZipFile | None = None
        if path.is_dir():
            self.files = sorted(_list_files(path, MAX_DEPTH))
        elif path.is_file() and zipfile.is_zipfile(path):
            try:
                self._zip = zipfile.ZipFile(path)
                self.files = sorted(i.filename for i in self._zip.infolist() if not i.is_dir())
            except (zipfile.BadZipFile, OSError, EOFError) as exc:
                raise WalkFormatError(f"{path}: not a readable zip archive ({exc}); is it truncated?") from None
        elif path.is_file() and path.suffix.lower() == ".zip":
            raise WalkFormatError(f"{path}: not a readable zip archive (truncated or corrupt); export it again")
        else:
            raise InputError(f"{path}: expected a folder or a zip archive of an export")

    def find(self, *names: str) -> str | None:
        """The path of the first file whose base name matches one of ``names`` (case-insensitive), or None.

        Raises :class:`InputError` when a name matches files in several folders (several recordings).
        """
        for name in names:
            hits = [f for f in self.files if PurePosixPath(f).name.lower() == name.lower()]
            if len(hits) > 1:
                folders = ", ".join(str(PurePosixPath(h).parent) for h in hits[:4])
                raise InputError(
                    f"{self.path}: {name} occurs in several folders ({folders}…); import one recording at a time"
                )
            if hits:
                hit = hits[0]
                top = PurePosixPath(hit).parts[0]
                if len(PurePosixPath(hit).parts) > 1 and len(self.data_folders - {top, "meta"}) > 0:
                    others = ", ".join(sorted(self.data_folders - {top})[:4])
                    raise InputError(f"{self.path}: holds several recordings ({top}, {others}…); import one of them")
                return hit
        return None

    @property
    def data_folders(self) -> set[str]:
        """Top-level subfolders that hold data files (.csv, .txt, .log)."""
        return {
            PurePosixPath(f).parts[0]
            for f in self.files
            if len(PurePosixPath(f).parts) > 1 and PurePosixPath(f).suffix.lower() in {".csv", ".txt", ".log"}
        }

    def require(self, *names: str, what: str) -> str:
        """Like :meth:`find` but raises :class:`WalkFormatError` naming ``what`` when nothing matches."""
        hit = self.find(*names)
        if hit is None:
            raise WalkFormatError(f"{self.path}: no {' or '.join(names)} ({what}) in this export")
        return hit

    def read_bytes(self, rel: str) -> bytes:
        """The content of file ``rel``."""
        if self._zip is None:
            return (self.path / rel).read_bytes()
        try:
            return self._zip.read(rel)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
            raise WalkFormatError(f"{self.path}: cannot read {rel} from the zip ({exc}); is it truncated?") from None

    def head(self, rel: str, n_bytes: int = 4096) -> str:
        """The first ``n_bytes`` of file ``rel`` as text (for format detection)."""
        try:
            if self._zip is None:
                with open(self.path / rel, "rb") as fh:
                    data = fh.read(n_bytes)
            else:
                with self._zip.open(rel) as fh:
                    data = fh.read(n_bytes)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
            raise WalkFormatError(f"{self.path}: cannot read {rel} ({exc}); is the zip truncated?") from None
        return data.decode("utf-8-sig", errors="replace")

    def text(self, rel: str) -> str:
        """File ``rel`` decoded as UTF-8 (undecodable bytes replaced; a BOM dropped)."""
        return self.read_bytes(rel).decode("utf-8-sig", errors="replace")

    def close(self) -> None:
        """Close the zip archive, if any."""
        if self._zip is not None:
            self._zip.close()

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _list_files(root: Path, depth: int) -> list[str]:
    """Relative POSIX paths of the files at most ``depth`` levels below ``root`` (hidden entries skipped)."""
    out: list[str] = []
    for p in root.iterdir():
        if p.name.startswith("."):
            continue
        if p.is_file():
            out.append(p.name)
        elif p.is_dir() and depth > 1:
            out += [f"{p.name}/{f}" for f in _list_files(p, depth - 1)]
    return out


def head_text(path: Path, n_bytes: int = 4096) -> str:
    """The first ``n_bytes`` of a file as text (for format detection)."""
    with open(path, "rb") as fh:
        return fh.read(n_bytes).decode("utf-8-sig", errors="replace")


# ----------------------------------------------------------------------------------------------- tables


def read_table(
    data: str | bytes | Path,
    what: str,
    *,
    sep: str = ",",
    header: int | None = 0,
    comment: str | None = None,
) -> pd.DataFrame:
    """Parse a numeric CSV into a DataFrame of float64 (non-numeric cells become NaN).

    Raises :class:`WalkFormatError` naming ``what`` when the text is empty or not a table.
    """
    buf: io.StringIO | io.BytesIO | Path
    if isinstance(data, str):
        buf = io.StringIO(data)
    elif isinstance(data, bytes):
        buf = io.BytesIO(data)
    else:
        buf = data
    try:
        df = pd.read_csv(
            buf,
            sep=sep,
            header=header,
            comment=comment,
            skipinitialspace=True,
            engine="c" if len(sep) == 1 or sep == r"\s+" else "python",
            dtype=str,  # numbers are converted by to_float: exactly, on every pandas version
        )
    except pd.errors.EmptyDataError:
        raise WalkFormatError(f"{what}: empty file (no data rows)") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WalkFormatError(f"{what}: not a readable table ({first})") from None
    if df.empty:
        raise WalkFormatError(f"{what}: header but no data rows")
    if header is not None:
        df.columns = [str(c).strip().strip('"') for c in df.columns]
    return to_float(df)


def to_float(df: pd.DataFrame) -> pd.DataFrame:
    """Cells of ``df`` (text) as float64, correctly rounded like Python's float(); non-numbers -> NaN."""
    cols: dict[object, FloatArray] = {}
    for c in df.columns:
        values = df[c].to_numpy(dtype=object)
        try:
            cols[c] = values.astype(np.float64)
        except (ValueError, TypeError):
            as_num = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=np.float64)
            ok = ~np.isnan(as_num)
            exact = np.full(len(values), np.nan)
            exact[ok] = values[ok].astype(np.float64)
            cols[c] = exact
    return pd.DataFrame(cols, index=df.index, columns=df.columns)


def column(df: pd.DataFrame, name: str, what: str) -> FloatArray:
    """Column ``name`` of ``df`` as float64, or a :class:`WalkFormatError` naming the missing column."""
    if name not in df.columns:
        raise WalkFormatError(f"{what}: no column {name!r} (columns: {', '.join(map(str, df.columns))})")
    return np.asarray(df[name].to_numpy(dtype=np.float64))


# -------------------------------------------------------------------------------------------- cleaning


@dataclass
class WalkBuilder:
    """Collects metadata and conversion notes while a reader builds a walk; cleans streams on the way.

    ``source`` names the format, ``path`` the recording (used in error messages).
    """

    source: str
    path: Path
    meta: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.meta = {"source": self.source, **self.meta}

    def note(self, text: str) -> None:
        """Record one change the reader made (a ``converted`` metadata item)."""
        self.notes.append(text)

    def _order(self, t_s: FloatArray, good: npt.NDArray[np.bool_], name: str) -> npt.NDArray[np.intp]:
        """Indices of the rows to keep: finite rows, sorted by time, first of each repeated timestamp."""
        n_bad = int((~good).sum())
        if n_bad:
            self.note(f"{name}: dropped {n_bad} row(s) with a missing or non-finite value")
        idx = np.flatnonzero(good)
        tt = t_s[idx]
        if tt.size > 1 and np.any(np.diff(tt) < 0):
            n_back = int((np.diff(tt) < 0).sum())
            order = np.argsort(tt, kind="stable")
            idx, tt = idx[order], tt[order]
            self.note(f"{name}: sorted by time ({n_back} backward step(s) in the log)")
        if tt.size > 1:
            keep = np.concatenate([[True], np.diff(tt) > 0])
            n_dup = int((~keep).sum())
            if n_dup:
                idx = idx[keep]
                self.note(f"{name}: dropped {n_dup} sample(s) repeating the previous timestamp (kept the first)")
        return idx

    def stream(self, t_s: npt.ArrayLike, xyz: npt.ArrayLike, name: str) -> Stream | None:
        """A cleaned :class:`Stream` (None when no valid sample is left). ``xyz`` must already be converted."""
        t = np.asarray(t_s, dtype=np.float64)
        v = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        good = np.isfinite(t) & np.isfinite(v).all(axis=1)
        if name == "acc":
            zero = good & (v == 0.0).all(axis=1)
            if zero.any():
                self.note(f"acc: dropped {int(zero.sum())} all-zero sample(s) (sensor not yet delivering)")
                good &= ~zero
        if name == "mag" and good.any() and (v[good] == 0.0).all():
            self.note(f"mag: dropped, all {int(good.sum())} samples are 0 µT (no magnetometer or it was off)")
            return None
        idx = self._order(t, good, name)
        if idx.size == 0:
            return None
        return Stream(t[idx], v[idx], name)

    def positions(
        self,
        t_s: npt.ArrayLike,
        lat_deg: npt.ArrayLike,
        lon_deg: npt.ArrayLike,
        acc_m: npt.ArrayLike | None,
        name: str,
    ) -> Positions | None:
        """Cleaned :class:`Positions` in degrees (None when none is left); a NaN accuracy stays unknown."""
        t = np.asarray(t_s, dtype=np.float64)
        lat = np.asarray(lat_deg, dtype=np.float64)
        lon = np.asarray(lon_deg, dtype=np.float64)
        acc = np.full(t.size, np.nan) if acc_m is None else np.asarray(acc_m, dtype=np.float64).copy()
        good = np.isfinite(t) & np.isfinite(lat) & np.isfinite(lon)
        bad_acc = ~np.isnan(acc) & (~np.isfinite(acc) | (acc < 0))
        if bad_acc.any():
            acc[bad_acc] = np.nan
            self.note(f"{name}: {int(bad_acc.sum())} negative or infinite accuracy value(s) set to unknown")
        out_of_range = good & ((np.abs(lat) > 90) | (np.abs(lon) > 180) | ((lat == 0) & (lon == 0)))
        if out_of_range.any():
            self.note(f"{name}: dropped {int(out_of_range.sum())} fix(es) outside the globe or at 0,0")
            n_bad, n_all = int(out_of_range.sum()), int(good.sum())
            warn(
                f"{self.path}: dropped {n_bad} of {n_all} {name} fixes outside the globe or at 0,0"
                + ("; check the latitude/longitude unit" if n_bad == n_all else "")
            )
            good &= ~out_of_range
        idx = self._order(t, good, name)
        if idx.size == 0:
            return None
        return Positions(t[idx], lat[idx], lon[idx], acc[idx], name)

    def steps(self, t_s: npt.ArrayLike) -> FloatArray:
        """Ground-truth step times, seconds: finite, sorted, each timestamp once."""
        t = np.asarray(t_s, dtype=np.float64)
        idx = self._order(t, np.isfinite(t), "ref_step")
        return np.asarray(t[idx], dtype=np.float64)

    def build(
        self,
        acc: Stream | None,
        gyro: Stream | None = None,
        mag: Stream | None = None,
        gnss: Positions | None = None,
        ref: Positions | None = None,
        ref_steps_t_s: FloatArray | None = None,
    ) -> Walk:
        """The walk, with ``converted`` notes in its metadata, checked for plausible units.

        Times are shifted, when needed, so that the earliest sample of any stream is at t >= 0.
        """
        if acc is None:
            raise WalkFormatError(f"{self.path}: no usable accelerometer samples")
        starts = [float(s.t_s[0]) for s in (acc, gyro, mag, gnss, ref) if s is not None and len(s)]
        if ref_steps_t_s is not None and ref_steps_t_s.size:
            starts.append(float(ref_steps_t_s[0]))
        if min(starts) < 0:
            shift = -min(starts)
            acc, gyro, mag = (_shift_stream(s, shift) for s in (acc, gyro, mag))
            gnss, ref = (_shift_positions(p, shift) for p in (gnss, ref))
            ref_steps_t_s = None if ref_steps_t_s is None else ref_steps_t_s + shift
            if "t0_unix_s" in self.meta:
                self.meta["t0_unix_s"] = f"{float(self.meta['t0_unix_s']) - shift:.6f}"
            self.note(f"time: all streams shifted by +{shift:.6f} s so that none starts before t = 0")
            assert acc is not None
        meta = dict(self.meta)
        if self.notes:
            meta["converted"] = "; ".join(self.notes)
        walk = Walk(acc=acc, gyro=gyro, mag=mag, gnss=gnss, ref=ref, ref_steps_t_s=ref_steps_t_s, meta=meta)
        try:
            check_units(walk)
        except WalkFormatError as exc:
            raise WalkFormatError(f"{self.path}: {exc}") from None
        return walk


def _shift_stream(s: Stream | None, shift_s: float) -> Stream | None:
    return None if s is None else Stream(s.t_s + shift_s, s.xyz, s.name)


def _shift_positions(p: Positions | None, shift_s: float) -> Positions | None:
    return None if p is None else Positions(p.t_s + shift_s, p.lat_deg, p.lon_deg, p.acc_m, p.name)
