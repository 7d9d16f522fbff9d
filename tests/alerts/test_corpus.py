"""The alert node on the foreign corpus: logs of the wave-equation generator with the
downhole stream measured and no set point. Stick-slip is raised within one period of its
onset and not cleared while it lasts; a formation change in full stick-slip is flagged
within two periods with its size; nothing is flagged where nothing changes.

Seed 2 is in CI; the other seeds (the tuning seeds 0-1 and held-out 3-4) are ``slow``. The
lab rig logs carry no torque at the bit, so its formation cases wait for an estimate.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from replay.mcaplog import read_log
from twin.alerts.node import NodeConfig
from twin.alerts.offline import log_t0_ns, run_offline
from twin.alerts.scoring import episodes, truth_index
from twin.wavesim.corpus import Case, cases

CI_SEED = 2
STABLE_DETECTION_S = 10.0  # a change while drilling steadily: as on the project's own logs
SIZE_POINTS = 5.0  # the reported friction change, against the hidden one, in % points


def _params() -> list[Any]:
    return [
        pytest.param(c, id=c.name, marks=() if c.seed == CI_SEED else (pytest.mark.slow,))
        for c in cases("all")
        if not (c.setup.name == "puc" and "formation" in c.name)
    ]


def _of(records: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [r for r in records if r["kind"] == kind]


@pytest.mark.parametrize("case", _params())
def test_alerts_on_a_foreign_log(
    case: Case, corpus_log: Callable[[Case], Path], record_result: Callable[..., None]
) -> None:
    log_path = corpus_log(case)
    log = read_log(log_path)
    truth = truth_index(log, log_t0_ns(log))
    result = run_offline(log_path, NodeConfig())
    stick_slip = _of(result.records, "stick_slip")
    changes = _of(result.records, "formation_change")
    hidden = case.truth.get("formation_change")
    figures: dict[str, Any] = {"case": case.name, "part": case.part}
    if "stable" in case.name:
        assert stick_slip == []
    else:
        (episode,) = episodes(truth)
        period = truth.period_s
        (alert,) = stick_slip
        assert alert["t_raise_s"] <= episode.onset_s + period, (alert["t_raise_s"], episode)
        assert alert["t_clear_s"] is None
        figures.update(
            period_s=period, raise_delay_periods=(alert["t_raise_s"] - episode.onset_s) / period
        )
    if hidden is None:
        assert changes == []
    else:
        (change,) = changes
        bound = STABLE_DETECTION_S if "stable" in case.name else 2 * truth.period_s
        assert hidden["t"] < change["t_raise_s"] <= hidden["t"] + bound, change
        found = change["evidence"]["quantities"]["mu_change_pct"]
        assert found == pytest.approx((hidden["mu_scale"] - 1) * 100, abs=SIZE_POINTS)
        figures.update(
            change_delay_s=change["t_raise_s"] - hidden["t"],
            mu_change_pct=found,
            hidden_mu_change_pct=(hidden["mu_scale"] - 1) * 100,
        )
    record_result("alerts_corpus", **figures)
