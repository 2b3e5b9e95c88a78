"""The thesis's error model sampled for the discrete Laguerre MPC: ZOH, Wang's augmentation, design.

``error_model_discrete`` is the exact zero-order-hold model of e'' + K_D e' + K_P e = -u_MPC,
``augment_discrete`` Wang's augmented model x = [Delta x_m; y] with input Delta u, and
``error_model_discrete_design`` the discrete Laguerre MPC on the two (Q = C^T C).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.design import check_ab, check_matrix, error_model
from ffsms_drake.mpc.discrete_laguerre_design import (
    DiscreteLaguerreMPCDesign,
    design_discrete_laguerre_mpc,
)


def error_model_discrete(kp: float, kd: float, Ts: float):
    """Zero-order-hold discretisation of the thesis's per-axis error model.

    The continuous model ``ffsms_drake.mpc.design.error_model(kp, kd)``, x_m = [e, e'],
    e'' + K_D e' + K_P e = -u_MPC, with u_MPC constant over each sample:
    [[A_d, B_d], [0, I]] = expm([[A_m, B_m], [0, 0]] Ts) (exact, not an approximation).

    Args:
        kp: K_P (1/s^2); kd: K_D (1/s); Ts: sample period (s), > 0.

    Returns:
        (A_d, B_d, C_d) with shapes (2, 2), (2, 1), (1, 2); C_d = [1, 0] (the output e).
    """
    Ts = positive("Ts", Ts)
    A_m, B_m, C_m = error_model(kp, kd)
    M = np.zeros((3, 3))
    M[:2, :2] = A_m
    M[:2, 2:] = B_m
    F = scipy.linalg.expm(M * Ts)
    return F[:2, :2].copy(), F[:2, 2:].copy(), C_m.copy()


def augment_discrete(A_m, B_m, C_m):
    """Wang's augmented model with an embedded integrator (Wang Chapter 1, used in Chapter 3).

    x(k) = [Delta x_m(k); y(k)] with Delta x_m(k) = x_m(k) - x_m(k - 1), input Delta u(k):

        A = [[A_m, 0], [C_m A_m, I]],   B = [[B_m], [C_m B_m]],   C = [0, I].

    Args:
        A_m: (n1, n1); B_m: (n1, m) (a vector is one column); C_m: (q, n1) (a vector is one row).

    Returns:
        (A, B, C) with shapes (n1+q, n1+q), (n1+q, m), (q, n1+q).
    """
    A_m, B_m = check_ab(A_m, B_m, "A_m", "B_m")
    n1 = A_m.shape[0]
    C_m = check_matrix("C_m", C_m, row=True)
    if C_m.shape[1] != n1:
        raise ValueError(f"C_m must have {n1} columns, got shape {C_m.shape}")
    q = C_m.shape[0]
    A = np.block([[A_m, np.zeros((n1, q))], [C_m @ A_m, np.eye(q)]])
    B = np.vstack([B_m, C_m @ B_m])
    C = np.hstack([np.zeros((q, n1)), np.eye(q)])
    return A, B, C


def check_incremental_error_design(design) -> None:
    """Raise ValueError unless ``design`` is single-input on Wang's augmented error model.

    That is x = [Delta e, Delta e', e] with input Delta u, the structure ``augment_discrete``
    gives a 2-state model whose output is its first state: A[:2, 2] = 0, A[2] = [A[0, :2], 1],
    B[2] = B[0] (``error_model_discrete_design`` builds one).
    """
    if not isinstance(design, DiscreteLaguerreMPCDesign):
        raise ValueError("design must be a DiscreteLaguerreMPCDesign")
    A, B = design.A, design.B
    ok = (
        A.shape == (3, 3)
        and B.shape == (3, 1)
        and A[0, 2] == 0.0
        and A[1, 2] == 0.0
        and A[2, 2] == 1.0
        and A[2, 0] == A[0, 0]
        and A[2, 1] == A[0, 1]
        and B[2, 0] == B[0, 0]
        and B[1, 0] != 0.0
    )
    if not ok:
        raise ValueError(
            "design must be single-input on x = [Delta e, Delta e', e] with input Delta u "
            "(augment_discrete of a 2-state model with output e)"
        )


def error_model_discrete_design(kp: float, kd: float, Ts: float, *, a=None, N=10, Tp=6.0,
                                R=1e-6, Np=None) -> DiscreteLaguerreMPCDesign:
    """The discrete Laguerre MPC on the augmented ZOH error model x = [Delta e, Delta e', e].

    The discrete counterpart of ``ffsms_drake.mpc.design.error_model_design``: Wang's augmented
    model (``augment_discrete``) on ``error_model_discrete(kp, kd, Ts)``, input Delta u,
    Q = C^T C (only e weighted, as the continuous design).

    Args:
        kp, kd: the PD gains (1/s^2, 1/s).
        Ts: sample period (s).
        a: Laguerre pole, 0 <= a < 1, or None for the dominant discrete LQR pole.
        N: number of Laguerre terms.
        Tp: prediction horizon (s), used when Np is None: Np = ceil(Tp / Ts).
        R: weight on the control derivative in the continuous design's units (1e-6 there);
            the weight on Delta u is R / Ts^2, since sum_k (Delta u / Ts)^2 Ts R against
            sum_k e^2 Ts is that ratio (the continuous cost's Riemann sum, up to the factor Ts
            common to both terms).
        Np: prediction horizon in samples (overrides Tp).
    """
    Ts = positive("Ts", Ts)
    r = positive("R", R)
    if Np is None:
        Np = max(1, math.ceil(positive("Tp", Tp) / Ts - 1e-9))
    A, B, C = augment_discrete(*error_model_discrete(kp, kd, Ts))
    return design_discrete_laguerre_mpc(A, B, C.T @ C, r / Ts**2, a, N, Np, Ts=Ts)
