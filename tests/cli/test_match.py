"""``navpdr match`` and ``navpdr score`` end to end on a simulated walk over a shipped map."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.conftest import ROOT

MAP = ROOT / "maps" / "kyoto-station.graphml"
FAR_MAP = ROOT / "maps" / "hieizan.graphml"


@pytest.fixture(scope="module")
def sim_walk(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    if not MAP.exists():
        pytest.skip(f"{MAP} not built")
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim.config import SimConfig
    from navpdr.sim.simulate import simulate
    from navpdr.walk import write_walk

    d = tmp_path_factory.mktemp("match")
    net = WalkNetwork.load(MAP)
    sim = simulate(net, SimConfig(seed=3, length_m=400, gnss_until_s=60.0), map_name="kyoto-station")
    write_walk(sim.walk, d / "walk.csv")
    sim.truth.write(d / "truth.json")
    return d / "walk.csv", d / "truth.json"


def test_match_prints_turn_by_turn_and_writes_outputs(cli, sim_walk, tmp_path) -> None:  # type: ignore[no-untyped-def]
    walk, _ = sim_walk
    code, out, err = cli("match", walk, "--map", MAP, "--geojson", tmp_path / "m.geojson", "--plot", tmp_path / "m.png")
    assert code == 0, err
    lines = out.splitlines()
    assert re.fullmatch(r" *0 m  start on .+ heading [a-z-]+", lines[0]), lines[0]
    arrive = next(line for line in lines if " arrive on " in line)
    assert re.fullmatch(r" *\d+ m  in \d+ m, arrive on .+", arrive), arrive
    assert not re.search(r"\b(line|footway|service|residential|unclassified) \d+", out)  # no internal labels
    assert "heading bias" in out and "error vs reference" in out
    assert "\nconfidence 0." in out  # the walk's confidence, then its warnings, one line each
    gj = json.loads((tmp_path / "m.geojson").read_text(encoding="utf-8"))
    kinds = [f["properties"]["kind"] for f in gj["features"]]
    assert kinds[:2] == ["raw_pdr", "matched"] and "decision" in kinds
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = cli("match", walk, "--map", MAP, "--plot", tmp_path / "m.html")
    assert code == 0, err
    assert "<svg" in (tmp_path / "m.html").read_text(encoding="utf-8")


def test_match_json_then_score(cli, sim_walk, tmp_path) -> None:  # type: ignore[no-untyped-def]
    walk, truth = sim_walk
    code, out, err = cli("match", walk, "--map", MAP, "--json")
    assert code == 0, err
    m = json.loads(out)
    assert set(m) >= {"decisions", "path", "positions", "heading_bias_deg", "scale", "error_m", "confidence"}
    assert "warnings" in m
    assert 0.0 <= m["confidence"] <= 1.0 and all(isinstance(w, str) for w in m["warnings"])
    assert m["error_m"]["matched"]["p95"] < m["error_m"]["raw_pdr"]["p95"]
    (tmp_path / "m.json").write_text(out, encoding="utf-8")
    code, out, err = cli("score", tmp_path / "m.json", truth, "--json")
    assert code == 0, err
    s = json.loads(out)
    assert 0.5 < s["edge_correct"] <= 1.0 and 0.5 < s["recall"] <= 1.0
    assert s["error_p95_m"] < s["raw_error_p95_m"]
    code, out, _ = cli("score", tmp_path / "m.json", truth)
    assert code == 0 and "correct edge" in out and "precision" in out
    code, out, err = cli("score", tmp_path / "m.json", truth, "--json", "--since", "60")
    assert code == 0, err
    assert 0 < json.loads(out)["steps"] < s["steps"]  # only the steps after GNSS is lost
    code, _, err = cli("score", tmp_path / "m.json", truth, "--since", "-1")
    assert code == 2 and "--since" in err


def test_match_takes_the_pdr_options(cli, sim_walk) -> None:  # type: ignore[no-untyped-def]
    walk, _ = sim_walk
    code, out, err = cli("match", walk, "--map", MAP, "--json", "--method", "fusion", "--calibrate-until", "50")
    assert code == 0, err
    m = json.loads(out)
    assert m["positions"][0]["t"] < 15.0  # the track starts where walking starts
    code, out, err = cli(
        "match", walk, "--map", MAP, "--json", "--calibrate-until", "50", "--track-start", "calibration_end"
    )
    assert code == 0, err
    assert 48.0 < json.loads(out)["positions"][0]["t"] <= 50.0  # the PDR took over at the last fix before 50 s
    code, _, err = cli("match", walk, "--map", MAP, "--track-start", "later")
    assert code == 2 and "track_start must be one of" in err
    code, _, err = cli("match", walk, "--map", MAP, "--method", "nope")
    assert code == 2 and "unknown PDR method 'nope'" in err


def test_match_takes_a_gait_prior(cli, sim_walk) -> None:  # type: ignore[no-untyped-def]
    walk, _ = sim_walk
    code, out, err = cli("match", walk, "--map", MAP, "--json", "--gait-prior", "0.3,0.1")
    assert code == 0, err
    m = json.loads(out)
    assert m["error_m"]["matched"]["p95"] < m["error_m"]["raw_pdr"]["p95"]
    for bad, says in (("0.3", "takes MEAN,SD"), ("0.3,x", "takes MEAN,SD"), ("0.3,0", "align_gait_sigma")):
        code, _, err = cli("match", walk, "--map", MAP, "--gait-prior", bad)
        assert code == 2 and says in err
    # online there is no alignment to refit, but the filter's gait prior is the walker's: tight priors of
    # opposite sign give gait slopes far apart (this walk: +0.18 and -0.35 per Hz)
    slopes = []
    for prior in ("0.3,0.03", "-0.3,0.03"):
        code, out, err = cli("match", walk, "--map", MAP, "--json", "--gait-prior", prior, "--online")
        assert code == 0, err
        slopes.append(json.loads(out)["info"]["gait_slope_per_hz"])
    assert slopes[0] - slopes[1] > 0.3


@pytest.mark.parametrize(
    ("option", "values", "bad", "message"),
    [
        # the walk stands twice before an intersection (at 210 and 248 s): the cue moves the placement
        ("--pause-share", ("0", "0.9"), ("1", "-0.1"), "pause_node_share must be in [0, 1)"),
        # the walk turns: rounding its corners moves the steps along the path
        ("--corner-radius", ("0", "3"), ("-1", "11"), "corner_radius_m must be in [0, 10] metres"),
    ],
)
def test_match_options_move_the_placement_and_refuse_bad_values(  # type: ignore[no-untyped-def]
    cli, sim_walk, option: str, values: tuple[str, str], bad: tuple[str, str], message: str
) -> None:
    walk, _ = sim_walk
    outs = []
    for value in values:
        code, out, err = cli("match", walk, "--map", MAP, "--json", option, value)
        assert code == 0, err
        outs.append(json.loads(out))
    assert all(m["error_m"]["matched"]["p95"] < m["error_m"]["raw_pdr"]["p95"] for m in outs)
    assert [p["lat"] for p in outs[0]["positions"]] != [p["lat"] for p in outs[1]["positions"]]
    for value in bad:
        code, out, err = cli("match", walk, "--map", MAP, option, value)
        assert code == 2 and message in err and out == ""


def test_match_takes_a_number_of_runs(cli, sim_walk) -> None:  # type: ignore[no-untyped-def]
    walk, _ = sim_walk
    for runs in (1, 5):
        code, out, err = cli("match", walk, "--map", MAP, "--json", "--runs", str(runs))
        assert code == 0, err
        info = json.loads(out)["info"]
        assert info["runs"] == len(info["evidence_per_step"]) == runs
    code, out, err = cli("match", walk, "--map", MAP, "--runs", "0")
    assert code == 2 and "min_runs and max_runs must be >= 1" in err and out == ""


def test_gait_prior_learns_from_walks(cli, sim_walk, tmp_path) -> None:  # type: ignore[no-untyped-def]
    walk, _ = sim_walk
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim.config import SimConfig
    from navpdr.sim.simulate import simulate
    from navpdr.walk import write_walk

    net = WalkNetwork.load(MAP)
    other = simulate(net, SimConfig(seed=4, length_m=400, gnss_until_s=60.0), map_name="kyoto-station")
    write_walk(other.walk, tmp_path / "other.csv")
    code, out, err = cli("gait-prior", walk, tmp_path / "other.csv", "--map", MAP, "--rounds", "2", "--json")
    assert code == 0, err
    prior = json.loads(out)
    assert prior["walks"] == 2 and len(prior["round_means"]) == 2
    assert prior["mean_per_hz"] == prior["round_means"][-1] and prior["sd_per_hz"] >= 0.05
    assert err == ""  # no progress lines into a pipe (a bar only on a terminal: tests/cli/test_progress.py)
    code, out, err = cli("gait-prior", walk, "--map", MAP)
    assert code == 2 and "at least two walks" in err and out == ""


def test_bad_inputs_give_one_line_errors(cli, sim_walk, tmp_path) -> None:  # type: ignore[no-untyped-def]
    walk, truth = sim_walk
    code, out, err = cli("match", walk, "--map", tmp_path / "missing.graphml")
    assert code == 2 and err.startswith("navpdr: error:") and out == ""
    if FAR_MAP.exists():
        code, out, err = cli("match", walk, "--map", FAR_MAP, "--geojson", tmp_path / "x.geojson")
        assert code == 2 and "from the nearest way of the map" in err
        assert not (tmp_path / "x.geojson").exists()
    code, _, err = cli("match", walk, "--map", MAP, "--plot", tmp_path / "m.jpg")
    assert code == 2 and ".png or .html" in err
    (tmp_path / "bad.json").write_text("[1, 2]", encoding="utf-8")
    code, _, err = cli("score", tmp_path / "bad.json", truth)
    assert code == 2 and "JSON object" in err


def test_input_and_match_warnings_are_one_list_in_text_json_and_batch(cli, sim_walk, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A walk with a doubtful input (a GNSS fix at 0,0, dropped): the text output's ``warning:`` lines, the
    ``--json`` ``warnings`` and ``navpdr batch``'s JSON carry the same list, the input's warning first; the
    input's warning is also the one ``navpdr: warning:`` line on stderr."""
    import dataclasses

    import numpy as np

    from navpdr import batch
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import Positions, read_walk, write_walk

    walk, _ = sim_walk
    w = read_walk(walk)
    assert w.gnss is not None
    lat, lon = w.gnss.lat_deg.copy(), w.gnss.lon_deg.copy()
    lat[3], lon[3] = 0.0, 0.0
    bad = tmp_path / "bad-fix.csv"
    write_walk(dataclasses.replace(w, gnss=Positions(w.gnss.t_s, lat, lon, w.gnss.acc_m, w.gnss.name)), bad)
    code, out, err = cli("match", bad, "--map", MAP)
    assert code == 0, err
    stderr = [ln.removeprefix("navpdr: warning: ") for ln in err.strip().splitlines()]
    assert len(stderr) == 1 and stderr[0].startswith("dropped 1 of ")
    text = [ln.removeprefix("warning: ") for ln in out.splitlines() if ln.startswith("warning: ")]
    code, out, err = cli("match", bad, "--map", MAP, "--json")
    assert code == 0, err
    listed = json.loads(out)["warnings"]
    assert listed == text and listed[0] == stderr[0]
    # the batch worker's JSON is the CLI's, byte for byte, input warning included
    assert batch.match_json(bad, WalkNetwork.load(MAP), seed=0) == out
    assert np.isfinite(json.loads(out)["confidence"])
