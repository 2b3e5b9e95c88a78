"""The planner's program on one spline: the quadrature of theta0, the constraints, one solve.

``_Kinematics`` gives theta0' of Eq. (2-28), det J* and the pose of Eq. (2-9) with their
closed-form q-derivatives at many points; ``_Problem`` the Gauss-Legendre quadrature of theta0
and the det J* constraint points on a spline; ``_solve_once`` builds the MathematicalProgram
(in the coordinates that make the smoothness Hessian the identity) and solves it once;
``_joint_quintic_guess`` is the initial guess. See ``ffsms_drake.planning.pdw_planner``.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from scipy.optimize import brentq

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    base_rate,
    det_generalized_jacobian,
    end_effector_pose,
    inverse_kinematics,
)
from ffsms_drake.planning.pdw_spline import _limit_rows, _smoothness_quadratic

QUAD_NODES = 6  # Gauss-Legendre nodes per panel, two panels per knot interval
BASE_REGULARIZATION = 1e-3  # weight of the smoothness integral under the "base" cost
DET_POINTS = 4  # |det J*| constraint points per interval (then checked on the resampling)
_TIGHTEN = 1e-7  # the limits are imposed this much (relative) tighter than checked
SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-10, "Major optimality tolerance": 1e-7,
                 "Major iterations limit": 1000}
IPOPT_OPTIONS = {"tol": 1e-8, "constr_viol_tol": 1e-12, "bound_relax_factor": 0.0, "print_level": 0,
                 "max_iter": 500}


class _Kinematics:
    """theta0', det J* and the pose with their closed-form derivatives, for one parameter set:
    ``thesis_arm`` on arrays of one entry per point (Q, V: (N, 3))."""

    def __init__(self, params):
        self.params = params
        self.coef = arm.coefficients(params)

    def base_rate(self, Q, V, h_cm):
        """theta0' of Eq. (2-28) at (Q, V) (N, 3), with d/dq and d/dq' (N, 3)."""
        V = V.T
        c = arm.evaluate(self.coef, *Q.T, *V, h_cm)
        dq, dv = arm.base_rate_gradient(c, V)
        return c.th0d, np.column_stack(dq), np.column_stack(dv)

    def det(self, Q):
        """det J* (N,) of Eq. (2-38) and d/dq (N, 3)."""
        c = arm.evaluate(self.coef, *Q.T, 0.0, 0.0, 0.0, 0.0)
        return arm.det_J_star(self.coef, c), np.column_stack(arm.det_J_star_gradient(self.coef, c))

    def pose(self, q, theta0):
        """Pose (3,) of Eq. (2-9) and its Jacobians d/dq (3, 3), d/dtheta0 (3,)."""
        q = np.asarray(q, float).tolist()
        theta0 = float(theta0)
        c = arm.evaluate(self.coef, *q, 0.0, 0.0, 0.0, 0.0)
        dq, dth = arm.end_effector_pose_gradient(self.coef, c, theta0)
        return np.array(arm.end_effector_pose(self.coef, c, theta0, q)), np.array(dq), np.array(dth)

    # the independent routines a solved path is checked with (``kinematics``, not ``thesis_arm``)
    def check_measure(self, q) -> float:
        """det J* of Eq. (2-38), signed, m^2."""
        return det_generalized_jacobian(self.params, q)

    def check_base_rate(self, q, qdot, h_cm) -> float:
        """theta0' of Eq. (2-28), rad/s."""
        return base_rate(self.params, q, qdot, h_cm)

    def check_pose(self, q, theta0) -> np.ndarray:
        """The pose of Eq. (2-9)."""
        return end_effector_pose(self.params, q, theta0)


def _with_gradient(fn):
    """Wrap fn(x) -> (value, Jacobian) as a MathematicalProgram constraint on float or AutoDiffXd."""
    def f(x):
        if x.dtype == object:
            val, J = fn(ExtractValue(x).ravel())
            return InitializeAutoDiff(val, J @ ExtractGradient(x)).ravel()
        return fn(np.asarray(x, float))[0]
    return f


