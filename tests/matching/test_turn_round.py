"""The turn in progress (``MatchConfig.motion.turn_round_steps``, issue 20): a walker who turns round over many
steps at a dead end. The PDR counts every step of turning round as a step of its usual length; without the
mode each of them moves a particle a full step along the street (phantom progress), with it the particle
waits at the dead end while the heading sweeps and is judged by the sweep, not by a way it sweeps past."""

from __future__ import annotations

from typing import Any

import networkx as nx
import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.geo import LocalFrame
from navpdr.matching import MatchConfig, match_track
from navpdr.matching import _kernels as _k
from navpdr.matching.filter import ParticleFilter
from navpdr.matching.network import graph_of
from navpdr.network.walknetwork import WalkNetwork
from navpdr.track import Track
from tests.matching.nets import LAT0, LON0

#: Nodes (east, north) metres: a street from the west (1) through a crossing X (2) with ways north (4) and
#: south (5), on east 20 m to a dead end D (3).
NET_XY = {1: (0.0, 0.0), 2: (150.0, 0.0), 3: (170.0, 0.0), 4: (150.0, 80.0), 5: (150.0, -80.0)}
NET_EDGES = ((1, 2), (2, 3), (2, 4), (2, 5))
STEP_M = 0.7
TURN_STEPS = 12


def dead_end_network() -> WalkNetwork:
    """:data:`NET_XY` as an osmnx-style walk graph (both directions, named ways)."""
    frame = LocalFrame(LAT0, LON0)
    g = nx.MultiDiGraph()
    g.graph["crs"] = "epsg:4326"
    for n, (e, north) in NET_XY.items():
        lat, lon = frame.to_latlon(e, north)
        g.add_node(n, y=float(lat), x=float(lon))
    for a, b in NET_EDGES:
        for u, v in ((a, b), (b, a)):
            g.add_edge(u, v, highway="footway", osmid=10 * a + b, name=f"way {a}-{b}")
    return WalkNetwork.from_graph(g)  # type: ignore[arg-type]


def turn_round_walk(net: WalkNetwork) -> tuple[Track, np.ndarray]:
    """East 170 m to the dead end, a turn round on the spot over :data:`TURN_STEPS` steps (the PDR heading
    sweeping clockwise through south, every step :data:`STEP_M` long to the PDR), then west 120 m, straight
    through X. Returns the track and the true east/north position (m, the network's frame) of every step."""
    n_in, n_back = int(170 / STEP_M), int(120 / STEP_M)
    sweep = 90.0 + 180.0 * (np.arange(1, TURN_STEPS + 1) - 0.5) / TURN_STEPS
    heading = np.concatenate([np.full(n_in, 90.0), sweep, np.full(n_back, 270.0)])
    heading += np.random.default_rng(2).normal(0.0, 3.0, heading.size)
    x = np.concatenate([
        STEP_M * np.arange(1, n_in + 1), np.full(TURN_STEPS, STEP_M * n_in),
        STEP_M * n_in - STEP_M * np.arange(1, n_back + 1),
    ])  # fmt: skip
    t = (np.arange(heading.size) + 1) * 0.55
    start = net.node_xy[net.node_index(1)]
    lat0, lon0 = net.to_latlon(start[None, :])
    frame = LocalFrame(float(lat0[0]), float(lon0[0]))
    track = Track.from_steps(t, np.full(heading.size, STEP_M), heading, frame, t0_s=0.0, start_acc_m=3.0)
    return track, start + np.column_stack([x, np.zeros_like(x)])


@pytest.fixture(scope="module")
def dead_end() -> tuple[WalkNetwork, Track, np.ndarray]:
    net = dead_end_network()
    track, xy = turn_round_walk(net)
    return net, track, xy


