"""The online session's answers on evaluation walks, for proving a speed change leaves them as they were (i22o).

    python -m bench.online_identity --walks 4 --out A.json [--evalset DIR]     # on one commit
    python -m bench.online_identity --walks 4 --out B.json --against A.json    # on another: compare
    python -m bench.online_identity --walks 4 --offline --out A.json           # the offline matches too

Replays the first ``--walks`` walks of every map of the flat evaluation set (``bench/out/evalset-flat``) through
``match_track_online`` (the PDR ``navpdr match`` runs, the fixes offline uses, default session), and writes
each walk's ``MatchResult.to_json()`` without the wall-clock latencies (``info.online.latency_ms``, which
differ on every run) and its per-step arrays unrounded (edge, offset, support, bias, scale, lat/lon: what
every push answered). ``--against``: the walks whose results differ, the steps whose edge differs, and exit
status 1 when any does. Self-contained (imports only navpdr), so it runs against another checkout's environment as well.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

EVALSET = Path(__file__).resolve().parents[1] / "bench" / "out" / "evalset-flat"


def _strip(x: Any) -> Any:
    """``x`` without any ``latency_ms`` key (recursively)."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k != "latency_ms"}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _record(res: Any) -> dict[str, Any]:
    """A result's JSON without latencies and its per-step arrays unrounded."""
    raw = {k: getattr(res, k).tolist() for k in ("edge", "offset_m", "support", "bias_deg", "step_scale",
                                                 "lat_deg", "lon_deg")}  # fmt: skip
    return {"json": _strip(res.to_json()), **raw}


def dump(evalset: Path, n_walks: int, offline: bool = False) -> dict[str, Any]:
    """Per walk (``map/stem``): the online result's JSON without latencies (``offline``: also
    ``match_track``'s, as ``offline:map/stem``)."""
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.online import match_track_online
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    manifest = json.loads((evalset / "manifest.json").read_text())
    out: dict[str, Any] = {}
    nets: dict[str, Any] = {}
    seen: dict[str, int] = {}
    for r in manifest["walks"]:
        if seen.get(r["map"], 0) >= n_walks:
            continue
        seen[r["map"]] = seen.get(r["map"], 0) + 1
        net = nets.get(r["map"]) or nets.setdefault(r["map"], WalkNetwork.load(evalset.parents[2] / r["map"]))
        walk = read_walk(evalset / r["walk"])
        track = run(walk, matching_pdr_config()).track
        res = match_track_online(track, net, walk.gnss, MatchConfig()).result
        out[r["walk"]] = _record(res)
        if offline:
            out["offline:" + r["walk"]] = _record(match_track(track, net, walk.gnss, MatchConfig()))
    return out


def compare(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Lines describing every difference (empty: identical)."""
    lines = []
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            lines.append(f"{key}: only in one")
            continue
        if json.dumps(a[key], sort_keys=True) == json.dumps(b[key], sort_keys=True):
            continue
        bad = sum(1 for x, y in zip(a[key]["edge"], b[key]["edge"], strict=False) if x != y)
        lines.append(f"{key}: results differ ({bad} steps with another edge)")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, default=4, help="first N walks of each map")
    ap.add_argument("--evalset", type=Path, default=EVALSET)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--against", type=Path, default=None, help="an earlier --out to compare with")
    ap.add_argument("--offline", action="store_true", help="also the offline matches (match_track) of the walks")
    a = ap.parse_args(argv)
    got = dump(a.evalset, a.walks, a.offline)
    a.out.write_text(json.dumps(got, sort_keys=True))
    print(f"{len(got)} walks, {sum(len(v['edge']) for v in got.values())} steps -> {a.out}")
    if a.against is None:
        return 0
    diff = compare(json.loads(a.against.read_text()), got)
    print("\n".join(diff) if diff else f"identical to {a.against} (but the wall-clock latencies)")
    return 1 if diff else 0


if __name__ == "__main__":
    raise SystemExit(main())
