"""bench.live_set: a walk replayed through the live session is scored against its truth after GNSS loss."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.live_set import informative, replay_walk, report

ROOT = Path(__file__).resolve().parents[2]


def test_a_simulated_walk_is_replayed_and_scored(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import SimConfig, simulate
    from navpdr.walk import write_walk

    if not (ROOT / "maps" / "kusatsu.graphml").is_file():
        pytest.skip("maps/kusatsu.graphml is not in the checkout")
    net = WalkNetwork.load(ROOT / "maps" / "kusatsu.graphml")
    sim = simulate(net, SimConfig(seed=5, length_m=250.0, gnss_until_s=60.0), map_name="kusatsu")
    (tmp_path / "kusatsu").mkdir()
    write_walk(sim.walk, tmp_path / "kusatsu" / "kusatsu-000.csv")
    sim.truth.write(tmp_path / "kusatsu" / "kusatsu-000.truth.json")
    row = replay_walk((str(tmp_path), "kusatsu/kusatsu-000.csv"))
    assert row["answers"] > 50 and len(row["err"]) == row["answers"]
    assert row["edge"] > 0.9 and sorted(row["err"])[len(row["err"]) // 2] < 5.0  # a plain walk, on its street
    assert len(row["doubted"]) == len(row["right"]) == row["answers"]
    assert not informative(row["doubts"]) and not any(row["doubted"])  # and the session has no doubt of it
    report([row])
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[:3] == ["kusatsu", "1", str(row["answers"])]


def test_the_long_stretch_alone_is_not_an_informative_doubt() -> None:
    unpinned = "420 m walked without GNSS and without a turn to pin the position along it"
    assert not informative([]) and not informative([unpinned])
    assert informative([unpinned, "31 % of steps are not explained by the matched path"])
