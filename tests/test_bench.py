"""The simulator bench: one reference, peers at matched accuracy, every side timed alike."""

from __future__ import annotations

import pytest

from twin.bench import PEER_LADDER, PROJECT_VARIANTS, bench_diagnose, bench_simulator

# Long enough for the bit to break away (the top ramps up over 10 s), short enough to be cheap.
DURATION_S = 14.0
PEERS = ("lsoda", "radau")


@pytest.fixture(scope="module")
def figures() -> dict:
    return bench_simulator(repeat=2, duration_s=DURATION_S, peers=PEERS)


def test_every_side_is_scored_and_timed_alike(figures) -> None:
    sides = figures["sim_sides"]
    assert [s["side"] for s in sides] == [*PROJECT_VARIANTS, *PEERS]
    for side in sides:
        p = side["prefix"]
        for k in ("rms_error_vs_reference_pct", "cpu_s", "cpu_median_s", "wall_s"):
            assert figures[f"{p}_{k}"] == side[k]
        assert 0 < side["cpu_s"] <= side["cpu_median_s"]
    assert figures["sim_repeat"] == 2
    assert figures["sim_realtime_factor"] == DURATION_S / figures["sim_cpu_s"]


def test_the_reference_is_converged_far_below_the_errors_it_scores(figures) -> None:
    err = figures["sim_rms_error_vs_reference_pct"]
    assert err > 0  # the bit has left rest: the run has something to get wrong
    assert figures["sim_reference_convergence_pct"] < 0.1 * err


def test_peers_are_timed_at_the_cheapest_matching_rung_or_say_they_did_not_match(
    figures,
) -> None:
    target = figures["sim_rms_error_vs_reference_pct"]
    for peer in PEERS:
        ladder = figures["sim_sides"][len(PROJECT_VARIANTS) + PEERS.index(peer)]["ladder"]
        errors = [r["error_pct"] for r in ladder]
        matched = figures[f"{peer}_matched_accuracy"]
        assert matched == (figures[f"{peer}_rms_error_vs_reference_pct"] <= target)
        assert all(e > target for e in errors[:-1])  # no cheaper rung matched
        if matched:
            chosen = ladder[-1]
        else:
            assert len(ladder) == len(PEER_LADDER)
            chosen = min(ladder, key=lambda r: r["error_pct"])
        assert figures[f"{peer}_rms_error_vs_reference_pct"] == chosen["error_pct"]
        assert figures[f"{peer}_rtol"] == chosen["rtol"]


def test_speedups_are_the_quotients_of_the_reported_times(figures) -> None:
    for peer in PEERS:
        assert figures[f"sim_speedup_vs_{peer}"] == pytest.approx(
            figures[f"{peer}_cpu_s"] / figures["sim_cpu_s"]
        )
        assert figures[f"sim_speedup_vs_{peer}_median"] == pytest.approx(
            figures[f"{peer}_cpu_median_s"] / figures["sim_cpu_median_s"]
        )


@pytest.mark.slow
def test_the_diagnose_figures_are_the_two_loops_side_by_side() -> None:
    figures = bench_diagnose(duration_s=20.0)
    assert figures["diag_log_s"] == 20.0
    assert figures["diag_speedup_vs_python"] == pytest.approx(
        figures["diag_python_cpu_s"] / figures["diag_cpu_s"]
    )
    assert figures["diag_same_verdict"] is True
