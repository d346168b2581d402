"""A corpus of malformed inputs and options for every command, built in a temporary folder.

Every case must be refused the same way: exit status 2, exactly one stderr line ``navpdr: error: ...``, no
traceback, and no output file (nor a temporary ``.part`` file) left behind. Most cases fail before any
heavy work: they use a small synthetic walk, the shipped kyoto-station map, and hand-made JSON.
"""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tests.network.test_build import osm_xml

ROOT = Path(__file__).resolve().parents[2]
MAP = ROOT / "maps" / "kyoto-station.graphml"
LAT0, LON0 = 34.9950, 135.7600  # inside kyoto-station
HEADER = "t,ax,ay,az,gx,gy,gz,mx,my,mz,lat,lon,acc_m"


def walk_rows(n: int = 1500, rate_hz: float = 50.0) -> list[list[str]]:
    """A plausible 30 s walk: gravity plus a 2 Hz bounce, small rotations, a steady field, 1 Hz GNSS."""
    rows = []
    for i in range(n):
        t = i / rate_hz
        az = 9.81 + 1.5 * np.sin(2 * np.pi * 2.0 * t)
        mx, my = 30.0 * np.cos(0.2 * t), 30.0 * np.sin(0.2 * t)  # turning at 0.2 rad/s, as the gyroscope says
        row = [f"{t:.3f}", "0.1", "0.2", f"{az:.4f}", "0.01", "-0.02", "0.2", f"{mx:.3f}", f"{my:.3f}", "-10.0"]
        row += ["", "", ""]
        if i % 50 == 0:
            row[10:13] = [f"{LAT0 + 1e-5 * i / 50:.7f}", f"{LON0:.7f}", "5.0"]
        rows.append(row)
    return rows


def walk_text(rows: list[list[str]] | None = None, header: str = HEADER, meta: str = "# source: test\n") -> str:
    rows = walk_rows() if rows is None else rows
    return meta + header + "\n" + "\n".join(",".join(r) for r in rows) + "\n"


def _col(name: str) -> int:
    return HEADER.split(",").index(name)


def _set(rows: list[list[str]], i: int, col: str, value: str) -> list[list[str]]:
    rows[i][_col(col)] = value
    return rows


def _scale(rows: list[list[str]], cols: str, k: float) -> list[list[str]]:
    for r in rows:
        for c in cols.split(","):
            if r[_col(c)]:
                r[_col(c)] = f"{float(r[_col(c)]) * k:.6g}"
    return rows


def _fill(rows: list[list[str]], cols: str, value: str) -> list[list[str]]:
    for r in rows:
        for c in cols.split(","):
            r[_col(c)] = value
    return rows


#: name -> what to write as the walk file (text, or bytes for binary/encoding cases).
BAD_WALKS: dict[str, Callable[[], str | bytes]] = {
    "empty": lambda: "",
    "only-metadata": lambda: "# source: x\n# note\n",
    "header-only": lambda: HEADER + "\n",
    "unknown-column": lambda: walk_text(header=HEADER.replace("acc_m", "speed")),
    "missing-az": lambda: walk_text([r[:3] for r in walk_rows()], header="t,ax,ay"),
    "non-numeric": lambda: walk_text(_set(walk_rows(), 7, "ax", "abc")),
    "inf-cell": lambda: walk_text(_set(walk_rows(), 7, "ay", "inf")),
    "nan-text": lambda: walk_text(_set(walk_rows(), 7, "az", "nan")),
    "time-decreases": lambda: walk_text(_set(walk_rows(), 9, "t", "0.01")),
    "time-duplicate": lambda: walk_text(_set(walk_rows(), 9, "t", walk_rows()[8][0])),
    "time-empty": lambda: walk_text(_set(walk_rows(), 9, "t", "")),
    "time-1e12": lambda: walk_text(_set(walk_rows(), -1, "t", "1e12")),
    "time-ms": lambda: walk_text(_scale(walk_rows(), "t", 1e4)),
    "mag-1e300": lambda: walk_text(_set(walk_rows(), 500, "mx", "1e300")),
    "acc-1e5": lambda: walk_text(_set(walk_rows(), 500, "ax", "1e5")),
    "gyro-1e6": lambda: walk_text(_set(walk_rows(), 500, "gz", "1e6")),
    "acc-in-g": lambda: walk_text(_scale(walk_rows(), "ax,ay,az", 1 / 9.81)),
    "acc-no-gravity": lambda: walk_text(_fill(walk_rows(), "ax,ay,az", "0.3")),
    "mag-gauss": lambda: walk_text(_scale(walk_rows(), "mx,my,mz", 0.01)),
    "mag-nT": lambda: walk_text(_scale(walk_rows(), "mx,my,mz", 1000.0)),
    "mag-all-zero": lambda: walk_text(_fill(walk_rows(), "mx,my,mz", "0")),
    "gyro-deg-s": lambda: walk_text(_fill(walk_rows(), "gx,gy,gz", "40")),
    "gyro-deg-s-slow-turns": lambda: walk_text(_scale(walk_rows(), "gx,gy,gz", 180 / np.pi)),
    "partial-group": lambda: walk_text(_set(walk_rows(), 3, "gy", "")),
    "group-column-missing": lambda: walk_text([r[:6] + r[7:] for r in walk_rows()], header=HEADER.replace("gz,", "")),
    "ref-step-2": lambda: walk_text(
        [[*r, "2" if i == 5 else ""] for i, r in enumerate(walk_rows())], header=HEADER + ",ref_step"
    ),
    "lat-95": lambda: walk_text(_set(walk_rows(), 50, "lat", "95.0")),
    "lon-200": lambda: walk_text(_set(walk_rows(), 50, "lon", "200.0")),
    "acc_m-negative": lambda: walk_text(_set(walk_rows(), 50, "acc_m", "-3")),
    "no-acc-samples": lambda: walk_text(_fill(walk_rows(), "ax,ay,az", "")),
    "ragged-row": lambda: walk_text(_set(walk_rows(), 20, "acc_m", "1,2,3")),
    "binary": lambda: bytes(range(256)) * 20,
    "utf16": lambda: walk_text().encode("utf-16"),
    "latin1-cell": lambda: walk_text().replace("0.1,0.2", "0.1,\u00e9", 1).encode("latin-1"),
    "semicolons": lambda: walk_text().replace(",", ";"),
    "duplicate-column": lambda: walk_text([[*r, r[1]] for r in walk_rows()], header=HEADER + ",ax"),
    "bom-unknown-column": lambda: "\ufeff" + walk_text(header=HEADER.replace("lat,", "latitude,")),
}

