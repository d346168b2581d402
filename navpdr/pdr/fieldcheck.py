"""Does a walk's magnetic field fit its GNSS place? Catching latitude and longitude swapped.

The one property of the Earth's field a phone measures on an ordinary walk without any calibration is its
**horizontal intensity** H (µT): as the walker turns, the field's component in the phone's horizontal plane
(perpendicular to gravity) traces a circle of radius H; a hard-iron offset moves the circle's centre, not its
radius. :func:`horizontal_field` fits that circle, with the field's vertical part, to the magnetometer
(unknowns: offset b (3), H and the vertical Z; residuals |h⊥| − H and h·up + Z for h = m − b, robust least
squares at :data:`FIT_RATE_HZ`), and calls it determined only when

* the fitted horizontal field points in at least :data:`MIN_HEADING_BINS` of twelve 30° sectors (the walk
  turned all the way round), and
* it turns with the gyroscope: over the seconds in which the gyroscope yaws by more than 0.3 rad, the median
  ratio of the field's turn to the gyroscope's lies within :data:`GYRO_TURN_RATIO` (a circle fitted to noise
  around a short arc turns at random).

The dip and the total intensity need the offset along gravity, which a walk that only yaws does not determine
(an unconstrained sphere fit on the shared walks: dip 21-62° where the WMM says 65°, ETH −31° against 64°), so
they are not judged; the declination differs by at most 3.3° between a shared walk's place and its swapped
place, far below a phone's unknown holding offset.

:func:`swapped_latlon` compares H with the World Magnetic Model's at the GNSS place (lat, lon) and at the
swapped place (lon, lat): latitude and longitude look swapped when ``|ln(H / H_wmm)|`` exceeds
``ln`` :data:`H_TOLERANCE` at the GNSS place and not at the swapped one. The tolerance, and what it catches,
are measured by ``python -m bench.swapped_latlon`` (docs/input-validation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize

from navpdr.errors import NavpdrError
from navpdr.walk import Walk

FloatArray = npt.NDArray[np.float64]

#: Rate the magnetometer is decimated to before the circle fit, Hz (neighbouring samples are not independent).
FIT_RATE_HZ = 5.0
#: Fewest seconds of magnetometer samples the check looks at.
MIN_MAG_S = 30.0
#: Fewest of twelve 30° heading sectors the fitted horizontal field must visit.
MIN_HEADING_BINS = 9
#: Samples (at FIT_RATE_HZ) a sector needs to count as visited.
MIN_BIN_SAMPLES = 3
#: Range of the median ratio of the fitted field's turn to the gyroscope's yaw over turning seconds.
GYRO_TURN_RATIO = (0.5, 2.0)
#: Fewest turning seconds (gyroscope yaw > 0.3 rad in 1 s) behind that ratio.
MIN_TURNING_S = 5
#: Factor by which a determined H may differ from the WMM's at the true place: 1.25 × the largest factor of
#: the determined shared real walks (×1.32, an indoor museum trial of IPIN 2023), chosen by bench.swapped_latlon.
H_TOLERANCE = 1.65


@dataclass(frozen=True)
class HorizontalField:
    """The horizontal intensity a walk's magnetometer measured, and how well it is determined.

    ``h_ut`` H (µT); ``sigma_ut`` its 1-σ uncertainty; ``vertical_ut`` the fitted Z (µT, positive down;
    undetermined on a walk that only yaws); ``residual_ut`` RMS of |h⊥| − H; ``heading_bins`` sectors of 30°
    visited; ``gyro_ratio`` median turn ratio (field / gyroscope, nan without gyroscope); ``turning_s`` seconds
    behind it; ``samples`` used; ``determined`` whether H may be judged.
    """

    h_ut: float
    sigma_ut: float
    vertical_ut: float
    residual_ut: float
    heading_bins: int
    gyro_ratio: float
    turning_s: int
    samples: int
    determined: bool

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (µT)."""
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def _fit_circle(m: FloatArray, u: FloatArray) -> tuple[FloatArray, float, float]:
    """(x = [b (3), H, Z], RMS of |h⊥| − H, 1-σ of H) for readings ``m`` (n, 3) µT and unit up ``u`` (n, 3)."""

    def split(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        h = m - x[:3]
        v = np.einsum("ij,ij->i", h, u)
        return h - v[:, None] * u, v

    def residuals(x: FloatArray) -> FloatArray:
        hp, v = split(x)
        return np.concatenate([np.linalg.norm(hp, axis=1) - x[3], v + x[4]])

    b0 = m.mean(axis=0)
    hp0, v0 = split(np.concatenate([b0, [0.0, 0.0]]))
    x0 = np.concatenate([b0, [float(np.linalg.norm(hp0, axis=1).mean()), float(-v0.mean())]])
    sol = optimize.least_squares(residuals, x0, loss="soft_l1", f_scale=2.0, x_scale=10.0)
    x = np.asarray(sol.x, dtype=np.float64)
    r = residuals(x)
    n = m.shape[0]
    rms = float(np.sqrt(np.mean(r[:n] ** 2)))
    jm = np.asarray(sol.jac, dtype=np.float64)
    cov = np.linalg.pinv(jm.T @ jm) * max(float(np.sqrt(np.mean(r**2))), 0.5) ** 2 * 10.0  # ~2 s correlation
    return x, rms, float(math.sqrt(max(cov[3, 3], 0.0)))


def _headings_rad(hp: FloatArray, u: FloatArray) -> FloatArray:
    """Angle (rad) of the horizontal field ``hp`` (n, 3) from the most horizontal device axis, about up ``u``."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(u).mean(axis=0)))] = 1.0
    f = e[None, :] - (u @ e)[:, None] * u
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    r = np.cross(f, u)
    return np.asarray(np.arctan2(np.einsum("ij,ij->i", hp, r), np.einsum("ij,ij->i", hp, f)), dtype=np.float64)


def _gyro_turn_ratio(walk: Walk, t: FloatArray, u: FloatArray, ang: FloatArray) -> tuple[float, int]:
    """Median of (field turn) / (gyroscope yaw) over 1-s steps of ``t`` in which the yaw exceeds 0.3 rad."""
    g = walk.gyro
    if g is None or len(g) < 2:
        return math.nan, 0
    dt = np.diff(g.t_s)
    up_g = np.stack([np.interp(g.t_s, t, u[:, k]) for k in range(3)], axis=1)
    rate = np.einsum("ij,ij->i", g.xyz, up_g)  # rad/s about up, counter-clockwise seen from above
    yaw = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.where(dt < 0.5, dt, 0.0))])
    step = max(1, round(FIT_RATE_HZ))
    psi = np.interp(t[::step], g.t_s, yaw)
    turn = np.angle(np.exp(1j * np.diff(ang[::step])))
    dpsi = np.diff(psi)
    sel = np.abs(dpsi) > 0.3
    if sel.sum() < MIN_TURNING_S:
        return math.nan, int(sel.sum())
    return float(np.median(turn[sel] / dpsi[sel])), int(sel.sum())


def horizontal_field(walk: Walk) -> HorizontalField | None:
    """The horizontal intensity the walk's magnetometer measured (see the module doc); None when the walk has no
    magnetometer, too few seconds of it, or the data cannot be fitted."""
    from navpdr.pdr.attitude import gravity_up
    from navpdr.pdr.magcal import decimate_index

    mag = walk.mag
    if mag is None or len(mag) < 2 or mag.duration_s < MIN_MAG_S:
        return None
    try:
        idx = decimate_index(mag.t_s, FIT_RATE_HZ)
        t, m = mag.t_s[idx], mag.xyz[idx]
        u = gravity_up(walk.acc, t)
        x, rms, sigma = _fit_circle(m, u)
        h = m - x[:3]
        hp = h - np.einsum("ij,ij->i", h, u)[:, None] * u
        ang = _headings_rad(hp, u)
        ratio, turning = _gyro_turn_ratio(walk, t, u, ang)
    except (NavpdrError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None
    if not (np.all(np.isfinite(x)) and math.isfinite(sigma)):
        return None
    counts = np.bincount(((np.degrees(ang) % 360.0) // 30.0).astype(np.intp) % 12, minlength=12)
    bins = int((counts >= MIN_BIN_SAMPLES).sum())
    lo, hi = GYRO_TURN_RATIO
    determined = bool(bins >= MIN_HEADING_BINS and lo <= ratio <= hi and abs(x[3]) > 0)
    return HorizontalField(abs(float(x[3])), sigma, float(x[4]), rms, bins, ratio, turning, int(t.size), determined)


@dataclass(frozen=True)
class PlaceFit:
    """How the measured H fits the WMM at the GNSS place (``lat_deg``, ``lon_deg``) and at the swapped place.

    ``h_gnss_ut`` / ``h_swapped_ut`` the WMM's H there (µT); ``log_gnss`` / ``log_swapped`` ln(H / H_wmm);
    ``swapped`` True when the field fits the swapped place and not the GNSS one.
    """

    lat_deg: float
    lon_deg: float
    field: HorizontalField
    h_gnss_ut: float
    h_swapped_ut: float
    log_gnss: float
    log_swapped: float
    swapped: bool


def place_fit(walk: Walk, tolerance: float = H_TOLERANCE) -> PlaceFit | None:
    """Compare the walk's measured H with the WMM at its median GNSS fix and at that fix swapped; None when the
    walk has no GNSS, the swapped place is off the globe (|longitude| > 90°), the walk's date has no WMM, or
    H is not determined."""
    from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field

    g = walk.gnss
    if g is None or len(g) == 0:
        return None
    lat, lon = float(np.median(g.lat_deg)), float(np.median(g.lon_deg))
    if abs(lon) > 90.0:
        return None
    field = horizontal_field(walk)
    if field is None or not field.determined:
        return None
    when = walk.start_time or UNDATED_EPOCH
    try:
        h_gnss = wmm_field(lat, lon, when)[3]
        h_swap = wmm_field(lon, lat, when)[3]
    except NavpdrError:
        return None
    lg, ls = math.log(field.h_ut / h_gnss), math.log(field.h_ut / h_swap)
    limit = math.log(tolerance)
    return PlaceFit(lat, lon, field, h_gnss, h_swap, lg, ls, abs(lg) > limit >= abs(ls))


def swapped_latlon_message(fit: PlaceFit) -> str:
    """The one-line warning for a walk whose field fits its swapped place (names the problem and the fix)."""
    return (
        f"latitude and longitude look swapped: the magnetic field measured (horizontal {fit.field.h_ut:.1f} µT) "
        f"fits lat,lon = ({fit.lon_deg:.4f}, {fit.lat_deg:.4f}) (WMM {fit.h_swapped_ut:.1f} µT) not "
        f"({fit.lat_deg:.4f}, {fit.lon_deg:.4f}) (WMM {fit.h_gnss_ut:.1f} µT); check the column order"
    )


def screen_swapped_latlon(walk: Walk) -> PlaceFit | None:
    """Issue a :class:`~navpdr.errors.NavpdrWarning` when the walk's latitude and longitude look swapped; the
    comparison (:func:`place_fit`), or None when it could not be made."""
    from navpdr.errors import warn

    fit = place_fit(walk)
    if fit is not None and fit.swapped:
        warn(swapped_latlon_message(fit))
    return fit
