"""Continuous-time Laguerre network, Eq. (3-14).

The network L(t) = exp(A_p t) L(0) stacks the first N Laguerre functions
l_k(t) = sqrt(2 p) exp(-p t) Lag_{k-1}(2 p t), which are orthonormal on
[0, inf) (Eq. (3-8)). Time t is in s and the scaling factor p in 1/s; l_k has
units of s^-1/2.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ffsms_drake.common.checks import positive


def _check(p, N):
    """Validate (p, N) and return them as (float, int)."""
    p = positive("p", p)
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"N must be an integer >= 1, got {N!r}")
    return p, int(N)


def A_p(p, N) -> np.ndarray:
    """The N x N lower-triangular generator A_p of Eq. (3-14), units 1/s.

    Args:
        p: time scaling factor (1/s), > 0.
        N: number of Laguerre functions, >= 1.
    """
    p, N = _check(p, N)
    # Eq. (3-14): -p on the diagonal, -2p everywhere below it.
    return -p * np.eye(N) - 2.0 * p * np.tril(np.ones((N, N)), -1)


def L0(p, N) -> np.ndarray:
    """The initial condition L(0) = sqrt(2p) [1 ... 1]^T of Eq. (3-14), shape (N,)."""
    p, N = _check(p, N)
    return np.full(N, np.sqrt(2.0 * p))  # Eq. (3-14)


def L(t, p, N) -> np.ndarray:
    """The Laguerre network L(t) = exp(A_p t) L(0), Eq. (3-14).

    Args:
        t: time (s), scalar or 1-D array, t >= 0.
        p: time scaling factor (1/s).
        N: number of functions.

    Returns:
        shape (N,) for scalar t, else (len(t), N); units s^-1/2.
    """
    Ap = A_p(p, N)
    l0 = L0(p, N)
    t_arr = np.asarray(t, dtype=float)
    if np.any(t_arr < 0) or not np.all(np.isfinite(t_arr)):
        raise ValueError("t must be finite and >= 0")
    if t_arr.ndim == 0:
        return scipy.linalg.expm(Ap * float(t_arr)) @ l0
    if t_arr.ndim != 1:
        raise ValueError(f"t must be a scalar or 1-D array, got shape {t_arr.shape}")
    return np.array([scipy.linalg.expm(Ap * ti) @ l0 for ti in t_arr])


def gram(p, N) -> np.ndarray:
    """int_0^inf L(t) L(t)^T dt from the Lyapunov equation A_p X + X A_p^T + L0 L0^T = 0.

    Equal to the identity for an orthonormal network (Eq. (3-8)); exposed so
    that orthonormality can be checked without quadrature.
    """
    Ap = A_p(p, N)
    l0 = L0(p, N)
    return scipy.linalg.solve_continuous_lyapunov(Ap, -np.outer(l0, l0))
