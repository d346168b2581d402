"""The turn-back proposals (``Motion.uturn_mid_proposal``, ``Motion.uturn_proposal``): drawn more often where
the look-ahead heading points back, weighted by prior / proposal, so the filter's posterior is the model's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.matching import MatchConfig
from navpdr.matching import _kernels as K
from navpdr.matching.filter import ParticleFilter
from navpdr.matching.graph import MatchGraph
from tests.matching.nets import grid_network

N = 20000


@pytest.fixture(scope="module")
def g() -> MatchGraph:
    return MatchGraph.from_network(grid_network())


def _flat_heading(**kw: float) -> MatchConfig:
    """A config whose heading likelihood is flat (every particle explains every PDR heading alike)."""
    return MatchConfig().updated(n_particles=N, heading_sigma_deg=1e5, **kw)


def _filter_on(g: MatchGraph, cfg: MatchConfig, edge: int, off_m: float, direction: int) -> ParticleFilter:
    """A filter with every particle at ``off_m`` on ``edge`` walking ``direction``, bias 0, scale 1."""
    pf = ParticleFilter(g, cfg, np.array([0.0, 0.0]), 5.0)
    fs, st = pf._fs, pf._st
    st[K.EDGE], st[K.DIR], fs[K.OFF] = edge, direction, off_m
    fs[K.BIAS], fs[K.SCALE], fs[K.GAIT], fs[K.EFF] = 0.0, 1.0, 0.0, 1.0
    return pf


def _back_bearing(g: MatchGraph, edge: int, off_m: float, direction: int) -> float:
    return float(g.travel_bearing(np.array([edge]), np.array([off_m]), np.array([-direction]))[0])


@pytest.mark.parametrize("proposal", [0.0, 0.05, 0.3])
def test_a_mid_edge_proposal_keeps_the_prior_weight_of_turning_back(g: MatchGraph, proposal: float) -> None:
    p = 0.01
    cfg = _flat_heading(uturn_mid_prob=p, uturn_mid_proposal=proposal)
    e = int(np.argmax(g.edge_length_m))
    mid = 0.5 * float(g.edge_length_m[e])
    back = _back_bearing(g, e, mid, 1)
    for ahead, informed in ((back, True), (back + 180.0, False)):
        pf = _filter_on(g, cfg, e, mid, 1)
        pf.step(0.5, back, ahead)
        turned = pf.dir == -1
        assert np.all(pf.edge == e)
        # the posterior share of turning back is the prior's, whatever drew the particles
        assert pf.weights[turned].sum() == pytest.approx(p, rel=0.15)
        drawn = turned.mean()
        if informed and proposal > p:
            assert drawn == pytest.approx(proposal, rel=0.1)
        else:  # look-ahead along the way: the proposal is the prior (within the von Mises tail)
            assert drawn < 2.5 * p


def _model_back_share(g: MatchGraph, cfg: MatchConfig, node: int, edge: int, direction: int, h: float) -> float:
    """The exit rule's probability of turning back at ``node`` (numpy, from the MatchGraph's tables)."""
    m = cfg.motion
    k_turn = 1.0 / math.radians(m.turn_sigma_deg) ** 2
    tot = back = 0.0
    for s in range(g.adj_edge.shape[1]):
        ce = int(g.adj_edge[node, s])
        if ce < 0:
            continue
        agree = m.turn_floor + math.exp(k_turn * (math.cos(math.radians(g.adj_bearing_deg[node, s] - h)) - 1.0))
        is_back = ce == edge and int(g.adj_dir[node, s]) == -direction
        wt = (m.uturn_prob if is_back else 1.0) * agree
        tot += wt
        back += wt if is_back else 0.0
    return back / tot


@pytest.mark.parametrize(("proposal", "turn_deg"), [(0.0, 20.0), (0.3, 20.0), (0.3, 60.0), (0.6, 170.0)])
def test_a_node_proposal_keeps_the_exit_rule_s_share(g: MatchGraph, proposal: float, turn_deg: float) -> None:
    cfg = _flat_heading(uturn_mid_prob=0.0, uturn_proposal=proposal)
    degree = (g.adj_edge >= 0).sum(axis=1)
    node = int(np.flatnonzero(degree == 4)[0])
    e = int(g.adj_edge[node, 0])
    direction = 1 if int(g.edge_v[e]) == node else -1
    ln = float(g.edge_length_m[e])
    off = ln - 0.05 if direction > 0 else 0.05
    h = _back_bearing(g, e, off, direction) + turn_deg  # the look-ahead: back, and turned by turn_deg from it
    pf = _filter_on(g, cfg, e, off, direction)
    pf.step(0.5, h, h)
    assert np.all(pf.via == node)
    turned = (pf.edge == e) & (pf.dir == -direction)
    want = _model_back_share(g, cfg, node, e, direction, h)
    assert pf.weights[turned].sum() == pytest.approx(want, rel=0.15, abs=0.001)
    if proposal > cfg.motion.uturn_prob:
        assert turned.mean() > 2.0 * want  # drawn more often than the model would
    else:
        assert turned.mean() == pytest.approx(want, rel=0.15, abs=0.001)


def _gradual_turn_back_mid_street(net, n_turn: int = 12, turn_step_m: float = 0.3):  # type: ignore[no-untyped-def]
    """East along row 2 from node (0, 2) for 112 m (past node (1, 2) at 80 m), a turn round mid-street over
    ``n_turn`` short steps (the PDR heading sweeping east → south → west), then 100 m back west."""
    from navpdr.geo import LocalFrame
    from navpdr.track import Track
    from tests.matching.nets import node

    a = net.node_xy[net.node_index(node(0, 2))]
    n_out, n_back = int(112.0 / 0.7), int(100.0 / 0.7)
    sweep = 90.0 + 180.0 * (np.arange(1, n_turn + 1) - 0.5) / n_turn
    heading = np.concatenate([np.full(n_out, 90.0), sweep, np.full(n_back, 270.0)])
    heading += np.random.default_rng(1).normal(0.0, 3.0, heading.size)
    length = np.concatenate([np.full(n_out, 0.7), np.full(n_turn, turn_step_m), np.full(n_back, 0.7)])
    t = (np.arange(heading.size) + 1) * 0.55
    lat0, lon0 = net.to_latlon(a[None, :])
    frame = LocalFrame(float(lat0[0]), float(lon0[0]))
    return Track.from_steps(t, length, heading, frame, t0_s=0.0, start_acc_m=3.0)


@pytest.mark.parametrize("proposal", [{}, {"uturn_mid_proposal": 0.03, "uturn_proposal": 0.2}])
def test_a_gradual_turn_round_mid_street_is_a_turn_back_on_every_seed(proposal: dict[str, float]) -> None:
    """The walker turns round over 12 short steps 32 m past a crossing: the match turns back mid-edge (a path
    segment ending at no node) and passes the crossing straight on out and back, on each filter seed."""
    from navpdr.matching import match_track
    from tests.matching.nets import node

    net = grid_network()
    track = _gradual_turn_back_mid_street(net)
    for seed in range(3):
        res = match_track(track, net, config=MatchConfig(seed=seed).updated(**proposal))
        assert set(res.street) == {"row 2"}, seed
        assert [(d.node, d.turn) for d in res.decisions] == [(node(1, 2), "straight")] * 2, seed
        assert -1 in [p.to_node for p in res.path], seed
