"""Checks of user arguments, shared by every entry point (one-line :class:`InputError`\\ s that
name the argument and the allowed range)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rgflow.errors import InputError


def int_in(name: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as an ``int`` if it is an integer in ``[low, high]`` (no upper bound when
    ``high`` is None); else an :class:`InputError` naming ``name`` and the range."""
    allowed = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected {allowed}, got {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(f"{name}: must be {rng}, got {value}")
    return int(value)


def float_in(name: str, value: Any, low: float, high: float, *, open_low: bool = False) -> float:
    """``value`` as a finite ``float`` in ``[low, high]`` (``(low, high]`` with ``open_low``);
    else an :class:`InputError` naming ``name`` and the range."""
    span = f"{'(' if open_low else '['}{low:g}, {high:g}]"
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number in {span}, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number in {span}, got {value!r}") from None
    above = number > low if open_low else number >= low
    if not (math.isfinite(number) and above and number <= high):
        raise InputError(f"{name}: must be in {span}, got {value!r}")
    return number


def one_of(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``; else an :class:`InputError` listing them."""
    if value not in allowed:
        raise InputError(f"{name}: unknown {value!r}; allowed: {', '.join(allowed)}")
    return value
