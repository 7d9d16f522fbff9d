"""Dry friction between the string and the borehole wall over a depth interval."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from twin.errors import SimulationError
from twin.physics.base import EFFECTS, EffectBase, KernelSpec, Range, Ranges, State, above, at_least
from twin.physics.effects._along_string import DEPTH, interval_lengths_m, interval_problems


def node_friction_nm(peak_nm: Any, omega_rad_s: Any, w_reg: float) -> Any:
    """T_i = peak_i * tanh(w_i / w_reg), peak_i = mu N_i r_contact (class docstring); on
    arrays of nodes or on one node."""
    return peak_nm * np.tanh(omega_rad_s / w_reg)


@EFFECTS.register("borehole_friction")
@dataclass(frozen=True, slots=True)
class BoreholeFriction(EffectBase):
    """Regularized Coulomb friction of the string against the wall, spread over
    [depth_top_m, depth_bottom_m]:

    T_i = mu * N_i * r_contact_m * tanh(w_i / w_reg),   N_i = side_force_n_per_m * L_i

    with L_i the length of node i's share of the string inside the interval. Seed
    004_54ebcbd05eef0e09 Sect. 3.2: contact is neglected in vertical portions and acts in
    curved and horizontal ones, where the transverse friction force times the pipe radius
    gives the friction torque; seed 001_f77267d81116d73d Sect. 3 counts such friction along
    the collars in the resisting torque; tanh(v / v_t) is the regularized Coulomb law of seed
    003_9ed0fe971ef462ea Eq. (4-2).

    Only the product mu * side_force_n_per_m * r_contact_m is identifiable from torque data:
    take the side force per metre from the well path (e.g. a torque-and-drag survey) and the
    contact radius from the pipe, and fit mu.

    The simulator holds node torques over a step, so their slope must stay explicit-stable:
    mu * N_i * r_contact_m * dt / (J_i * w_reg) < 2 for every node (J_i its inertia).
    """

    mu: float = 0.25
    side_force_n_per_m: float = 50.0
    depth_top_m: float = 0.0
    depth_bottom_m: float = 10_000.0
    r_contact_m: float = 0.07
    w_reg: float = 0.5

    RANGES: ClassVar[Ranges] = {
        "mu": Range(0.0, 1.0, "steel on rock or casing", fit=(0.002, 1.0), log=True),
        # a 1e5 N/m side force is ten tonnes on every metre, beyond any dogleg
        "side_force_n_per_m": at_least(0.0, 1e5, source="N/m (from the well path)"),
        "depth_top_m": DEPTH,
        "depth_bottom_m": DEPTH,
        "r_contact_m": above(0.0, 0.5, source="pipe radius, m (diameters below 1 m)"),
        "w_reg": above(0.0, 100.0, source="regularisation speed, rad/s (seed 003 Eq. 4-2)"),
    }

    INVALID = (
        {"mu": -0.1},
        {"mu": 1.5},
        {"side_force_n_per_m": -1.0},
        {"depth_top_m": -10.0},
        {"depth_top_m": 3000.0, "depth_bottom_m": 2000.0},
        {"r_contact_m": 0.0},
        {"w_reg": 0.0},
    )

    def check(self) -> list[tuple[str, object, str]]:
        return interval_problems(self)

    def normal_forces_n(self, chain: Any) -> np.ndarray:
        """Wall normal force carried by every node of ``chain`` (N)."""
        lengths = interval_lengths_m(chain.node_depth_m, self.depth_top_m, self.depth_bottom_m)
        return self.side_force_n_per_m * lengths

    def bind(self, chain: Any) -> BoundBoreholeFriction:
        peak = self.mu * self.r_contact_m * self.normal_forces_n(chain)
        peak.setflags(write=False)
        return BoundBoreholeFriction(**self.params(), peak_nm=peak)

    def node_torques_nm(self, t_s: float, omega_rad_s: np.ndarray, z: State) -> np.ndarray:
        raise SimulationError(f"{self.name}: node torques need bind(chain) first")


@dataclass(frozen=True, slots=True)
class BoundBoreholeFriction(BoreholeFriction):
    """``BoreholeFriction`` prepared for one rig: the peak friction torque of every node."""

    peak_nm: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False, repr=False)

    def params(self) -> dict[str, Any]:
        """The parameters of the unbound effect (the rig-derived array is not one)."""
        return {k: getattr(self, k) for k in BoreholeFriction.param_names()}

    def node_torques_nm(self, t_s: float, omega_rad_s: np.ndarray, z: State) -> np.ndarray:
        if omega_rad_s.shape != self.peak_nm.shape:
            raise SimulationError(
                f"{self.name}: got {omega_rad_s.shape[0]} node speeds for a rig of "
                f"{self.peak_nm.size} nodes"
            )
        return node_friction_nm(self.peak_nm, omega_rad_s, self.w_reg)

    def kernel_spec(self) -> KernelSpec:
        """(w_reg, the peak torque of every node)."""
        return KernelSpec("borehole_friction", (self.w_reg, *self.peak_nm.tolist()))
