"""Numbers as text in a notation that shows their size (pure functions, no physics).

Fixed-point notation between ``1e-3`` and ``1e4``, scientific notation outside, so that a slope
of ``3.2e-09`` is never printed as ``0.0000``; uncertainties to two significant digits.
"""

from __future__ import annotations

import math
from typing import Final

#: Magnitudes printed in fixed-point notation: ``FIXED_RANGE[0] <= |x| < FIXED_RANGE[1]``.
FIXED_RANGE: Final = (1e-3, 1e4)
MISSING: Final = "-"


def number(x: float, digits: int = 3, signed: bool = False) -> str:
    """``x`` to ``digits`` significant digits; ``-`` if it is not finite.

    Parameters
    ----------
    x : float
        The number.
    digits : int
        Significant digits (at least 1).
    signed : bool
        Write ``+`` before positive numbers.

    Returns
    -------
    str
        ``0`` for zero, an integer as an integer (below ``1e4``), fixed-point notation for
        ``1e-3 <= |x| < 1e4``, else scientific.

    Examples
    --------
    >>> number(3.17e-09), number(-3.4217), number(0.70631), number(60.0), number(float("nan"))
    ('3.17e-09', '-3.42', '0.706', '60', '-')
    """
    x = float(x)
    if not math.isfinite(x):
        return MISSING
    sign = "+" if signed and x > 0 else ""
    if x == 0.0:
        return "0"
    size = abs(x)
    if x.is_integer() and size < FIXED_RANGE[1]:
        return sign + f"{x:.0f}"
    if FIXED_RANGE[0] <= size < FIXED_RANGE[1]:
        decimals = max(digits - 1 - math.floor(math.log10(size)), 0)
        text = f"{x:.{decimals}f}"
        if float(text) != 0.0 and abs(float(text)) < FIXED_RANGE[1]:
            return sign + text
    return sign + f"{x:.{max(digits - 1, 0)}e}"


def plus_minus(value: float, se: float, digits: int = 3, signed: bool = False) -> str:
    """``value ± se``: the value to ``digits`` significant digits, the standard error to two
    (only the value if ``se`` is not finite: no invented uncertainty).

    Examples
    --------
    >>> plus_minus(3.17e-09, 4.9e-09), plus_minus(-3.42, 0.135), plus_minus(0.706, 4.4e-4)
    ('3.17e-09 ± 4.9e-09', '-3.42 ± 0.14', '0.706 ± 4.4e-04')
    """
    text = number(value, digits, signed)
    if text == MISSING or not math.isfinite(float(se)):
        return text
    return f"{text} ± {number(se, 2)}"


def interval(low: float, high: float, digits: int = 2) -> str:
    """``[low, high]`` (``-`` if either end is not finite).

    Examples
    --------
    >>> interval(-7.81, 0.17)
    '[-7.8, 0.17]'
    """
    if not (math.isfinite(float(low)) and math.isfinite(float(high))):
        return MISSING
    return f"[{number(low, digits)}, {number(high, digits)}]"
