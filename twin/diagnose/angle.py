"""Effects locked to the bit angle, evaluated on the measured bit angle.

A lobed bottom hole (``bit_lobes``) modulates WOB with sin(n phi_bit). In a free run the
simulated bit angle drifts away from the real one by radians within seconds of stick-slip
(a bit-speed error of a few percent, integrated), so such a model would miss the phase of
the modulation however right its parameters were. When the log measures the bit speed, the
comparison therefore hands these effects the measured bit angle (the integral of the
measured bit speed, exact for encoder counts and box-averaged samples), in the way the
surface channels drive the top of the string. The effect's own parameters are unchanged
and are what a fitted model carries.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.diagnose.data import Series
from twin.physics.base import BitContext, EffectBase, KernelSpec, State
from twin.physics.model import Model

ANGLE_LOCKED = frozenset({"bit_lobes"})


@dataclass(frozen=True)
class MeasuredAngle(EffectBase):
    """``inner`` with the bit angle of its context taken from a measured series."""

    inner: Any = None
    t_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    phi_rad: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @property
    def name(self) -> str:  # type: ignore[override]
        return str(self.inner.name)

    @property
    def state_size(self) -> int:  # type: ignore[override]
        return int(self.inner.state_size)

    def params(self) -> dict[str, Any]:
        return dict(self.inner.params())

    def overrides(self, hook: str) -> bool:
        return bool(self.inner.overrides(hook))

    def kernel_spec(self) -> KernelSpec | None:
        spec = self.inner.kernel_spec()
        return None if spec is None else spec._replace(angle_series=(self.t_s, self.phi_rad))

    def _ctx(self, ctx: BitContext) -> BitContext:
        return ctx._replace(phi_rad=float(np.interp(ctx.t_s, self.t_s, self.phi_rad)))

    def wob_n(self, ctx: BitContext, z: State) -> float:
        return float(self.inner.wob_n(self._ctx(ctx), z))

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float:
        return float(self.inner.static_torque_nm(self._ctx(ctx), static_nm, z))

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return float(self.inner.kinetic_torque_nm(self._ctx(ctx), omega_rad_s, kinetic_nm, z))


def lock_to_measured_angle(model: Model, phi: Series | None) -> Model:
    """The model with every angle-locked effect reading the measured bit angle."""
    if phi is None or not any(e.name in ANGLE_LOCKED for e in model.effects):
        return model
    effects = tuple(
        MeasuredAngle(inner=e, t_s=phi.t_s, phi_rad=phi.y) if e.name in ANGLE_LOCKED else e
        for e in model.effects
    )
    return dataclasses.replace(model, effects=effects)
