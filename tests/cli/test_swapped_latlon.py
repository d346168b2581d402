"""Latitude and longitude swapped (issue 25): one ``navpdr: warning:`` line from info, track and import.

The corpus uses real shared walks (the ETH Sensor Logger walk, and the walks of every dataset whose swapped
place is on the globe), skipping when ../shared is absent, and a synthetic turning walk that always runs.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import pytest

from navpdr.pdr import fieldcheck
from navpdr.readers import read_any
from navpdr.walk import Positions, Walk, write_walk
from tests.pdr.test_fieldcheck import turning_walk

PREFIX = "navpdr: warning: latitude and longitude look swapped"


def swapped(walk: Walk) -> Walk:
    """The walk with its GNSS latitude and longitude exchanged."""
    g = walk.gnss
    assert g is not None
    return replace(walk, gnss=Positions(g.t_s, g.lon_deg, g.lat_deg, g.acc_m, g.name))


def _read(src: Path) -> Walk:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_any(src)[0]


@pytest.fixture(scope="module")
def ethz_walks(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(correct, swapped) walk CSVs of the ETH walk."""
    d = tmp_path_factory.mktemp("ethz")
    walk = _read(shared_data / "walks" / "ethz")
    write_walk(walk, d / "ethz.csv")
    write_walk(swapped(walk), d / "ethz-swapped.csv")
    return d / "ethz.csv", d / "ethz-swapped.csv"


def _swap_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith(PREFIX)]


@pytest.mark.parametrize("command", ["info", "info --json", "track", "import walk"])
def test_swapped_real_walk_warns_once_and_the_correct_one_does_not(  # type: ignore[no-untyped-def]
    cli, ethz_walks, tmp_path: Path, command: str
) -> None:
    right, wrong = ethz_walks
    for walk, expect in ((wrong, 1), (right, 0)):
        args = [*command.split(), walk]
        if command.startswith("import"):
            args += ["-o", tmp_path / f"out-{walk.name}"]
        code, out, err = cli(*args)
        assert code == 0, err
        lines = _swap_lines(err)
        assert len(lines) == expect, err
        assert "Traceback" not in err
        if expect:
            assert "fits lat,lon = (47.40" in lines[0] and "not (8.51" in lines[0]
            assert lines[0].endswith("check the column order")
        if command == "info --json":
            assert [w for w in json.loads(out).get("warnings", []) if w.startswith("latitude and longitude")] == [
                ln.removeprefix("navpdr: warning: ") for ln in lines
            ]


def test_import_of_a_recording_with_swapped_columns_warns(cli, shared_data: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    src = shared_data / "walks" / "ethz"
    rec = tmp_path / "ethz-swapped"
    rec.mkdir()
    for f in src.iterdir():
        if f.name != "Location.csv":
            (rec / f.name).symlink_to(f)
    head, _, body = (src / "Location.csv").read_text().partition("\n")
    assert head.endswith("longitude,latitude")
    (rec / "Location.csv").write_text(head.replace("longitude,latitude", "latitude,longitude") + "\n" + body)
    code, _, err = cli("import", "auto", rec, "-o", tmp_path / "walk.csv")
    assert code == 0, err
    assert len(_swap_lines(err)) == 1, err
    assert (tmp_path / "walk.csv").is_file()


def _shared_walks(data: Path) -> list[Path]:
    w = data / "walks"
    return [w / "ethz", w / "aymdi" / "data", *sorted((w / "ipin2023").glob("*_repetition01.txt"))]


def test_no_correct_shared_walk_warns(shared_data: Path) -> None:
    """Every shared walk whose swapped place is on the globe: judged, the correct walk never looks swapped."""
    judged = 0
    for src in _shared_walks(shared_data):
        fit = fieldcheck.place_fit(_read(src))
        if fit is not None:
            judged += 1
            assert not fit.swapped, (src, fit)
    assert judged >= 5


def test_synthetic_swapped_walk_warns_in_info(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    walk = turning_walk()
    write_walk(walk, tmp_path / "right.csv")
    write_walk(swapped(walk), tmp_path / "wrong.csv")
    code, _, err = cli("info", tmp_path / "wrong.csv")
    assert code == 0 and len(_swap_lines(err)) == 1, err
    code, _, err = cli("info", tmp_path / "right.csv")
    assert code == 0 and err == "", err
