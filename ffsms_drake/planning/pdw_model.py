"""The planner's kinematics on any robot: the arm-model interface's quantities with their exact
q-derivatives, from a FreeFloatingModel's plant on AutoDiffXd.

``ModelKinematics`` is the back-end the planner (``pdw_planner``) uses for a robot from a model
file, in place of the thesis arm's closed forms (``pdw_problem._Kinematics``), with the same
methods and shapes:

* ``base_rate(Q, V, h)``: the base's angular velocity of Eq. (2-28) in general,
  v_b = M_bb^-1 (p_b - M_bq q') (``FreeFloatingModel.base_velocity``); planar theta0' (N,), spatial
  the base-frame angular velocity w_b (N, 3), whose Lie-group integral is the base attitude;
* ``det(Q)``: the singularity measure of the arm-model interface, the product of J*'s singular
  values, sqrt(det(J* J*^T)) for n >= rows (Eq. (2-38) generalized; ``ArmModel.singularity_measure``),
  d/dq from dm = m tr((J* J*^T)^-1 J* dJ*^T);
* ``pose(q, attitude)``: the end-effector pose with the system CM at the origin (Eq. (2-9) in
  general).

Each is evaluated per point on the plant converted to AutoDiffXd with the n arm angles as the
derivative directions (``FreeFloatingModel.autodiff_plant``), so its gradient is exact; the
q'-derivatives follow from v_b being linear in q'. No finite differences. Everything is
computed with the base at the identity attitude: the base-frame quantities and the measure do
not depend on it (the base's position never matters). The ``check_*`` methods are the
independent float routines of ``FreeFloatingModel`` the planner verifies a path with.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from ffsms_drake.model.free_floating import BASE_JOINT, END_EFFECTOR_FRAME, FreeFloatingModel

_PLANAR_ROWS = [3, 4, 2]  # (x', y', theta') out of Drake's [w; v]


def _split(A, n):
    """(values, gradient (n, *shape)) of an AutoDiffXd array whose derivatives are the n arm angles."""
    A = np.asarray(A)
    val = ExtractValue(A).reshape(A.shape)
    G = ExtractGradient(A)  # (size, n), column-major over A's entries
    if G.shape[1] != n:  # an entry with no derivatives (a constant) gives an empty gradient
        G = np.zeros((A.size, n)) if G.size == 0 else G
    if A.ndim == 2:
        G = G.reshape(A.shape[1], A.shape[0], n).transpose(1, 0, 2)
    else:
        G = G.reshape(*A.shape, n)
    return val, np.moveaxis(G, -1, 0)


def skew(w) -> np.ndarray:
    """[w]x, the cross-product matrix of a 3-vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class ModelKinematics:
    """theta0' (or w_b), the singularity measure and the pose with their q-derivatives, for one
    FreeFloatingModel (planar or spatial) at the model's inertias.

    Args:
        model: the controller's model of the robot.
        momentum: planar h_z (kg m^2/s; the linear momentum is zero), spatial None (zero): the
            base rate is then a function of (q, q') alone, so the attitude is a quadrature.
    """

    def __init__(self, model: FreeFloatingModel, momentum=0.0):
        self.model, self.mode, self.n = model, model.mode, model.n
        self.h = 0.0 if momentum is None else float(momentum)
        plant = model.plant
        bj = plant.GetJointByName(BASE_JOINT)
        self._bv = np.arange(bj.velocity_start(), bj.velocity_start() + bj.num_velocities())
        self._aq = np.array([plant.GetJointByName(j).position_start() for j in model.joint_names])
        self._av = np.array([plant.GetJointByName(j).velocity_start() for j in model.joint_names])
        self._x = np.zeros(plant.num_positions())
        bq = np.arange(bj.position_start(), bj.position_start() + bj.num_positions())
        if self.mode == "spatial":
            self._x[bq[0]] = 1.0  # the identity quaternion
        self._D = np.zeros((self._x.size, self.n))
        self._D[self._aq, np.arange(self.n)] = 1.0
        self._ee = END_EFFECTOR_FRAME
        # p_b of the momentum: planar (0, 0, h_z) (P = 0, so h about the base origin is h_CM)
        self._pb = np.zeros(len(self._bv))
        if self.mode == "planar":
            self._pb[2] = self.h

    # ---- one point ---------------------------------------------------------------------------
    def _context(self, q):
        plant_ad, ctx = self.model.autodiff_plant()
        x = self._x.copy()
        x[self._aq] = q
        plant_ad.SetPositions(ctx, InitializeAutoDiff(x, self._D))
        return plant_ad, ctx

    def _reduced(self, plant_ad, ctx):
        """(X = M_bb^-1 M_bq, dX (n, nb, n), y = M_bb^-1 p_b, dy (n, nb))."""
        n = self.n
        M, dM = _split(plant_ad.CalcMassMatrix(ctx), n)
        bb, bq = np.ix_(self._bv, self._bv), np.ix_(self._bv, self._av)
        Mbb, Mbq, dMbb, dMbq = M[bb], M[bq], dM[(slice(None),) + bb], dM[(slice(None),) + bq]
        X = np.linalg.solve(Mbb, Mbq)
        y = np.linalg.solve(Mbb, self._pb)
        dX = np.linalg.solve(Mbb[None], dMbq - dMbb @ X)
        dy = -np.linalg.solve(Mbb[None], (dMbb @ y)[..., None])[..., 0]
        return X, dX, y, dy

    def _rate_rows(self):
        return [2] if self.mode == "planar" else [0, 1, 2]

    # ---- the planner's methods --------------------------------------------------------------
    def base_rate(self, Q, V, h_cm=None):
        """The base rate at (Q, V) (N, n) with d/dq and d/dq': planar theta0' (N,), (N, n), (N, n);
        spatial w_b (N, 3), (N, 3, n), (N, 3, n). ``h_cm`` is the one given at construction."""
        rows = self._rate_rows()
        N = Q.shape[0]
        f = np.zeros((N, len(rows)))
        dq = np.zeros((N, len(rows), self.n))
        dv = np.zeros((N, len(rows), self.n))
        for i in range(N):
            X, dX, y, dy = self._reduced(*self._context(Q[i]))
            f[i] = y[rows] - X[rows] @ V[i]  # Eq. (2-28): v_b = M_bb^-1 (p_b - M_bq q')
            dq[i] = (dy[:, rows] - dX[:, rows, :] @ V[i]).T
            dv[i] = -X[rows]
        if self.mode == "planar":
            return f[:, 0], dq[:, 0], dv[:, 0]
        return f, dq, dv

    def _jacobian(self, plant_ad, ctx):
        """J* (rows, n) in the base frame and its q-gradient (n, rows, n), with X of ``_reduced``."""
        X, dX, _, _ = self._reduced(plant_ad, ctx)
        frame = plant_ad.GetFrameByName(self._ee)
        J, dJ = _split(plant_ad.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                                           plant_ad.world_frame(), plant_ad.world_frame()), self.n)
        a, b = self._av, self._bv
        Js = J[:, a] - J[:, b] @ X
        dJs = dJ[:, :, a] - dJ[:, :, b] @ X - J[:, b][None] @ dX
        if self.mode == "planar":
            return Js[_PLANAR_ROWS], dJs[:, _PLANAR_ROWS]
        return Js, dJs

    def det(self, Q):
        """The singularity measure m (N,) (the product of J*'s singular values) and dm/dq (N, n)."""
        N = Q.shape[0]
        m, dm = np.zeros(N), np.zeros((N, self.n))
        for i in range(N):
            J, dJ = self._jacobian(*self._context(Q[i]))
            wide = J.shape[0] <= J.shape[1]
            G = J @ J.T if wide else J.T @ J
            m[i] = np.sqrt(max(np.linalg.det(G), 0.0))  # the product of J*'s singular values
            # dm = m/2 tr(G^-1 dG), dG = dJ J^T + J dJ^T (wide) or dJ^T J + J^T dJ
            if m[i] == 0.0:  # exactly singular: no gradient (the planner refuses such a start)
                continue
            P = np.linalg.solve(G, J) if wide else np.linalg.solve(G, J.T)
            dm[i] = m[i] * np.einsum("ij,kij->k", P, dJ) if wide else m[i] * np.einsum("ji,kij->k", P, dJ)
        return m, dm

    def relative_pose(self, q):
        """With the base at the identity: (p (3,) the end-effector from the system CM, dp/dq (3, n),
        R (3, 3) its attitude, dR/dq (n, 3, 3)), m and rad."""
        plant_ad, ctx = self._context(np.asarray(q, float))
        X = plant_ad.GetFrameByName(self._ee).CalcPoseInWorld(ctx)
        p = X.translation() - plant_ad.CalcCenterOfMassPositionInWorld(ctx)
        pv, dp = _split(p, self.n)
        R, dR = _split(X.rotation().matrix(), self.n)
        return pv, dp.T, R, dR

    def pose(self, q, theta0):
        """Planar pose [x_E, y_E, theta_E] (3,) at (q, theta0), d/dq (3, n), d/dtheta0 (3,)."""
        p, dp, _, _ = self.relative_pose(q)
        c, s = np.cos(theta0), np.sin(theta0)
        Rz = np.array([[c, -s], [s, c]])
        xy = Rz @ p[:2]
        dq = np.zeros((3, self.n))
        dq[:2] = Rz @ dp[:2]
        dq[2] = self.model.theta_E(0.0, np.eye(self.n))  # theta_E = theta0 + sum s_i q_i + c
        dth = np.array([-xy[1], xy[0], 1.0])
        return np.array([xy[0], xy[1], float(self.model.theta_E(theta0, q))]), dq, dth

    # ---- the independent checks -------------------------------------------------------------
    def check_measure(self, q) -> float:
        """``FreeFloatingModel.singularity_measure`` (SVD of its float J*)."""
        return self.model.singularity_measure(q)

    def check_base_rate(self, q, qdot, h_cm=None):
        """The base rate of ``FreeFloatingModel.base_velocity``: planar theta0', spatial w_b."""
        v = self.model.base_velocity(q, qdot, None if self.h == 0.0 else self.h,
                                     None if self.mode == "planar" else RotationMatrix())
        return float(v[2]) if self.mode == "planar" else v[:3]

    def check_pose(self, q, attitude):
        """``FreeFloatingModel.end_effector_pose``: planar [x_E, y_E, theta_E], spatial a RigidTransform."""
        if self.mode == "spatial":
            return self.model.end_effector_pose(q, RotationMatrix(np.asarray(attitude, float)))
        return self.model.end_effector_pose(q, float(attitude))


