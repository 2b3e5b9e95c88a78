"""Argument checks shared by the math modules: a bad value is named in the error."""

from __future__ import annotations

import math

import numpy as np


def positive(name: str, value) -> float:
    """``value`` as a float, or ValueError naming ``name`` unless it is finite and > 0."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(f) or f <= 0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return f


def joint_vector(q, name: str = "q") -> np.ndarray:
    """``q`` as a 3-vector of floats, or ValueError naming ``name``; object arrays (AutoDiffXd,
    symbolic) pass unchanged so the array forms of the model take every Drake scalar."""
    q = np.asarray(q)
    if q.dtype != object:
        q = q.astype(float)
    if q.shape != (3,):
        raise ValueError(f"{name} must have 3 entries, got shape {q.shape}")
    return q


def finite_vector(name: str, v, n: int) -> np.ndarray:
    """``v`` as a finite float vector of length n, or ValueError naming ``name``."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a vector of {n} numbers, got {v!r}") from None
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a!r}")
    return a
