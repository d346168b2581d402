"""bench.live_independent: an independent walk replayed through the live session and scored as navpdr match's."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.live_independent import jobs, replay, report


def test_the_independent_walks_are_found_and_one_is_scored(
    shared_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    todo = jobs(shared_data)
    assert len(todo) == 12 and all(Path(m).is_file() for _, _, m in todo)
    row = replay(next(j for j in todo if "hieizan-104" in j[0]))
    # a walk the live session keeps: every answer scored, on its edge, its turns found
    assert row["answers"] > 900 and row["edge"] > 0.95 and row["edge_after"] > 0.95
    assert row["decisions"][2] > 0 and row["precision"] == 1.0 and row["recall"] == 1.0
    report([row])
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[0] == "hieizan-104" and out[-1].startswith("1 walks, live session: edge ")
