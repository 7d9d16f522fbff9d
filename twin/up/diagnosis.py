"""The last step of ``twin up``: ``twin diagnose`` on the recording, as a child process."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from twin.up.settings import UpSettings
from twin.up.supervise import Child

DIAGNOSE_TIMEOUT_S = 900.0


def diagnose(
    recording: Path,
    model: str,
    rig: str,
    settings: UpSettings,
    run_dir: Path,
    log_dir: Path,
    stop: threading.Event,
    say: Callable[[str], None],
) -> tuple[Path | None, str | None]:
    """The report written on ``recording``, or why there is none (None when a signal
    skipped it)."""
    out = run_dir / "report"
    args = ["diagnose", str(recording), "--model", model, "--rig", rig, "--out", str(out)]
    if settings.effects:
        args += ["--effects", settings.effects]
    say(
        "diagnosing the recording (twin diagnose; a minute or two on a long log, "
        "Ctrl-C skips it) ..."
    )
    child = Child("diagnose", args, log_dir)
    try:
        deadline = time.monotonic() + DIAGNOSE_TIMEOUT_S
        while child.proc.poll() is None and time.monotonic() < deadline:
            if stop.wait(0.2):
                break
    finally:
        code = child.stop(settings.stop_timeout_s)
    if stop.is_set():
        say("diagnosis skipped (signal): no report")
        return None, None
    report = out / "report.html"
    if code != 0 or not report.exists():
        return None, "twin " + child.failure(f"exited with code {code}")
    verdict = next((line for line in child.lines if line.strip()), "")
    say(f"diagnosis: {verdict}")
    say(f"report: {report} (and {out / 'diagnosis.json'})")
    return report, None
