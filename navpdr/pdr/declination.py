"""Magnetic declination (and the WMM field) for the heading correction ψ = ψ' − D.

Conventions, made explicit because the sources differ:

* navpdr's :class:`Declination` carries ``west_deg``, the study's D: **west-positive** (GSI's convention for
  Japan, where magnetic north lies west of true north; 7.83° at the study's start point);
* the World Magnetic Model (``pygeomag``) reports declination **east-positive**; ``west_deg = −east``.

Sources: a GSI 2020 grid file (``lon,lat,mag,mesh_code``; one row per 2nd-level mesh cell centre, 5′ × 7.5′,
``mag`` westward declination in degrees), read from a path the user gives; the WMM for the walk's date; or a
fixed value.
"""

from __future__ import annotations

import functools
import os
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from navpdr._io import require_file
from navpdr.errors import ConfigError, InputError
from navpdr.geo import check_latlon

FloatArray = npt.NDArray[np.float64]

#: GSI 2nd-level mesh cell size: 5′ of latitude by 7.5′ of longitude, degrees.
MESH_DLAT_DEG = 1.0 / 12.0
MESH_DLON_DEG = 1.0 / 8.0
#: WMM coefficient files shipped with pygeomag and the years they cover [start, end).
WMM_MODELS: tuple[tuple[float, float, str], ...] = (
    (2010.0, 2015.0, "WMM_2010.COF"),
    (2015.0, 2020.0, "WMM_2015v2.COF"),
    (2020.0, 2025.0, "WMM_2020.COF"),
    (2025.0, 2030.0, "WMM_2025.COF"),
)
#: The date-time an undated walk is taken at for the WMM (the WMM2025 epoch): a fixed date, not today's, so
#: the same walk gives the same declination, and so the same headings and matches, whenever it is processed.
UNDATED_EPOCH = datetime(2025, 1, 1, tzinfo=UTC)


@dataclass(frozen=True)
class Declination:
    """D for the heading: ``west_deg`` degrees, west-positive; ``source`` ("gsi", "wmm", "fixed") and ``detail``."""

    west_deg: float
    source: str
    detail: str = ""

    @property
    def east_deg(self) -> float:
        """The same declination east-positive (WMM convention), degrees."""
        return -self.west_deg

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {**asdict(self), "east_deg": self.east_deg}


# ------------------------------------------------------------------------------------------------ GSI


@dataclass(frozen=True, eq=False)
class GsiGrid:
    """A GSI declination grid: cell centres ``lat_deg``/``lon_deg`` (degrees), ``west_deg`` and ``mesh_code``."""

    lat_deg: FloatArray
    lon_deg: FloatArray
    west_deg: FloatArray
    mesh_code: npt.NDArray[np.int64]
    path: str = ""

    def nearest(self, lat_deg: float, lon_deg: float) -> tuple[float, int, float]:
        """(west_deg, mesh_code, distance in cells) of the cell whose centre is nearest (Chebyshev, in cells)."""
        check_latlon(lat_deg, lon_deg, "declination position")
        d = np.maximum(np.abs(self.lat_deg - lat_deg) / MESH_DLAT_DEG, np.abs(self.lon_deg - lon_deg) / MESH_DLON_DEG)
        i = int(np.argmin(d))
        return float(self.west_deg[i]), int(self.mesh_code[i]), float(d[i])

    def declination(self, lat_deg: float, lon_deg: float) -> Declination:
        """D at a point: the nearest mesh cell's value; :class:`ConfigError` when the point is off the grid."""
        west, code, dist = self.nearest(lat_deg, lon_deg)
        if dist > 1.0:
            raise ConfigError(
                f"{lat_deg:.4f} N, {lon_deg:.4f} E is outside the GSI declination grid {self.path} "
                "(it covers Japan); use --wmm or --declination DEG"
            )
        return Declination(west, "gsi", f"mesh {code} ({Path(self.path).name})")


