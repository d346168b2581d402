"""Off-route alarms on recorded guidance walks: why each false or late alarm happened, and other rules replayed.

``python -m bench.offroute_eval DIR [DIR ...] [--classify] [--grid] [--grid-node] [--grid-heading] [--grid-recent]
[--rule old|new|node|heading [--heading-past-m M] [--heading-recent-m M]]``

Each DIR holds the walks ``python -m bench.guidance_eval --record DIR`` pickled (every answer on the first route
with the filter's posterior, compacted per 0.25 m of edge, and the walk's truth). The guide does not feed back
into the matcher, so replaying the recorded answers through a :class:`~navpdr.navigation.guidance.Guide` gives
the alarms a live session with that guide would have raised (up to the compaction).

``--classify`` names the cause of each followed walk's first false alarm and of each detour alarmed late (more
than 10 true steps after leaving the route) or never, with the guide given by ``--rule``:

* false alarms: ``lost`` (the matched answer > 10 m from the walker at the alarm), ``junction lag`` (the
  off-route weight sits within JUNCTION_M of a route node the walker turned at within the last LAG_STEPS true
  steps: the filter has not yet followed the turn), ``wrong branch`` (near a route node the matched progress
  passed within the last JUNCTION_M metres, the walker not turning there, the answers back on the route
  later), ``overconfident`` (the answer within 10 m of the walker, away from a junction: weight piled on an
  edge off the route close to the walker, e.g. a parallel way);
* detours: ``false alarm before`` (re-planned before the walker left), ``lost`` (the answer > 10 m off at the
  10th step after leaving), ``stayed on route`` (under half the weight off the route by the 10th step: the
  filter has not followed the turn), ``split`` (half or more, never the rule's share), ``streak broken``
  (the share reached, not for the rule's steps in a row), ``late``.

``--grid`` replays RULE_GRID (the hypothesis test's settings, see ``GuideConfig``) on the first route and
prints the best settings by followed walks without a false alarm + detours alarmed within 10 steps (and no
false alarm before) − detours never alarmed, with each count and the median delay. ``--grid-node`` does the
same over NODE_GRID, the settings of a departure at a route node (``GuideConfig.off_route_node_*``, i21g);
``--rule node`` replays the one it chose (NODE_RULE, not the default). ``--grid-heading`` replays HEADING_GRID,
the PDR heading test's settings (``GuideConfig.off_route_heading_*``, i21i), each on every answer (re-plans
included); it needs recordings made since the heading test (they keep the stream PDR's steps); ``--rule
heading`` replays HEADING_RULE (with ``--heading-past-m`` and ``--heading-recent-m`` on it). ``--grid-recent``
replays RECENT_GRID, the newest-metres heading window (i21k) with and without the gate, on HEADING_RULE.
"""

from __future__ import annotations

import argparse
import math
import pickle
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from bench.guidance_eval import _net, heading_of
from navpdr.navigation.guidance import NO_HEADING_TEST, Guide, GuideConfig, off_route_alarm

#: Metres from a route node within which off-route weight counts as "at the junction".
JUNCTION_M = 15.0
#: True steps since the walker turned at a route node within which a false alarm there is "junction lag".
LAG_STEPS = 12
#: Steps after leaving the route that an alarm may take (the issue's target).
WITHIN = 10


@dataclass
class Walk:
    """One recorded walk (see bench.guidance_eval._record)."""

    name: str
    kind: str
    map: str
    rec: dict[str, Any]

    @property
    def t_leave(self) -> float:
        if self.rec["leave_i"] is None:
            return math.inf
        on = {int(e) for e in self.rec["walked_edges"][: self.rec["leave_i"]]}
        t, e = self.rec["steps_t"], self.rec["steps_edge"]
        return float(next(tt for tt, ee in zip(t, e, strict=True) if int(ee) not in on))

    def steps_between(self, t0: float, t1: float) -> int:
        t = self.rec["steps_t"]
        return int(np.sum((t >= t0) & (t <= t1 + 1e-9)))


def load(dirs: list[Path]) -> list[Walk]:
    """Every recorded walk in ``dirs`` that reached a first route."""
    out = []
    for d in dirs:
        for p in sorted(d.glob("*.pkl")):
            with p.open("rb") as f:
                rec = pickle.load(f)
            if rec["first_route"] is not None:
                o = rec["outcome"]
                out.append(Walk(f"{d.name}/{p.stem}", o["kind"], o["map"], rec))
    return out


