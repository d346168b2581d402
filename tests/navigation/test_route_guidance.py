"""Guidance while walking: next instruction, off route after 5 confident steps then a new route, arrival."""

from __future__ import annotations

from dataclasses import replace

import pytest

from navpdr.errors import ConfigError
from navpdr.navigation.guidance import Guide, GuideConfig, Posterior, off_route_alarm
from navpdr.navigation.route import route

from .routenets import at, latlon, network


def _guide() -> tuple[object, Guide]:
    """The route on the hand-made graph, judged off-route from the first answer (the settling period of the
    default config has its own test)."""
    net = network()
    return net, Guide(net, route(net, latlon(20, 0), latlon(150, 100)), GuideConfig(off_route_settle_steps=0))


def test_next_instruction_distance_and_text_while_walking() -> None:
    net, g = _guide()
    a = g.update(*at(net, 30, 0))
    assert (a.progress_m, a.remaining_m) == (pytest.approx(10.0), pytest.approx(220.0))
    assert not a.off_route and not a.arrived
    assert a.next is not None
    assert (a.next["distance_m"], a.next["turn"], a.next["onto_street"], a.next["text"]) == (
        70.0, "left", "五条通", "in 70 m turn left onto 五条通",
    )  # fmt: skip
    a = g.update(*at(net, 100, 62))
    assert a.next is not None and a.next["text"] == "in 40 m turn right onto Top St" and a.next["distance_m"] == 38.0
    a = g.update(*at(net, 130, 100))
    assert a.next is not None and a.next["turn"] == "arrive" and a.next["distance_m"] == 20.0
    assert a.remaining_m == pytest.approx(20.0)


def test_every_instruction_is_announced_before_its_node() -> None:
    net, g = _guide()
    seen = []
    for x, y in [(20 + 0.7 * k, 0) for k in range(115)] + [(100, 0.7 * k) for k in range(143)]:
        a = g.update(*at(net, x, y))
        if a.next is not None:
            seen.append(a.next["node"])
    assert seen.index(4) > seen.index(2) and 2 in seen  # B then D were next before being reached


def test_progress_does_not_run_back() -> None:
    net, g = _guide()
    g.update(*at(net, 60, 0))
    a = g.update(*at(net, 55, 0))  # the matcher's position wobbles back
    assert a.progress_m == pytest.approx(40.0)


def test_off_route_after_four_confident_steps_then_rerouted() -> None:
    net, g = _guide()
    g.update(*at(net, 95, 0))
    answers = [g.update(*at(net, 100 + 5 * k, 0), support=0.9) for k in range(1, 5)]  # east past B, off route
    assert [a.off_route for a in answers] == [False, False, False, True]
    new = g.route
    assert new.distance_m == pytest.approx(20 + 100 + 50)  # back to B, then north: shorter than via C, F
    assert answers[-1].reroutes == 1 and answers[-1].remaining_m == pytest.approx(170.0)
    assert [(i.turn, i.onto_street) for i in new.instructions] == [("right", "五条通"), ("right", "Top St")]
    a = g.update(*at(net, 115, 0))
    assert not a.off_route and a.progress_m == pytest.approx(5.0)


def test_unconfident_or_just_past_the_node_is_not_off_route() -> None:
    net, g = _guide()
    g.update(*at(net, 95, 0))
    assert not any(g.update(*at(net, 100 + 5 * k, 0), support=0.3).off_route for k in range(1, 10))
    net, g = _guide()
    g.update(*at(net, 99, 0))
    a = [g.update(*at(net, 100.8, 0)) for _ in range(8)]  # 0.8 m past B on East St: within the 1 m grace
    assert not any(x.off_route for x in a) and a[-1].progress_m == pytest.approx(80.0)


def test_arrived_within_10_m_and_it_stays() -> None:
    net, g = _guide()
    assert not g.update(*at(net, 100, 50)).arrived
    a = g.update(*at(net, 141, 100))
    assert a.arrived and a.next is None and a.remaining_m == 0.0
    assert g.update(*at(net, 120, 100)).arrived
    assert set(a.to_json()) == {"next", "off_route", "arrived", "remaining_m", "progress_m", "reroutes"}


def test_config_validated() -> None:
    with pytest.raises(ConfigError):
        GuideConfig(off_route_steps=0)
    with pytest.raises(ConfigError):
        GuideConfig(min_support=1.5)
    with pytest.raises(ConfigError):
        GuideConfig(off_route_mass=-0.1)
    with pytest.raises(ConfigError):
        GuideConfig(off_route_settle_steps=-1)
    with pytest.raises(ConfigError):
        GuideConfig(off_route_streak=0)
    with pytest.raises(ConfigError):
        GuideConfig(off_route_onset_share=2.0)


