"""Oxford step-counter benchmark (CC BY 4.0): accelerometer only, with ground-truth steps.

Two layouts, both in Android device axes and m/s² including gravity:

* ``optimisation/<recording>/``: ``accelerometer.csv`` (``ns since boot, accuracy flag, x, y, z``) and
  ``stepcounter.csv`` (``ns, foot1, foot2`` contact states from foot switches). A ground-truth step is a 0 -> 1
  transition of either foot between consecutive rows (the first row is a state, not a step; both feet
  touching down on one row count once). ``metadata.txt`` names the sensor.
* ``validation/<user>_<position>_<unix ms>.csv``: ``ns, ax, ay, az, app steps, ground-truth steps, hardware
  steps`` with cumulative counters; a ground-truth step is a row where the ground-truth count increases.
  The file name's Unix ms dates the walk. All-zero accelerometer rows (before the sensor delivered) are
  dropped.

Time is nanoseconds since boot -> seconds since the first accelerometer sample.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from navpdr._io import require_file
from navpdr.errors import WalkFormatError
from navpdr.readers._common import WalkBuilder, read_table
from navpdr.walk import FloatArray, Walk

_VALIDATION_NAME = re.compile(r"^(user\d+)_([a-z]+)_(\d{12,13})\.csv$", re.IGNORECASE)


def _numeric(path: Path, n_cols: int) -> FloatArray:
    df = read_table(path, str(path), header=None)
    if df.shape[1] != n_cols:
        raise WalkFormatError(f"{path}: expected {n_cols} comma-separated columns, found {df.shape[1]}")
    return np.asarray(df.to_numpy(dtype=np.float64))


def foot_contact_steps(t_ns: FloatArray, foot1: FloatArray, foot2: FloatArray) -> FloatArray:
    """Times (ns) of 0 -> 1 transitions of either foot between consecutive rows of a foot-contact log."""
    f1, f2 = foot1 > 0.5, foot2 > 0.5
    up = (f1[1:] & ~f1[:-1]) | (f2[1:] & ~f2[:-1])
    return np.asarray(t_ns[1:][up], dtype=np.float64)


def _read_optimisation(folder: Path) -> Walk:
    acc_path = require_file(folder / "accelerometer.csv", "Oxford accelerometer.csv")
    a = _numeric(acc_path, 5)
    t0_ns = float(np.nanmin(a[:, 0]))
    parts = folder.name.split("_")
    b = WalkBuilder("oxford", folder, meta={"device": parts[0]} if parts[0] else {})
    meta_txt = folder / "metadata.txt"
    if meta_txt.is_file():
        for line in meta_txt.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip().lower() == "accelerometer" and value.strip():
                b.meta["sensor"] = value.strip()
    b.meta["recording"] = folder.name
    b.note("time: ns since boot -> s since the first accelerometer sample; undated")
    b.note("acc: accelerometer.csv x,y,z unchanged (accuracy flag dropped)")
    acc = b.stream((a[:, 0] - t0_ns) / 1e9, a[:, 2:5], "acc")
    steps = None
    step_path = folder / "stepcounter.csv"
    if step_path.is_file() and step_path.stat().st_size:
        s = _numeric(step_path, 3)
        s = s[np.isfinite(s).all(axis=1)]
        s = s[np.argsort(s[:, 0], kind="stable")]
        steps = b.steps((foot_contact_steps(s[:, 0], s[:, 1], s[:, 2]) - t0_ns) / 1e9)
        b.note("ref_step: stepcounter.csv 0->1 transitions of either foot")
    return b.build(acc, ref_steps_t_s=steps)


def _read_validation(path: Path) -> Walk:
    a = _numeric(path, 7)
    b = WalkBuilder("oxford", path, meta={"device": "Samsung S6"})
    m = _VALIDATION_NAME.match(path.name)
    if m:
        b.meta["t0_unix_s"] = f"{int(m.group(3)) / 1000:.3f}"
        b.meta["recording"] = f"{m.group(1)} {m.group(2)}"
    ok = np.isfinite(a[:, 0])
    t0_ns = float(a[ok, 0].min()) if ok.any() else 0.0
    t = (a[:, 0] - t0_ns) / 1e9
    b.note("time: ns since boot -> s since the first row (file name's Unix ms = t0)")
    b.note("acc: columns 2-4 unchanged; ref_step: rows where the ground-truth step count rises")
    acc = b.stream(t, a[:, 1:4], "acc")
    gt = a[:, 5]
    good = np.isfinite(gt) & np.isfinite(t)
    rises = np.flatnonzero(np.diff(gt[good]) > 0) + 1
    jumps = np.diff(gt[good])[rises - 1]
    if np.any(jumps > 1):
        b.note(f"ref_step: {int((jumps > 1).sum())} row(s) where the count rose by more than 1 kept as one step")
    steps = b.steps(t[good][rises])
    return b.build(acc, ref_steps_t_s=steps)


def read_oxford(src: Path) -> Walk:
    """Read an Oxford recording: an optimisation folder (or its accelerometer.csv) or a validation CSV."""
    p = require_file(src, "Oxford recording", allow_dir=True)
    if p.is_dir():
        return _read_optimisation(p)
    if p.name.lower() in {"accelerometer.csv", "stepcounter.csv"}:
        return _read_optimisation(p.parent)
    return _read_validation(p)
