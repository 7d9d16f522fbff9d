"""Importer of the UFRJ lab test-rig log (MATLAB v5 file, 1 kHz).

Top (motor) speed becomes the ``surface`` rpm; bit speed, torque on bit and WOB become the
``downhole`` channels (the rig measures them at the bit). Surface torque, WOB, depth and ROP
are not measured (null). The top-speed channel carries short negative spikes that are
measurement artefacts (see ``shared/data/ufrj/README.md``): the motor, driven at about
75 rev/min, never turns backwards, so every run of negative top speed no longer than
``MAX_SPIKE_S`` is kept as recorded and flagged ``spike``; longer runs are kept unflagged.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from replay import ImporterError
from replay.importers import ImportSummary, write_import
from replay.repair import SPIKE_FLAG, runs
from replay.topics import IMPORT_CLOCK, META_IMPORT, META_RIG, ONE_TIME_AXIS

VARIABLES = {
    "t_s": "Time_Sample_175_complete",
    "top_rpm": "Top_Speed_Sample_175_complete",
    "bit_rpm": "Bit_Speed_Sample_175_complete",
    "tob_nm": "Bit_Torque_Sample_175_complete",
    "wob_n": "WOB_Sample_175_complete",
}
MAX_SPIKE_S = 0.1
REFERENCE = (
    "F.F. Real, D.M. Lobo, T.G. Ritto, F.A.N.C. Pinto, J. Petroleum Science and "
    "Engineering 170 (2018) 755-762, doi:10.1016/j.petrol.2018.07.008"
)


def load_channels(path: str | Path) -> dict[str, np.ndarray]:
    """The five 1-D channels of the file, named as in ``VARIABLES``."""
    try:
        mat = scipy.io.loadmat(str(path))
    except (OSError, ValueError, NotImplementedError) as err:
        raise ImporterError(f"{path}: cannot read as a MATLAB file: {err}") from err
    out: dict[str, np.ndarray] = {}
    for name, var in VARIABLES.items():
        if var not in mat:
            raise ImporterError(f"{path}: variable {var!r} is missing")
        out[name] = np.asarray(mat[var], dtype=float).ravel()
    n = out["t_s"].size
    bad = [VARIABLES[k] for k, v in out.items() if v.size != n]
    if bad:
        raise ImporterError(f"{path}: {', '.join(bad)} do not have {n} samples like the time")
    return out


def spike_mask(
    top_rpm: np.ndarray, t_s: np.ndarray, max_spike_s: float = MAX_SPIKE_S
) -> np.ndarray:
    """Samples inside a run of negative top speed lasting at most ``max_spike_s``."""
    neg = top_rpm < 0.0
    mask = np.zeros_like(neg)
    for start, stop in zip(*runs(neg), strict=True):
        if t_s[stop - 1] - t_s[start] <= max_spike_s:
            mask[start:stop] = True
    return mask


def _samples(ch: dict[str, np.ndarray], t0_ns: int) -> list[tuple[str, dict[str, Any]]]:
    spikes = spike_mask(ch["top_rpm"], ch["t_s"])
    out: list[tuple[str, dict[str, Any]]] = []
    t_ns = t0_ns + np.round(ch["t_s"] * 1e9).astype(np.int64)
    for i in range(t_ns.size):
        t = int(t_ns[i])
        surface: dict[str, Any] = {
            "t_ns": t,
            "rpm": float(ch["top_rpm"][i]),
            "torque_nm": None,
            "wob_n": None,
            "bit_depth_m": None,
            "rop_m_h": None,
        }
        if spikes[i]:
            surface["flags"] = [SPIKE_FLAG]
        out.append(("surface", surface))
        out.append(
            (
                "downhole",
                {
                    "t_ns": t,
                    "rpm": float(ch["bit_rpm"][i]),
                    "torque_nm": float(ch["tob_nm"][i]),
                    "wob_n": float(ch["wob_n"][i]),
                },
            )
        )
    return out


def import_ufrj(
    path: str | Path,
    out: str | Path,
    *,
    rig: Mapping[str, str] | None = None,
    t0_ns: int = 0,
) -> ImportSummary:
    """Import the UFRJ ``.mat`` log to MCAP; ``t0_ns`` is added to the file's time axis."""
    ch = load_channels(path)
    metadata = {
        META_IMPORT: {
            "importer": "ufrj",
            "file": Path(path).name,
            "reference": REFERENCE,
            "spike_rule": f"top speed < 0 rev/min for at most {MAX_SPIKE_S} s: flagged "
            f"'{SPIKE_FLAG}', kept",
            IMPORT_CLOCK: ONE_TIME_AXIS,
        }
    }
    if rig is not None:
        metadata[META_RIG] = dict(rig)
    return write_import(path, out, _samples(ch, t0_ns), metadata)
