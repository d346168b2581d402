"""The slow GNSS error with a wider spread along the travel direction while the walk is straight (opt-in).

On a straight street an along-track drift of the GNSS error is indistinguishable from a step-length change,
so with an isotropic slow-error model the fixes' along-track swings set the particles' step scale
(docs/server.md, i21l). :class:`AlongTrackGnss` keeps the slow error's covariance as a 2 × 2 matrix P (east,
north; m², common to all particles, as the isotropic model's per-axis variance is) and, while the recent PDR
headings say the walk is straight, lets the Gauss-Markov process's stationary covariance be
σ_b² (I + (k − 1) u uᵀ), u the unit travel direction (east, north) and k =
``MatchConfig.gnss.gnss_along_inflate``; otherwise σ_b² I. An along-track offset is then taken by the slow
error estimate rather than by the scale; after a turn the same error is cross-track and the fixes place it.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

from navpdr.geo import angle_diff_deg
from navpdr.matching.config import Gnss

FloatArray = npt.NDArray[np.float64]

#: No anisotropic fix: the kernel uses the isotropic variance and gain it is given.
ISOTROPIC: FloatArray = np.empty(0, dtype=np.float64)


def _mean_bearing_deg(headings_deg: list[float]) -> float:
    """Circular mean (degrees from north) of bearings in degrees."""
    r = np.radians(np.asarray(headings_deg, dtype=np.float64))
    return math.degrees(math.atan2(float(np.sin(r).sum()), float(np.cos(r).sum())))


class AlongTrackGnss:
    """The slow GNSS error's common 2 × 2 covariance (m², east/north) and the recent PDR headings.

    :meth:`push_heading` takes every step's PDR heading (degrees from north); :meth:`update` turns a fix into
    the kernel's anisotropic terms. ``cfg`` is the matcher's :class:`~navpdr.matching.config.Gnss` part."""

    def __init__(self, cfg: Gnss) -> None:
        self.cfg = cfg
        self.headings_deg: deque[float] = deque(maxlen=2 * cfg.gnss_straight_steps)
        self.cov_m2 = np.full((2, 2), np.nan)  # nan: no fix yet
        self.t_s = math.nan

    def push_heading(self, heading_deg: float) -> None:
        """Remember one step's PDR heading (degrees from north)."""
        self.headings_deg.append(float(heading_deg))

    def straight_bearing_deg(self) -> float:
        """The walk's recent PDR bearing (degrees from north) if the last 2 N steps are straight — the mean
        of the older N and of the newer N differ by less than ``gnss_straight_deg`` — else NaN
        (N = ``gnss_straight_steps``)."""
        h = list(self.headings_deg)
        n = self.cfg.gnss_straight_steps
        if len(h) < 2 * n:
            return math.nan
        old, new = _mean_bearing_deg(h[:n]), _mean_bearing_deg(h[n:])
        if abs(float(angle_diff_deg(old, new))) >= self.cfg.gnss_straight_deg:
            return math.nan
        return _mean_bearing_deg(h)

    def stationary_m2(self, sigma_m: float, bias_deg: float) -> FloatArray:
        """(2, 2) stationary covariance (m²) of the slow error for a fix of standard deviation ``sigma_m``;
        ``bias_deg`` the particles' mean heading bias (PDR − true, degrees), which turns the PDR bearing
        into the travel direction."""
        var_slow = self.cfg.gnss_bias_share * sigma_m * sigma_m
        q = var_slow * np.eye(2)
        bearing = self.straight_bearing_deg()
        if math.isfinite(bearing):
            b = math.radians(bearing - bias_deg)
            u = np.array([math.sin(b), math.cos(b)])
            q += (self.cfg.gnss_along_inflate - 1.0) * var_slow * np.outer(u, u)
        return q

    def update(self, sigma_m: float, t_s: float, bias_deg: float) -> tuple[FloatArray, float]:
        """The kernel's anisotropic terms of a fix at ``t_s`` (seconds) with standard deviation ``sigma_m``:
        (S⁻¹ as xx, xy, yy in 1/m² then the Kalman gain K = P S⁻¹ as xx, xy, yy; the decay φ of the error
        means), and the covariance after the fix. S = P + σ_white² I, P the prior covariance: φ² P_last +
        (1 − φ²) Q, Q from :meth:`stationary_m2`, φ = exp(−Δt/τ); the first fix starts from P = Q."""
        q = self.stationary_m2(sigma_m, bias_deg)
        if np.isfinite(self.cov_m2).all() and math.isfinite(self.t_s):
            phi = math.exp(-max(t_s - self.t_s, 0.0) / self.cfg.gnss_bias_tau_s)
            prior = phi * phi * self.cov_m2 + (1.0 - phi * phi) * q
        else:
            phi, prior = 0.0, q
        var_white = (1.0 - self.cfg.gnss_bias_share) * sigma_m * sigma_m
        s_inv = np.linalg.inv(prior + var_white * np.eye(2))
        gain = prior @ s_inv
        self.cov_m2 = (np.eye(2) - gain) @ prior
        self.cov_m2 = 0.5 * (self.cov_m2 + self.cov_m2.T)
        self.t_s = float(t_s)
        terms = np.array([s_inv[0, 0], s_inv[0, 1], s_inv[1, 1], gain[0, 0], gain[0, 1], gain[1, 1]])
        return terms, phi
