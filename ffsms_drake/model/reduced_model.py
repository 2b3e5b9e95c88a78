"""The reduced dynamics of one parameter set, in scalars: the hot path of plants and controllers.

In the absolute body angles psi_i (psi_0 = theta0, psi_i = theta0 + q1 + ... + qi)
the kinetic energy is T = 1/2 sum_ij alpha_ij cos(psi_i - psi_j) w_i w_j, w_i = psi_i'
(Eq. (2-46), Eq. (2-30)). Its Euler-Lagrange equations are

    sum_j alpha_ij [cos(psi_i - psi_j) w_j' + sin(psi_i - psi_j) w_j^2] = Q_i,

a bias of one sine per pair (the Christoffel matrix of this form is
alpha_ij sin(psi_i - psi_j) w_j). With w = S [theta0', q'] (S lower-triangular
ones) the [theta0, q] form is H* = S^T A S, Eq. (2-48), and b* = S^T n. The base row is
conservation of h_CM (theta0 is cyclic), so eliminating theta0'' gives

    H = H*_qq - 0Dq 0Dq^T / 0D                      Eq. (2-57)
    b = b*_q - 0Dq b*_0 / 0D = C*(q, q') q' + g_h   Eq. (2-56)
    theta0' = (h_CM - 0Dq q') / 0D                  Eq. (2-28)

the same quantities as the Christoffel forms of ``dynamics`` (``mass_matrix``,
``coriolis_matrix``, ``forward_dynamics``; tests compare them to 1e-12), at a few hundred float operations instead of a
dozen small-array calls. The same code runs on NumPy arrays, one entry per
member of an ensemble (``ReducedModel.stack``): every operation is elementwise
and in the same order, so each member's numbers are bit for bit those of a
float evaluation. The array forms in ``dynamics``, ``inertia`` and
``kinematics`` are the ones that take AutoDiffXd or symbolic.

One evaluation serves every output at the same (q, q', h_CM): the plant asks for its
measured signals and then for its derivatives at each integrator stage, so the model
memoizes the last two states it saw (two: with measurement noise, a controller sharing the
model asks at the noisy state between the plant's two calls). The memo's rule:

- the key is every input of the evaluation, (q1, q2, q3, q1', q2', q3', h_CM), compared
  exactly (floats by ==, arrays elementwise, so NaN never hits); the parameters are not in
  the key because a model never changes them: a ReducedModel is immutable after
  construction (``stack`` builds a new one, and stacked coefficient arrays are read-only);
- float and array calls never share an entry, and array entries copy their key and hand
  out read-only results, so no caller can alias or alter what is cached;
- what it saves (``benchmarks/memo.py``, S1 PD + MPC, analytic plant): of 73,731 calls
  only 18,433 evaluate (one per integrator stage; the rest are the same stage's other
  outputs), and the run takes 0.66 of its time without the memo, with identical results.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ffsms_drake.model.barycentric import end_effector_lengths, inertia_coefficients
from ffsms_drake.model.parameters import FFSMSParameters


def _trig(x):
    """(cos, sin) for x: math's on floats, NumPy's (elementwise, the same values) on arrays."""
    return (np.cos, np.sin) if isinstance(x, np.ndarray) else (math.cos, math.sin)


def _same_key(a, b) -> bool:
    """Equal memo keys of arrays (elementwise; NaN never equals)."""
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def _frozen_copy(values):
    """Read-only copies of the arrays in ``values`` (the memo key must not alias its callers' arrays)."""
    out = []
    for v in values:
        if isinstance(v, np.ndarray):
            v = v.copy()
            v.setflags(write=False)
        out.append(v)
    return tuple(out)


def _read_only(value):
    """``value`` (an array, or a tuple of them) made read-only in place: results the memo hands out."""
    for v in value if isinstance(value, tuple) else (value,):
        v.setflags(write=False)
    return value


class _Core:
    """Trigonometry and H* row sums at one (q, q', h_CM)."""

    __slots__ = ("key", "H", "b", "th0d", "D", "Dq", "g", "asin", "trig", "w")

    def __init__(self, key, H, b, th0d, D, Dq, g, asin, trig, w):
        self.key, self.H, self.b, self.th0d, self.D, self.Dq = key, H, b, th0d, D, Dq
        self.g = g  # 0Dq / 0D
        self.asin = asin  # alpha_ij sin(d_ij) for the pairs 01, 02, 03, 12, 13, 23
        self.trig, self.w = trig, w


class ReducedModel:
    """H, C* q' + g_h, theta0', end-effector kinematics and the control laws, for one parameter set.

    Args:
        params: the parameter set (the plant's, or a controller's "hat" model).

    Every method takes and returns floats (tuples); q in rad, q' in rad/s,
    torques in N m, lengths in m. A model from :meth:`stack` takes arrays of
    one entry per member instead, and returns arrays.
    """

    __slots__ = ("_params", "_a", "_e", "_last", "_prev", "_last_array")

    def __init__(self, params: FFSMSParameters):
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self._setup(
            params,
            tuple(tuple(float(v) for v in row) for row in inertia_coefficients(params)),
            tuple(float(v) for v in end_effector_lengths(params)),  # (a, b, c, d), Eq. (2-10)
        )

    def _setup(self, params, a, e):
        """Set the fixed coefficients once; nothing rewrites them afterwards."""
        self._params, self._a, self._e = params, a, e
        # two memo slots for floats (with noisy measurements the law's (q, q') comes between the
        # plant's two calls), one for arrays: a float key is never compared with an array key
        self._last = self._prev = self._last_array = None

    @property
    def params(self):
        """The parameter set (a tuple of them for a model from :meth:`stack`)."""
        return self._params

    @classmethod
    def stack(cls, params_list) -> "ReducedModel":
        """A new model for an ensemble: parameter set k drives entry k of every array argument."""
        params_list = tuple(params_list)
        if not params_list or not all(isinstance(p, FFSMSParameters) for p in params_list):
            raise TypeError("params_list must be a non-empty sequence of FFSMSParameters")
        alpha = np.array([inertia_coefficients(p) for p in params_list])  # (N, 4, 4)
        e = np.array([end_effector_lengths(p) for p in params_list])  # (N, 4)
        m = cls.__new__(cls)
        m._setup(params_list,
                 tuple(tuple(_read_only(alpha[:, i, j].copy()) for j in range(4)) for i in range(4)),
                 tuple(_read_only(e[:, k].copy()) for k in range(4)))
        return m

    def _core(self, q1, q2, q3, u1, u2, u3, h):
        key = (q1, q2, q3, u1, u2, u3, h)
        array_mode = isinstance(q1, np.ndarray)
        if array_mode:
            c = self._last_array
            if c is not None and _same_key(c.key, key):
                return c
        else:
            c = self._last
            if c is not None and c.key == key:
                return c
            c = self._prev
            if c is not None and c.key == key:
                return c
        (a00, a01, a02, a03), (_, a11, a12, a13), (_, _, a22, a23), (_, _, _, a33) = self._a
        # d_ij = psi_j - psi_i for i < j: sums of joint angles, free of theta0
        d02 = q1 + q2
        d13 = q2 + q3
        d03 = d02 + q3
        cos, sin = _trig(q1)
        c01, c02, c03, c12, c13, c23 = cos(q1), cos(d02), cos(d03), cos(q2), cos(d13), cos(q3)
        s01, s02, s03, s12, s13, s23 = sin(q1), sin(d02), sin(d03), sin(q2), sin(d13), sin(q3)
        m01, m02, m03 = a01 * c01, a02 * c02, a03 * c03  # A_ij = alpha_ij cos(psi_i - psi_j)
        m12, m13, m23 = a12 * c12, a13 * c13, a23 * c23
        D, D1, D2, D3, H11, H12, H13, H22, H23, H33 = _star_sums(
            a00, a11, a22, a33, m01, m02, m03, m12, m13, m23)
        th0d = (h - (D1 * u1 + D2 * u2 + D3 * u3)) / D  # Eq. (2-28)
        w0 = th0d
        w1 = w0 + u1
        w2 = w1 + u2
        w3 = w2 + u3
        asin = (a01 * s01, a02 * s02, a03 * s03, a12 * s12, a13 * s13, a23 * s23)
        Dq = (D1, D2, D3)
        g1, g2, g3 = D1 / D, D2 / D, D3 / D
        parts = (key,
                 (H11 - D1 * g1, H12 - D1 * g2, H13 - D1 * g3,
                  H22 - D2 * g2, H23 - D2 * g3, H33 - D3 * g3),  # Eq. (2-57)
                 _reduced_bias(asin, (w0 * w0, w1 * w1, w2 * w2, w3 * w3), D, Dq),  # Eq. (2-56): C* q' + g_h
                 th0d, D, Dq, (g1, g2, g3), asin,
                 (c01, c02, c03, c12, c13, c23, s01, s02, s03, s12, s13, s23),
                 (w0, w1, w2, w3))
        if array_mode:  # the memo copies its key and hands out read-only arrays: no aliasing either way
            parts = (_frozen_copy(key), *(_read_only(p) for p in parts[1:]))
        c = _Core(*parts)
        if array_mode:
            self._last_array = c
        else:
            self._prev, self._last = self._last, c
        return c

    def bias(self, q, qdot, h_cm: float = 0.0):
        """(H as (H11, H12, H13, H22, H23, H33), b = C* q' + g_h, theta0'), Eq. (2-28), Eq. (2-56), Eq. (2-57)."""
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm)
        return c.H, c.b, c.th0d

    def rates(self, q, qdot, tau, h_cm: float = 0.0):
        """(theta0', q1'', q2'', q3''): q'' = H^-1 (tau - C* q' - g_h), Eq. (2-56)."""
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm)
        b1, b2, b3 = c.b
        return (c.th0d, *_solve_sym3(c.H, tau[0] - b1, tau[1] - b2, tau[2] - b3))

    def joint_torque(self, q, qdot, a_cmd, h_cm: float = 0.0):
        """tau = H a_cmd + C* q' + g_h, Eq. (4-3), Eq. (4-6), Eq. (4-8)."""
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm)
        H11, H12, H13, H22, H23, H33 = c.H
        b1, b2, b3 = c.b
        x, y, z = a_cmd[0], a_cmd[1], a_cmd[2]
        return (H11 * x + H12 * y + H13 * z + b1,
                H12 * x + H22 * y + H23 * z + b2,
                H13 * x + H23 * y + H33 * z + b3)

    def measured(self, theta0, q, qdot, h_cm: float = 0.0):
        """The 14 measured signals of Section 4.4 (layout ``signals.MEASURED_NAMES``), a list.

        End-effector pose, Eq. (2-9), and rates, Eq. (2-20) to Eq. (2-21), from the system CM,
        with theta0' from Eq. (2-28).
        """
        q1, q2, q3 = q[0], q[1], q[2]
        u1, u2, u3 = qdot[0], qdot[1], qdot[2]
        c = self._core(q1, q2, q3, u1, u2, u3, h_cm)
        cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = self._suffix(c)
        th0d = c.th0d
        vx = -(ss0 * th0d + ss1 * u1 + ss2 * u2 + ss3 * u3)  # base-frame velocity, Eq. (2-20)
        vy = cs0 * th0d + cs1 * u1 + cs2 * u2 + cs3 * u3
        cos, sin = _trig(theta0)
        ct, st = cos(theta0), sin(theta0)
        return [q1, q2, q3, u1, u2, u3, theta0, th0d,
                ct * cs0 - st * ss0, st * cs0 + ct * ss0, theta0 + q1 + q2 + q3,  # Eq. (2-9)
                ct * vx - st * vy, st * vx + ct * vy, th0d + u1 + u2 + u3]  # Eq. (2-21)

    def _suffix(self, c):
        """Suffix sums sum_{i>=k} e_i (cos psi_i, sin psi_i) in the base frame (psi_0 = 0).

        psi_i - psi_0 are the angles d_0i of ``c``, so their cosines and sines are reused.
        """
        e0, e1, e2, e3 = self._e
        c01, c02, c03, _, _, _, s01, s02, s03, _, _, _ = c.trig
        cs3, ss3 = e3 * c03, e3 * s03
        cs2, ss2 = e2 * c02 + cs3, e2 * s02 + ss3
        cs1, ss1 = e1 * c01 + cs2, e1 * s01 + ss2
        return e0 + cs1, ss1, cs1, ss1, cs2, ss2, cs3, ss3

    def jacobian_star_and_dot(self, q, qdot):
        """(J*, J*', det J*) as row-major 9-tuples and a float, Eq. (2-37), Eq. (2-38).

        J* = B - c w^T with B = [0J12; 0j22], c = [0j11; 1] and w = 0Dq / 0D
        (theta0' = -w q' for h_CM = 0); J*' differentiates each factor along q'.
        """
        q1, q2, q3 = q[0], q[1], q[2]
        u1, u2, u3 = qdot[0], qdot[1], qdot[2]
        c = self._core(q1, q2, q3, u1, u2, u3, 0.0)
        cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = self._suffix(c)
        # rates relative to the base: d(cs_k)/dt = -sum_{i>=k} s_i r_i, d(ss_k)/dt = sum c_i r_i
        r1, r2, r3 = u1, u1 + u2, u1 + u2 + u3
        e1, e2, e3 = self._e[1:]
        c01, c02, c03, _, _, _, s01, s02, s03, _, _, _ = c.trig
        c1, c2, c3 = e1 * c01, e2 * c02, e3 * c03  # e_i (cos, sin) psi_i, the suffix sums' terms
        s1, s2, s3 = e1 * s01, e2 * s02, e3 * s03
        dcs3, dss3 = -s3 * r3, c3 * r3
        dcs2, dss2 = dcs3 - s2 * r2, dss3 + c2 * r2
        dcs1, dss1 = dcs2 - s1 * r1, dss2 + c1 * r1
        D = c.D
        w1, w2, w3 = c.g  # theta0' = -w q' at h_CM = 0
        Dd, D1d, D2d, D3d = self._row0_rates(c)
        wd1, wd2, wd3 = (D1d - w1 * Dd) / D, (D2d - w2 * Dd) / D, (D3d - w3 * Dd) / D
        Js = (-ss1 + ss0 * w1, -ss2 + ss0 * w2, -ss3 + ss0 * w3,
              cs1 - cs0 * w1, cs2 - cs0 * w2, cs3 - cs0 * w3,
              1.0 - w1, 1.0 - w2, 1.0 - w3)
        # d/dt of cvec = [-ss0, cs0, 1]: ss0 = ss1 and cs0 = e0 + cs1
        Jd = (-dss1 + dss1 * w1 + ss0 * wd1, -dss2 + dss1 * w2 + ss0 * wd2, -dss3 + dss1 * w3 + ss0 * wd3,
              dcs1 - dcs1 * w1 - cs0 * wd1, dcs2 - dcs1 * w2 - cs0 * wd2, dcs3 - dcs1 * w3 - cs0 * wd3,
              -wd1, -wd2, -wd3)
        det = (Js[0] * (Js[4] * Js[8] - Js[5] * Js[7]) - Js[1] * (Js[3] * Js[8] - Js[5] * Js[6])
               + Js[2] * (Js[3] * Js[7] - Js[4] * Js[6]))
        return Js, Jd, det

    def coriolis_times(self, q, qdot, v):
        """C*(q, q') v for h_CM = 0: the Christoffel form of H, Eq. (2-57), applied to any v.

        The bias is the quadratic form b(u) = C*(q, u) u, and Christoffel symbols
        are symmetric in their last two indices, so C*(q, u) v is its polar
        bilinear form: in absolute rates, n_i = sum_j alpha_ij sin(psi_i - psi_j)
        w_j(u) w_j(v) with w(u) = S [theta0'(u), u] and theta0'(u) = -0Dq u / 0D,
        then reduced by the base row as the bias is.
        """
        return self._polar_bias(self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], 0.0), v)

    @staticmethod
    def _polar_bias(c, v):
        """C*(q, q') v from the core ``c`` of (q, q') at h_CM = 0 (see :meth:`coriolis_times`)."""
        D1, D2, D3 = c.Dq
        v1, v2, v3 = v[0], v[1], v[2]
        x0, x1, x2, x3 = c.w  # w(q'), from the core at h_CM = 0
        y0 = -(D1 * v1 + D2 * v2 + D3 * v3) / c.D  # Eq. (2-28), h_CM = 0
        y1 = y0 + v1
        y2 = y1 + v2
        y3 = y2 + v3
        return _reduced_bias(c.asin, (x0 * y0, x1 * y1, x2 * y2, x3 * y3), c.D, c.Dq)

    def cartesian_torque(self, jac, q, qdot, theta0, theta0dot, a_cmd, xdot):
        """tau = J^T [H_x a_cmd + C_x* x'] of Eq. (4-19) to Eq. (4-20), for h_CM = 0 (Section 4.3.1).

        With J = R0 J*, Eq. (4-13), H_x = J^-T H J^-1 and C_x* = J^-T (C* - H J^-1 J') J^-1
        this is tau = H J^-1 (a_cmd - J' w) + C* w with w = J^-1 x', Eq. (4-15), and
        J^-1 = J*^-1 R0^T, R0^T R0' = theta0' [[0, -1, 0], [1, 0, 0], [0, 0, 0]].

        Args:
            jac: ``jacobian_star_and_dot(q, qdot)``; its det J* must be non-zero.
        """
        Js, Jd, det = jac
        cos, sin = _trig(theta0)
        ct, st = cos(theta0), sin(theta0)
        x, y, z = xdot[0], xdot[1], xdot[2]
        xb, yb = ct * x + st * y, -st * x + ct * y  # R0^T x'
        w1, w2, w3 = _solve3(Js, det, xb, yb, z)  # Eq. (4-15)
        ax, ay, az = a_cmd[0], a_cmd[1], a_cmd[2]
        # R0^T (a - R0' J* w - R0 J*' w) with J* w = R0^T x'
        r1 = ct * ax + st * ay + theta0dot * yb - (Jd[0] * w1 + Jd[1] * w2 + Jd[2] * w3)
        r2 = -st * ax + ct * ay - theta0dot * xb - (Jd[3] * w1 + Jd[4] * w2 + Jd[5] * w3)
        r3 = az - (Jd[6] * w1 + Jd[7] * w2 + Jd[8] * w3)
        qdd = _solve3(Js, det, r1, r2, r3)  # Eq. (4-17)
        core = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], 0.0)
        H11, H12, H13, H22, H23, H33 = core.H
        c1, c2, c3 = self._polar_bias(core, (w1, w2, w3))
        x1, x2, x3 = qdd
        return (H11 * x1 + H12 * x2 + H13 * x3 + c1,
                H12 * x1 + H22 * x2 + H23 * x3 + c2,
                H13 * x1 + H23 * x2 + H33 * x3 + c3)

    def _row0_rates(self, c):
        """d/dt of 0D and 0Dq along q': A_ij' = alpha_ij sin(d_ij) (w_i - w_j) for d_ij = psi_j - psi_i."""
        as01, as02, as03, as12, as13, as23 = c.asin
        w0, w1, w2, w3 = c.w
        # A_ij = alpha_ij cos(d_ij): A_ij' = -alpha_ij sin(d_ij) d_ij', d_ij' = w_j - w_i
        m01 = -as01 * (w1 - w0)
        m02 = -as02 * (w2 - w0)
        m03 = -as03 * (w3 - w0)
        m12 = -as12 * (w2 - w1)
        m13 = -as13 * (w3 - w1)
        m23 = -as23 * (w3 - w2)
        D, D1, D2, D3 = _star_sums(0.0, 0.0, 0.0, 0.0, m01, m02, m03, m12, m13, m23)[:4]
        return D, D1, D2, D3


