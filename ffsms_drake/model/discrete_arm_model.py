"""A discrete-time model of any free-floating arm at a sample period Ts, for the Kalman filters.

The generalization of ``discrete_model.DiscreteFFSMSModel`` (the thesis arm's closed forms) to a
``FreeFloatingModel`` of n joints, planar or spatial, with the same duck-typed interface
(``ffsms_drake.estimation.ekf``). The continuous dynamics are the reduced ones of the arm-model
interface: the base velocity from the conserved momentum and the arm's equation of motion,

    v_b = M_bb^-1 (p_b - M_bq q')                       (Eq. (2-28) in general)
    H*(q) q'' + b*(q, q') = u + d                         (Eq. (2-56), H* of Eq. (2-57))
    d' = 0

and the base attitude integrated from the base's angular velocity: planar theta0' (the third base
velocity), spatial the unit quaternion of the base, q0' = 1/2 [0, w] (x) q0 with w the world-frame
angular velocity. One sample is ``substeps`` classical RK4 steps with u (+ d) held.

State. Planar: x = (theta0, q (n), q' (n) [, d (n)]), for 3 joints the thesis arm's layout.
Spatial: the stored state x = (q0 (4, w x y z), q (n), q' (n) [, d (n)]) and, for the filters'
covariance, the error state dx = (dtheta (3), dq, dq', dd): a multiplicative attitude error,
q0 = q0_hat (x) exp(dtheta / 2) (a rotation vector in the base frame). ``plus`` and ``minus``
map between them; ``n_x`` is the error state's size (the covariance's), ``state_size`` the stored
one. After every step and every ``plus`` the quaternion is normalized, so it stays unit by
construction; the attitude carries no process noise (it follows from the momentum, as theta0 of
the thesis arm). The position of the system CM is the world origin (Eq. (2-8)), as the plant puts
it: the model holds angular momentum only (a linear momentum would move the CM; refused).

Output: the measured signals of ``signals.MeasuredLayout(n, mode)`` (all of them: 2n + 8 planar,
2n + 26 spatial), what the plant outputs at that state, with each quaternion's sign w >= 0 as the
plant fixes it; ``measurement_signs`` tells a filter which quaternions to flip into the measured
one's hemisphere (a rotation near pi has both signs within the noise).

Jacobians: F = d(f(x + dx, u) - f(x, u))/ddx and H = dh(x + dx)/ddx (error-state
coordinates) by forward-mode automatic differentiation: the plant's terms (mass matrix, bias
term, frame poses and velocities, CM) by Drake's MultibodyPlant<AutoDiffXd>, carried through the
linear solves, the quaternion products and the RK4 stages by the chain rule on (value, gradient)
arrays. Exact to rounding; no finite differences.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from ffsms_drake.common.checks import finite_vector, positive
from ffsms_drake.model.free_floating import BASE_JOINT, END_EFFECTOR_FRAME, FreeFloatingModel
from ffsms_drake.model.signals import MeasuredLayout


# ---- forward-mode arithmetic on (value, gradient) pairs: gradient shape = value shape + (n_d,) ----
def _ad_in(v, g):
    """The plant's vector from a pair: AutoDiffXd with the gradient, or floats when it is empty."""
    return v if g.shape[-1] == 0 else InitializeAutoDiff(v, g).ravel()


def _ad_out(a):
    """(value, gradient) of an AutoDiffXd (or float: an empty gradient) vector or matrix."""
    if np.asarray(a).dtype != object:
        a = np.asarray(a, dtype=float)
        return a, np.zeros(a.shape + (0,))
    a = np.asarray(a, dtype=object)
    v = ExtractValue(a).reshape(a.shape)
    g = ExtractGradient(a)  # rows in column-major order of ``a``
    if a.ndim == 2:
        g = g.reshape(a.shape[1], a.shape[0], -1).transpose(1, 0, 2)
    return v, g


def _matmul(A, B):
    """(A B, d(A B)) of pairs; B a matrix or a vector."""
    (Av, Ag), (Bv, Bg) = A, B
    if Bv.ndim == 1:
        return Av @ Bv, np.einsum("ijd,j->id", Ag, Bv) + Av @ Bg
    return Av @ Bv, np.einsum("ijd,jk->ikd", Ag, Bv) + np.einsum("ij,jkd->ikd", Av, Bg)


