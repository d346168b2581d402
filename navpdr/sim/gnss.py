"""Simulated GNSS: 1 Hz fixes with a time-correlated error, a reported accuracy, dropouts and an outage.

Error per axis (east, north): a second-order Gauss-Markov process (two cascaded first-order stages with
time constant ``tau_s``/2, normalised to standard deviation sigma, a per-walk environment factor of
``gnss_sigma_m``): smooth like a phone's filtered fixes, whose error wanders by metres over tens of seconds
but changes little from one second to the next; plus white noise of 0.03 sigma. After a
dropout the error is inflated (x(1 + 1.5·e^(-Δt/5 s))) while the receiver re-acquires. The reported
``acc_m`` is the 68 % horizontal radius of that error model (1.5 sigma, ×1.5 at most while re-acquiring)
with a slow ±15 % fluctuation, rounded to 0.1 m. Urban-canyon dropouts arrive as a Poisson process
(``dropouts_per_min``) lasting 2–12 s; from ``until_s`` on there are no fixes at all.

Stress options: ``lag_s`` reports at each fix time the position ``lag_s`` seconds older; ``smoothing_s`` runs a
first-order low-pass (time constant ``smoothing_s``) over the 1 Hz reported positions, as a receiver that
smooths more than the error model above. ``err_m`` stays the error model's: lag and smoothing come on top.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.signal import lfilter

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GnssFixes:
    """Fix times ``t_s`` (n,) seconds, noisy positions ``xy_m`` (n, 2) frame metres, ``acc_m`` (n,) metres,
    and the true error ``err_m`` (n, 2) east/north metres; ``dropouts_s`` (k, 2) [start, end) seconds."""

    t_s: FloatArray
    xy_m: FloatArray
    acc_m: FloatArray
    err_m: FloatArray
    dropouts_s: FloatArray


def _gauss_markov(rng: np.random.Generator, n: int, dt_s: float, tau_s: float) -> FloatArray:
    """First-order Gauss-Markov (AR(1)) sequence, unit variance, started in its stationary state."""
    rho = float(np.exp(-dt_s / tau_s))
    e = rng.standard_normal(n) * np.sqrt(1.0 - rho**2)
    e[0] = rng.standard_normal()
    return np.asarray(lfilter([1.0], [1.0, -rho], e), dtype=float)


def _gauss_markov2(rng: np.random.Generator, n: int, dt_s: float, tau_s: float) -> FloatArray:
    """Second-order Gauss-Markov sequence (AR(1) filtered by the same AR(1)), unit variance.

    A burn-in of 10 time constants puts it in its stationary state."""
    rho = float(np.exp(-dt_s / tau_s))
    burn = int(np.ceil(10 * tau_s / dt_s))
    e = rng.standard_normal(n + burn)
    x = lfilter([1.0], [1.0, -rho], lfilter([1.0], [1.0, -rho], e))[burn:]
    var = (1 + rho**2) / (1 - rho**2) ** 3  # variance of white noise through two AR(1) stages
    return np.asarray(x / np.sqrt(var), dtype=float)


def simulate_gnss(
    true_xy_at: Callable[[FloatArray], FloatArray],
    t_end_s: float,
    rng: np.random.Generator,
    *,
    sigma_m: float,
    tau_s: float,
    dropouts_per_min: float,
    until_s: float | None,
    lag_s: float = 0.0,
    smoothing_s: float = 0.0,
) -> GnssFixes:
    """Fixes at 1 Hz from a random sub-second offset up to ``min(t_end_s, until_s)``.

    ``true_xy_at(t)`` returns the (n, 2) true frame positions (metres) at times ``t`` (seconds).
    """
    env = rng.uniform(0.7, 1.3)
    sig = sigma_m * env
    t0 = round(float(rng.uniform(0.05, 0.95)), 3)
    stop = t_end_s if until_s is None else min(t_end_s, until_s)
    n_all = max(0, int(np.floor(t_end_s - t0)) + 1)
    t = np.asarray(np.round(t0 + np.arange(n_all, dtype=np.float64), 3), dtype=np.float64)
    # dropouts over the whole recording (drawn before the cut so the schedule does not depend on until_s)
    n_drop = rng.poisson(dropouts_per_min * t_end_s / 60.0)
    d_start = np.sort(rng.uniform(0.0, t_end_s, n_drop))
    d_len = rng.uniform(2.0, 12.0, n_drop)
    drops = np.column_stack([d_start, d_start + d_len])
    gm = np.column_stack([_gauss_markov2(rng, n_all, 1.0, tau_s / 2.0) for _ in range(2)])
    white = rng.standard_normal((n_all, 2)) * 0.03
    acc_fluct = 1.0 + 0.15 * _gauss_markov(rng, n_all, 1.0, 20.0)
    in_drop = np.zeros(n_all, dtype=bool)
    since = np.full(n_all, np.inf)
    for a, b in drops:
        in_drop |= (t >= a) & (t < b)
        after = t >= b
        since[after] = np.minimum(since[after], t[after] - b)
    inflate = 1.0 + 1.5 * np.exp(-since / 5.0)
    err = (gm + white) * (sig * inflate)[:, None]
    acc = np.round(1.5 * sig * np.minimum(inflate, 1.5) * np.clip(acc_fluct, 0.5, 1.5), 1)
    acc = np.maximum(acc, 0.5) if sigma_m > 0 else np.zeros(n_all)
    keep = ~in_drop & (t <= stop) & (t <= t_end_s)
    if lag_s == 0.0 and smoothing_s == 0.0:
        t, err, acc = t[keep], err[keep], acc[keep]
        xy = np.asarray(true_xy_at(t), dtype=np.float64).reshape(-1, 2) + err
        return GnssFixes(t, xy, acc, err, drops.reshape(-1, 2))
    xy = np.asarray(true_xy_at(t - lag_s), dtype=np.float64).reshape(-1, 2) + err
    if smoothing_s > 0.0 and len(t):  # the receiver's filter runs on every epoch, dropouts included
        a = 1.0 - float(np.exp(-1.0 / smoothing_s))
        xy = lfilter([a], [1.0, a - 1.0], xy - xy[0], axis=0) + xy[0]
    t, err, acc, xy = t[keep], err[keep], acc[keep], xy[keep]
    return GnssFixes(t, xy, acc, err, drops.reshape(-1, 2))
