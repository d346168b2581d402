"""WMM-constrained hard-iron and ellipsoid-specific soft-iron fits: recovery, conditioning and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.errors import CalibrationError
from navpdr.pdr.magcal import direction_spread, fit_ellipsoid, fit_hard_iron_wmm, fit_magnetometer
from tests.pdr.synth_attitude import F_UT, INCL_DEG, attitude, readings

OFFSET = np.array([22.0, -35.0, 61.0])


def _walk(headings: np.ndarray, pitch: float = 0.0, noise: float = 0.5, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    mag, up = [], []
    for h in headings:
        a, m = readings(attitude(float(h), pitch), OFFSET)
        mag.append(m)
        up.append(a / np.linalg.norm(a))
    return np.array(mag) + rng.normal(0, noise, (len(headings), 3)), np.array(up)


def test_hard_iron_recovered_from_a_flat_walk_with_turns() -> None:
    mag, up = _walk(np.linspace(0, 360, 400, endpoint=False))
    fit = fit_hard_iron_wmm(mag, up, F_UT, INCL_DEG)
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=0.3)
    assert fit.kind == "wmm_hard_iron"
    assert fit.sigma_ut.max() < 0.3
    assert np.isfinite(fit.condition) and fit.condition < 10
    h = fit.apply(mag)
    assert np.median(np.linalg.norm(h, axis=1)) == pytest.approx(F_UT, abs=0.3)


def test_hard_iron_from_a_quarter_turn_still_determined_by_the_dip_constraint() -> None:
    mag, up = _walk(np.linspace(0, 120, 300))
    fit = fit_hard_iron_wmm(mag, up, F_UT, INCL_DEG)
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=1.0)


def test_straight_walk_is_refused_not_used() -> None:
    mag, up = _walk(np.full(300, 40.0) + np.random.default_rng(1).normal(0, 0.3, 300))
    with pytest.raises(CalibrationError, match="not determined"):
        fit_hard_iron_wmm(mag, up, F_UT, INCL_DEG)


def test_wrong_field_is_refused() -> None:
    mag, up = _walk(np.linspace(0, 360, 400, endpoint=False))
    with pytest.raises(CalibrationError, match="WMM"):
        fit_hard_iron_wmm(mag * 2.0, up, F_UT, INCL_DEG)  # e.g. a sensor reporting in the wrong unit


def _sphere(n: int, seed: int = 0) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_ellipsoid_fit_recovers_hard_and_soft_iron() -> None:
    rng = np.random.default_rng(3)
    h = F_UT * _sphere(2000)
    a = np.array([[1.2, 0.05, 0.0], [0.05, 0.9, 0.03], [0.0, 0.03, 1.05]])  # distortion, reading = A h + b
    mag = h @ a.T + OFFSET + rng.normal(0, 0.3, h.shape)
    fit = fit_ellipsoid(mag, F_UT)
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=0.2)
    hc = fit.apply(mag)
    assert np.abs(np.linalg.norm(hc, axis=1) - F_UT).max() < 1.5
    assert fit.spread > 0.3
    # symmetric W equals the symmetric part of A^-1 up to a rotation; magnitudes must be right in every direction
    assert np.linalg.eigvalsh(fit.soft_iron.T @ fit.soft_iron) == pytest.approx(
        np.sort(np.linalg.eigvalsh(np.linalg.inv(a @ a.T))), rel=0.02
    )


def test_ellipsoid_refused_for_flat_rotation_and_never_a_hyperboloid() -> None:
    mag, up = _walk(np.linspace(0, 360, 400, endpoint=False))
    assert direction_spread(mag - OFFSET) < 0.01
    with pytest.raises(CalibrationError, match="too few directions"):
        fit_ellipsoid(mag, F_UT, up, INCL_DEG)


def test_fit_magnetometer_prefers_ellipsoid_only_with_rotation() -> None:
    mag, up = _walk(np.linspace(0, 360, 400, endpoint=False))
    t = np.arange(400) * 0.2
    assert fit_magnetometer(t, mag, up, F_UT, INCL_DEG).kind == "wmm_hard_iron"
    rng = np.random.default_rng(5)
    h = F_UT * _sphere(400, 7)
    up_s = _sphere(400, 8)  # gravity direction is irrelevant for the ellipsoid (dip check needs consistency)
    fit = fit_magnetometer(t, h + OFFSET + rng.normal(0, 0.3, h.shape), up_s, F_UT, float("nan"))
    assert fit.kind == "ellipsoid"
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=0.5)


def test_expected_field_matches_the_simulated_reading() -> None:
    from navpdr.pdr.magcal import expected_field_device

    for heading, pitch in ((0.0, 0.0), (73.0, 30.0), (250.0, 60.0)):
        a, m = readings(attitude(heading, pitch))
        h = expected_field_device((a / np.linalg.norm(a))[None], (0, 1, 0), [heading], F_UT, INCL_DEG, 0.0)
        np.testing.assert_allclose(h[0], m, atol=1e-9)
    # declination east 10°: magnetic north is at true 10°, so a phone pointing true 10° reads a pure north field
    a, m = readings(attitude(0.0))
    h = expected_field_device((a / np.linalg.norm(a))[None], (0, 1, 0), [10.0], F_UT, INCL_DEG, 10.0)
    np.testing.assert_allclose(h[0], m, atol=1e-9)


def test_heading_referenced_fit_recovers_offset_and_mounting_angle() -> None:
    from navpdr.pdr.magcal import fit_hard_iron_heading

    course = np.concatenate([np.full(100, 20.0), np.full(100, 110.0), np.full(100, 200.0)])
    mag, up = _walk(course - 7.0)  # phone turned 7° left of the walking direction
    fit, delta = fit_hard_iron_heading(mag, up, (0, 1, 0), course, F_UT, INCL_DEG, 0.0)
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=0.5)
    assert delta == pytest.approx(7.0, abs=1.0)
    assert fit.kind == "heading_hard_iron"


def test_heading_referenced_fit_refuses_a_single_heading() -> None:
    from navpdr.pdr.magcal import fit_hard_iron_heading

    course = np.full(300, 40.0)
    mag, up = _walk(course)
    with pytest.raises(CalibrationError, match="not determined"):
        fit_hard_iron_heading(mag, up, (0, 1, 0), course, F_UT, INCL_DEG, 0.0)


def _waved(n: int = 60, seed: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 12-s figure-eight: headings 0–360° and pitch ±35°, with the low-passed gravity of a waved phone — off by
    tens of degrees (here: the mean attitude's). (t, mag, up)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    mag, up = [], []
    for h, p in zip(360.0 * s, 35.0 * np.sin(4 * np.pi * s), strict=True):
        _, m = readings(attitude(float(h), float(p)), OFFSET)
        mag.append(m)
        up.append([0.0, 0.3, 0.95])  # what a 0.3-Hz low-pass leaves while the phone is waved
    u = np.array(up)
    return s * 12.0, np.array(mag) + rng.normal(0, 0.4, (n, 3)), u / np.linalg.norm(u, axis=1, keepdims=True)


def test_waved_phone_with_wrong_gravity_falls_back_on_the_intensity_only_hard_iron() -> None:
    t, mag, up = _waved()
    with pytest.raises(CalibrationError, match=r"not determined|WMM"):
        fit_hard_iron_wmm(mag, up, F_UT, INCL_DEG)  # the vertical residual contradicts the wrong gravity
    fit = fit_magnetometer(t, mag, up, F_UT, INCL_DEG)
    assert fit.kind == "intensity_hard_iron"
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=1.0)
    assert any("WMM hard iron refused" in n for n in fit.notes)


def test_a_phone_carried_steadily_never_uses_the_intensity_only_fit() -> None:
    # the same spread readings from a phone carried, not handled (a swinging leg, not a figure-eight): its gravity
    # is right, so a WMM fit refused on the dip is not rescued by dropping the dip
    t, mag, up = _waved()
    with pytest.raises(CalibrationError, match="carried, not waved"):
        fit_magnetometer(t, mag, up, F_UT, INCL_DEG, steady=True)


def test_flat_walk_never_uses_the_intensity_only_fit() -> None:
    mag, up = _walk(np.full(300, 40.0) + np.random.default_rng(1).normal(0, 0.3, 300))
    with pytest.raises(CalibrationError, match="not determined"):
        fit_magnetometer(np.arange(300) * 0.2, mag, up, F_UT, INCL_DEG)  # not waved: refused as before


def test_ellipsoid_with_unphysical_soft_iron_anisotropy_is_refused_but_a_common_scale_is_not() -> None:
    rng = np.random.default_rng(4)
    h = F_UT * _sphere(2000)
    squashed = h * np.array([1.0, 1.0, 0.4]) + OFFSET + rng.normal(0, 0.1, h.shape)  # z reads 40 %: ×2.5 anisotropy
    with pytest.raises(CalibrationError, match="soft-iron gains"):
        fit_ellipsoid(squashed, F_UT)
    scaled = 0.5 * h + OFFSET + rng.normal(0, 0.1, h.shape)  # a sensor reading half the field in every direction
    fit = fit_ellipsoid(scaled, F_UT)
    np.testing.assert_allclose(np.linalg.svd(fit.soft_iron, compute_uv=False), 2.0, rtol=0.02)
    np.testing.assert_allclose(fit.offset_ut, OFFSET, atol=0.2)
