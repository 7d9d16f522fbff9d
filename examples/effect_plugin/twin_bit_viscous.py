"""Viscous torque at the bit: an example effect plug-in for drill-twin."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from twin.physics.base import BitContext, EffectBase, Ranges, State, at_least


@dataclass(frozen=True, slots=True)
class BitViscous(EffectBase):
    """T_kinetic += c_b_nms_rad * w

    The viscous part of the bit torque, T = c_b w + T_fb, of the "stiction plus Coulomb
    friction" model in seed 001_f77267d81116d73d Sect. 3.1, c_b being "the damping viscous
    coefficient at the bit level" (N·m·s/rad). The static torque is unchanged.
    """

    name: ClassVar[str] = "bit_viscous"

    c_b_nms_rad: float = 50.0

    # the physical range of every parameter (and the diagnosis's search range, optional)
    RANGES: ClassVar[Ranges] = {
        "c_b_nms_rad": at_least(0.0, 1e5, source="seed 001 Sect. 3.1", fit=(1.0, 1e4), log=True)
    }
    INVALID = ({"c_b_nms_rad": -1.0}, {"c_b_nms_rad": 1e6})

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return kinetic_nm + self.c_b_nms_rad * omega_rad_s
