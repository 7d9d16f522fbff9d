"""The time rules of ``replay.checked`` on a file's streams."""

from __future__ import annotations

from replay.checked import outliers

S = 1_000_000_000
TOL = 300 * S


def test_a_run_away_from_the_stream_that_comes_back_is_refused() -> None:
    times = [0, S, 2 * S, 10**6 * S, 10**6 * S + 1, 3 * S, 4 * S]
    assert outliers(times, TOL) == {3, 4}
    assert outliers([0, S, -(10**6) * S, 2 * S], TOL) == {2}


def test_a_stream_that_jumps_and_stays_is_a_gap() -> None:
    assert outliers([0, S, 2 * S, 10_000 * S], TOL) == set()
    assert outliers([0, S, 5000 * S, 5001 * S, 5002 * S], TOL) == set()
