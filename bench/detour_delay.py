"""Why detours are alarmed late: per recorded detour walk, when the filter's posterior left the route, when the
guide's rule fired, and what held it.

``python -m bench.detour_delay DIR [DIR ...] [--all] [--rule new|heading [--heading-past-m M]
[--heading-recent-m M]]``

Each DIR holds the walks ``python -m bench.guidance_eval --record DIR`` pickled (see ``bench.offroute_eval``). For
every detour walk, in true steps after the walker left the route (the delay ``bench.guidance_eval`` counts: the
true steps from leaving to the pushed step of the answer):

* ``half`` / ``mass``: the first answer whose posterior has at least half / ``off_route_mass`` of its weight
  farther than ``off_route_grace_m`` from the route (``Guide.route_distance_m``, on the first route);
* ``streak``: the first answer ending ``off_route_streak`` answers in a row with ``off_route_mass`` off;
* ``delay``: the guide's alarm (``--rule``: the default guide, or the heading test, by default with i21k's 4 m
  gate and 3 m window), every answer replayed with its re-plans;
* ``along``: the last answer before leaving, its matched progress minus the walker's true progress at the
  step it places (metres along the route; positive: the answer ran ahead, the step scale's error);
* ``err10``: metres between the matched point and the walker at the last answer within 10 steps of leaving;
* the relaxed rules' delays, each one constant of the rule replayed changed: ``streak 1``, ``grace 0``,
  ``mass 0.8``, ``no onset`` (the departure not asked: the streak alone fires);
* the detour's geometry: ``straight`` metres of route before the detour node from the last route node turning
  by STRAIGHT_TURN_DEG or more (:func:`straight_before_m`), ``route`` and ``exit`` the turn angles there
  (degrees, positive right) onto the route's next leg and onto the detour's first edge.

Each detour alarmed late (more than WITHIN steps after leaving, or never; as ``bench.guidance_eval`` counts it,
whatever came before) gets one class, the first that applies: ``false alarm before`` (a re-plan before leaving),
``lost`` (``err10`` over 10 m and under half the weight off the route by WITHIN steps), ``filter behind`` / ``filter
ahead`` (under half the weight off by WITHIN steps, the answer at least SCALE_M behind / ahead of the walker at
leaving: the step scale), ``filter lag`` (under half off by WITHIN steps otherwise), ``share`` (half reached,
``off_route_mass`` not, by WITHIN steps; ``+grace`` when grace 0 reaches it), ``streak`` (``off_route_mass``
reached, the streak not, by WITHIN), ``onset`` (the streak reached in time without a departure before it: the alarm
waits for the persistence), ``settle`` (the first route's settling answers), ``other``. ``--all`` lists the detours
alarmed in time too.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from bench.answer_lead import walk_rows
from bench.guidance_eval import _net
from bench.offroute_eval import (
    WITHIN,
    Walk,
    _answer_error,
    _answered_t,
    add_heading_rule_args,
    heading_rule,
    load,
    outcome,
    replay,
)
from navpdr.navigation.guidance import Guide, GuideConfig
from navpdr.navigation.route import Route, turn_at
from navpdr.network.walknetwork import WalkNetwork

#: An answer this far (metres along the route) behind or ahead of the walker at leaving is the step scale's.
SCALE_M = 3.0
#: A route node where the route turns by at least this (degrees) ends a straight (the matcher's along-track error
#: is corrected at a turn).
STRAIGHT_TURN_DEG = 30.0


#: The relaxed rules: one constant of the rule replayed changed at a time.
RELAXED: dict[str, dict[str, object]] = {
    "streak 1": {"off_route_streak": 1},
    "grace 0": {"off_route_grace_m": 0.0},
    "mass 0.8": {"off_route_mass": 0.8},
    "no onset": {"off_route_onset_answers": 0},
}


@dataclass
class Timeline:
    """One detour walk's timeline, in true steps after leaving the route (None: not within the recording)."""

    name: str
    delay: int | None
    false_before: bool
    half: int | None
    mass: int | None
    streak: int | None
    onset_ok: bool
    along_m: float
    err10_m: float
    relaxed: dict[str, int | None]
    grace0_mass: int | None
    straight_m: float
    route_deg: float
    exit_deg: float
    cls: str = ""


