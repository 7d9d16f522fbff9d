"""The simulator's stepping loop compiled with numba: the scheme of ``twin.sim.simulator``
(exact linear part, exact hold and implicit slip at the bit), step for step.

Laws and effects stay Python dataclasses. A law or effect that has a compiled form says so
by its ``kernel_spec()`` (a form named here, and its parameters); the forms call the very
module-level formula functions that the classes' methods call, compiled here with
``register_jitable``, so each formula is written once; an effect's memory is an array of
the loop. A part without a compiled form (a plug-in, a law with memory) makes the run step
in Python, with a one-line notice.

The compiled loop is cached on disk (numba ``cache=True``) under a directory keyed by the
sources it compiles, so an edited formula is never served from a stale cache.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba.extending import register_jitable

import twin.physics
from twin.physics import base
from twin.physics.effects import (
    axial_coupling,
    bit_lobes,
    borehole_friction,
    formation_change,
    hysteresis,
    stribeck,
)
from twin.physics.laws import _dry_friction as dry
from twin.physics.laws import field_piecewise, simplified, tanh
from twin.sim import bitstep
from twin.sim.bitstep import clipped_slope, implicit_slip, probe_rad_s

LAW_FORMS = ("field_piecewise", "tanh", "dry", "simplified")
EFFECT_FORMS = ("stribeck", "formation_change", "bit_lobes", "axial_coupling", "hysteresis")
# the most memory an effect with a compiled form keeps (its state tuple's length)
EFFECT_STATE_SIZE = 2
NODE_FORMS = ("borehole_friction",)
# the hooks an effect runs at every step; one it overrides needs a compiled form
STEP_HOOKS = ("wob_n", "static_torque_nm", "kinetic_torque_nm", "node_torques_nm", "advance")

_FIELD, _TANH, _DRY, _SIMPLIFIED = range(4)
_STRIBECK, _FORMATION, _LOBES, _AXIAL, _HYSTERESIS = range(5)

_log = logging.getLogger(__name__)
_noticed: set[str] = set()

for _formula in (
    base.sign,
    field_piecewise.curve_klbf_ft,
    field_piecewise.static_nm,
    field_piecewise.kinetic_nm,
    tanh.tanh_rational,
    tanh.kinetic_nm,
    dry.shape_g,
    dry.cutting_nm,
    dry.static_nm,
    dry.kinetic_nm,
    simplified.kinetic_nm,
    stribeck.peak_nm,
    stribeck.excess_kinetic_nm,
    formation_change.friction_scale,
    bit_lobes.lobed_wob_n,
    axial_coupling.contact_ratio,
    axial_coupling.advance_contact,
    hysteresis.hysteretic_kinetic_nm,
    hysteresis.filtered_acceleration,
    borehole_friction.node_friction_nm,
    probe_rad_s,
    clipped_slope,
    implicit_slip,
):
    register_jitable(_formula)


def _compiled_sources() -> list[Path]:
    """The sources the compiled loop is built from: the physics package, the bit's step
    and this module."""
    physics = sorted(Path(twin.physics.__file__).parent.rglob("*.py"))
    return [*physics, Path(bitstep.__file__), Path(__file__)]


def _cache_dir() -> Path:
    """Where the compiled loop is cached: one directory per version of its sources and of
    numba (numba itself checks only the stamp of the file that holds the loop)."""
    digest = hashlib.sha256(numba.__version__.encode())
    for path in _compiled_sources():
        digest.update(path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "drill-twin" / "kernels" / digest.hexdigest()[:16]


@contextmanager
def _caching_in(path: Path) -> Iterator[None]:
    # numba picks a function's cache directory when it is decorated
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(path)
    try:
        yield
    finally:
        numba.config.CACHE_DIR = before


@dataclass(frozen=True)
class Program:
    """A model's law and effects as arrays for the compiled loop."""

    law_code: int
    law_p: np.ndarray
    eff_code: np.ndarray  # (n_effects,) bit effects in model order
    eff_p: np.ndarray  # (n_effects, n_params)
    eff_at: np.ndarray  # (n_effects,) each one's place among the model's effects
    eff_measured_angle: np.ndarray  # (n_effects,) 1 where it reads the measured bit angle
    angle_t_s: np.ndarray  # the measured bit angle's times (empty without one)
    angle_rad: np.ndarray  # and its values
    node_w_reg: np.ndarray  # (n_node_effects,)
    node_peak: np.ndarray  # (n_node_effects, n_nodes)


