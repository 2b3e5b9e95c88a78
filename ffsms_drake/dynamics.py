"""Reduced dynamics of the planar FFSMS, Eqs. (2-53)-(2-57).

    H(q) q'' + C*(q, q', h_CM) q' + g_h(q, h_CM) = tau          (2-56)

theta0 is cyclic and eliminated through the angular momentum h_CM (Routhian,
Eq. (2-55)). C is built from the Christoffel symbols of H, so H' - 2C is
skew-symmetric; C_h = h_CM (W - W^T) with W = d(0Dq^T / 0D)/dq is the
gyroscopic part and g_h = (h_CM^2 / 2) d(1/0D)/dq, both zero for h_CM = 0.
All derivatives are analytic.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.inertia import generalized_inertia_and_derivatives
from ffsms_drake.kinematics import _as_q
from ffsms_drake.parameters import FFSMSParameters


def _H_star_and_derivatives(params: FFSMSParameters, q):
    """H* (4x4) of Eq. (2-48) and dH*/dq_k (3x4x4)."""
    return generalized_inertia_and_derivatives(params, q)


def reduced_terms(params: FFSMSParameters, q):
    """(H, dH, D, Dq, dD, dDq) at q: H (3x3) of Eq. (2-57), dH[k] = dH/dq_k (3x3x3),
    0D (scalar) and 0Dq (3,) of Eq. (2-29) with their q-derivatives dD (3,) and
    dDq[k] = d0Dq/dq_k (3x3)."""
    Hs, dHs = _H_star_and_derivatives(params, _as_q(q))
    D, Dq, Dqq = Hs[0, 0], Hs[0, 1:], Hs[1:, 1:]
    dD, dDq, dDqq = dHs[:, 0, 0], dHs[:, 0, 1:], dHs[:, 1:, 1:]
    H = Dqq - np.outer(Dq, Dq) / D  # Eq. (2-57)
    dH = (
        dDqq
        - (dDq[:, :, None] * Dq[None, None, :] + Dq[None, :, None] * dDq[:, None, :]) / D
        + np.outer(Dq, Dq)[None] * (dD / D**2)[:, None, None]
    )
    return H, dH, D, Dq, dD, dDq


def mass_matrix(params: FFSMSParameters, q) -> np.ndarray:
    """H(q) = 0Dqq - 0Dq^T 0D^-1 0Dq, Eq. (2-57), kg m^2."""
    Hs, _ = _H_star_and_derivatives(params, _as_q(q))
    D, Dq = Hs[0, 0], Hs[0, 1:]
    return Hs[1:, 1:] - np.outer(Dq, Dq) / D  # Eq. (2-57)


def _christoffel_C(dH: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """C_ij = sum_k Gamma_ijk q'_k with Gamma_ijk = (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) / 2."""
    t1 = np.einsum("kij,k->ij", dH, qdot)
    t2 = np.einsum("jik,k->ij", dH, qdot)
    t3 = np.einsum("ijk,k->ij", dH, qdot)
    return 0.5 * (t1 + t2 - t3)


def _gyroscopic(D, Dq, dD, dDq, h_cm):
    """C_h = h (W - W^T), W_ij = d(0Dq_i / 0D)/dq_j (Eq. (2-57))."""
    W = dDq.T / D - np.outer(Dq, dD) / D**2
    return h_cm * (W - W.T)