class _Problem:
    """The quadrature of theta0 and the constraint points on one spline (a spatial base's
    attitude: ``pdw_attitude._SpatialProblem``)."""

    spatial = False

    def __init__(self, kin, spline, theta0, h_cm, panels=2, nodes=QUAD_NODES):
        self.kin, self.sp, self.theta00, self.h_cm = kin, spline, theta0, h_cm
        S, h = spline.S, spline.h
        self.nodes = nodes
        xg, wg = np.polynomial.legendre.leggauss(nodes)
        # ``panels`` panels per interval (two in the plane), ``nodes`` Gauss-Legendre nodes each
        self.n_panels = panels * S
        hp = h / panels
        starts = np.arange(self.n_panels) * hp
        t = (starts[:, None] + (xg[None, :] + 1) * (hp / 2)).ravel()
        self.w = np.tile(wg * (hp / 2), self.n_panels)
        self.panel = np.repeat(np.arange(self.n_panels), nodes)
        self.t_nodes = t
        self.Aq, self.bq = spline.affine(t, 0)
        self.Av, self.bv = spline.affine(t, 1)
        # det J* constraint points: DET_POINTS per interval, h / DET_POINTS apart, up to T
        self.t_det = np.arange(1, DET_POINTS * S + 1) * (h / DET_POINTS)
        self.Ad, self.bd = spline.affine(self.t_det, 0)

    def panel_increments(self, x):
        """theta0 increments per panel (P,) and their Jacobian (P, nx)."""
        Q = self.Aq @ x + self.bq
        V = self.Av @ x + self.bv
        f, dq, dv = self.kin.base_rate(Q, V, self.h_cm)
        g = np.einsum("nk,nkx->nx", dq, self.Aq) + np.einsum("nk,nkx->nx", dv, self.Av)
        inc = np.zeros(self.n_panels)
        dinc = np.zeros((self.n_panels, x.size))
        np.add.at(inc, self.panel, self.w * f)
        np.add.at(dinc, self.panel, self.w[:, None] * g)
        return inc, dinc

    def theta0_panel_ends(self, x):
        """theta0 at the end of each panel (P,) and its Jacobian."""
        inc, dinc = self.panel_increments(x)
        return self.theta00 + np.cumsum(inc), np.cumsum(dinc, axis=0)

    def final_theta0(self, x):
        inc, dinc = self.panel_increments(x)
        return self.theta00 + inc.sum(), dinc.sum(axis=0)

    def det(self, x):
        Q = self.Ad @ x + self.bd
        d, dd = self.kin.det(Q)
        return d, np.einsum("nk,nkx->nx", dd, self.Ad)


def _joint_quintic_guess(params, q0, theta0, target, t_final, elbow, spline, problem):
    """Knot values of a joint quintic to the target's IK at the attitude it arrives with, or None.

    theta0(T) of the joint quintic to IK(target, th) is a function g(th); the guess takes a root
    of g(th) = th found by scanning th over a turn and refining with Brent's method (or, with no
    root, the th where |g(th) - th| is least).
    """
    def knots_for(th):
        try:
            qf = inverse_kinematics(params, target, th, elbow)
        except UnreachablePoseError:
            return None
        for i in (0, 1):  # nearest windings of q1, q2 to the start; q3 keeps theta_E's winding
            qf[i] += 2 * np.pi * np.round((q0[i] - qf[i]) / (2 * np.pi))
        qf[2] = target[2] - th - qf[0] - qf[1]
        return spline.x_quintic(qf)

    def residual(th):
        x = knots_for(th)
        return np.nan if x is None else problem.final_theta0(x)[0] - th

    ths = theta0 + np.linspace(-np.pi, np.pi, 73)
    r = np.array([residual(th) for th in ths])
    ok = np.isfinite(r)
    if not ok.any():
        return None
    for i in sorted((i for i in range(len(ths) - 1) if ok[i] and ok[i + 1] and r[i] * r[i + 1] <= 0),
                    key=lambda i: abs(ths[i] - theta0)):
        th = brentq(residual, ths[i], ths[i + 1], xtol=1e-13)
        if abs(residual(th)) < 1e-9:  # a root, not a jump of the windings
            return knots_for(th)
    return knots_for(ths[ok][np.argmin(np.abs(r[ok]))])


def _violations(prog, result, bindings):
    """(name, violation) of the most violated constraint at the result."""
    worst = ("none", 0.0)
    for name, b in bindings:
        v = np.atleast_1d(result.EvalBinding(b))
        lb, ub = b.evaluator().lower_bound(), b.evaluator().upper_bound()
        viol = float(np.max(np.concatenate([[0.0], lb - v, v - ub])))
        if viol > worst[1]:
            worst = (name, viol)
    return worst


def _solver_instance(name):
    from pydrake.solvers import IpoptSolver, SnoptSolver

    if name == "auto":
        s = SnoptSolver()
        if s.available() and s.enabled():
            return "snopt", s
        return "ipopt", IpoptSolver()
    s = SnoptSolver() if name == "snopt" else IpoptSolver()
    if not (s.available() and s.enabled()):
        raise ValueError(f"solver {name!r} is not available in this pydrake")
    return name, s