def _p95_error_m(
    net: WalkNetwork, track: Track, xy: np.ndarray, cfg: MatchConfig
) -> tuple[float, list[tuple[int, str]]]:
    """(p95 position error over the walk, metres; the match's decisions as (node, class))."""
    res = match_track(track, net, config=cfg)
    err = np.hypot(*(net.from_latlon(res.lat_deg, res.lon_deg) - xy).T)
    return float(np.percentile(err, 95)), [(d.node, d.turn) for d in res.decisions]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_slow_turn_round_at_a_dead_end_is_not_walked_on(dead_end, seed: int) -> None:  # type: ignore[no-untyped-def]
    net, track, xy = dead_end
    p95_on, decisions = _p95_error_m(net, track, xy, MatchConfig(seed=seed).updated(turn_round_steps=16))
    assert decisions == [(2, "straight"), (2, "straight")]
    assert p95_on < 3.0
    # the class: without the mode the turning steps are walked on along the street (phantom progress)
    p95_off, _ = _p95_error_m(net, track, xy, MatchConfig(seed=seed))
    assert p95_on < p95_off


def test_turn_round_fields_are_checked() -> None:
    with pytest.raises(ConfigError, match="turn_round_advance"):
        MatchConfig().updated(turn_round_advance=1.5)
    with pytest.raises(ConfigError, match="turn_round_steps"):
        MatchConfig().updated(turn_round_steps=-1)


def test_the_sweep_likelihood_is_a_half_circle_of_heading_density() -> None:
    """While turning, a heading anywhere on the sweep's half circle explains the step equally, one on the
    other side short of the reverse bearing less, and before the side is known half as well (the density
    spread over the whole circle)."""
    k, h = 1.0 / np.radians(14.0) ** 2, np.radians(14.0) * np.sqrt(2.0 / np.pi)
    on_sweep = [_k.sweep_agree(90.0 + x, 90.0, 1.0, k, h) for x in (0.0, 45.0, 135.0, 180.0)]
    assert on_sweep == pytest.approx([h] * 4)
    assert _k.sweep_agree(0.0, 90.0, 1.0, k, h) < 1e-3 * h  # 90° the wrong way round
    assert _k.sweep_agree(0.0, 90.0, -1.0, k, h) == pytest.approx(h)  # the same heading, anticlockwise
    assert _k.sweep_agree(10.0, 90.0, 0.0, k, h) == pytest.approx(h / 2)


def long_way_left_walk(net: WalkNetwork) -> tuple[Track, np.ndarray]:
    """East 150 m to the crossing X, then a left turn (north) whose PDR heading sweeps the long way round:
    clockwise from east through south and west (the reverse bearing) to north over :data:`SWEEP_STEPS` steps
    on the spot, then north 60 m. Returns the track and the true east/north position (m) of every step."""
    n_in, n_out = int(150 / STEP_M), int(60 / STEP_M)
    sweep = 90.0 + 270.0 * np.arange(1, SWEEP_STEPS + 1) / SWEEP_STEPS
    heading = np.concatenate([np.full(n_in, 90.0), sweep, np.full(n_out, 360.0)])
    heading += np.random.default_rng(3).normal(0.0, 3.0, heading.size)
    x = np.concatenate([STEP_M * np.arange(1, n_in + 1), np.full(SWEEP_STEPS + n_out, STEP_M * n_in)])
    y = np.concatenate([np.zeros(n_in + SWEEP_STEPS), STEP_M * np.arange(1, n_out + 1)])
    t = (np.arange(heading.size) + 1) * 0.55
    start = net.node_xy[net.node_index(1)]
    lat0, lon0 = net.to_latlon(start[None, :])
    frame = LocalFrame(float(lat0[0]), float(lon0[0]))
    track = Track.from_steps(t, np.full(heading.size, STEP_M), heading, frame, t0_s=0.0, start_acc_m=3.0)
    return track, start + np.column_stack([x, y])


#: Steps of the long-way-round sweep of :func:`long_way_left_walk` (270°, 19° a step).
SWEEP_STEPS = 14


