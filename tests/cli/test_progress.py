"""Progress bars on stderr: only on a terminal and only for work that outlasts the delay; output unchanged."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import threading
from pathlib import Path

from navpdr.cli._progress import progress
from tests.conftest import ROOT


def test_no_bar_when_stderr_is_not_a_terminal() -> None:
    buf = io.StringIO()
    with progress("match", 2, delay=0.0, file=buf) as step:
        step("reading the walk")
        step("matching")
    assert buf.getvalue() == ""


def test_no_bar_for_short_work() -> None:
    buf = io.StringIO()
    with progress("match", 2, delay=30.0, enabled=True, file=buf) as step:
        step("reading the walk")
    assert buf.getvalue() == ""


def test_bar_on_a_terminal_for_long_work() -> None:
    buf = io.StringIO()
    shown = threading.Event()
    with progress("match", 3, delay=0.0, enabled=True, file=buf) as step:
        step("reading the walk")
        step("dead-reckoning and matching", done=2)
        for _ in range(50):  # until the bar has been drawn (no timing assumed: it is drawn on start)
            if "dead-reckoning" in buf.getvalue():
                shown.set()
                break
            shown.wait(0.1)
    out = buf.getvalue()
    assert "match" in out and "dead-reckoning and matching" in out and "2/3" in out


def _run(args: list[str], stderr_tty: bool) -> tuple[str, str]:
    env = {**os.environ, "NAVPDR_PROGRESS_DELAY_S": "0", "COLUMNS": "100"}
    cmd = [sys.executable, "-c", "from navpdr.cli import main; main()", *args]
    if not stderr_tty:
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
        assert done.returncode == 0, done.stderr
        return done.stdout, done.stderr
    master, slave = pty.openpty()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=slave, env=env, cwd=ROOT, text=True)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed its end
            break
        if not chunk:
            break
        err += chunk
    out, _ = proc.communicate(timeout=600)
    os.close(master)
    assert proc.returncode == 0, err.decode(errors="replace")
    return out, err.decode(errors="replace")


def test_simulate_shows_a_bar_on_a_terminal_and_keeps_its_json(tmp_path: Path) -> None:
    args = ["simulate", "--map", str(ROOT / "maps" / "hieizan.graphml"), "--length", "150", "--seed", "2"]
    out_tty, err_tty = _run([*args, "-o", str(tmp_path / "a.csv"), "--truth", str(tmp_path / "a.json"), "--json"],
                            stderr_tty=True)  # fmt: skip
    out_pipe, err_pipe = _run([*args, "-o", str(tmp_path / "b.csv"), "--truth", str(tmp_path / "b.json"), "--json"],
                              stderr_tty=False)  # fmt: skip
    assert "simulate" in err_tty  # the bar, on the terminal
    assert err_pipe == ""  # silent into a pipe or a log
    assert out_tty.replace("a.csv", "b.csv").replace("a.json", "b.json") == out_pipe  # --json unchanged
