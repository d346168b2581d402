"""Guidance while walking: next instruction, off route after 5 confident steps then a new route, arrival."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.navigation.guidance import (
    HEADING_DEPARTED,
    HEADING_ON_ROUTE,
    HEADING_UNDECIDED,
    NO_HEADING_TEST,
    Guide,
    GuideConfig,
    PdrHeading,
    Posterior,
    heading_verdict,
    off_route_alarm,
    recent_weight_m,
)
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


# ------------------------------------------------------------------------------------------ the heading test (i21i)
STEP_M, STEP_S = 0.7, 0.5  # the constructed walks' step length (m) and period (s)


def _without_heading(**fields: object) -> GuideConfig:
    """The guide without its heading test (i21e's off-route test alone, the default before i21n), with
    ``fields``: what the tests below compare the heading test (with no gate and no window unless they set one)
    against."""
    return GuideConfig(**{**NO_HEADING_TEST, **fields})


def _walk_at_b(net: object, cfg: GuideConfig, turn_north: bool, share: list[float]) -> tuple[list[bool], Guide]:
    """A walker comes east along East St to B (x = 100 m) one 0.7 m step per answer and there turns north onto
    五条通 with the route (``turn_north``) or goes straight on along East St, off the route (a detour). The PDR
    heading (each answer sees the steps up to 3 beyond the one it places) says which. The filter puts
    ``share[i]`` of its weight on East St past B at answer i, 1.4 m ahead of the answer (off the route), and the
    rest on 五条通 (on it); the answer is the heavier point. The alarms raised, and the guide."""
    r = route(net, latlon(20, 0), latlon(150, 100))  # type: ignore[arg-type]
    g = Guide(net, r, cfg)  # type: ignore[arg-type]
    n = len(share)
    walked = np.arange(n + 4) * STEP_M  # metres from x = 90 after each step
    heading = np.where((walked <= 10.0) | ~np.bool_(turn_north), 90.0, 0.0)
    t = np.arange(n + 4) * STEP_S
    alarms = []
    for i, s in enumerate(share):
        x = 90.0 + walked[i]
        east = (max(x, 101.5) + 1.4, 0.0)
        north = (100.0, max(x - 100.0, 0.0) + 1.4) if x > 100.0 else (x + 1.4, 0.0)
        post = _posterior(net, [east, north], [s, 1.0 - s])
        ans = east if s >= 0.5 else (north if x > 100.0 else (x, 0.0))
        pdr = PdrHeading(t[: i + 4], heading[: i + 4], np.full(i + 4, STEP_M), float(t[i]))
        alarms.append(g.update(*at(net, *ans), 0.9, post, heading=pdr).off_route)  # type: ignore[arg-type]
    return alarms, g


#: The junction lag: the filter goes straight on at B while the walker turns north with the route, the weight
#: leaving the route at once (as at a real departure) and coming back to the route 12 answers later.
LAG = [0.0] * 16 + [1.0] * 12 + [0.0] * 6
#: A slow detour (the kyoto-station 51507 shape, docs/server.md): no answer at most 0.1 off the route among
#: the 4 before the streak, so the default test waits for its 30-answer persistence.
SLOW = [0.0] * 14 + [0.02, 0.11, 0.41, 0.79, 0.949, 0.98] + [1.0] * 14


def test_a_junction_lag_is_held_back_when_the_pdr_heading_follows_the_route() -> None:
    """The guide without the heading test alarms on the junction lag (a false alarm); with the heading test, the
    PDR heading since B agrees with 五条通 (the route's next leg, north) and not with East St (where the weight
    went), so the alarm is held back."""
    net = network()
    base = _without_heading(off_route_settle_steps=0)
    assert any(_walk_at_b(net, base, True, LAG)[0])
    alarms, g = _walk_at_b(net, replace(base, off_route_heading_test=True), True, LAG)
    assert not any(alarms) and HEADING_ON_ROUTE in g.headings


def test_a_detour_is_confirmed_sooner_when_the_pdr_heading_follows_the_branch() -> None:
    """The same walk going straight on at B (a detour): without the heading test the guide alarms only at its
    persistence; with the heading test the PDR heading since B agrees with East St and not with 五条通, and the
    alarm comes once ``off_route_heading_streak`` answers had ``off_route_heading_mass`` off the route."""
    net = network()
    base = _without_heading(off_route_settle_steps=0)
    slow_default = _walk_at_b(net, base, False, SLOW)[0]
    assert not any(slow_default)  # within these 34 answers: the persistence (30 in a row) is not reached
    cfg = replace(base, off_route_heading_test=True)
    alarms, g = _walk_at_b(net, cfg, False, SLOW)
    first = alarms.index(True)
    high = [k for k, s in enumerate(SLOW) if s >= cfg.off_route_heading_mass]
    assert first == high[cfg.off_route_heading_streak - 1] and g.reroutes == 1
    assert first - 14 <= 10  # within 10 answers (steps) of reaching B
    held = _walk_at_b(net, replace(cfg, off_route_heading_streak=0), False, SLOW)[0]
    assert not any(held)  # the confirmation is what alarms: without it, as the default
    hold = _walk_at_b(net, replace(cfg, off_route_heading_hold=False), True, LAG)[0]
    assert any(hold)  # and the hold is what keeps the junction lag quiet
    # the same sharp departure the default test alarms on still alarms with the heading test
    sharp = [0.0] * 16 + [1.0] * 12
    assert any(_walk_at_b(net, base, False, sharp)[0]) and any(_walk_at_b(net, cfg, False, sharp)[0])


def test_heading_verdict_needs_agreement_and_a_margin() -> None:
    cfg = GuideConfig()
    assert heading_verdict(85.0, 0.0, 90.0, cfg) == HEADING_DEPARTED
    assert heading_verdict(355.0, 0.0, 90.0, cfg) == HEADING_ON_ROUTE  # across north
    assert heading_verdict(45.0, 0.0, 90.0, cfg) == HEADING_UNDECIDED  # halfway: agrees with neither
    assert heading_verdict(10.0, 0.0, 25.0, cfg) == HEADING_UNDECIDED  # both within 30°: no margin
    assert heading_verdict(180.0, 0.0, 90.0, cfg) == HEADING_UNDECIDED  # back the way they came


def test_heading_since_node_waits_for_the_steps_past_the_node_and_forgets_far_ones() -> None:
    """No mark before any answer near a route intersection; too few metres past B: None; far past B (beyond
    the window): None."""
    net = network()
    cfg = replace(_without_heading(off_route_settle_steps=0), off_route_heading_test=True)
    g = Guide(net, route(net, latlon(20, 0), latlon(150, 100)), cfg)
    steps = PdrHeading(np.arange(80) * STEP_S, np.zeros(80), np.full(80, STEP_M), 0.0)
    assert g.heading_since_node(steps) is None
    g.update(*at(net, 99.5, 0), heading=PdrHeading(steps.t_s[:1], steps.heading_deg[:1], steps.length_m[:1], 0.0))
    few = PdrHeading(steps.t_s[:3], steps.heading_deg[:3], steps.length_m[:3], 0.0)
    assert g.heading_since_node(few) is None
    some = PdrHeading(steps.t_s[:12], steps.heading_deg[:12], steps.length_m[:12], 0.0)
    assert g.heading_since_node(some) == pytest.approx(0.0)
    assert g.heading_since_node(steps) is None  # 55 m past B: beyond off_route_heading_window_m


# ------------------------------------------------- the heading test's gate on the metres walked past the node (i21j)
#: The filter's weight runs past B ahead of the walker (the kyoto-station 50002 shape, docs/server.md i21i): it
#: leaves the route from answer 4 (the walker 7.2 m before B), climbing with no answer at most 0.1 off the route
#: among the 4 before its top (so i21e's test has no onset), and comes back once the walker has turned at B.
AHEAD = [0.0] * 4 + [0.2, 0.4, 0.6, 0.8, 0.96, 0.98, 0.7, 0.3] + [0.0] * 14


def _weight_ahead_at_b(net: object, cfg: GuideConfig, share: list[float]) -> list[bool]:
    """A walker comes east along East St from x = 90 m, one 0.7 m step per answer, and turns north onto 五条通
    with the route at B (x = 100 m). At answer i the filter puts ``share[i]`` of its weight on East St 2.9 m
    past B (off the route) and the rest where the walker's answered step is (on the route); the answer is the
    heavier point. The PDR steps (up to 3 beyond the answered one) head east until B, then north. The alarms."""
    return _answer_ahead_at_b(net, cfg, share, lead_m=0.0, off_x=102.9)


def test_the_gate_holds_back_a_weight_that_runs_past_the_node_ahead_of_the_walker() -> None:
    """Without the gate the heading test reads the straight-in approach as "went straight on" and alarms (a false
    alarm; i21e's test alone does not); with ``off_route_heading_past_m`` the walker has not walked that far
    past B when the weight tops out, so there is no alarm."""
    net = network()
    base = _without_heading(off_route_settle_steps=0)
    assert not any(_weight_ahead_at_b(net, base, AHEAD))
    heading = replace(base, off_route_heading_test=True)
    ungated = _weight_ahead_at_b(net, heading, AHEAD)
    assert ungated.index(True) == AHEAD.index(0.98)  # the second answer with 0.95 off the route
    assert not any(_weight_ahead_at_b(net, replace(heading, off_route_heading_past_m=4.0), AHEAD))


def test_the_gate_lets_a_straight_on_detour_alarm_once_the_walker_is_past_it() -> None:
    """A real detour straight on at B (``_walk_at_b``'s slow one) still alarms with the gate: at the same answer
    when the walker is already 4 m past B there, and with an 8 m gate at the first answer whose PDR steps since
    the marked answer (the last on the route, 0.2 m before B) reach 8 m past B."""
    net = network()
    cfg = replace(_without_heading(off_route_settle_steps=0), off_route_heading_test=True)
    first = _walk_at_b(net, cfg, False, SLOW)[0].index(True)
    assert _walk_at_b(net, replace(cfg, off_route_heading_past_m=4.0), False, SLOW)[0].index(True) == first
    mark = 14  # the last answer on the route before B: x = 99.8 m
    past = [(i + 3 - mark) * STEP_M - 0.2 for i in range(len(SLOW))]  # metres past B by the PDR, per answer
    late = _walk_at_b(net, replace(cfg, off_route_heading_past_m=8.0), False, SLOW)[0].index(True)
    assert late > first and late == next(i for i in range(first, len(SLOW)) if past[i] >= 8.0 - 1e-9)
    assert late - 14 <= 10  # still within 10 answers (steps) of reaching B


def test_walked_past_node_m_counts_from_the_marked_answer() -> None:
    net = network()
    cfg = replace(_without_heading(), off_route_heading_test=True)
    g = Guide(net, route(net, latlon(20, 0), latlon(150, 100)), cfg)
    steps = PdrHeading(np.arange(20) * STEP_S, np.full(20, 90.0), np.full(20, STEP_M), 0.0)
    assert g.walked_past_node_m(steps) is None  # no mark yet
    g.update(*at(net, 97.0, 0), heading=PdrHeading(steps.t_s[:1], steps.heading_deg[:1], steps.length_m[:1], 0.0))
    assert g.walked_past_node_m(steps) == pytest.approx(19 * STEP_M - 3.0)  # 3 m short of B at the mark
    with pytest.raises(ConfigError):
        GuideConfig(off_route_heading_past_m=-1.0)


# ---------------------------------------------------------- the heading over the newest metres of steps only (i21k)
def test_recent_weight_m_keeps_the_newest_metres() -> None:
    """Whole steps at the end, the part inside for the step straddling the window's start, nothing before it."""
    got = recent_weight_m(np.full(5, STEP_M), 2.0)
    assert got == pytest.approx([0.0, 0.0, 0.6, 0.7, 0.7]) and got.sum() == pytest.approx(2.0)
    assert recent_weight_m(np.array([0.5, 0.8]), 10.0) == pytest.approx([0.5, 0.8])
    with pytest.raises(ConfigError):
        GuideConfig(off_route_heading_recent_m=-1.0)


def test_heading_since_node_over_the_newest_metres_sees_a_turn() -> None:
    """10 m east then 3 m north past the marked node: the mean over all of them points east of north-east; over
    the newest 3 m it points north."""
    net = network()
    cfg = replace(_without_heading(off_route_settle_steps=0, off_route_heading_skip_m=0.0), off_route_heading_test=True)
    length = np.r_[np.full(10, 1.0), np.full(3, 1.0)]
    heading = np.r_[np.full(10, 90.0), np.zeros(3)]
    steps = PdrHeading(np.arange(14) * STEP_S, np.r_[90.0, heading], np.r_[1.0, length], 0.0)
    for c, want in ((cfg, 90.0 - 16.7), (replace(cfg, off_route_heading_recent_m=3.0), 0.0)):
        g = Guide(net, route(net, latlon(20, 0), latlon(150, 100)), c)
        g.update(*at(net, 99.5, 0), heading=PdrHeading(steps.t_s[:1], steps.heading_deg[:1], steps.length_m[:1], 0.0))
        assert g.heading_since_node(steps) == pytest.approx(want, abs=0.1)


#: The filter's weight runs straight on past B from answer 4 and stays there for 16 answers while the walker,
#: behind the answer, reaches B and turns north with the route (the kyoto-station 50002 shape, docs/server.md i21k).
AHEAD_LONG = [0.0] * 4 + [0.2, 0.4, 0.6, 0.8] + [1.0] * 16 + [0.0] * 10


def _answer_ahead_at_b(
    net: object, cfg: GuideConfig, share: list[float], lead_m: float, off_x: float = 101.4
) -> list[bool]:
    """A walker comes east along East St from x = 90 m, one 0.7 m step per answer, and turns north onto 五条通
    with the route at B (x = 100 m); the answers place them ``lead_m`` metres further along the route than
    they are. At answer i the filter puts ``share[i]`` of its weight on East St at x = ``off_x`` (off the route)
    and the rest at the answered point; the answer is the heavier point. The PDR steps (up to 3 beyond the
    answered one) head east until B, then north. The alarms."""
    g = Guide(net, route(net, latlon(20, 0), latlon(150, 100)), cfg)  # type: ignore[arg-type]
    walked = np.arange(len(share) + 4) * STEP_M
    heading = np.where(walked <= 10.0, 90.0, 0.0)
    t = np.arange(len(share) + 4) * STEP_S
    alarms = []
    for i, s in enumerate(share):
        x = 90.0 + walked[i] + lead_m
        here = (x, 0.0) if x <= 100.0 else (100.0, x - 100.0)
        post = _posterior(net, [(off_x, 0.0), here], [s, 1.0 - s])
        pdr = PdrHeading(t[: i + 4], heading[: i + 4], np.full(i + 4, STEP_M), float(t[i]))
        ans = (off_x, 0.0) if s >= 0.5 else here
        alarms.append(g.update(*at(net, *ans), 0.9, post, heading=pdr).off_route)  # type: ignore[arg-type]
    return alarms


def test_the_newest_metres_hold_back_a_weight_that_ran_ahead_once_the_walker_turned() -> None:
    """With the answer 6 m ahead of the walker, i21j's 8 m gate only moves the false alarm to when the walker is
    past B and turning: the mean heading since the mark is still mostly the straight-in steps. Over the newest
    3 m the heading is the route's (north), so the hold keeps it quiet."""
    net = network()
    gated = replace(_without_heading(off_route_settle_steps=0), off_route_heading_test=True,
                    off_route_heading_past_m=8.0)  # fmt: skip
    assert any(_answer_ahead_at_b(net, replace(gated, off_route_heading_past_m=0.0), AHEAD_LONG, 6.0))
    assert any(_answer_ahead_at_b(net, gated, AHEAD_LONG, 6.0))
    assert not any(_answer_ahead_at_b(net, replace(gated, off_route_heading_recent_m=3.0), AHEAD_LONG, 6.0))


def test_a_straight_on_detour_still_alarms_over_the_newest_metres() -> None:
    """``_walk_at_b``'s slow detour straight on at B: the newest metres head east like all of them, so the alarm
    comes at the same answer as without the window, with and without the gate."""
    net = network()
    cfg = replace(_without_heading(off_route_settle_steps=0), off_route_heading_test=True)
    for c in (cfg, replace(cfg, off_route_heading_past_m=8.0)):
        first = _walk_at_b(net, c, False, SLOW)[0].index(True)
        assert _walk_at_b(net, replace(c, off_route_heading_recent_m=3.0), False, SLOW)[0].index(True) == first


def test_the_default_guide_runs_the_gated_heading_test_over_the_newest_metres() -> None:
    """Since i21n the default guide runs the heading test with i21j's 4 m gate and i21k's 3 m window: the
    junction lag, the weight running past B and an answer up to 3 m ahead of a walker who turns with the route stay
    quiet, and the slow detour straight on at B alarms within 10 answers (steps) of reaching it, which the guide
    without the test does not. An answer 4 m or more ahead is still a false alarm (the cost the held-out seeds
    show: docs/server.md, i21k and i21n)."""
    net = network()
    cfg = GuideConfig(off_route_settle_steps=0)
    assert cfg.off_route_heading_test and (cfg.off_route_heading_past_m, cfg.off_route_heading_recent_m) == (4.0, 3.0)
    assert not any(_walk_at_b(net, cfg, True, LAG)[0])
    assert not any(_weight_ahead_at_b(net, cfg, AHEAD))
    assert not any(_answer_ahead_at_b(net, cfg, AHEAD_LONG, 3.0)) and any(_answer_ahead_at_b(net, cfg, AHEAD_LONG, 4.0))
    assert _walk_at_b(net, cfg, False, SLOW)[0].index(True) - 14 <= 10
    assert not any(_walk_at_b(net, _without_heading(off_route_settle_steps=0), False, SLOW)[0])
