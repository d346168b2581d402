"""The online session says when it does not know (MatchSession.assessment), as offline matching does."""

from __future__ import annotations

import numpy as np

from navpdr.matching.confidence import MAX_UNPINNED_M, assess
from navpdr.matching.online import MatchSession
from navpdr.track import Track
from tests.matching.nets import grid_network, node, walk_path

UNPINNED = "walked without GNSS and without a turn"
UNEXPLAINED = "of steps are not explained by the matched path"


def _session(net, track: Track) -> MatchSession:  # type: ignore[no-untyped-def]
    return MatchSession(net, track.frame.lat0_deg, track.frame.lon0_deg, t0_s=track.t0_s, start_acc_m=track.start_acc_m)


def _feed(s: MatchSession, track: Track) -> list[tuple[int, tuple[str, ...]]]:
    """Push every step, then finish; (steps reported, the assessment's warnings) after each push."""
    seen = []
    for k in range(len(track)):
        s.push(track.t_s[k], track.step_length_m[k], track.heading_deg[k])
        seen.append((s.reported, s.assessment().warnings))
    s.finish()
    return seen


def test_a_long_straight_is_warned_while_walked_and_not_once_a_turn_pins_it() -> None:
    # 400 m north through three crossings (straight on: no pin), right at node (2, 4), 200 m east; no GNSS
    net = grid_network(spacing_m=100.0)
    track = walk_path(net, [node(2, 0), node(2, 4), node(4, 4)]).track
    s = _session(net, track)
    seen = _feed(s, track)
    walked = np.cumsum(track.step_length_m)
    corner = int(np.searchsorted(walked, 400.0))  # the step that reaches the turn
    warned = [any(UNPINNED in w for w in ws) for _, ws in seen]
    first = warned.index(True)
    assert MAX_UNPINNED_M / 1.1 < walked[seen[first][0] - 1] < MAX_UNPINNED_M / 0.9  # 300 m x the step scale
    assert all(warned[first:corner])  # held while the first leg is walked
    assert not any(warned[corner + 20 :])  # the right turn pins the walker, and 200 m on is not far
    assert any(d.turn == "right" for d in s.decisions())
    final, offline = s.assessment(), assess(s.result(), None, gnss_until_s=None)
    assert final.warnings == ()  # the stretch being walked now ...
    assert [w for w in offline.warnings if UNPINNED in w]  # ... offline: the longest of the walk
    assert final.confidence == offline.confidence > 0.8


def test_unexplained_headings_are_warned_and_scored_as_offline() -> None:
    # the L walk, but from the middle of its first leg on the PDR heads 90 degrees off: no way explains it
    net = grid_network()
    track = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)]).track
    half = len(track) // 3
    heading = track.heading_deg.copy()
    heading[half:] += 90.0
    off = Track.from_steps(track.t_s, track.step_length_m, heading, track.frame, track.t0_s, track.start_acc_m)
    s = _session(net, off)
    seen = _feed(s, off)
    assert not any(UNEXPLAINED in w for _, ws in seen[:half] for w in ws)  # before, nothing to say
    assert any(UNEXPLAINED in w for w in seen[-1][1])
    final, offline = s.assessment(), assess(s.result(), None, gnss_until_s=None)
    assert [w for w in final.warnings if UNPINNED not in w] == [w for w in offline.warnings if UNPINNED not in w]
    assert final.confidence == offline.confidence < 0.8


def test_a_fix_pins_the_walker_and_an_empty_session_has_nothing_to_say() -> None:
    net = grid_network()
    track = walk_path(net, [node(0, 0), node(0, 4)]).track
    s = _session(net, track)
    assert s.assessment().warnings == () and s.assessment().confidence == 0.0
    lat, lon = track.frame.to_latlon(track.e_m, track.n_m)
    for k in range(len(track)):  # a fix at every step: the walk never leaves GNSS
        s.push(track.t_s[k], track.step_length_m[k], track.heading_deg[k], float(lat[k]), float(lon[k]), 4.0)
        assert not any(UNPINNED in w for w in s.assessment().warnings)
