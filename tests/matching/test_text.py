"""Turn-by-turn instructions a walker can follow: ways by name or kind, never by an internal label."""

from __future__ import annotations

import re

import pytest

from navpdr.matching import MatchConfig, match_track
from navpdr.matching.text import cardinal_word, format_instructions, instructions, spoken_label, turn_by_turn
from tests.matching.nets import grid_network, node, walk_path

_LABEL = re.compile(r"\b(line|residential|footway|way) \d+")


@pytest.fixture(scope="module")
def unnamed():  # type: ignore[no-untyped-def]
    return grid_network(named=False)


def test_cardinal_words() -> None:
    assert [cardinal_word(b) for b in (0, 44, 46, 90, 180, 270, 359)] == [
        "north", "north-east", "north-east", "east", "south", "west", "north"
    ]  # fmt: skip


def test_spoken_label_hides_internal_ids_and_keeps_names() -> None:
    assert spoken_label("line 2805") == "the way"
    assert spoken_label("footway 123456") == "the footpath"
    assert spoken_label("residential 1000-1010") == "the road"
    assert spoken_label("sidewalk of 烏丸通") == "the sidewalk of 烏丸通"
    assert spoken_label("烏丸通") == "烏丸通"
    assert spoken_label("Route 9 North") == "Route 9 North"


def test_unnamed_ways_are_told_by_kind_and_direction(unnamed) -> None:  # type: ignore[no-untyped-def]
    # north along col 1 past (1, 1), right at (1, 2), east past (2, 2) to (3, 2): two straight crossings
    tr = walk_path(unnamed, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, unnamed, config=MatchConfig(seed=0))
    assert [d.turn for d in res.decisions] == ["straight", "right", "straight"]
    assert all(_LABEL.search(d.onto_street) for d in res.decisions)  # the labels stay in the result (--json)
    steps = instructions(res, unnamed)
    assert [s.action for s in steps] == ["start", "right", "arrive"]  # no "continue" between unnamed roads
    assert steps[0].text == "start on the road heading north"
    assert steps[1].text == "turn right onto the road heading east"
    assert steps[1].at_m == pytest.approx(160.0, abs=8.0) and steps[1].in_m == steps[1].at_m
    assert steps[2].in_m == pytest.approx(160.0, abs=8.0)
    text = format_instructions(res, unnamed)
    assert not _LABEL.search(text)
    # the distance to the decision, turn-by-turn-app style
    assert re.search(r"^ *1[5-6]\d m  in 1[5-6]\d m, turn right", text.splitlines()[1])
    # without the network the labels are still read as kinds
    assert not any(_LABEL.search(line) for line in turn_by_turn(res))


def test_continue_only_where_the_name_changes() -> None:
    named = grid_network()
    tr = walk_path(named, [node(0, 1), node(4, 1)])
    res = match_track(tr.track, named, config=MatchConfig(seed=0))
    assert [s.action for s in instructions(res, named)] == ["start", "arrive"]  # row 1 all the way
    tr = walk_path(named, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, named, config=MatchConfig(seed=0))
    lines = turn_by_turn(res, named)
    assert lines[0] == "start on col 1 heading north"
    assert re.fullmatch(r"in 1[5-6]\d m, turn right onto row 2 heading east", lines[1]), lines
    assert re.fullmatch(r"in 1[5-6]\d m, arrive on row 2", lines[2]), lines


def test_way_names_on_a_real_map() -> None:
    from navpdr.matching.text import way_name
    from navpdr.network.walknetwork import WalkNetwork
    from tests.conftest import ROOT

    path = ROOT / "maps" / "kyoto-station.graphml"
    if not path.exists():
        pytest.skip(f"{path} not built")
    net = WalkNetwork.load(path)
    names = {way_name(net, e) for e in range(net.n_edges)}
    assert {"五条通", "烏丸通"} <= names  # Japanese names as they are
    assert {"the footpath", "the road", "the service road", "the steps"} <= names  # unnamed: by kind
    assert "the sidewalk of 五条通" in names and "the crossing of 五条通" in names
    assert not any(_LABEL.search(n) for n in names)  # never an internal label
