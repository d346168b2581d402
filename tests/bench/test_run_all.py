"""``bench.run_all``: issue 22's targets judged side by side from a run's figures."""

from __future__ import annotations

from typing import Any

from bench.run_all import MAPS, _scenario_lines, _whole_hour_lines, targets_issue22


def _run(cpu_s: float, p99_ms: float, peer_cpu_steps_s: float, passed: int) -> dict[str, Any]:
    match = {
        name: {"steps": 1000, "offline": {"cpu_s": cpu_s}, "online": {"latency_cpu_ms": {"p99": p99_ms}},
               "peer_subset": {"steps_per_s_cpu": 1000 / cpu_s, "edge_correct": 0.95}}
        for name in MAPS
    }  # fmt: skip
    peers = {f"mappymatch/{n}": {"steps_per_s_cpu": peer_cpu_steps_s, "edge_correct": 0.90} for n in MAPS}
    scen = {n: {"passed": passed, "failed_seeds": [], "median_p95_m": 1.0, "median_scale": 1.0}
            for n in ("straight_walk", "u_turn_mid_street", "u_turn_at_an_intersection")}  # fmt: skip
    whole = {"walk": "w.csv", "minutes": 60.0, "steps": 6000, "runs": 3, "wall_s": 2.0, "cpu_s": 1.0,
             "peak_rss_mib": 400.0}  # fmt: skip
    return {"match": match, "peers": peers, "whole_hour": whole, "scenarios": {"seeds": 10, "scenarios": scen}}


def test_every_issue_22_target_is_judged() -> None:
    got = {t["what"]: t["ok"] for t in targets_issue22(_run(0.04, 0.8, 100.0, 10))}
    assert len(got) == 6 and all(got.values())
    bad = {t["what"]: t["ok"] for t in targets_issue22(_run(1.0, 1.5, 500.0, 8))}
    assert not any(v for k, v in bad.items() if "500 MB" not in k and "5 k" not in k)


def test_a_missing_peer_fails_its_target_and_says_why() -> None:
    r = _run(0.04, 0.8, 100.0, 10)
    r["peers"]["mappymatch/kusatsu"] = {"error": "peers not installed"}
    (t,) = [t for t in targets_issue22(r) if "mappymatch" in t["what"]]
    assert not t["ok"] and "peers not installed" in t["value"]


def test_the_report_lines_show_the_whole_process_and_the_scenarios() -> None:
    r = _run(0.04, 0.8, 100.0, 9)
    assert "6,000 steps/s CPU" in "".join(_whole_hour_lines(r["whole_hour"]))
    assert "| straight_walk | 9 / 10 |" in "\n".join(_scenario_lines(r["scenarios"]))
    assert _whole_hour_lines({}) == [] and "failed: x" in _scenario_lines({"error": "x"})[-1]


def test_a_peer_that_timed_out_on_every_walk_has_no_speed_figure() -> None:
    r = _run(0.04, 0.8, 100.0, 10)
    r["peers"]["mappymatch/kusatsu"]["walks"] = 1
    r["peers"]["mappymatch/kusatsu"]["failures"] = [{"walk": "w", "error": "timeout after 300 s"}]
    (t,) = [t for t in targets_issue22(r) if "mappymatch" in t["what"]]
    assert not t["ok"] and "every walk failed" in t["value"]
