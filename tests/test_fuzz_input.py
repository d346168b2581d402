"""Property-based fuzz of the walk reader and ``navpdr track``: a small derandomised run of the properties
``python -m bench.fuzz_input`` runs on 10,000 examples (random rows, columns, encodings and magnitudes, and
mutations of a plausible walk). A crash is any exception other than a NavpdrError, or a CLI answer other than
exit 0 with the output written or exit 2 with one ``navpdr: error:`` line and no output."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings

from bench.fuzz_input import ACCEPTED, REFUSED, check_reader, check_track, mutated_walk, walks


def _ci(examples: int) -> settings:
    return settings(
        max_examples=examples,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )


@_ci(300)
@given(walks)
def test_read_walk_returns_a_walk_or_raises_a_navpdr_error(content: bytes) -> None:
    assert check_reader(content) in (ACCEPTED, REFUSED)


@_ci(40)
@given(walks)
def test_track_exits_0_with_its_output_or_2_with_one_error_line(content: bytes) -> None:
    assert check_track(content) in (ACCEPTED, REFUSED)


@_ci(30)
@given(mutated_walk())
def test_track_on_mutated_plausible_walks(content: bytes) -> None:
    assert check_track(content) in (ACCEPTED, REFUSED)
