"""Protocols, contexts and the registries of bit-rock laws and effects.

Conventions (SI inside): speeds in rad/s, torques in N·m, forces in N, time in s.
Torque on bit (TOB) is positive when it resists positive (clockwise from above) rotation;
every kinetic torque is odd in the bit speed. A law's *static* torque is the largest torque
the rock can hold with the bit at rest (breakaway); the simulator holds stick exactly while
the string's torque stays below it.

Laws and effects are small frozen dataclasses; their parameters have physical defaults so
``Law()`` is a valid instance. Each class states every parameter's physical range once, in
its ``RANGES`` table (with the diagnosis's search range where it fits it), and
``__post_init__`` rejects a value outside it naming the range; ``check()`` adds the rules
between parameters.
Memory (a Dahl friction state, an axial position) never lives in the object: it is an explicit
tuple ``z`` of floats threaded through ``advance``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from twin.errors import ParameterError
from twin.registry import Registry

State = tuple[float, ...]


class BitContext(NamedTuple):
    """What the bit sees at the start of a step (a named tuple: the simulator builds
    several a step, and a tuple is built in a tenth of a frozen dataclass's time)."""

    t_s: float
    omega_rad_s: float  # bit speed
    alpha_rad_s2: float  # bit acceleration over the previous step
    wob_n: float  # weight on bit after WOB effects
    phi_rad: float  # bit angle since start
    depth_m: float  # bit depth
    radius_m: float  # bit radius


@runtime_checkable
class BitRockLaw(Protocol):
    """Torque on bit as a function of bit speed (and WOB, acceleration, memory)."""

    name: ClassVar[str]
    state_size: ClassVar[int]
    stick_band_rad_s: float

    def static_torque_nm(self, ctx: BitContext, z: State) -> float:
        """Breakaway torque (>= 0) the rock holds with the bit at rest."""
        ...

    def kinetic_torque_nm(self, ctx: BitContext, omega_rad_s: float, z: State) -> float:
        """Torque while the bit turns at ``omega_rad_s`` (odd in omega)."""
        ...

    def initial_state(self) -> State: ...

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        """Memory after a step of ``dt_s`` that ended at ``omega_new_rad_s``."""
        ...


@runtime_checkable
class Effect(Protocol):
    """A self-contained physical addition to the base model, with a few fittable parameters.

    An effect overrides only the hooks it needs; ``EffectBase`` gives identity defaults and
    the simulator calls only the hooks an effect overrides.
    """

    name: ClassVar[str]
    state_size: ClassVar[int]

    def wob_n(self, ctx: BitContext, z: State) -> float:
        """Weight on bit seen by the bit-rock law (ctx.wob_n is the value before this effect)."""
        ...

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float: ...

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float: ...

    def node_torques_nm(self, t_s: float, omega_rad_s: np.ndarray, z: State) -> np.ndarray:
        """Resisting torque on every node (positive resists positive rotation)."""
        ...

    def bind(self, chain: Any) -> Effect:
        """Return the effect prepared for a rig (node weights etc.); default: itself."""
        ...

    def initial_state(self) -> State: ...

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State: ...


LAWS: Registry[Any] = Registry("bit-rock law", entry_point_group="twin.laws")
EFFECTS: Registry[Any] = Registry("effect", entry_point_group="twin.effects")


def sign(x: float) -> float:
    return math.copysign(1.0, x) if x != 0.0 else 0.0


class KernelSpec(NamedTuple):
    """How the compiled simulator (``twin.sim.kernel``) evaluates a law or an effect: the
    name of its compiled form there and the parameters in that form's order. The compiled
    form calls the same module-level formula functions as the class's own methods."""

    name: str
    params: tuple[float, ...]
    # a measured bit angle (t_s, phi_rad) the form reads instead of the simulated one
    angle_series: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class Range:
    """The physical range of one parameter, its source, and where the diagnosis searches it.

    ``lo``/``hi`` may be infinite; an open end excludes the bound itself. ``fit`` is the
    diagnosis's search range (inside the physical one), ``log`` whether it searches on a log
    scale, ``fit_window`` that the search spans the analysed window's time (a change time).
    """

    lo: float
    hi: float
    source: str = "physical limit"
    lo_open: bool = False
    hi_open: bool = False
    fit: tuple[float, float] | None = None
    log: bool = False
    fit_window: bool = False

    def __post_init__(self) -> None:
        if self.fit is not None and not all(self.contains(v) for v in self.fit):
            raise ParameterError(f"search range {self.fit} is outside {self.text()}")

    def contains(self, value: float) -> bool:
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def text(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        return f"{left}{self.lo:g} .. {self.hi:g}{right}"


def above(lo: float, hi: float = math.inf, **kw: Any) -> Range:
    """``lo < value <= hi``: a scale, rate or stiffness that must be positive."""
    return Range(lo, hi, lo_open=True, hi_open=math.isinf(hi), **kw)


def at_least(lo: float, hi: float = math.inf, **kw: Any) -> Range:
    """``lo <= value <= hi``."""
    return Range(lo, hi, hi_open=math.isinf(hi), **kw)


# A friction coefficient of rock on steel or PDC cutters: 0.1 .. 1 in seed 002's tables and
# seed 004 Table C2; 2 leaves room for a fitted apparent coefficient.
MU = "friction coefficient, 0 .. 2 (seed 002 Tables 3.14-3.15, seed 004 Table C2)"
# The Karnopp stick band D_v: a speed below it counts as rest (seed 001); a band above
# 1 rad/s (10 rpm) would call a slipping bit stuck.
BAND = Range(0.0, 1.0, "Karnopp band D_v, rad/s (seed 001)", lo_open=True)


Ranges = Mapping[str, Range]


class ParamsMixin:
    """Parameter plumbing shared by laws and effects.

    Subclasses set ``RANGES`` (parameter name -> ``Range``), ``INVALID``: parameter sets that
    must be refused (used by the contract tests), and may implement ``check()`` returning a
    list of (name, value, reason) for rules between parameters.
    """

    RANGES: ClassVar[Ranges] = {}
    INVALID: ClassVar[tuple[dict[str, float], ...]] = ()

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, field.name)
            if isinstance(value, float | int) and not math.isfinite(value):
                raise ParameterError(
                    f"{self.name}: parameter {field.name} = {value!r} is not finite"  # type: ignore[attr-defined]
                )
        for pname, rng in self.RANGES.items():
            value = getattr(self, pname)
            if not rng.contains(value):
                raise ParameterError(
                    f"{self.name}.{pname} = {value:g} is outside {rng.text()} ({rng.source})"  # type: ignore[attr-defined]
                )
        for pname, value, reason in self.check():
            raise ParameterError(f"{self.name}: parameter {pname} = {value!r} {reason}")  # type: ignore[attr-defined]

    def check(self) -> list[tuple[str, object, str]]:
        return []

    def params(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def param_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> Any:
        names = cls.param_names()
        unknown = sorted(set(params) - set(names))
        if unknown:
            close = {u: difflib.get_close_matches(u, names, n=1, cutoff=0.5) for u in unknown}
            hints = [f"{u} (did you mean {c[0]}?)" if c else u for u, c in close.items()]
            raise ParameterError(
                f"{cls.name}: unknown parameter(s) {', '.join(hints)}; "  # type: ignore[attr-defined]
                f"it takes {', '.join(names) or 'none'}"
            )
        return cls(**params)


class LawBase(ParamsMixin):
    """Defaults for memoryless laws."""

    state_size: ClassVar[int] = 0
    # True when static and kinetic torque (with the memory scaled alike) are proportional to
    # WOB; False when part of the torque (cutting, viscous) does not scale with it.
    WOB_SCALED: ClassVar[bool] = True
    stick_band_rad_s: float = 1e-4

    def initial_state(self) -> State:
        return ()

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        return z

    def kernel_spec(self) -> KernelSpec | None:
        """The compiled form of this law, or None: the simulator then steps in Python."""
        return None


class EffectBase(ParamsMixin):
    """Identity defaults for every effect hook."""

    state_size: ClassVar[int] = 0

    def wob_n(self, ctx: BitContext, z: State) -> float:
        return ctx.wob_n

    def static_torque_nm(self, ctx: BitContext, static_nm: float, z: State) -> float:
        return static_nm

    def kinetic_torque_nm(
        self, ctx: BitContext, omega_rad_s: float, kinetic_nm: float, z: State
    ) -> float:
        return kinetic_nm

    def node_torques_nm(self, t_s: float, omega_rad_s: np.ndarray, z: State) -> np.ndarray:
        return np.zeros_like(omega_rad_s)

    def ground_damping_nms_rad(self, chain: Any) -> np.ndarray | None:
        """Linear viscous torque to ground per node, folded into the exact linear part."""
        return None

    def top_drive_pi(self) -> tuple[float, float] | None:
        """(kp N·m·s/rad, ki N·m/rad) of a finite-gain PI speed loop on the top-drive inertia."""
        return None

    def sensor_transform(
        self, t_s: np.ndarray, channels: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        """What a downhole sensor reports of the true downhole channels (same keys)."""
        return channels

    def bind(self, chain: Any) -> Any:
        return self

    def initial_state(self) -> State:
        return ()

    def advance(self, ctx: BitContext, omega_new_rad_s: float, z: State, dt_s: float) -> State:
        return z

    def kernel_spec(self) -> KernelSpec | None:
        """The compiled form of this effect's per-step hooks (``wob_n``, the bit torques,
        ``node_torques_nm``), or None: the simulator then steps in Python."""
        return None

    def overrides(self, hook: str) -> bool:
        """Whether this effect changes ``hook`` (so the simulator can skip identity calls)."""
        return getattr(type(self), hook) is not getattr(EffectBase, hook)


def karnopp_torque_nm(
    law: BitRockLaw, ctx: BitContext, applied_nm: float, z: State | None = None
) -> float:
    """Karnopp form of a law: inside the stick band the rock holds the applied torque up to
    the static torque; outside it the kinetic torque acts (seed 001, Karnopp stick band)."""
    z = law.initial_state() if z is None else z
    if abs(ctx.omega_rad_s) < law.stick_band_rad_s:
        ts = law.static_torque_nm(ctx, z)
        return max(-ts, min(ts, applied_nm))
    return law.kinetic_torque_nm(ctx, ctx.omega_rad_s, z)
