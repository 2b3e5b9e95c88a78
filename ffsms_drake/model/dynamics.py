"""Reduced dynamics of the planar FFSMS, Eq. (2-53) to Eq. (2-57).

    H(q) q'' + C*(q, q', h_CM) q' + g_h(q, h_CM) = tau          Eq. (2-56)

theta0 is cyclic and eliminated through the angular momentum h_CM (Routhian,
Eq. (2-55)). C is built from the Christoffel symbols of H, so H' - 2C is
skew-symmetric; C_h = h_CM (W - W^T) with W = d(0Dq^T / 0D)/dq is the
gyroscopic part and g_h = (h_CM^2 / 2) d(1/0D)/dq, both zero for h_CM = 0.
All derivatives are analytic.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.common.checks import joint_vector
from ffsms_drake.model.inertia import generalized_inertia_and_derivatives
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model


def reduced_terms(params: FFSMSParameters, q):
    """(H, dH, D, Dq, dD, dDq) at q: H (3x3) of Eq. (2-57), dH[k] = dH/dq_k (3x3x3),
    0D (scalar) and 0Dq (3,) of Eq. (2-29) with their q-derivatives dD (3,) and
    dDq[k] = d0Dq/dq_k (3x3)."""
    Hs, dHs = generalized_inertia_and_derivatives(params, joint_vector(q))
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
    Hs, _ = generalized_inertia_and_derivatives(params, joint_vector(q))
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


def coriolis_from_terms(terms, qdot, h_cm: float = 0.0) -> np.ndarray:
    """C* of Eq. (2-57) from ``reduced_terms`` output (to share one evaluation)."""
    H, dH, D, Dq, dD, dDq = terms
    C = _christoffel_C(dH, qdot)
    if h_cm != 0.0:
        C = C + _gyroscopic(D, Dq, dD, dDq, h_cm)
    return C


def _g_h(terms, h_cm: float) -> np.ndarray:
    """g_h = (h_CM^2 / 2) d(1/0D)/dq of Eq. (2-56) from ``reduced_terms`` output."""
    _, _, D, _, dD, _ = terms
    return -0.5 * h_cm**2 * dD / D**2


def coriolis_matrix(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> np.ndarray:
    """C*(q, q', h_CM) = C + C_h of Eq. (2-57), kg m^2 / s; q'^T (H' - 2C*) q' = 0."""
    return coriolis_from_terms(reduced_terms(params, q), joint_vector(qdot, "qdot"), h_cm)


def momentum_gradient_term(params: FFSMSParameters, q, h_cm: float = 0.0) -> np.ndarray:
    """g_h(q, h_CM) = (h_CM^2 / 2) d(1/0D)/dq of Eq. (2-56), N m."""
    return _g_h(reduced_terms(params, q), h_cm)


def mass_matrix_dot(params: FFSMSParameters, q, qdot) -> np.ndarray:
    """dH/dt = sum_k dH/dq_k q'_k, kg m^2 / s."""
    _, dH, *_ = reduced_terms(params, q)
    return np.einsum("kij,k->ij", dH, joint_vector(qdot, "qdot"))


def _reference_bias(terms, qdot, h_cm):
    """C* q' + g_h from the Christoffel form (the reference ``state_rates`` is tested against)."""
    return coriolis_from_terms(terms, qdot, h_cm) @ qdot + _g_h(terms, h_cm)


def inverse_dynamics(params: FFSMSParameters, q, qdot, qddot, h_cm: float = 0.0) -> np.ndarray:
    """tau = H q'' + C* q' + g_h, Eq. (2-56), N m."""
    terms = reduced_terms(params, q)
    return terms[0] @ joint_vector(qddot, "qddot") + _reference_bias(terms, joint_vector(qdot, "qdot"), h_cm)


def forward_dynamics(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0) -> np.ndarray:
    """q'' = H^-1 (tau - C* q' - g_h), Eq. (2-56), rad/s^2."""
    terms = reduced_terms(params, q)
    rhs = np.asarray(tau, dtype=float) - _reference_bias(terms, joint_vector(qdot, "qdot"), h_cm)
    return np.linalg.solve(terms[0], rhs)


def kinetic_energy(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> float:
    """T = 1/2 q'^T H q' + h_CM^2 / (2 0D), J (Eq. (2-47) with theta0' eliminated)."""
    H, _, D, *_ = reduced_terms(params, q)
    qdot = joint_vector(qdot, "qdot")
    return float(0.5 * qdot @ H @ qdot + 0.5 * h_cm**2 / D)


def state_rates(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0):
    """(theta0', q'') of Eq. (2-28) and Eq. (2-56): q'' = H^-1 (tau - C* q' - g_h).

    Floats; evaluated by :class:`ffsms_drake.model.reduced_model.ReducedModel` (the
    Euler-Lagrange bias in absolute body angles, reduced by the conserved
    momentum). The tests check it against the Christoffel form of C* with C_h
    and g_h (``forward_dynamics``).
    """
    tau = np.asarray(tau, dtype=float).reshape(3).tolist()
    th0dot, *qddot = reduced_model(params).rates(
        joint_vector(q).tolist(), joint_vector(qdot, "qdot").tolist(), tau, float(h_cm))
    return th0dot, np.array(qddot)


def coriolis_times(dH: np.ndarray, qdot, v) -> np.ndarray:
    """C(q, q') v with C the Christoffel matrix of H, from dH[k] = dH/dq_k, no einsum.

    (C v)_i = 1/2 [(H' v)_i + (sum_j v_j dH/dq_j q')_i - v^T (dH/dq_i) q'].
    """
    dHv = dH @ v
    dHq = dH @ qdot
    return 0.5 * (qdot @ dHv + v @ dHq - dHq @ v)
