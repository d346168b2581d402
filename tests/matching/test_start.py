"""Walks without GNSS that start at a known point: ``navpdr match --start LAT,LON [--start-heading DEG]``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from navpdr.errors import CalibrationError, ConfigError
from navpdr.matching import MatchConfig, error_vs_ref, match_track
from navpdr.matching.start import parse_lat_lon, start_track
from navpdr.network.walknetwork import WalkNetwork
from navpdr.sim import SimConfig, simulate
from tests.conftest import ROOT

MAP = ROOT / "maps" / "kyoto-station.graphml"
IPIN21 = ROOT.parent / "shared" / "data" / "walks" / "ipin21"


def test_parse_lat_lon() -> None:
    assert parse_lat_lon("53.54,10.0047") == (53.54, 10.0047)
    for bad in ("53.54", "x,y", "95,10", "53,200", "nan,1"):
        with pytest.raises(ConfigError):
            parse_lat_lon(bad)


@pytest.fixture(scope="module")
def no_gnss_walk():  # type: ignore[no-untyped-def]
    if not MAP.exists():
        pytest.skip(f"{MAP} not built")
    net = WalkNetwork.load(MAP)
    sim = simulate(net, SimConfig(seed=5, length_m=350, calibration_s=0.0), map_name="kyoto-station")
    return net, replace(sim.walk, gnss=None), sim.truth


def test_a_walk_without_gnss_matched_from_its_start(no_gnss_walk) -> None:  # type: ignore[no-untyped-def]
    net, walk, truth = no_gnss_walk
    first = truth.steps[0]
    lat0, lon0 = net.to_latlon([[truth.steps[0].e - 0.0, first.n]])
    track = start_track(walk, float(lat0[0]), float(lon0[0]), start_heading_deg=first.heading_deg, step_length_m=0.7)
    assert track.info["heading"] == "gyro from the start heading"
    res = match_track(track, net, None, MatchConfig(seed=0))
    assert walk.ref is not None
    err = error_vs_ref(res, walk.ref)
    assert err is not None
    assert err["matched"]["p95"] < 5.0, err  # the map pins what the start, the gyro and the steps leave open
    assert err["matched"]["p95"] < err["raw_pdr"]["p95"], err


def test_start_refuses_bad_values(no_gnss_walk) -> None:  # type: ignore[no-untyped-def]
    _net, walk, _truth = no_gnss_walk
    with pytest.raises(ConfigError, match="--step-length"):
        start_track(walk, 34.99, 135.76, start_heading_deg=90.0, step_length_m=3.0)
    with pytest.raises(ConfigError, match="--start-heading"):
        start_track(walk, 34.99, 135.76, start_heading_deg=float("nan"))
    # without a start heading the magnetometer, fitted without GNSS, gives the heading
    assert start_track(walk, 34.99, 135.76).info["heading"].startswith("magnetometer")
    short = replace(walk, mag=walk.mag.window(0.0, 0.1))
    with pytest.raises(CalibrationError, match="--start-heading"):  # too few samples to fit: refused
        start_track(short, 34.99, 135.76)


def test_start_heading_needs_start(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, _out, err = cli("match", ROOT / "routes" / "kusatsu-bkc-walk.csv", "--map", MAP, "--start-heading", "90")
    assert code == 2 and "--start LAT,LON" in err


def test_ipin21_from_its_start_as_the_readme_says(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    if not IPIN21.exists():
        pytest.skip(f"real data not found at {IPIN21}")
    walk, graph = tmp_path / "ipin21.csv", tmp_path / "hcu-4og.graphml"
    assert cli("import", "ipin21", IPIN21, "-o", walk)[0] == 0
    assert cli("map", "build", IPIN21 / "MapMaterial" / "Route4OG.geojson", "-o", graph)[0] == 0
    code, out, err = cli(
        "match", walk, "--map", graph, "--start", "53.540152,10.004666", "--start-heading", "255",
        "--step-length", "0.65",
    )  # fmt: skip
    assert code == 0, err
    line = next(x for x in out.splitlines() if x.startswith("error vs reference"))
    p95 = float(line.split("matched p50 ")[1].split("p95 ")[1].split(" m")[0])
    assert p95 < 4.0, line
    assert "turn sharp left" in out and "line " not in out
