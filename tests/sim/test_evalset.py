from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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


def _scored_part(err: list[float], edge_ok: list[bool]) -> dict[str, object]:
    from navpdr.matching.score import WalkScore

    n = len(err)
    score = WalkScore("w", n, sum(edge_ok) / n, sum(edge_ok) / n, 2, 2, 1, 0.5, 0.5, 0.0, 0.0, max(err))
    return {
        "score": score.to_json(),
        "err": err,
        "raw": [10.0] * n,
        "edge_ok": edge_ok,
        "street_ok": edge_ok,
        "counts": [1, 2, 2],
    }


def test_match_eval_reports_each_seed_pooled_over_its_walks() -> None:
    from bench.match_eval import _per_seed

    # seed 0: two walks, errors 0..9 and 10..19 m -> pooled p95 of 0..19 = 18.05 m; seed 1000: one walk
    ok = [
        {"seed": 0, "lost": _scored_part([float(v) for v in range(10)], [True] * 10)},
        {"seed": 1000, "lost": _scored_part([1.0] * 4, [True, True, False, False])},
        {"seed": 0, "lost": _scored_part([float(v) for v in range(10, 20)], [True] * 9 + [False])},
    ]
    rows = _per_seed(ok, "lost")
    assert [r["seed"] for r in rows] == [0, 1000]
    assert [r["walks"] for r in rows] == [2, 1]
    assert rows[0]["error_p95_m"] == pytest.approx(18.05)
    assert rows[0]["edge_correct"] == pytest.approx(19 / 20)
    assert rows[0]["precision"] == pytest.approx(2 / 4) and rows[0]["recall"] == pytest.approx(2 / 4)
    assert rows[1]["error_p95_m"] == 1.0 and rows[1]["edge_correct"] == 0.5


def test_evalset_step_law_is_recorded_and_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    args = ["--walks", "1", "--maps", "hieizan", "--length", "100", "--jobs", "1", "--flat-only"]
    assert evalset.main([*args, "--out", str(tmp_path / "x"), "--step-law", "0.798"]) == 2
    assert evalset.main([*args, "--out", str(tmp_path / "x"), "--step-law", "1.2,0.26"]) == 2
    err = capsys.readouterr().err
    assert "--step-law wants two numbers L0,L1" in err and "must be 0.2–1.5 m" in err
    assert not (tmp_path / "x" / "manifest.json").exists()
    assert evalset.main([*args, "--out", str(tmp_path / "x"), "--step-law", "0.798,0"]) == 0
    m = json.loads((tmp_path / "x" / "manifest.json").read_text(encoding="utf-8"))
    assert m["step_law_m"] == [0.798, 0.0] and m["generator"].endswith("--flat-only --step-law 0.798,0")
    truth = json.loads((tmp_path / "x" / m["walks"][0]["truth"]).read_text(encoding="utf-8"))
    assert truth["config"]["step_l0_m"] == 0.798 and truth["config"]["step_l1_m_per_hz"] == 0.0


def test_evalset_pauses_elsewhere_are_recorded_and_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    args = ["--walks", "1", "--maps", "hieizan", "--length", "300", "--jobs", "1", "--flat-only"]
    assert evalset.main([*args, "--out", str(tmp_path / "x"), "--pauses-elsewhere", "-2"]) == 2
    assert "--pauses-elsewhere: " in capsys.readouterr().err and not (tmp_path / "x" / "manifest.json").exists()
    assert evalset.main([*args, "--out", str(tmp_path / "x"), "--pauses-elsewhere", "20"]) == 0
    m = json.loads((tmp_path / "x" / "manifest.json").read_text(encoding="utf-8"))
    assert m["pauses_elsewhere_per_km"] == 20.0 and m["generator"].endswith("--flat-only --pauses-elsewhere 20")
    truth = json.loads((tmp_path / "x" / m["walks"][0]["truth"]).read_text(encoding="utf-8"))
    assert truth["config"]["pause_elsewhere_per_km"] == 20.0 and len(truth["pauses_s"]) >= 2
    # without the option the manifest has no such key
    assert evalset.main([*args, "--out", str(tmp_path / "y")]) == 0
    assert "pauses_elsewhere_per_km" not in json.loads((tmp_path / "y" / "manifest.json").read_text(encoding="utf-8"))


def test_stress_options_lie_outside_the_defaults_within_their_ranges() -> None:
    from navpdr.sim import SimConfig

    draws = [evalset.stress_options(s, evalset.ATTITUDE_CYCLE[s % 3]) for s in range(200)]
    assert draws[5] == evalset.stress_options(5, "tilted")  # deterministic per seed
    for d in draws:
        SimConfig(**d)  # valid
        assert all(abs(v) <= 0.5 for v in d["gyro_bias_dps"]) and d["calibration_declared"] is False
        assert 6.0 <= d["calibration_s"] <= 15.0 and 2.0 <= d["handling_start_s"] <= 5.0
        assert 2.0 <= d["handling_end_s"] <= 5.0 and -0.2 <= d["step_l1_m_per_hz"] <= 0.4
        assert 0.5 <= d["gnss_lag_s"] <= 2.0 and 5.0 <= d["gnss_smoothing_s"] <= 20.0
        assert d["mag_disturbance_scale"] == 3.0
        assert d["step_l0_m"] + 1.8 * d["step_l1_m_per_hz"] == pytest.approx(evalset.STRESS_MEAN_STEP_M, abs=1e-3)
    mids = [d for d in draws if "attitude_mid" in d]
    assert 70 <= len(mids) <= 130  # about half the walks change posture for a stretch
    assert all(d["attitude_mid"] != evalset.ATTITUDE_CYCLE[s % 3] for s, d in enumerate(draws) if "attitude_mid" in d)
    slopes = np.array([d["step_l1_m_per_hz"] for d in draws])
    assert slopes.min() < 0.0 < 0.3 < slopes.max()  # outside today's fixed 0.26 m/Hz on both sides


