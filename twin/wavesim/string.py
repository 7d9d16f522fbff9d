"""The string as the wave equation sees it: uniform sections cut into cells of one step's
travel, lumped inertias where a section is shorter than a cell, and its natural frequencies
by transfer matrices.

Read from a rig file's geometry with its own parser: nothing here goes through the lumped
chain of ``twin.rig``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.optimize import brentq

from twin.errors import WaveSimError


@dataclass(frozen=True)
class Section:
    """A uniform tube of the string (SI)."""

    name: str
    od_m: float
    id_m: float
    length_m: float

    @property
    def polar_moment_m4(self) -> float:
        return math.pi / 32.0 * (self.od_m**4 - self.id_m**4)


@dataclass(frozen=True)
class WaveString:
    """A string of uniform sections (top first) between a top drive and a bit.

    Torsional wave equation of seed 001_f77267d81116d73d Eq. (1),
    GJ Phi_xx - I Phi_tt - beta Phi_t = 0, per section, with I = rho J and G = E / (2 (1 + nu));
    its waves travel at c = sqrt(G / rho) and a section's impedance is Z = rho J c.
    ``damping_ratio`` is the damping ratio of the first flexible mode, given to a Kelvin-Voigt
    material damping (torque G J (Phi_x + eta Phi_xt)); it damps twist only, never the rigid
    rotation, and its ratio grows with the mode's frequency (zeta_n = eta omega_n / 2).
    A lab rig's shaft is a section too; its disc is ``bit_inertia_kg_m2`` and its bearings
    ``top_damping_nms`` and ``bit_damping_nms``.
    """

    name: str
    density_kg_m3: float
    shear_modulus_pa: float
    top_inertia_kg_m2: float
    sections: tuple[Section, ...]
    bit_radius_m: float
    damping_ratio: float = 0.0
    bit_inertia_kg_m2: float = 0.0  # a bit or disc beyond the string's own sections
    top_damping_nms: float = 0.0  # viscous torque to ground at the top drive (bearings)
    bit_damping_nms: float = 0.0  # and at the bit

    @property
    def wave_speed_m_s(self) -> float:
        return math.sqrt(self.shear_modulus_pa / self.density_kg_m3)

    @property
    def length_m(self) -> float:
        return sum(s.length_m for s in self.sections)

    def impedance_nms(self, section: Section) -> float:
        """Z = rho J c (N·m·s/rad): the torque a wave of 1 rad/s carries."""
        return self.density_kg_m3 * section.polar_moment_m4 * self.wave_speed_m_s

    def inertia_per_m(self, section: Section) -> float:
        return self.density_kg_m3 * section.polar_moment_m4

    def grid(self, dt_s: float) -> Grid:
        """Cells of one step's travel (c dt); every section boundary moved to the nearest
        node; a section that rounds to no cell becomes an inertia at its node."""
        cell_m = self.wave_speed_m_s * dt_s
        bounds = np.concatenate([[0.0], np.cumsum([s.length_m for s in self.sections])])
        nodes = np.rint(bounds / cell_m).astype(int)
        n_cells = int(nodes[-1])
        if n_cells < 2:
            raise WaveSimError(
                f"{self.name}: a step of {dt_s:g} s makes cells of {cell_m:.3g} m, fewer than "
                f"two along the {self.length_m:g} m string: take a shorter step"
            )
        impedance = np.empty(n_cells)
        inertia = np.zeros(n_cells + 1)
        inertia[0] = self.top_inertia_kg_m2
        inertia[-1] = self.bit_inertia_kg_m2
        for s, a, b in zip(self.sections, nodes[:-1], nodes[1:], strict=True):
            if b > a:
                impedance[a:b] = self.impedance_nms(s)
            else:
                inertia[a] += self.inertia_per_m(s) * s.length_m
        return Grid(dt_s=dt_s, cell_m=cell_m, impedance_nms=impedance, inertia_kg_m2=inertia)

    def frequencies_hz(
        self, count: int = 5, top: str = "free", f_max_hz: float = 50.0
    ) -> np.ndarray:
        """The lowest ``count`` undamped natural frequencies above 0 Hz, exact for the wave
        equation (transfer matrices of each section; the top drive and the short sections
        as point inertias; the bit end free). ``top``: ``free`` (the top drive's inertia
        alone) or ``fixed`` (an ideal speed source)."""
        if top not in ("free", "fixed"):
            raise WaveSimError(f"top must be free or fixed, got {top!r}")
        c = self.wave_speed_m_s
        parts = [(self.impedance_nms(s), s.length_m / c) for s in self.sections]

        def end_torque(omega: np.ndarray) -> np.ndarray:
            if top == "free":
                theta, torque = np.ones_like(omega), omega**2 * self.top_inertia_kg_m2
            else:
                theta, torque = np.zeros_like(omega), np.ones_like(omega)
            for z, tau in parts:
                ck, sk = np.cos(omega * tau), np.sin(omega * tau)
                theta, torque = (
                    theta * ck - torque * sk / (z * omega),
                    z * omega * theta * sk + torque * ck,
                )
            return torque + omega**2 * self.bit_inertia_kg_m2 * theta

        def scalar(omega: float) -> float:
            return float(end_torque(np.array([omega]))[0])

        # the end torque is an entire function of omega: its roots are bracketed by sign
        # changes on a grid finer than half the spacing of the modes
        grid = np.linspace(1e-4, 2 * math.pi * f_max_hz, 20_000)
        values = end_torque(grid)
        found: list[float] = []
        for i in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[:count]:
            found.append(brentq(scalar, grid[i], grid[i + 1], xtol=1e-12))
        return np.array(found) / (2 * math.pi)


@dataclass(frozen=True)
class Grid:
    """The string cut into cells; node j lies between cell j-1 and cell j (node 0 the top
    drive, the last node the bit)."""

    dt_s: float
    cell_m: float
    impedance_nms: np.ndarray  # per cell
    inertia_kg_m2: np.ndarray  # per node: the top drive, short sections collapsed onto nodes

    @property
    def n_nodes(self) -> int:
        return self.inertia_kg_m2.size

    @property
    def node_depth_m(self) -> np.ndarray:
        return np.arange(self.n_nodes) * self.cell_m

    def node_lengths_m(self, top_m: float, bottom_m: float) -> np.ndarray:
        """Length of string inside [top_m, bottom_m] that each node stands for (half of each
        adjacent cell)."""
        edges = np.clip(np.arange(self.n_nodes + 1) * self.cell_m - self.cell_m / 2, 0.0, None)
        edges[-1] = self.node_depth_m[-1]
        lo = np.clip(edges[:-1], top_m, bottom_m)
        hi = np.clip(edges[1:], top_m, bottom_m)
        return hi - lo


def _number(d: dict[str, Any], key: str, source: str, where: str) -> float:
    raw = d.get(key)
    try:
        # YAML 1.1 reads 220.0e9 (no sign in the exponent) as a string
        value = (
            float(raw)
            if isinstance(raw, int | float | str) and not isinstance(raw, bool)
            else math.nan
        )
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise WaveSimError(f"{source}: {where}.{key} must be a finite number, got {raw!r}")
    if value < 0 or (value == 0 and key != "id"):
        raise WaveSimError(f"{source}: {where}.{key} must be positive, got {value!r}")
    return float(value)


def wave_string_from_dict(
    d: dict[str, Any], source: str, damping_ratio: float | None = None
) -> WaveString:
    """A string from a rig description's geometry (``material``, ``top_drive``, ``string``,
    ``bit``; optional ``bit.inertia``, ``top_drive.damping`` and ``bit.damping`` for a lab
    rig's disc and bearings); lumped rigs have no geometry for the wave equation and are
    refused."""
    if not isinstance(d, dict) or "string" not in d:
        raise WaveSimError(
            f"{source}: the wave-equation generator needs a rig with geometry (material, "
            "top_drive, string), not a lumped chain"
        )
    for key in ("material", "top_drive", "bit"):
        if not isinstance(d.get(key), dict):
            raise WaveSimError(f"{source}: {key} missing or not a mapping")
    material = d["material"]
    density = _number(material, "density", source, "material")
    young = _number(material, "youngs_modulus", source, "material")
    poisson = material.get("poisson_ratio")
    if not isinstance(poisson, int | float) or isinstance(poisson, bool) or not -1 < poisson < 0.5:
        raise WaveSimError(
            f"{source}: material.poisson_ratio must lie in (-1, 0.5), got {poisson!r}"
        )
    sections = []
    for i, s in enumerate(d["string"]):
        where = f"string[{i}]"
        od, idm = _number(s, "od", source, where), _number(s, "id", source, where)
        if not idm < od:
            raise WaveSimError(f"{source}: {where}: id {idm!r} m must be below od {od!r} m")
        sections.append(
            Section(str(s.get("name", where)), od, idm, _number(s, "length", source, where))
        )
    ratio = damping_ratio
    if ratio is None:
        ratio = float((d.get("damping") or {}).get("modal_ratio", 0.0))

    def optional(part: str, key: str) -> float:
        return _number(d[part], key, source, part) if key in d[part] else 0.0

    return WaveString(
        name=str(d.get("name", source)),
        density_kg_m3=density,
        shear_modulus_pa=young / (2.0 * (1.0 + poisson)),
        top_inertia_kg_m2=_number(d["top_drive"], "inertia", source, "top_drive"),
        sections=tuple(sections),
        bit_radius_m=_number(d["bit"], "diameter", source, "bit") / 2.0,
        damping_ratio=ratio,
        bit_inertia_kg_m2=optional("bit", "inertia"),
        top_damping_nms=optional("top_drive", "damping"),
        bit_damping_nms=optional("bit", "damping"),
    )


def load_wave_string(path: str | Path, damping_ratio: float | None = None) -> WaveString:
    try:
        d = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise WaveSimError(f"{path}: cannot read the rig: {err}") from err
    return wave_string_from_dict(d, str(path), damping_ratio)