def test_no_off_route_judged_while_settling_on_the_first_route() -> None:
    net, g = _guide()
    g = Guide(net, g.route, GuideConfig(off_route_settle_steps=6))
    assert GuideConfig().off_route_settle_steps == 20
    answers = [g.update(*at(net, 100 + 5 * k, 0), support=0.9) for k in range(1, 11)]  # off route from the start
    assert [a.off_route for a in answers].index(True) == 6 + 4 - 1  # 6 answers settling, then 4 in a row


def _posterior(net: object, points: list[tuple[float, float]], weights: list[float]) -> Posterior:
    import numpy as np

    where = [at(net, e, n) for e, n in points]  # type: ignore[arg-type]
    return Posterior(np.array([w[0] for w in where], dtype=np.int64), np.array([w[1] for w in where]),
                     np.asarray(weights, dtype=np.float64))  # fmt: skip


def test_off_route_share_of_the_posterior() -> None:
    net, g = _guide()
    share, where = g.off_route_share(_posterior(net, [(50, 0), (100, 40)], [0.5, 0.5]))  # both on the route
    assert share == 0.0 and where is None
    share, where = g.off_route_share(_posterior(net, [(100.5, 0), (100, -0.5)], [0.5, 0.5]))  # within the grace
    assert share == 0.0
    share, where = g.off_route_share(_posterior(net, [(100, 40), (130, 0), (140, 0), (100, -20)], [0.1, 0.3, 0.4, 0.2]))
    east = at(net, 130, 0)[0]
    assert share == pytest.approx(0.9) and where is not None and where[0] == east
    assert where[1] == pytest.approx((0.3 * at(net, 130, 0)[1] + 0.4 * at(net, 140, 0)[1]) / 0.7)


def test_off_route_from_the_posterior_while_the_answer_is_still_on_the_route() -> None:
    """The smoothed answer lags at B on the route; the posterior already holds the walker east of B: the
    alarm comes after off_route_streak such posteriors, re-planned from the posterior's off-route edge."""
    net, g = _guide()
    on = at(net, 99, 0)
    g.update(*on, 0.9, _posterior(net, [(95, 0)], [1.0]))  # held on the route
    answers = [g.update(*on, 0.9, _posterior(net, [(100 + 3 * k, 0), (99, 0)], [0.96, 0.04])) for k in range(1, 5)]
    assert [a.off_route for a in answers] == [False, False, True, False]  # the 3rd in a row; then a new route
    assert g.route.start.edge == at(net, 109, 0)[0] and g.route.start.offset_m == pytest.approx(at(net, 109, 0)[1])
    g2 = _guide()[1]
    g2.update(*on, 0.9, _posterior(net, [(95, 0)], [1.0]))
    mixed = [g2.update(*on, 0.9, _posterior(net, [(100 + 3 * k, 0), (99, 0)], [0.9, 0.1])) for k in range(1, 9)]
    assert not any(a.off_route for a in mixed)  # under 95 % of the weight off the route: no alarm
    node = replace(g2.cfg, off_route_node_mass=0.9)  # a departure at a node judged at 90 %
    g3 = Guide(net, g2.route, node)
    g3.update(*on, 0.9, _posterior(net, [(95, 0)], [1.0]))
    at_b = [g3.update(*on, 0.9, _posterior(net, [(100 + 3 * k, 0), (99, 0)], [0.9, 0.1])) for k in range(1, 5)]
    assert [a.off_route for a in at_b] == [False, False, True, False]  # 90 % left at B, 3 answers: the alarm


def test_a_close_following_instruction_is_announced_with_the_next() -> None:
    """B (turn left) and D (turn right) are 100 m apart: announced together only when then_within_m covers it."""
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    a = Guide(net, r, GuideConfig(then_within_m=100.0)).update(*at(net, 30, 0))
    assert a.next is not None and a.next["node"] == 2
    assert a.next["then"] == {"distance_m": 100.0, "turn": "right", "onto_street": "Top St", "node": 4}
    assert a.next["text"] == "in 70 m turn left onto 五条通, then in 100 m turn right onto Top St"
    b = Guide(net, r).update(*at(net, 30, 0))  # the default 30 m: too far apart
    assert b.next is not None and b.next["then"] is None and b.next["text"] == "in 70 m turn left onto 五条通"


