"""Kinematics and differential kinematics of the planar FFSMS (Sections 2.2-2.3).

Angles in radians. Positions are of the end-effector relative to the system CM,
which is the inertial origin under zero linear momentum (Eq. (2-8)).
``q = (q1, q2, q3)``; ``theta0`` is the base attitude. The closed forms are
``ffsms_drake.model.thesis_arm``'s; these functions give them as NumPy arrays (floats or
AutoDiffXd entries), and add the inverse kinematics of Eq. (2-11) to Eq. (2-13).
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.common.checks import joint_vector
from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.barycentric import end_effector_lengths
from ffsms_drake.model.dynamics import as_array, core, scalars
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.model.signals import XDOT


class UnreachablePoseError(ValueError):
    """The requested end-effector pose has no inverse-kinematics solution."""


def rotation(theta0: float) -> np.ndarray:
    """R0(theta0) of Eq. (2-1) extended with the orientation row, as in Eq. (4-13)."""
    c, s = np.cos(theta0), np.sin(theta0)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def end_effector_pose(params: FFSMSParameters, q, theta0: float = 0.0) -> np.ndarray:
    """[x_E, y_E, theta_E] of Eq. (2-9), m and rad, relative to the system CM."""
    q = scalars(q)
    return as_array(arm.end_effector_pose(arm.coefficients(params), core(params, q), theta0, q))


def barycenter_link3(params: FFSMSParameters, q, theta0: float = 0.0) -> np.ndarray:
    """Position of the barycenter of link 3 (end-effector less its d-term), m (Eq. (2-44))."""
    x, y, th = end_effector_pose(params, q, theta0)
    d = arm.coefficients(params).e[3]
    return np.array([x - d * np.cos(th), y - d * np.sin(th)])


def inverse_kinematics(params: FFSMSParameters, pose, theta0: float = 0.0, elbow: int = 1):
    """Joint angles reaching ``pose`` = [x_E, y_E, theta_E] for a given base attitude.

    Eq. (2-11) to Eq. (2-13). ``elbow = +1`` takes sin(q2) >= 0, ``-1`` the other
    branch. q1 and q2 are returned in (-pi, pi]; q3 absorbs the rest of
    theta_E, so theta_E keeps its winding.

    Raises:
        UnreachablePoseError: |cos q2| > 1, the pose lies outside the annulus
            the arm can reach for this theta0.
        ValueError: elbow not +1 or -1, or pose not 3 finite numbers.
    """
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be 3 finite numbers [x_E, y_E, theta_E], got {pose!r}")
    a, b, c, d = end_effector_lengths(params)
    x, y, thE = pose
    # Wrist point: the end-effector less the a- and d-terms of Eq. (2-9).
    X = x - a * np.cos(theta0) - d * np.cos(thE)
    Y = y - a * np.sin(theta0) - d * np.sin(thE)
    c2 = (X**2 + Y**2 - b**2 - c**2) / (2 * b * c)  # Eq. (2-11)
    if abs(c2) > 1.0 + 1e-12:
        raise UnreachablePoseError(
            f"pose (x_E={x:.6g} m, y_E={y:.6g} m, theta_E={np.degrees(thE):.6g} deg) is "
            f"unreachable with theta0={np.degrees(theta0):.6g} deg: cos(q2) = {c2:.6g} "
            f"(wrist distance {np.hypot(X, Y):.6g} m outside [{abs(b - c):.6g}, {b + c:.6g}] m)"
        )
    c2 = min(1.0, max(-1.0, c2))
    s2 = elbow * np.sqrt(1.0 - c2**2)
    A_kin, B_kin = c * s2, b + c * c2  # Eq. (2-12)
    den = b**2 + c**2 + 2 * b * c * c2
    s01 = -(A_kin * X - B_kin * Y) / den  # Eq. (2-11)
    c01 = (A_kin * Y + B_kin * X) / den
    q2 = np.arctan2(s2, c2)  # Eq. (2-13)
    q1 = np.arctan2(s01, c01) - theta0
    q1 = (q1 + np.pi) % (2 * np.pi) - np.pi
    q3 = thE - theta0 - q1 - q2
    return np.array([q1, q2, q3])


def generalized_inertia(params: FFSMSParameters, q) -> np.ndarray:
    """H*(q) of Eq. (2-48), 4 x 4, in the coordinates [theta0, q1, q2, q3]."""
    D, D1, D2, D3, H11, H12, H13, H22, H23, H33 = arm.generalized_inertia(arm.coefficients(params), core(params, q))
    return as_array([[D, D1, D2, D3], [D1, H11, H12, H13], [D2, H12, H22, H23], [D3, H13, H23, H33]])


def momentum_terms(params: FFSMSParameters, q):
    """(0D, 0Dq) of Eq. (2-29): h_CM = 0D theta0' + 0Dq q' (Eq. (2-28)); kg m^2."""
    c = core(params, q)
    return c.D, as_array(c.Dq)


def base_rate(params: FFSMSParameters, q, qdot, h_cm: float = 0.0) -> float:
    """theta0' = (h_CM - 0Dq q') / 0D, rad/s (Eq. (2-28) solved for theta0')."""
    return float(core(params, q, np.asarray(qdot, dtype=float), h_cm).th0d)


def generalized_jacobian(params: FFSMSParameters, q) -> np.ndarray:
    """J*(q) of Eq. (2-37), 3 x 3: end-effector rates in the base frame = J* q' (h_CM = 0)."""
    Js = arm.jacobian_star_and_dot(arm.coefficients(params), core(params, q), (0.0, 0.0, 0.0))[0]
    return as_array(Js).reshape(3, 3)


def det_generalized_jacobian(params: FFSMSParameters, q) -> float:
    """det J* by the closed form of Eq. (2-38): j* / 0D, m^2."""
    return arm.det_J_star(arm.coefficients(params), core(params, q))  # Eq. (2-38)


def j_star(params: FFSMSParameters, q) -> float:
    """j* of Eq. (2-39): the numerator of det J*, zero exactly on dynamic singularities."""
    return arm.j_star(arm.coefficients(params), core(params, q))  # Eq. (2-39)


def jacobian(params: FFSMSParameters, q, theta0: float) -> np.ndarray:
    """J = R0(theta0) J*(q) of Eq. (4-13): inertial end-effector rates = J q'."""
    return rotation(theta0) @ generalized_jacobian(params, q)


def jacobian_star_and_dot(params: FFSMSParameters, q, qdot):
    """(J*, dJ*/dt) at (q, q'), analytic: dJ*/dt = sum_k dJ*/dq_k q_k' (no finite differences).

    Floats only, evaluated in scalars by ``ReducedModel.jacobian_star_and_dot``;
    ``generalized_jacobian`` is the array form that AutoDiffXd can differentiate.
    """
    Js, Jd, _ = reduced_model(params).jacobian_star_and_dot(joint_vector(q).tolist(), joint_vector(qdot, "qdot").tolist())
    return np.array(Js).reshape(3, 3), np.array(Jd).reshape(3, 3)


def generalized_jacobian_dot(params: FFSMSParameters, q, qdot) -> np.ndarray:
    """dJ*/dt = sum_k dJ*/dq_k q_k', analytic (no finite differences)."""
    return jacobian_star_and_dot(params, q, qdot)[1]


def rotation_dot(theta0: float, theta0dot: float) -> np.ndarray:
    """d/dt R0(theta0) (3x3 as in Eq. (4-13))."""
    c, s = np.cos(theta0), np.sin(theta0)
    return theta0dot * np.array([[-s, -c, 0.0], [c, -s, 0.0], [0.0, 0.0, 0.0]])


def jacobian_dot(params: FFSMSParameters, q, qdot, theta0: float, theta0dot: float) -> np.ndarray:
    """dJ/dt for J = R0(theta0) J*(q): R0' J* + R0 J*', with R0' = theta0' dR0/dtheta0."""
    Js, Js_dot = jacobian_star_and_dot(params, q, qdot)
    return rotation_dot(theta0, theta0dot) @ Js + rotation(theta0) @ Js_dot


def end_effector_velocity(params: FFSMSParameters, q, qdot, theta0: float, h_cm: float = 0.0):
    """[x_E', y_E', theta_E'] in the inertial frame, m/s and rad/s.

    Eq. (2-20), Eq. (2-21) with theta0' from Eq. (2-28); for h_CM = 0 this is J q'. The
    end-effector rates of ``ReducedModel.measured``.
    """
    y = reduced_model(params).measured(float(theta0), joint_vector(q).tolist(), joint_vector(qdot, "qdot").tolist(), float(h_cm))
    return np.array(y[XDOT])


def momentum_drift(params: FFSMSParameters, q, theta0: float) -> np.ndarray:
    """The end-effector velocity per unit h_CM at q' = 0: (1 / D) [-y_E, x_E, 1], (m/s, rad/s) per kg m^2/s.

    With momentum the base turns at theta0' = (h_CM - D_q q') / D (Eq. (2-28)); at fixed q the
    whole system turns rigidly about its CM, so x' = J q' + h_CM (1 / D) [-y_E, x_E, 1], J the
    zero-momentum Jacobian R0 J* (Eq. (4-13)) and (x_E, y_E) measured from the CM.
    """
    x_E, y_E, _ = end_effector_pose(params, q, theta0)
    D, _ = momentum_terms(params, q)
    return np.array([-y_E, x_E, 1.0]) / D
