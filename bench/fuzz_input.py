"""Property-based fuzz of the walk reader and ``navpdr track`` (Hypothesis): random rows, columns, encodings,
magnitudes and mutations of a plausible walk.

The property: :func:`navpdr.walk.read_walk` returns a walk or raises a :class:`~navpdr.errors.NavpdrError`;
``navpdr track WALK -o OUT`` exits 0 (and writes OUT) or exits 2 with exactly one ``navpdr: error:`` line on
stderr, no traceback, and no OUT. Anything else is a crash.

Run: ``python -m bench.fuzz_input [--examples 10000] [--seed 0] [--target reader|track|both]``; it prints the
examples tried, how many were accepted and refused, and every crash (kind and first line). The test suite
runs the same properties on a few hundred derandomised examples (``tests/test_fuzz_input.py``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import hypothesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from navpdr.errors import NavpdrError

COLUMNS = ("t", "ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz", "lat", "lon", "acc_m", "ref_lat", "ref_lon",
           "ref_step")  # fmt: skip
ENCODINGS = ("utf-8", "utf-8-sig", "utf-16", "latin-1", "utf-32")

#: A number as a walk cell might hold it: ordinary, huge, tiny, negative, non-finite, integral.
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-100.0, max_value=100.0),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.sampled_from([0.0, 1e300, -1e300, 1e-300, 9.81, 1e12, 50.0, 90.0, 180.0, 1.0]),
)
#: A cell: a number written some way, empty, or a stray token.
cells = st.one_of(
    numbers.map(repr),
    numbers.map(lambda v: f"{v:.3e}" if isinstance(v, float) and math.isfinite(v) else str(v)),
    st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "abc", '"1.0"', "1,5", "0x1f", "1e", "--1", "TRUE", "é"]),
    st.text(max_size=6),
)
meta_lines = st.lists(
    st.one_of(
        st.sampled_from(["# source: fuzz", "# t0_unix_s: 1700000000", "# date: 2024-02-30", "# note", "#", "# : x"]),
        st.text(max_size=20).map(lambda s: "#" + s.replace("\n", " ").replace("\r", " ")),
    ),
    max_size=3,
)


@st.composite
def random_walk(draw: st.DrawFn) -> bytes:
    """A CSV from scratch: a random header (mostly walk columns), random rows of random cells."""
    head = draw(st.lists(st.sampled_from(COLUMNS), min_size=1, max_size=10))
    if draw(st.booleans()):
        head = ["t", "ax", "ay", "az", *[c for c in head if c not in ("t", "ax", "ay", "az")]]
    if draw(st.integers(0, 9)) == 0:
        head.append(draw(st.sampled_from(["speed", "", "t", " ax"])))
    rows = draw(st.lists(st.lists(cells, min_size=0, max_size=len(head) + 2), max_size=40))
    sep = draw(st.sampled_from([",", ",", ",", ";", "\t"]))
    text = "\n".join([*draw(meta_lines), sep.join(head), *(sep.join(r) for r in rows)])
    text += draw(st.sampled_from(["\n", "", "\r\n", "\n\n"]))
    return _encode(text, draw(st.sampled_from(ENCODINGS)))


def _encode(text: str, encoding: str) -> bytes:
    return text.encode(encoding, errors="replace")


def plausible_rows(n: int, rate_hz: float = 50.0) -> list[list[str]]:
    """A short plausible walk (acc with a 2 Hz bounce, gyro, a slowly turning field, 1 Hz GNSS)."""
    rows = []
    for i in range(n):
        t = i / rate_hz
        az = 9.81 + 1.5 * math.sin(2 * math.pi * 2.0 * t)
        a = 0.4 * t
        row = [f"{t:.3f}", "0.1", "0.2", f"{az:.4f}", "0.01", "-0.02", "0.3", f"{30 * math.cos(a):.3f}",
               f"{30 * math.sin(a):.3f}", "-38.0", "", "", ""]  # fmt: skip
        if i % 50 == 0:
            row[10:13] = [f"{34.9855 + 1e-5 * i / 50:.7f}", "135.7588", "5.0"]
        rows.append(row)
    return rows


PLAUSIBLE_HEADER = "t,ax,ay,az,gx,gy,gz,mx,my,mz,lat,lon,acc_m"


@st.composite
def mutated_walk(draw: st.DrawFn) -> bytes:
    """A plausible walk with a few cells, rows or columns changed: reaches the unit checks and the PDR."""
    rows = plausible_rows(draw(st.integers(500, 1500)))
    width = len(PLAUSIBLE_HEADER.split(","))
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3, 5]))):
        kind = draw(st.sampled_from(["cell", "cell", "scale", "drop-row", "dup-row", "swap-rows", "col", "ragged"]))
        i = draw(st.integers(0, len(rows) - 1))
        if kind == "cell":
            c = draw(st.integers(0, width - 1))
            if c < len(rows[i]):
                rows[i][c] = draw(cells)
        elif kind == "scale":
            c = draw(st.integers(0, width - 1))
            k = draw(st.sampled_from([0.0, -1.0, 1e-3, 1e3, 1e6, 57.3, 0.1019, 1e300]))
            for r in rows:
                with contextlib.suppress(ValueError, IndexError):
                    r[c] = repr(float(r[c]) * k) if r[c] else r[c]
        elif kind == "drop-row" and len(rows) > 2:
            del rows[i]
        elif kind == "dup-row":
            rows.insert(i, list(rows[i]))
        elif kind == "swap-rows":
            j = draw(st.integers(0, len(rows) - 1))
            rows[i], rows[j] = rows[j], rows[i]
        elif kind == "col":
            c = draw(st.integers(0, width - 1))
            value = draw(cells)
            for r in rows:
                if c < len(r):
                    r[c] = value
        else:
            rows[i] = rows[i][: draw(st.integers(0, width + 2))]
    meta = draw(meta_lines)
    text = "\n".join([*meta, PLAUSIBLE_HEADER, *(",".join(r) for r in rows)]) + "\n"
    if draw(st.integers(0, 4)) == 0:
        text = "\ufeff" + text
    return _encode(text, draw(st.sampled_from(["utf-8"] * 6 + list(ENCODINGS))))


walks = st.one_of(random_walk(), mutated_walk())


# ------------------------------------------------------------------------------------------- checks


ACCEPTED, REFUSED = "accepted", "refused"


def check_reader(content: bytes) -> str:
    """:data:`ACCEPTED` or :data:`REFUSED` when ``read_walk`` keeps its promise on ``content``, else a one-line
    crash description."""
    import warnings

    from navpdr.walk import read_walk

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "walk.csv"
        p.write_bytes(content)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                read_walk(p)
        except NavpdrError:
            return REFUSED
        except Exception as exc:
            return f"read_walk: {type(exc).__name__}: {_first_line(exc)} at {_where(exc)}"
    return ACCEPTED


def check_track(content: bytes) -> str:
    """:data:`ACCEPTED` or :data:`REFUSED` when ``navpdr track WALK -o OUT`` keeps its promise on ``content``,
    else a one-line crash description."""
    from navpdr.cli import run

    with tempfile.TemporaryDirectory() as d:
        p, out = Path(d) / "walk.csv", Path(d) / "track.csv"
        p.write_bytes(content)
        so, se = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
                code = run(["track", str(p), "-o", str(out)])
        except Exception as exc:
            return f"track: {type(exc).__name__}: {_first_line(exc)} at {_where(exc)}"
        err = se.getvalue()
        lines = err.strip().splitlines()
        if code == 0:
            if not out.is_file():
                return "track: exit 0 but no output file"
            if any(not ln.startswith("navpdr: warning: ") for ln in lines):
                return f"track: exit 0 with stray stderr: {err[:120]!r}"
            return ACCEPTED
        if code != 2:
            return f"track: exit status {code}: {err[:120]!r}"
        if len(lines) != 1 or not lines[0].startswith("navpdr: error: ") or "Traceback" in err:
            return f"track: exit 2 but stderr is {err[:160]!r}"
        if out.exists() or list(Path(d).glob("*.part")):
            return "track: exit 2 and an output file left behind"
        if "np.float64" in err:
            return f"track: numpy repr in the message: {lines[0][:120]!r}"
    return REFUSED


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [""])[0][:160]


def _where(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    own = [f for f in tb if "/navpdr/" in f.filename] or tb
    f = own[-1]
    return f"{Path(f.filename).name}:{f.lineno}"


# -------------------------------------------------------------------------------------------- bench


@dataclass
class Tally:
    """What a fuzz run saw."""

    examples: int = 0
    accepted: int = 0
    refused: int = 0
    crashes: Counter[str] = field(default_factory=Counter)
    seconds: float = 0.0


def fuzz(check: Callable[[bytes], str], examples: int, seed: int) -> Tally:
    """Run ``check`` on ``examples`` generated inputs (Hypothesis, seeded), counting crashes without stopping."""
    tally = Tally()

    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        phases=(Phase.generate,),
        suppress_health_check=list(HealthCheck),
        derandomize=False,
    )
    @given(walks)
    def body(content: bytes) -> None:
        tally.examples += 1
        outcome = check(content)
        if outcome == ACCEPTED:
            tally.accepted += 1
        elif outcome == REFUSED:
            tally.refused += 1
        else:
            tally.crashes[outcome] += 1

    t0 = time.perf_counter()
    hypothesis.seed(seed)(body)()
    tally.seconds = time.perf_counter() - t0
    return tally


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--target", choices=["reader", "track", "both"], default="both")
    args = ap.parse_args(argv)
    checks = {"reader": check_reader, "track": check_track}
    names = list(checks) if args.target == "both" else [args.target]
    total = 0
    for name in names:
        tally = fuzz(checks[name], args.examples, args.seed)
        n_crash = sum(tally.crashes.values())
        total += n_crash
        print(
            f"{name:<6} {tally.examples} examples: {tally.accepted} accepted, {tally.refused} refused, "
            f"{n_crash} crashes ({len(tally.crashes)} distinct); {tally.seconds:.0f} s (seed {args.seed})"
        )
        for crash, n in tally.crashes.most_common():
            print(f"  {n:>5} × {crash}")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