def _solve_once(kin, spline, target, theta0, h_cm, limits, cost, theta0_target, sign,
                margin, x0, solver_name, solver, quad):
    """One solve from x0; returns (program, result, the solution x or None, named bindings).

    The program's variables are y with x = x0 + T y, T = L^-T for the Cholesky factor L of the
    smoothness Hessian: the smoothness integral is |y|^2 + linear in y, which conditions the
    quasi-Newton Hessians of both solvers (without it SNOPT needed 15 s instead of 1 s at
    32 intervals).
    """
    from pydrake.solvers import MathematicalProgram, SolverOptions

    H, g, c = _smoothness_quadratic(spline)
    T = np.linalg.inv(np.linalg.cholesky(H).T)
    x0 = np.asarray(x0, float)

    def lift(fn):  # fn(x) -> (value, dvalue/dx) as a function of y
        def fy(y):
            val, J = fn(x0 + T @ y)
            return val, J @ T
        return fy

    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(spline.nx, "y")
    bindings = []
    smooth_scale = 1.0
    if cost == "base":
        s_var = prog.NewContinuousVariables(1, "excursion")
        prog.AddLinearCost(np.array([1.0]), 0.0, s_var)
        smooth_scale = BASE_REGULARIZATION
        prog.AddBoundingBoxConstraint(0.0, np.inf, s_var)
    # x^T H x + g^T x + c with x = x0 + T y; T^T H T = I
    prog.AddQuadraticCost(2 * smooth_scale * np.eye(spline.nx), smooth_scale * T.T @ (2 * H @ x0 + g),
                          smooth_scale * float(x0 @ H @ x0 + g @ x0 + c), y, is_convex=True)

    for name, (A, b) in _limit_rows(spline).items():
        lim = (limits.qdot_max if name == "joint rate" else limits.qddot_max) * (1 - _TIGHTEN)
        b0 = A @ x0 + b
        bindings.append((name, prog.AddLinearConstraint(A @ T, -lim - b0, lim - b0, y)))

    iq = np.arange(spline.nx - spline.nj, spline.nx)  # q(T)

    def pose_fn(z):
        th, dth = quad.final_theta0(z)
        p, dq, dt = kin.pose(z[iq], th)
        J = np.outer(dt, dth)
        J[:, iq] += dq
        return p - target, J

    if quad.spatial:  # position and the rotation vector of R_target^T R_E (``pdw_attitude``)
        from ffsms_drake.planning import pdw_attitude as att

        def pose_fn(z):  # noqa: F811 - the spatial pose replaces the planar one
            return att.pose_residual(kin, quad, z, iq, target)

    npose = 6 if quad.spatial else 3
    bindings.append(("final pose", prog.AddConstraint(_with_gradient(lift(pose_fn)), np.zeros(npose),
                                                      np.zeros(npose), y, description="final pose")))

    def det_fn(z):
        d, dd = quad.det(z)
        return sign * d, sign * dd

    nd = quad.Ad.shape[0]
    bindings.append(("|det J*| margin", prog.AddConstraint(_with_gradient(lift(det_fn)), np.full(nd, margin),
                                                          np.full(nd, np.inf), y, description="det J* margin")))
    if cost == "base-return":
        def ret_fn(z):
            if quad.spatial:
                return att.rotation_residual(quad, z, theta0_target)
            th, dth = quad.final_theta0(z)
            return np.array([th - theta0_target]), dth[None, :]

        nr = 3 if quad.spatial else 1
        bindings.append(("final base attitude", prog.AddConstraint(_with_gradient(lift(ret_fn)), np.zeros(nr),
                                                                   np.zeros(nr), y, description="final theta0")))
    if cost == "base" and quad.spatial:
        # s >= |phi_c| for each component of phi_k = log(R0(0)^T R0(t_k)) at the panel ends: the
        # planar epigraph per axis (an s^2 >= |phi|^2 form, degenerate as the turn goes to zero,
        # had SNOPT fail and IPOPT take 131 s on spatial7)
        def exc_fn(ys):
            z, s = x0 + T @ ys[:-1], ys[-1]
            e, de = att.excursions(quad, z)
            e, de = e.ravel(), de.reshape(e.size, -1) @ T
            J = np.zeros((2 * e.size, ys.size))
            J[: e.size, :-1], J[e.size:, :-1] = -de, de
            J[:, -1] = 1.0
            return np.concatenate([s - e, s + e]), J

        P = 6 * quad.n_panels
        bindings.append(("base excursion", prog.AddConstraint(_with_gradient(exc_fn), np.zeros(P), np.full(P, np.inf),
                                                              np.concatenate([y, s_var]),
                                                              description="base excursion")))
        prog.SetInitialGuess(s_var, [np.abs(att.excursions(quad, x0)[0]).max()])
    elif cost == "base":
        def exc_fn(ys):
            z, s = x0 + T @ ys[:-1], ys[-1]
            th, dth = quad.theta0_panel_ends(z)
            dev = th - theta0
            val = np.concatenate([s - dev, s + dev])
            J = np.zeros((val.size, ys.size))
            J[: dev.size, :-1] = -dth @ T
            J[dev.size:, :-1] = dth @ T
            J[:, -1] = 1.0
            return val, J

        P = quad.n_panels
        bindings.append(("base excursion", prog.AddConstraint(_with_gradient(exc_fn), np.zeros(2 * P),
                                                              np.full(2 * P, np.inf), np.concatenate([y, s_var]),
                                                              description="base excursion")))
        th_guess, _ = quad.theta0_panel_ends(x0)
        prog.SetInitialGuess(s_var, [np.abs(th_guess - theta0).max()])
    prog.SetInitialGuess(y, np.zeros(spline.nx))

    opts = SolverOptions()
    for key, value in (SNOPT_OPTIONS if solver_name == "snopt" else IPOPT_OPTIONS).items():
        opts.SetOption(solver.solver_id(), key, value)
    result = solver.Solve(prog, None, opts)
    return prog, result, x0 + T @ result.GetSolution(y), bindings
