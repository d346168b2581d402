"""``navpdr batch`` (navpdr.batch) on a 2-worker LocalCluster: six short simulated walks, one corrupt."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from navpdr import batch
from tests.conftest import ROOT

MAP = ROOT / "maps" / "kyoto-station.graphml"
GOOD = ("w1", "w2", "w3", "w4", "w5")


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of five 100 m simulated walks and one corrupt walk file (``bad.csv``)."""
    if not MAP.exists():
        pytest.skip(f"{MAP} not built")
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim.config import SimConfig
    from navpdr.sim.simulate import simulate
    from navpdr.walk import write_walk

    d = tmp_path_factory.mktemp("batch-walks")
    net = WalkNetwork.load(MAP)
    for i, name in enumerate(GOOD):
        sim = simulate(net, SimConfig(seed=10 + i, length_m=100, calibration_s=3.0), map_name="kyoto-station")
        write_walk(sim.walk, d / f"{name}.csv")
    (d / "bad.csv").write_text("t,ax,ay\n0.0,1.0,not-a-number\n", encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def serial(walks: Path) -> dict[str, bytes]:
    """Each good walk's ``navpdr match --json --seed 7`` output, run serially in-process."""
    import contextlib
    import io

    from navpdr.cli import run

    out: dict[str, bytes] = {}
    for name in GOOD:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert run(["match", str(walks / f"{name}.csv"), "--map", str(MAP), "--json", "--seed", "7"]) == 0
        out[name] = buf.getvalue().encode("utf-8")
    return out


def _table(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _files(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.glob("*.json"))}


def _without_seconds(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_batch_on_local_cluster_equals_serial_match_and_resumes(cli, walks, serial, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # the command on its own 2-worker LocalCluster
    full = tmp_path / "full"
    code, out, err = cli("batch", walks, "--map", MAP, "--out", full, "--workers", 2, "--seed", 7)
    assert code == 1, err  # one walk failed
    assert "navpdr: Dask scheduler tcp://" in err and "dashboard " in err
    assert "matched 5 walks, 0 already done, 1 failed" in out
    assert _files(full) == {f"{n}.json": serial[n] for n in GOOD}  # byte-identical to serial navpdr match
    rows = _table(full / "summary.csv")
    assert [r["walk"] for r in rows] == list(GOOD) and list(rows[0]) == list(batch.SUMMARY_COLUMNS)
    import json

    for r in rows:
        m = json.loads(serial[r["walk"]])
        assert int(r["steps"]) == len(m["positions"]) > 0
        assert int(r["decisions"]) == len(m["decisions"])
        assert int(r["streets"]) == len({s["street"] for s in m["path"] if s["street"]}) >= 1
        if "confidence" not in m:
            assert r["confidence"] == "" and r["warnings"] == ""
        assert float(r["seconds"]) > 0
    fails = _table(full / "failures.csv")
    assert [f["walk"] for f in fails] == ["bad"] and "bad.csv" in fails[0]["error"] and "\n" not in fails[0]["error"]

    # the library on a 1-worker cluster: interrupted after two walks, then resumed; the map loaded once
    part = tmp_path / "part"
    part.mkdir()
    found = batch.find_walks([walks])
    seen: list[str] = []

    def interrupt(outcome: batch.WalkOutcome) -> None:
        seen.append(outcome.walk)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with batch.open_client(workers=1) as client:
        with pytest.raises(KeyboardInterrupt):
            batch.run_batch(found, MAP, part, client, seed=7, on_outcome=interrupt)
        done = {p.stem for p in part.glob("*.json")}
        assert done == set(seen) - {"bad"} and len(_table(part / "summary.csv")) == len(done)
        again: list[str] = []
        rep = batch.run_batch(found, MAP, part, client, seed=7, resume=True, on_outcome=lambda o: again.append(o.walk))
        assert rep.skipped == len(done) and sorted(again) == sorted({"bad", *GOOD} - done)
        assert _files(part) == _files(full)
        assert _without_seconds(_table(part / "summary.csv")) == _without_seconds(rows)
        assert _table(part / "failures.csv") == fails

        # the command on that existing cluster, resumed once more: only the failed walk is tried again, the
        # done walks keep their rows and seconds
        before = _table(part / "summary.csv")
        address = client.scheduler.address
        code, out, err = cli(
            "batch", walks, "--map", MAP, "--out", part, "--scheduler", address, "--resume", "--seed", 7
        )
        assert code == 1 and "matched 0 walks, 5 already done, 1 failed" in out, err
        assert f"Dask scheduler {address}" in err
        assert _table(part / "summary.csv") == before and _files(part) == _files(full)
        loads = client.run(batch.map_loads)
        assert list(loads.values()) == [1]  # all the tasks of both runs and the command: one map load


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("no_walks", "no walks to match"),
        ("missing_map", "map file not found"),
        ("out_is_a_file", "cannot write to --out"),
        ("workers_0", "--workers must be 1 or more"),
        ("missing_walk", "walk not found"),
        ("workers_with_scheduler", "--workers sizes the local cluster"),
        ("bad_config", "match config: no field 'bogus'"),
    ],
)
def test_batch_refuses_before_work_starts(cli, walks, tmp_path, case, message) -> None:  # type: ignore[no-untyped-def]
    empty = tmp_path / "empty"
    empty.mkdir()
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    args = {
        "no_walks": [empty, "--map", MAP, "--out", tmp_path / "o"],
        "missing_map": [walks, "--map", tmp_path / "nope.graphml", "--out", tmp_path / "o"],
        "out_is_a_file": [walks, "--map", MAP, "--out", blocker],
        "workers_0": [walks, "--map", MAP, "--out", tmp_path / "o", "--workers", 0],
        "missing_walk": [tmp_path / "nope.csv", "--map", MAP, "--out", tmp_path / "o"],
        "bad_config": [walks, "--map", MAP, "--out", tmp_path / "o", "--config", "bogus=1"],
        "workers_with_scheduler": [
            walks,
            "--map",
            MAP,
            "--out",
            tmp_path / "o",
            "--scheduler",
            "tcp://x:1",
            "--workers",
            2,
        ],
    }[case]
    code, out, err = cli("batch", *args)
    assert code == 2 and out == ""
    assert err.startswith("navpdr: error: ") and message in err and err.count("\n") == 1


def test_a_walks_task_with_config_overrides_prints_what_navpdr_match_config_prints(walks) -> None:  # type: ignore[no-untyped-def]
    """``navpdr batch --config`` hands each task the overrides: its JSON is ``navpdr match --config``'s."""
    import contextlib
    import io

    from navpdr.cli import run

    overrides = "n_particles=300,min_runs=1"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        argv = ["match", str(walks / "w1.csv"), "--map", str(MAP), "--json", "--seed", "7", "--config", overrides]
        assert run(argv) == 0
    outcome = batch.match_task(str(walks / "w1.csv"), str(MAP), 7, overrides)
    assert outcome.error is None and outcome.text == buf.getvalue()
    assert '"particles": 300' in outcome.text


def test_find_walks_takes_folders_sorted_and_refuses_name_clashes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from navpdr.errors import InputError

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for name in ("a/w2.csv", "a/w1.csv", "a/notes.txt", "a/summary.csv", "a/failures.csv", "b/w1.csv"):
        (tmp_path / name).write_text("t\n", encoding="utf-8")
    assert [p.name for p in batch.find_walks([tmp_path / "a"], out=tmp_path / "a")] == ["w1.csv", "w2.csv"]
    assert [p.name for p in batch.find_walks([tmp_path / "a"])] == ["failures.csv", "summary.csv", "w1.csv", "w2.csv"]
    with pytest.raises(InputError, match="two walks named 'w1'"):
        batch.find_walks([tmp_path / "a", tmp_path / "b"], out=tmp_path / "a")