def program_for(stepper: Any) -> tuple[Program | None, str]:
    """The compiled program of a stepper's model, or None and the part that has no form."""
    spec = getattr(stepper.model.law, "kernel_spec", lambda: None)()
    law_name = stepper.model.law.name
    if stepper.model.law.state_size > 0 or spec is None or spec.name not in LAW_FORMS:
        return None, f"law {law_name}"
    bit: list[tuple[int, tuple[float, ...], int]] = []
    nodes: list[tuple[float, ...]] = []
    measured: list[bool] = []
    angle: tuple[np.ndarray, np.ndarray] | None = None
    for at, e in enumerate(stepper.effects):
        if e.state_size == 0 and not any(e.overrides(h) for h in STEP_HOOKS):
            continue  # acts through the linear string or the sensors only
        espec = e.kernel_spec()
        if espec is not None and espec.angle_series is not None:
            if angle is not None and angle is not espec.angle_series:
                return None, f"effect {e.name} (a second measured bit angle)"
            angle = espec.angle_series
        if espec is not None and espec.name in EFFECT_FORMS:
            bit.append((EFFECT_FORMS.index(espec.name), espec.params, at))
            measured.append(espec.angle_series is not None)
        elif espec is not None and espec.name in NODE_FORMS:
            nodes.append(espec.params)
        else:
            return None, f"effect {e.name}"
    width = max((len(p) for _, p, _ in bit), default=0)
    eff_p = np.zeros((len(bit), width))
    for row, (_, p, _) in enumerate(bit):
        eff_p[row, : len(p)] = p
    n = stepper.chain.n_nodes
    return (
        Program(
            law_code=LAW_FORMS.index(spec.name),
            law_p=np.asarray(spec.params, dtype=float),
            eff_code=np.asarray([c for c, _, _ in bit], dtype=np.int64),
            eff_p=eff_p,
            eff_at=np.asarray([at for _, _, at in bit], dtype=np.int64),
            eff_measured_angle=np.asarray(measured, dtype=np.int64),
            angle_t_s=np.asarray(angle[0] if angle else (), dtype=float),
            angle_rad=np.asarray(angle[1] if angle else (), dtype=float),
            node_w_reg=np.asarray([p[0] for p in nodes], dtype=float),
            node_peak=np.asarray([p[1:] for p in nodes], dtype=float).reshape(len(nodes), n),
        ),
        "",
    )


def notice_fallback(part: str) -> None:
    """One line, once per part and process: this part steps in Python."""
    if part not in _noticed:
        _noticed.add(part)
        _log.warning("notice: %s has no compiled form; the simulator steps in Python", part)


@register_jitable
def _law_static(code: int, p: np.ndarray, wob: float, radius: float) -> float:
    if code == _FIELD:
        return field_piecewise.static_nm(p[0], p[1], wob)
    if code == _DRY:
        return dry.static_nm(p[0], dry.cutting_nm(p[5], p[6], p[7], radius), wob, radius)
    return 0.0  # tanh and simplified vanish at rest: no stiction


@register_jitable
def _law_kinetic(
    code: int, p: np.ndarray, wob: float, radius: float, alpha: float, w: float
) -> float:
    if code == _FIELD:
        return field_piecewise.kinetic_nm(p[0], p[1], wob, w)
    if code == _TANH:
        return tanh.kinetic_nm(p[0], p[1], p[2], p[3], p[4], wob, w)
    if code == _DRY:
        g = dry.shape_g(int(p[2]), p[3], p[4], w, alpha)
        cut = dry.cutting_nm(p[5], p[6], p[7], radius)
        return dry.kinetic_nm(p[0], p[1], g, cut, p[8], wob, radius, w)
    return simplified.kinetic_nm(p[0], p[1], wob, radius, w)


@register_jitable
def _wob(
    codes: np.ndarray,
    ps: np.ndarray,
    zs: np.ndarray,
    measured: np.ndarray,
    wob: float,
    phi: float,
    phi_measured: float,
    omega: float,
) -> float:
    for i in range(codes.size):
        if codes[i] == _LOBES:
            phi_i = phi_measured if measured[i] else phi
            wob = bit_lobes.lobed_wob_n(ps[i, 0], ps[i, 1], ps[i, 2], wob, phi_i)
        elif codes[i] == _AXIAL:
            wob = wob * axial_coupling.contact_ratio(ps[i, 2], ps[i, 3], zs[i, 0], zs[i, 1], omega)
    return wob