def _shares(w: Walk, cfg: GuideConfig) -> np.ndarray:
    """The posterior's off-route share at each recorded answer against the first route (a guide that never
    alarms; see ``bench.offroute_eval.shares_on_first_route``)."""
    guide = Guide(_net(w.map), w.rec["first_route"], replace(cfg, off_route_settle_steps=10**9))
    out = []
    for _t, e, off, sup, post, lead, speed, *_ in w.rec["kept"]:
        guide.update(e, off, sup, post, lead, speed)
        out.append(guide.shares[-1] if post is not None and post.edge.size else 0.0)
    return np.array(out)


def _first(steps: np.ndarray, ok: np.ndarray) -> int | None:
    """The first of ``steps`` (true steps after leaving, per answer) where ``ok`` holds, among answers after leaving."""
    sel = np.flatnonzero(ok & (steps >= 0))
    return int(steps[sel[0]]) if sel.size else None


def _streak_end(share: np.ndarray, steps: np.ndarray, cfg: GuideConfig) -> tuple[int | None, bool]:
    """(true steps after leaving at which ``off_route_streak`` answers in a row first reach ``off_route_mass``,
    whether one of the ``off_route_onset_answers`` answers before that streak had at most the onset share)."""
    n, mass = cfg.off_route_streak, cfg.off_route_mass
    for k in range(n - 1, len(share)):
        if steps[k] < 0 or not np.all(share[k - n + 1 : k + 1] >= mass):
            continue
        start = k - n + 1
        while start > 0 and share[start - 1] >= mass:
            start -= 1
        before = share[max(start - cfg.off_route_onset_answers, 0) : start]
        return int(steps[k]), bool(np.any(before <= cfg.off_route_onset_share))
    return None, False


def _along_at_leave(w: Walk) -> float:
    """The last answer before leaving: its route progress minus the walker's true progress at its own step."""
    r = walk_rows(w.rec)
    sel = np.flatnonzero((r["t"] < w.t_leave) & np.isfinite(r["answer"]))
    return float(r["answer"][sel[-1]] - r["true_ans"][sel[-1]]) if sel.size else math.nan


def straight_before_m(net: WalkNetwork, route: Route, k: int) -> float:
    """Metres of ``route`` from the last route node before ``route.nodes[k]`` where the route turns by at least
    STRAIGHT_TURN_DEG (or from the route's start) to ``route.nodes[k]``."""
    along = np.asarray(route.edge_start_m, dtype=np.float64)[1 : len(route.nodes) + 1]
    angle = [turn_at(net, int(n), int(route.edges[j]), int(route.edges[j + 1])) for j, n in enumerate(route.nodes)]
    turns = np.flatnonzero(np.abs(np.asarray(angle, dtype=np.float64)) >= STRAIGHT_TURN_DEG)
    before = turns[turns < k]
    return float(along[k] - (along[before[-1]] if before.size else 0.0))


def geometry(w: Walk) -> tuple[float, float, float]:
    """(metres of straight route before the detour node, the route's turn there, the detour's; degrees)."""
    net, route = _net(w.map), w.rec["first_route"]
    into, exit_ = (int(e) for e in w.rec["walked_edges"][w.rec["leave_i"] - 1 : w.rec["leave_i"] + 1])
    node = ({int(net.edge_u[into]), int(net.edge_v[into])} & {int(net.edge_u[exit_]), int(net.edge_v[exit_])}).pop()
    if node not in route.nodes:
        return math.nan, math.nan, math.nan
    k = route.nodes.index(node)
    straight = straight_before_m(net, route, k)
    return straight, turn_at(net, node, into, int(route.edges[k + 1])), turn_at(net, node, into, exit_)


