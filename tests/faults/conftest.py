"""The fault matrix: each test injects one fault or bad input and records, through
``fault_row``, what was lost, what reported it and the state afterwards; the rows make the
table of ``docs/reliability.md`` (``docs/results/make_results.py``)."""

from __future__ import annotations

from collections.abc import Callable

import pytest


@pytest.fixture
def fault_row(record_result: Callable[..., None]) -> Callable[..., None]:
    """``fault_row(fault, lost, reported, after)``: one row of the matrix, recorded once the
    test's assertions have passed (call it last)."""

    def row(fault: str, lost: str, reported: str, after: str) -> None:
        record_result("faults", fault=fault, lost=lost, reported=reported, after=after)

    return row
