"""Settings of the twin's filter."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from replay.channels import modelled, signal
from replay.topics import DOWNHOLE, SURFACE
from twin.estimate import EstimationError

# Every score leaves out the start-up: the filter's first seconds, while it settles.
SCORE_SKIP_S = 10.0
# The signals the filter measures (the channel table's modelled ones).
MEASURED_SIGNALS = (*modelled(SURFACE.name), *modelled(DOWNHOLE.name))


@dataclass(frozen=True)
class FilterConfig:
    """Tuning of the filter (dimensionless fractions refer to the reference speed and
    torque of the run: the surface speed and the model's static bit torque)."""

    dt_s: float = 0.01
    element_length_m: float = 400.0
    reorder_window_s: float = 0.5
    fused_timeout_s: float = 0.5  # fused while a downhole update is at most this old
    use_downhole: bool = True
    downhole_clock_offset_s: float = 0.0  # downhole clock minus surface clock at t0
    downhole_clock_drift_ppm: float = 0.0
    wob_default_n: float | None = None  # when no stream carries WOB
    q_bit_torque: float = 0.0085  # white torque at the bit per sqrt(s), of T_ref
    q_speed: float = 0.02  # white node speed per sqrt(s), of the reference speed
    q_scale: float = 0.02  # random walk of the torque scale per sqrt(s)
    q_offset: float = 0.005  # random walk of the torque offset per sqrt(s), of T_ref
    p0_scale: float = 0.3
    p0_offset: float = 0.05
    # modelling error of every torque channel, of T_ref: what the law and effects get
    # wrong, and on top of it (root sum of squares) what a lumping coarser than the rig's
    # adds: at 400 m the 4th to 6th modes of the string are 2-7 % low, which the sharp
    # torque waves of a breakaway excite
    model_error: float = 0.1
    lumping_error: float = 0.11
    model_error_speed: float = 0.005  # of the reference speed
    # The coarse bottom element lumps far more inertia at the bit than the sub has below
    # it, so the model's downhole torque differs from the sub's by about J alpha.
    model_error_downhole_torque: float = 0.3
    # sensor noise std (SI) by "topic.field" (or another name of the channel table)
    noise: Mapping[str, float] = field(default_factory=dict)
    nis_window: int = 100
    nis_reinit_factor: float = 8.0  # re-initialize when the windowed mean NIS > this x dof

    def __post_init__(self) -> None:
        for name in ("dt_s", "element_length_m", "nis_reinit_factor"):
            if not getattr(self, name) > 0:
                raise EstimationError(
                    f"filter setting {name} must be > 0, got {getattr(self, name)!r}"
                )
        if self.reorder_window_s < 0:
            raise EstimationError(f"reorder window must be >= 0 s, got {self.reorder_window_s!r}")
        for key in self.noise:
            signal(key, MEASURED_SIGNALS, "measured signal in the filter's noise")