WALK_COMMANDS: dict[str, list[str]] = {
    "info": ["info", "{walk}"],
    "info-json": ["info", "{walk}", "--json"],
    "track": ["track", "{walk}", "-o", "{out}/track.csv"],
    "steps": ["steps", "{walk}"],
    "match": ["match", "{walk}", "--map", str(MAP), "--geojson", "{out}/m.geojson"],
}


@dataclass
class Case:
    """One malformed invocation: ``argv`` with {tmp}/{walk}/{out} placeholders, files to create first."""

    argv: list[str]
    outputs: tuple[str, ...] = ()


def _assert_refused(tmp: Path, code: int, out: str, err: str, outputs: list[Path]) -> str:
    assert code == 2, (code, out, err)
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("navpdr: error: "), err
    assert "np.float64" not in lines[0], lines[0]
    for p in outputs:
        assert not p.exists(), f"{p} was left behind"
    leftovers = [p for p in tmp.rglob("*.part")]
    assert not leftovers, leftovers
    return lines[0]


def _expand(args: list[str], **paths: Path) -> list[str]:
    return [a.format(**{k: str(v) for k, v in paths.items()}) for a in args]


# ------------------------------------------------------------------------------------- walk contents


#: The walk variants also tried under steps, info --json and match (all of them run under info and track).
_SAMPLED = {
    "empty",
    "header-only",
    "unknown-column",
    "non-numeric",
    "time-decreases",
    "time-1e12",
    "mag-1e300",
    "acc-in-g",
    "mag-all-zero",
    "gyro-deg-s",
    "gyro-deg-s-slow-turns",
    "lat-95",
    "binary",
    "utf16",
    "no-acc-samples",
}
_WALK_CASES = [(b, c) for b in BAD_WALKS for c in WALK_COMMANDS if c in ("info", "track") or b in _SAMPLED]


@pytest.mark.parametrize(("bad", "command"), _WALK_CASES)
def test_bad_walk_is_refused_by_every_walk_command(cli, tmp_path: Path, bad: str, command: str) -> None:  # type: ignore[no-untyped-def]
    walk = tmp_path / "walk.csv"
    content = BAD_WALKS[bad]()
    (walk.write_bytes(content) if isinstance(content, bytes) else walk.write_text(content, encoding="utf-8"))
    out = tmp_path / "out"
    out.mkdir()
    argv = _expand(WALK_COMMANDS[command], walk=walk, out=out)
    line = _assert_refused(tmp_path, *cli(*argv), [out / "track.csv", out / "m.geojson"])
    assert str(walk) in line or "walk" in line, line


