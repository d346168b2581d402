"""bench.scale_drift's per-step decomposition of the live filter's step-scale changes, and the matcher
overrides bench.guidance_eval passes to the live session."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_guidance_eval_config_reaches_the_live_matcher() -> None:
    pytest.importorskip("networkx")
    from bench.guidance_eval import _match_config

    assert _match_config("") is None  # the live session's default MatchConfig
    cfg = _match_config("scale_walk=0.004,rough_scale=0.01")
    assert cfg is not None
    assert cfg.motion.scale_walk == 0.004 and cfg.particles.rough_scale == 0.01


def test_pulls_and_drifts_add_up_to_the_scale_change_of_every_run() -> None:
    """A followed hieizan walk (seed 61002, the guidance choosing set): per run, the step pulls (evidence)
    and drifts (resampling, random walk) telescope to the weighted mean scale's change over the walk."""
    pytest.importorskip("networkx")
    if not (ROOT / "maps" / "hieizan.graphml").is_file():
        pytest.skip("maps/hieizan.graphml is not in the checkout")
    from bench import scale_drift as sd

    rec = sd.rerun("hieizan", 61002, "")
    assert len(rec["steps_t"]) > 100
    assert len(sd.TRACES.runs) >= 2 and sd.TRACES.answered
    for trace in sd.TRACES.runs.values():
        first, last = trace[0], trace[-1]
        start = first.mean - first.pull - first.drift  # the weighted mean before the first step
        total = sum(x.pull + x.drift for x in trace)
        assert total == pytest.approx(last.mean - start, abs=1e-6)
        assert {x.kind for x in trace} <= {"gnss", "node", "plain"}
        assert any(x.kind == "gnss" for x in trace) and any(x.kind == "plain" for x in trace)
        assert all(x.sd >= 0.0 and 0.5 < x.mean < 2.0 for x in trace)
    assert {r for _, r, _ in sd.TRACES.answered} <= set(range(len(sd.TRACES.runs)))