def test_next_is_chosen_on_the_predicted_progress() -> None:
    """The matched point is 10 m before B, the walker (lead_m) 15 m further: B is behind them, D comes next; the
    walking speed adds announce_ahead_s of walking. The progress itself stays the matched one."""
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    a = Guide(net, r, GuideConfig(announce_ahead_s=0.0)).update(*at(net, 90, 0), lead_m=15.0, speed_mps=1.5)
    assert a.progress_m == pytest.approx(70.0)
    assert a.next is not None and a.next["node"] == 4 and a.next["distance_m"] == pytest.approx(95.0)
    b = Guide(net, r, GuideConfig(announce_ahead_s=2.0)).update(*at(net, 90, 0), lead_m=5.0, speed_mps=1.5)
    assert b.next is not None and b.next["node"] == 2 and b.next["distance_m"] == pytest.approx(2.0)  # 5 + 2 × 1.5 m
    assert b.next["text"] == "now turn left onto 五条通"
    c = Guide(net, r).update(*at(net, 90, 0))  # no lead: B is still ahead
    assert c.next is not None and c.next["node"] == 2 and c.next["distance_m"] == pytest.approx(10.0)


def test_a_turn_just_past_the_start_is_announced_once_not_passed_over() -> None:
    """A route planned 1.5 m before B (the first matched position): the predicted progress (lead and
    announce_ahead_s) is past B on the first answer, yet B was never named, so that answer says "now turn
    left" (as it did not before i21i); the next answer passes over it. 5 m past the prediction it is not named."""
    net = network()
    r = route(net, latlon(98.5, 0), latlon(150, 100))
    g = Guide(net, r)
    first = g.update(*at(net, 98.5, 0), lead_m=2.1, speed_mps=1.3)
    assert first.next is not None and first.next["node"] == 2 and first.next["text"] == "now turn left onto 五条通"
    second = g.update(*at(net, 98.5, 0), lead_m=2.1, speed_mps=1.3)
    assert second.next is not None and second.next["node"] == 4
    off = Guide(net, r, GuideConfig(unnamed_within_m=0.0)).update(*at(net, 98.5, 0), lead_m=2.1, speed_mps=1.3)
    assert off.next is not None and off.next["node"] == 4  # the behaviour before: passed over
    far = Guide(net, r).update(*at(net, 98.5, 0), lead_m=6.5, speed_mps=0.0)
    assert far.next is not None and far.next["node"] == 4


# ------------------------------------------------------------------------------------------ the off-route test
def test_route_distance_along_the_graph() -> None:
    """0 on the route; from a route node along the graph otherwise: 5 m down South St from B, 10 m down Side
    St from F (the end edge's far node is on the route's edges), 30 m along East St from B."""
    net, g = _guide()
    d = g.route_distance_m(_posterior(net, [(60, 0), (100, 50), (100, -5), (200, 90), (130, 0)], [0.2] * 5))
    assert d.tolist() == pytest.approx([0.0, 0.0, 5.0, 10.0, 30.0])


def test_off_route_alarm_needs_a_streak_and_a_departure() -> None:
    cfg = GuideConfig(off_route_streak=3, off_route_mass=0.9, off_route_onset_answers=4, off_route_onset_share=0.1)
    assert off_route_alarm([0.0, 0.0, 0.5, 0.95, 1.0, 1.0], cfg)  # held on the route, then a clean departure
    assert not off_route_alarm([0.0, 0.0, 0.5, 0.95, 1.0], cfg)  # the streak is 2 answers long
    assert not off_route_alarm([0.4, 0.5, 0.6, 0.8, 0.95, 1.0, 1.0], cfg)  # a creep: never held on the route
    assert off_route_alarm([0.4, 0.5, 0.6, 0.8, 0.95, 1.0, 1.0], replace(cfg, off_route_onset_answers=0))
    persist = replace(cfg, off_route_persist_steps=5)
    assert not off_route_alarm([0.5] * 4 + [0.95] * 4, persist) and off_route_alarm([0.5] * 4 + [0.95] * 5, persist)
    assert not off_route_alarm([0.0] * 3 + [1.0] * 3, cfg, first=4)  # the streak counts from `first` on


def _walk_past_b(g: Guide, net: object, off_share: list[float]) -> list[bool]:
    """Answers on the route at B while the posterior holds ``share`` of its weight east of B (off the route,
    a metre further each answer) and the rest 1 m before B: the alarms raised."""
    on = at(net, 99, 0)  # type: ignore[arg-type]
    g.update(*at(net, 95, 0))  # type: ignore[arg-type]
    return [
        g.update(*on, 0.9, _posterior(net, [(102 + k, 0), (99, 0)], [s, 1.0 - s])).off_route
        for k, s in enumerate(off_share)
    ]