def replay(w: Walk, cfg: GuideConfig) -> list[tuple[int, float]]:
    """(answer index, time) of every ``off_route`` a guide with ``cfg`` raises on the walk's recorded answers
    (with the PDR heading each answer had, when the recording kept it)."""
    guide = Guide(_net(w.map), w.rec["first_route"], cfg)
    steps = w.rec.get("pdr_steps")
    alarms = []
    for k, (t, e, off, sup, post, lead, speed, *mark) in enumerate(w.rec["kept"]):
        if guide.update(e, off, sup, post, lead, speed, heading_of(steps, mark[0] if mark else None)).off_route:
            alarms.append((k, t))
    return alarms


def outcome(w: Walk, alarms: list[tuple[int, float]]) -> tuple[bool, int | None]:
    """(a false alarm before leaving the route, the delay in true steps of the first alarm after it or None)."""
    tl = w.t_leave
    false = any(t < tl for _, t in alarms)
    later = [t for _, t in alarms if t >= tl]
    return false, (w.steps_between(tl, later[0]) if later and math.isfinite(tl) else None)


# ------------------------------------------------------------------------------------------------ causes
def _answer_error(w: Walk, k: int) -> float:
    """Metres between the k-th recorded answer's matched point and the true step nearest its time."""
    net = _net(w.map)
    t, e, off = w.rec["kept"][k][:3]
    xy = net.interpolate([e], [off])[0]
    ts = w.rec["steps_t"]
    at = float(w.rec["where_t"][k]) if "where_t" in w.rec else t
    i = int(np.clip(np.searchsorted(ts, at), 0, len(ts) - 1))
    return float(np.hypot(*(xy - w.rec["steps_xy"][i])))


def _answered_t(w: Walk) -> None:
    """The time of the step each recorded answer places (the answers lag the pushed step): from ``where``."""
    if "where_t" in w.rec:
        return
    where = w.rec["where"]
    n = len(w.rec["kept"])
    w.rec["where_t"] = np.array([row[0] for row in where[len(where) - n :]])


def _share_off(guide: Guide, post: Any, margin_m: float) -> tuple[float, float]:
    """(share of the posterior's weight farther than margin_m from the route, its weighted mean distance)."""
    d = guide.route_distance_m(post)
    off = d > margin_m
    s = float(post.weight[off].sum())
    return s, float(np.dot(post.weight[off], np.minimum(d[off], 1e3)) / s) if s > 0 else 0.0


def _near_node(guide: Guide, post: Any, progress_m: float) -> tuple[int | None, float]:
    """The route node the off-route weight is nearest (by the particles' u/v ends), and how far (metres of
    route) the matched progress is past it (negative: not reached)."""
    route, net = guide.route, guide.network
    d = guide.route_distance_m(post)
    sel = d > 0
    if not sel.any():
        return None, math.nan
    e = post.edge[sel]
    ends = np.r_[net.edge_u[e], net.edge_v[e]]
    w = np.r_[post.weight[sel], post.weight[sel]]
    nodes = list(route.nodes)
    cand = [(float(w[ends == n].sum()), n) for n in set(ends.tolist()) if n in nodes]
    if not cand:
        return None, math.nan
    _, n = max(cand)
    k = nodes.index(n)
    return n, progress_m - route.edge_start_m[k + 1]


def classify_false(w: Walk, k: int, cfg: GuideConfig) -> str:
    """The cause of a false alarm at recorded answer ``k`` (see the module docstring)."""
    _answered_t(w)
    if _answer_error(w, k) > 10.0:
        return "lost"
    net = _net(w.map)
    guide = Guide(net, w.rec["first_route"], cfg)
    prog = 0.0
    for _t, e, off, *_ in w.rec["kept"][: k + 1]:
        p = guide.route.progress_m(e, off, prog)
        prog = max(prog, p) if p is not None else prog
    post = w.rec["kept"][k][4]
    node, past = _near_node(guide, post, prog)
    if node is None or not (-JUNCTION_M <= past <= JUNCTION_M):
        return "overconfident"
    turns = {i.node_index: i.turn for i in guide.route.instructions}
    t_alarm = w.rec["kept"][k][0]
    xy = net.node_xy[node]
    ts, sxy = w.rec["steps_t"], w.rec["steps_xy"]
    near = np.flatnonzero(np.hypot(*(sxy - xy).T) <= 3.0)
    turned_recently = bool(near.size) and w.steps_between(float(ts[near[-1]]), t_alarm) <= LAG_STEPS
    if turns.get(node, "straight") != "straight" and turned_recently:
        return "junction lag"
    return "wrong branch"


