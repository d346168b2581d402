"""The marginal (Rao-Blackwellised) filter model: its closed-form updates against the textbook formulas and a
numerical integral, the unit scenarios of test_match.py matched with it, and determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.matching import MatchConfig, match_track
from navpdr.matching import _rb_kernels as RB
from tests.matching.nets import grid_network, node, position_error_m, walk_path

MARGINAL = MatchConfig().updated(model="marginal", n_particles=300)


@pytest.fixture(scope="module")
def net():  # type: ignore[no-untyped-def]
    return grid_network()


# ------------------------------------------------------------------------------------------ closed forms
def _joint_update(m: np.ndarray, p: np.ndarray, h: np.ndarray, z: float, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The Kalman update of N(m, P) by z = h·x + N(0, r), by the textbook formula."""
    s = float(h @ p @ h) + r
    k = p @ h / s
    return m + k * (z - float(h @ m)), p - np.outer(k, h @ p)


@pytest.mark.parametrize(("m_o", "m_s", "poo", "pos", "pss", "z", "r"), [
    (40.0, 1.0, 25.0, 0.8, 0.01, 47.0, 9.0),
    (10.0, 0.9, 4.0, -0.1, 0.02, 8.0, 1.0),
    (75.0, 1.2, 300.0, 3.0, 0.04, 60.0, 16.0),
])  # fmt: skip
def test_the_offset_fix_update_is_the_kalman_update(
    m_o: float, m_s: float, poo: float, pos: float, pss: float, z: float, r: float
) -> None:
    mo, ms, poo2, pos2, pss2 = RB.offset_fix_update(m_o, m_s, poo, pos, pss, z - m_o, r)
    m, p = _joint_update(np.array([m_o, m_s]), np.array([[poo, pos], [pos, pss]]), np.array([1.0, 0.0]), z, r)
    np.testing.assert_allclose([mo, ms, poo2, pos2, pss2], [m[0], m[1], p[0, 0], p[0, 1], p[1, 1]], rtol=1e-12)


def test_conditioning_on_the_offset_carries_the_scale_as_a_kalman_update_does() -> None:
    # replacing the offset's marginal by the one a measurement of the offset gives must give the scale the
    # Kalman posterior (p(scale | offset) is what the measurement leaves alone)
    m, p = np.array([50.0, 1.05]), np.array([[36.0, 0.5], [0.5, 0.01]])
    post_m, post_p = _joint_update(m, p, np.array([1.0, 0.0]), 44.0, 2.0)
    got = RB.condition_on_offset(m[0], m[1], p[0, 0], p[0, 1], p[1, 1], post_m[0], post_p[0, 0])
    np.testing.assert_allclose(got, [post_m[0], post_m[1], post_p[0, 0], post_p[0, 1], post_p[1, 1]], rtol=1e-12)


def test_the_bias_update_without_outliers_is_the_scalar_kalman_update() -> None:
    m_b, p_b, r_deg, var_r = 3.0, 16.0, 8.0, 196.0
    lik, g, mean, var = RB.bias_update(m_b, p_b, r_deg, var_r, 0.0)
    s = var_r + p_b
    assert lik == pytest.approx(math.sqrt(var_r / s) * math.exp(-0.5 * r_deg**2 / s), rel=1e-12)
    assert g == pytest.approx(lik)
    assert mean == pytest.approx(m_b + p_b / s * r_deg, rel=1e-12)
    assert var == pytest.approx(p_b * var_r / s, rel=1e-12)
    # a residual far beyond the heading noise is an outlier: the floor explains it, the bias hardly moves
    _lik, _g, far_mean, far_var = RB.bias_update(m_b, p_b, 120.0, var_r, 0.02)
    assert abs(far_mean - m_b) < 0.01 and far_var == pytest.approx(p_b, rel=1e-3)