def test_a_momentary_wrong_branch_does_not_alarm_a_real_detour_does() -> None:
    """The default test: a filter that puts its weight on East St past B for a few answers and comes back (a
    momentary wrong branch), or that slides off the route slowly (losing the walker) raises nothing; a
    departure from a route the filter held (the share 0 -> 1 within two answers) alarms on the
    ``off_route_steps``-th answer of the streak, well within 10 steps."""
    cfg = GuideConfig(off_route_settle_steps=0)
    net = network()
    r = route(net, latlon(20, 0), latlon(150, 100))
    wrong_branch = [0.0] * 6 + [0.6, 0.97, 0.99] + [0.0] * 10
    assert not any(_walk_past_b(Guide(net, r, cfg), net, wrong_branch))
    creep = [0.0] * 3 + [min(0.3 + 0.08 * k, 1.0) for k in range(20)]
    assert not any(_walk_past_b(Guide(net, r, cfg), net, creep))
    old = replace(cfg, off_route_onset_answers=0, off_route_persist_steps=0)
    assert any(_walk_past_b(Guide(net, r, old), net, creep))  # the streak alone (before i21e) alarms on it
    detour = [0.0] * 6 + [0.5, 0.98] + [1.0] * 10
    alarms = _walk_past_b(Guide(net, r, cfg), net, detour)
    assert alarms.index(True) == 7 + cfg.off_route_streak - 1


def test_node_departure_share_is_the_weight_that_left_at_the_walkers_route_node() -> None:
    """The walker at B (progress 79 m, B at 80 m): weight on East St or South St just past B left the route at
    B; weight on Side St (far from any route node near the walker) did not; weight on the route is not counted."""
    net, g = _guide()
    g.update(*at(net, 99, 0))
    post = _posterior(net, [(104, 0), (100, -6), (200, 50), (60, 0)], [0.3, 0.3, 0.2, 0.2])
    assert g.node_departure_share(post) == pytest.approx(0.6 / 0.8)
    assert g.node_departure_share(_posterior(net, [(60, 0)], [1.0])) == 0.0  # nothing off the route
    far = Guide(net, g.route, replace(g.cfg, off_route_node_m=3.0))
    far.update(*at(net, 99, 0))
    assert far.node_departure_share(post) == 0.0  # 4 and 6 m down the branches: beyond 3 m


def test_a_slow_departure_at_a_route_node_alarms_a_slow_creep_elsewhere_does_not() -> None:
    """The failure classes of the i21e test on recorded walks (docs/server.md, i21g), as share sequences:
    a filter following a detour at the node slowly (kyoto-station 51507: no answer at most 0.1 off the route
    among the 4 before the streak), a detour after a posterior that held 0.3 of its weight off the route
    (kusatsu 41502), a lost filter's creep away from any route node (kusatsu 41003)."""
    i21e = GuideConfig()  # the default: a departure at a node is judged as any other
    node = replace(i21e, off_route_node_mass=0.9, off_route_node_onset_share=0.4)  # bench.offroute_eval's NODE_RULE
    slow = [0.0, 0.0, 0.0, 0.02, 0.11, 0.41, 0.79, 0.949, 0.98, 1.0, 1.0]
    assert not off_route_alarm(slow, i21e, at_node=[1.0] * len(slow))
    assert off_route_alarm(slow, node, at_node=[1.0] * len(slow))
    assert not off_route_alarm(slow, node, at_node=[0.0] * len(slow))  # not at a node: as i21e
    held_some = [0.3, 0.31, 0.31, 0.32, 0.3, 0.27, 0.54, 0.96, 1.0, 1.0]
    assert not off_route_alarm(held_some, i21e, at_node=[1.0] * len(held_some))
    assert off_route_alarm(held_some, node, at_node=[1.0] * len(held_some))
    creep = [0.06, 0.11, 0.25, 0.43, 0.57, 0.74, 0.88, 0.94, 0.98, 1.0, 1.0]
    assert not off_route_alarm(creep, node, at_node=[0.2] * len(creep))
    assert not off_route_alarm(creep, node, at_node=[1.0] * len(creep))  # at a node too: never held on the route


def test_a_departure_at_a_node_needs_fewer_answers() -> None:
    """With ``off_route_node_streak`` 1 a sharp departure at the walker's route node alarms on its first answer
    at ``off_route_node_mass``; the same departure mid-edge still needs the full streak; a momentary wrong
    branch at the node that never reaches the node mass does not alarm."""
    cfg = replace(GuideConfig(), off_route_node_streak=1, off_route_node_mass=0.95)
    sharp = [0.0] * 6 + [0.03, 0.68, 0.98]
    assert off_route_alarm(sharp, cfg, at_node=[1.0] * 9)
    assert not off_route_alarm(sharp, cfg, at_node=[0.5] * 9) and not off_route_alarm(sharp, cfg)
    assert off_route_alarm([*sharp, 1.0, 1.0], cfg, at_node=[0.5] * 11)
    assert not off_route_alarm([0.0] * 6 + [0.6, 0.9], cfg, at_node=[1.0] * 8)
    assert not off_route_alarm(sharp, cfg, first=len(sharp), at_node=[1.0] * 9)  # still settling
