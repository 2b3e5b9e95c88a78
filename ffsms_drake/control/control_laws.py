"""Model-based PD / PID / PD + MPC control laws in joint and Cartesian space (Chapter 4).

The gains of Eq. (4-29), Eq. (4-33) and the bracket ``commanded_acceleration`` are what
the Drake systems in ``ffsms_drake.systems.controllers`` use, with the model
terms of ``ffsms_drake.model.reduced_model``. ``cartesian_terms`` / ``cartesian_torque``
are the array form of the Cartesian law, Eq. (4-19) to Eq. (4-20), built on the Christoffel
references of ``dynamics``, against which the tests check the systems.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ffsms_drake.model.dynamics import coriolis_times, reduced_terms
from ffsms_drake.model.kinematics import jacobian_star_and_dot, rotation, rotation_dot
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.signals import QDOT, THETA0, THETA0DOT, XDOT, Q, X


def commanded_acceleration(gains, desired, x, xdot, integral=None, u_mpc=None):
    """x_d'' + K_D (x_d' - x') + K_P (x_d - x) [+ K_I int e] [+ u_MPC], per axis: a 3-tuple.

    The bracket of Eq. (4-3), Eq. (4-6), Eq. (4-8) and Eq. (4-20), Eq. (4-23), Eq. (4-25).
    ``desired`` is [x_d, x_d', x_d''] (9 entries); ``x``, ``xdot``, ``integral``
    and ``u_mpc`` have 3. Entries may be floats or arrays (one value per
    ensemble member): the operations are elementwise, in this fixed order.
    """
    (kp1, kp2, kp3), (kd1, kd2, kd3) = gains.kp, gains.kd
    d = desired
    a1 = d[6] + kd1 * (d[3] - xdot[0]) + kp1 * (d[0] - x[0])
    a2 = d[7] + kd2 * (d[4] - xdot[1]) + kp2 * (d[1] - x[1])
    a3 = d[8] + kd3 * (d[5] - xdot[2]) + kp3 * (d[2] - x[2])
    if integral is not None:
        ki1, ki2, ki3 = gains.ki
        a1, a2, a3 = a1 + ki1 * integral[0], a2 + ki2 * integral[1], a3 + ki3 * integral[2]
    if u_mpc is not None:
        a1, a2, a3 = a1 + u_mpc[0], a2 + u_mpc[1], a3 + u_mpc[2]
    return a1, a2, a3


def model_based_torque(model, gains, space, desired, measured, integral=None, u_mpc=None,
                       h_cm: float = 0.0, check_det=None):
    """The model-based torque of Chapter 4 from the law's inputs, a 3-tuple (N m).

    Joint space: tau = H^ a_cmd + C^* q' + g^_h, Eq. (4-3), Eq. (4-6), Eq. (4-8).
    Cartesian space: tau = J^T [H_x^ a_cmd + C_x^* x'], Eq. (4-19), Eq. (4-20), Eq. (4-23), Eq. (4-25)
    (derived for h_CM = 0, so ``h_cm`` is not used there).

    The single torque-law systems, the ensemble's and the recomputation of a
    run's torque from its logs all call this, so they agree bit for bit.

    Args:
        model: the controller's ``ReducedModel``.
        gains: ControlGains.
        space: "joint" or "cartesian".
        desired: [x_d, x_d', x_d''] (9 entries); measured: the 14 signals of
            Section 4.4; integral, u_mpc: 3 entries or None. Entries are floats,
            or arrays (one value per ensemble member or per time sample).
        check_det: optional callable given det J* (Cartesian) before the
            torque is formed, to stop at a dynamic singularity.
    """
    y = measured
    q, qdot = y[Q], y[QDOT]
    if space == "joint":
        a = commanded_acceleration(gains, desired, q, qdot, integral, u_mpc)
        return model.joint_torque(q, qdot, a, h_cm)  # Eq. (4-3)
    jac = model.jacobian_star_and_dot(q, qdot)  # J* and J*', Eq. (2-37), Eq. (2-38)
    if check_det is not None:
        check_det(jac[2])
    xdot = y[XDOT]
    a = commanded_acceleration(gains, desired, y[X], xdot, integral, u_mpc)
    return model.cartesian_torque(jac, q, qdot, y[THETA0], y[THETA0DOT], a, xdot)  # Eq. (4-20)


@dataclasses.dataclass(frozen=True)
class CartesianTerms:
    """Model quantities of the transpose-Jacobian law at one measured state.

    J = R0(theta0) J* (Eq. (4-13)), its inverse and time derivative, det J* (Eq. (2-38)),
    H and, through dH, C* (Eq. (2-57)) of the controller's model (``coriolis_times``).
    """

    J: np.ndarray
    J_inv: np.ndarray
    J_dot: np.ndarray
    det_J_star: float
    H: np.ndarray
    dH: np.ndarray  # dH/dq_k, for C*(q, q') products
    qdot: np.ndarray


def _inv3(M):
    """(M^-1, det M) of a 3x3 matrix by its adjugate (scalars: faster than LAPACK at this size)."""
    (a, b, c), (d, e, f), (g, h, i) = M.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    adj = np.array([[A, c * h - b * i, b * f - c * e],
                    [B, a * i - c * g, c * d - a * f],
                    [C, b * g - a * h, a * e - b * d]])
    return adj / det, det


def cartesian_terms(params: FFSMSParameters, q, qdot, theta0, theta0dot):
    """:class:`CartesianTerms` at a measured state (array form, the tests' reference).

    The Cartesian dynamics, Eq. (4-18), are derived for h_CM = 0 (Section 4.3.1).
    """
    terms = reduced_terms(params, q)
    Js, Js_dot = jacobian_star_and_dot(params, q, qdot)
    R = rotation(theta0)
    Js_inv, det = _inv3(Js)  # det J = det J* since det R0 = 1
    return CartesianTerms(
        J=R @ Js,
        J_inv=Js_inv @ R.T,
        J_dot=rotation_dot(theta0, theta0dot) @ Js + R @ Js_dot,
        det_J_star=det,
        H=terms[0],
        dH=terms[1],
        qdot=qdot,
    )


def cartesian_torque(terms: CartesianTerms, a_cmd, xdot):
    """tau = J^T f with f = H_x a_cmd + C_x* x', Eq. (4-19) to Eq. (4-20).

    With H_x = J^-T H J^-1 and C_x* = J^-T (C* - H J^-1 J') J^-1 this is
    tau = H J^-1 (a_cmd - J' J^-1 x') + C* J^-1 x', evaluated with J^-1 once
    instead of forming H_x, C_x* and J^-T.
    """
    qdot_hat = terms.J_inv @ xdot  # J^-1 x', Eq. (4-15)
    qddot_cmd = terms.J_inv @ (a_cmd - terms.J_dot @ qdot_hat)  # Eq. (4-17)
    return terms.H @ qddot_cmd + coriolis_times(terms.dH, terms.qdot, qdot_hat)
