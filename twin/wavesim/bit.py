"""Bit-rock laws and hidden effects of the wave-equation generator, written for it alone.

Every law gives the torque on the bit for a forward speed (rad/s) and a WOB (N): the static
(breakaway) level at rest and the kinetic level when turning. Nothing here is shared with
``twin.physics``; the formulas follow the seeds directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

NM_PER_KLBF_FT = 1355.8179483314004
RAD_S_PER_RPM = 2.0 * math.pi / 60.0


class BitCurve(Protocol):
    def static_nm(self, wob_n: float) -> float: ...

    def kinetic_nm(self, omega_rad_s: float, wob_n: float) -> float:
        """For omega_rad_s > 0."""
        ...


@dataclass(frozen=True)
class FieldCurve:
    """Seed 000_51bd42a042b0634d Eq. (5): TOB (klbf.ft) = r (a0 + a1 D) on D in [0, 3.5] rpm,
    r (a2 + a3 D) on (3.5, 8], r (a4 + a5 D + a6 D^2 + a7 D^3) on (8, 240], r = WOB / 244.2 kN;
    held at its 240 rpm value above the fit; the breakaway torque is the curve at rest."""

    wob_ref_n: float = 244.2e3
    scale: float = 1.0

    def _r(self, wob_n: float) -> float:
        return self.scale * wob_n / self.wob_ref_n * NM_PER_KLBF_FT

    def static_nm(self, wob_n: float) -> float:
        return self._r(wob_n) * 7.7

    def kinetic_nm(self, omega_rad_s: float, wob_n: float) -> float:
        d = min(omega_rad_s / RAD_S_PER_RPM, 240.0)
        if d <= 3.5:
            p = 7.7 + 0.63 * d
        elif d <= 8.0:
            p = 10.80 - 0.37 * d
        else:
            p = 8.39 + d * (-6.8e-2 + d * (4.5e-4 - 1.0e-6 * d))
        return self._r(wob_n) * p


@dataclass(frozen=True)
class TanhCurve:
    """Seed 000_51bd42a042b0634d Eq. (7): TOB = 1.36 b0 (tanh(b1 D) + b2 D / (1 + b3 D^2))
    kN·m at D rpm (b = 4.17 klbf.ft, 0.05, 0.92, 0.05 at 244.2 kN; the seed's 1.36 is
    klbf.ft to kN·m, taken exact), scaled with WOB; zero at rest, so nothing holds the bit
    there."""

    b0: float = 4.17
    b1: float = 0.05
    b2: float = 0.92
    b3: float = 0.05
    wob_ref_n: float = 244.2e3

    def static_nm(self, wob_n: float) -> float:
        return 0.0

    def kinetic_nm(self, omega_rad_s: float, wob_n: float) -> float:
        d = omega_rad_s / RAD_S_PER_RPM
        curve = math.tanh(self.b1 * d) + self.b2 * d / (1.0 + self.b3 * d * d)
        return NM_PER_KLBF_FT * self.b0 * curve * wob_n / self.wob_ref_n


@dataclass(frozen=True)
class WeakeningFriction:
    """Karnopp bit with exponentially decaying friction, seed 001_f77267d81116d73d Sect. 3.1:
    T = W R_b mu(w), mu = mu_c + (mu_s - mu_c) exp(-gamma |w|); the breakaway torque is
    W R_b mu_s. ``gamma_s_rad`` = 0 is Coulomb friction at mu_c."""

    radius_m: float
    mu_s: float = 0.8
    mu_c: float = 0.5
    gamma_s_rad: float = 0.9

    def static_nm(self, wob_n: float) -> float:
        return wob_n * self.radius_m * self.mu_s

    def kinetic_nm(self, omega_rad_s: float, wob_n: float) -> float:
        mu = self.mu_c + (self.mu_s - self.mu_c) * math.exp(-self.gamma_s_rad * omega_rad_s)
        return wob_n * self.radius_m * mu


@dataclass(frozen=True)
class Weakened:
    """A curve with extra friction that decays with speed: static + d W R_b and kinetic
    + d W R_b exp(-w / omega_s), the exponential decay of seed 001_f77267d81116d73d Sect. 3.1
    (mu_sb - mu_cb) exp(-gamma_b |w|) on top of the curve's own level."""

    curve: BitCurve
    delta_mu: float
    omega_s_rad_s: float
    radius_m: float

    def static_nm(self, wob_n: float) -> float:
        return self.curve.static_nm(wob_n) + self.delta_mu * wob_n * self.radius_m

    def kinetic_nm(self, omega_rad_s: float, wob_n: float) -> float:
        extra = self.delta_mu * wob_n * self.radius_m * math.exp(-omega_rad_s / self.omega_s_rad_s)
        return self.curve.kinetic_nm(omega_rad_s, wob_n) + extra


@dataclass(frozen=True)
class Formation:
    """The bit enters a rock that scales its torque by ``scale`` from ``t_s`` on over
    ``transition_s`` (linear), seed 004_54ebcbd05eef0e09 Sect. 4 (Hackensack Siltstone to
    Pierre Shale at 40 s, Table C2)."""

    t_s: float
    scale: float
    transition_s: float = 0.5

    def factor(self, t_s: float) -> float:
        if t_s <= self.t_s:
            return 1.0
        x = 1.0 if self.transition_s <= 0 else min(1.0, (t_s - self.t_s) / self.transition_s)
        return 1.0 + (self.scale - 1.0) * x


@dataclass(frozen=True)
class Lobes:
    """A lobed bottom hole: WOB = W_0 (1 + a sin(n phi_bit)), seed 002_09bf9b4a8236ce8f
    Eq. (26)-(28) (Yigit and Christoforou, n = 3 for a tricone bit)."""

    n: int
    a: float

    def wob_n(self, wob0_n: float, phi_rad: float) -> float:
        return wob0_n * (1.0 + self.a * math.sin(self.n * phi_rad))


@dataclass(frozen=True)
class WallFriction:
    """String-wall contact over [top_m, bottom_m]: a torque mu N r tanh(w / w_reg) per metre
    with N the side force per metre, seed 004_54ebcbd05eef0e09 Sect. 3.2 (contact in curved
    sections) with the regularized Coulomb law of seed 003_9ed0fe971ef462ea Eq. (4-2)."""

    torque_nm_per_m: float  # mu * N * r
    top_m: float
    bottom_m: float
    w_reg_rad_s: float = 0.5

    def torque_nm(self, lengths_m: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
        return self.torque_nm_per_m * lengths_m * np.tanh(omega_rad_s / self.w_reg_rad_s)


@dataclass(frozen=True)
class MudDrag:
    """Viscous drag of the mud over [top_m, bottom_m], the distributed damping beta of seed
    001_f77267d81116d73d Eq. (1) (torque beta w per metre, N·m·s/rad per m)."""

    beta_nms_per_m: float
    top_m: float = 0.0
    bottom_m: float = 1e5


@dataclass(frozen=True)
class Hidden:
    """The effects a generated log carries beyond its string and bit law."""

    formation: Formation | None = None
    lobes: Lobes | None = None
    wall: WallFriction | None = None
    mud: MudDrag | None = None

    def names(self) -> tuple[str, ...]:
        return tuple(k for k in ("formation", "lobes", "wall", "mud") if getattr(self, k))
