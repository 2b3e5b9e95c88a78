"""A spatial base's attitude along a planned spline: the Magnus expansion on the planner's panels.

In spatial mode the base turns at its base-frame angular velocity w_b(q, q') (``ModelKinematics``
at zero momentum: v_b = -M_bb^-1 M_bq q', the general Eq. (2-28)), R0' = R0 [w_b]x. Rotations do
not commute, so R0 is not a quadrature as theta0 is in the plane; on each panel of
``pdw_problem._Problem`` (``PANELS`` per knot interval, ``NODES`` Gauss-Legendre nodes each) it
advances by exp([Omega]x) with the first two terms of the Magnus expansion of the right-invariant
equation,

    Omega = int w dt - 1/2 int_0^h int_0^t w(t) x w(s) ds dt,

the inner integral by the Gauss collocation weights a_ij = int_0^{t_i} L_j (the Gauss
Runge-Kutta matrix on the same nodes), so Omega = sum_i b_i w_i - 1/2 sum_ij b_i a_ij w_i x w_j.
The next term is of fifth order in the panel length times |w|^2 |w'|, far below the planner's
pose tolerance for a base that turns slowly. The derivatives are exact: a right perturbation
R_k exp([d_k]x) of the k-th panel end obeys d_k = E_k^T d_{k-1} + J_r(Omega_k) dOmega_k
(E_k = exp([Omega_k]x), J_r the right Jacobian of SO(3)), with dOmega_k from the q- and
q'-derivatives of w_b chained through the spline's affine maps. In the plane Omega is the
quadrature of theta0' alone, which is ``_Problem``'s (the thesis's) and stays it.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from ffsms_drake.planning.pdw_model import skew
from ffsms_drake.planning.pdw_problem import _Problem

# Panels per knot interval and Gauss nodes per panel. The truncated Magnus term makes the error
# fall with the fourth power of the panel length: on a spatial7 quintic turning the base by
# 13 deg in 6 s (8 intervals), R0(T) against solve_ivp (DOP853, rtol 1e-13) is off by 6e-8 rad at
# 2 panels of 6 nodes and 7e-10 rad at 6 panels of 3 nodes (nodes per interval 12 and 18).
PANELS, NODES = 6, 3


def so3_exp(w) -> np.ndarray:
    """exp([w]x), Rodrigues' formula."""
    th = float(np.linalg.norm(w))
    K = skew(w)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K


def so3_log(R) -> np.ndarray:
    """The rotation vector of R (angle < pi), via Drake's AngleAxis."""
    aa = RotationMatrix(np.asarray(R, float)).ToAngleAxis()
    return aa.axis() * aa.angle()


