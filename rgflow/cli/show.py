"""``rgflow show FILE``: the verdict table of a scan results file."""

from __future__ import annotations

import argparse

from rgflow.report import verdict_table
from rgflow.scan.store import open_scan


def add_parser(sub) -> None:
    show = sub.add_parser(
        "show",
        help="print the verdict table of a scan results file",
        description="Print the verdict table of a scan results file (as rgflow scan prints "
        "it at its end): per grid point the verdict, the number that decided it with its "
        "standard error and 95 % interval, the reason in words, and the other fitted numbers "
        "(contraction per generation, late slope, net change, trusted horizon, nearest named "
        "constraint).",
    )
    show.add_argument("file", metavar="FILE", help="scan results file (netCDF, results.nc)")
    show.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(verdict_table(open_scan(args.file)))
    return 0
