"""The smoother served by a process of its own: what it returns equals the in-process
smoother's, a killed process is started again with the loss counted, and a stalled one
never blocks the caller."""

from __future__ import annotations

import os
import signal
import time

import pytest

from replay import codec
from replay.mcaplog import read_log
from twin.data import model_path
from twin.estimate.config import FilterConfig
from twin.estimate.estimator import build_filter
from twin.estimate.offline import chain_of_log, config_for_log
from twin.estimate.output import GridStep
from twin.estimate.smoother import FixedLagSmoother
from twin.generator import GenerateSettings, generate
from twin.physics.model import load_model
from twin.services.smoother_process import BATCH, SmootherProcess

LAG = 150


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[GridStep], int]:
    """The filter's step records over 12 s of the field log (fused), and the bit index."""
    path = tmp_path_factory.mktemp("smp") / "field.mcap"
    generate(GenerateSettings("field", duration_s=12.0, seed=2, surface_hz=50.0), path)
    log = read_log(path)
    filt = build_filter(
        chain_of_log(log),
        load_model(model_path("field-model1")),
        config_for_log(log, FilterConfig()),
    )
    state, out = filt.initial_state(), []
    decoder = codec.Decoder(clock_ns=None)
    for m in log.in_time_order():
        if m.topic in ("surface", "downhole"):
            state, step = filt.step(state, decoder.decode(m.topic, m.data))  # type: ignore[arg-type]
            out += step.records
    return out, filt.ib


def _surface_samples(recs: list[GridStep]) -> int:
    return sum(len(r.surface_t_ns) for r in recs)


def test_same_estimates_as_the_smoother_in_process(
    records: tuple[list[GridStep], int],
) -> None:
    recs, ib = records
    inproc = FixedLagSmoother(LAG, ib)
    want = inproc.push(recs) + inproc.flush()
    # records pushed as fast as they come, as an offline run does: a full ring waits
    sp = SmootherProcess(wait_when_full_s=60.0)
    try:
        sm = sp.new_chain(LAG, ib)
        sp.start(len(recs[0].x_post))
        got = []
        for r in recs:
            got += sm.push([r])
        got += sm.flush()
    finally:
        sp.close()
    assert got == want  # the same numbers: the same code on the same records
    assert (sp.dropped, sp.restarts, sp.lost) == (0, 0, 0)


def test_a_killed_process_is_started_again_and_its_loss_counted(
    records: tuple[list[GridStep], int],
) -> None:
    recs, ib = records
    sp = SmootherProcess()
    got = []
    try:
        sm = sp.new_chain(LAG, ib)
        sp.start(len(recs[0].x_post))
        half = len(recs) // 2
        for r in recs[:half]:
            got += sm.push([r])
        os.kill(sp._proc.pid, signal.SIGKILL)
        sp._proc.join(10)
        for r in recs[half:]:
            got += sm.push([r])
        got += sm.flush()
    finally:
        sp.close()
    assert sp.restarts == 1
    assert sp.lost > 0 and sp.dropped == 0
    # every surface sample is answered or counted lost; after the batch in flight when
    # the process died (lost with it), the second half is answered
    assert len(got) + sp.lost == _surface_samples(recs)
    after = {t for r in recs[half + 2 * BATCH :] for t in r.surface_t_ns}
    assert {e.t_ns for e in got} >= after


def test_a_stalled_process_does_not_block_the_caller(
    records: tuple[list[GridStep], int],
) -> None:
    recs, ib = records
    sp = SmootherProcess(slots=8)
    try:
        sm = sp.new_chain(LAG, ib)
        sp.start(len(recs[0].x_post))
        os.kill(sp._proc.pid, signal.SIGSTOP)
        t0 = time.monotonic()
        for r in recs[:200]:
            sm.push([r])
        took_s = time.monotonic() - t0
        os.kill(sp._proc.pid, signal.SIGCONT)
        got = sm.flush()
    finally:
        sp.close()
    assert took_s < 5.0
    assert sp.dropped > 0 and sp.restarts == 0
    assert len(got) + sp.dropped == _surface_samples(recs[:200])


def test_a_waiting_producer_loses_nothing_to_a_small_ring_and_gives_up_on_a_stall(
    records: tuple[list[GridStep], int],
) -> None:
    recs, ib = records
    want = _surface_samples(recs[:300])  # an estimate of every surface sample
    sp = SmootherProcess(slots=4, wait_when_full_s=30.0)
    try:
        sm = sp.new_chain(LAG, ib)
        sp.start(len(recs[0].x_post))
        got = [e for r in recs[:300] for e in sm.push([r])] + sm.flush()
        assert (len(got), sp.dropped) == (want, 0)  # a ring of 4 slots, nothing dropped
        # a stalled process holds a waiting producer for its bound only, then costs drops
        sp.wait_when_full_s = 0.2
        os.kill(sp._proc.pid, signal.SIGSTOP)
        t0 = time.monotonic()
        for r in recs[300:320]:
            sm.push([r])
        took_s = time.monotonic() - t0
        os.kill(sp._proc.pid, signal.SIGCONT)
    finally:
        sp.close()
    assert sp.dropped > 0
    assert 0.2 <= took_s < 10.0


def test_a_process_that_does_not_answer_in_time_is_an_error_and_is_stopped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from twin.services import smoother_process

    # a real process that cannot be ready this soon (its interpreter starts in about 1 s)
    monkeypatch.setattr(smoother_process, "START_TIMEOUT_S", 0.01)
    sp = SmootherProcess()
    with pytest.raises(smoother_process.SmootherProcessError, match="did not start"):
        sp.start(4)
    assert sp._proc is None  # stopped, not left behind
    sp.close()
