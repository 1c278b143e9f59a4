"""Argument parsing shared by the commands: one-line errors, integer ranges."""

from __future__ import annotations

import argparse
import sys

from rgflow import warmup
from rgflow.errors import UsageError


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (no usage dump)."""

    def error(self, message: str) -> None:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def int_range(low: int, high: int):
    """An argparse type: an integer in ``[low, high]`` (the message names the range; argparse
    prefixes the option's name)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{low}, {high}], got {text!r}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}], got {value}")
        return value

    return parse


FIGURE_FORMATS = ("png", "pdf", "svg")


def announce_compile(command: str) -> bool:
    """Say on stderr, in one line, that this call of ``rgflow COMMAND`` compiles the numba
    kernels first (a fresh installation, or changed kernels); True if it said so."""
    names = warmup.COMMAND_MARKERS.get(command, ())
    if not names or warmup.cached(names):
        return False
    print(
        f"rgflow {command}: compiling the numba kernels first (first run on this machine, or "
        "the kernels changed; about 1 minute on a quiet 2-core machine, up to 3 while other "
        "jobs share it); later runs load them from the cache",
        file=sys.stderr,
        flush=True,
    )
    return True
