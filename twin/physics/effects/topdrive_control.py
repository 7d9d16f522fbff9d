"""Finite-gain PI speed loop of the top drive."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import EFFECTS, EffectBase, Ranges, above, at_least


@EFFECTS.register("topdrive_control")
@dataclass(frozen=True, slots=True)
class TopdriveControl(EffectBase):
    """The top drive as its inertia J_T driven by a PI speed controller instead of an ideal
    speed source (used with ``top_boundary: setpoint``):

    J_T w_0' = T_m - T_string,   T_m = kp (w_ref - w_0) + ki * integral(w_ref - w_0) dt

    Seed 001_f77267d81116d73d Eq. (5) (Theta = kappa_p (w_0 - Omega_0) + kappa_i (phi_0 -
    Omega_0 t) on the top-drive inertia) and seed 003_9ed0fe971ef462ea Eq. (2-1)/(4-12) (the
    rig's motor voltage V = kappa_p (w_ref - w) + kappa_i integral(w_ref - w)). J_T is the
    rig's top-node inertia. A kp (N·m·s/rad) far above the torsional impedance of the pipe
    (Ip sqrt(G rho), about 465 N·m·s/rad for the 5 1/2" pipe of seed 000) makes a stiff
    loop that reflects torsional waves like a speed source; kp near it absorbs them (soft
    torque).
    """

    kp: float = 5000.0
    ki: float = 500.0

    RANGES: ClassVar[Ranges] = {
        # a hundred times the pipe's torsional impedance (465 N·m·s/rad, seed 000) is an
        # ideal speed source already
        "kp": above(0.0, 1e7, source="N·m·s/rad (seed 001 Eq. 5)", fit=(1.0, 1e5), log=True),
        "ki": at_least(0.0, 1e6, source="N·m/rad (seed 001 Eq. 5)", fit=(0.1, 1e4), log=True),
    }

    INVALID = ({"kp": 0.0}, {"kp": -100.0}, {"ki": -1.0})

    def top_drive_pi(self) -> tuple[float, float]:
        return self.kp, self.ki
