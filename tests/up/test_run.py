"""``twin up`` end to end with real processes on loopback: a short generated field log runs
to its end without a terminal, the recording holds the twin's estimates and the alerts, the
report is written, and no process is left behind, also when a service fails to start."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from replay.mcaplog import read_log


def _up(*args: str, timeout_s: float = 150.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "twin", "up", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        stdin=subprocess.DEVNULL,
    )


def _up_in_background(out: Path, rig_id: str, *args: str) -> subprocess.Popen[str]:
    """``twin up`` without a report, its output (stdout and stderr) read line by line."""
    command = ["up", *args, "--no-report", "--out", str(out), "--rig-id", rig_id]
    return subprocess.Popen(
        [sys.executable, "-m", "twin", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        text=True,
    )


def _processes_mentioning(*needles: str) -> list[str]:
    """Command lines of live processes that contain any of ``needles``."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if any(n in cmd for n in needles):
            found.append(f"{pid}: {cmd}")
    return found


def _printed(label: str, text: str) -> str:
    m = re.search(rf"^{label}: (\S+)", text, re.MULTILINE)
    assert m, f"no '{label}:' line in:\n{text}"
    return m.group(1)


def test_up_runs_a_generated_log_to_the_end(tmp_path: Path) -> None:
    out = tmp_path / "out"
    done = _up(
        "--duration",
        "30",
        "--rate",
        "10",
        "--out",
        str(out),
        "--rig-id",
        "uptest",
        "--effects",
        "formation_change",
    )
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    router = _printed("router", text)
    assert _processes_mentioning(router, str(out)) == []
    log = _printed("log", text)
    assert Path(log).parent == out and "(generated" in text
    recording = Path(_printed("recording", text))
    counts = read_log(recording).counts()
    assert counts["bit_state"] > 100 and counts["alert"] >= 1, counts
    assert counts["surface"] > 250 and counts["downhole"] > 1000, counts  # the whole log
    report = Path(_printed("report", text))
    assert report.exists() and "<html" in report.read_text(encoding="utf-8")[:200].lower()
    assert (report.parent / "diagnosis.json").exists()
    assert "replay ended (code 0)" in text and "stick_slip" in text  # the compact view


def test_up_fails_clearly_and_cleans_up_when_a_service_cannot_start(tmp_path: Path) -> None:
    out = tmp_path / "out"
    missing = tmp_path / "no-such-model.yaml"
    done = _up("--duration", "5", "--out", str(out), "--model", str(missing), "--rig-id", "upbad")
    text = done.stdout + done.stderr
    assert done.returncode == 1, text
    assert "twin exited" in text and "before it was ready" in text and str(missing) in text
    assert _processes_mentioning(_printed("router", text), str(out)) == []


def test_up_stops_in_order_on_sigint_and_keeps_the_recording(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _up_in_background(out, "upint", "--duration", "60", "--rate", "2")
    try:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:  # the compact view: a line once the twin publishes
            lines.append(line)
            if line.startswith("["):
                break
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = "".join(lines) + rest
    assert proc.returncode == 0, text
    assert "stopping (signal)" in text and "replay ended" not in text
    assert _processes_mentioning(_printed("router", text), str(out)) == []
    counts = read_log(Path(_printed("recording", text))).counts()
    assert 0 < counts["surface"] < 599 and counts["bit_state"] > 0, counts  # a part of it


def test_the_services_go_when_up_is_killed(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _up_in_background(out, "upkill", "--duration", "20", "--rate", "1")
    try:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("services up"):
                break
        router = _printed("router", "".join(lines))
        assert len(_processes_mentioning(router)) == 5  # router, record, twin, alerts, replay
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 15
    while _processes_mentioning(router, str(out)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _processes_mentioning(router, str(out)) == []
