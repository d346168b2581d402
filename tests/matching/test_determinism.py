"""The same walk and seed give the same bytes, in any process, at any time, beside any other match.

Each child process runs what ``navpdr match`` runs (the default PDR, then ``match_walk`` with three filter
runs, so the third reuses the released history arrays of the second) on an undated copy of the demo walk
and prints the match JSON and the PDR headings at full precision. The walk is undated on purpose: the
PDR once took an undated walk's magnetic declination at the wall-clock time, so the headings (and, on
near-ties, the run kept) changed from one process to the next. In one process, matches on threads at once
and a walk matched after another (the per-thread pool of released history arrays) are checked too.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT

CHILD = """
import json, sys
from navpdr.matching import MatchConfig, match_walk
from navpdr.network.walknetwork import WalkNetwork
from navpdr.walk import read_walk

walk = read_walk(sys.argv[1])
cfg = MatchConfig().updated(n_particles=200, min_runs=3, max_runs=3)
res, track = match_walk(walk, WalkNetwork.load(sys.argv[2]), cfg)
sys.stdout.write(json.dumps({"match": res.to_json(), "heading_deg": track.heading_deg.tolist()}))
"""


def _undated_walk(tmp: Path) -> Path:
    src = (ROOT / "routes" / "kusatsu-bkc-walk.csv").read_text().splitlines(keepends=True)
    kept = [line for line in src if not line.startswith("# t0_unix_s")]
    assert len(kept) == len(src) - 1
    out = tmp / "undated.csv"
    out.write_text("".join(kept))
    return out


def _start(walk: Path) -> subprocess.Popen[bytes]:
    args = [sys.executable, "-c", CHILD, str(walk), str(ROOT / "maps" / "kusatsu.graphml")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen(args, cwd=walk.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _output(p: subprocess.Popen[bytes]) -> bytes:
    out, err = p.communicate()
    assert p.returncode == 0, err.decode()
    return out


def test_same_bytes_in_five_processes_and_two_concurrent(tmp_path: Path) -> None:
    walk = _undated_walk(tmp_path)
    outputs = [_output(_start(walk)) for _ in range(5)]
    pair = [_start(walk), _start(walk)]  # two at once: whatever the scheduling
    outputs += [_output(p) for p in pair]
    assert b'"evidence_per_step"' in outputs[0]
    assert all(o == outputs[0] for o in outputs), [i for i, o in enumerate(outputs) if o != outputs[0]]


def test_same_bytes_on_threads_and_after_other_walks() -> None:
    """Within one process: matches on two threads at once, and a walk matched after another (its history
    arrays reused from the per-thread pool), give the bytes of the walk matched alone."""
    import json
    from concurrent.futures import ThreadPoolExecutor

    from navpdr.matching import MatchConfig, match_track
    from tests.matching.nets import grid_network, node, walk_path

    net = grid_network()
    walks = [
        walk_path(net, [node(0, 1), node(2, 1), node(2, 3)], bias_deg=-6.0, scale_err=0.05).track,
        walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], bias_deg=8.0, scale_err=0.1).track,
    ]
    cfg = MatchConfig().updated(n_particles=200, min_runs=3, max_runs=3)

    def one(i: int) -> bytes:
        return json.dumps(match_track(walks[i], net, None, cfg).to_json()).encode()

    alone = [one(0), one(1)]
    assert alone[0] != alone[1]
    assert [one(1), one(0)] == alone[::-1]  # each after the other: pooled arrays from the other walk
    with ThreadPoolExecutor(2) as ex:
        assert list(ex.map(one, [0, 1, 0, 1])) == alone * 2
