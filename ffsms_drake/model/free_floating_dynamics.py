"""The reduced dynamics' hot path of ``FreeFloatingModel`` (math only): H*, b*, v_b and the task terms
from one mass matrix and one Cholesky factor of M_bb per state (Eq. (2-57), Eq. (2-56), Eq. (2-28) in
general), what every torque law evaluates at every integrator stage. A mixin of ``FreeFloatingModel``
(``model.free_floating``), which holds the plant, its context and the coordinate indices used here.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from scipy.linalg.lapack import dpotrf, dpotrs

from ffsms_drake.model.arm_model import ModelError
from ffsms_drake.model.arm_model import check_vector as _vector


class FreeFloatingDynamics:
    """(H*, b*), (H*, b*, v_b), the frame states and the task terms of a ``FreeFloatingModel``."""

    def arm_dynamics(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*) at (q, q') from one mass matrix: the arm's H* q'' + b* = tau (Eq. (2-56)).

        The same values as :meth:`H_star` and :meth:`reduced_bias`, for a torque law that needs
        both at every integrator stage. The last state's (H*, b*) are kept (copies): a loop
        evaluates its law twice at many states (a logged step end is the next step's first
        stage; a PD + MPC step's discrete update changes only u_MPC there), and the second
        evaluation returns the first's values without the plant's calls.
        """
        q, qdot = _vector(q, self.n, "q"), _vector(qdot, self.n, "qdot")
        key = None
        if base_pose is None:
            try:
                key = (q.tobytes(), qdot.tobytes(),
                       None if momentum is None else np.asarray(momentum, dtype=float).tobytes())
            except (TypeError, ValueError):  # not numbers: _momentum below names the argument
                key = None
            if key is not None and key == self._last_dynamics[0]:
                H, b = self._last_dynamics[1]
                return H.copy(), b.copy()
        _, (Mbq, Mqq), chol, Cv = self._dynamics_state(q, qdot, momentum, base_pose, checked=True)
        B = np.empty((Mbq.shape[0], Mbq.shape[1] + 1))  # [M_bq, (C v)_b], as column_stack but cheaper
        B[:, :-1], B[:, -1] = Mbq, Cv[self._bvs]
        X = _cho_solve(chol, B)  # M_bb^-1 [M_bq, (C v)_b]
        Mqb = Mbq.T
        H, b = Mqq - Mqb @ X[:, :-1], Cv[self._avs] - Mqb @ X[:, -1]  # Eq. (2-57), Eq. (2-56)
        if key is not None:
            self._last_dynamics = (key, (H.copy(), b.copy()))
        return H, b

    def reduced_dynamics(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*, v_b) from one mass matrix and one factorization of M_bb (see
        :meth:`arm_dynamics` and :meth:`base_velocity`; Eq. (2-56), Eq. (2-28) in general)."""
        ctx, (Mbq, Mqq), chol, Cv = self._dynamics_state(q, qdot, momentum, base_pose)
        X = _cho_solve(chol, np.column_stack([Mbq, Cv[self._bv]]))
        Mqb = Mbq.T
        v_b = self._plant.GetVelocities(ctx)[self._bv]
        return Mqq - Mqb @ X[:, :-1], Cv[self._av] - Mqb @ X[:, -1], v_b

    def frame_states(self, q, qdot, base_pose, base_velocity):
        """(X_WB, V_WB, X_WE, V_WE): the base frame's and the end-effector frame's poses
        (RigidTransform) and twists ([w; v], world) at the full state: arm (q, q'), base pose
        (as in :meth:`H_star`; its translation is used here) and base velocity (as
        :meth:`base_velocity` returns it). What a plant that integrates the base itself measures."""
        qdot = _vector(qdot, self.n, "qdot")
        v_b = _vector(base_velocity, len(self._bv), "base_velocity")
        ctx = self._set(q, base_pose, qdot, v_b)
        base = self._base_body.body_frame()
        return (base.CalcPoseInWorld(ctx), base.CalcSpatialVelocityInWorld(ctx).get_coeffs(),
                self._ee_frame.CalcPoseInWorld(ctx), self._ee_frame.CalcSpatialVelocityInWorld(ctx).get_coeffs())

    def task_terms(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*, J*, a_0): everything a task-space law needs at one state, world frame.

        The end-effector acceleration is x'' = J* q'' + a_0 (rows as :meth:`J_star`), with
        a_0 the acceleration at q'' = 0 while the base reacts freely and the system keeps its
        momentum: a_0 = A_bias + J_b v_b'(q'' = 0), v_b'(0) = -M_bb^-1 (C v)_b, A_bias the
        plant's bias spatial acceleration of the end-effector point (Jdot v). At zero momentum
        a_0 = J*' q' (the thesis's J' q', Eq. (4-14)); with momentum it also holds the
        acceleration of the drifting base. Plant routines only: no AutoDiffXd, no differences.
        """
        ctx, (Mbq, Mqq), chol, Cv = self._dynamics_state(q, qdot, momentum, base_pose)
        plant = self._plant
        Xb = _cho_solve(chol, np.column_stack([Mbq, Cv[self._bv]]))
        X, x_b = Xb[:, :-1], Xb[:, -1]  # M_bb^-1 M_bq, and -v_b' at q'' = 0
        H = Mqq - Mbq.T @ X
        b = Cv[self._av] - Mbq.T @ x_b
        J = self._jacobian(plant, ctx, "world")
        Jb = J[:, self._bv]
        A_bias = plant.CalcBiasSpatialAcceleration(
            ctx, JacobianWrtVariable.kV, self._ee_frame, np.zeros(3), plant.world_frame(),
            plant.world_frame()).get_coeffs()
        return H, b, self._rows(J[:, self._av] - Jb @ X), self._rows(A_bias - Jb @ x_b)

    def _dynamics_state(self, q, qdot, momentum, base_pose, checked=False):
        """(context at (q, [v_b; q']), (M_bq, M_qq), Cholesky factor of M_bb, C v), v_b the base
        velocity of ``momentum``.

        The hot path of every torque law: positions once (M depends on q alone), velocities
        once, and M_bb (the whole system's locked inertia about the base, positive definite)
        factored once for v_b, H* and b*. ``checked``: q and q' are already n finite floats.
        """
        if checked and base_pose is None:
            x = self._x_at_origin.copy()
            x[self._aqs] = q
        else:
            qdot, x = _vector(qdot, self.n, "qdot"), self._positions(q, base_pose)
        ctx = self._context
        self._plant.SetPositions(ctx, x)
        Mbb, Mbq, Mqq = self._blocks(self._plant.CalcMassMatrix(ctx))
        chol, info = dpotrf(Mbb)  # LAPACK directly: numpy's solve costs 5 us of checks at 6 x 6
        if info != 0:
            raise ModelError(f"the base's locked inertia is not positive definite at q = {np.round(q, 6).tolist()}")
        v = np.empty(len(self._bv) + len(self._av))
        v[self._avs] = qdot
        rhs = -(Mbq @ qdot) if momentum is None else self._base_momentum(ctx, momentum) - Mbq @ qdot
        v[self._bvs] = _cho_solve(chol, rhs)
        self._plant.SetVelocities(ctx, v)
        return ctx, (Mbq, Mqq), chol, self._plant.CalcBiasTerm(ctx)


def _cho_solve(chol, B):
    """M^-1 B from the upper Cholesky factor of M (LAPACK dpotrs)."""
    return dpotrs(chol, B)[0]