def test_interval_moments_integrate_the_normal() -> None:
    mu, sd = 2.0, 3.0
    for a, b in [(-math.inf, 0.0), (0.0, math.inf), (-1.0, 4.0), (5.0, 9.0), (-math.inf, math.inf)]:
        x = np.linspace(max(a, mu - 12 * sd), min(b, mu + 12 * sd), 200_001)  # the interval itself
        pdf = np.exp(-0.5 * ((x - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        z = np.trapezoid(pdf, x)
        mass, mean, second = RB.interval_moments(mu, sd, a, b)
        assert mass == pytest.approx(z, abs=1e-9)
        assert mean == pytest.approx(np.trapezoid(x * pdf, x) / z, abs=1e-7)
        assert second == pytest.approx(np.trapezoid(x * x * pdf, x) / z, abs=1e-6)


def test_the_segment_posterior_is_the_numerical_posterior() -> None:
    # an edge of three segments bending 0° -> 40° -> 90°, 20 m each (global distances 100..160 m); a heading
    # of 42° puts the walker on the middle one
    cum = np.array([100.0, 120.0, 140.0, 160.0])
    travel = np.zeros(3 * 4 + 2)
    for j, brg in ((1, 0.0), (2, 40.0), (3, 90.0)):
        travel[3 * j + 1] = brg
    mu, var, psi, s_var, floor = 22.0, 64.0, 42.0, 200.0, 0.02
    lik, mean, post_var = RB.segment_posterior(cum, 100.0, 1, 3, travel, 1, mu, var, psi, s_var, 1.0, floor)
    x = np.linspace(mu - 60, mu + 60, 200_001)
    prior = np.exp(-0.5 * (x - mu) ** 2 / var) / math.sqrt(2 * math.pi * var)
    brg = np.where(x < 20.0, 0.0, np.where(x < 40.0, 40.0, 90.0))
    r = (psi - brg + 180.0) % 360.0 - 180.0
    like = floor + (1 - floor) * np.exp(-0.5 * r * r / s_var)
    post = prior * like
    z = np.trapezoid(post, x)
    assert lik == pytest.approx(z, rel=1e-4)
    assert mean == pytest.approx(np.trapezoid(x * post, x) / z, abs=1e-3)
    assert post_var == pytest.approx(np.trapezoid(x * x * post, x) / z - mean**2, rel=1e-3)
    assert 20.0 < mean < 40.0 and post_var < var


def test_the_model_is_validated() -> None:
    with pytest.raises(ConfigError, match="model must be"):
        MatchConfig().updated(model="kalman")
    assert MatchConfig().particles.model == "sampled"


# ------------------------------------------------------------------------------------------ scenarios
def test_a_straight_walk_keeps_the_prior_scale_instead_of_a_draw(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(4, 1)])
    res = match_track(tr.track, net, config=MARGINAL)
    assert [(d.node, d.turn) for d in res.decisions] == [(node(1, 1), "straight"), (node(2, 1), "straight"),
                                                         (node(3, 1), "straight")]  # fmt: skip
    # nothing on a straight tells the scale: the marginal model keeps the prior's mean (the truth here, 1),
    # where the sampled model keeps one particle's draw from the prior
    assert res.scale == pytest.approx(1.0, abs=0.01)
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 5.0  # the start's accuracy; sampled: up to 0.12 × 320 m over seeds


def test_a_turn_pins_the_walk(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, net, config=MARGINAL)
    turns = [(d.node, d.turn) for d in res.decisions if d.turn != "straight"]
    assert turns == [(node(1, 2), "right")]
    right = next(d for d in res.decisions if d.turn == "right")
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.max(err[right.step - 20 : right.step + 20]) < 3.0
    assert right.confidence > 0.9


def test_bias_and_scale_are_recovered(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 0), node(2, 0), node(2, 2), node(4, 2), node(4, 4)], bias_deg=15.0, scale_err=0.15)
    res = match_track(tr.track, net, config=MARGINAL)
    assert res.heading_bias_deg == pytest.approx(15.0, abs=2.0)
    assert res.scale == pytest.approx(1 / 1.15, abs=0.03)
    assert [d.turn for d in res.decisions if d.turn != "straight"] == ["left", "right", "left"]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 5.0  # before the first turn too: the scale is smoothed back


def test_u_turn_at_an_intersection(net) -> None:  # type: ignore[no-untyped-def]
    from tests.matching.test_match import early_gnss

    tr = walk_path(net, [node(0, 2), node(2, 2), node(0, 2)], scale_err=0.1)
    res = match_track(tr.track, net, early_gnss(net, tr), config=MARGINAL)
    turns = [(d.node, d.turn) for d in res.decisions]
    assert (node(2, 2), "u_turn") in turns
    assert [t for _, t in turns if t != "straight"] == ["u_turn"]
    assert res.path[-1].to_node == node(0, 2)


def test_u_turn_mid_street(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)
    res = match_track(tr.track, net, config=MARGINAL)
    assert set(res.street) == {"row 2"}
    assert all(d.turn == "straight" and d.node == node(1, 2) for d in res.decisions)
    assert len(res.decisions) == 2
    assert -1 in [p.to_node for p in res.path]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 5.0


def test_same_seed_same_bytes_and_another_seed_another_run(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    a = json.dumps(match_track(tr.track, net, config=MARGINAL).to_json())
    b = json.dumps(match_track(tr.track, net, config=MARGINAL).to_json())
    assert a == b
    other = match_track(tr.track, net, config=MARGINAL.updated(seed=5)).to_json()
    assert other["info"]["evidence_per_step"] != json.loads(a)["info"]["evidence_per_step"]