def test_walk_commands_refuse_a_folder_missing_or_unreadable_walk(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    folder = tmp_path / "walk.csv"
    folder.mkdir()
    n = 0
    for command in WALK_COMMANDS.values():
        for target, expect in ((folder, "is a folder"), (tmp_path / "nope.csv", "not found"), (Path("/dev/null"), "")):
            argv = _expand(command, walk=target, out=tmp_path)
            line = _assert_refused(tmp_path, *cli(*argv), [tmp_path / "track.csv", tmp_path / "m.geojson"])
            assert expect in line, line
            n += 1
    assert n == 15


def test_bom_before_metadata_reads_as_without_it(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(walk_text(), encoding="utf-8")
    bom.write_text("\ufeff" + walk_text(), encoding="utf-8")
    bare = tmp_path / "bare.csv"
    bare.write_text("\ufeff" + walk_text(meta=""), encoding="utf-8")
    a, b, c = (json.loads(cli("info", p, "--json")[1]) for p in (plain, bom, bare))
    assert a["meta"] == b["meta"] == {"source": "test"}
    a.pop("meta")
    b.pop("meta")
    c.pop("meta")
    assert a == b == c


def test_gnss_outliers_are_dropped_with_one_warning_line(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    rows = walk_rows()
    _set(rows, 500, "lat", f"{LAT0 + 9.0:.6f}")  # 1000 km away
    _set(rows, 700, "lat", "0")
    _set(rows, 700, "lon", "0")
    walk = tmp_path / "walk.csv"
    walk.write_text(walk_text(rows))
    code, out, err = cli("info", walk, "--json")
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("navpdr: warning: dropped 2 of 30 GNSS fixes"), err
    info = json.loads(out)
    assert info["gnss_fixes"] == 28 and info["warnings"] == [lines[0].removeprefix("navpdr: warning: ")]


# ----------------------------------------------------------------------------------------- options


def _valid_walk(tmp: Path) -> Path:
    p = tmp / "walk.csv"
    p.write_text(walk_text())
    return p


OPTION_CASES: dict[str, Case] = {
    # match
    "match-missing-map": Case(["match", "{walk}"]),
    "match-unknown-option": Case(["match", "{walk}", "--map", str(MAP), "--bogus"]),
    "match-seed-negative": Case(["match", "{walk}", "--map", str(MAP), "--seed", "-1"]),
    "match-seed-huge": Case(["match", "{walk}", "--map", str(MAP), "--seed", str(2**40)]),
    "match-seed-text": Case(["match", "{walk}", "--map", str(MAP), "--seed", "x"]),
    "match-particles-1e9": Case(["match", "{walk}", "--map", str(MAP), "--particles", "1000000000"]),
    "match-particles-0": Case(["match", "{walk}", "--map", str(MAP), "--particles", "0"]),
    "match-runs-100000": Case(["match", "{walk}", "--map", str(MAP), "--runs", "100000"]),
    "match-runs-0": Case(["match", "{walk}", "--map", str(MAP), "--runs", "0"]),
    "match-pause-share-2": Case(["match", "{walk}", "--map", str(MAP), "--pause-share", "2"]),
    "match-pause-share-nan": Case(["match", "{walk}", "--map", str(MAP), "--pause-share", "nan"]),
    "match-corner-radius-negative": Case(["match", "{walk}", "--map", str(MAP), "--corner-radius", "-1"]),
    "match-corner-radius-inf": Case(["match", "{walk}", "--map", str(MAP), "--corner-radius", "inf"]),
    "match-calibrate-until-negative": Case(["match", "{walk}", "--map", str(MAP), "--calibrate-until", "-5"]),
    "match-calibrate-until-nan": Case(["match", "{walk}", "--map", str(MAP), "--calibrate-until", "nan"]),
    "match-config-unknown-field": Case(["match", "{walk}", "--map", str(MAP), "--config", "no_such=1"]),
    "match-config-not-a-pair": Case(["match", "{walk}", "--map", str(MAP), "--config", "min_runs"]),
    "match-config-wrong-type": Case(["match", "{walk}", "--map", str(MAP), "--config", "n_particles=many"]),
    "match-config-out-of-range": Case(["match", "{walk}", "--map", str(MAP), "--config", "n_particles=1"]),
    "match-gait-prior-text": Case(["match", "{walk}", "--map", str(MAP), "--gait-prior", "x"]),
    "match-method-bogus": Case(["match", "{walk}", "--map", str(MAP), "--method", "bogus"]),
    "match-track-start-bogus": Case(["match", "{walk}", "--map", str(MAP), "--track-start", "bogus"]),
    "match-geojson-folder": Case(["match", "{walk}", "--map", str(MAP), "--geojson", "{tmp}"]),
    "match-geojson-missing-folder": Case(["match", "{walk}", "--map", str(MAP), "--geojson", "{tmp}/no/g.json"]),
    "match-geojson-read-only": Case(["match", "{walk}", "--map", str(MAP), "--geojson", "/proc/g.json"]),
    "match-plot-folder": Case(["match", "{walk}", "--map", str(MAP), "--plot", "{tmp}/plot.html"]),
    "match-plot-suffix": Case(["match", "{walk}", "--map", str(MAP), "--plot", "{tmp}/p.txt"]),
    "match-plot-read-only": Case(
        ["match", "{walk}", "--map", str(MAP), "--geojson", "{tmp}/g.json", "--plot", "/proc/p.html"],
        ("g.json",),
    ),
    "match-geojson-is-plot": Case(
        ["match", "{walk}", "--map", str(MAP), "--geojson", "{tmp}/p.html", "--plot", "{tmp}/p.html"], ("p.html",)
    ),
    "match-geojson-overwrites-walk": Case(["match", "{walk}", "--map", str(MAP), "--geojson", "{walk}"]),
    "match-map-folder": Case(["match", "{walk}", "--map", "{tmp}"]),
    "match-map-missing": Case(["match", "{walk}", "--map", "{tmp}/none.graphml"]),
    # track / steps
    "track-output-folder": Case(["track", "{walk}", "-o", "{tmp}"]),
    "track-output-missing-folder": Case(["track", "{walk}", "-o", "{tmp}/no/t.csv"]),
    "track-output-read-only": Case(["track", "{walk}", "-o", "/proc/t.csv"]),
    "track-output-is-walk": Case(["track", "{walk}", "-o", "{walk}"]),
    "track-declination-500": Case(["track", "{walk}", "--declination", "500"]),
    "track-declination-nan": Case(["track", "{walk}", "--declination", "nan"]),
    "track-declination-and-wmm": Case(
        ["track", "{walk}", "--declination", "7", "--wmm", "-o", "{tmp}/t.csv"], ("t.csv",)
    ),
    "track-mag-calibration-text": Case(["track", "{walk}", "--mag-calibration", "abc"]),
    "track-mag-calibration-both": Case(
        ["track", "{walk}", "--mag-calibration", "0:5", "--mag-calibration-walk", "{walk}"]
    ),
    "track-mag-calibration-walk-missing": Case(["track", "{walk}", "--mag-calibration-walk", "{tmp}/none.csv"]),
    "track-declination-grid-missing": Case(["track", "{walk}", "--declination-grid", "{tmp}/none.csv"]),
    "track-method-bogus": Case(["track", "{walk}", "--method", "bogus"]),
    "track-calibrate-until-inf": Case(["track", "{walk}", "--calibrate-until", "inf"]),
    "track-json-with-value": Case(["track", "{walk}", "--json", "yes"]),
    "track-no-walk": Case(["track"]),
    "steps-method-bogus": Case(["steps", "{walk}", "--method", "bogus"]),
    "steps-calibrate-until-negative": Case(["steps", "{walk}", "--calibrate-until", "-1"]),
    "steps-unknown-option": Case(["steps", "{walk}", "--particles", "3"]),
    "info-two-walks": Case(["info", "{walk}", "{walk}"]),
    "info-unknown-option": Case(["info", "{walk}", "--bogus"]),
    "unknown-command": Case(["frobnicate"]),
    "root-unknown-option": Case(["--bogus"]),
    # simulate
    "simulate-missing-truth": Case(["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv"]),
    "simulate-same-files": Case(["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/w.csv"]),
    "simulate-out-folder": Case(["simulate", "--map", str(MAP), "-o", "{tmp}", "--truth", "{tmp}/t.json"]),
    "simulate-truth-missing-folder": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/no/t.json"], ("w.csv",)
    ),
    "simulate-truth-read-only": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "/proc/t.json"], ("w.csv",)
    ),
    "simulate-out-is-map": Case(
        ["simulate", "--map", "{tmp}/m.graphml", "-o", "{tmp}/m.graphml", "--truth", "{tmp}/t.json"], ("t.json",)
    ),
    "simulate-seed-negative": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--seed", "-1"],
        ("w.csv", "t.json"),
    ),
    "simulate-length-5": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--length", "5"],
        ("w.csv", "t.json"),
    ),
    "simulate-length-1e9": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--length", "1e9"],
        ("w.csv", "t.json"),
    ),
    "simulate-rate-5": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--rate", "5"],
        ("w.csv", "t.json"),
    ),
    "simulate-pause-prob-2": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--pause-prob", "2"],
        ("w.csv", "t.json"),
    ),
    "simulate-noise-nan": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--noise", "nan"],
        ("w.csv", "t.json"),
    ),
    "simulate-gnss-until-negative": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--gnss-until", "-1"],
        ("w.csv", "t.json"),
    ),
    "simulate-sidewalk-100": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--sidewalk", "100"],
        ("w.csv", "t.json"),
    ),
    "simulate-route-text": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--route", "a,b;c"],
        ("w.csv", "t.json"),
    ),
    "simulate-route-one-point": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--route", f"{LAT0},{LON0}"],
        ("w.csv", "t.json"),
    ),
    "simulate-route-and-start": Case(
        [
            "simulate",
            "--map",
            str(MAP),
            "-o",
            "{tmp}/w.csv",
            "--truth",
            "{tmp}/t.json",
            "--route",
            "1,2;3,4",
            "--start",
            "1,2",
        ],
        ("w.csv", "t.json"),
    ),
    "simulate-start-off-globe": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--start", "95,10"],
        ("w.csv", "t.json"),
    ),
    "simulate-attitude-bogus": Case(
        ["simulate", "--map", str(MAP), "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json", "--attitude", "upside"],
        ("w.csv", "t.json"),
    ),
    "simulate-map-missing": Case(
        ["simulate", "--map", "{tmp}/none.graphml", "-o", "{tmp}/w.csv", "--truth", "{tmp}/t.json"], ("w.csv", "t.json")
    ),
    # gait-prior
    "gait-prior-missing-map": Case(["gait-prior", "{walk}", "{walk}"]),
    "gait-prior-rounds-0": Case(["gait-prior", "{walk}", "{walk}", "--map", str(MAP), "--rounds", "0"]),
    "gait-prior-rounds-1000": Case(["gait-prior", "{walk}", "{walk}", "--map", str(MAP), "--rounds", "1000"]),
    "gait-prior-no-walks": Case(["gait-prior", "--map", str(MAP)]),
    "gait-prior-map-missing": Case(["gait-prior", "{walk}", "{walk}", "--map", "{tmp}/none.graphml"]),
    "gait-prior-walk-missing": Case(["gait-prior", "{walk}", "{tmp}/none.csv", "--map", str(MAP)]),
    "gait-prior-walk-folder": Case(["gait-prior", "{walk}", "{tmp}", "--map", str(MAP)]),
    # score options
    "score-since-negative": Case(["score", "{tmp}/sm.json", "{tmp}/st.json", "--since", "-1"]),
    "score-since-nan": Case(["score", "{tmp}/sm.json", "{tmp}/st.json", "--since", "nan"]),
    "score-one-argument": Case(["score", "{tmp}/sm.json"]),
    # import options
    "import-unknown-format": Case(["import", "bogus", "{walk}", "-o", "{tmp}/o.csv"], ("o.csv",)),
    "import-missing-output": Case(["import", "auto", "{walk}"]),
    "import-output-folder": Case(["import", "walk", "{walk}", "-o", "{tmp}"]),
    "import-output-missing-folder": Case(["import", "walk", "{walk}", "-o", "{tmp}/no/o.csv"]),
    "import-output-read-only": Case(["import", "walk", "{walk}", "-o", "/proc/o.csv"]),
    "import-output-is-source": Case(["import", "walk", "{walk}", "-o", "{walk}"]),
    "import-output-empty-name": Case(["import", "walk", "{walk}", "-o", ""]),
    # map options
    "map-build-missing-output": Case(["map", "build", "{tmp}/a.osm"]),
    "map-build-output-folder": Case(["map", "build", "{tmp}/a.osm", "-o", "{tmp}"]),
    "map-build-output-missing-folder": Case(["map", "build", "{tmp}/a.osm", "-o", "{tmp}/no/g.graphml"]),
    "map-build-output-read-only": Case(["map", "build", "{tmp}/a.osm", "-o", "/proc/g.graphml"]),
    "map-build-output-is-source": Case(["map", "build", "{tmp}/a.osm", "-o", "{tmp}/a.osm"]),
    "map-build-around-without-radius": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--around", "35,135"], ("g.graphml",)
    ),
    "map-build-radius-0": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--around", "35,135", "--radius", "0"], ("g.graphml",)
    ),
    "map-build-bbox-text": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--bbox", "a,b,c,d"], ("g.graphml",)
    ),
    "map-build-bbox-three": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--bbox", "1,2,3"], ("g.graphml",)
    ),
    "map-build-snap-negative": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--snap-m", "-1"], ("g.graphml",)
    ),
    "map-build-crs-with-osm": Case(
        ["map", "build", "{tmp}/a.osm", "-o", "{tmp}/g.graphml", "--crs", "EPSG:32654"], ("g.graphml",)
    ),
    "map-info-two-maps": Case(["map", "info", str(MAP), str(MAP)]),
    "map-fetch-output-folder": Case(["map", "fetch", "-o", "{tmp}", "--point", "35,135"]),
    "map-fetch-dist-0": Case(
        ["map", "fetch", "-o", "{tmp}/g.graphml", "--point", "35,135", "--dist", "0"], ("g.graphml",)
    ),
    "map-fetch-timeout-nan": Case(["map", "fetch", "-o", "{tmp}/g.graphml", "--timeout", "nan"], ("g.graphml",)),
    "map-unknown-subcommand": Case(["map", "draw"]),
}


