"""The HMM matcher (``MatchConfig.hmm.method = "hmm"``) on the hand-made grid of tests/matching/nets.py: the
right edges, step by step, on a straight walk and a single turn; the result has the particle matcher's shape;
its configuration is validated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.matching import MatchConfig, match_track
from navpdr.matching.hmm import StepArrays, bias_grid, fix_model, scale_grid
from navpdr.walk import Positions
from tests.matching.nets import grid_network, node, position_error_m, walk_path

HMM = MatchConfig().updated(method="hmm")


#: Steps whose true position is within this many metres of a node are not judged: the along-street
#: position is only as good as the step length, so either edge there may be the matcher's.
NEAR_NODE_M = 2.5


def true_edges(net, tr) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The matcher's edge index of every true step position (the nearest edge; steps within
    :data:`NEAR_NODE_M` of a node are -1)."""
    from navpdr.matching.network import graph_of

    g = graph_of(net)
    e, _ = net.nearest_edges(tr.xy)
    d_node = np.min(np.hypot(*(tr.xy[:, None, :] - g.node_xy[None, :, :]).transpose(2, 0, 1)), axis=1)
    return np.where(d_node < NEAR_NODE_M, -1, e)


def test_a_straight_walk_is_matched_to_its_edges(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(4, 1)])
    res = match_track(tr.track, net, config=HMM)
    want = true_edges(net, tr)
    judged = want >= 0
    assert np.array_equal(res.edge[judged], want[judged])
    assert {s for s in res.street} == {"row 1"}
    assert [d.turn for d in res.decisions] == ["straight"] * 3
    assert res.path[0].from_node == node(0, 1) and res.path[-1].to_node == node(4, 1)


def test_a_single_turn_is_matched_to_its_edges(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, net, config=HMM)
    want = true_edges(net, tr)
    judged = want >= 0
    assert np.array_equal(res.edge[judged], want[judged])
    turn = int(np.argmax(tr.xy[:, 0] > net.node_xy[net.node_index(node(1, 2))][0] + 0.5))
    right = [d for d in res.decisions if d.turn != "straight"]
    assert [(d.node, d.turn, d.from_street, d.onto_street) for d in right] == [(node(1, 2), "right", "col 1", "row 2")]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.max(err[turn - 20 : turn + 20]) < 3.0


def test_a_turn_back_mid_street_needs_the_mid_edge_branch(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)  # back 112 m from the start, past node (1, 2)
    res = match_track(tr.track, net, config=HMM.updated(hmm_uturn_mid_p=0.01))
    assert set(res.street) == {"row 2"}
    assert [(d.node, d.turn) for d in res.decisions] == [(node(1, 2), "straight")] * 2  # passed out and back
    assert -1 in [p.to_node for p in res.path]  # the segment that ends turning back at no node
    assert np.percentile(position_error_m(net, res.lat_deg, res.lon_deg, tr), 95) < 3.0
    # without it (the default) a state can turn back only at a node: the walk is decoded on to (2, 2)
    off = match_track(tr.track, net, config=HMM)
    assert -1 not in [p.to_node for p in off.path]


def drifting_fixes(net, tr, seconds: float, drift_m: float) -> Positions:  # type: ignore[no-untyped-def]
    """1 Hz fixes (σ 5 m) of the true position over the walk's first ``seconds``, with a slowly varying east
    offset: ``drift_m`` cos(π t / seconds) metres (+drift to −drift, so the fixes advance 2 × drift less
    than the walker)."""
    fix_t = np.arange(1.0, seconds, 1.0)
    xy = tr.xy[np.searchsorted(tr.track.t_s, fix_t)].copy()
    xy[:, 0] += drift_m * np.cos(np.pi * fix_t / seconds)
    lat, lon = net.to_latlon(xy)
    return Positions(fix_t, lat, lon, np.full(fix_t.size, 5.0))


def test_a_slow_gnss_error_no_longer_teaches_the_step_scale() -> None:
    # 480 m east (GNSS for the first 60 s, drifting 16 m against the walk), then a turn north: the PDR's
    # steps are 5 % short (true scale 1/0.95)
    net = grid_network(nx_=7, ny=3)
    tr = walk_path(net, [node(0, 1), node(6, 1), node(6, 2)], scale_err=-0.05)
    gnss = drifting_fixes(net, tr, 60.0, 8.0)
    last_fix = int(np.searchsorted(tr.track.t_s, 59.0))
    slow = match_track(tr.track, net, gnss=gnss, config=HMM.updated(hmm_gnss_share=0.5))
    assert slow.step_scale[last_fix] == pytest.approx(1 / 0.95, abs=0.02)
    assert np.percentile(position_error_m(net, slow.lat_deg, slow.lon_deg, tr), 95) < 5.0
    assert [(d.node, d.turn) for d in slow.decisions if d.turn != "straight"] == [(node(6, 1), "left")]
    # independent fixes: the drift reads as a scale 15 % short, held to the turn, which is placed ~70 m late
    indep = match_track(tr.track, net, gnss=gnss, config=HMM.updated(hmm_gnss_share=0.0))
    assert indep.step_scale[last_fix] < 0.9
    assert np.percentile(position_error_m(net, indep.lat_deg, indep.lon_deg, tr), 95) > 50.0