def test_evalset_stress_regenerates_and_records_its_draws(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    args = ["--walks", "1", "--maps", "hieizan", "--length", "150", "--jobs", "1", "--stress"]
    assert evalset.main([*args, "--flat-only", "--out", str(tmp_path / "x")]) == 2
    for out in ("a", "b"):
        assert evalset.main([*args, "--out", str(tmp_path / out)]) == 0
    capsys.readouterr()
    a = (tmp_path / "a" / "manifest.json").read_bytes()
    assert a == (tmp_path / "b" / "manifest.json").read_bytes()
    m = json.loads(a)
    assert m["stress"] == "all" and m["generator"].endswith("--stress") and "step_law_m" not in m
    row = m["walks"][0]
    assert row["stress"] == {k: list(v) if isinstance(v, tuple) else v
                             for k, v in evalset.stress_options(row["seed"], row["attitude"]).items()}  # fmt: skip
    header = (tmp_path / "a" / row["walk"]).read_text(encoding="utf-8").split("\nt,")[0]
    assert "mag_calibration_s" not in header and "walk_start_s" not in header
    truth = json.loads((tmp_path / "a" / row["truth"]).read_text(encoding="utf-8"))
    assert truth["config"]["calibration_declared"] is False and truth["config"]["mag_disturbance_scale"] == 3.0
    assert truth["info"]["stress"]["handling_end_s"][1] > truth["walk_end_s"]


def test_match_eval_counts_low_walks_with_warnings() -> None:
    from bench.match_eval import warning_counts

    def run(edge: float, warnings: list[str], widened: bool = False, undone: bool = False) -> dict[str, object]:
        return {"whole": {"score": {"edge_correct": edge}}, "warnings": warnings, "widened": widened,
                "gnss_undone": undone}  # fmt: skip

    ok = [run(0.5, ["flat evidence"], undone=True), run(0.79, []), run(0.95, []), run(0.99, ["unpinned"], True)]
    assert warning_counts(ok, "whole") == {
        "low": 2, "low_warned": 1, "high": 2, "high_warned": 1, "widened": 1, "gnss_undone": 1
    }  # fmt: skip


def test_evalset_stress_only_keeps_one_group_of_the_draws(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    args = ["--walks", "1", "--maps", "hieizan", "--length", "100", "--jobs", "1"]
    assert evalset.main([*args, "--stress-only", "gnss", "--out", str(tmp_path / "x")]) == 2  # needs --stress
    assert evalset.main([*args, "--stress", "--stress-only", "nope", "--out", str(tmp_path / "x")]) == 2
    assert evalset.main([*args, "--stress", "--stress-only", "gnss", "--out", str(tmp_path / "g")]) == 0
    capsys.readouterr()
    m = json.loads((tmp_path / "g" / "manifest.json").read_text(encoding="utf-8"))
    row = m["walks"][0]
    full = evalset.stress_options(row["seed"], row["attitude"])
    assert row["stress"] == {k: full[k] for k in evalset.STRESS_GROUPS["gnss"]} and m["stress"] == "gnss"
    header = (tmp_path / "g" / row["walk"]).read_text(encoding="utf-8").split("\nt,")[0]
    assert "mag_calibration_s: 0:10" in header  # the other groups stay at their defaults


def test_turn_draws_have_their_own_stream_and_own_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    draws = [evalset.turn_options(s) for s in range(100)]
    assert draws[7] == evalset.turn_options(7)  # deterministic per seed
    paces = np.array([d["turn_round_steps"][0] for d in draws])
    lo, hi = evalset.TURN_ROUND_STEPS
    assert lo <= paces.min() and paces.max() <= hi and paces.max() - paces.min() > 0.5 * (hi - lo)
    assert not set(evalset.STRESS_GROUPS["turns"]) & set(evalset.stress_options(3, "flat"))  # --stress keeps its draws
    if not (evalset.ROOT / evalset.MAPS["hieizan"]).exists():
        pytest.skip("maps/hieizan.graphml is not built")
    args = ["--walks", "1", "--maps", "hieizan", "--length", "120", "--jobs", "1", "--stress"]
    assert evalset.main([*args, "--stress-only", "turns", "--out", str(tmp_path / "t")]) == 0
    capsys.readouterr()
    row = json.loads((tmp_path / "t" / "manifest.json").read_text(encoding="utf-8"))["walks"][0]
    want = evalset.turn_options(row["seed"])
    assert row["stress"] == {k: list(v) if isinstance(v, tuple) else v for k, v in want.items()}


def test_turn_rounds_pairs_decisions_as_navpdr_score() -> None:
    from bench.turn_rounds import _hits

    true = [{"t": 10.0, "node": 1, "turn": "u_turn"}, {"t": 30.0, "node": 2, "turn": "left"},
            {"t": 90.0, "node": 1, "turn": "u_turn"}]  # fmt: skip
    matched = [{"t": 14.0, "node": 1, "turn": "u_turn"}, {"t": 31.0, "node": 2, "turn": "right"},
               {"t": 60.0, "node": 1, "turn": "u_turn"}]  # fmt: skip
    assert _hits(true, matched) == [True, False, False]  # another class; 30 s late
