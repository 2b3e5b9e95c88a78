"""Sensitivity measures of an output against sampled inputs (Figure 5-12).

Pearson correlation, partial correlation (each input against the output with
the linear effect of all other inputs removed) and standardized regression
coefficients (the least-squares slopes in units of standard deviations).
"""

from __future__ import annotations

import numpy as np


def _check(X, y):
    X = np.asarray(X, float)
    y = np.asarray(y, float)
    if X.ndim != 2 or y.shape != (X.shape[0],):
        raise ValueError(f"X must be (n, k) and y (n,), got {X.shape} and {y.shape}")
    if X.shape[0] < X.shape[1] + 2:
        raise ValueError(f"need at least k + 2 = {X.shape[1] + 2} samples, got {X.shape[0]}")
    return X, y


def pearson(X, y) -> np.ndarray:
    """Correlation of each column of X with y."""
    X, y = _check(X, y)
    Xc, yc = X - X.mean(0), y - y.mean()
    return (Xc * yc[:, None]).sum(0) / np.sqrt((Xc**2).sum(0) * (yc**2).sum())


def standardized_regression(X, y) -> np.ndarray:
    """SRC_j = b_j std(x_j) / std(y) for the least-squares fit y ~ 1 + X b."""
    X, y = _check(X, y)
    A = np.column_stack([np.ones(len(y)), X])
    b = np.linalg.lstsq(A, y, rcond=None)[0][1:]
    return b * X.std(0) / y.std()


def partial_correlation(X, y) -> np.ndarray:
    """Correlation of x_j and y after regressing both on the other inputs."""
    X, y = _check(X, y)
    n, k = X.shape
    out = np.empty(k)
    for j in range(k):
        others = np.column_stack([np.ones(n), np.delete(X, j, axis=1)])
        rx = X[:, j] - others @ np.linalg.lstsq(others, X[:, j], rcond=None)[0]
        ry = y - others @ np.linalg.lstsq(others, y, rcond=None)[0]
        out[j] = (rx @ ry) / np.sqrt((rx @ rx) * (ry @ ry))
    return out
