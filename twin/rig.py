"""Rig description (hardware) and its lumped torsional chain.

A geometry rig is cut into elements of about ``element_length`` along the whole string,
ignoring section boundaries: each element's compliance is the series sum of the pieces of
the sections it covers and its inertia their sum (seed 000_51bd42a042b0634d Eq. 3-4,
J = rho*L*Ip, K = G*Ip/L, Ip = pi/32*(Do^4 - Di^4)). Short sections (bit, MWD) therefore
never make a tiny, stiff element of their own, so any element length works. Each element's
inertia is lumped half on each end node; the top node also carries the top drive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import yaml

from replay.mcaplog import rig_record
from twin.config import load_yaml, parse_yaml
from twin.errors import ConfigError

# Dense modal damping and the matrix exponential grow as N^2-N^3: beyond this the model is
# far finer than any torsional effect needs (modes converge below 0.1 % at 50 m elements).
MAX_ELEMENTS = 1000
# Drill-string and bit diameters are below this (a 26 in hole is 0.66 m).
MAX_DIAMETER_M = 1.0


@dataclass(frozen=True)
class LumpedChain:
    """N inertias joined by N-1 torsional springs, top (index 0) to bit (index N-1), SI units."""

    name: str
    inertia_kg_m2: np.ndarray  # (N,)
    stiffness_nm_rad: np.ndarray  # (N-1,)
    damping_matrix_nms_rad: np.ndarray  # (N, N) internal damping, rows sum to zero
    ground_damping_nms_rad: np.ndarray  # (N,) viscous torque to ground per node
    node_depth_m: np.ndarray  # (N,) measured depth of each node
    bit_radius_m: float
    description: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for arr in (
            self.inertia_kg_m2,
            self.stiffness_nm_rad,
            self.damping_matrix_nms_rad,
            self.ground_damping_nms_rad,
            self.node_depth_m,
        ):
            arr.setflags(write=False)

    @property
    def n_nodes(self) -> int:
        return int(self.inertia_kg_m2.size)

    @property
    def n_elements(self) -> int:
        return int(self.stiffness_nm_rad.size)

    @property
    def bit_depth_m(self) -> float:
        return float(self.node_depth_m[-1])

    def stiffness_matrix(self) -> np.ndarray:
        return _stiffness_matrix(self.stiffness_nm_rad)

    def total_stiffness_nm_rad(self) -> float:
        """Stiffness of the whole string top to bit (springs in series)."""
        return float(1.0 / np.sum(1.0 / self.stiffness_nm_rad))

    def yaml_text(self) -> str:
        return yaml.safe_dump(self.description, sort_keys=False)


def polar_moment_m4(od_m: float, id_m: float) -> float:
    """Polar second moment of area of a tube, Ip = pi/32 (Do^4 - Di^4) (seed 000 Eq. 3-4)."""
    return math.pi / 32.0 * (od_m**4 - id_m**4)


def free_modes(inertia: np.ndarray, stiffness: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undamped modes of M q'' + K q = 0: angular frequencies (rad/s) and mass-normalized shapes."""
    w2, phi = scipy.linalg.eigh(stiffness, np.diag(inertia))
    return np.sqrt(np.clip(w2, 0.0, None)), phi


