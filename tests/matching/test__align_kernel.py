"""The banded compiled forward–backward equals a dense numpy forward–backward of the same model."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from navpdr.matching._align_kernel import forward_backward, move_kernels

FloatArray = npt.NDArray[np.float64]
_GH_Z, _GH_W = np.polynomial.hermite_e.hermegauss(9)
_GH_W = _GH_W / _GH_W.sum()


def _dense(
    s: FloatArray,
    bearing: FloatArray,
    want: FloatArray,
    kern: FloatArray,
    alpha0: FloatArray,
    kappa: float,
    floor: float,
) -> tuple[FloatArray, FloatArray]:
    """Textbook forward–backward over all cells (absorbing end), heading emission only."""
    n, k_steps = s.size, want.size
    emis = floor + (1 - floor) * np.exp(kappa * (np.cos(bearing[None, :] - want[:, None]) - 1.0))  # (K, n)
    trans = np.zeros((k_steps, n, n))
    for k in range(k_steps):
        for i in range(n):
            for j, w in enumerate(kern[k]):
                trans[k, i, min(i + j, n - 1)] += w
    fwd = np.zeros((k_steps + 1, n))
    fwd[0] = alpha0 / alpha0.sum()
    for k in range(k_steps):
        p = (fwd[k] @ trans[k]) * emis[k]
        fwd[k + 1] = p / p.sum()
    beta = np.ones(n)
    mean = np.zeros(k_steps + 1)
    sq = np.zeros(k_steps + 1)
    for k in range(k_steps, -1, -1):
        post = fwd[k] * beta
        post /= post.sum()
        mean[k], sq[k] = post @ s, post @ (s * s)
        if k:
            beta = trans[k - 1] @ (emis[k - 1] * beta)
            beta /= beta.max()
    return mean, sq


def _l_path(n: int, grid_m: float) -> tuple[FloatArray, FloatArray]:
    """Cells of an L: north for the first half, then east (bearing radians)."""
    s = np.arange(n) * grid_m
    return s, np.where(s < s[-1] / 2, 0.0, math.pi / 2)


def test_banded_equals_dense_on_an_l_turn_with_a_scale_error() -> None:
    grid, n, k_steps = 0.5, 120, 60
    s, bearing = _l_path(n, grid)
    length = np.full(k_steps, 0.7)
    true_arc = np.cumsum(length * 0.9)  # the walker's steps are 10 % shorter than the PDR says
    want = np.where(true_arc < s[-1] / 2, 0.0, math.pi / 2)
    mu = length * 1.0
    kern = move_kernels(mu, np.hypot(0.05 * mu, 0.05), grid, 0.02, _GH_Z, _GH_W)
    alpha0 = np.exp(-0.5 * (s / 2.0) ** 2) + 1e-300
    kappa = 1.0 / math.radians(14.0) ** 2
    none = np.full(k_steps, np.nan)
    zeros = np.zeros(k_steps)
    mean, sq, evidence = forward_backward(
        s, np.cos(bearing), np.sin(bearing), np.zeros((1, 2)), want, kern, alpha0 / alpha0.sum(), kappa, 0.02,
        zeros, zeros, none, 1e-3, zeros, 0.0, np.ones(n), np.zeros(k_steps, np.bool_),
    )  # fmt: skip
    ref_mean, ref_sq = _dense(s, bearing, want, kern, alpha0, kappa, 0.02)
    np.testing.assert_allclose(mean, ref_mean, atol=1e-9)
    np.testing.assert_allclose(sq, ref_sq, rtol=1e-9, atol=1e-9)
    assert math.isfinite(evidence) and evidence < 0
    # the turn pins the step where the heading turns onto the corner (30 m), despite the scale error
    turn_step = int(np.argmax(want > 0))
    assert abs(mean[turn_step + 1] - s[-1] / 2) < 1.0


def test_move_kernels_rows_are_distributions_with_the_right_mean() -> None:
    mu = np.array([0.0, 0.35, 0.7, 1.4])
    sig = np.hypot(0.05 * mu, 0.05)
    kern = move_kernels(mu, sig, 0.25, 0.0, _GH_Z, _GH_W)
    np.testing.assert_allclose(kern.sum(axis=1), 1.0)
    cells = np.arange(kern.shape[1]) * 0.25
    # linear splitting keeps the mean move (the zero move is clipped at 0, so it is not exact there)
    np.testing.assert_allclose(kern[1:] @ cells, mu[1:], atol=1e-9)
    slip = move_kernels(mu, sig, 0.25, 0.02, _GH_Z, _GH_W)
    np.testing.assert_allclose(slip.sum(axis=1), 1.0)
    assert (slip[:, 0] >= 0.02).all()


def test_a_gnss_fix_pulls_the_posterior_to_it() -> None:
    grid, n, k_steps = 0.5, 200, 20
    s = np.arange(n) * grid
    bearing = np.zeros(n)  # a straight path north: headings say nothing about where along it
    xy = np.column_stack([np.zeros(n), s])
    want = np.zeros(k_steps)
    mu = np.full(k_steps, 0.7)
    kern = move_kernels(mu, np.hypot(0.05 * mu, 0.05), grid, 0.0, _GH_Z, _GH_W)
    alpha0 = np.ones(n)
    fix_y = np.zeros(k_steps)
    fix_sig = np.full(k_steps, np.nan)
    fix_y[-1], fix_sig[-1] = 60.0, 2.0  # the last step is seen at 60 m
    mean, _, _ = forward_backward(
        s, np.cos(bearing), np.sin(bearing), xy, want, kern, alpha0 / alpha0.sum(), 1.0 / math.radians(14) ** 2,
        0.02, np.zeros(k_steps), fix_y, fix_sig, 1e-3, np.zeros(k_steps), 0.0, np.ones(n), np.zeros(k_steps, np.bool_),
    )  # fmt: skip
    assert abs(mean[-1] - 60.0) < 0.5
    assert abs((mean[-1] - mean[0]) - 0.7 * k_steps) < 0.5