def classify_detour(w: Walk, alarms: list[tuple[int, float]], cfg: GuideConfig) -> str:
    """Why a detour's alarm came late or never (see the module docstring)."""
    false, _ = outcome(w, alarms)
    if false:
        return "false alarm before"
    _answered_t(w)
    tl = w.t_leave
    kept = w.rec["kept"]
    idx = [k for k, row in enumerate(kept) if row[0] >= tl and w.steps_between(tl, row[0]) <= WITHIN]
    if not idx:
        return "no answer"
    if _answer_error(w, idx[-1]) > 10.0:
        return "lost"
    guide = Guide(_net(w.map), w.rec["first_route"], cfg)
    share = [_share_off(guide, kept[k][4], cfg.off_route_grace_m)[0] for k in idx]
    if max(share) < 0.5:
        return "stayed on route"
    if max(share) < cfg.off_route_mass:
        return "split"
    if sum(1 for s in share if s >= cfg.off_route_mass) >= cfg.off_route_streak:
        return "streak broken"
    return "late"


def report_causes(walks: list[Walk], cfg: GuideConfig) -> None:
    """Counts (and the walks) per cause."""
    causes: dict[str, list[str]] = {}
    for w in walks:
        alarms = replay(w, cfg)
        false, delay = outcome(w, alarms)
        if w.kind == "follow" and false:
            cause = "false: " + classify_false(w, alarms[0][0], cfg)
        elif w.kind == "detour" and false:
            cause = "detour: false alarm before (" + classify_false(w, alarms[0][0], cfg) + ")"
        elif w.kind == "detour" and (delay is None or delay > WITHIN):
            cause = f"detour {'never' if delay is None else 'late'}: " + classify_detour(w, alarms, cfg)
        else:
            continue
        causes.setdefault(cause, []).append(f"{w.name}" + ("" if delay is None else f" ({delay} steps)"))
    for cause, names in sorted(causes.items()):
        print(f"  {cause:<48} {len(names):3d}  {', '.join(names)}")


# ------------------------------------------------------------------------------------------------ grid
#: The guide without the PDR heading test (i21e's test alone, the default before i21n): what the grids below
#: and the old rules are built on, so that they replay as they did when they chose their settings.
PLAIN = GuideConfig(**NO_HEADING_TEST)

#: --grid: every combination of these GuideConfig settings is replayed (the first alarm on the first route).
RULE_GRID: dict[str, tuple[Any, ...]] = {
    "off_route_grace_m": (1.0,),
    "off_route_streak": (3, 4),
    "off_route_mass": (0.9, 0.95),
    "off_route_onset_answers": (0, 4, 6, 8, 10),
    "off_route_onset_share": (0.05, 0.1, 0.2, 0.3),
    "off_route_persist_steps": (0, 10, 20, 30),
}


def shares_on_first_route(w: Walk, cfg: GuideConfig) -> tuple[np.ndarray, np.ndarray]:
    """The posterior's off-route share at each recorded answer, against the walk's first route, and the share of
    that weight that left at a route node near the walker (``Guide.node_departure_share``): a guide with
    ``cfg`` that never alarms, replayed (its progress is the progress of any guide up to its first alarm)."""
    guide = Guide(_net(w.map), w.rec["first_route"], replace(cfg, off_route_settle_steps=10**9))
    shares, nodes = [], []
    for _t, e, off, sup, post, lead, speed, *_ in w.rec["kept"]:
        guide.update(e, off, sup, post, lead, speed)
        has = post is not None and post.edge.size
        shares.append(guide.shares[-1] if has else 0.0)
        nodes.append(guide.node_shares[-1] if has else 0.0)
    return np.array(shares), np.array(nodes)


