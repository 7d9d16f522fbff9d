"""Sequence-number accounting: gaps, samples missed before joining, restarts, reorders."""

from __future__ import annotations

from replay.sequence import SequenceTracker


def test_counts_gaps_reorders_restarts_and_unsequenced_samples() -> None:
    t = SequenceTracker()
    for seq in (0, 1, 2, 5, 6, 4, 7, 0, 1, None):
        t.see("surface", seq)
    assert t.counts() == {
        "gaps_surface": 1,
        "missed_surface": 2,
        "reordered_surface": 1,
        "seq_restarts_surface": 1,
        "unsequenced_surface": 1,
    }
    assert t.last("surface") == 1


def test_a_late_joiner_counts_what_it_missed_before_its_first_sample() -> None:
    t = SequenceTracker()
    for seq in (40, 41, 43):
        t.see("downhole", seq)
    t.see("alerts", None)
    assert t.count("missed_start", "downhole") == 40
    assert t.count("missed", "downhole") == 1
    assert t.last("downhole") == 43 and t.last("alerts") is None
    assert t.streams() == ["downhole", "alerts"]
