"""The project's MCAP files open in an independent reader: @mcap/core under Node."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from replay.importers.csvfile import import_csv
from replay.mcaplog import read_log, repair
from twin.data import rig_path
from twin.generator import GenerateSettings, generate
from twin.rig import rig_metadata

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def node_reader(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A temporary directory outside the repo with @mcap/core (and fzstd) installed."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm not installed: the @mcap/core check needs Node.js")
    work = tmp_path_factory.mktemp("node")
    (work / "package.json").write_text('{"name": "mcap-check", "private": true}\n')
    done = subprocess.run(
        ["npm", "install", "--no-audit", "--no-fund", "--silent", "@mcap/core@2", "fzstd"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, f"npm install failed:\n{done.stdout}\n{done.stderr}"
    shutil.copy(HERE / "read_mcap.mjs", work / "read_mcap.mjs")
    return work


def _read_with_node(work: Path, *files: Path) -> dict:
    done = subprocess.run(
        ["node", "read_mcap.mjs", *map(str, files)],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_mcap_core_reads_generated_imported_and_repaired_logs(
    node_reader: Path, tmp_path: Path
) -> None:
    generated = tmp_path / "field.mcap"
    generate(GenerateSettings("field", duration_s=20.0), generated)
    lab = tmp_path / "puc.mcap"
    generate(GenerateSettings("puc-lab", duration_s=10.0), lab)
    csv = tmp_path / "log.csv"
    csv.write_text("t,SRPM,DRPM\n0,120,100\n0.5,121,\n1.0,122,90\n")
    cmap = tmp_path / "map.yaml"
    cmap.write_text(
        "time: {column: t, unit: s}\nsurface.rpm: {column: SRPM, unit: rpm}\n"
        "downhole.rpm: {column: DRPM, unit: rpm}\n"
    )
    imported = tmp_path / "imported.mcap"
    import_csv(csv, cmap, rig_metadata(rig_path("field-5200m")), imported)
    cut = tmp_path / "cut.mcap"
    data = generated.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    repaired = tmp_path / "repaired.mcap"
    repair(cut, repaired)

    files = (generated, lab, imported, repaired)
    seen = _read_with_node(node_reader, *files)
    for path in files:
        ours = read_log(path)
        theirs = seen[str(path)]
        assert theirs["library"].startswith("drill-twin")
        assert theirs["counts"] == ours.counts()
        assert theirs["logTimeMatches"] == ours.counts()  # every payload is JSON, t_ns == log_time
        assert theirs["statisticsMessageCount"] == len(ours.messages)
        assert sorted(theirs["metadata"]) == sorted(ours.metadata)
        assert {c["topic"]: (c["messageEncoding"], c["schema"]) for c in theirs["channels"]} == {
            t: ("json", t) for t in ours.counts()
        }
        assert {s["name"]: s["encoding"] for s in theirs["schemas"]} == {
            t: "jsonschema" for t in ours.counts()
        }
    assert {s["title"] for s in seen[str(generated)]["schemas"]} == {
        "Surface measurement",
        "Downhole measurement",
        "Ground truth",
    }
    assert sorted(seen[str(generated)]["metadata"]) == ["rig", "scenario"]
