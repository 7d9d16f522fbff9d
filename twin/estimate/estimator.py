"""The estimator as the service and the offline runner use it: filter, smoother and
counters around one pure filter state, fed one decoded message at a time."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from replay.codec import Message
from twin.estimate.config import FilterConfig
from twin.estimate.filter import Filter, FilterState, Running, Waiting
from twin.estimate.output import BitEstimate, Outputs
from twin.estimate.process import ProcessModel, coarse_chain
from twin.estimate.smoother import FixedLagSmoother, SmoothedEstimate, Smoother
from twin.frozen import evolve
from twin.gaps import Gap, kept
from twin.physics.model import Model
from twin.rig import LumpedChain

SMOOTHER_LAG_TRAVEL_TIMES = 1.5


@dataclass(frozen=True)
class Step:
    """What one message produced."""

    estimates: tuple[BitEstimate, ...]
    smoothed: tuple[SmoothedEstimate, ...]
    events: tuple[str, ...]
    gaps: tuple[Gap, ...] = ()


def build_filter(chain: LumpedChain, model: Model, config: FilterConfig) -> Filter:
    coarse = coarse_chain(chain, config.element_length_m)
    lumped = coarse.n_elements < chain.n_elements
    return Filter(ProcessModel(coarse, model, config.dt_s), config, lumped)


class Estimator:
    """Filter + fixed-lag smoother for one rig; the model can be swapped while running."""

    def __init__(
        self,
        chain: LumpedChain,
        model: Model,
        config: FilterConfig,
        smoother: Callable[[int, int], Smoother] = FixedLagSmoother,
    ) -> None:
        """``smoother(lag_steps, bit_index)`` makes the smoother of a new chain of steps
        (the service's runs in a process of its own)."""
        self.chain = chain
        self.config = config
        self._make_smoother = smoother
        self.filter = build_filter(chain, model, config)
        self.state: FilterState = self.filter.initial_state()
        self.smoother = self._smoother()
        self._resets_before = 0  # of the smoothers replaced
        self.counters: Counter[str] = Counter()
        self.last: BitEstimate | None = None
        self.gaps: tuple[Gap, ...] = ()  # the most recent restarts after a gap

    @property
    def model(self) -> Model:
        return self.filter.process.model

    def _smoother(self) -> Smoother:
        lag_s = SMOOTHER_LAG_TRAVEL_TIMES * self.filter.travel_s
        lag = math.ceil(lag_s / self.config.dt_s) if math.isfinite(lag_s) else 1
        return self._make_smoother(lag, self.filter.ib)

    @property
    def smoother_lag_s(self) -> float:
        return self.smoother.lag * self.config.dt_s

    def push(self, msg: Message) -> Step:
        self.state, out = self.filter.step(self.state, msg)
        return self._after(out)

    def finish(self) -> Step:
        self.state, out = self.filter.flush(self.state)
        step = self._after(out)
        flushed = tuple(self.smoother.flush())
        self._count_resets()
        return Step(step.estimates, step.smoothed + flushed, step.events, step.gaps)

    def _count_resets(self) -> None:
        resets = self._resets_before + self.smoother.resets
        if resets:
            self.counters["smoother_resets"] = resets

    def _replace_smoother(self) -> None:
        old = self.smoother
        self.smoother = self._smoother()
        if self.smoother is not old:  # a factory may serve every chain from one smoother
            self._resets_before += old.resets

    def _after(self, out: Outputs) -> Step:
        for e in out.events:
            self.counters[e.split(":")[0]] += 1
        for g in out.gaps:
            self.counters["gaps"] += 1
            self.gaps = kept(self.gaps, g)
        if out.estimates:
            self.last = out.estimates[-1]
            self.counters["estimates"] += len(out.estimates)
        smoothed = tuple(self.smoother.push(out.records))
        self._count_resets()
        return Step(out.estimates, smoothed, out.events, out.gaps)

    def describe(self, gap: Gap) -> str:
        """One line for a gap, its times from the filter's start."""
        return gap.describe(self.state.t0_ns or 0)

    def gap_spans(self) -> list[dict[str, float]]:
        """The recent gaps, times in s from the filter's start."""
        return [g.to_dict(self.state.t0_ns or 0) for g in self.gaps]

    def reload(self, model: Model) -> bool:
        """Swap the model keeping the string state and covariance when the state layout
        stays the same (same top boundary); otherwise start over. True when kept."""
        new = build_filter(self.chain, model, self.config)
        old = self.filter
        self.filter = new
        self.counters["model_reloads"] += 1
        s = self.state
        if not isinstance(s, Running) or new.n != old.n:
            self.state = Waiting(t0_ns=s.t0_ns)
            self._replace_smoother()
            return False
        rest = new.process.stepper.rest_state()
        z_eff = list(rest.z_eff)
        z_eff[-1] = s.ekf.aux.z_eff[-1]
        aux = s.ekf.aux._replace(z_law=rest.z_law, z_eff=tuple(z_eff))
        self.state = evolve(s, ekf=evolve(s.ekf, aux=aux))
        return True
