"""The fixed-lag smoother against the textbook Rauch-Tung-Striebel recursion, and the
spreading of its work and its output over the grid steps."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from replay import codec
from replay.mcaplog import read_log
from replay.units import RAD_S_PER_RPM
from twin.data import model_path
from twin.estimate.config import FilterConfig
from twin.estimate.estimator import build_filter
from twin.estimate.offline import chain_of_log, config_for_log
from twin.estimate.output import GridStep
from twin.estimate.smoother import FixedLagSmoother
from twin.generator import GenerateSettings, generate
from twin.physics.model import load_model


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[GridStep], int]:
    """The filter's step records over 12 s of the field log in stick-slip, surface only,
    and the bit speed's index in the state."""
    path = tmp_path_factory.mktemp("sm") / "field.mcap"
    generate(GenerateSettings("field", duration_s=12.0, seed=2, surface_hz=50.0), path)
    log = read_log(path)
    config = replace(config_for_log(log, FilterConfig()), use_downhole=False)
    filt = build_filter(chain_of_log(log), load_model(model_path("field-model1")), config)
    state, out = filt.initial_state(), []
    decoder = codec.Decoder(clock_ns=None)
    for m in log.in_time_order():
        if m.topic == "surface":
            state, step = filt.step(state, decoder.decode(m.topic, m.data))  # type: ignore[arg-type]
            out += step.records
    state, step = filt.flush(state)
    return out + list(step.records), filt.ib


def _textbook_rts(recs: list[GridStep]) -> list[np.ndarray]:
    """x_k|N by the plain recursion with an explicit inverse of P_k+1|k."""
    xs = [r.x_post for r in recs]
    ps = [r.p_post for r in recs]
    for k in range(len(recs) - 2, -1, -1):
        nxt = recs[k + 1]
        g = recs[k].p_post @ nxt.f.T @ np.linalg.pinv(nxt.p_prior)
        xs[k] = recs[k].x_post + g @ (xs[k + 1] - nxt.x_prior)
        ps[k] = recs[k].p_post + g @ (ps[k + 1] - nxt.p_prior) @ g.T
    return xs


def test_a_lag_longer_than_the_data_gives_the_full_rts_solution(
    run: tuple[list[GridStep], int],
) -> None:
    records, ib = run
    sm = FixedLagSmoother(len(records) + 10, bit_index=ib)
    assert sm.push(records) == []  # nothing is final before the end of the data
    got = sm.flush()
    xs = _textbook_rts(records)
    want = [
        (t, float(xs[i][ib]) / RAD_S_PER_RPM) for i, r in enumerate(records) for t in r.surface_t_ns
    ]
    assert [e.t_ns for e in got] == [t for t, _ in want]
    err = np.array([e.bit_rpm - w for e, (_, w) in zip(got, want, strict=True)])
    scale = max(abs(w) for _, w in want)
    assert np.max(np.abs(err)) <= 1e-6 * scale, np.max(np.abs(err))


def test_passes_and_their_estimates_are_spread_over_the_steps(
    run: tuple[list[GridStep], int],
) -> None:
    records, ib = run
    lag = 150
    sm = FixedLagSmoother(lag, bit_index=ib)
    per_record = [sm.push([r]) for r in records]
    tail = sm.flush()
    emitted = [e for batch in per_record for e in batch] + tail
    # every surface sample once, in time order
    assert [e.t_ns for e in emitted] == [t for r in records for t in r.surface_t_ns]
    # a pass of block = lag/2 steps goes out over half a block, three records a step
    # here, with one surface sample each (50 Hz surface on the 100 Hz grid), rarely two
    counts = [len(b) for b in per_record]
    assert max(counts) <= 2 * math.ceil(sm.block / (sm.block // 2))
    assert sum(c > 0 for c in counts) >= 0.4 * len(emitted)
    # and no estimate later than lag + 2.5 blocks after its own step
    k_of = {t: r.k for r in records for t in r.surface_t_ns}
    late = [records[i].k - k_of[e.t_ns] for i, batch in enumerate(per_record) for e in batch]
    assert min(late) >= lag and max(late) <= lag + 2.5 * sm.block


def test_a_backward_step_that_breaks_the_linearization_starts_the_pass_again(
    run: tuple[list[GridStep], int],
) -> None:
    records, ib = run
    clean = FixedLagSmoother(len(records) + 10, bit_index=ib)
    clean.push(records)
    clean.flush()
    assert clean.resets == 0
    # a prior far tighter than its Jacobian carries the posterior into it, as when the
    # step the mean took left the linearization behind: the gain into it runs away
    k = len(records) // 2
    bad = records[k]._replace(p_prior=records[k].p_prior * 1e-6)
    broken = [*records[:k], bad, *records[k + 1 :]]
    sm = FixedLagSmoother(len(records) + 10, bit_index=ib)
    sm.push(broken)
    got = sm.flush()
    assert sm.resets >= 1
    by_t = {e.t_ns: e for e in got}
    before = records[k - 1]
    filtered_rpm = float(before.x_post[ib]) / RAD_S_PER_RPM
    for t in before.surface_t_ns:
        assert by_t[t].bit_rpm == pytest.approx(filtered_rpm)
    # and nothing ran away
    assert max(abs(e.bit_rpm) for e in got) < 1e3
