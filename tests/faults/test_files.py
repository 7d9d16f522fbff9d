"""Damaged files at each record type: what ``read_log`` recovers and reports, and what
``twin estimate --score`` and ``twin alerts --offline --json`` say on stderr and in their
JSON, run as real subprocesses on a real generated log (bounded timeouts)."""

from __future__ import annotations

import json
import struct
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.opcode import Opcode
from mcap.writer import CompressionType, Writer

from replay import LogError
from replay.checked import OUTLIER_TIME, open_checked
from replay.mcaplog import INDEXED_READER, LogWriter, SchemaInfo, read_log
from twin.data import model_path
from twin.generator import GenerateSettings, generate

TIMEOUT_S = 180.0


@pytest.fixture(scope="module")
def chunked(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """6 s of the field scenario (``twin generate``), rewritten as the recorder writes: a
    chunk per second of data, so a damaged chunk loses about a second."""
    d = tmp_path_factory.mktemp("files")
    generate(GenerateSettings("field", duration_s=6.0, seed=3), d / "gen.mcap")
    log = read_log(d / "gen.mcap")
    out = d / "chunked.mcap"
    with LogWriter(out, max_chunk_s=1.0, schemas_by_topic=log.schemas) as w:
        for name, data in log.metadata.items():
            w.add_metadata(name, data)
        for m in log.messages:
            w.write(m.topic, m.log_time_ns, m.data, publish_time_ns=m.publish_time_ns)
    return out


def _records(buf: bytes) -> list[tuple[int, int]]:
    """(offset, opcode) of the top-level records."""
    out, pos = [], 8
    while pos + 9 <= len(buf):
        op, n = struct.unpack_from("<BQ", buf, pos)
        out.append((pos, op))
        pos += 9 + n
    return out


def _at(buf: bytes, op: int, k: int = 0) -> int:
    return [o for o, p in _records(buf) if p == op][k]


def _garbage(buf: bytes, at: int, n: int) -> bytes:
    b = bytearray(buf)
    b[at : at + n] = bytes((i * 37 + 11) % 256 for i in range(n))
    return bytes(b)


def _bad_messages(src: Path, dst: Path) -> None:
    """The log with an invalid payload and a surface sample 1e6 s ahead, mid-stream."""
    log = read_log(src)
    surface = log.of_topic("surface")
    with LogWriter(dst, max_chunk_s=1.0, schemas_by_topic=log.schemas) as w:
        for name, data in log.metadata.items():
            w.add_metadata(name, data)
        for m in log.messages:
            w.write(m.topic, m.log_time_ns, m.data)
            if m is surface[len(surface) // 2]:
                fields = json.loads(m.data)
                fields["t_ns"] += 10**15
                w.write("surface", m.log_time_ns + 1, b'{"t_ns": 1, "rpm": ')
                w.write("surface", fields["t_ns"], json.dumps(fields).encode())


FAULTS: dict[str, Callable[[bytes], bytes]] = {
    "header": lambda b: _garbage(b, 8, 33),
    "schema (summary)": lambda b: _garbage(b, _at(b, Opcode.SCHEMA), 40),
    "channel (summary)": lambda b: _garbage(b, _at(b, Opcode.CHANNEL), 40),
    "chunk header": lambda b: _garbage(b, _at(b, Opcode.CHUNK, 3), 60),
    "chunk body (garbage)": lambda b: _garbage(b, _at(b, Opcode.CHUNK, 3) + 400, 512),
    "chunk CRC": lambda b: _garbage(b, _at(b, Opcode.CHUNK, 3) + 9 + 24, 4),
    "message index": lambda b: _garbage(b, _at(b, Opcode.MESSAGE_INDEX, 4), 30),
    "statistics": lambda b: _garbage(b, _at(b, Opcode.STATISTICS), 40),
    "footer": lambda b: _garbage(b, _at(b, Opcode.FOOTER), 29),
    "cut at 50 %": lambda b: b[: len(b) // 2],
}


def _commands(
    twin_any: Callable[..., subprocess.CompletedProcess[str]], path: Path
) -> tuple[subprocess.CompletedProcess[str], ...]:
    model = str(model_path("field-model1"))
    # the logs are short (6 s): the score leaves out only the first second
    score = ("--score", "--score-skip", "1")
    est = twin_any("estimate", str(path), "--model", model, *score, timeout_s=TIMEOUT_S)
    alerts = twin_any("alerts", "--offline", str(path), "--json", timeout_s=TIMEOUT_S)
    for done in (est, alerts):
        assert "Traceback" not in done.stderr, done.stderr
    return est, alerts


@pytest.mark.parametrize("fault", list(FAULTS))
def test_damaged_file(
    fault: str, chunked: Path, tmp_path: Path, fault_row: Callable[..., None], twin_any
) -> None:
    clean = read_log(chunked)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(FAULTS[fault](chunked.read_bytes()))
    log = read_log(bad)
    lost = sum(clean.counts().values()) - sum(log.counts().values())
    assert lost >= 0 and log.messages
    damaged = log.damage or not log.complete or log.lost()
    assert damaged, log.report()
    if fault == "chunk header":  # the chunk itself, with its times; the footer still read
        assert log.complete and "chunk header overwritten" in log.report()
        assert log.damage[0].t_start_ns is not None and sum(log.lost().values()) == lost > 0
    est, alerts = _commands(twin_any, bad)
    assert est.returncode == 0 and alerts.returncode == 0, est.stderr + alerts.stderr
    score, listed = json.loads(est.stdout), json.loads(alerts.stdout)
    for doc, done in ((score, est), (listed, alerts)):
        assert doc["damage"]["file"] == str(bad), done.stdout
        assert str(bad) in done.stderr and "readable data" in done.stderr
    problems = score["damage"]["problems"]
    times = [(p["t_start_s"], p["t_end_s"]) for p in problems if p["t_start_s"] is not None]
    where = ", ".join(f"t = {a:.1f}-{b:.1f} s" for a, b in times) or "no time range"
    fault_row(
        f"file: {fault}",
        f"{lost} of {sum(clean.counts().values())} messages ({where})",
        f"read_log: {len(log.damage)} damaged part(s), complete={log.complete}; estimate and "
        f"alerts: stderr and JSON damage entry",
        "exit {}/{}, readable data t = {:.1f} .. {:.1f} s".format(
            est.returncode, alerts.returncode, *score["damage"]["readable_s"]
        ),
    )


def test_bad_magic_is_a_clear_error(chunked: Path, tmp_path: Path, fault_row, twin_any) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(_garbage(chunked.read_bytes(), 0, 8))
    with pytest.raises(LogError, match="not an MCAP file"):
        read_log(bad)
    est, alerts = _commands(twin_any, bad)
    assert est.returncode != 0 and alerts.returncode != 0
    assert "not an MCAP file" in est.stderr and "not an MCAP file" in alerts.stderr
    fault_row(
        "file: magic",
        "everything (not read as MCAP)",
        "error naming the file: not an MCAP file",
        f"exit {est.returncode}/{alerts.returncode}, nothing written",
    )


def test_damaged_metadata_loses_the_rig_record(
    chunked: Path, tmp_path: Path, fault_row, twin_any
) -> None:  # type: ignore[no-untyped-def]
    buf = chunked.read_bytes()
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(_garbage(buf, _at(buf, Opcode.METADATA, 0) + 9 + 4, 20))
    log = read_log(bad)
    assert "rig" not in log.metadata and any("METADATA" in d.what for d in log.damage)
    est, alerts = _commands(twin_any, bad)
    assert est.returncode != 0 and "no rig record" in est.stderr  # nothing to build on
    assert "METADATA" in est.stderr
    assert alerts.returncode == 0 and json.loads(alerts.stdout)["damage"]["problems"]
    fault_row(
        "file: metadata (rig record)",
        "the rig record",
        "read_log: unreadable METADATA; estimate: error asking for --rig",
        f"estimate exit {est.returncode}, alerts exit {alerts.returncode} with damage",
    )


def test_invalid_and_future_messages_are_refused(
    chunked: Path, tmp_path: Path, fault_row: Callable[..., None], twin_any
) -> None:
    bad = tmp_path / "bad.mcap"
    _bad_messages(chunked, bad)
    checked = open_checked(bad)
    assert checked.refused() == {"surface": {"malformed": 1, OUTLIER_TIME: 1}}
    span = checked.readable_s()
    assert span is not None and span[1] < 10.0  # the outlier gives the log no span
    est, alerts = _commands(twin_any, bad)
    assert est.returncode == 0 and alerts.returncode == 0, est.stderr + alerts.stderr
    for done in (est, alerts):
        assert json.loads(done.stdout)["damage"]["refused"] == checked.refused()
        assert "refused 2 messages" in done.stderr
    fault_row(
        "file: an invalid payload and a sample 1e6 s ahead",
        "the 2 messages",
        "refused, counted per topic and reason (stderr, JSON damage.refused)",
        f"exit {est.returncode}/{alerts.returncode}, readable span {span[1]:.1f} s",
    )


def test_clean_file_has_an_empty_damage_entry(chunked: Path, twin_any) -> None:
    est, alerts = _commands(twin_any, chunked)
    assert est.returncode == 0 and alerts.returncode == 0
    assert json.loads(est.stdout)["damage"] == {} == json.loads(alerts.stdout)["damage"]
    assert "readable data" not in est.stderr + alerts.stderr


def _rewritten(src: Path, dst: Path, *, lz4: bool = False, keep: str | None = None) -> Path:
    """``src`` written again by the mcap library's own writer: LZ4 chunks (``lz4``), or
    only the messages of topic ``keep`` with the others moved to a topic no reader knows."""
    log = read_log(src)
    foreign = SchemaInfo("vendor", "jsonschema", b"{}", "json")
    with dst.open("wb") as f:
        w = Writer(f, compression=CompressionType.LZ4 if lz4 else CompressionType.ZSTD)
        w.start(profile="", library="another writer")
        for name, data in log.metadata.items():
            w.add_metadata(name, data)
        channels: dict[str, int] = {}
        for m in log.messages:
            topic = m.topic if keep is None or m.topic == keep else "vendor"
            if topic not in channels:
                info = log.schemas.get(topic, foreign)
                sid = w.register_schema(info.name, info.encoding, info.data)
                channels[topic] = w.register_channel(topic, info.message_encoding, sid)
            w.add_message(channels[topic], m.log_time_ns, m.data, m.publish_time_ns)
        w.finish()
    return dst


def test_an_lz4_log_of_another_writer_gives_the_same_results(
    chunked: Path, tmp_path: Path, fault_row: Callable[..., None], twin_any
) -> None:
    lz4 = _rewritten(chunked, tmp_path / "lz4.mcap", lz4=True)
    assert read_log(lz4).reader == INDEXED_READER
    model = str(model_path("field-model1"))
    estimates = []
    for path in (chunked, lz4):
        out = tmp_path / f"est-{path.stem}.mcap"
        done = twin_any("estimate", str(path), "--model", model, "--out", str(out))
        assert done.returncode == 0, done.stderr
        estimates.append([m.data for m in read_log(out).of_topic("bit_state")])
    assert estimates[0] and estimates[1] == estimates[0]
    alerts = twin_any("alerts", "--offline", str(lz4), "--json", timeout_s=TIMEOUT_S)
    assert alerts.returncode == 0 and json.loads(alerts.stdout)["damage"] == {}, alerts.stderr
    fault_row(
        "file: LZ4 chunks (another MCAP writer)",
        "nothing",
        "read by the mcap library's stream reader, CRCs checked",
        f"the same {len(estimates[0])} estimates as from the zstd log, byte for byte",
    )


def test_a_log_without_a_needed_topic_says_what_it_holds(
    chunked: Path, tmp_path: Path, fault_row: Callable[..., None], twin_any
) -> None:
    downhole = _rewritten(chunked, tmp_path / "downhole.mcap", keep="downhole")
    n_down = len(read_log(chunked).of_topic("downhole"))
    est, alerts = _commands(twin_any, downhole)
    assert est.returncode != 0, est.stdout
    assert "no accepted surface message to estimate on" in est.stderr
    assert f"accepted: downhole {n_down}" in est.stderr
    assert "topics the twin does not read: vendor" in est.stderr
    assert alerts.returncode == 0, alerts.stderr  # the downhole stream is enough to watch
    nothing = _rewritten(chunked, tmp_path / "vendor.mcap", keep="none")
    est, alerts = _commands(twin_any, nothing)
    assert est.returncode != 0 and alerts.returncode != 0
    assert "no accepted surface or downhole message to watch" in alerts.stderr
    assert "accepted: nothing; topics the twin does not read: vendor" in alerts.stderr
    fault_row(
        "file: no surface stream (all on a vendor topic but downhole)",
        "everything but the downhole stream",
        "error naming the missing topic and what the file yields per topic",
        f"estimate exit {est.returncode}, alerts exit {alerts.returncode} (nothing at all)",
    )
