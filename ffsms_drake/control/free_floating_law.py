"""The model-based PD / PID / PD + MPC laws of Chapter 4 for any free-floating model.

The thesis's laws for its 3-link arm (``control_laws``) generalize to any ``ArmModel``
(``FreeFloatingModel``, ``ThesisArmModel``) of n joints with the arm's equation of motion H* q'' + b* = tau (Eq. (2-56)):

* joint space (n axes): tau = H* a_cmd + b*(q, q'), a_cmd = q_d'' + K_D e' + K_P e
  (+ K_I int e) (+ u_MPC), e = q_d - q; Eq. (4-3), Eq. (4-6), Eq. (4-8);
* Cartesian space: tau = H* q''_cmd + b*(q, q') with q''_cmd the joint acceleration that gives
  the commanded task acceleration, x'' = J* q'' + a_0 = a_cmd (``task_space.joint_acceleration``:
  J*^-1 (a_cmd - a_0) for a square J*, a pseudo-inverse and a null-space posture term for a
  redundant arm); Eq. (4-17), Eq. (4-20), Eq. (4-23), Eq. (4-25).
  Planar mode: 3 axes (x_E, y_E, theta_E). Spatial mode: 6 axes, the position then the
  orientation: e = [p_d - p; rotation vector of R_d R^T], e' = [v_d - v; w_d - w].

With as many joints as task axes and exact measurements this is the thesis's law: its
tau = H J^-1 (a - J' J^-1 x') + C* J^-1 x' uses the camera's x' where this uses the encoders'
q' (equal when x' = J q'), and a_0 = J' q' at zero momentum. b* and a_0 carry the model's
momentum (zero by default), so the laws hold with h_CM != 0 as well (a_0 then includes the
end-effector acceleration of the drifting base).

Desired signals (the planner's output, 3m entries): [x_d, x_d', x_d''] per axis; in spatial mode
the orientation entries of x_d are the rotation vector r_d of R_d R_ref^T, with R_ref the
attitude the path starts from, and those of x_d', x_d'' the angular velocity and acceleration
(a fixed-axis path has w_d = r_d', so one quintic per component serves).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from ffsms_drake.control.task_space import (
    RedundancyRule,
    exp_rotation,
    joint_acceleration,
    manipulability,
    orientation_error,
)
from ffsms_drake.model.arm_model import ArmModel
from ffsms_drake.model.signals import SPACES, MeasuredLayout

# spatial J* rows are Drake's [w; v]; the task's axes are [v; w] (position first, as the error)
_POSITION_FIRST = [3, 4, 5, 0, 1, 2]


def task_size(space: str, mode: str, n: int) -> int:
    """Number of tracked axes: n in joint space, 3 (planar) or 6 (spatial) in Cartesian space."""
    if space == "joint":
        return n
    if space == "cartesian":
        return 3 if mode == "planar" else 6
    raise ValueError(f"space must be one of {SPACES}, got {space!r}")


def _rotation(wxyz) -> np.ndarray:
    """The rotation matrix of a (w, x, y, z) quaternion, normalized (a noisy one is not unit)."""
    q = np.asarray(wxyz, float)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


class FreeFloatingLaw:
    """The torque law and the tracking error of one controller on one model (no Drake system).

    Args:
        model: the controller's own ``ArmModel`` ("hat" parameters): a FreeFloatingModel or a
            ThesisArmModel.
        space: "joint" or "cartesian".
        kp, kd, ki: per-axis gains (task_size entries; ki all zero for PD), 1/s^2, 1/s, 1/s^3.
        momentum: the momentum the model assumes (see ``ArmModel.base_velocity``).
        R_ref: spatial Cartesian only: the attitude the desired rotation vector is measured
            from (3x3, default identity).
        redundancy: the RedundancyRule for n > task axes; q_ref: its posture (rad, n).
        kp_null, kd_null: the posture gains (used when the rule leaves them None).
    """

    def __init__(self, model: ArmModel, space: str, kp, kd, ki=None, *, momentum=None,
                 R_ref=None, redundancy: RedundancyRule | None = None, q_ref=None,
                 kp_null: float = 0.0, kd_null: float = 0.0):
        if not isinstance(model, ArmModel):
            raise TypeError(f"model must be an ArmModel (FreeFloatingModel, ThesisArmModel), got "
                            f"{type(model).__name__}")
        self.model, self.space, self.mode, self.n = model, space, model.mode, model.n
        self.m = task_size(space, model.mode, model.n)
        if space == "cartesian" and self.n < self.m:
            raise ValueError(f"{self.n} joints cannot track the {self.m} Cartesian axes of "
                             f"{model.mode} mode")
        self.layout = MeasuredLayout(model.n, model.mode, joint_only=space == "joint")
        self.kp, self.kd = self._gains("kp", kp), self._gains("kd", kd)
        self.ki = self._gains("ki", np.zeros(self.m) if ki is None else ki)
        self.has_integral = bool(np.any(self.ki))
        self.momentum = momentum
        self.R_ref = np.eye(3) if R_ref is None else np.asarray(R_ref, float)
        self.redundancy = redundancy or RedundancyRule()
        r = self.redundancy
        self.kp_null = float(kp_null if r.kp_null is None else r.kp_null)
        self.kd_null = float(kd_null if r.kd_null is None else r.kd_null)
        self.q_ref = np.zeros(self.n) if q_ref is None else np.asarray(q_ref, float)
        if self.q_ref.shape != (self.n,):
            raise ValueError(f"q_ref must have {self.n} entries, got {self.q_ref.shape}")
        self._compiled = None  # the joint-space torque as compiled C (compile_joint_torque)
        self._factors = None  # (link names, default values) of a compiled torque that takes the model's factors

    @property
    def factor_names(self):
        """The links whose inertia factors the compiled torque takes (``torque(..., factors=)``), in
        order, or None (the model's own inertias; see :meth:`compile_joint_torque`)."""
        return None if self._factors is None else self._factors[0]

    def compile_joint_torque(self, cache_dir=None, factors: bool = False) -> bool:
        """Evaluate this joint-space law's torque (Eq. (4-3)) from compiled C from now on: the
        bracket q_d'' + K_D e' + K_P e + K_I int e + u_MPC and H* a + b* written as one CasADi graph
        on the model's tree (``model.casadi_tree``, its current inertias and this law's momentum),
        compiled once (``model.compiled_dynamics``) and called with the torque's inputs (~3 us
        against ~20 us of numpy and MultibodyPlant calls). The same torque to rounding (other sum
        orders), not bit for bit. Returns False (nothing changes) without a C compiler, for a
        Cartesian law or a model that is not a FreeFloatingModel.

        ``factors``: the graph takes the model's inertia factors of its ``body_names`` as inputs
        (the file's inertias times them, Eq. (5-15)) instead of holding the model's current inertias
        as constants, so one library serves a controller model that changes per sample (a sweep's
        ``--perturb model``): :meth:`torque` takes them (``factors=``, default the model's own at this
        call). The same torque as the constants' to rounding (CasADi folds constants). Returns False
        too when the model's inertias are no factors of the file's (``set_inertial_parameters``)."""
        from ffsms_drake.model.free_floating import FreeFloatingModel

        if self.space != "joint" or not isinstance(self.model, FreeFloatingModel):
            return False
        if factors and self.model.inertia_factors is None:
            return False
        import casadi

        from ffsms_drake.model.casadi_tree import tree_functions
        from ffsms_drake.model.compiled_dynamics import compile_function

        n = self.n
        q, qd, d = casadi.SX.sym("q", n), casadi.SX.sym("qd", n), casadi.SX.sym("d", 3 * n)
        z, u = casadi.SX.sym("z", n), casadi.SX.sym("u", n)
        inputs, names = [q, qd, d, z, u], None
        if factors:
            names = self.model.body_names
            f = casadi.SX.sym("f", len(names))
            H, b = tree_functions(self.model, self.momentum, factors=names).dynamics(q, qd, f)
            inputs.append(f)
        else:
            H, b = tree_functions(self.model, self.momentum).dynamics(q, qd)
        kp, kd, ki = (casadi.DM(g) for g in (self.kp, self.kd, self.ki))
        a = d[2 * n:] + kd * (d[n:2 * n] - qd) + kp * (d[:n] - q)  # the bracket, as torque() forms it
        if self.has_integral:
            a = a + ki * z
        a = a + u
        tau = casadi.densify(casadi.mtimes(H, a) + b)  # Eq. (4-3)
        name = "ffsms_joint_torque_factors" if factors else "ffsms_joint_torque"
        compiled = compile_function(casadi.Function(name, inputs, [tau]), cache_dir)
        if compiled is None:
            return False
        self._compiled = compiled
        if names is not None:
            own = self.model.inertia_factors
            self._factors = (names, np.array([float(own.get(x, 1.0)) for x in names]))
        return True

    def _compiled_torque(self, q, qdot, desired, integral, u_mpc, factors=None):
        f = self._compiled
        x_q, x_qd, x_d, x_z, x_u = f.inputs[:5]
        x_q[:], x_qd[:], x_d[:] = q, qdot, desired
        x_z[:] = 0.0 if integral is None else integral
        x_u[:] = 0.0 if u_mpc is None else u_mpc
        if self._factors is not None:
            f.inputs[5][:] = self._factors[1] if factors is None else factors
        f.run()
        return f.outputs[0].copy()

    def _gains(self, name, v):
        v = np.broadcast_to(np.asarray(v, float), (self.m,)).copy()
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ValueError(f"{name} must be {self.m} finite numbers >= 0")
        return v

    # ---- pieces of the measured vector -----------------------------------------------------
    def base_pose(self, y):
        """The base pose the model needs for a world-frame J* (Cartesian space): planar (0, 0, theta0),
        spatial a RigidTransform. The planar layout carries no base position: J* and a_0 do not
        depend on it (a translation of the whole system)."""
        L = self.layout
        if self.mode == "planar":
            return (0.0, 0.0, y[L.theta0])
        return RigidTransform(RotationMatrix(_rotation(y[L.base_quaternion])), y[L.base_position])

    def tracked(self, y):
        """(x, x'): the tracked coordinates and rates (spatial Cartesian: p and R, then [v; w])."""
        L = self.layout
        if self.space == "joint":
            return y[L.q], y[L.qdot]
        if self.mode == "planar":
            return y[L.ee_pose], y[L.ee_rate]
        tw = y[L.ee_twist]
        return (y[L.ee_position], _rotation(y[L.ee_quaternion])), np.concatenate([tw[3:], tw[:3]])

    def error(self, desired, y) -> np.ndarray:
        """[e, e'] (2m) of the desired (3m) against the measured signals (see the module docstring)."""
        m = self.m
        desired = np.asarray(desired, float)
        x, xdot = self.tracked(y)
        if self.space == "cartesian" and self.mode == "spatial":
            p, R = x
            R_d = exp_rotation(desired[3:6]) @ self.R_ref
            e = np.concatenate([desired[0:3] - p, orientation_error(R_d, R)])
        else:
            e = desired[:m] - x
        return np.concatenate([e, desired[m:2 * m] - xdot])

    # ---- the law -----------------------------------------------------------------------------
    def commanded_acceleration(self, desired, err, integral=None, u_mpc=None) -> np.ndarray:
        """`x_d'' + K_D e' + K_P e [+ K_I int e] [+ u_MPC]`, per axis (the bracket of Eq. (4-3), Eq. (4-20))."""
        m = self.m
        a = np.asarray(desired[2 * m:3 * m], float) + self.kd * err[m:] + self.kp * err[:m]
        if integral is not None:
            a = a + self.ki * integral
        if u_mpc is not None:
            a = a + u_mpc
        return a

    def torque(self, desired, y, integral=None, u_mpc=None, *, err=None, check=None, factors=None) -> np.ndarray:
        """The joint torques (n, N m) for the desired and measured signals.

        ``err``: the tracking error if already computed; ``check``: called with the singularity
        measure (Cartesian space; det J* signed, or the manipulability) before the torque is formed,
        to stop near a dynamic singularity. ``factors``: the model's inertia factors of
        :attr:`factor_names` (a torque compiled with them as inputs only; default the model's own).
        """
        L = self.layout
        q, qdot = y[L.q], y[L.qdot]
        if factors is not None and self._factors is None:
            raise ValueError("factors: this law's torque does not take the model's factors "
                             "(compile_joint_torque(factors=True))")
        if self.space == "joint" and err is None:
            if self._compiled is not None:
                return self._compiled_torque(q, qdot, desired, integral, u_mpc, factors)
        if factors is not None:
            raise ValueError("factors: only the compiled joint-space torque takes them (no err given)")
            # the same bracket as commanded_acceleration, written out: this runs at every stage
            m, d = self.m, desired
            a = d[2 * m:] + self.kd * (d[m:2 * m] - qdot) + self.kp * (d[:m] - q)
            if integral is not None:
                a = a + self.ki * integral
            if u_mpc is not None:
                a = a + u_mpc
            H, b = self.model.arm_dynamics(q, qdot, self.momentum)
            return H @ a + b  # Eq. (4-3)
        if err is None:
            err = self.error(desired, y)
        a = self.commanded_acceleration(desired, err, integral, u_mpc)
        if self.space == "joint":
            H, b = self.model.arm_dynamics(q, qdot, self.momentum)
            return H @ a + b  # Eq. (4-3)
        H, b, J, a0 = self.model.task_terms(q, qdot, self.momentum, self.base_pose(y))
        if self.mode == "spatial":
            J, a0 = J[_POSITION_FIRST], a0[_POSITION_FIRST]
        measure = np.linalg.det(J) if self.n == self.m else manipulability(J)
        if check is not None:
            check(measure)  # signed: the stop sees det J* change sign
        w = abs(measure)
        qdd = joint_acceleration(J, a, a0, w, self.redundancy, q, qdot, self.q_ref,
                                 self.kp_null, self.kd_null)  # Eq. (4-17)
        return H @ qdd + b  # Eq. (4-20)

    def singularity_measure(self, y) -> float:
        """|det J*| (square) or the manipulability of the task Jacobian at the measured state."""
        return abs(self.signed_singularity_measure(y))

    def signed_singularity_measure(self, y) -> float:
        """det J* (square, signed: its zero crossings show even where |det J*| would jump one) or
        the manipulability of the task Jacobian at the measured state."""
        L = self.layout
        J = self.model.J_star(y[L.q], self.base_pose(y))
        return float(np.linalg.det(J)) if J.shape[0] == J.shape[1] else manipulability(J)


def is_finite(y) -> bool:
    """Whether every entry is finite (one NaN or inf makes the sum non-finite: one pass)."""
    s = np.add.reduce(y) if type(y) is np.ndarray else np.sum(y)  # np.sum's dispatch costs 1.5 us a stage
    return math.isfinite(float(s)) or bool(np.all(np.isfinite(y)))


__all__ = ["FreeFloatingLaw", "MeasuredLayout", "SPACES", "task_size"]
