"""The opt-in along-track slow GNSS error (``gnss_along_inflate``): the covariance model, its equivalence to
the isotropic one off a straight, and a straight walk whose fixes drift ahead of the walker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.matching import MatchConfig
from navpdr.matching.filter import ParticleFilter
from navpdr.matching.gnss_along import AlongTrackGnss
from tests.matching.nets import node, walk_path


def _along(inflate: float, headings_deg: list[float], **cfg: float) -> AlongTrackGnss:
    a = AlongTrackGnss(MatchConfig().updated(gnss_along_inflate=inflate, **cfg).gnss)
    for h in headings_deg:
        a.push_heading(h)
    return a


def test_the_slow_error_is_wider_along_a_straight_only() -> None:
    sigma = 4.0
    var_slow = 0.8 * sigma**2
    # walking east for 20 steps: k times the variance along east, the same across
    east = _along(9.0, [90.0] * 20)
    assert east.straight_bearing_deg() == pytest.approx(90.0)
    assert east.stationary_m2(sigma, 0.0) == pytest.approx(np.diag([9.0 * var_slow, var_slow]))
    # a PDR heading bias of +90° (PDR − true) says the walker goes north
    assert east.stationary_m2(sigma, 90.0) == pytest.approx(np.diag([var_slow, 9.0 * var_slow]), abs=1e-9)
    # a turn in the window (older 10 steps east, newer 10 north), or too few steps: isotropic
    turned = _along(9.0, [90.0] * 10 + [0.0] * 10)
    assert math.isnan(turned.straight_bearing_deg())
    assert turned.stationary_m2(sigma, 0.0) == pytest.approx(var_slow * np.eye(2))
    assert math.isnan(_along(9.0, [90.0] * 19).straight_bearing_deg())
    # a bend of less than gnss_straight_deg (20°) between the halves still counts as straight, across north
    assert _along(9.0, [355.0] * 10 + [10.0] * 10).straight_bearing_deg() == pytest.approx(2.5)


def test_off_a_straight_it_is_the_isotropic_model(net, g) -> None:  # type: ignore[no-untyped-def]
    cfg = MatchConfig().updated(gnss_bias_share=0.8, gnss_bias_tau_s=50.0)
    pf = ParticleFilter(g, cfg, net.node_xy[net.node_index(node(1, 0))], 5.0)
    a = _along(9.0, [90.0] * 10 + [0.0] * 10, gnss_bias_share=0.8, gnss_bias_tau_s=50.0)
    for t_s, sigma in ((10.0, 4.0), (15.0, 5.0), (16.0, 3.0)):
        s, gain, phi = pf._gnss_update(sigma, t_s)
        terms, phi_a = a.update(sigma, t_s, 0.0)
        assert terms == pytest.approx([1.0 / s, 0.0, 1.0 / s, gain, 0.0, gain], abs=1e-12)
        assert phi_a == pytest.approx(phi)
    # on a straight the gain is larger along the travel direction (north) than across it
    b = _along(9.0, [0.0] * 20)
    for t_s in (10.0, 11.0, 12.0):
        terms, _phi = b.update(4.0, t_s, 0.0)
    assert terms[5] > terms[3] + 0.05 and terms[4] == pytest.approx(0.0, abs=1e-12)


def test_the_opt_in_fields_are_checked() -> None:
    for bad in ({"gnss_along_inflate": 0.5}, {"gnss_straight_steps": 0}, {"gnss_straight_deg": 0.0}):
        with pytest.raises(ConfigError, match=r"\(gnss\)"):
            MatchConfig().updated(**bad)


def _scale_after_drifting_fixes(g, tr, xy0, seed: int, **cfg: float) -> float:  # type: ignore[no-untyped-def]
    """The weighted mean step scale after 60 s north on col 1 (true scale 1), a fix every other step whose
    error runs ahead of the walker at 0.35 m/s from 10 s to 40 s (10.5 m), then stays."""
    pf = ParticleFilter(g, MatchConfig().updated(seed=seed, **cfg), xy0, 5.0)
    t = tr.track.t_s
    for k in range(110):
        fix = None
        if k % 2 == 0:
            fix = tr.xy[k] + np.array([0.0, float(np.clip((t[k] - 10.0) * 0.35, 0.0, 10.5))])
        pf.step(float(tr.track.step_length_m[k]), float(tr.track.heading_deg[k]), 0.0, fix, 4.0,
                t_s=float(t[k]))  # fmt: skip
    return float(np.dot(pf.weights, pf.scale))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_along_track_drift_of_the_fixes_stays_out_of_the_scale(net, g, seed: int) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 4)])
    xy0 = net.node_xy[net.node_index(node(1, 0))]
    off = _scale_after_drifting_fixes(g, tr, xy0, seed)
    on = _scale_after_drifting_fixes(g, tr, xy0, seed, gnss_along_inflate=9.0)
    # the isotropic model takes the drift as a longer step (1.09-1.12 over seeds 0-4); along-track
    # inflation leaves most of it to the slow error (1.036-1.044)
    assert off > 1.08
    assert abs(on - 1.0) < 0.055 and on < off - 0.04