def modal_damping_matrix(inertia: np.ndarray, stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """C = M Phi diag(2 zeta w_j) Phi^T M: every flexible mode damped by ``ratio``.

    The rigid-body mode (w = 0) gets no damping, so C only resists relative motion
    (seed 000: damping ratios of the natural modes about 2.5 %).
    """
    omega, phi = free_modes(inertia, stiffness)
    m_phi = inertia[:, None] * phi
    c = m_phi @ np.diag(2.0 * ratio * omega) @ m_phi.T
    return 0.5 * (c + c.T)


def _geometry_chain(d: dict[str, Any], source: str) -> LumpedChain:
    mat = d["material"]
    rho = float(mat["density"])
    shear_modulus = float(mat["youngs_modulus"]) / (2.0 * (1.0 + float(mat["poisson_ratio"])))
    sections = d["string"]
    for i, s in enumerate(sections):
        for key in ("od", "id"):
            _check_diameter(source, f"string[{i}].{key}", s[key])
        if s["id"] >= s["od"]:
            raise ConfigError(source, f"string[{i}].id", s["id"], f"must be below od = {s['od']}")
    lengths = np.array([float(s["length"]) for s in sections])
    ip = np.array([polar_moment_m4(float(s["od"]), float(s["id"])) for s in sections])
    bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(bounds[-1])
    h = float(d["discretization"]["element_length"])
    n_el = max(1, round(total / h))
    if n_el > MAX_ELEMENTS:
        raise ConfigError(
            source,
            "discretization.element_length",
            h,
            f"gives {n_el} elements over {total:g} m; at most {MAX_ELEMENTS} are supported",
        )
    edges = np.linspace(0.0, total, n_el + 1)
    j_el = np.zeros(n_el)
    compliance = np.zeros(n_el)
    for e in range(n_el):
        lo = np.clip(bounds[:-1], edges[e], edges[e + 1])
        hi = np.clip(bounds[1:], edges[e], edges[e + 1])
        piece = hi - lo
        j_el[e] = np.sum(rho * piece * ip)
        compliance[e] = np.sum(piece / (shear_modulus * ip))
    inertia = np.zeros(n_el + 1)
    inertia[:-1] += 0.5 * j_el
    inertia[1:] += 0.5 * j_el
    inertia[0] += float(d["top_drive"]["inertia"])
    stiffness = 1.0 / compliance
    kmat = _stiffness_matrix(stiffness)
    ratio = float(d.get("damping", {}).get("modal_ratio", 0.0))
    cmat = modal_damping_matrix(inertia, kmat, ratio) if ratio > 0 else np.zeros_like(kmat)
    depth0 = float(d["bit"].get("depth", total)) - total
    return LumpedChain(
        name=d["name"],
        inertia_kg_m2=inertia,
        stiffness_nm_rad=stiffness,
        damping_matrix_nms_rad=cmat,
        ground_damping_nms_rad=np.zeros(n_el + 1),
        node_depth_m=depth0 + edges,
        bit_radius_m=0.5 * float(d["bit"]["diameter"]),
        description=d,
    )


def _stiffness_matrix(stiffness: np.ndarray) -> np.ndarray:
    n = stiffness.size + 1
    k = np.zeros((n, n))
    idx = np.arange(n - 1)
    k[idx, idx] += stiffness
    k[idx + 1, idx + 1] += stiffness
    k[idx, idx + 1] -= stiffness
    k[idx + 1, idx] -= stiffness
    return k


def _lumped_chain(d: dict[str, Any], source: str) -> LumpedChain:
    lump = d["lumped"]
    inertia = np.asarray(lump["inertias"], dtype=float)
    n = inertia.size
    stiffness = np.asarray(lump["stiffness"], dtype=float)
    damping = np.asarray(lump.get("damping", [0.0] * (n - 1)), dtype=float)
    ground = np.asarray(lump.get("ground_damping", [0.0] * n), dtype=float)
    for key, arr, want in (
        ("lumped.stiffness", stiffness, n - 1),
        ("lumped.damping", damping, n - 1),
        ("lumped.ground_damping", ground, n),
    ):
        if arr.size != want:
            raise ConfigError(source, key, arr.tolist(), f"needs {want} values for {n} inertias")
    cmat = _stiffness_matrix(damping)
    depth = float(d["bit"].get("depth", 0.0))
    return LumpedChain(
        name=d["name"],
        inertia_kg_m2=inertia,
        stiffness_nm_rad=stiffness,
        damping_matrix_nms_rad=cmat,
        ground_damping_nms_rad=ground,
        node_depth_m=np.linspace(0.0, depth, n),
        bit_radius_m=0.5 * float(d["bit"]["diameter"]),
        description=d,
    )


def _check_diameter(source: str, key: str, value: float) -> None:
    """Refuse a diameter of a metre or more: most likely one in millimetres or inches."""
    if value >= MAX_DIAMETER_M:
        raise ConfigError(
            source,
            key,
            value,
            f"must be below {MAX_DIAMETER_M:g} m (diameters are in metres: {value:g} mm "
            f"is {value * 1e-3:g} m, {value:g} in is {value * 0.0254:g} m)",
        )


def chain_from_dict(d: dict[str, Any], source: str) -> LumpedChain:
    """Build the lumped chain from an already validated rig description."""
    _check_diameter(source, "bit.diameter", d["bit"]["diameter"])
    return _lumped_chain(d, source) if "lumped" in d else _geometry_chain(d, source)


def load_rig(path: str | Path) -> LumpedChain:
    """Read, validate and lump a rig YAML file."""
    return chain_from_dict(load_yaml(path, "rig"), str(path))


def parse_rig(text: str, source: str = "<rig>") -> LumpedChain:
    return chain_from_dict(parse_yaml(text, "rig", source), source)


def rig_metadata(rig: str | Path) -> dict[str, str]:
    """The ``rig`` metadata record of a rig description (a path, or YAML text).

    The description is validated and lumped first, so a log never carries a rig the twin
    cannot build.
    """
    if isinstance(rig, Path):
        try:
            text = rig.read_text(encoding="utf-8")
        except OSError as err:
            raise ConfigError(str(rig), "rig", str(rig), f"cannot read: {err.strerror}") from err
        source = str(rig)
    else:
        text, source = rig, "<rig>"
    return rig_record(parse_rig(text, source).name, text)