def timeline(w: Walk, cfg: GuideConfig, rule: GuideConfig) -> Timeline:
    """The timeline of detour walk ``w``: the posterior against ``cfg`` (the default guide's test), the alarm
    of a guide with ``rule``, and the relaxed rules' alarms (RELAXED, each on ``rule``)."""
    _answered_t(w)
    tl = w.t_leave
    t = np.array([row[0] for row in w.rec["kept"]])
    steps = np.array([w.steps_between(tl, x) if x >= tl else -1 for x in t])
    share = _shares(w, cfg)
    share0 = _shares(w, replace(cfg, off_route_grace_m=0.0))
    false, delay = outcome(w, replay(w, rule))
    streak, onset_ok = _streak_end(share, steps, cfg)
    inside = np.flatnonzero((steps >= 0) & (steps <= WITHIN))
    err10 = _answer_error(w, int(inside[-1])) if inside.size else math.nan
    relaxed = {k: outcome(w, replay(w, replace(rule, **v)))[1] for k, v in RELAXED.items()}  # type: ignore[arg-type]
    return Timeline(w.name, delay, false, _first(steps, share >= 0.5), _first(steps, share >= cfg.off_route_mass),
                    streak, onset_ok, _along_at_leave(w), err10, relaxed,
                    _first(steps, share0 >= cfg.off_route_mass), *geometry(w))  # fmt: skip


def _by(x: int | None) -> bool:
    return x is not None and x <= WITHIN


def classify(tl: Timeline, cfg: GuideConfig) -> str:
    """The class of a detour alarmed late or never (see the module docstring); "in time" otherwise."""
    if _by(tl.delay):
        return "in time"  # as bench.guidance_eval counts it: whatever came before
    if tl.false_before:
        return "false alarm before"
    if not _by(tl.half):
        if tl.err10_m > 10.0:
            return "lost"
        if tl.along_m <= -SCALE_M:
            return "filter behind"
        if tl.along_m >= SCALE_M:
            return "filter ahead"
        return "filter lag"
    if not _by(tl.mass):
        return "share+grace" if _by(tl.grace0_mass) else "share"
    if not _by(tl.streak):
        return "streak"
    if not tl.onset_ok:
        return "onset"
    return "other"


def _fmt(x: int | None) -> str:
    return "-" if x is None else str(x)


def report(walks: list[Walk], rule: GuideConfig, show_all: bool = False) -> Counter[str]:
    """Print every detour's timeline (late and never only, unless ``show_all``) and the class counts."""
    cfg = GuideConfig()
    counts: Counter[str] = Counter()
    heads = "  ".join(f"{k:>8}" for k in RELAXED)
    print(f"{'walk':<34} {'delay':>5} {'half':>4} {'mass':>4} {'strk':>4} onset {'along':>6} {'err10':>5}  {heads}  "
          f"straight route  exit  class")  # fmt: skip
    delays = []
    for w in walks:
        if w.kind != "detour":
            continue
        tl = timeline(w, cfg, rule)
        tl.cls = classify(tl, cfg)
        counts[tl.cls] += 1
        if tl.delay is not None and not tl.false_before:
            delays.append(tl.delay)
        if tl.cls == "in time" and not show_all:
            continue
        rel = "  ".join(f"{_fmt(tl.relaxed[k]):>8}" for k in RELAXED)
        print(f"{tl.name:<34} {_fmt(tl.delay):>5} {_fmt(tl.half):>4} {_fmt(tl.mass):>4} {_fmt(tl.streak):>4} "
              f"{'yes' if tl.onset_ok else 'no':>5} {tl.along_m:+6.1f} {tl.err10_m:5.1f}  {rel}  "
              f"{tl.straight_m:8.0f} {tl.route_deg:+5.0f} {tl.exit_deg:+5.0f}  {tl.cls}")  # fmt: skip
    n = sum(counts.values())
    print(f"classes over {n} detours: " + ", ".join(f"{k} {v}" for k, v in counts.most_common()))
    if delays:
        q = np.percentile(delays, [50, 90, 100])
        print(f"delay (no false alarm before) p50 {q[0]:.0f}, p90 {q[1]:.0f}, max {q[2]:.0f}; all {sorted(delays)}")
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", type=Path, nargs="+")
    ap.add_argument("--all", action="store_true", help="list the detours alarmed in time too")
    ap.add_argument("--rule", choices=("new", "heading"), default="new",
                    help="new: the default guide; heading: the PDR heading test with the options below")  # fmt: skip
    add_heading_rule_args(ap, past_m=4.0, recent_m=3.0)  # i21k's
    args = ap.parse_args()
    rule = heading_rule(args) if args.rule == "heading" else GuideConfig()
    report(load(args.dirs), rule, args.all)


if __name__ == "__main__":
    main()
