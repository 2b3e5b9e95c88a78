"""The discrete Laguerre network of Wang Chapter 3: A_l, L(0), the functions L(k), their Gram.

L(k + 1) = A_l L(k) with A_l lower triangular Toeplitz (a on the diagonal, (-a)^(i-j-1) beta
below it) and L(0) = sqrt(beta) [1, -a, ..., (-a)^(N-1)], beta = 1 - a^2; see
``ffsms_drake.mpc.discrete_laguerre`` for the MPC built on it.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg


def _check_aN(a, N):
    """Validate a scalar pole a (0 <= a < 1) and N (integer >= 1); return (float, int)."""
    try:
        a_f = float(a)
    except (TypeError, ValueError):
        raise ValueError(f"a must be a number in [0, 1), got {a!r}") from None
    if not (0.0 <= a_f < 1.0):  # also rejects NaN
        raise ValueError(f"a must lie in [0, 1), got {a!r}")
    if isinstance(N, (bool, np.bool_)) or not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"N must be an integer >= 1, got {N!r}")
    return a_f, int(N)


def laguerre_network(a, N):
    """(A_l, L(0)) of the discrete Laguerre network with pole a and N terms (Wang's ``lagd``).

    Args:
        a: the pole, 0 <= a < 1.
        N: the number of functions, >= 1.

    Returns:
        A_l, shape (N, N): a on the diagonal, (-a)^(i-j-1) (1 - a^2) below it;
        L0, shape (N,): sqrt(1 - a^2) [1, -a, ..., (-a)^(N-1)].
    """
    a, N = _check_aN(a, N)
    beta = 1.0 - a * a
    powers = (-a) ** np.arange(N)  # 1, -a, a^2, ...
    col = np.concatenate([[a], beta * powers[: N - 1]])  # first column of A_l
    A_l = scipy.linalg.toeplitz(col, np.zeros(N))  # lower triangular: the row is zero past [0, 0]
    return A_l, math.sqrt(beta) * powers


def laguerre_functions(a, N, K):
    """L(k) for k = 0 .. K-1 by the recursion L(k + 1) = A_l L(k); shape (K, N)."""
    A_l, L0 = laguerre_network(a, N)
    if isinstance(K, (bool, np.bool_)) or not isinstance(K, (int, np.integer)) or K < 1:
        raise ValueError(f"K must be an integer >= 1, got {K!r}")
    out = np.empty((int(K), L0.size))
    out[0] = L0
    for k in range(1, int(K)):
        out[k] = A_l @ out[k - 1]
    return out


def network_gram(a, N):
    """A_l A_l^T + L(0) L(0)^T: the identity exactly when the network is orthonormal.

    G = sum_{k >= 0} L(k) L(k)^T is the unique solution of G = A_l G A_l^T + L(0) L(0)^T
    (A_l is stable), so G = I if and only if this matrix is I.
    """
    A_l, L0 = laguerre_network(a, N)
    return A_l @ A_l.T + np.outer(L0, L0)


def _cross_gram(Ai, li, Aj, lj):
    """sum_{k >= 0} Ai^k li lj^T (Aj^T)^k by doubling (both networks contract: ||A_l|| <= 1)."""
    X = np.outer(li, lj)
    P, Pt = Ai.copy(), Aj.copy()
    for _ in range(80):  # 2^80 terms; stops long before for any a < 1 - 1e-15
        X = X + P @ X @ Pt.T
        if max(np.abs(P).max(), np.abs(Pt).max()) < 1e-17:
            break
        P, Pt = P @ P, Pt @ Pt
    return X