def _reduced_bias(asin, p, D, Dq):
    """b*_q - 0Dq b*_0 / 0D with b* = S^T n and n_i = sum_j alpha_ij sin(psi_i - psi_j) p_j.

    With p_j = w_j^2 this is the bias C* q' + g_h (Eq. (2-56)); with
    p_j = w_j(u) w_j(v) its polar form C*(q, u) v. ``asin`` holds
    alpha_ij sin(d_ij), d_ij = psi_j - psi_i, for i < j (so sin(psi_i - psi_j) = -sin d_ij).
    """
    as01, as02, as03, as12, as13, as23 = asin
    p0, p1, p2, p3 = p
    bs3 = as03 * p0 + as13 * p1 + as23 * p2
    bs2 = as02 * p0 + as12 * p1 - as23 * p3 + bs3
    bs1 = as01 * p0 - as12 * p2 - as13 * p3 + bs2
    bs0 = -(as01 * p1 + as02 * p2 + as03 * p3) + bs1
    k = bs0 / D
    D1, D2, D3 = Dq
    return bs1 - D1 * k, bs2 - D2 * k, bs3 - D3 * k


def _star_sums(a00, a11, a22, a33, m01, m02, m03, m12, m13, m23):
    """(H*_00, H*_01, H*_02, H*_03, H*_11, H*_12, H*_13, H*_22, H*_23, H*_33) of H* = S^T A S, Eq. (2-48).

    H*_kl = sum_{j >= l} P_k[j] with P_k[j] = sum_{i >= k} A_ij, for the
    symmetric A with diagonal a_ii and off-diagonal m_ij.
    """
    p3 = (m03, m13, m23, a33)
    p2 = (p3[0] + m02, p3[1] + m12, p3[2] + a22, p3[3] + m23)
    p1 = (p2[0] + m01, p2[1] + a11, p2[2] + m12, p2[3] + m13)
    p0 = (p1[0] + a00, p1[1] + m01, p1[2] + m02, p1[3] + m03)
    H33 = p3[3]
    H23 = p2[3]
    H22 = p2[2] + H23
    H13 = p1[3]
    H12 = p1[2] + H13
    H11 = p1[1] + H12
    D3 = p0[3]
    D2 = p0[2] + D3
    D1 = p0[1] + D2
    D = p0[0] + D1
    return D, D1, D2, D3, H11, H12, H13, H22, H23, H33


def _solve3(M, det, r1, r2, r3):
    """x with M x = r for a row-major 3x3 M of determinant det, by the adjugate."""
    a, b, c, d, e, f, g, h, i = M
    return (((e * i - f * h) * r1 + (c * h - b * i) * r2 + (b * f - c * e) * r3) / det,
            ((f * g - d * i) * r1 + (a * i - c * g) * r2 + (c * d - a * f) * r3) / det,
            ((d * h - e * g) * r1 + (b * g - a * h) * r2 + (a * e - b * d) * r3) / det)


def _solve_sym3(H, r1, r2, r3):
    """x with H x = r for symmetric H = (H11, H12, H13, H22, H23, H33), by the adjugate."""
    a, b, c, e, f, i = H
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    E = a * i - c * c
    F = b * c - a * f
    I_ = a * e - b * b
    return ((A * r1 + B * r2 + C * r3) / det,
            (B * r1 + E * r2 + F * r3) / det,
            (C * r1 + F * r2 + I_ * r3) / det)


@functools.lru_cache(maxsize=256)
def reduced_model(params: FFSMSParameters) -> ReducedModel:
    """The shared :class:`ReducedModel` of ``params`` (for the functional API)."""
    return ReducedModel(params)