def first_alarm(w: Walk, shares: tuple[np.ndarray, np.ndarray], cfg: GuideConfig) -> float | None:
    """The time of the first answer at which the test fires on the first route (settling answers excepted)."""
    hist, at_node = shares[0].tolist(), shares[1].tolist()
    onset = max(cfg.off_route_onset_answers, cfg.off_route_node_onset_answers)
    keep = max(cfg.off_route_persist_steps, cfg.off_route_streak) + onset + 1
    settle = cfg.off_route_settle_steps
    low = min(cfg.off_route_mass, cfg.off_route_node_mass)
    for k in range(settle, len(hist)):
        if hist[k] < low:
            continue  # no streak ends here
        lo = max(k + 1 - keep, 0)
        if off_route_alarm(hist[lo : k + 1], cfg, max(settle - lo, 0), at_node[lo : k + 1]):
            return float(w.rec["kept"][k][0])
    return None


#: --grid-node: the departure at a route node (i21g), every combination on GuideConfig's other defaults
#: (``off_route_node_streak`` 0 and ``off_route_node_onset_answers`` 0: as for any departure, the i21e test).
NODE_GRID: dict[str, tuple[Any, ...]] = {
    "off_route_node_streak": (0, 1, 2),
    "off_route_node_mass": (0.8, 0.9, 0.95),
    "off_route_node_onset_answers": (0, 6, 8),
    "off_route_node_onset_share": (0.1, 0.3),
    "off_route_node_share": (0.9,),
}


#: --rule node: the departure at a route node as --grid-node chose it on the --seed 1 and 3 walks (i21g; not the
#: default: more false alarms on the held-out --seed 0 walks, docs/server.md).
NODE_RULE = replace(PLAIN, off_route_node_mass=0.9, off_route_node_onset_share=0.4)


#: --grid-heading: the PDR heading test (i21i, ``GuideConfig.off_route_heading_*``), every combination on
#: GuideConfig's other defaults, each replayed on every answer (re-plans included, as live).
HEADING_GRID: dict[str, tuple[Any, ...]] = {
    "off_route_heading_skip_m": (0.0, 1.0),
    "off_route_heading_min_m": (1.5,),
    "off_route_heading_count_ahead": (True, False),
    "off_route_heading_streak": (0, 1, 2),
    "off_route_heading_mass": (0.8, 0.95),
    "off_route_heading_hold": (True, False),
    # i21j: the gate on the metres walked past the node, on i21i's chosen skip / count_ahead / streak / hold only
    "off_route_heading_past_m": (0.0, 2.0, 4.0, 6.0, 8.0),
}

#: --rule heading: the heading test as --grid-heading chose it on the --seed 1 and 3 walks (i21i).
HEADING_RULE = replace(PLAIN, off_route_heading_test=True)


def add_heading_rule_args(ap: argparse.ArgumentParser, past_m: float, recent_m: float) -> None:
    """``--heading-past-m`` and ``--heading-recent-m`` (metres; defaults ``past_m`` and ``recent_m``): i21j's gate
    and i21k's window on ``--rule heading`` (:func:`heading_rule`)."""
    for name, what, default in (("past", "i21j's gate", past_m), ("recent", "i21k's window", recent_m)):
        ap.add_argument(f"--heading-{name}-m", type=float, default=default, metavar="M",
                        help=f"with --rule heading: GuideConfig.off_route_heading_{name}_m, {what} "
                        f"(default {default:g})")  # fmt: skip


def heading_rule(args: argparse.Namespace) -> GuideConfig:
    """HEADING_RULE with the gate and window of :func:`add_heading_rule_args`'s options."""
    return replace(HEADING_RULE, off_route_heading_past_m=args.heading_past_m,
                   off_route_heading_recent_m=args.heading_recent_m)  # fmt: skip


_WALKS: list[Walk] = []  # the walks --grid-heading's worker processes inherit (forked)


