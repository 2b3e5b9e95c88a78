"""Reduced dynamics of the planar FFSMS as arrays, Eq. (2-53) to Eq. (2-57).

    H(q) q'' + C*(q, q', h_CM) q' + g_h(q, h_CM) = tau          Eq. (2-56)

theta0 is cyclic and eliminated through the angular momentum h_CM (Routhian, Eq. (2-55)).
C is the Christoffel matrix of H, so H' - 2C is skew-symmetric; C_h = h_CM (W - W^T) with
W = d(0Dq^T / 0D)/dq is the gyroscopic part and g_h = (h_CM^2 / 2) d(1/0D)/dq, both zero
for h_CM = 0. The numbers are ``ffsms_drake.model.thesis_arm``'s closed forms (all derivatives
analytic); these functions give them as NumPy arrays, for floats or AutoDiffXd entries.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.common.checks import joint_vector
from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model


def scalars(v, name: str = "q") -> list:
    """The 3 entries of ``v`` as Python scalars: floats, or AutoDiffXd / symbolic as given."""
    v = joint_vector(v, name)
    return v.tolist() if v.dtype != object else list(v)


def as_array(values):
    """An array of ``values``: float unless an entry is not a number (AutoDiffXd)."""
    a = np.array(values, dtype=object)
    return a.astype(float) if all(isinstance(x, float) for x in a.ravel()) else a


def core(params: FFSMSParameters, q, qdot=None, h_cm=0.0) -> arm.Core:
    """The ``thesis_arm.Core`` of ``params`` at (q, q', h_CM), arrays or lists of 3 (q' default 0)."""
    u = (0.0, 0.0, 0.0) if qdot is None else scalars(qdot, "qdot")
    return arm.evaluate(arm.coefficients(params), *scalars(q), *u, h_cm)


def symmetric(H) -> np.ndarray:
    """The symmetric 3 x 3 matrix of (H11, H12, H13, H22, H23, H33) (``thesis_arm.Core.H``)."""
    H11, H12, H13, H22, H23, H33 = H
    return as_array([[H11, H12, H13], [H12, H22, H23], [H13, H23, H33]])


def _joint_rates(qdot):
    """Body rates relative to the base, (0, q1', q1' + q2', q1' + q2' + q3'): the direction of d/dt at fixed theta0."""
    u1, u2, u3 = qdot
    r2 = u1 + u2
    return (0.0, u1, r2, r2 + u3)


def reduced_terms(params: FFSMSParameters, q):
    """(H, dH, D, Dq, dD, dDq) at q: H (3x3) of Eq. (2-57), dH[k] = dH/dq_k (3x3x3),
    0D (scalar) and 0Dq (3,) of Eq. (2-29) with their q-derivatives dD (3,) and
    dDq[k] = d0Dq/dq_k (3x3)."""
    c = core(params, q)
    rows = [arm.star_rates(c, w)[:4] for w in arm.UNIT_RATES]
    return (symmetric(c.H), np.array([symmetric(arm.mass_matrix_rate(c, w)) for w in arm.UNIT_RATES]), c.D,
            as_array(c.Dq), as_array([r[0] for r in rows]), as_array([r[1:] for r in rows]))


def mass_matrix(params: FFSMSParameters, q) -> np.ndarray:
    """H(q) = 0Dqq - 0Dq^T 0D^-1 0Dq, Eq. (2-57), kg m^2."""
    return symmetric(core(params, q).H)


def coriolis_matrix(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> np.ndarray:
    """C*(q, q', h_CM) = C + C_h of Eq. (2-57), kg m^2 / s; q'^T (H' - 2C*) q' = 0.

    Column j of the Christoffel matrix C(q, q') is C(q, q') e_j, the polar form of the bias
    (``thesis_arm.polar_bias``); C_h from ``thesis_arm.gyroscopic``.
    """
    c = core(params, q, qdot)
    C = np.array([arm.polar_bias(c, e) for e in np.eye(3).tolist()]).T
    if h_cm != 0.0:
        C = C + np.array(arm.gyroscopic(c, h_cm))
    return C


def momentum_gradient_term(params: FFSMSParameters, q, h_cm: float = 0.0) -> np.ndarray:
    """g_h(q, h_CM) = (h_CM^2 / 2) d(1/0D)/dq of Eq. (2-56), N m."""
    return as_array(arm.momentum_gradient_term(core(params, q), h_cm))


def mass_matrix_dot(params: FFSMSParameters, q, qdot) -> np.ndarray:
    """dH/dt = sum_k dH/dq_k q'_k, kg m^2 / s."""
    return symmetric(arm.mass_matrix_rate(core(params, q), _joint_rates(scalars(qdot, "qdot"))))


def inverse_dynamics(params: FFSMSParameters, q, qdot, qddot, h_cm: float = 0.0) -> np.ndarray:
    """tau = H q'' + C* q' + g_h, Eq. (2-56), N m."""
    return as_array(arm.joint_torque(core(params, q, qdot, h_cm), scalars(qddot, "qddot")))


def forward_dynamics(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0) -> np.ndarray:
    """q'' = H^-1 (tau - C* q' - g_h), Eq. (2-56), rad/s^2."""
    return as_array(arm.rates(core(params, q, qdot, h_cm), scalars(tau, "tau"))[1:])


def kinetic_energy(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> float:
    """T = 1/2 q'^T H q' + h_CM^2 / (2 0D), J (Eq. (2-47) with theta0' eliminated)."""
    c = core(params, q)
    qdot = joint_vector(qdot, "qdot")
    return float(0.5 * qdot @ symmetric(c.H) @ qdot + 0.5 * h_cm**2 / c.D)


def state_rates(params: FFSMSParameters, q, qdot, tau, h_cm: float = 0.0):
    """(theta0', q'') of Eq. (2-28) and Eq. (2-56): q'' = H^-1 (tau - C* q' - g_h), floats,
    through the shared :class:`ffsms_drake.model.reduced_model.ReducedModel` (its memo)."""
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
