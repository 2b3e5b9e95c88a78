"""The reduced dynamics and end-effector outputs of a ``FreeFloatingModel`` with their exact
derivatives, on the model's AutoDiffXd plant (math only; the nonlinear MPC's prediction model).

A quantity is a :class:`Dual`: its value and its gradient with respect to the caller's seeds
(forward mode). The plant's own routines (``CalcMassMatrix``, ``CalcBiasTerm``,
``MapVelocityToQDot``, frame poses and spatial velocities, the CM) run on AutoDiffXd; the
elimination of the base (linear solves with the blocks of the mass matrix) runs on the values
and gradients with numpy, which gives the same derivatives as AutoDiffXd through every
operation (d(A^-1 B) = A^-1 (dB - dA A^-1 B)) at a fraction of the Python calls. No finite
differences.

The state is x = (a, q, q'): a the base attitude the outputs need (none in joint space; planar
theta0, rad; spatial the unit quaternion (w, x, y, z) of the base in the world), then the arm's
q and q'. At zero momentum (the only case here) the base velocity is
v_b = -M_bb^-1 M_bq q' (Eq. (2-28) in general) and the arm's equation of motion is
H* q'' + b* = tau (Eq. (2-56), Eq. (2-57)); see ``free_floating``.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from ffsms_drake.model.free_floating import FreeFloatingModel


class Dual:
    """A value (array) and its gradient (value.shape + (k,)) with respect to k seeds."""

    __slots__ = ("v", "g")

    def __init__(self, v, g):
        self.v, self.g = v, g

    @classmethod
    def of(cls, A) -> "Dual":
        """From an AutoDiffXd array (entries without derivatives count as constants), or a
        float array (a constant with no seeds)."""
        if np.asarray(A).dtype != object:
            A = np.asarray(A, float)
            return cls(A, np.zeros(A.shape + (0,)))
        A = np.asarray(A, dtype=object)
        flat = A.reshape(-1)
        G = ExtractGradient(flat)
        return cls(ExtractValue(flat).reshape(A.shape), G.reshape(A.shape + (G.shape[1],)))

    @classmethod
    def seed(cls, v) -> "Dual":
        """A vector seeded on itself (identity gradient)."""
        v = np.asarray(v, float)
        return cls(v, np.eye(v.size))

    @classmethod
    def constant(cls, v, k: int) -> "Dual":
        """A constant (zero gradient) among k seeds."""
        v = np.asarray(v, float)
        return cls(v, np.zeros(v.shape + (k,)))

    @property
    def k(self) -> int:
        """The number of seeds."""
        return self.g.shape[-1]

    def autodiff(self) -> np.ndarray:
        """As an AutoDiffXd array of the same shape (floats without seeds)."""
        if self.k == 0:
            return self.v
        return InitializeAutoDiff(self.v.reshape(-1), self.g.reshape(self.v.size, self.k)).reshape(self.v.shape)

    def __getitem__(self, i):
        return Dual(self.v[i], self.g[i])

    def __add__(self, o):
        return Dual(self.v + o.v, self.g + o.g)

    def __sub__(self, o):
        return Dual(self.v - o.v, self.g - o.g)

    def __neg__(self):
        return Dual(-self.v, -self.g)

    def scale(self, c: float) -> "Dual":
        """c times this, c a float."""
        return Dual(c * self.v, c * self.g)

    @property
    def T(self) -> "Dual":
        """The transpose of a matrix."""
        return Dual(self.v.T, np.swapaxes(self.g, 0, 1))

    def __matmul__(self, o):
        # d(AB) = dA B + A dB, the seed axis last
        g = np.einsum("ij...,jk->ik...", self.g, o.v) if o.v.ndim == 2 else np.einsum("ij...,j->i...", self.g, o.v)
        g = g + np.einsum("ij,j...->i...", self.v, o.g)
        return Dual(self.v @ o.v, g)

    def matmul_const(self, A: np.ndarray) -> "Dual":
        """A @ self for a constant matrix A."""
        return Dual(A @ self.v, np.einsum("ij,j...->i...", A, self.g))


def concat(parts) -> "Dual":
    """The Duals (vectors) stacked."""
    return Dual(np.concatenate([p.v for p in parts]), np.concatenate([p.g for p in parts]))


def solve(A: Dual, B: Dual) -> Dual:
    """A^-1 B and its gradient A^-1 (dB - dA A^-1 B) (B a vector or a matrix)."""
    X = np.linalg.solve(A.v, B.v)
    dA = np.moveaxis(A.g, -1, 0)  # (k, n, n)
    dB = np.moveaxis(B.g, -1, 0)
    rhs = dB - (dA @ X if X.ndim == 2 else np.einsum("kij,j->ki", dA, X))
    if X.ndim == 1:
        dX = np.linalg.solve(A.v, rhs.T).T
    else:
        dX = np.linalg.solve(A.v[None], rhs) if rhs.shape[0] else rhs
    return Dual(X, np.moveaxis(dX, 0, -1))


class FreeFloatingAutoDiff:
    """Rates and end-effector outputs of a FreeFloatingModel in x = (a, q, q') (see the module).

    Args:
        model: the controller's FreeFloatingModel (its inertia factors are read when this is made).
        with_attitude: whether x carries the base attitude a (Cartesian space) or not (joint space:
            H* and b* depend on q alone at zero momentum).
    """

    def __init__(self, model: FreeFloatingModel, with_attitude: bool):
        self.model, self.n, self.mode = model, model.n, model.mode
        plant, ctx = model._autodiff()
        ctx.SetTimeStateAndParametersFrom(model._context)  # the model's inertia factors
        ctx_double = model.plant.CreateDefaultContext()
        ctx_double.SetTimeStateAndParametersFrom(model._context)
        # one code path, two scalar types: AutoDiffXd where the caller seeds derivatives, the double
        # plant for values alone (a solver's line search; a third of the AutoDiffXd pass's time)
        self._scalar = {True: (plant, ctx, plant.get_frame(model._ee_frame.index())),
                        False: (model.plant, ctx_double, model._ee_frame)}
        self.plant, self.context, self._ee = self._scalar[True]
        self.n_att = (1 if model.mode == "planar" else 4) if with_attitude else 0
        self.n_x = self.n_att + 2 * self.n
        self._bq, self._bv, self._aq, self._av = model._bq, model._bv, model._aq, model._av
        self._x_default = model._x_default.copy()
        self._x_default[self._bq] = [0.0, 0.0, 0.0] if model.mode == "planar" else [1.0, 0, 0, 0, 0, 0, 0]
        # the rows of the base's positions that the attitude sets
        self._att_rows = self._bq[[2]] if model.mode == "planar" else self._bq[:4]

    def _load(self, x: Dual):
        """Positions and (zero-momentum) velocities of the plant's context at x (AutoDiffXd when x
        carries seeds, double otherwise); returns (q', v_b, v, M blocks) as Duals."""
        n, na, k = self.n, self.n_att, x.k
        pv = self._x_default.copy()
        pg = np.zeros((pv.size, k))
        pv[self._aq], pg[self._aq] = x.v[na:na + n], x.g[na:na + n]
        if na:
            pv[self._att_rows], pg[self._att_rows] = x.v[:na], x.g[:na]
        self.plant, self.context, self._ee = self._scalar[k > 0]  # the later calls read these
        plant, ctx = self.plant, self.context
        plant.SetPositions(ctx, Dual(pv, pg).autodiff())
        M = Dual.of(plant.CalcMassMatrix(ctx))
        bv, av = self._bv, self._av
        Mbb, Mbq, Mqq = M[np.ix_(bv, bv)], M[np.ix_(bv, av)], M[np.ix_(av, av)]
        qd = x[na + n:]
        vb = -solve(Mbb, Mbq @ qd)  # zero momentum: Eq. (2-28) in general
        vv = np.zeros(plant.num_velocities())
        vg = np.zeros((vv.size, k))
        vv[av], vg[av] = qd.v, qd.g
        vv[bv], vg[bv] = vb.v, vb.g
        v = Dual(vv, vg)
        plant.SetVelocities(ctx, v.autodiff())
        return qd, vb, v, (Mbb, Mbq, Mqq)

    def rates(self, x: Dual, tau: Dual) -> Dual:
        """dx/dt = (a', q', q'') at x under the joint torques tau (N m): Eq. (2-56), Eq. (2-57)."""
        qd, vb, v, (Mbb, Mbq, Mqq) = self._load(x)
        Cv = Dual.of(self.plant.CalcBiasTerm(self.context))
        bv, av = self._bv, self._av
        Minv = solve(Mbb, Dual(np.column_stack([Mbq.v, Cv.v[bv]]),
                               np.concatenate([Mbq.g, Cv.g[bv][:, None]], axis=1)))
        n = self.n
        H = Mqq - Mbq.T @ Minv[:, :n]  # H* of Eq. (2-57)
        b = Cv[av] - Mbq.T @ Minv[:, n]  # b* of Eq. (2-56)
        qdd = solve(H, tau - b)
        parts = [qd, qdd]
        if self.n_att == 1:
            parts.insert(0, vb[np.array([2])])  # theta0' (the planar joint's velocities are x', y', theta')
        elif self.n_att == 4:
            qdot_all = Dual.of(self.plant.MapVelocityToQDot(self.context, v.autodiff()))
            parts.insert(0, qdot_all[self._bq[:4]])
        return concat(parts)

    def end_effector(self, x: Dual):
        """(p_E (3, with the system CM at the origin, Eq. (2-8)), R_E (3 x 3), w_E (3), v_E (3)) at x,
        world frame, Duals (m, -, rad/s, m/s)."""
        self._load(x)
        plant, ctx = self.plant, self.context
        X = self._ee.CalcPoseInWorld(ctx)
        p = Dual.of(X.translation()) - Dual.of(plant.CalcCenterOfMassPositionInWorld(ctx))
        R = Dual.of(X.rotation().matrix())
        V = self._ee.CalcSpatialVelocityInWorld(ctx)
        return p, R, Dual.of(V.rotational()), Dual.of(V.translational())

    def planar_theta_E(self, x: Dual) -> Dual:
        """theta_E = theta0 + sum s_i q_i + c, rad (``FreeFloatingModel.theta_E``)."""
        m = self.model
        row = np.concatenate([[1.0], m._axis_signs, np.zeros(self.n)])[None, :]
        return Dual(row @ x.v + m._theta_offset, row @ x.g)


__all__ = ["Dual", "FreeFloatingAutoDiff", "concat", "solve"]
