"""The HMM matcher (``MatchConfig.hmm.method = "hmm"``) on the hand-made grid of tests/matching/nets.py: the
right edges, step by step, on a straight walk and a single turn; the result has the particle matcher's shape;
its configuration is validated."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.matching import MatchConfig, match_track
from navpdr.matching.hmm import StepArrays, bias_grid, scale_grid
from tests.matching.nets import grid_network, node, position_error_m, walk_path

HMM = MatchConfig().updated(method="hmm")


@pytest.fixture(scope="module")
def net():  # type: ignore[no-untyped-def]
    return grid_network()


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


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"method": "viterbi"}, r"\(hmm\): method must be 'particle' or 'hmm'"),
        ({"hmm_beam": 0}, r"\(hmm\): need hmm_beam >= 1"),
        ({"hmm_scale_lo": 1.1}, r"\(hmm\): need hmm_scales >= 1"),
        ({"hmm_slip_p": 0.6}, r"\(hmm\): need hmm_slip_m >= 0"),
        ({"hmm_uturn_mid_p": -0.1}, r"\(hmm\): hmm_uturn_mid_p must be in"),
    ],
)
def test_a_bad_config_value_is_refused(change: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        MatchConfig().updated(**change)
