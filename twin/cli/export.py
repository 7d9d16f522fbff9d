"""``twin export``: a log's topics as tables (Parquet or CSV), one file per topic."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from replay.tables import FORMATS
from twin.cli import names


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="one Parquet or CSV table per topic of a log, fields in their units (extra "
        "'notebook' for Parquet)",
    )
    p.add_argument("log", help="MCAP log")
    p.add_argument("--format", choices=FORMATS, required=True, help="table format")
    p.add_argument("--out", required=True, help="directory for <topic>.parquet or <topic>.csv")
    p.add_argument(
        "--topics",
        default=None,
        type=names,
        metavar="TOPIC,...",
        help="the topics to export (default: every topic with an accepted message)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from replay.checked import open_checked
    from replay.tables import export

    checked = open_checked(args.log)
    for line in checked.report_lines():  # damage is told, the readable part exported
        print(line, file=sys.stderr)
    for path, tab in export(checked, Path(args.out), args.format, args.topics):
        print(f"wrote {path}: {tab.n_rows} rows, {len(tab.columns)} columns")
    return 0
