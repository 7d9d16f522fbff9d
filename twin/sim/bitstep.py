"""The bit's step of the simulator's scheme (``twin.sim.simulator`` module doc): the slope
of the kinetic torque and the implicit slipping step, shared by the Python loop and the
compiled one (``twin.sim.kernel``)."""

from __future__ import annotations

import math


def probe_rad_s(w0: float) -> float:
    """The speed step of the kinetic torque's finite-difference slope about ``w0``."""
    return max(1e-6, 1e-4 * abs(w0))


def clipped_slope(t0: float, t1: float, sgn: float, h: float, b: float) -> float:
    """The slope (t1 - t0) / h in the direction ``sgn``, clipped at -1/(2b) so the implicit
    step stays solvable on steep weakening (module doc)."""
    return max(-0.5 / b, (t1 - t0) * sgn / h)


def implicit_slip(
    w_free: float,
    b: float,
    t_hold: float,
    t_static: float,
    sgn: float,
    w0: float,
    t0: float,
    slope: float,
) -> tuple[float, float]:
    """The slipping step (module doc): bit torque held over the step and bit speed at its
    end, from the free prediction ``w_free``, the sensitivity ``b``, the hold and static
    torques and the kinetic torque linearized about ``w0`` in the direction ``sgn``; a slip
    that would carry the bit through zero ends in stick when the rock can hold it."""
    bs = b * slope
    theta = 0.5 if bs <= 2.0 else 1.0 - 1.0 / bs
    w_new = (w_free - b * t0 + theta * bs * w0) / (1.0 + theta * bs)
    torque = t0 + theta * slope * (w_new - w0)
    if w_new * sgn <= 0.0:
        if abs(t_hold) <= t_static:
            return t_hold, 0.0
        torque = math.copysign(t_static, t_hold)
        w_new = w_free - b * torque
    return torque, w_new
