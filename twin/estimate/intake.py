"""Wire intake of the filter: a ``replay.codec.Message`` of topic ``surface`` or
``downhole`` as the filter sees it, a ``Sample`` on the filter's clock with SI values of the
model's channels.

Times are seconds from the first message on the surface clock (the downhole clock is mapped
onto it with the configured offset and drift).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, TypeVar

import numpy as np

from replay.channels import SETPOINT, from_clock, modelled, top_speed_reference_rpm
from replay.codec import Message
from replay.units import RAD_S_PER_RPM
from twin.estimate.config import FilterConfig
from twin.estimate.process import ProcessModel
from twin.sim.linear import KINEMATIC

T = TypeVar("T", float, np.ndarray)

SURFACE = "surface"
DOWNHOLE = "downhole"

# Fields of each stream and the model channel each one measures (SI conversion factor),
# from the channel table.
MEASURED: dict[str, tuple[tuple[str, str, float], ...]] = {
    stream: tuple((s.field, s.channel or "", s.si_factor) for s in modelled(stream))
    for stream in (SURFACE, DOWNHOLE)
}


class Sample(NamedTuple):
    """A message on the filter's clock: stream, time (s from t0) and SI values (the
    filter's per-message records are named tuples: built several times a message)."""

    stream: str
    t_s: float
    t_ns: int  # the message's own stamp
    values: Mapping[str, float]  # channel -> SI value (measured channels)
    u: float | None  # top input carried (surface)
    wob_n: float | None


def surface_clock_s(stream: str, t_ns: T, t0_ns: int, config: FilterConfig) -> T:
    """A stamp of ``stream`` (ns, its own clock) as seconds since ``t0_ns`` on the surface
    clock: the downhole tool's runs ahead by the configured offset and drift."""
    t = (t_ns - t0_ns) / 1e9
    if stream == DOWNHOLE:
        t = from_clock(t, config.downhole_clock_offset_s, config.downhole_clock_drift_ppm)
    return t


def sample(msg: Message, t0_ns: int, config: FilterConfig, process: ProcessModel) -> Sample | None:
    """A message as the filter of ``process`` sees it, or None for a stream it does not
    use."""
    stream = msg.topic
    if stream == DOWNHOLE and not config.use_downhole:
        return None
    if stream not in MEASURED:
        return None
    t = surface_clock_s(stream, msg.t_ns, t0_ns, config)
    values = {}
    for fname, channel, factor in MEASURED[stream]:
        v = msg.get(fname)
        if v is not None and channel in process.channels:
            values[channel] = float(v) * factor
    u = None
    if stream == SURFACE:
        name = process.input_name()
        raw = top_speed_reference_rpm(msg.fields) if name == SETPOINT.field else msg.get(name)
        if raw is not None:
            u = float(raw) * (RAD_S_PER_RPM if name.endswith("rpm") else 1.0)
        if process.top_mode == KINEMATIC:
            values.pop("top_speed", None)  # the input, not a measurement
    wob = msg.get("wob_n")
    return Sample(stream, t, msg.t_ns, values, u, None if wob is None else float(wob))