@register_jitable
def _advance(
    codes: np.ndarray, ps: np.ndarray, zs: np.ndarray, w_new: float, alpha: float, dt: float
) -> None:
    """Every effect's memory after the step (in place)."""
    for i in range(codes.size):
        if codes[i] == _AXIAL:
            zs[i, 0], zs[i, 1] = axial_coupling.advance_contact(
                ps[i, 0], ps[i, 1], ps[i, 2], ps[i, 3], zs[i, 0], zs[i, 1], w_new, dt
            )
        elif codes[i] == _HYSTERESIS:
            zs[i, 0] = hysteresis.filtered_acceleration(ps[i, 2], zs[i, 0], alpha, dt)


@register_jitable
def _formation_scale(p: np.ndarray, t: float, depth: float) -> float:
    return formation_change.friction_scale(p[0], p[1], p[2], p[3], t, depth)


@register_jitable
def _static(
    law_code: int,
    law_p: np.ndarray,
    codes: np.ndarray,
    ps: np.ndarray,
    t: float,
    wob: float,
    depth: float,
    radius: float,
) -> float:
    ts = _law_static(law_code, law_p, wob, radius)
    for i in range(codes.size):
        if codes[i] == _STRIBECK:
            ts = ts + stribeck.peak_nm(ps[i, 0], wob, radius)
        elif codes[i] == _FORMATION:
            ts = ts * _formation_scale(ps[i], t, depth)
    return max(ts, 0.0)


@register_jitable
def _kinetic(
    law_code: int,
    law_p: np.ndarray,
    codes: np.ndarray,
    ps: np.ndarray,
    zs: np.ndarray,
    t: float,
    wob: float,
    depth: float,
    radius: float,
    omega: float,
    alpha: float,
    w: float,
) -> float:
    """Kinetic torque at ``w`` of a step that starts at bit speed ``omega``."""
    tk = _law_kinetic(law_code, law_p, wob, radius, alpha, w)
    for i in range(codes.size):
        if codes[i] == _STRIBECK:
            tk = tk + stribeck.excess_kinetic_nm(ps[i, 0], ps[i, 1], wob, radius, w)
        elif codes[i] == _FORMATION:
            tk = tk * _formation_scale(ps[i], t, depth)
        elif codes[i] == _HYSTERESIS:
            tk = hysteresis.hysteretic_kinetic_nm(
                ps[i, 0], ps[i, 1], ps[i, 2], zs[i, 0], omega, w, tk
            )
    return tk


