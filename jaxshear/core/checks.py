"""The one-line messages of refused input: a value's short repr and an integer check."""

from __future__ import annotations

import numpy as np


def short_repr(value, limit: int = 80) -> str:
    """repr(value), cut to ``limit`` characters (messages stay one short line)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[: limit - 30]}... ({len(text)} characters)"


def check_int(name: str, value, minimum: int) -> int:
    """``value`` as an int, refused unless an integer >= minimum (bool is not one)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)
