"""A change of formation under the bit: bit-rock torque scaled from a time and depth on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import (
    EFFECTS,
    BitContext,
    EffectBase,
    KernelSpec,
    Ranges,
    State,
    above,
    at_least,
)
from twin.physics.effects._along_string import DEPTH


def friction_scale(
    t_change_s: float,
    mu_scale: float,
    depth_m: float,
    transition_s: float,
    t_s: float,
    bit_depth_m: float,
) -> float:
    """1 + (mu_scale - 1) * smoothstep((t_s - t_change_s) / transition_s) once the bit is at
    or below ``depth_m`` and past ``t_change_s``, else 1 (class docstring)."""
    if bit_depth_m < depth_m or t_s < t_change_s:
        return 1.0
    x = 1.0 if transition_s == 0.0 else min(1.0, (t_s - t_change_s) / transition_s)
    return 1.0 + (mu_scale - 1.0) * x * x * (3.0 - 2.0 * x)


@EFFECTS.register("formation_change")
@dataclass(frozen=True, slots=True)
class FormationChange(EffectBase):
    """T_static and T_kinetic *= 1 + (mu_scale - 1) * r(t, d)

    r = smoothstep((t_now - t) / transition_s) once the bit is at or below depth_m, else 0
    (a step at t when transition_s = 0; smoothstep(x) = 3x^2 - 2x^3 on [0, 1]).

    Seed 004_54ebcbd05eef0e09 Sect. 4 drills Hackensack Siltstone for the first 40 s and
    Pierre Shale I afterwards (Table C2): the harder rock raises the torque and lowers the
    mean bit speed. A change in depth is triggered with t = 0 and depth_m at the boundary
    (the bit depth of the context); a change in time with depth_m = 0.
    """

    t: float = 40.0  # s, change time
    mu_scale: float = 1.5
    depth_m: float = 0.0
    transition_s: float = 0.5

    RANGES: ClassVar[Ranges] = {
        "t": at_least(0.0, source="change time, s", fit_window=True),
        # seed 004 Table C2's rocks differ in strength by a factor of a few
        "mu_scale": above(0.0, 100.0, source="seed 004 Table C2", fit=(0.2, 5.0), log=True),
        "depth_m": DEPTH,
        "transition_s": at_least(0.0, source="s"),
    }

    INVALID = ({"mu_scale": 0.0}, {"t": -1.0}, {"depth_m": -5.0}, {"transition_s": -0.1})

    def scale(self, ctx: BitContext) -> float:
        """Factor on the bit-rock torque in context ``ctx``."""
        return friction_scale(
            self.t, self.mu_scale, self.depth_m, self.transition_s, ctx.t_s, ctx.depth_m
        )

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float:
        return static_nm * self.scale(ctx)

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return kinetic_nm * self.scale(ctx)

    def kernel_spec(self) -> KernelSpec:
        return KernelSpec(
            "formation_change", (self.t, self.mu_scale, self.depth_m, self.transition_s)
        )
