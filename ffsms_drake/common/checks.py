"""Argument checks shared by the math modules: a bad value is named in the error."""

from __future__ import annotations

import math


def positive(name: str, value) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless it is finite and > 0."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(f) or f <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return f
