"""The wave-equation solver: free vibration, steady torque, effects, and stick-slip against
the lumped simulator where both describe the same string."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from twin import wavesim
from twin.analysis.modes import natural_frequencies
from twin.data import model_path, rig_path
from twin.errors import WaveSimError
from twin.physics.model import load_model
from twin.rig import load_rig, parse_rig
from twin.sim.simulator import Drive
from twin.sim.simulator import simulate as lumped_simulate
from twin.wavesim.bit import (
    FieldCurve,
    Formation,
    Hidden,
    Lobes,
    MudDrag,
    WallFriction,
    WeakeningFriction,
)
from twin.wavesim.solver import Run, Schedule, TopDrive, simulate
from twin.wavesim.string import load_wave_string

FIELD = rig_path("field-5200m")
RPM = math.pi / 30.0


def _coulomb(radius_m: float, mu: float = 0.5) -> WeakeningFriction:
    return WeakeningFriction(radius_m, mu_s=mu, mu_c=mu, gamma_s_rad=0.0)


def _late(run: Run, t0_s: float) -> np.ndarray:
    return run.t_s >= t0_s


def test_free_vibration_rings_at_the_exact_first_mode() -> None:
    # Undamped, top held after a short push, no bit torque: the bit speed rings at the
    # top-fixed modes of the exact wave equation, found here by a second route. The cells of
    # 2 ms (6.6 m) move the section ends by up to half a cell: 0.2 % on the first mode
    # (0.04 % at 1 ms).
    s = load_wave_string(FIELD, damping_ratio=0.0)
    push = Schedule((0.0, 0.5, 1.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    dt = 2e-3
    run = simulate(s, FieldCurve(), push, duration_s=200.0, dt_s=dt, drive=TopDrive(top="speed"))
    x = run.bit_rad_s[_late(run, 2.0)]
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size), 16 * x.size))
    freqs = np.fft.rfftfreq(16 * x.size, dt)
    band = freqs < 0.3
    peak = freqs[band][np.argmax(spectrum[band])]
    assert peak == pytest.approx(s.frequencies_hz(1, top="fixed")[0], rel=4e-3)


def test_steady_torque_is_the_bit_the_wall_and_the_mud() -> None:
    s = load_wave_string(FIELD)
    omega = 60 * RPM
    hidden = Hidden(wall=WallFriction(1.0, 1000.0, 3000.0, 0.5), mud=MudDrag(0.02))
    run = simulate(
        s,
        _coulomb(s.bit_radius_m),
        Schedule((0.0, 20.0), (0.0, omega), (1e5, 1e5)),
        duration_s=80.0,
        dt_s=5e-3,
        hidden=hidden,
    )
    late = _late(run, 60.0)
    tob = 1e5 * s.bit_radius_m * 0.5
    wall = 1.0 * 2000.0 * math.tanh(omega / 0.5)
    mud = 0.02 * s.length_m * omega
    assert run.tob_nm[late].mean() == pytest.approx(tob, rel=1e-6)
    assert run.surface_torque_nm[late].mean() == pytest.approx(tob + wall + mud, rel=2e-3)
    # the top drive turns at its set point and carries the string's torque
    assert run.motor_torque_nm[late].mean() == pytest.approx(tob + wall + mud, rel=2e-3)
    assert run.bit_rad_s[late].mean() == pytest.approx(omega, rel=5e-3)
    assert not run.stick[late].any() and run.effects == ("wall", "mud")


def test_a_formation_change_scales_the_bit_torque() -> None:
    s = load_wave_string(FIELD)
    run = simulate(
        s,
        _coulomb(s.bit_radius_m),
        Schedule((0.0, 20.0), (0.0, 60 * RPM), (1e5, 1e5)),
        duration_s=70.0,
        dt_s=5e-3,
        hidden=Hidden(formation=Formation(40.0, 1.3)),
    )
    before = run.tob_nm[(run.t_s > 30) & (run.t_s < 40)].mean()
    after = run.tob_nm[run.t_s > 45].mean()
    assert after / before == pytest.approx(1.3, rel=1e-3)


def test_lobes_modulate_the_wob_with_the_bit_angle() -> None:
    s = load_wave_string(FIELD)
    dt = 5e-3
    run = simulate(
        s,
        _coulomb(s.bit_radius_m),
        Schedule((0.0, 20.0), (0.0, 60 * RPM), (1e5, 1e5)),
        duration_s=60.0,
        dt_s=dt,
        hidden=Hidden(lobes=Lobes(3, 0.2)),
    )
    # a step's WOB follows the bit angle reached by the step before
    phi = np.concatenate([[0.0], np.cumsum(run.bit_rad_s[1:-1]) * dt])
    assert run.wob_n[1:] == pytest.approx(1e5 * (1 + 0.2 * np.sin(3 * phi)), rel=1e-9)
    late = _late(run, 30.0)
    assert run.wob_n[late].max() == pytest.approx(1.2e5, rel=1e-3)
    # three lobes a turn put a 3 Hz torque on the bit, which shakes it hard
    assert run.bit_rad_s[late].std() > 0.1 * 60 * RPM


def _stick_slip_figures(
    t: np.ndarray, bit: np.ndarray, stick: np.ndarray, srpm: float, from_s: float = 30.0
) -> dict[str, float]:
    late = t >= from_s
    rpm, st, tt = bit[late] / RPM, stick[late], t[late]
    onsets = tt[1:][st[1:] & ~st[:-1]]
    return {
        "ss_pct": (rpm.max() - rpm.min()) / (2 * srpm) * 100,
        "stick_fraction": float(st.mean()),
        "period_s": float(np.mean(np.diff(onsets))),
    }


def _record_pairs(
    record_result: Callable[..., None],
    case: str,
    chain: str,
    labels: dict[str, str],
    wave: dict[str, float],
    lumped: dict[str, float],
) -> None:
    """One row of the cross-check table per figure: the generator's and the chain's."""
    for key, label in labels.items():
        record_result(
            "wavesim_crosscheck",
            quantity=f"{case}: {label}",
            wave=wave[key],
            lumped=lumped[key],
            lumped_setup=chain,
        )


def test_stick_slip_agrees_with_the_lumped_simulator(record_result: Callable[..., None]) -> None:
    # Seed 000's full stick-slip point (120 rpm, 245 kN, model 1) with the top speed imposed,
    # by the wave equation and by the lumped chain at 50 m (converged: 25 m gives the same
    # figures). They differ by their damping: modal at 2.5 % on every mode in the chain,
    # Kelvin-Voigt (2.5 % on the first, growing with frequency) here.
    srpm, wob = 120.0, 245e3
    wave = simulate(
        load_wave_string(FIELD),
        FieldCurve(),
        Schedule((0.0, 10.0), (0.0, srpm * RPM), (wob, wob)),
        duration_s=100.0,
        dt_s=2e-3,
        drive=TopDrive(top="speed"),
    )
    chain = parse_rig(FIELD.read_text().replace("element_length: 100.0", "element_length: 50.0"))
    lumped = lumped_simulate(
        chain,
        load_model(model_path("field-model1")),
        Drive.constant(srpm, wob),
        duration_s=100.0,
        dt_s=2e-3,
    )
    a = _stick_slip_figures(wave.t_s, wave.bit_rad_s, wave.stick, srpm)
    b = _stick_slip_figures(lumped.t_s, lumped.omega_bit_rad_s, lumped.stick, srpm)
    assert a["ss_pct"] == pytest.approx(b["ss_pct"], rel=0.10)
    assert a["stick_fraction"] == pytest.approx(b["stick_fraction"], rel=0.15)
    assert a["period_s"] == pytest.approx(b["period_s"], rel=0.05)
    a["surface_torque_nm"] = float(wave.surface_torque_nm[wave.t_s >= 30.0].mean())
    b["surface_torque_nm"] = float(lumped.surface_torque_nm[lumped.t_s >= 30.0].mean())
    assert a["surface_torque_nm"] == pytest.approx(b["surface_torque_nm"], rel=0.03)
    labels = {
        "ss_pct": "SS (%), 30-100 s",
        "stick_fraction": "time stuck (fraction), 30-100 s",
        "period_s": "stick-slip period (s)",
        "surface_torque_nm": "mean surface torque (N·m)",
    }
    _record_pairs(
        record_result,
        "120 rpm, 245 kN, top speed imposed",
        "50 m elements, field-model1",
        labels,
        a,
        b,
    )


def test_bad_runs_are_refused() -> None:
    s = load_wave_string(FIELD)
    sched = Schedule((0.0,), (1.0,), (1e5,))
    with pytest.raises(WaveSimError, match="duration must be > 0 s"):
        simulate(s, FieldCurve(), sched, duration_s=0.0)
    with pytest.raises(WaveSimError, match="more than the 67108864"):
        simulate(s, FieldCurve(), sched, duration_s=1e9)
    with pytest.raises(WaveSimError, match="top must be one of pi, speed"):
        TopDrive(top="torque")
    with pytest.raises(WaveSimError, match="wall friction too steep"):
        simulate(
            s,
            FieldCurve(),
            sched,
            duration_s=1.0,
            hidden=Hidden(wall=WallFriction(1e4, 0.0, 5000.0, 1e-3)),
        )


def _truth_100_rpm(duration_s: float) -> Run:
    """The generator's own top drive (PI) from rest to 100 rpm at 150 kN: full stick-slip."""
    return simulate(
        load_wave_string(FIELD),
        FieldCurve(),
        Schedule((0.0, 10.0), (0.0, 100 * RPM), (150e3,) * 2),
        duration_s=duration_s,
        dt_s=2e-3,
    )


