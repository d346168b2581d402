"""WGS-84 latitude/longitude <-> local east/north metres around an origin.

The local frame is a transverse Mercator projection (scale 1) centred on the origin: conformal, so a
heading measured on the ground is the same angle in the frame, and its east/north axes at the origin are
the ENU axes there. Within 50 km of the origin it differs from a tangent-plane ENU by a few centimetres
in distance (scale error < 3e-5) and the forward/inverse round trip is exact to well below a millimetre.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from pyproj import CRS, Transformer

from navpdr.errors import InputError

FloatArray = npt.NDArray[np.float64]

EARTH_RADIUS_M = 6_371_008.8


def check_latlon(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, what: str = "position") -> None:
    """Raise :class:`InputError` unless every latitude is in [-90, 90] and longitude in [-180, 180] degrees."""
    lat = np.asarray(lat_deg, dtype=float).ravel()
    lon = np.asarray(lon_deg, dtype=float).ravel()
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise InputError(f"{what}: latitude/longitude contains NaN or inf")
    if lat.size and (np.abs(lat).max() > 90.0):
        raise InputError(f"{what}: latitude {lat[np.abs(lat).argmax()]:.6g} is outside [-90, 90] degrees")
    if lon.size and (np.abs(lon).max() > 180.0):
        raise InputError(f"{what}: longitude {lon[np.abs(lon).argmax()]:.6g} is outside [-180, 180] degrees")


def _tmerc_params(crs: CRS) -> str:
    """The frame's ``+proj=tmerc ...`` parameters as PROJ writes them (its own number formatting), without
    the CRS-only ``+units``, ``+no_defs`` and ``+type``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "you will likely lose important projection information"
        text = crs.to_proj4()
    return " ".join(p for p in text.split() if not p.startswith(("+units", "+no_defs", "+type")))


@dataclass(frozen=True)
class LocalFrame:
    """A local metric frame: east ``e_m`` and north ``n_m`` in metres from (``lat0_deg``, ``lon0_deg``)."""

    lat0_deg: float
    lon0_deg: float
    _fwd: Any = field(init=False, repr=False, compare=False)
    _inv: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # plain floats: a numpy scalar's repr (np.float64(…)) would end up in the projection string
        object.__setattr__(self, "lat0_deg", float(self.lat0_deg))
        object.__setattr__(self, "lon0_deg", float(self.lon0_deg))
        check_latlon(self.lat0_deg, self.lon0_deg, "frame origin")
        tmerc = _tmerc_params(self.crs)
        # the pipelines Transformer.from_crs("EPSG:4326", crs, always_xy=True) and its inverse resolve to
        # (same definitions, bit-identical results; tests/test_geo.py), built directly: ~0.4 ms instead of
        # ~40 ms of CPU looking operations up in the PROJ database, once per live session's start
        object.__setattr__(self, "_fwd", Transformer.from_pipeline(
            f"+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step {tmerc}"))  # fmt: skip
        object.__setattr__(self, "_inv", Transformer.from_pipeline(
            f"+proj=pipeline +step +inv {tmerc} +step +proj=unitconvert +xy_in=rad +xy_out=deg"))  # fmt: skip

    @property
    def crs(self) -> CRS:
        """The pyproj CRS of the frame (x = east, y = north, metres)."""
        return CRS.from_proj4(
            f"+proj=tmerc +lat_0={self.lat0_deg!r} +lon_0={self.lon0_deg!r} +k=1 +x_0=0 +y_0=0 "
            "+ellps=WGS84 +units=m +no_defs"
        )

    def to_enu(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Latitude/longitude in degrees -> (east, north) metres; arrays of any shape, vectorised."""
        e, n = self._fwd.transform(np.asarray(lon_deg, dtype=float), np.asarray(lat_deg, dtype=float))
        return np.asarray(e, dtype=float), np.asarray(n, dtype=float)

    def to_latlon(self, e_m: npt.ArrayLike, n_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(east, north) metres -> (latitude, longitude) degrees; arrays of any shape, vectorised."""
        lon, lat = self._inv.transform(np.asarray(e_m, dtype=float), np.asarray(n_m, dtype=float))
        return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def haversine_m(lat1: npt.ArrayLike, lon1: npt.ArrayLike, lat2: npt.ArrayLike, lon2: npt.ArrayLike) -> FloatArray:
    """Great-circle distance in metres between points given in degrees (vectorised, spherical Earth)."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp = p2 - p1
    dl = np.radians(np.asarray(lon2, dtype=float) - np.asarray(lon1, dtype=float))
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return np.asarray(2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0))), dtype=float)


def bearing_deg(de_m: npt.ArrayLike, dn_m: npt.ArrayLike) -> FloatArray:
    """Compass bearing in degrees [0, 360) of an (east, north) displacement: 0 = north, 90 = east."""
    return np.asarray(np.degrees(np.arctan2(de_m, dn_m)) % 360.0, dtype=float)


def angle_diff_deg(a_deg: npt.ArrayLike, b_deg: npt.ArrayLike) -> FloatArray:
    """Signed smallest difference a − b in degrees, in [-180, 180)."""
    return np.asarray((np.asarray(a_deg, dtype=float) - np.asarray(b_deg, dtype=float) + 180.0) % 360.0 - 180.0)


def meters_per_degree(lat_deg: float) -> tuple[float, float]:
    """Approximate metres per degree of (latitude, longitude) at ``lat_deg`` (spherical Earth)."""
    m = math.pi * EARTH_RADIUS_M / 180.0
    return m, m * math.cos(math.radians(lat_deg))
