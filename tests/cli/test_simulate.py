from __future__ import annotations

import json
from pathlib import Path

import osmnx as ox

from navpdr.walk import read_walk
from tests.sim.nets import FRAME, grid_graph


def _map(tmp_path: Path) -> Path:
    p = tmp_path / "grid.graphml"
    ox.save_graphml(grid_graph(), p)
    return p


def test_simulate_writes_walk_and_truth_deterministically(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    m = _map(tmp_path)
    args = ["simulate", "--map", m, "--seed", 4, "--length", 400, "--gnss-until", 40, "--attitude", "tilted"]
    code, out, err = cli(*args, "-o", tmp_path / "a.csv", "--truth", tmp_path / "a.json", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["length_m"] == 400.0 and summary["attitude"] == "tilted"
    code, _, err = cli(*args, "-o", tmp_path / "b.csv", "--truth", tmp_path / "b.json")
    assert code == 0, err
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    w = read_walk(tmp_path / "a.csv")
    truth = json.loads((tmp_path / "a.json").read_text())
    assert truth["schema"] == "navpdr-truth/1" and truth["steps_count"] == summary["steps"]
    assert len(w.ref_steps_t_s) == summary["steps"]  # type: ignore[arg-type]
    assert w.gnss is not None and w.gnss.t_s.max() <= 40.0 and w.meta["sim_attitude"] == "tilted"


def test_simulate_route_through_points(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    m = _map(tmp_path)
    a = FRAME.to_latlon(0.0, 0.0)
    b = FRAME.to_latlon(160.0, 240.0)
    route = f"{float(a[0])},{float(a[1])};{float(b[0])},{float(b[1])}"
    code, out, err = cli("simulate", "--map", m, "--route", route, "-o", tmp_path / "w.csv", "--truth",
                         tmp_path / "t.json")  # fmt: skip
    assert code == 0, err
    t = json.loads((tmp_path / "t.json").read_text())
    # shortest path (0,0) -> (2,3): two blocks, the bent footway across block (1,1)-(2,2), one block north
    assert t["route"]["nodes"] in ([1000, 1001, 1011, 1022, 1023], [1000, 1010, 1011, 1022, 1023])
    assert abs(t["route"]["length_m"] - (240.0 + 2 * 400**0.5 * 10**0.5)) < 0.5 and "decisions" in out


def test_simulate_pauses_elsewhere(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    m = _map(tmp_path)
    args = ["simulate", "--map", m, "--seed", 4, "--length", 400, "--pause-prob", 0, "--json"]
    counts = []
    for rate in ("0", "20"):
        code, out, err = cli(*args, "--pauses-elsewhere", rate, "-o", tmp_path / f"{rate}.csv", "--truth",
                             tmp_path / f"{rate}.json")  # fmt: skip
        assert code == 0, err
        counts.append(json.loads(out)["pauses"])
    truth = json.loads((tmp_path / "20.json").read_text())
    assert counts[0] == 0 and counts[1] >= 2 and truth["config"]["pause_elsewhere_per_km"] == 20.0


def test_simulate_errors_leave_no_files(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    m = _map(tmp_path)
    o, t = tmp_path / "w.csv", tmp_path / "t.json"
    code, _, err = cli("simulate", "--map", tmp_path / "nope.graphml", "-o", o, "--truth", t)
    assert code == 2 and err.startswith("navpdr: error: map file not found")
    code, _, err = cli("simulate", "--map", m, "--route", "34.98;135.96", "-o", o, "--truth", t)
    assert code == 2 and "LAT,LON pairs" in err
    code, _, err = cli("simulate", "--map", m, "--route", "10.0,10.0;10.001,10.0", "-o", o, "--truth", t)
    assert code == 2 and "from the map" in err
    code, _, err = cli("simulate", "--map", m, "--start", "", "-o", o, "--truth", t)
    assert code == 2 and "--start wants one LAT,LON" in err
    code, _, err = cli("simulate", "--map", m, "--attitude", "head", "-o", o, "--truth", t)
    assert code == 2 and "attitude must be one of" in err
    code, _, err = cli("simulate", "--map", m, "-o", tmp_path / "missing" / "w.csv", "--truth", t)
    assert code == 2 and "does not exist" in err
    code, _, err = cli("simulate", "--map", m, "--pauses-elsewhere", "-1", "-o", o, "--truth", t)
    assert code == 2 and "pause_elsewhere_per_km must be in [0, 100]" in err
    assert not o.exists() and not t.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["grid.graphml"]