def test_the_top_speed_alone_determines_the_string_below() -> None:
    # Imposing the top speed a PI top drive produced gives back the same run: the string
    # below the top responds to its motion only, however that motion came about.
    truth = _truth_100_rpm(40.0)
    replayed = simulate(
        load_wave_string(FIELD),
        FieldCurve(),
        Schedule(tuple(truth.t_s), tuple(truth.top_rad_s), tuple(truth.wob_n)),
        duration_s=40.0,
        dt_s=2e-3,
        drive=TopDrive(top="speed"),
    )
    assert np.max(np.abs(replayed.bit_rad_s - truth.bit_rad_s)) < 1e-6 * RPM
    assert truth.stick[truth.t_s > 20].mean() > 0.1  # in stick-slip, where it matters


def _window_ss(t: np.ndarray, bit: np.ndarray, srpm: float) -> list[float]:
    return [
        float(np.ptp(bit[(t >= a) & (t < a + 20.0)]) / RPM / (2 * srpm) * 100)
        for a in range(0, 120, 20)
    ]


def test_held_to_the_measured_top_speed_the_chain_cycle_follows_its_damping(
    record_result: Callable[..., None],
) -> None:
    # The lumped chain driven by the generator's 50 Hz top speed (top_boundary
    # measured_speed): an imposed speed reflects every wave back into the string, so what
    # sets the long-run cycle is the string's own damping of its higher modes. The chain's
    # SS late in the run falls as its modal ratio rises, and the generator's cycle lies
    # within the span.
    truth = _truth_100_rpm(120.0)
    truth_ss = _window_ss(truth.t_s, truth.bit_rad_s, 100.0)
    t50, top50, wob50 = truth.t_s[::10], truth.top_rad_s[::10], truth.wob_n[::10]
    model = dataclasses.replace(
        load_model(model_path("field-model1")), top_boundary="measured_speed"
    )
    late_ss = []
    for ratio in (0.0, 0.01, 0.025, 0.05, 0.1):
        text = FIELD.read_text().replace("modal_ratio: 0.025", f"modal_ratio: {ratio}")
        run = lumped_simulate(
            parse_rig(text), model, Drive.series(t50, top50, wob50), duration_s=120.0, dt_s=2e-3
        )
        ss = _window_ss(run.t_s, run.omega_bit_rad_s, 100.0)
        late_ss.append(float(np.mean(ss[2:])))
        record_result(
            "wavesim_imposed_speed",
            modal_ratio=ratio,
            chain_ss_pct=ss,
            generator_ss_pct=truth_ss,
        )
    assert late_ss == sorted(late_ss, reverse=True)
    assert late_ss[-1] < float(np.mean(truth_ss[2:])) < late_ss[0]


