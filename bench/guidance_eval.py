"""Route guidance on simulated walks: instructions announced before their node, off-route alarms.

``python -m bench.guidance_eval [--data ../shared/data] [--only TEXT]``: every simulated walk with a truth
JSON (the shipped ``routes/`` walk and ``../shared/data/sim-independent``) is replayed in 1 s batches through
a :class:`navpdr.server.live.LiveSession` (stream PDR, online matcher, guide) with the destination at the
walk's last true position. The simulators' routes are not all shortest paths, so the first planned route is
the walked one on some walks and not on others:

* where it is, it counts the true decision nodes the walker passed that were announced (the guide's
  ``next``) before the matcher placed the walker past them (the state whose decisions first hold the node),
  and any ``off_route`` alarm, which is then false;
* where it is not, the walker leaves the planned route: it counts the true steps from the first true step
  on an edge off the route to the first ``off_route`` alarm (the issue's target: within 10 steps).

Prints one line per walk and the totals.
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

from navpdr.network.walknetwork import WalkNetwork
from navpdr.server.live import LiveSession, parse_batch
from navpdr.server.replay import split_batches

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Outcome:
    """One walk's guidance: true decision nodes passed and announced before passing, off_route alarms, whether
    the first planned route is the walked one, and (when the walker leaves it) the true steps from leaving it
    to the first alarm."""

    passed: int
    early: int
    alarms: int
    same: bool
    off_latency_steps: int | None


def evaluate(walk_csv: Path, truth_json: Path) -> Outcome:
    """Replay ``walk_csv`` through a live session with its last true position as the destination."""
    truth = json.loads(truth_json.read_text())
    name = Path(str(truth["map"])).stem  # "maps/kusatsu.graphml" or "kusatsu"
    net = WalkNetwork.load(ROOT / "maps" / f"{name}.graphml")
    steps = truth["steps"]
    live = LiveSession("eval", net, (float(steps[-1]["lat"]), float(steps[-1]["lon"])))
    passed_at: dict[int, int] = {}
    announced_at: dict[int, int] = {}
    alarm_t: list[float] = []
    first_route: list[int] | None = None
    route_t = 0.0
    for seq, body in enumerate(split_batches(walk_csv.read_text())):
        st = live.feed(seq, parse_batch(body))
        g = st["guidance"]
        if live.guide is not None and first_route is None:
            first_route = [int(net.node_ids[n]) for n in live.guide.route.nodes]
            route_t = float(st["t_s"])
        if g is not None:
            if g["off_route"]:
                alarm_t.append(float(st["t_s"]))
            if g["next"] is not None and g["next"]["node"] is not None:
                announced_at.setdefault(int(g["next"]["node"]), seq)
        for d in st["decisions"]:
            passed_at.setdefault(int(d["node"]), seq)
    true_nodes = [int(d["node"]) for d in truth["decisions"]]
    passed = [n for n in true_nodes if n in passed_at]
    early = [n for n in passed if n in announced_at and announced_at[n] < passed_at[n]]
    walked = [int(n) for n in truth.get("route_nodes") or truth.get("route", {}).get("nodes", [])]
    route = first_route or []
    same = (
        bool(route)
        and any(walked[i : i + len(route)] == route for i in range(len(walked)))
        and (len(route) >= len(walked) - 2)
    )
    latency = None
    if route and not same:  # the first true step on an edge off the planned route, then the first alarm
        on = {frozenset(p) for p in itertools.pairwise(route)}
        ends = set(route[:1] + route[-1:])
        t_off = next((float(s["t"]) for s in steps if float(s["t"]) > route_t and frozenset((s["u"], s["v"])) not in on
                      and not ({s["u"], s["v"]} & ends)), None)  # fmt: skip
        if t_off is not None:
            later = [t for t in alarm_t if t >= t_off]
            if later:
                latency = sum(1 for s in steps if t_off <= float(s["t"]) <= later[0])
    return Outcome(len(passed), len(early), len(alarm_t), same, latency)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--only", default="")
    args = ap.parse_args()
    walks = [ROOT / "routes" / "kusatsu-bkc-walk.csv", *sorted((args.data / "sim-independent").glob("*.csv"))]
    rows: list[tuple[str, Outcome]] = []
    for w in walks:
        tj = w.with_name(w.name.removesuffix(".csv") + ".truth.json")
        if args.only not in w.name or not tj.is_file():
            continue
        o = evaluate(w, tj)
        rows.append((w.name, o))
        steps = "-" if o.off_latency_steps is None else str(o.off_latency_steps)
        print(f"{w.name:<26} planned = walked {o.same!s:<5}  decision nodes passed {o.passed:3d}, announced "
              f"before {o.early:3d}  off_route alarms {o.alarms:2d}  steps from leaving the route to the alarm "
              f"{steps}")  # fmt: skip
    same = [o for _, o in rows if o.same]
    left = [o for _, o in rows if not o.same]
    print(f"planned route = walked route on {len(same)} walks: {sum(o.early for o in same)} of "
          f"{sum(o.passed for o in same)} passed decision nodes announced before, a false off_route on "
          f"{sum(1 for o in same if o.alarms)} walks")  # fmt: skip
    lat = [o.off_latency_steps for o in left if o.off_latency_steps is not None]
    print(f"walker leaves the planned route on {len(left)} walks: alarm within 10 steps on "
          f"{sum(1 for x in lat if x <= 10)}, later on {sum(1 for x in lat if x > 10)}, never on {len(left) - len(lat)}"
          f" (steps: {sorted(lat)})")  # fmt: skip


if __name__ == "__main__":
    main()