@functools.lru_cache(maxsize=4)
def _load_grid(path: str) -> GsiGrid:
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable GSI declination CSV ({str(exc).splitlines()[0]})") from None
    df.columns = [str(c).strip() for c in df.columns]
    need = ["lon", "lat", "mag", "mesh_code"]
    missing = [c for c in need if c not in df.columns]
    if missing or df.empty:
        raise InputError(f"{path}: a GSI declination grid needs columns {','.join(need)} and rows; missing {missing}")
    try:
        arr = {c: df[c].to_numpy(dtype=np.float64) for c in need}
    except ValueError:
        raise InputError(f"{path}: non-numeric values in the GSI declination grid") from None
    if not all(np.all(np.isfinite(v)) for v in arr.values()):
        raise InputError(f"{path}: empty or NaN cells in the GSI declination grid")
    return GsiGrid(arr["lat"], arr["lon"], arr["mag"], arr["mesh_code"].astype(np.int64), path)


def load_gsi_grid(path: str | os.PathLike[str]) -> GsiGrid:
    """Read a GSI declination grid CSV (``lon,lat,mag,mesh_code``; ``mag`` west-positive degrees)."""
    p = require_file(path, "GSI declination grid")
    return _load_grid(str(p.resolve()))


# ------------------------------------------------------------------------------------------------ WMM


def decimal_year(when: datetime) -> float:
    """Decimal year of a date-time (naive = UTC)."""
    w = when if when.tzinfo else when.replace(tzinfo=UTC)
    y0 = datetime(w.year, 1, 1, tzinfo=UTC)
    y1 = datetime(w.year + 1, 1, 1, tzinfo=UTC)
    return w.year + (w - y0).total_seconds() / (y1 - y0).total_seconds()


def wmm_model_file(year: float) -> str:
    """The pygeomag coefficient file whose life span covers ``year``; :class:`ConfigError` outside 2010–2030."""
    for start, end, name in WMM_MODELS:
        if start <= year < end:
            return name
    raise ConfigError(
        f"no World Magnetic Model covers {year:.2f} (available 2010.0-2030.0); give --declination DEG instead"
    )


@functools.lru_cache(maxsize=8)
def _geomag(name: str) -> Any:
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=f"wmm/{name}")


def wmm_field(lat_deg: float, lon_deg: float, when: datetime) -> tuple[float, float, float, float]:
    """World Magnetic Model at sea level: (declination_deg_east, inclination_deg, total_ut, horizontal_ut).

    Declination east-positive (degrees), inclination positive downward (degrees), intensities in µT. The model
    epoch is the one whose life span covers ``when`` (UTC).
    """
    check_latlon(lat_deg, lon_deg, "WMM position")
    year = decimal_year(when)
    res = _geomag(wmm_model_file(year)).calculate(glat=float(lat_deg), glon=float(lon_deg), alt=0.0, time=year)
    return float(res.d), float(res.i), float(res.f) / 1000.0, float(res.h) / 1000.0


def wmm_declination(lat_deg: float, lon_deg: float, when: datetime | None) -> Declination:
    """D (west-positive) from the WMM at the walk's date; an undated walk uses :data:`UNDATED_EPOCH` (and says
    so)."""
    dated = when is not None
    w = when if when is not None else UNDATED_EPOCH
    east, _, _, _ = wmm_field(lat_deg, lon_deg, w)
    year = decimal_year(w)
    note = "" if dated else f", walk undated: {UNDATED_EPOCH.date().isoformat()}"
    return Declination(-east, "wmm", f"{wmm_model_file(year)[:-4]} at {year:.2f}{note}")


def fixed_declination(west_deg: float) -> Declination:
    """A user-given D, west-positive degrees (must lie in [-90, 90])."""
    if not -90.0 <= west_deg <= 90.0:
        raise ConfigError(f"declination {west_deg} degrees is out of range; give a value in [-90, 90] (west-positive)")
    return Declination(float(west_deg), "fixed", "given")
