"""Finite-gain PI speed loop of the top drive."""

from __future__ import annotations

from dataclasses import dataclass

from twin.physics.base import EFFECTS, EffectBase, non_negative, positive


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

    INVALID = ({"kp": 0.0}, {"kp": -100.0}, {"ki": -1.0})

    def check(self) -> list[tuple[str, object, str]]:
        return positive(self, "kp") + non_negative(self, "ki")

    def top_drive_pi(self) -> tuple[float, float]:
        return self.kp, self.ki
