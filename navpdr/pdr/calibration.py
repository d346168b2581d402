"""Magnetometer hard-iron calibration: the study's least-squares sphere fit and M' = M − M_o.

The study minimises J = Σ{|M_i − M_o|² − r²}², linearised as |m|² + a·m_x + b·m_y + c·m_z + d = 0, and
solves the 4×4 normal system A·[a b c d]ᵀ = B with A = Σ x xᵀ for x = (m_x, m_y, m_z, 1) and
B = −Σ x·|m|². Then M_o = −½ (a, b, c) and r² = |M_o|² − d. All values are µT in device axes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import CalibrationError
from navpdr.walk import Stream

FloatArray = npt.NDArray[np.float64]

#: Fewest samples a sphere fit accepts (4 unknowns; a handful more so the fit means something).
MIN_FIT_SAMPLES = 10
#: Condition number of the 4×4 normal matrix above which the system counts as singular (not determined).
MAX_CONDITION = 1e12


@dataclass(frozen=True)
class SphereFit:
    """A fitted hard-iron sphere: ``centre_ut`` M_o (3,) and ``radius_ut`` r in µT, device axes.

    ``residual_ut`` is the RMS of |M_i − M_o| − r over the fitted samples (µT); ``condition`` the condition
    number of the 4×4 normal matrix (large = the samples barely determine the sphere); ``samples`` their count;
    ``source`` where the samples came from (e.g. ``"walk 12.0-60.0 s"``).
    """

    centre_ut: tuple[float, float, float]
    radius_ut: float
    residual_ut: float
    condition: float
    samples: int
    source: str = ""

    @property
    def kind(self) -> str:
        """The calibration kind, as :class:`navpdr.pdr.magcal.MagFit` names its own: ``"sphere"``."""
        return "sphere"

    @property
    def offset_ut(self) -> FloatArray:
        """The hard-iron offset M_o (3,) µT."""
        return np.asarray(self.centre_ut, dtype=np.float64)

    def apply(self, mag_ut: npt.ArrayLike) -> FloatArray:
        """M' = M − M_o for (n, 3) magnetometer samples in µT."""
        return apply_offset(mag_ut, self.centre_ut)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        d = asdict(self)
        d["centre_ut"] = list(self.centre_ut)
        d["kind"] = self.kind
        return d


def normal_system(mag_ut: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The study's 4×4 normal matrix A and right-hand side B (4,) from (n, 3) samples in µT."""
    m = np.asarray(mag_ut, dtype=np.float64).reshape(-1, 3)
    x = np.column_stack([m, np.ones(m.shape[0])])
    sq = np.einsum("ij,ij->i", m, m)
    a = x.T @ x
    b = -(x.T @ sq)
    return a, b


def fit_sphere(mag_ut: npt.ArrayLike, source: str = "") -> SphereFit:
    """Least-squares sphere through (n, 3) magnetometer samples (µT) via the 4×4 normal system.

    Raises :class:`CalibrationError` when there are too few samples, the normal matrix is singular
    (condition number > ``MAX_CONDITION``: the samples lie on a plane or line), or r² ≤ 0.
    """
    m = np.asarray(mag_ut, dtype=np.float64).reshape(-1, 3)
    where = f" ({source})" if source else ""
    if m.shape[0] < MIN_FIT_SAMPLES:
        raise CalibrationError(
            f"sphere fit needs at least {MIN_FIT_SAMPLES} magnetometer samples, got {m.shape[0]}{where}; "
            "choose a longer --mag-calibration window"
        )
    a, b = normal_system(m)
    cond = float(np.linalg.cond(a))
    if not math.isfinite(cond) or cond > MAX_CONDITION:
        raise CalibrationError(
            f"degenerate sphere fit{where}: the magnetometer samples do not span 3-D (condition number "
            f"{cond:.3g}); calibrate on a figure-eight recording"
        )
    sol = np.linalg.solve(a, b)
    centre = -0.5 * sol[:3]
    r2 = float(centre @ centre - sol[3])
    if not r2 > 0.0:
        raise CalibrationError(f"degenerate sphere fit{where}: r² = {r2:.3g} µT² is not positive; use a figure-eight")
    r = math.sqrt(r2)
    resid = float(np.sqrt(np.mean((np.linalg.norm(m - centre, axis=1) - r) ** 2)))
    c = (float(centre[0]), float(centre[1]), float(centre[2]))
    return SphereFit(c, r, resid, cond, int(m.shape[0]), source)


def apply_offset(mag_ut: npt.ArrayLike, centre_ut: npt.ArrayLike) -> FloatArray:
    """M' = M − M_o: subtract the hard-iron offset (3,) from (n, 3) samples, µT."""
    m = np.asarray(mag_ut, dtype=np.float64).reshape(-1, 3)
    return np.asarray(m - np.asarray(centre_ut, dtype=np.float64).reshape(1, 3), dtype=np.float64)


def fit_stream_window(mag: Stream, t0_s: float, t1_s: float, what: str = "walk") -> SphereFit:
    """Sphere fit on the magnetometer samples with t0_s <= t < t1_s (seconds, the stream's time base)."""
    if not t1_s > t0_s:
        raise CalibrationError(f"magnetometer calibration window {t0_s:g}:{t1_s:g} s is empty; give START:END")
    if len(mag) == 0 or t1_s <= mag.t_s[0] or t0_s > mag.t_s[-1]:
        span = f"{mag.t_s[0]:.1f}-{mag.t_s[-1]:.1f} s" if len(mag) else "no samples"
        raise CalibrationError(
            f"magnetometer calibration window {t0_s:g}:{t1_s:g} s lies outside the magnetometer samples of the {what} "
            f"({span}); give a window inside them"
        )
    w = mag.window(t0_s, t1_s)
    return fit_sphere(w.xyz, f"{what} {t0_s:.1f}-{t1_s:.1f} s")
