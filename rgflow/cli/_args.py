"""Argument parsing shared by the commands: one-line errors, integer ranges."""

from __future__ import annotations

import argparse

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