__all__ = ["ModelKinematics", "skew"]


def pose_error(kin: ModelKinematics, q, attitude, target):
    """The end-effector pose at (q, base attitude) less ``target`` and its q-Jacobian: planar
    [x_E, y_E, theta_E] - target (3,); spatial [p_E - p_target; log(R_target^T R_E)] (6,) for a
    RigidTransform target and a 3 x 3 attitude."""
    if kin.mode == "planar":
        p, dq, _ = kin.pose(q, attitude)
        return p - target, dq
    from ffsms_drake.planning.pdw_attitude import right_jacobian_inverse, so3_log

    R = np.asarray(attitude, float)
    p, dp, Rb, dRb = kin.relative_pose(q)
    r = so3_log(target.rotation().matrix().T @ R @ Rb)
    psi = np.array([[S[2, 1], S[0, 2], S[1, 0]] for S in (Rb.T @ dRb[k] for k in range(kin.n))]).T
    return (np.concatenate([R @ p - target.translation(), r]),
            np.vstack([R @ dp, right_jacobian_inverse(r) @ psi]))


def inverse_kinematics_near(kin: ModelKinematics, q_start, attitude, target, margin, solver):
    """The configuration nearest q_start (least |q - q_start|^2) whose pose at the base attitude
    (planar theta0, spatial a 3 x 3 rotation) is ``target`` (``pose_error``), with the
    singularity measure >= margin: a MathematicalProgram on the exact gradients of
    ``ModelKinematics``, or None if the solver finds none. (A file's robot has no closed-form
    inverse kinematics.)"""
    from pydrake.solvers import MathematicalProgram

    from ffsms_drake.planning.pdw_problem import _with_gradient

    n = kin.n
    prog = MathematicalProgram()
    q = prog.NewContinuousVariables(n, "q")
    prog.AddQuadraticErrorCost(np.eye(n), np.asarray(q_start, float), q)
    m = 3 if kin.mode == "planar" else 6
    prog.AddConstraint(_with_gradient(lambda z: pose_error(kin, z, attitude, target)), np.zeros(m), np.zeros(m), q,
                       description="pose")
    prog.AddConstraint(_with_gradient(lambda z: kin.det(z[None])), [margin], [np.inf], q, description="measure")
    prog.SetInitialGuess(q, q_start)
    result = solver.Solve(prog)
    return result.GetSolution(q) if result.is_success() else None


def model_guess(kin: ModelKinematics, q0, attitude, target, spline, problem, margin, solver):
    """Control points of a joint quintic from q0 to a configuration at the target, or None.

    The configuration is the nearest one to q0 at the target (``inverse_kinematics_near``) at the
    base attitude the quintic itself arrives with: a fixed-point iteration att -> the final base
    attitude of the quintic to the configuration at att (three rounds at most; it contracts when
    the base turns little, as on a heavy base), from the start's attitude.
    """
    spatial = kin.mode == "spatial"
    att, x = attitude, None
    q_start = np.asarray(q0, float)
    for _ in range(3):
        qf = inverse_kinematics_near(kin, q_start, att, target, margin, solver)
        if qf is None:
            break
        x = spline.x_quintic(qf)
        new = problem.final_rotation(x)[0] if spatial else problem.final_theta0(x)[0]
        q_start = qf
        moved = np.abs(new - att).max()
        att = new
        if moved < 1e-10:
            break
    return x
