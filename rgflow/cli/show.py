"""``rgflow show FILE``: the verdict table of a scan results file."""

from __future__ import annotations

import argparse

from rgflow.report import verdict_table
from rgflow.scan.store import open_scan


def add_parser(sub) -> None:
    show = sub.add_parser("show", help="print the verdict table of a scan results file")
    show.add_argument("file", metavar="FILE", help="scan results file (netCDF, results.nc)")
    show.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(verdict_table(open_scan(args.file)))
    return 0
