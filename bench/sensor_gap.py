"""A sensor-gap variant of an evaluation set: every walk with its sensors paused for a while after GNSS is lost.

    python -m bench.sensor_gap --set bench/out/evalset-flat100 --walks 10 [--skip 10] --at 200 --gap 10 --out DIR
    python -m bench.match_eval --set DIR --jobs 2 --scan

A phone that stops its sensors (an app sent to the background, a power saver) sends no accelerometer,
gyroscope or magnetometer row for seconds; the walker walks on. Each of the first ``--walks`` walks per map
(after the first ``--skip``) of ``--set`` (a folder with ``manifest.json``, as ``bench.evalset`` writes it) is
written to ``--out`` with every acc, gyro and mag sample in [``--at``, ``--at`` + ``--gap``) seconds removed
(GNSS rows and the truth kept), with its truth file and a manifest of the walks written. ``--gap 0`` writes
the same walks unchanged, the control. ``python -m bench.live_set --set DIR`` replays them through the live
session instead.
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

from bench.evalset import first_walks_per_map
from navpdr.walk import Stream, Walk, read_walk, write_walk


def without_sensors(walk: Walk, t0_s: float, gap_s: float) -> Walk:
    """``walk`` with its acc, gyro and mag samples in [t0_s, t0_s + gap_s) seconds removed (GNSS, truth and
    metadata kept)."""

    def cut(s: Stream | None) -> Stream | None:
        if s is None:
            return None
        keep = (s.t_s < t0_s) | (s.t_s >= t0_s + gap_s)
        return Stream(s.t_s[keep], s.xyz[keep], s.name)

    acc = cut(walk.acc)
    assert acc is not None
    return replace(walk, acc=acc, gyro=cut(walk.gyro), mag=cut(walk.mag))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", type=Path, required=True, help="evaluation set folder (with manifest.json)")
    ap.add_argument("--out", type=Path, required=True, help="folder to write the gapped set to")
    ap.add_argument("--walks", type=int, default=10, help="first N walks per map (default 10)")
    ap.add_argument("--skip", type=int, default=0, help="skip the first K walks per map (default 0)")
    ap.add_argument("--at", type=float, default=200.0, help="gap start, seconds (default 200: after GNSS loss)")
    ap.add_argument("--gap", type=float, default=10.0, help="gap length, seconds (default 10; 0: the control)")
    a = ap.parse_args(argv)
    manifest = json.loads((a.set / "manifest.json").read_text(encoding="utf-8"))
    kept = []
    for w in first_walks_per_map(manifest, a.walks, a.skip):
        (a.out / w["walk"].split("/")[0]).mkdir(parents=True, exist_ok=True)
        write_walk(without_sensors(read_walk(a.set / w["walk"]), a.at, a.gap), a.out / w["walk"])
        shutil.copyfile(a.set / w["truth"], a.out / w["truth"])
        kept.append({k: v for k, v in w.items() if k != "walk_sha256"})
    (a.out / "manifest.json").write_text(json.dumps({**manifest, "walks": kept}, indent=1), encoding="utf-8")
    print(f"{len(kept)} walks, sensors paused {a.gap:g} s from t = {a.at:g} s -> {a.out}")


if __name__ == "__main__":
    main()