def _on_edge_to_x(net: WalkNetwork, cfg: MatchConfig) -> tuple[Any, ParticleFilter, Any, int, int]:
    """(graph, filter started at X = node 2, kernel views, the edge from node 1 to X, its direction towards X)."""
    g = graph_of(net)
    pf = ParticleFilter(g, cfg, g.node_xy[net.node_index(2)], 3.0)
    gv = _k._views(pf._gf, pf._gi, pf._dims)
    x1, x2 = net.node_index(1), net.node_index(2)
    e = next(i for i in range(g.edge_u.size) if {g.edge_u[i], g.edge_v[i]} == {x1, x2})
    return g, pf, gv, e, (1 if g.edge_v[e] == x2 else -1)


def _kernel_turn(net: WalkNetwork, cfg: MatchConfig, heading_deg: np.ndarray) -> tuple[int, int, int, int]:
    """One particle turning at the crossing X, arrived from the west (east-bound), stepped by the kernel's
    turn step through ``heading_deg`` (bias 0) until it leaves: (edge's far node, dir, node crossed, steps
    it turned); edge −1 when it never left."""
    far, de, v, k, _walked = _turn_until_left(net, cfg, heading_deg)
    return far, de, v, k


def _turn_until_left(net: WalkNetwork, cfg: MatchConfig, heading_deg: np.ndarray) -> tuple[int, int, int, int, float]:
    """As :func:`_kernel_turn`, with the metres the turn step gives it to walk on as it leaves last:
    (−1, 0, −1, len(heading_deg), 0.0) when it never left."""
    g, pf, gv, e, de = _on_edge_to_x(net, cfg)
    o = float(g.edge_length_m[e]) if de > 0 else 0.0
    tr = np.zeros(_k.TURN_ROWS)
    for k, h in enumerate(heading_deg):
        e, o, de, v, walked, still, _arrive, _a = _k._turn_step(
            pf._par, gv, int(pf._dims[3]), e, o, de, float(h), STEP_M, tr
        )
        if not still:
            far = g.edge_v[e] if de > 0 else g.edge_u[e]
            return int(far), int(de), int(v), k, float(walked)
    return -1, 0, -1, len(heading_deg), 0.0


def test_a_settled_turn_leaves_by_the_side_way_it_settles_on() -> None:
    """The turning particle's state stepped through the long way round at the crossing X of the dead-end
    network (east → south → west → north): with the settling end it waits while the heading passes the
    reverse bearing and leaves by the way north once the heading holds there; with the touching end (the
    first round's) it leaves reversed, west, as the heading reaches the reverse bearing."""
    net = dead_end_network()
    track, _xy = long_way_left_walk(net)
    n_in = int(150 / STEP_M)
    heading = np.asarray(track.heading_deg)[n_in : n_in + SWEEP_STEPS + 6]
    base = MatchConfig().updated(turn_round_steps=24)
    far_s, _d, node_s, k_s = _kernel_turn(net, base.updated(turn_round_settle_steps=3), heading)
    assert far_s == net.node_index(4) and node_s == net.node_index(2)  # left, by the way north, at X
    assert k_s >= SWEEP_STEPS  # it waited through the whole sweep (and the settling steps)
    far_t, _d, _node, k_t = _kernel_turn(net, base, heading)
    assert far_t == net.node_index(1) and k_t < SWEEP_STEPS  # the touching end: back west, mid-sweep


def test_a_long_way_left_turn_is_matched_left_with_the_settling_end() -> None:
    net = dead_end_network()
    track, xy = long_way_left_walk(net)
    cfg = MatchConfig(seed=0).updated(turn_round_steps=24, turn_round_settle_steps=3)
    p95, decisions = _p95_error_m(net, track, xy, cfg)
    assert decisions == [(2, "left")]
    assert p95 < 5.0


def test_settle_fields_are_checked() -> None:
    with pytest.raises(ConfigError, match="turn_round_settle_steps"):
        MatchConfig().updated(turn_round_settle_steps=-1)
    with pytest.raises(ConfigError, match="turn_round_settle_rate_deg"):
        MatchConfig().updated(turn_round_settle_rate_deg=0.0)