def _solve(A, B):
    """(A^-1 B, its derivative) of pairs: dX = A^-1 (dB - dA X)."""
    (Av, Ag), (Bv, Bg) = A, B
    X = np.linalg.solve(Av, Bv)
    if Bv.ndim == 1:
        rhs = Bg - np.einsum("ijd,j->id", Ag, X)
        return X, np.linalg.solve(Av, rhs)
    rhs = Bg - np.einsum("ijd,jk->ikd", Ag, X)
    k, m, nd = rhs.shape
    return X, np.linalg.solve(Av, rhs.reshape(k, m * nd)).reshape(k, m, nd)


def quaternion_product(a, b):
    """a (x) b of (w, x, y, z) quaternions; a and b (4, ...) broadcast over trailing axes."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _qmul(a, b):
    """Quaternion product of pairs (the product is bilinear)."""
    (av, ag), (bv, bg) = a, b
    return quaternion_product(av, bv), quaternion_product(ag, bv[:, None]) + quaternion_product(av[:, None], bg)


def _normalized(q):
    """q / |q| of a pair: its derivative g / |q| - q (q . g) / |q|^3."""
    v, g = q
    r = float(np.linalg.norm(v))
    u = v / r
    return u, (g - np.outer(u, u @ g)) / r


def quaternion_exp(r) -> np.ndarray:
    """The unit quaternion of the rotation vector r (rad): (cos(|r|/2), sin(|r|/2) r / |r|)."""
    r = np.asarray(r, float)
    a = float(np.linalg.norm(r))
    s = 0.5 if a < 1e-8 else math.sin(0.5 * a) / a  # sin(a/2)/a -> 1/2
    return np.concatenate([[math.cos(0.5 * a)], s * r])


def quaternion_log(q) -> np.ndarray:
    """The rotation vector (rad, angle in [0, pi]) of a unit quaternion (either sign)."""
    q = np.asarray(q, float)
    if q[0] < 0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * math.atan2(s, q[0]) / s * q[1:]


def _conjugate(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


class DiscreteArmModel:
    """x_{k+1} = f(x_k, u_k), y_k = h(x_k) of a free-floating arm at sample period ``Ts``, and the
    error-state Jacobians (see the module).

    Args:
        model: the estimator's FreeFloatingModel (its inertias as set on it).
        Ts: the sample period, s (> 0).
        momentum: the angular momentum the model holds about the CM: planar h_z (kg m^2/s, a
            float, or (0, 0, h_z)), spatial [h (3); P (3)] with P = 0; None: zero.
        with_disturbance: append a constant joint-torque disturbance d (n, N m) to the state;
            the arm is then driven by u + d.
        substeps: RK4 steps per sample (an integer >= 1).

    Attributes:
        n_x: the error state's size, planar 2n + 1, spatial 2n + 3 (+ n with d).
        state_size: the stored state's size, planar n_x, spatial n_x + 1 (the quaternion).
        n_u: n, the joint torques (N m). n_y: the measured layout's size. Ts, n, mode, layout.

    Raises:
        TypeError: ``model`` is not a FreeFloatingModel. ValueError naming ``Ts``, ``substeps``
        or ``momentum`` (not finite, or a linear momentum); the methods raise ValueError naming
        ``x``, ``u`` or ``y`` when it is not a finite vector of the right length.
    """

    def __init__(self, model: FreeFloatingModel, Ts: float, *, momentum=None, with_disturbance: bool = False,
                 substeps: int = 1):
        if not isinstance(model, FreeFloatingModel):
            raise TypeError(f"model must be a FreeFloatingModel, got {type(model).__name__}")
        self.Ts = positive("Ts", Ts)
        if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.arm, self.n, self.mode = model, model.n, model.mode
        self.spatial = model.mode == "spatial"
        self.with_disturbance, self.substeps = bool(with_disturbance), int(substeps)
        n = self.n
        self.layout = MeasuredLayout(n, model.mode)
        self.n_u, self.n_y = n, self.layout.size
        self.n_att = 3 if self.spatial else 1  # attitude entries of the error state
        self.n_d = n if self.with_disturbance else 0
        self.n_x = self.n_att + 2 * n + self.n_d
        self.state_size = self.n_x + (1 if self.spatial else 0)
        self._s_att = 4 if self.spatial else 1  # attitude entries of the stored state
        self.p_b = self._base_momentum(momentum)
        plant = model.plant
        base = plant.GetJointByName(BASE_JOINT)
        self._bq = np.arange(base.position_start(), base.position_start() + base.num_positions())
        self._bv = np.arange(base.velocity_start(), base.velocity_start() + base.num_velocities())
        joints = [plant.GetJointByName(j) for j in model.joint_names]
        self._aq = np.array([j.position_start() for j in joints], dtype=int)
        self._av = np.array([j.velocity_start() for j in joints], dtype=int)
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        self._x_default = plant.GetDefaultPositions().copy()
        self._x_default[self._bq] = 0.0
        # the value of the last F (H) pass, by its (x, u) (x): an EKF asks for f (h) right after
        self._last_f, self._last_h = (None, None), (None, None)

    def _base_momentum(self, momentum) -> np.ndarray:
        """p_b, the base's generalized momentum: N_b^T [h; 0] with N_b the constant map of the base
        joint's velocities to its twist (planar (x', y', theta'), spatial [w; v], world frame)."""
        if self.spatial:
            L = np.zeros(6) if momentum is None else finite_vector("momentum", momentum, 6)
            if np.any(L[3:]):
                raise ValueError(f"momentum: the estimator's model holds angular momentum only (the CM at the "
                                 f"origin), got a linear momentum {L[3:].tolist()}")
            return np.concatenate([L[:3], np.zeros(3)])
        if momentum is None:
            return np.zeros(3)
        if np.ndim(momentum) == 0:
            h = finite_vector("momentum", [momentum], 1)[0]
        else:
            px, py, h = finite_vector("momentum", momentum, 3)
            if px or py:
                raise ValueError(f"momentum: the estimator's model holds angular momentum only (the CM at the "
                                 f"origin), got a linear momentum {[px, py]}")
        return np.array([0.0, 0.0, h])

    def __repr__(self):
        return (f"DiscreteArmModel(n={self.n}, mode={self.mode!r}, Ts={self.Ts!r}, "
                f"with_disturbance={self.with_disturbance!r}, substeps={self.substeps!r})")

    # ---- the error state ---------------------------------------------------------------------
    def origin(self) -> np.ndarray:
        """A valid stored state: identity attitude, q = q' = 0, d = 0."""
        x = np.zeros(self.state_size)
        if self.spatial:
            x[0] = 1.0
        return x

    def plus(self, x, dx) -> np.ndarray:
        """x (+) dx: the attitude turned by the rotation vector dx[0:3] in the base frame
        (q0 (x) exp(dx / 2), normalized), the other entries added."""
        x, dx = self._x(x), finite_vector("dx", dx, self.n_x)
        if not self.spatial:
            return x + dx
        q = quaternion_product(x[:4], quaternion_exp(dx[:3]))
        return np.concatenate([q / np.linalg.norm(q), x[4:] + dx[3:]])

    def minus(self, x1, x0) -> np.ndarray:
        """x1 (-) x0: the error state dx with x0 (+) dx = x1 (attitude: log(q0^* (x) q1), rad)."""
        x1, x0 = self._x(x1), self._x(x0)
        if not self.spatial:
            return x1 - x0
        r = quaternion_log(quaternion_product(_conjugate(x0[:4]), x1[:4]))
        return np.concatenate([r, x1[4:] - x0[4:]])

    # ---- checks ------------------------------------------------------------------------------
    def _x(self, x):
        return finite_vector("x", x, self.state_size)

    def _u(self, u):
        return finite_vector("u", u, self.n_u)

    # ---- the dynamics on pairs ---------------------------------------------------------------
    def _seed(self, x, derivatives: bool = True):
        """Pairs (attitude, q, q', d) of the stored state x seeded on the error state (gradient
        width n_x), or with empty gradients (values only: the float plant, for f and h)."""
        n, na, nd = self.n, self.n_att, self.n_x if derivatives else 0
        eye = np.eye(self.n_x)[:, :nd]
        s = self._s_att
        if self.spatial:
            q0 = x[:4]
            g = np.zeros((4, nd))
            # d/ddtheta of q0 (x) (1, dtheta / 2) at 0
            if nd:
                g[:, :3] = 0.5 * quaternion_product(q0[:, None], np.vstack([np.zeros(3), np.eye(3)]))
            att = (q0.copy(), g)
        else:
            att = (x[:1].copy(), eye[:1])
        q = (x[s:s + n].copy(), eye[na:na + n])
        qd = (x[s + n:s + 2 * n].copy(), eye[na + n:na + 2 * n])
        d = (x[s + 2 * n:].copy(), eye[na + 2 * n:])
        return att, q, qd, d

    def _torque(self, u, d):
        """The torque pair driving the arm: u + d (d a state, with its derivative), or u."""
        return (u + d[0], d[1].copy()) if self.with_disturbance else (u.copy(), np.zeros((self.n, d[1].shape[1])))

    def _positions(self, att, q):
        """The plant's positions as a pair (base at the origin: the dynamics are translation-free)."""
        nd = q[1].shape[1]
        v = self._x_default.copy()
        g = np.zeros((self._nq, nd))
        if self.spatial:
            v[self._bq[:4]], g[self._bq[:4]] = att
        else:
            v[self._bq[2]], g[self._bq[2]] = att[0][0], att[1][0]
        v[self._aq], g[self._aq] = q
        return v, g

    def _mass(self, att, q):
        """(plant, its context at (att, q), the mass matrix M as a pair): the AutoDiffXd plant when the
        pairs carry derivatives, else the float one."""
        if q[1].shape[1]:
            plant, ctx = self.arm._autodiff()  # the model's AutoDiffXd plant, its inertia factors synced
        else:
            plant, ctx = self.arm.plant, self.arm._context  # the model's own float context, likewise
        pos = self._positions(att, q)
        plant.SetPositions(ctx, _ad_in(*pos))
        return plant, ctx, _ad_out(plant.CalcMassMatrix(ctx))

    def _base_velocity(self, M, qd):
        """v_b = M_bb^-1 (p_b - M_bq q') as a pair."""
        (Mv, Mg) = M
        bb, bq = np.ix_(self._bv, self._bv), np.ix_(self._bv, self._av)
        Mbb, Mbq = (Mv[bb], Mg[bb]), (Mv[bq], Mg[bq])
        mq = _matmul(Mbq, qd)
        return _solve(Mbb, (self.p_b - mq[0], -mq[1]))

    def _velocities(self, v_b, qd):
        nd = qd[1].shape[1]
        v, g = np.zeros(self._nv), np.zeros((self._nv, nd))
        v[self._bv], g[self._bv] = v_b
        v[self._av], g[self._av] = qd
        return v, g

    def _rates(self, att, q, qd, tau):
        """(attitude', q', q'') as pairs under the torque pair ``tau``: Eq. (2-28) in general, Eq. (2-56)."""
        plant, ctx, M = self._mass(att, q)
        v_b = self._base_velocity(M, qd)
        plant.SetVelocities(ctx, _ad_in(*self._velocities(v_b, qd)))
        Cv = _ad_out(plant.CalcBiasTerm(ctx))
        (Mv, Mg) = M
        bb, bq, qq = np.ix_(self._bv, self._bv), np.ix_(self._bv, self._av), np.ix_(self._av, self._av)
        Mbb, Mbq, Mqq = (Mv[bb], Mg[bb]), (Mv[bq], Mg[bq]), (Mv[qq], Mg[qq])
        Cb, Cq = (Cv[0][self._bv], Cv[1][self._bv]), (Cv[0][self._av], Cv[1][self._av])
        rhs = (np.column_stack([Mbq[0], Cb[0]]), np.concatenate([Mbq[1], Cb[1][:, None]], axis=1))
        X = _solve(Mbb, rhs)  # M_bb^-1 [M_bq, (C v)_b]
        MqbX = _matmul((Mbq[0].T, Mbq[1].transpose(1, 0, 2)), X)
        n = self.n
        H = (Mqq[0] - MqbX[0][:, :n], Mqq[1] - MqbX[1][:, :n])  # H*, Eq. (2-57)
        b = (Cq[0] - MqbX[0][:, n], Cq[1] - MqbX[1][:, n])  # b*, Eq. (2-56)
        qdd = _solve(H, (tau[0] - b[0], tau[1] - b[1]))
        if self.spatial:
            w = (np.concatenate([[0.0], v_b[0][:3]]), np.vstack([np.zeros((1, v_b[1].shape[1])), v_b[1][:3]]))
            qw = _qmul(w, att)  # q0' = 1/2 [0, w] (x) q0, w in the world frame
            att_rate = (0.5 * qw[0], 0.5 * qw[1])
        else:
            att_rate = (v_b[0][2:3], v_b[1][2:3])
        return att_rate, qd, qdd

    def _step_pairs(self, att, q, qd, tau):
        """``substeps`` RK4 steps on pairs; the quaternion normalized at the end."""
        dt = self.Ts / self.substeps
        z = [att, q, qd]

        def add(z, k, h):
            return [(zi[0] + h * ki[0], zi[1] + h * ki[1]) for zi, ki in zip(z, k)]

        for _ in range(self.substeps):
            k1 = self._rates(*z, tau)
            k2 = self._rates(*add(z, k1, 0.5 * dt), tau)
            k3 = self._rates(*add(z, k2, 0.5 * dt), tau)
            k4 = self._rates(*add(z, k3, dt), tau)
            z = [(zi[0] + dt / 6.0 * (a[0] + 2 * b[0] + 2 * c[0] + e[0]),
                  zi[1] + dt / 6.0 * (a[1] + 2 * b[1] + 2 * c[1] + e[1]))
                 for zi, a, b, c, e in zip(z, k1, k2, k3, k4)]
        if self.spatial:
            z[0] = _normalized(z[0])
        return z

    def _propagate(self, x, u):
        """(x_{k+1} stored, d x_{k+1} / d dx in the error state at x_{k+1})."""
        att, q, qd, d = self._seed(x)
        tau = self._torque(u, d)
        att, q, qd = self._step_pairs(att, q, qd, tau)
        if self.spatial:
            # the error state of the result: 2 vec(q1^* (x) q(dx)), whose derivative at q1 is exact
            g_att = 2.0 * quaternion_product(_conjugate(att[0])[:, None], att[1])[1:]
        else:
            g_att = att[1]
        x1 = np.concatenate([att[0], q[0], qd[0], d[0]])
        F = np.vstack([g_att, q[1], qd[1], d[1]])
        return x1, F

    # ---- the interface -----------------------------------------------------------------------
    def f(self, x, u) -> np.ndarray:
        """x_{k+1}: ``substeps`` RK4 steps of Ts / substeps with u (+ d) held; d constant."""
        x, u = self._x(x), self._u(u)
        key, value = self._last_f
        if key is not None and np.array_equal(key, np.concatenate([x, u])):
            return value.copy()
        att, q, qd, d = self._seed(x, derivatives=False)
        tau = self._torque(u, d)
        att, q, qd = self._step_pairs(att, q, qd, tau)
        return np.concatenate([att[0], q[0], qd[0], d[0]])

    def F(self, x, u) -> np.ndarray:
        """d(f(x (+) dx, u) (-) f(x, u))/ddx at dx = 0, n_x x n_x (forward-mode, exact)."""
        x, u = self._x(x), self._u(u)
        x1, F = self._propagate(x, u)
        self._last_f = (np.concatenate([x, u]), x1)
        return F

    def rates(self, x, u) -> np.ndarray:
        """dx/dt at (x, u) in the stored layout: (attitude', q', q'' [, d' = 0])."""
        x, u = self._x(x), self._u(u)
        att, q, qd, d = self._seed(x, derivatives=False)
        tau = self._torque(u, d)
        a, qv, qa = self._rates(att, q, qd, tau)
        return np.concatenate([a[0], qv[0], qa[0], np.zeros(self.n_d)])

    def _output_pairs(self, x, derivatives: bool = True):
        """The measured signals at x as (value, gradient in the error state, or empty)."""
        att, q, qd, _ = self._seed(x, derivatives)
        plant, ctx, M = self._mass(att, q)
        v_b = self._base_velocity(M, qd)
        plant.SetVelocities(ctx, _ad_in(*self._velocities(v_b, qd)))
        cm = _ad_out(plant.CalcCenterOfMassPositionInWorld(ctx))  # the CM with the base at the origin
        ee = plant.GetFrameByName(END_EFFECTOR_FRAME)
        X_WE = ee.CalcPoseInWorld(ctx)
        p_E = _ad_out(X_WE.translation())
        V_E = _ad_out(ee.CalcSpatialVelocityInWorld(ctx).get_coeffs())  # [w; v], world
        parts = [q, qd]
        if self.spatial:
            q_E = _ad_out(X_WE.rotation().ToQuaternion().wxyz())
            parts += [(-cm[0], -cm[1]), _sign_fixed(att), v_b,
                      (p_E[0] - cm[0], p_E[1] - cm[1]), _sign_fixed(q_E), V_E]
        else:
            th = att
            th_E = self.arm.theta_E(0.0, np.zeros(self.n))  # the constant c of theta_E
            signs = self.arm.theta_E(0.0, np.eye(self.n)) - th_E
            theta_E = (th[0] + signs @ q[0] + th_E, th[1] + signs @ q[1])
            r = [3, 4, 2]  # (x', y', theta') of [w; v]
            parts += [th, (v_b[0][2:3], v_b[1][2:3]), (p_E[0][:2] - cm[0][:2], p_E[1][:2] - cm[1][:2]),
                      theta_E, (V_E[0][r], V_E[1][r])]
        v = np.concatenate([np.atleast_1d(p[0]) for p in parts])
        g = np.vstack([np.atleast_2d(p[1]) for p in parts])
        return v, g

    def h(self, x) -> np.ndarray:
        """The measured signals at x (``layout``'s order, quaternions with w >= 0)."""
        x = self._x(x)
        key, value = self._last_h
        if key is not None and np.array_equal(key, x):
            return value.copy()
        return self._output_pairs(x, derivatives=False)[0]

    def H(self, x) -> np.ndarray:
        """dh(x (+) dx)/ddx at dx = 0, n_y x n_x (forward-mode, exact; the d columns are zero)."""
        x = self._x(x)
        y, H = self._output_pairs(x)
        self._last_h = (x, y)
        return H

    def measurement_signs(self, y, y_hat) -> np.ndarray:
        """+1 per signal, -1 on a quaternion of ``y_hat`` in the other hemisphere than ``y``'s: a
        unit quaternion and its negative are one attitude, so a filter compares y with s * y_hat."""
        s = np.ones(self.n_y)
        if self.spatial:
            for sl in (self.layout.base_quaternion, self.layout.ee_quaternion):
                if float(np.dot(y[sl], y_hat[sl])) < 0.0:
                    s[sl] = -1.0
        return s

    def state_from_measured(self, y) -> np.ndarray:
        """x from a vector of the measured signals (the base quaternion normalized; d = 0)."""
        y = finite_vector("y", y, self.n_y)
        L = self.layout
        if self.spatial:
            q0 = y[L.base_quaternion]
            att = q0 / np.linalg.norm(q0)
        else:
            att = y[L.theta0:L.theta0 + 1]
        return np.concatenate([att, y[L.q], y[L.qdot], np.zeros(self.n_d)])

    def measured_state_variance(self, noise_variance: float) -> np.ndarray:
        """The error state's variances of ``state_from_measured(y)`` when every signal carries noise
        of ``noise_variance``: the signals' own for theta0, q, q'; 4 sigma^2 per axis of a spatial
        attitude (the rotation vector of a normalized noisy quaternion is twice its noise across
        the quaternion, to first order); 0 for d (not measured: the caller's prior)."""
        v = np.full(self.n_x, float(noise_variance))
        if self.spatial:
            v[:3] *= 4.0
        v[self.n_x - self.n_d:] = 0.0
        return v

    def velocity_pairs(self):
        """(position, rate) index pairs of the error state, for ``default_covariances``."""
        a, n = self.n_att, self.n
        return tuple((a + i, a + n + i) for i in range(n))


def _sign_fixed(q):
    """A quaternion pair with the sign that makes w >= 0 (the plant's convention)."""
    s = -1.0 if q[0][0] < 0.0 else 1.0
    return s * q[0], s * q[1]


__all__ = ["DiscreteArmModel", "quaternion_exp", "quaternion_log", "quaternion_product"]