def test_the_lab_rig_stick_slips_as_the_lumped_two_disc_model(
    record_result: Callable[..., None],
) -> None:
    # The PUC-Rio rig at 55 rpm and 50 N (seed 003): the shaft as a wave-equation section
    # between motor and disc, against the shipped 2-DOF rig and truth model (motor PI as
    # topdrive_control, the Table 4.1 Stribeck brake) in the lumped simulator.
    shaft = load_wave_string(Path(wavesim.__file__).parent / "rigs" / "puc-lab-shaft.yaml")
    assert shaft.frequencies_hz(1)[0] == pytest.approx(
        natural_frequencies(load_rig(rig_path("puc-lab")), "free", 2).frequencies_hz[1], rel=1e-3
    )
    wave = simulate(
        shaft,
        WeakeningFriction(0.091, 0.0911, 0.0256, 8.787),
        Schedule((0.0, 0.5), (0.0, 55 * RPM), (50.0, 50.0)),
        duration_s=40.0,
        dt_s=2e-4,
        drive=TopDrive(kp_nms=10.02, ki_nm=10.69),
    )
    lumped = lumped_simulate(
        load_rig(rig_path("puc-lab")),
        load_model(model_path("puc-lab-model")),
        Drive.constant(55.0, 50.0, ramp_s=0.5),
        duration_s=40.0,
        dt_s=1e-3,
    )
    a = _stick_slip_figures(wave.t_s, wave.bit_rad_s, wave.stick, 55.0, from_s=10.0)
    b = _stick_slip_figures(lumped.t_s, lumped.omega_bit_rad_s, lumped.stick, 55.0, from_s=10.0)
    labels = {
        "ss_pct": "SS (%), 10-40 s",
        "stick_fraction": "time stuck (fraction), 10-40 s",
        "period_s": "stick-slip period (s)",
    }
    for key in labels:
        assert a[key] == pytest.approx(b[key], rel=0.05), key
    _record_pairs(
        record_result,
        "PUC-Rio rig, 55 rpm, 50 N, PI motor",
        "puc-lab 2-DOF, puc-lab-model",
        labels,
        a,
        b,
    )
