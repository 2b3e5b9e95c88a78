"""The thesis's planar 3-link arm as an ``ArmModel``, by the closed forms of Chapter 2.

The fast back-end of ``arm_model.ArmModel``: the same quantities and conventions as
``FreeFloatingModel`` in planar mode on the thesis arm's URDF
(``FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=("end_effector", [0, 0, 0]),
mode="planar")``), computed by ``thesis_arm`` (no MultibodyPlant). The tests compare the two at
random states. Joints q1, q2, q3 about z; momentum a float h_z (the thesis's h_CM, kg m^2/s) or
(P_x, P_y kg m/s, h_z); a base pose (x, y, theta) or theta (m, rad; only theta matters, the arm's
dynamics do not depend on where the base is).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from numbers import Real

import numpy as np

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.arm_model import ArmModel, ModelError, check_vector
from ffsms_drake.model.dynamics import symmetric
from ffsms_drake.model.kinematics import rotation, rotation_dot
from ffsms_drake.model.parameters import FFSMSParameters

_BODIES = ("base", "link1", "link2", "link3")  # the link names of ``urdf.ffsms_urdf``
_LENGTHS = ("l1", "l2", "l3", "r0", "r1", "r2", "r3")
_ZERO = (0.0, 0.0, 0.0)


class ThesisArmModel(ArmModel):
    """The thesis's arm (Figure 2-1) with parameters ``params``, through the closed forms.

    Args:
        params: the nominal parameter set (``set_parameter_factors`` scales it).

    Raises:
        TypeError: ``params`` is not an FFSMSParameters. The methods raise ModelError naming an
            argument that is not a finite vector of the right length.
    """

    def __init__(self, params: FFSMSParameters):
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self._nominal = params
        self._use(params)

    def _use(self, params):
        self._params, self._coef, self._M = params, arm.coefficients(params), params.M

    # ---- properties ----------------------------------------------------------------------
    n = 3
    mode = "planar"
    joint_names = ("q1", "q2", "q3")
    body_names = _BODIES

    @property
    def params(self) -> FFSMSParameters:
        """The parameter set in use (the nominal one scaled by the factors)."""
        return self._params

    def set_parameter_factors(self, factors=None) -> None:
        """Scale the nominal parameters, Eq. (5-15): {name: factor > 0}, or None for the nominal set.

        Names: a body of ``body_names`` scales its mass and its moment of inertia with it (as the
        file robot's links); ``l1``..``l3``, ``r0``..``r3`` scale the lengths of Table 5-1.
        """
        if factors is not None and not isinstance(factors, Mapping):
            raise ModelError(f"parameter factors must be {{name: factor}}, got {factors!r}")
        factors = dict(factors or {})
        for name, f in factors.items():
            if name not in _BODIES and name not in _LENGTHS:
                raise ModelError(f"parameter factor for '{name}': no such body or length "
                                 f"(names: {', '.join(_BODIES + _LENGTHS)})")
            if isinstance(f, bool) or not (isinstance(f, Real) and math.isfinite(f) and f > 0):
                raise ModelError(f"parameter factor for '{name}' must be a finite number > 0, got {f!r}")
        self._use(self._nominal.perturbed(
            m_scale=tuple(float(factors.get(b, 1.0)) for b in _BODIES),
            l_scale=tuple(float(factors.get(f"l{i}", 1.0)) for i in (1, 2, 3)),
            r_scale=tuple(float(factors.get(f"r{i}", 1.0)) for i in (0, 1, 2, 3))))

    # ---- arguments -----------------------------------------------------------------------
    @staticmethod
    def _theta(base_pose) -> float:
        """The base attitude of a pose (x, y, theta) or theta, rad (default 0)."""
        if base_pose is None:
            return 0.0
        if np.ndim(base_pose) == 0:
            return float(check_vector([base_pose], 1, "base attitude theta (rad)")[0])
        return float(check_vector(base_pose, 3, "base_pose (x m, y m, theta rad)")[2])

    @staticmethod
    def _momentum(momentum):
        """(P_x, P_y, h_z) of the mode's form of the momentum."""
        if momentum is None:
            return _ZERO
        if np.ndim(momentum) == 0:
            return (0.0, 0.0, float(check_vector([momentum], 1, "momentum h_z (kg m^2/s)")[0]))
        return tuple(check_vector(momentum, 3, "momentum (P_x, P_y kg m/s, h_z kg m^2/s)").tolist())

    def _core(self, q, qdot=_ZERO, h=0.0) -> arm.Core:
        return arm.evaluate(self._coef, *q, *qdot, h)

    def _args(self, q, qdot=None):
        q = check_vector(q, 3, "q").tolist()
        return q, (_ZERO if qdot is None else tuple(check_vector(qdot, 3, "qdot").tolist()))

    # ---- the reduced model ---------------------------------------------------------------
    def H_star(self, q, base_pose=None) -> np.ndarray:
        """H(q) of Eq. (2-57), 3 x 3, kg m^2."""
        return symmetric(self._core(self._args(q)[0]).H)

    def reduced_bias(self, q, qdot, momentum=None, base_pose=None) -> np.ndarray:
        """C*(q, q', h_CM) q' + g_h(q, h_CM) of Eq. (2-56), N m."""
        q, qdot = self._args(q, qdot)
        return np.array(self._core(q, qdot, self._momentum(momentum)[2]).b)

    def arm_dynamics(self, q, qdot, momentum=None, base_pose=None):
        """(H, C* q' + g_h) at (q, q'), Eq. (2-56), Eq. (2-57), from one evaluation."""
        q, qdot = self._args(q, qdot)
        c = self._core(q, qdot, self._momentum(momentum)[2])
        return symmetric(c.H), np.array(c.b)

    def _jacobians(self, q, qdot):
        """(J*, J*') in the base frame, Eq. (2-37), 3 x 3 each; J*' along q'."""
        Js, Jd, _ = arm.jacobian_star_and_dot(self._coef, self._core(q, qdot), qdot)
        return np.array(Js).reshape(3, 3), np.array(Jd).reshape(3, 3)

    def J_star(self, q, base_pose=None, expressed_in: str = "world") -> np.ndarray:
        """J* of Eq. (2-37) (base frame) or J = R0(theta0) J* of Eq. (4-13) (world), 3 x 3."""
        Js = self._jacobians(self._args(q)[0], _ZERO)[0]
        return Js if self._frame(expressed_in) == "base" else rotation(self._theta(base_pose)) @ Js

    def J_star_dot(self, q, qdot, momentum=None, base_pose=None, expressed_in="world") -> np.ndarray:
        """dJ*/dt along q' (base frame), or R0' J* + R0 J*' (world) with the base turning at
        theta0' of Eq. (2-28) under ``momentum``, 1/s times J*'s units."""
        q, qdot = self._args(q, qdot)
        Js, Jd = self._jacobians(q, qdot)
        if self._frame(expressed_in) == "base":
            return Jd
        theta = self._theta(base_pose)
        th0d = self._core(q, qdot, self._momentum(momentum)[2]).th0d
        return rotation_dot(theta, th0d) @ Js + rotation(theta) @ Jd

    @staticmethod
    def _frame(expressed_in):
        if expressed_in not in ("world", "base"):
            raise ModelError(f"expressed_in must be 'world' or 'base', got {expressed_in!r}")
        return expressed_in

    def task_terms(self, q, qdot, momentum=None, base_pose=None):
        """(H, C* q' + g_h, J, a_0) in the world frame, a_0 = x'' at q'' = 0.

        x' = J q' + (h_CM / 0D) R0 [-y_E; x_E; 1] (base frame inside the bracket): at fixed q
        the momentum turns the whole system about its CM (``kinematics.momentum_drift``), and
        theta0' = (h_CM - 0Dq q') / 0D (Eq. (2-28)). Its derivative at q'' = 0 is a_0 =
        R0' J* q' + R0 J*' q' + h_CM [(1/0D)' R0 c + (1/0D) (R0' c + R0 c')], c = [-y_E; x_E; 1].
        """
        q, qdot = self._args(q, qdot)
        h = self._momentum(momentum)[2]
        c = self._core(q, qdot, h)
        Js, Jd = self._jacobians(q, qdot)
        theta = self._theta(base_pose)
        R, Rd = rotation(theta), rotation_dot(theta, c.th0d)
        u = np.array(qdot)
        a0 = Rd @ (Js @ u) + R @ (Jd @ u)
        if h != 0.0:
            cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = arm.suffix(self._coef, c)
            u1, u2, u3 = qdot
            cvec = np.array([-ss0, cs0, 1.0])
            # c' along q' at a fixed base: d(cs0, ss0)/dq_k = (-ss_k, cs_k) (``thesis_arm.suffix``)
            dcvec = np.array([-(cs1 * u1 + cs2 * u2 + cs3 * u3), -(ss1 * u1 + ss2 * u2 + ss3 * u3), 0.0])
            r2 = u1 + u2
            dD = arm.star_rates(c, (0.0, u1, r2, r2 + u3))[0]
            a0 = a0 + h * ((-dD / c.D**2) * (R @ cvec) + (Rd @ cvec + R @ dcvec) / c.D)
        return symmetric(c.H), np.array(c.b), R @ Js, a0

    def base_velocity(self, q, qdot, momentum=None, base_pose=None) -> np.ndarray:
        """(x', y' m/s of the base CM, theta0' rad/s): theta0' of Eq. (2-28) and the base CM's
        velocity relative to the system CM (Eq. (2-5)) plus P / M, the CM's own."""
        q, qdot = self._args(q, qdot)
        px, py, h = self._momentum(momentum)
        c = self._core(q, qdot, h)
        _, _, vx, vy = arm.base_position_and_velocity(self._coef, c, self._theta(base_pose))
        return np.array([vx + px / self._M, vy + py / self._M, c.th0d])

    def end_effector_pose(self, q, base_attitude=None) -> np.ndarray:
        """[x_E, y_E, theta_E] of Eq. (2-9), m and rad, from the system CM; theta_E keeps the
        winding of theta0 and q."""
        q = self._args(q)[0]
        return np.array(arm.end_effector_pose(self._coef, self._core(q), self._theta(base_attitude), q))

    def singularity_measure(self, q) -> float:
        """|det J*| by the closed form of Eq. (2-38), m^2."""
        return abs(float(arm.det_J_star(self._coef, self._core(self._args(q)[0]))))


__all__ = ["ThesisArmModel"]