def _score_setting(setting: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    return setting, score(_WALKS, replace(PLAIN, off_route_heading_test=True, **setting))


def _gated(setting: dict[str, Any]) -> bool:
    """Whether a --grid-heading setting is one the gate on the metres past the node (``off_route_heading_past_m``,
    i21j) is tried on: i21i's chosen skip, counting and hold, with its confirmation (streak 2)."""
    return (setting["off_route_heading_skip_m"], setting["off_route_heading_count_ahead"]) == (1.0, False) and (
        setting["off_route_heading_streak"] == 2 and setting["off_route_heading_hold"]
    )


def grid_heading(walks: list[Walk], jobs: int = 2) -> None:
    """Per HEADING_GRID setting, replayed on every answer (:func:`score`): followed walks without a false alarm,
    detours alarmed within WITHIN steps with no false alarm before, never alarmed, the median delay; the best
    40 by clean + within − never, then the default guide's row."""
    import itertools

    keys = list(HEADING_GRID)
    settings = [dict(zip(keys, v, strict=True)) for v in itertools.product(*HEADING_GRID.values())]
    settings = [s for s in settings if s["off_route_heading_streak"] or s["off_route_heading_mass"] == 0.8]
    settings = [s for s in settings if s["off_route_heading_streak"] != 1 or s["off_route_heading_mass"] == 0.8]
    settings = [s for s in settings if s["off_route_heading_streak"] or s["off_route_heading_hold"]]
    settings = [s for s in settings if not s["off_route_heading_past_m"] or _gated(s)]
    run_heading_settings(walks, settings, jobs)


#: --grid-recent: the newest-metres heading window (i21k, ``GuideConfig.off_route_heading_recent_m``; 0: every
#: step since the mark), alone and with i21j's gate on the metres past the node, on i21i's chosen heading test.
RECENT_GRID: dict[str, tuple[Any, ...]] = {
    "off_route_heading_recent_m": (0.0, 2.0, 3.0, 5.0, 8.0),
    "off_route_heading_past_m": (0.0, 4.0, 6.0, 8.0),
}


def grid_recent(walks: list[Walk], jobs: int = 2) -> None:
    """Per RECENT_GRID setting (on HEADING_RULE), replayed on every answer: as :func:`grid_heading`."""
    import itertools

    keys = list(RECENT_GRID)
    settings = [dict(zip(keys, v, strict=True)) for v in itertools.product(*RECENT_GRID.values())]
    run_heading_settings(walks, settings, jobs)


def run_heading_settings(walks: list[Walk], settings: list[dict[str, Any]], jobs: int = 2) -> None:
    """Score each setting of the heading test (:func:`score`, in ``jobs`` processes) and print the best 40 by
    clean + within − never, then the default guide's row."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    _WALKS[:] = walks
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as ex:
        rows = list(ex.map(_score_setting, settings))
    base = score(walks, PLAIN)
    print(f"grid-heading: {len(rows)} settings; followed clean (of {base['followed']}), detours within {WITHIN} "
          f"steps with no false alarm before, never alarmed (of {base['detours']}), median delay")  # fmt: skip

    def line(r: dict[str, Any]) -> str:
        med = float(np.median(r["delays"])) if r["delays"] else math.nan
        return f"{r['clean']:3d} {r['within_clean']:3d} {r['never']:3d} {med:4.1f}"

    ranked = sorted(rows, key=lambda r: (-(r[1]["clean"] + r[1]["within_clean"] - r[1]["never"]), -r[1]["clean"]))
    for setting, r in ranked[:40]:
        print(f"  {line(r)}  " + " ".join(f"{k.removeprefix('off_route_heading_')}={v}" for k, v in setting.items()))
    print(f"  {line(base)}  the guide without the heading test (the default before i21n)")


def grid(walks: list[Walk], space: dict[str, tuple[Any, ...]] | None = None) -> None:
    """Per setting of ``space`` (default RULE_GRID), on the first route: followed walks without a false alarm,
    detours alarmed within WITHIN steps with no false alarm before, detours never alarmed, the median delay;
    the best 30 printed by clean + within − never."""
    import itertools

    space = RULE_GRID if space is None else space
    keys = list(space)
    cache: dict[tuple[float, float], list[tuple[np.ndarray, np.ndarray]]] = {}
    rows = []
    for values in itertools.product(*space.values()):
        setting = dict(zip(keys, values, strict=True))
        if _idle(setting, space):
            continue
        cfg = replace(PLAIN, **setting)
        ck = (cfg.off_route_grace_m, cfg.off_route_node_m)
        if ck not in cache:
            cache[ck] = [shares_on_first_route(w, cfg) for w in walks]
        clean = quick = never = 0
        delays = []
        for w, sh in zip(walks, cache[ck], strict=True):
            t = first_alarm(w, sh, cfg)
            false = t is not None and t < w.t_leave
            if w.kind == "follow":
                clean += not false
            elif t is None:
                never += 1
            elif not false:
                delays.append(w.steps_between(w.t_leave, t))
                quick += delays[-1] <= WITHIN
        rows.append((clean, quick, never, float(np.median(delays)) if delays else math.nan, setting))
    fol = sum(1 for w in walks if w.kind == "follow")
    print(f"grid: {len(rows)} settings; followed clean (of {fol}), detours within {WITHIN} steps with no false "
          f"alarm before, never alarmed (of {len(walks) - fol}), median delay")  # fmt: skip
    for clean, quick, never, med, setting in sorted(rows, key=lambda r: (-(r[0] + r[1] - r[2]), -r[0], r[3]))[:30]:
        named = " ".join(f"{k.removeprefix('off_route_')}={v}" for k, v in setting.items())
        print(f"  {clean:3d} {quick:3d} {never:3d} {med:4.0f}  {named}")


def _idle(setting: dict[str, Any], space: dict[str, tuple[Any, ...]]) -> bool:
    """Whether ``setting`` repeats another of the grid: the onset's share and persistence without an onset
    (left at their first values)."""
    if setting.get("off_route_onset_answers", 1) == 0:
        onset = (setting["off_route_onset_share"], setting["off_route_persist_steps"])
        if onset != (space["off_route_onset_share"][0], 0):
            return True
    return False


def score(walks: list[Walk], cfg: GuideConfig) -> dict[str, Any]:
    """Replaying every answer (re-plans included): followed walks and those without a false alarm; detours,
    those alarmed within WITHIN steps of leaving (as bench.guidance_eval counts them: whatever came before) and
    of them those with no false alarm before, those never alarmed after leaving; the delays (true steps)."""
    out: dict[str, Any] = {"followed": 0, "clean": 0, "detours": 0, "within": 0, "within_clean": 0, "never": 0}
    delays = []
    for w in walks:
        false, delay = outcome(w, replay(w, cfg))
        if w.kind == "follow":
            out["followed"] += 1
            out["clean"] += not false
            continue
        out["detours"] += 1
        if delay is None:
            out["never"] += 1
            continue
        delays.append(delay)
        out["within"] += delay <= WITHIN
        out["within_clean"] += delay <= WITHIN and not false
    out["delays"] = sorted(delays)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", type=Path, nargs="+")
    ap.add_argument("--classify", action="store_true")
    ap.add_argument("--grid", action="store_true")
    ap.add_argument("--grid-node", action="store_true", help="replay NODE_GRID (the departure at a route node)")
    ap.add_argument("--grid-heading", action="store_true", help="replay HEADING_GRID (the PDR heading test)")
    ap.add_argument("--grid-recent", action="store_true", help="replay RECENT_GRID (the newest-metres window)")
    ap.add_argument("--jobs", type=int, default=2, help="processes for --grid-heading and --grid-recent")
    rules = ("old: i21b-i21d; new: the default guide; node: i21g's departure at a node, not the default; heading: "
             "the PDR heading test (HEADING_RULE)")  # fmt: skip
    ap.add_argument("--rule", choices=("old", "new", "node", "heading"), default="new",
                    help=f"the guide for --classify ({rules})")  # fmt: skip
    add_heading_rule_args(ap, past_m=0.0, recent_m=0.0)
    args = ap.parse_args()
    walks = load(args.dirs)
    old = replace(PLAIN, off_route_streak=4, off_route_mass=0.9, off_route_onset_answers=0)
    cfg = {"old": old, "new": GuideConfig(), "node": NODE_RULE, "heading": heading_rule(args)}[args.rule]
    r = score(walks, cfg)
    d = r["delays"]
    print(f"{len(walks)} walks; --rule {args.rule}: followed without a false alarm {r['clean']}/{r['followed']}; "
          f"detours alarmed within {WITHIN} steps {r['within']}/{r['detours']} (with no false alarm before "
          f"{r['within_clean']}), never {r['never']}; delay p50 {np.median(d) if d else math.nan:g}, "
          f"all {d}")  # fmt: skip
    grids = (args.grid, args.grid_node, args.grid_heading, args.grid_recent)
    if args.classify and not any(grids):
        report_causes(walks, cfg)
    if args.grid:
        grid(walks)
    if args.grid_node:
        grid(walks, NODE_GRID)
    if args.grid_heading:
        grid_heading(walks, args.jobs)
    if args.grid_recent:
        grid_recent(walks, args.jobs)


if __name__ == "__main__":
    main()
