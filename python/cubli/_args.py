"""Arguments checked as the command line checks its values: a bad one is an ``InputError``
naming the argument and what it takes, its value shortened to a line."""

from __future__ import annotations

import math
import numbers
from typing import Any

from ._cubli import InputError

#: The longest value a message quotes whole, characters.
SHOWN = 40


def shown(value: Any) -> str:
    """``repr(value)``, cut to its ends past :data:`SHOWN` characters."""
    text = repr(value)
    if len(text) <= SHOWN:
        return text
    return f"{text[:24]}...{text[-8:]} ({len(text)} characters)"


def real(name: str, value: Any) -> float:
    """``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}={shown(value)}: takes a number")
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{name}={shown(value)}: takes a number within a float's range (1.8e308)") from None
    if not math.isfinite(x):
        raise InputError(f"{name}={shown(value)}: takes a finite number")
    return x


def whole(name: str, value: Any, least: int) -> int:
    """``value`` as an int of at least ``least`` (and within 64 bits)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not least <= value < 2**63:
        raise InputError(f"{name}={shown(value)}: takes a whole number, at least {least}")
    return int(value)


def reals(name: str, values: Any, count: int) -> list:
    """``values`` as ``count`` finite floats."""
    try:
        items = list(values)
    except TypeError:
        raise InputError(f"{name}={shown(values)}: takes {count} numbers") from None
    if len(items) != count:
        raise InputError(f"{name}={shown(values)}: takes {count} numbers, got {len(items)}")
    return [real(f"{name}[{k}]", x) for k, x in enumerate(items)]
