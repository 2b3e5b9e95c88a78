"""Constraints of the discrete Laguerre MPC as rows on eta, and the constrained step (Hildreth).

Input, cumulative-input and state limits are linear in eta (A_cons eta <= b);
``solve_constrained`` solves min 1/2 eta^T Omega eta + eta^T Psi x subject to them with
``ffsms_drake.mpc.qp.hildreth``, as Wang does.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.mpc.design import check_matrix
from ffsms_drake.mpc.discrete_laguerre_design import (
    DiscreteLaguerreMPCDesign,
    _positive_int,
    _vector,
)
from ffsms_drake.mpc.qp import QPResult, hildreth


def input_constraints(design: DiscreteLaguerreMPCDesign, lower, upper, samples: int = 1):
    """Rows on the model's input at the first samples, v(k_i + i) = L(i)^T eta, i < samples.

    Wang's Delta u limits (her ``Mdu``) on the augmented model; amplitude limits on a plain
    model. The rows do not depend on the state.

    Args:
        design: the design.
        lower, upper: limits per input (scalars broadcast); +-inf for none.
        samples: number of samples constrained (Wang's Nc for the constraints), >= 1.

    Returns:
        (A_cons, b) with A_cons eta <= b; rows with an infinite bound are left out.
    """
    lo, hi = _limits(design.m, lower, upper)
    samples = _positive_int("samples", samples)
    G = np.vstack([design.L_rows(i) for i in range(samples)])
    return _rows(G, np.tile(hi, samples), np.tile(-lo, samples))


def cumulative_input_constraints(design: DiscreteLaguerreMPCDesign, u_prev, lower, upper,
                                 samples: int = 1):
    """Rows on u(k_i + i) = u(k_i - 1) + sum_{j=0}^{i} L(j)^T eta, i < samples (Wang Chapter 3).

    For Wang's augmented model, whose input is Delta u: amplitude limits on u.

    Args:
        design: the design.
        u_prev: u(k_i - 1), one entry per input.
        lower, upper: limits on u per input; +-inf for none.
        samples: number of samples constrained, >= 1.

    Returns:
        (A_cons, b) with A_cons eta <= b.
    """
    lo, hi = _limits(design.m, lower, upper)
    u_prev = _vector("u_prev", u_prev, design.m)
    if not np.all(np.isfinite(u_prev)):
        raise ValueError("u_prev must be finite")
    samples = _positive_int("samples", samples)
    rows, acc = [], np.zeros_like(design.L0)
    for i in range(samples):
        acc = acc + design.L_rows(i)
        rows.append(acc)
    G = np.vstack(rows)
    return _rows(G, np.tile(hi - u_prev, samples), np.tile(-(lo - u_prev), samples))


def state_constraints(design: DiscreteLaguerreMPCDesign, x, C, lower, upper, steps=(1,)):
    """Rows on z = C x(k_i + m | k_i) = C A^m x(k_i) + C phi(m)^T eta for m in ``steps``.

    Args:
        design: the design.
        x: x(k_i), shape (n,).
        C: (p, n) matrix of the limited combination (a vector is one row).
        lower, upper: limits per row of C; +-inf for none.
        steps: the prediction steps m >= 1 constrained.

    Returns:
        (A_cons, b) with A_cons eta <= b.
    """
    x = design._x(x)
    C = check_matrix("C", C, row=True)
    if C.shape[1] != design.n:
        raise ValueError(f"C must have {design.n} columns, got shape {C.shape}")
    lo, hi = _limits(C.shape[0], lower, upper)
    steps = [_positive_int("steps", s) for s in np.atleast_1d(steps).tolist()]
    if not steps:
        raise ValueError("steps must not be empty")
    n = design.n
    Gs, up, dn = [], [], []
    for s in steps:
        Sm = np.linalg.matrix_power(design.S, s)
        free = C @ (Sm[:n, :n] @ x)  # C A^m x
        Gs.append(C @ Sm[:n, n:])  # C phi(m)^T
        up.append(hi - free)
        dn.append(-(lo - free))
    return _rows(np.vstack(Gs), np.concatenate(up), np.concatenate(dn))


def solve_constrained(design: DiscreteLaguerreMPCDesign, x, A_cons, b, *, tol: float = 1e-10,
                      max_iter: int = 1000) -> QPResult:
    """min eta^T Omega eta + 2 eta^T Psi x subject to A_cons eta <= b, by Hildreth's procedure.

    ``ffsms_drake.mpc.qp.hildreth`` with E = Omega, f = Psi x and E^-1 = Omega^-1; when the
    unconstrained eta meets every row it is returned unchanged (0 iterations).
    """
    x = design._x(x)
    return hildreth(design.Omega, design.Psi @ x, A_cons, b, tol=tol, max_iter=max_iter,
                    E_inv=design.Omega_inv)


def _rows(G, b_up, b_dn):
    """G eta <= b_up and -G eta <= b_dn as one (A_cons, b), rows with infinite bounds left out."""
    up, dn = np.isfinite(b_up), np.isfinite(b_dn)
    return np.vstack([G[up], -G[dn]]), np.concatenate([b_up[up], b_dn[dn]])


def _limits(size, lower, upper):
    lo = _vector("lower", lower, size)
    hi = _vector("upper", upper, size)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        raise ValueError("lower and upper must not be NaN")
    if np.any(lo > hi):
        raise ValueError(f"lower must be <= upper, got {lo} and {hi}")
    return lo, hi
