from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench import evalset


def test_evalset_regenerates_identically(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    for out in ("a", "b"):
        assert evalset.main(["--walks", "2", "--maps", "hieizan", "--length", "200", "--jobs", "1",
                             "--out", str(tmp_path / out)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    a = (tmp_path / "a" / "manifest.json").read_bytes()
    assert a == (tmp_path / "b" / "manifest.json").read_bytes()
    m = json.loads(a)
    assert [w["attitude"] for w in m["walks"]] == ["flat", "tilted"] and m["gnss_until_s"] == 60.0
    assert all(abs(w["length_m"] - 200.0) < 1e-6 for w in m["walks"])
    assert printed.count("sha256") == 2
    for w in m["walks"]:
        assert (tmp_path / "a" / w["walk"]).read_bytes() == (tmp_path / "b" / w["walk"]).read_bytes()


def test_match_eval_splits_steps_by_stretch() -> None:
    from bench.match_eval import _stretches

    truth = {
        "steps": [{"t": float(t)} for t in range(0, 101, 10)],
        "decisions": [{"t": 25.0, "turn": "left"}, {"t": 45.0, "turn": "straight"}, {"t": 65.0, "turn": "right"}],
    }
    match = {"positions": [{"t": float(t)} for t in (105.0, 5.0, 30.0, 70.0, 95.0, 60.0)]}  # any order
    # time order 5, 30, 60, 70, 95 (105 lies after the truth): before, between, between, after, after
    assert _stretches(match, truth, None).tolist() == [0, 1, 1, 2, 2]
    # from 40 s on only the right turn at 65 s counts
    assert _stretches(match, truth, 40.0).tolist() == [0, 2, 2]
    assert _stretches(match, {**truth, "decisions": []}, None).tolist() == [3] * 5