def quick_back_heading(sway_deg: float) -> np.ndarray:
    """A quick turn back at the crossing X, arrived east-bound: the PDR heading 180° round in two steps
    (east → south → west), then west with the step-by-step sway of a walker's heading, ``sway_deg`` to one
    side on one foot and to the other on the next, for 20 steps."""
    sway = 270.0 + sway_deg * np.where(np.arange(20) % 2 == 0, -1.0, 1.0)
    return np.concatenate([[180.0, 265.0], sway])


def test_a_quick_turn_back_leaves_at_once_not_after_the_longest_turn() -> None:
    """The class i20zb found on the 1-3-step control set (hieizan-006, -008): after a quick turn back the
    settling end waited for calm steps while the walker walked back. The PDR heading sways ±6° from foot to
    foot, so step to step it turns 12° and is never calm at 8° a step: the particle waits the whole
    ``turn_round_steps`` before it leaves. Over a stride (two steps) the sway cancels and the turn settles
    within a few steps; the quick end leaves on the step the heading first points back."""
    net = dead_end_network()
    heading = quick_back_heading(6.0)
    base = MatchConfig().updated(turn_round_steps=16, turn_round_settle_steps=3)
    west = net.node_index(1)
    _far, _d, _v, k_step = _kernel_turn(net, base, heading)
    assert k_step == 16  # the class: it waited for the longest turn (and then left back west)
    far_s, _d, _v, k_stride = _kernel_turn(net, base.updated(turn_round_settle_stride=1), heading)
    assert far_s == west and k_stride <= 6
    far_q, _dq, v_q, k_quick = _kernel_turn(
        net, base.updated(turn_round_settle_stride=1, turn_round_quick_steps=3), heading
    )
    assert far_q == west and k_quick == 1  # the step the heading reached the reverse bearing
    assert v_q == net.node_index(2)  # the turn back recorded at the crossing it waited at


def test_the_quick_end_does_not_cut_a_slow_sweep_short() -> None:
    """A sweep that reaches the reverse bearing only after the quick steps (the long way left round, 19° a
    step) still waits for the heading to settle and leaves north, with the quick end on."""
    net = dead_end_network()
    track, _xy = long_way_left_walk(net)
    n_in = int(150 / STEP_M)
    heading = np.asarray(track.heading_deg)[n_in : n_in + SWEEP_STEPS + 6]
    cfg = MatchConfig().updated(
        turn_round_steps=24, turn_round_settle_steps=3, turn_round_settle_stride=1, turn_round_quick_steps=3
    )
    far, _d, node, k = _kernel_turn(net, cfg, heading)
    assert far == net.node_index(4) and node == net.node_index(2) and k >= SWEEP_STEPS


def test_stride_and_quick_fields_are_checked() -> None:
    with pytest.raises(ConfigError, match="turn_round_settle_stride"):
        MatchConfig().updated(turn_round_settle_stride=2)
    with pytest.raises(ConfigError, match="turn_round_quick_steps"):
        MatchConfig().updated(turn_round_quick_steps=-1)
    with pytest.raises(ConfigError, match="turn_round_settle_give_up"):
        MatchConfig().updated(turn_round_settle_give_up=2)


def test_a_heading_settled_on_no_way_gives_the_turn_up() -> None:
    """A turn round at the crossing X whose heading settles north-east, on none of X's ways: without
    ``turn_round_settle_give_up`` it goes on turning (and explaining every heading by the sweep) for the
    whole ``turn_round_steps``; with it the turn ends once the heading has held, as the particle arrived
    (east-bound at X, no node crossed)."""
    net = dead_end_network()
    heading = np.concatenate([[150.0], 45.0 + 3.0 * np.where(np.arange(20) % 2 == 0, -1.0, 1.0)])
    base = MatchConfig().updated(turn_round_steps=16, turn_round_settle_steps=3, turn_round_settle_stride=1)
    _far, _d, _v, k_on = _kernel_turn(net, base, heading)
    assert k_on == 16
    far, de, v, k_up = _kernel_turn(net, base.updated(turn_round_settle_give_up=1), heading)
    assert k_up <= 6 and far == net.node_index(2) and de == 1 and v == -1