def _loop(
    ad_t: np.ndarray,
    g_u0: np.ndarray,
    g_u1: np.ndarray,
    g_tob: np.ndarray,
    g_nodes_t: np.ndarray,
    node_index: np.ndarray,
    bit_index: int,
    b: float,
    band: float,
    dt: float,
    law_code: int,
    law_p: np.ndarray,
    codes: np.ndarray,
    ps: np.ndarray,
    zs: np.ndarray,
    measured: np.ndarray,
    angle_t_s: np.ndarray,
    angle_rad: np.ndarray,
    node_w_reg: np.ndarray,
    node_peak: np.ndarray,
    depth: float,
    radius: float,
    u: np.ndarray,
    wob_in: np.ndarray,
    record_every: int,
    x0: np.ndarray,
    omega: float,
    alpha: float,
    phi: float,
    stuck: bool,
    xs: np.ndarray,
    tob_rec: np.ndarray,
    wob_rec: np.ndarray,
    stick_rec: np.ndarray,
    phi_rec: np.ndarray,
) -> None:
    """``Stepper.step`` over every step (its docstrings give the scheme), recording every
    ``record_every``-th end state into the given arrays (row 0 is the caller's). ``ad_t``
    and ``g_nodes_t`` are the transposed step matrices."""
    n = x0.size
    x = x0.copy()
    xn = np.empty(n)
    n_nodes = node_index.size
    f = np.empty(n_nodes)
    n_steps = u.size - 1
    for k in range(n_steps):
        t = k * dt
        u0 = u[k]
        du = u[k + 1] - u0
        # column by column over the transposed matrix: the inner loop runs over contiguous
        # memory with no reduction, so it vectorizes
        xn[:] = 0.0
        for j in range(n):
            xj = x[j]
            for i in range(n):
                xn[i] += ad_t[j, i] * xj
        for i in range(n):
            xn[i] = xn[i] + g_u0[i] * u0 + g_u1[i] * du
        if node_w_reg.size > 0:
            for i in range(n_nodes):
                w_i = u0 if node_index[i] < 0 else x[node_index[i]]
                total = 0.0
                for e in range(node_w_reg.size):
                    total += borehole_friction.node_friction_nm(node_peak[e, i], w_i, node_w_reg[e])
                f[i] = total
            for j in range(n_nodes):
                fj = f[j]
                for i in range(n):
                    xn[i] += g_nodes_t[j, i] * fj
        phi_measured = np.interp(t, angle_t_s, angle_rad) if angle_t_s.size else phi
        wob = _wob(codes, ps, zs, measured, wob_in[k], phi, phi_measured, omega)
        t_static = _static(law_code, law_p, codes, ps, t, wob, depth, radius)
        w_free = xn[bit_index]
        t_hold = w_free / b
        if stuck and abs(t_hold) <= t_static:
            torque, w_new = t_hold, 0.0
        else:
            if stuck:  # breaking away: the hold torque gives the direction
                sgn = math.copysign(1.0, t_hold)
                w0 = sgn * band
            else:
                sgn = math.copysign(1.0, omega)
                w0 = omega
            t0 = _kinetic(law_code, law_p, codes, ps, zs, t, wob, depth, radius, omega, alpha, w0)
            h = probe_rad_s(w0)
            w1 = w0 + sgn * h
            t1 = _kinetic(law_code, law_p, codes, ps, zs, t, wob, depth, radius, omega, alpha, w1)
            slope = clipped_slope(t0, t1, sgn, h, b)
            torque, w_new = implicit_slip(w_free, b, t_hold, t_static, sgn, w0, t0, slope)
        for i in range(n):
            xn[i] += g_tob[i] * torque
        xn[bit_index] = w_new
        alpha = (w_new - omega) / dt
        _advance(codes, ps, zs, w_new, alpha, dt)
        phi = phi + 0.5 * (omega + w_new) * dt
        omega = w_new
        stuck = w_new == 0.0
        x, xn = xn, x
        if (k + 1) % record_every == 0:
            r = (k + 1) // record_every
            xs[r, :] = x
            tob_rec[r] = torque
            wob_rec[r] = wob
            stick_rec[r] = stuck
            phi_rec[r] = phi


with _caching_in(_cache_dir()):
    run_loop = numba.njit(cache=True)(_loop)


def _effect_memory(program: Program, start: Any) -> np.ndarray:
    """The bit effects' memory at the start, one row each (unused places zero)."""
    zs = np.zeros((program.eff_code.size, EFFECT_STATE_SIZE))
    for row, at in enumerate(program.eff_at):
        z = start.z_eff[at]
        zs[row, : len(z)] = z
    return zs


def run_program(
    stepper: Any,
    program: Program,
    u: np.ndarray,
    wob_n: np.ndarray,
    record_every: int,
    start: Any,
    records: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Step ``stepper`` from the state ``start`` over the inputs ``u``, ``wob_n`` (one per
    step boundary) into ``records`` (state, TOB, WOB, stick flag, bit angle; row 0 given)."""
    lin, disc = stepper.lin, stepper.disc
    g_nodes = disc.g_nodes if program.node_w_reg.size else np.zeros((lin.n_states, 0))
    run_loop(
        np.ascontiguousarray(disc.ad.T),
        disc.g_u0,
        disc.g_u1,
        disc.g_tob,
        np.ascontiguousarray(g_nodes.T),
        lin.node_index,
        lin.bit_index,
        stepper.bit_gain,
        stepper.stick_band_rad_s,
        stepper.dt_s,
        program.law_code,
        program.law_p,
        program.eff_code,
        program.eff_p,
        _effect_memory(program, start),
        program.eff_measured_angle,
        program.angle_t_s,
        program.angle_rad,
        program.node_w_reg,
        program.node_peak,
        float(stepper.chain.bit_depth_m),
        float(stepper.chain.bit_radius_m),
        np.ascontiguousarray(u, dtype=float),
        np.ascontiguousarray(wob_n, dtype=float),
        record_every,
        np.array(start.x, dtype=float),
        float(start.omega_bit_rad_s),
        float(start.alpha_rad_s2),
        float(start.phi_bit_rad),
        bool(start.stuck),
        *records,
    )