@pytest.mark.parametrize("name", list(OPTION_CASES))
def test_bad_option_or_output_is_refused(cli, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    case = OPTION_CASES[name]
    walk = _valid_walk(tmp_path)
    (tmp_path / "a.osm").write_text(osm_xml(), encoding="utf-8")
    (tmp_path / "m.graphml").write_bytes(MAP.read_bytes())
    (tmp_path / "plot.html").mkdir()
    _write_score_pair(tmp_path, "sm.json", "st.json")
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    argv = _expand(case.argv, walk=walk, tmp=tmp_path)
    _assert_refused(tmp_path, *cli(*argv), [tmp_path / o for o in case.outputs])
    after = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before, "an input or output file was touched"


# -------------------------------------------------------------------------------------- map sources


def _graphml_with(edit: Callable[[str], str]) -> Callable[[Path], None]:
    return lambda p: p.write_text(edit(MAP.read_text(encoding="utf-8")), encoding="utf-8")


def _edge_to_missing_node(text: str) -> str:
    i = text.index("<edge ")
    j = text.index('source="', i) + len('source="')
    return text[:j] + "999999999999" + text[text.index('"', j) :]


def _no_edges(text: str) -> str:
    head = text.partition("<edge ")[0]
    return head + "</graph></graphml>\n"


def _corrupt_gzip(p: Path) -> None:
    data = bytearray(gzip.compress(osm_xml().encode() * 3))
    data[12:40] = bytes([0xFF]) * 28
    p.write_bytes(bytes(data))


MAP_FILES: dict[str, tuple[str, Callable[[Path], None]]] = {
    "graphml-edge-to-missing-node": ("g.graphml", _graphml_with(_edge_to_missing_node)),
    "graphml-no-edges": ("g.graphml", _graphml_with(_no_edges)),
    "graphml-truncated": ("g.graphml", lambda p: p.write_bytes(MAP.read_bytes()[:5000])),
    "graphml-not-xml": ("g.graphml", lambda p: p.write_text("hello, world\n")),
    "graphml-empty": ("g.graphml", lambda p: p.write_text("")),
    "graphml-binary": ("g.graphml", lambda p: p.write_bytes(bytes(range(256)) * 10)),
    "graphml-bad-coordinates": (
        "g.graphml",
        _graphml_with(lambda t: t.replace('<data key="d7">', '<data key="d7">x', 3)),
    ),
    "graphml-is-osm": ("g.graphml", lambda p: p.write_text(osm_xml())),
    "graphml-folder": ("g.graphml", lambda p: p.mkdir()),
}

MAP_SOURCES: dict[str, tuple[str, Callable[[Path], None]]] = {
    "osm-gz-corrupt": ("a.osm.gz", _corrupt_gzip),
    "osm-gz-truncated": ("a.osm.gz", lambda p: p.write_bytes(gzip.compress(osm_xml().encode())[:60])),
    "osm-gz-not-gzip": ("a.osm.gz", lambda p: p.write_text(osm_xml())),
    "osm-bz2-not-bz2": ("a.osm.bz2", lambda p: p.write_text(osm_xml())),
    "osm-not-xml": ("a.osm", lambda p: p.write_text("not xml at all")),
    "osm-xml-not-osm": ("a.osm", lambda p: p.write_text("<?xml version='1.0'?><svg></svg>")),
    "osm-no-walkable-ways": ("a.osm", lambda p: p.write_text(osm_xml([(1, [1, 2], {"building": "yes"})]))),
    "osm-truncated": ("a.osm", lambda p: p.write_text(osm_xml()[:300])),
    "osm-empty": ("a.osm", lambda p: p.write_text("")),
    "osm-folder": ("a.osm", lambda p: p.mkdir()),
    "unknown-suffix": ("a.txt", lambda p: p.write_text(osm_xml())),
    "geojson-not-json": ("a.geojson", lambda p: p.write_text("{oops")),
    "geojson-no-lines": ("a.geojson", lambda p: p.write_text('{"type": "FeatureCollection", "features": []}')),
    "shp-garbage": ("a.shp", lambda p: p.write_bytes(b"\0" * 200)),
}


@pytest.mark.parametrize("name", list(MAP_FILES))
def test_bad_graph_is_refused_by_every_map_reader(cli, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    fname, make = MAP_FILES[name]
    graph = tmp_path / fname
    make(graph)
    walk = _valid_walk(tmp_path)
    outs = [tmp_path / "w.csv", tmp_path / "t.json", tmp_path / "g.json"]
    for argv in (
        ["map", "info", graph],
        ["match", walk, "--map", graph, "--geojson", tmp_path / "g.json"],
        ["simulate", "--map", graph, "-o", tmp_path / "w.csv", "--truth", tmp_path / "t.json"],
    ):
        _assert_refused(tmp_path, *cli(*argv), outs)


@pytest.mark.parametrize("name", list(MAP_SOURCES))
def test_bad_map_source_is_refused(cli, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    fname, make = MAP_SOURCES[name]
    src = tmp_path / fname
    make(src)
    _assert_refused(tmp_path, *cli("map", "build", src, "-o", tmp_path / "g.graphml"), [tmp_path / "g.graphml"])


# ------------------------------------------------------------------------------------------- score


def _positions(n: int = 60, lat0: float = LAT0, lon0: float = LON0) -> list[dict[str, object]]:
    return [
        {
            "step": i + 1,
            "t": 12.0 + 0.6 * i,
            "lat": lat0 + 5e-6 * i,
            "lon": lon0,
            "edge": 7,
            "edge_nodes": [1, 2],
            "street": "a",
            "raw_lat": lat0 + 5e-6 * i,
            "raw_lon": lon0,
        }
        for i in range(n)
    ]


def _match(**kw: object) -> dict[str, object]:
    return {"positions": _positions(), "decisions": [{"t": 20.0, "step": 14, "node": 2, "turn": "left"}], **kw}


def _truth(**kw: object) -> dict[str, object]:
    return {
        "schema": "navpdr-truth/1",
        "steps": _positions(),
        "decisions": [{"t": 20.5, "node": 2, "turn": "left"}],
        **kw,
    }


def _write_score_pair(tmp: Path, match: str = "m.json", truth: str = "t.json") -> None:
    (tmp / match).write_text(json.dumps(_match()))
    (tmp / truth).write_text(json.dumps(_truth()))


def _with_rows(rows: list[dict[str, object]], i: int, **kw: object) -> list[dict[str, object]]:
    rows[i] = {**rows[i], **kw}
    return rows


def _swapped() -> list[dict[str, object]]:
    return [{**r, "lat": r["lon"], "lon": r["lat"]} for r in _positions(lat0=43.56, lon0=1.39)]


SCORE_CASES: dict[str, tuple[object, object]] = {
    "match-not-json": ("{oops", _truth()),
    "match-json-list": ([1, 2], _truth()),
    "match-empty-object": ({}, _truth()),
    "match-no-positions": ({"decisions": []}, _truth()),
    "match-positions-not-objects": ({"positions": [1, 2, 3]}, _truth()),
    "match-text-in-edge": (_match(positions=_with_rows(_positions(), 3, edge="abc")), _truth()),
    "match-text-in-edge-nodes": (_match(positions=_with_rows(_positions(), 3, edge_nodes=["a", "b"])), _truth()),
    "match-float-edge-node": (_match(positions=_with_rows(_positions(), 3, edge_nodes=[1.5, 2])), _truth()),
    "match-dict-edge": (_match(positions=_with_rows(_positions(), 3, edge={"x": 1})), _truth()),
    "match-text-lat": (_match(positions=_with_rows(_positions(), 3, lat="north")), _truth()),
    "match-null-t": (_match(positions=_with_rows(_positions(), 3, t=None)), _truth()),
    "match-lat-95": (_match(positions=_with_rows(_positions(), 3, lat=95.0)), _truth()),
    "match-decision-text-node": (_match(decisions=[{"t": 1.0, "node": "x", "turn": "left"}]), _truth()),
    "match-decision-no-turn": (_match(decisions=[{"t": 1.0, "node": 2}]), _truth()),
    "match-decisions-not-list": (_match(decisions="none"), _truth()),
    "match-swapped-coordinates": (_match(positions=_swapped()), _truth(steps=_positions(lat0=43.56, lon0=1.39))),
    "match-other-map": (_match(positions=_positions(lat0=35.02, lon0=135.96)), _truth()),
    "match-other-walk-times": (
        _match(positions=[{**r, "t": float(r["t"]) + 5000} for r in _positions()]),  # type: ignore[arg-type]
        _truth(),
    ),
    "truth-without-decisions": (_match(), {"steps": _positions()}),
    "truth-decisions-not-list": (_match(), _truth(decisions={"a": 1})),
    "truth-no-steps": (_match(), {"decisions": []}),
    "truth-text-in-u": (_match(), _truth(steps=[{**r, "u": "x", "v": 2, "edge_nodes": None} for r in _positions()])),
    "truth-nan-lon": (_match(), _truth(steps=_with_rows(_positions(), 0, lon=float("nan")))),
    "truth-not-utf8": (_match(), b"\xff\xfe{}"),
    "truth-empty-file": (_match(), b""),
}


@pytest.mark.parametrize("name", list(SCORE_CASES))
def test_bad_score_input_is_refused(cli, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    m, t = SCORE_CASES[name]
    for p, obj in ((tmp_path / "m.json", m), (tmp_path / "t.json", t)):
        if isinstance(obj, bytes):
            p.write_bytes(obj)
        else:
            p.write_text(obj if isinstance(obj, str) else json.dumps(obj), encoding="utf-8")
    _assert_refused(tmp_path, *cli("score", tmp_path / "m.json", tmp_path / "t.json"), [])


def test_score_pair_of_the_corpus_is_valid(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The hand-made pair the score cases break is itself accepted (so each case fails for its own fault)."""
    _write_score_pair(tmp_path)
    code, out, err = cli("score", tmp_path / "m.json", tmp_path / "t.json", "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["edge_correct"] == 1.0 and rep["precision"] == 1.0 and rep["recall"] == 1.0


def test_score_refuses_folders_and_missing_files(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _write_score_pair(tmp_path)
    folder = tmp_path / "dir.json"
    folder.mkdir()
    for a, b in ((folder, tmp_path / "t.json"), (tmp_path / "m.json", folder), (tmp_path / "no.json", folder)):
        line = _assert_refused(tmp_path, *cli("score", a, b), [])
        assert "folder" in line or "not found" in line


# ------------------------------------------------------------------------------------------ import


IMPORT_CASES: dict[str, tuple[str, str, Callable[[Path], None]]] = {
    "auto-garbage": ("auto", "rec.txt", lambda p: p.write_text("hello\nworld\n")),
    "auto-binary": ("auto", "rec.bin", lambda p: p.write_bytes(bytes(range(256)) * 4)),
    "auto-empty-folder-layout": ("auto", "rec", lambda p: (p.mkdir(), (p / "x.txt").write_text("x"))),
    "auto-corrupt-zip": ("auto", "rec.zip", lambda p: p.write_bytes(b"PK\x03\x04" + b"\0" * 100)),
    "auto-empty-file": ("auto", "rec.csv", lambda p: p.write_text("")),
    "bjtu-wrong-columns": ("bjtu", "rec.csv", lambda p: p.write_text("Sys_time,laccx,y,z,lacc_accu,grax\n1,2,3\n")),
    "bjtu-text": ("bjtu", "rec.csv", lambda p: p.write_text("a,b,c\n")),
    "shanghai-wrong-columns": ("shanghai", "rec.log", lambda p: p.write_text("1 2 3\n1 2 3\n")),
    "shanghai-text": ("shanghai", "rec.log", lambda p: p.write_text("x y z\n")),
    "getsensordata-no-acce": ("getsensordata", "rec.txt", lambda p: p.write_text("% GetSensorData\nGYRO;1;2;3;4;5\n")),
    "getsensordata-bad-acce": ("getsensordata", "rec.txt", lambda p: p.write_text("ACCE;a;b;c;d;e\n")),
    "ipin-alias-empty": ("ipin", "rec.txt", lambda p: p.write_text("\n\n")),
    "sensorlogger-empty-folder": ("sensorlogger", "rec", lambda p: p.mkdir()),
    "sensorlogger-file": ("sensorlogger", "rec.csv", lambda p: p.write_text("time,seconds_elapsed\n")),
    "phyphox-empty-folder": ("phyphox", "rec", lambda p: p.mkdir()),
    "phyphox-bad-acc": (
        "phyphox",
        "rec",
        lambda p: (p.mkdir(), (p / "Accelerometer.csv").write_text("Time (s),X\nq,w\n")),
    ),
    "phyphox-zero-acc": (
        "phyphox",
        "rec",
        lambda p: (
            p.mkdir(),
            (p / "Accelerometer.csv").write_text(
                '"Time (s)","X (m/s^2)","Y (m/s^2)","Z (m/s^2)"\n' + "".join(f"{i / 50},0,0,0\n" for i in range(50))
            ),
        ),
    ),
    "ipin21-empty-folder": ("ipin21", "rec", lambda p: p.mkdir()),
    "oxford-empty-folder": ("oxford", "rec", lambda p: p.mkdir()),
    "oxford-bad-csv": ("oxford", "rec.csv", lambda p: p.write_text("1,2\n3,4\n")),
    "walk-bad": ("walk", "rec.csv", lambda p: p.write_text(walk_text(_set(walk_rows(), 3, "t", "x")))),
    "walk-acc-in-g": ("walk", "rec.csv", lambda p: p.write_text(walk_text(_scale(walk_rows(), "ax,ay,az", 0.1)))),
    "missing-source": ("auto", "none.csv", lambda p: None),
}


@pytest.mark.parametrize("name", list(IMPORT_CASES))
def test_bad_recording_is_refused_by_import(cli, tmp_path: Path, name: str) -> None:  # type: ignore[no-untyped-def]
    fmt, fname, make = IMPORT_CASES[name]
    src = tmp_path / fname
    make(src)
    _assert_refused(tmp_path, *cli("import", fmt, src, "-o", tmp_path / "out.csv"), [tmp_path / "out.csv"])


# ------------------------------------------------------------------------- several outputs, umask


def test_outputs_land_together_or_not_at_all(cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """simulate -o + --truth: when the second write fails after the first succeeded, neither is left."""
    from navpdr.errors import InputError
    from navpdr.sim.truth import Truth

    def boom(self: object, path: object) -> None:
        raise InputError("cannot write the truth (injected)")

    monkeypatch.setattr(Truth, "write", boom)
    out, tr = tmp_path / "w.csv", tmp_path / "t.json"
    argv = ["simulate", "--map", MAP, "-o", out, "--truth", tr, "--length", "60"]
    assert "(injected)" in _assert_refused(tmp_path, *cli(*argv), [out, tr])


def test_match_outputs_land_together(cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    """match --geojson + --plot: when the plot fails after the GeoJSON was written, neither is left."""
    import navpdr.matching.export as export
    from navpdr.errors import InputError

    def boom(*_a: object, **_k: object) -> None:
        raise InputError("cannot draw the plot (injected)")

    monkeypatch.setattr(export, "plot", boom)
    walk = _valid_walk(tmp_path)
    g, p = tmp_path / "g.json", tmp_path / "p.html"
    argv = ["match", walk, "--map", MAP, "--geojson", g, "--plot", p, "--runs", "1", "--particles", "200"]
    assert "(injected)" in _assert_refused(tmp_path, *cli(*argv), [g, p])


def test_written_files_follow_the_umask(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    walk = _valid_walk(tmp_path)
    old = os.umask(0o022)
    try:
        code, _, err = cli("import", "walk", walk, "-o", tmp_path / "o.csv")
        os.umask(0o077)
        code2, _, err2 = cli("import", "walk", walk, "-o", tmp_path / "p.csv")
    finally:
        os.umask(old)
    assert code == 0 and code2 == 0, (err, err2)
    assert (tmp_path / "o.csv").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "p.csv").stat().st_mode & 0o777 == 0o600


def test_help_shows_boolean_flags_as_flags(cli) -> None:  # type: ignore[no-untyped-def]
    for argv in (["info", "--help"], ["match", "--help"], ["map", "build", "--help"], ["--help"]):
        code, out, _ = cli(*argv)
        assert code == 0 and "<bool>" not in out, out
    _, out, _ = cli("match", "--help")
    assert "  --json  " in out and "--online  " in out


# --------------------------------------------------------------------------- the console script itself


def _script() -> Path:
    p = Path(sys.executable).with_name("navpdr")
    if not p.exists():
        pytest.skip(f"the navpdr console script is not installed beside {sys.executable}")
    return p


@pytest.mark.parametrize(
    "argv",
    [
        ["match", "x.csv"],
        ["info", "--bogus", "x.csv"],
        ["info", "{tmp}"],
        ["match", "{tmp}/walk.csv", "--map", str(MAP), "--seed", "-1"],
    ],
)
def test_console_script_prints_one_line_and_exits_2(tmp_path: Path, argv: list[str]) -> None:
    _valid_walk(tmp_path)
    run = subprocess.run(
        [str(_script()), *_expand(argv, tmp=tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "COLUMNS": "80"},
    )
    assert run.returncode == 2, run
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("navpdr: error: "), run.stderr
    assert "╭" not in run.stderr and "Traceback" not in run.stderr
    if argv[0] != "info" or "--bogus" in argv:  # usage errors carry the usage hint
        assert "try 'navpdr" in lines[0], lines[0]