def _walked_on_leaving(net: WalkNetwork, cfg: MatchConfig, heading_deg: np.ndarray) -> tuple[int, float]:
    """(steps it turned, metres the turn step gives it to walk on as it leaves) of :func:`_turn_until_left`;
    (len(heading_deg), 0) when it never left."""
    _far, _de, _v, k, walked = _turn_until_left(net, cfg, heading_deg)
    return k, walked


def test_a_given_up_turn_walks_on_the_steps_it_turned() -> None:
    """The give-up of :func:`test_a_heading_settled_on_no_way_gives_the_turn_up`: without
    ``turn_round_give_up_walk`` the particle resumes where it waited (0 m to walk on); with it, it walks on
    the steps it spent turning, one step length (``STEP_M``) each, as a walker who never turned round."""
    net = dead_end_network()
    heading = np.concatenate([[150.0], 45.0 + 3.0 * np.where(np.arange(20) % 2 == 0, -1.0, 1.0)])
    base = MatchConfig().updated(
        turn_round_steps=16, turn_round_settle_steps=3, turn_round_settle_stride=1, turn_round_settle_give_up=1
    )
    k_off, walked_off = _walked_on_leaving(net, base, heading)
    k_on, walked_on = _walked_on_leaving(net, base.updated(turn_round_give_up_walk=1), heading)
    assert k_off == k_on <= 6 and walked_off == 0.0
    assert walked_on == pytest.approx(k_on * STEP_M)
    with pytest.raises(ConfigError, match="turn_round_give_up_walk"):
        MatchConfig().updated(turn_round_give_up_walk=2)


def _mid_start(cfg: MatchConfig, ahead_m: float, u: float) -> float:
    """The kernel's mid-edge draw for one particle on the way from 1 to the crossing X, east-bound,
    ``ahead_m`` metres short of X, look-ahead heading west (straight back), uniform draw ``u``: −1 when a
    turn round starts, else 0."""
    net = dead_end_network()
    g, pf, gv, e, de = _on_edge_to_x(net, cfg)
    ln = float(g.edge_length_m[e])
    o = ln - ahead_m if de > 0 else ahead_m
    _d, starts, _f = _k._mid_turn_back(gv.travel, gv.cum, gv.base, gv.fv1, gv.ls1, e, o, de, ahead_m, 270.0, u, pf._par)
    return float(starts)


def test_the_heading_driven_mid_edge_turn_round_leaves_the_node_ahead_to_the_exit_rule() -> None:
    """With ``turn_round_mid_prob`` a look-ahead heading straight back starts a turn round mid-edge at about
    that probability a step; with ``turn_round_mid_clear_m`` not within that many metres of the node ahead
    (X's exit rule takes the turn back there), and further back as before."""
    cfg = MatchConfig().updated(turn_round_steps=16, turn_round_quick_steps=3, turn_round_mid_prob=0.05)
    u = 0.0003 + 0.04  # above the prior's 0.0003, below the prior + the heading-driven 0.05
    assert _mid_start(cfg, 3.0, u) == -1.0 and _mid_start(cfg, 20.0, u) == -1.0
    clear = cfg.updated(turn_round_mid_clear_m=5.0)
    assert _mid_start(clear, 3.0, u) == 0.0
    assert _mid_start(clear, 20.0, u) == -1.0
    assert _mid_start(clear, 20.0, 0.0003 + 0.06) == 0.0  # above the prior + 0.05: no start
    with pytest.raises(ConfigError, match="turn_round_mid_clear_m"):
        MatchConfig().updated(turn_round_mid_clear_m=-1.0)