def test_the_slow_gnss_model_of_the_steps() -> None:
    from navpdr.matching.core import StepInput

    steps = StepArrays.of([StepInput(t, 0.7, 90.0, 90.0, np.array([t, 0.0]), 5.0, False) for t in (1.0, 2.0, 62.0)]
                          + [StepInput(63.0, 0.7, 90.0, 90.0, None, float("nan"), False)])  # fmt: skip
    indep = fix_model(steps, HMM.updated(hmm_gnss_share=0.0))
    assert indep[:3, 2].tolist() == [25.0] * 3 and np.all(indep[:, 3:] == 0.0) and np.isnan(indep[3, 2])
    slow = fix_model(steps, HMM.updated(hmm_gnss_share=0.8))
    share, phi = 0.8, np.exp(-1.0 / 60.0)
    assert slow[0, 2:].tolist() == pytest.approx([25.0, share, 0.0])  # the first fix: P = σ_b², S = σ²
    p1 = (1 - share) * share * 25.0  # P after the first fix
    prior = phi**2 * p1 + (1 - phi**2) * share * 25.0
    s = prior + (1 - share) * 25.0
    assert slow[1, 2:].tolist() == pytest.approx([s, prior / s, phi])
    assert slow[2, 4] == pytest.approx(np.exp(-1.0)) and np.isnan(slow[3, 2])
    assert np.array_equal(slow[:, :2], indep[:, :2], equal_nan=True)


def test_the_result_has_the_particle_matchers_shape(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    pf = match_track(tr.track, net, config=MatchConfig().updated(n_particles=200, min_runs=1, max_runs=1))
    hm = match_track(tr.track, net, config=HMM)
    for name in ("t_s", "lat_deg", "lon_deg", "edge", "offset_m", "bias_deg", "step_scale", "support", "distance_m"):
        a, b = getattr(pf, name), getattr(hm, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
    assert hm.edge_nodes.shape == pf.edge_nodes.shape and len(hm.street) == len(pf.street)
    assert set(pf.info) <= set(hm.info) and hm.info["method"] == "hmm"
    assert set(json.loads(json.dumps(hm.to_json()))) == set(pf.to_json())
    assert np.all((hm.support >= 0) & (hm.support <= 1))
    assert all(0 <= d.confidence <= 1 for d in hm.decisions)


def test_the_grids_and_the_step_arrays() -> None:
    cfg = HMM.updated(hmm_scales=5, hmm_scale_lo=0.9, hmm_scale_hi=1.1, hmm_biases=3, hmm_bias_span_deg=10.0)
    assert scale_grid(cfg, 1.2) == pytest.approx([1.08, 1.14, 1.2, 1.26, 1.32])
    assert bias_grid(cfg, 2.0) == pytest.approx([-8.0, 2.0, 12.0])
    assert scale_grid(HMM.updated(hmm_scales=1), 0.9) == pytest.approx([0.9])
    from navpdr.matching.core import StepInput

    s = StepArrays.of([StepInput(1.0, 0.7, 90.0, 90.0, np.array([3.0, 4.0]), 5.0, False),
                       StepInput(1.5, 0.6, 80.0, 85.0, None, float("nan"), False)])  # fmt: skip
    assert s.length_m.tolist() == [0.7, 0.6] and s.fix_x[0] == 3.0 and np.isnan(s.fix_sigma_m[1])
    assert s.t_s.tolist() == [1.0, 1.5]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"method": "viterbi"}, r"\(hmm\): method must be 'particle' or 'hmm'"),
        ({"hmm_beam": 0}, r"\(hmm\): need hmm_beam >= 1"),
        ({"hmm_scale_lo": 1.1}, r"\(hmm\): need hmm_scales >= 1"),
        ({"hmm_slip_p": 0.6}, r"\(hmm\): need hmm_slip_m >= 0"),
        ({"hmm_uturn_mid_p": -0.1}, r"\(hmm\): hmm_uturn_mid_p must be in"),
        ({"hmm_gnss_share": 1.0}, r"\(hmm\): hmm_gnss_share must be in"),
    ],
)
def test_a_bad_config_value_is_refused(change: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        MatchConfig().updated(**change)
