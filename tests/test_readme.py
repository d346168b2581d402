"""The README's example chain runs as written: simulate on a shipped map, match on the same map, score."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT


def chain_block() -> str:
    """The first bash block after the README's "One example of each command" heading."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## One example of each command", 1)[1]
    m = re.search(r"```bash\n(.*?)```", section, re.S)
    assert m is not None, "no bash block under 'One example of each command'"
    return m.group(1)


def test_readme_is_short() -> None:
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 215


def test_readme_example_chain_runs_as_written(tmp_path: Path) -> None:
    block = chain_block()
    assert "navpdr simulate" in block and "navpdr match" in block and "navpdr score" in block
    (tmp_path / "maps").symlink_to(ROOT / "maps")  # the block names maps/… from the repository root
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, done.stderr
    edge = re.search(r"correct edge\s+([\d.]+) %", done.stdout)
    assert edge is not None and float(edge.group(1)) > 95.0, done.stdout
    assert (tmp_path / "match.json").stat().st_size > 1000
