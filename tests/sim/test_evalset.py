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
    import numpy as np

    from bench.match_eval import _stretches

    truth = {
        "decisions": [{"t": 25.0, "turn": "left"}, {"t": 45.0, "turn": "straight"}, {"t": 65.0, "turn": "right"}],
    }
    t = np.array([5.0, 30.0, 60.0, 70.0, 95.0])
    assert _stretches(t, truth, None).tolist() == [0, 1, 1, 2, 2]  # before, between, between, after, after
    # from 40 s on only the right turn at 65 s counts
    assert _stretches(t[2:], truth, 40.0).tolist() == [0, 2, 2]
    assert _stretches(t, {"decisions": []}, None).tolist() == [3] * 5