def right_jacobian(w) -> np.ndarray:
    """J_r(w): exp([w + dw]x) = exp([w]x) exp([J_r dw]x) to first order."""
    th = float(np.linalg.norm(w))
    K = skew(w)
    if th < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 6.0
    return np.eye(3) - (1 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K


def right_jacobian_inverse(w) -> np.ndarray:
    """J_r(w)^-1: d log(R exp([d]x)) = J_r^-1(log R) d."""
    th = float(np.linalg.norm(w))
    K = skew(w)
    if th < 1e-6:
        return np.eye(3) + 0.5 * K + K @ K / 12.0
    return np.eye(3) + 0.5 * K + (1 / th**2 - (1 + np.cos(th)) / (2 * th * np.sin(th))) * K @ K


def _collocation(nodes):
    """a_ij = int_0^{t_i} L_j(s) ds on [0, 1] for the Lagrange basis L_j of the nodes."""
    m = len(nodes)
    a = np.zeros((m, m))
    for j in range(m):
        others = np.delete(nodes, j)
        L = np.poly1d(np.poly(others) / np.prod(nodes[j] - others))
        Li = L.integ()
        a[:, j] = Li(nodes) - Li(0.0)
    return a


class _SpatialProblem(_Problem):
    """``_Problem`` with a spatial base: R0 at the panel ends by the Magnus expansion (see the module)."""

    spatial = True

    def __init__(self, kin, spline, R0, h_cm=0.0):
        super().__init__(kin, spline, 0.0, h_cm, panels=PANELS, nodes=NODES)
        self.R0 = np.asarray(R0, float)
        xg, wg = np.polynomial.legendre.leggauss(NODES)
        u = (xg + 1) / 2  # the nodes on [0, 1]
        hp = spline.h / PANELS  # the panel's length
        self.b = wg / 2 * hp
        self.a = _collocation(u) * hp

    def panel_rotations(self, x):
        """(E_k (P, 3, 3), Omega_k (P, 3), dOmega_k (P, 3, nx))."""
        Q = self.Aq @ x + self.bq
        V = self.Av @ x + self.bv
        w, dq, dv = self.kin.base_rate(Q, V)
        dw = np.einsum("nak,nkx->nax", dq, self.Aq) + np.einsum("nak,nkx->nax", dv, self.Av)  # (N, 3, nx)
        m = NODES
        P = self.n_panels
        w, dw = w.reshape(P, m, 3), dw.reshape(P, m, 3, -1)
        inner = np.einsum("ij,pjc->pic", self.a, w)  # int_0^{t_i} w, (P, m, 3)
        dinner = np.einsum("ij,pjcx->picx", self.a, dw)
        Om = np.einsum("i,pic->pc", self.b, w) - 0.5 * np.einsum("i,pic->pc", self.b, np.cross(w, inner))
        # d(w_i x s_i) = -[s_i]x dw_i + [w_i]x ds_i
        cross_d = (-np.einsum("piab,pibx->piax", _skews(inner), dw) + np.einsum("piab,pibx->piax", _skews(w), dinner))
        dOm = np.einsum("i,picx->pcx", self.b, dw) - 0.5 * np.einsum("i,picx->pcx", self.b, cross_d)
        E = np.array([so3_exp(o) for o in Om])
        return E, Om, dOm

    def rotations(self, x):
        """R0 at every panel end (P, 3, 3) and d (P, 3, nx): R_k exp([d_k dx]x) to first order.
        The last x's are kept: the pose, excursion and return constraints ask at the same x."""
        key = np.asarray(x, float).tobytes()
        if getattr(self, "_last", (None,))[0] == key:
            return self._last[1]
        out = self._rotations(x)
        self._last = (key, out)
        return out

    def _rotations(self, x):
        E, Om, dOm = self.panel_rotations(x)
        R = self.R0.copy()
        d = np.zeros((3, x.size))
        Rs, ds = [], []
        for k in range(len(E)):
            R = R @ E[k]
            d = E[k].T @ d + right_jacobian(Om[k]) @ dOm[k]
            Rs.append(R)
            ds.append(d)
        return np.array(Rs), np.array(ds)

    def final_rotation(self, x):
        Rs, ds = self.rotations(x)
        return Rs[-1], ds[-1]


def _skews(v):
    """[v]x for an array of 3-vectors (..., 3) -> (..., 3, 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def pose_residual(kin, problem, x, iq, target: RigidTransform):
    """[p_E - p_target; log(R_target^T R_E)] (6,) at the path's end and its Jacobian (6, nx)."""
    RT, dT = problem.final_rotation(x)
    p, dp, Rb, dRb = kin.relative_pose(x[iq])
    R_E = RT @ Rb
    r = so3_log(target.rotation().matrix().T @ R_E)
    J = np.zeros((6, x.size))
    J[:3] = -RT @ skew(p) @ dT
    J[:3, iq] += RT @ dp
    psi = np.array([_vee(Rb.T @ dRb[k]) for k in range(kin.n)]).T  # (3, n), body-frame rates of R_b
    Jr = right_jacobian_inverse(r)
    J[3:] = Jr @ Rb.T @ dT
    J[3:, iq] += Jr @ psi
    return np.concatenate([RT @ p - target.translation(), r]), J


def rotation_residual(problem, x, R_target):
    """log(R_target^T R0(T)) (3,) and its Jacobian (3, nx)."""
    RT, dT = problem.final_rotation(x)
    r = so3_log(np.asarray(R_target, float).T @ RT)
    return r, right_jacobian_inverse(r) @ dT


def excursions(problem, x):
    """The rotation vectors phi_k = log(R0(0)^T R0(t_k)) at the panel ends (P, 3) and their
    Jacobian (P, 3, nx)."""
    Rs, ds = problem.rotations(x)
    val, J = np.zeros((len(Rs), 3)), np.zeros((len(Rs), 3, x.size))
    for k in range(len(Rs)):
        val[k] = so3_log(problem.R0.T @ Rs[k])
        J[k] = right_jacobian_inverse(val[k]) @ ds[k]
    return val, J


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


__all__ = ["excursions", "pose_residual", "right_jacobian", "right_jacobian_inverse", "rotation_residual", "so3_exp",
           "so3_log"]