def coriolis_matrix(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> np.ndarray:
    """C*(q, q', h_CM) = C + C_h of Eq. (2-57), kg m^2 / s; q'^T (H' - 2C*) q' = 0."""
    qdot = _as_q(qdot, "qdot")
    H, dH, D, Dq, dD, dDq = reduced_terms(params, q)
    C = _christoffel_C(dH, qdot)
    if h_cm != 0.0:
        C = C + _gyroscopic(D, Dq, dD, dDq, h_cm)
    return C


def momentum_gradient_term(params: FFSMSParameters, q, h_cm: float = 0.0) -> np.ndarray:
    """g_h(q, h_CM) = (h_CM^2 / 2) d(1/0D)/dq of Eq. (2-56), N m."""
    _, _, D, _, dD, _ = reduced_terms(params, q)
    return -0.5 * h_cm**2 * dD / D**2


def mass_matrix_dot(params: FFSMSParameters, q, qdot) -> np.ndarray:
    """dH/dt = sum_k dH/dq_k q'_k, kg m^2 / s."""
    _, dH, *_ = reduced_terms(params, q)
    return np.einsum("kij,k->ij", dH, _as_q(qdot, "qdot"))


def inverse_dynamics(params: FFSMSParameters, q, qdot, qddot, h_cm: float = 0.0) -> np.ndarray:
    """tau = H q'' + C* q' + g_h, Eq. (2-56), N m."""
    H, dH, D, Dq, dD, dDq = reduced_terms(params, q)
    qdot = _as_q(qdot, "qdot")
    C = _christoffel_C(dH, qdot)
    g = np.zeros(3)
    if h_cm != 0.0:
        C = C + _gyroscopic(D, Dq, dD, dDq, h_cm)
        g = -0.5 * h_cm**2 * dD / D**2
    return H @ _as_q(qddot, "qddot") + C @ qdot + g


def forward_dynamics(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0) -> np.ndarray:
    """q'' = H^-1 (tau - C* q' - g_h), Eq. (2-56), rad/s^2."""
    H, dH, D, Dq, dD, dDq = reduced_terms(params, q)
    qdot = _as_q(qdot, "qdot")
    rhs = np.asarray(tau, dtype=float) - _christoffel_C(dH, qdot) @ qdot
    if h_cm != 0.0:
        rhs = rhs - _gyroscopic(D, Dq, dD, dDq, h_cm) @ qdot + 0.5 * h_cm**2 * dD / D**2
    return np.linalg.solve(H, rhs)


def kinetic_energy(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> float:
    """T = 1/2 q'^T H q' + h_CM^2 / (2 0D), J (Eq. (2-47) with theta0' eliminated)."""
    H, _, D, *_ = reduced_terms(params, q)
    qdot = _as_q(qdot, "qdot")
    return float(0.5 * qdot @ H @ qdot + 0.5 * h_cm**2 / D)


def state_rates(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0):
    """(theta0', q'') from one evaluation of H*: Eqs. (2-28) and (2-56).

    The hot path of the analytic plant. The Coriolis vector is formed as
    C q' = H' q' - 1/2 d(q'^T H q')/dq (the Christoffel form contracted with q'),
    expanded through H = 0Dqq - 0Dq^T 0Dq / 0D so that no 3x3x3 array is built.
    """
    Hs, dHs = generalized_inertia_and_derivatives(params, q)
    D, Dq = Hs[0, 0], Hs[0, 1:]
    dD, dDq, dDqq = dHs[:, 0, 0], dHs[:, 0, 1:], dHs[:, 1:, 1:]
    u = Dq @ qdot
    H = Hs[1:, 1:] - np.outer(Dq, Dq) / D  # Eq. (2-57)
    Ddot = qdot @ dD
    Ddot_q = qdot @ dDq
    Ddot_qq = (qdot @ dDqq.reshape(3, 9)).reshape(3, 3)
    Hdot_qd = Ddot_qq @ qdot - Ddot_q * (u / D) - Dq * ((Ddot_q @ qdot) / D) + Dq * (u * Ddot / D**2)
    grad = (dDqq @ qdot) @ qdot - 2.0 * (dDq @ qdot) * (u / D) + dD * (u / D) ** 2
    rhs = np.asarray(tau, dtype=float) - (Hdot_qd - 0.5 * grad)
    if h_cm != 0.0:
        W = dDq.T / D - np.outer(Dq, dD) / D**2
        rhs = rhs - h_cm * ((W - W.T) @ qdot) + 0.5 * h_cm**2 * dD / D**2
    return (h_cm - u) / D, np.linalg.solve(H, rhs)
