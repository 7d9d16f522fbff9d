"""Viscous drag of the drilling mud on the rotating string."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from twin.physics.base import EFFECTS, EffectBase, Ranges, above
from twin.physics.effects._along_string import DEPTH, interval_lengths_m, interval_problems


@EFFECTS.register("mud_damping")
@dataclass(frozen=True, slots=True)
class MudDamping(EffectBase):
    """Linear viscous torque to ground along [depth_top_m, depth_bottom_m]:

    T_i = c_i * w_i,   c_i = c_per_m * L_i

    with L_i the length of node i's share of the string inside the interval, folded into
    the exact linear part of the string. Seed 004_54ebcbd05eef0e09 Sect. 3.2 models the
    torsional drag of the mud as viscous damping from the contact of the string surface
    with the fluid; it is the distributed damping beta of the wave equation of seed
    001_f77267d81116d73d Eq. (1). The default c_per_m (N·m·s/rad per metre) is laminar
    Couette flow, c = 4 pi mu r_p^2 r_h^2 / (r_h^2 - r_p^2), for the equivalent mud
    viscosity mu_e = 30 mPa·s of seed 004 Table C1, a 0.140 m pipe in a 0.216 m hole.
    """

    c_per_m: float = 3.2e-3
    depth_top_m: float = 0.0
    depth_bottom_m: float = 10_000.0

    RANGES: ClassVar[Ranges] = {
        # Couette flow of a 1 Pa·s mud (thirty times seed 004's 30 mPa·s) in a tight annulus
        # stays well below 10 N·m·s/rad per metre
        "c_per_m": above(
            0.0, 10.0, source="N·m·s/rad per m (seed 004 Table C1)", fit=(3.2e-5, 3.2e-1), log=True
        ),
        "depth_top_m": DEPTH,
        "depth_bottom_m": DEPTH,
    }

    INVALID = (
        {"c_per_m": 0.0},
        {"c_per_m": -1e-3},
        {"depth_top_m": -1.0},
        {"depth_top_m": 500.0, "depth_bottom_m": 500.0},
    )

    def check(self) -> list[tuple[str, object, str]]:
        return interval_problems(self)

    def ground_damping_nms_rad(self, chain: Any) -> np.ndarray:
        lengths = interval_lengths_m(chain.node_depth_m, self.depth_top_m, self.depth_bottom_m)
        return self.c_per_m * lengths
