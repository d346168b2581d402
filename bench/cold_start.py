"""The cold start: what the first ``navpdr match`` after installing costs, with and without ``navpdr warmup``.

    python -m bench.cold_start [--walk routes/kusatsu-bkc-walk.csv] [--map maps/kusatsu.graphml] [--json]

Every measurement is a fresh process on one core (wall and CPU seconds and peak RSS from ``os.wait4``) whose
numba cache (``NUMBA_CACHE_DIR``) starts as an empty temporary folder — a fresh install — and is then kept for
the next process of the same scenario (Python's own bytecode caches are left as they are: pip writes those of
the dependencies at install):

* ``cold``: ``navpdr match WALK --map MAP --json`` with empty caches (it compiles every kernel), then the same
  again (``warm``: everything cached; the reference);
* ``warmup``: ``navpdr warmup`` with empty caches (what the install command runs), then the first match;
* ``floor``: a process that only imports the matcher and loads the map (caches full);
* ``edited``: a copy of the package whose ``_align_kernel.py`` was changed after the warm-up (numba keys its
  cache by the source's modification time and size): the first match after the edit, then the next.

The cold-start cost is a scenario's first match less the warm one (CPU seconds; wall on a shared machine
measures the other tenants too).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench._measure import ONE_CORE_ENV, ROOT, machine

NAVPDR = [sys.executable, "-c", "from navpdr.cli import main; main()"]


def _child(cmd: list[str], env: dict[str, str], cwd: Path = ROOT) -> dict[str, float]:
    """Run ``cmd`` on one core with ``env`` added; wall and CPU seconds and peak RSS (MiB)."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    full = {**os.environ, **ONE_CORE_ENV, **env}
    w0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=full, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    os.sched_setaffinity(p.pid, {cpu})
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - w0
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if status != 0:
        raise SystemExit(f"cold_start: {' '.join(cmd[3:])} failed: {err.strip()[-300:]}")
    cpu_s = round(ru.ru_utime + ru.ru_stime, 2)
    return {"wall_s": round(wall, 2), "cpu_s": cpu_s, "peak_rss_mib": round(ru.ru_maxrss / 1024, 1)}


def _fresh(tmp: Path, name: str) -> dict[str, str]:
    """An empty numba cache for scenario ``name``."""
    d = tmp / name / "numba"
    d.mkdir(parents=True)
    return {"NUMBA_CACHE_DIR": str(d)}


def _edited_copy(tmp: Path) -> Path:
    """A copy of the ``navpdr`` package (without caches) to edit, under ``tmp/src``."""
    src = tmp / "src"
    shutil.copytree(ROOT / "navpdr", src / "navpdr", ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return src


def measure(walk: str, map_path: str) -> dict[str, Any]:
    match = [*NAVPDR, "match", str(ROOT / walk), "--map", str(ROOT / map_path), "--json"]
    floor_code = (
        "import sys, navpdr.matching, navpdr.pdr, navpdr.cli.match; "
        "from navpdr.network.walknetwork import WalkNetwork; WalkNetwork.load(sys.argv[1])"
    )
    out: dict[str, Any] = {"measure": "cold_start", "walk": walk, "map": map_path, "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="navpdr-cold-") as t:
        tmp = Path(t)
        env = _fresh(tmp, "cold")
        out["cold"] = _child(match, env)
        out["warm"] = _child(match, env)
        env = _fresh(tmp, "warmup")
        out["warmup"] = _child([*NAVPDR, "warmup"], env)
        out["first_after_warmup"] = _child(match, env)
        out["floor"] = _child([sys.executable, "-c", floor_code, str(ROOT / map_path)], env)
        src = _edited_copy(tmp)
        env = {**_fresh(tmp, "edited"), "PYTHONPATH": str(src)}
        _child([*NAVPDR, "warmup"], env, cwd=src)
        kernel = src / "navpdr" / "matching" / "_align_kernel.py"
        kernel.write_text(kernel.read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8")
        out["first_after_edit"] = _child(match, env, cwd=src)
        out["second_after_edit"] = _child(match, env, cwd=src)
    warm = out["warm"]["cpu_s"]
    firsts = ("cold", "first_after_warmup", "first_after_edit", "second_after_edit")
    out["compile_cpu_s"] = {k: round(out[k]["cpu_s"] - warm, 2) for k in firsts}
    out["target_s"] = 3.0
    return out


def report(r: dict[str, Any]) -> str:
    lines = [f"cold start of `navpdr match {r['walk']} --map {r['map']} --json` (fresh process, one core)"]
    lines.append("  run                                  wall s   cpu s   peak RSS MiB   cpu over warm s")
    rows = (
        ("cold", "first match, empty caches"), ("warm", "the same again (cached)"),
        ("warmup", "navpdr warmup, empty caches"), ("first_after_warmup", "first match after the warm-up"),
        ("floor", "imports + map only"), ("first_after_edit", "first match after editing a kernel"),
        ("second_after_edit", "the next match"),
    )  # fmt: skip
    for key, label in rows:
        m = r[key]
        over = r["compile_cpu_s"].get(key)
        extra = f"{over:>15.2f}" if over is not None else ""
        lines.append(f"  {label:<36} {m['wall_s']:>6.1f} {m['cpu_s']:>7.1f} {m['peak_rss_mib']:>14.0f}{extra}")
    lines.append(
        f"  compiling in the first match: {r['compile_cpu_s']['cold']:.1f} s CPU without the warm-up, "
        f"{r['compile_cpu_s']['first_after_warmup']:.1f} s after it (target {r['target_s']:g} s)"
    )
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1min']} (shared with other work)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.cold_start", description=__doc__.splitlines()[0])
    ap.add_argument("--walk", default="routes/kusatsu-bkc-walk.csv")
    ap.add_argument("--map", default="maps/kusatsu.graphml")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    r = measure(a.walk, a.map)
    print(json.dumps(r, indent=2) if a.json else report(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
