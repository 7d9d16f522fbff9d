"""``twin calibrate``: a fit (``twin.diagnose.fitting``) on one window of a log, judged on
another; a fit the data do not determine is refused (``NotIdentifiable``) instead of
printing noise."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.diagnose import DiagnosisError
from twin.diagnose.bounds import owner_of, param_for
from twin.diagnose.compare import Prediction, predict
from twin.diagnose.data import Measured
from twin.diagnose.fitting import FitResult, fit, value_of
from twin.diagnose.setup import load_case
from twin.diagnose.windows import parse_window


class NotIdentifiable(DiagnosisError):
    """The data do not determine the requested parameters."""


@dataclass(frozen=True)
class Calibration:
    """A fit on one window, judged on another."""

    result: FitResult
    fit_window: tuple[float, float]
    validation_window: tuple[float, float]
    rmse: dict[str, dict[str, float]]  # channel -> {fit/validation}_{before/after}
    rig_fitted: bool

    def text(self) -> str:
        fw, vw = self.fit_window, self.validation_window
        lines = [
            f"fit window {fw[0]:g}..{fw[1]:g} s, validation window {vw[0]:g}..{vw[1]:g} s; "
            f"{self.result.n_evaluations} simulations",
        ]
        for row in self.result.table():
            lines.append(
                f"  {row['name']} = {row['value']:.5g} +- {row['std']:.2g} "
                f"({100 * row['rel_std']:.1f} %)"
            )
        for c, r in self.rmse.items():
            lines.append(
                f"  {c}: RMSE fit {r['fit_before']:.4g} -> {r['fit_after']:.4g}, "
                f"validation {r['validation_before']:.4g} -> {r['validation_after']:.4g}"
            )
        return "\n".join(lines)

    def write(self, out: str, rig_out: str | None) -> list[str]:
        written = []
        out_path = Path(out)
        try:
            out_path.write_text(self.result.model.yaml_text(), encoding="utf-8")
            written.append(str(out_path))
            if self.rig_fitted:
                rig_path = Path(rig_out) if rig_out else out_path.with_suffix(".rig.yaml")
                rig_path.write_text(self.result.chain.yaml_text(), encoding="utf-8")
                written.append(str(rig_path))
        except OSError as err:
            raise DiagnosisError(f"cannot write {err.filename}: {err.strerror}") from err
        return written


def _rmse(meas: Measured, pred: Prediction, w: tuple[float, float]) -> dict[str, float]:
    out = {}
    for c, s in meas.channels.items():
        m = (s.t_s >= w[0]) & (s.t_s <= w[1])
        if m.sum() >= 8:
            out[c] = float(np.sqrt(np.mean((s.y[m] - pred.channels[c].y[m]) ** 2)))
    return out


def run_calibration(
    log: str,
    rig: str | None,
    model: str,
    names: Sequence[str],
    window: str | None,
    validation: str | None,
    dt_s: float | None,
    iterations: int = 12,
    say: Callable[[str], None] = print,
) -> Calibration:
    """``twin calibrate``: fit ``names`` on the fit window; refuse what is not identifiable."""
    if not names:
        raise DiagnosisError("--fit: name at least one parameter")
    case = load_case(log, model, rig, None, dt_s, say)
    meas, chain, base = case.meas, case.chain, case.model
    t_first, t_last = meas.readable_s
    slack = meas.sample_interval_s
    fw = (
        parse_window(window, t_first, t_last, slack)
        if window
        else (t_first, 0.5 * (t_first + t_last))
    )
    if validation:
        vw = parse_window(validation, t_first, t_last, slack, "--validation")
    elif fw[1] < t_last - 1.0:
        vw = (fw[1], t_last)
    else:
        vw = (t_first, fw[0])
    if not vw[1] - vw[0] > 1.0:
        raise DiagnosisError("no validation window: give --validation S:E outside the fit")
    params = [param_for(n, value_of(n, chain, base), fw, owner_of(n, base)) for n in names]
    n_blocks = 4
    edges = np.linspace(fw[0], fw[1], n_blocks + 1)
    result = fit(
        meas,
        chain,
        base,
        params,
        lambda t: (t >= fw[0]) & (t <= fw[1]),
        case.dt_s,
        fw[1],
        grid=False,
        max_iterations=iterations,
        blocks=list(itertools.pairwise(edges)),
    )
    if not result.identifiable:
        raise NotIdentifiable(
            f"{log}: the fit of {', '.join(names)} on {fw[0]:g}..{fw[1]:g} s is not "
            "identifiable, nothing written: "
            + "; ".join(result.problems)
            + " (fix some of them, or fit on a window with more excitation)"
        )
    t_end = max(fw[1], vw[1])
    before = predict(chain, base, meas, case.dt_s, t_end)
    after = predict(result.chain, result.model, meas, case.dt_s, t_end)
    rmse: dict[str, dict[str, float]] = {}
    for label, w in (("fit", fw), ("validation", vw)):
        b, a = _rmse(meas, before, w), _rmse(meas, after, w)
        for c in b:
            rmse.setdefault(c, {})[f"{label}_before"] = b[c]
            rmse.setdefault(c, {})[f"{label}_after"] = a[c]
    return Calibration(result, fw, vw, rmse, any(n.startswith("rig.") for n in names))
