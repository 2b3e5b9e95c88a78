"""The thesis arm's closed forms (Chapter 2), written once, in plain scalar arithmetic.

Every function here takes its numbers as scalars of one type: Python floats (the plants' and
controllers' hot path), NumPy arrays with one entry per member of an ensemble (every operation is
elementwise and in the same order, so each member's numbers are bit for bit those of a float
evaluation), AutoDiffXd (exact derivatives for the discrete model's Jacobians, the NMPC and the
planner), complex (complex-step checks) or CasADi SX / MX symbols (the expression graph of the
fast NMPC, ``model.casadi_arm``). ``trig`` picks the cosine and sine for the type; on
floats it is math's, the fast path, with no other branch.

In the absolute body angles psi_i (psi_0 = theta0, psi_i = theta0 + q1 + ... + qi) the kinetic
energy is T = 1/2 sum_ij alpha_ij cos(psi_i - psi_j) w_i w_j, w_i = psi_i' (Eq. (2-46), the
coefficients alpha_ij = a_ij of Eq. (2-30), ``barycentric.inertia_coefficients``). Its
Euler-Lagrange equations are

    sum_j alpha_ij [cos(psi_i - psi_j) w_j' + sin(psi_i - psi_j) w_j^2] = Q_i,

a bias of one sine per pair. With w = S [theta0', q'] (S lower-triangular ones) the [theta0, q]
form is H* = S^T A S, Eq. (2-48), and b* = S^T n. The base row is conservation of h_CM (theta0
is cyclic), so eliminating theta0'' gives

    H = H*_qq - 0Dq 0Dq^T / 0D                      Eq. (2-57)
    b = b*_q - 0Dq b*_0 / 0D = C*(q, q') q' + g_h   Eq. (2-56)
    theta0' = (h_CM - 0Dq q') / 0D                  Eq. (2-28)

``evaluate`` computes these once at (q, q', h_CM) into a ``Core``; the other functions read a core.
Derivatives along q (dH*/dq_k, dJ*/dt, the planner's gradients) are directional derivatives of
the same entries: A_ij' = -alpha_ij sin(psi_j - psi_i) (w_j - w_i) (``star_rates``).

Units: q in rad, q' in rad/s, h_CM in kg m^2/s, inertias in kg m^2, lengths in m, torques in N m.
"""

from __future__ import annotations

import cmath
import functools
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from ffsms_drake.model.barycentric import (
    barycentric_lengths,
    end_effector_lengths,
    inertia_coefficients,
)
from ffsms_drake.model.parameters import FFSMSParameters

_FLOAT_TRIG = (math.cos, math.sin)


def trig(x):
    """(cos, sin) for the scalar type of ``x``: math's on floats, NumPy's (elementwise, the same
    values) on arrays, AutoDiffXd's, cmath's on complex numbers, CasADi's on its symbols."""
    if type(x) is float:  # the hot path first: one type test
        return _FLOAT_TRIG
    if isinstance(x, np.ndarray):
        return np.cos, np.sin
    if isinstance(x, AutoDiffXd):
        return AutoDiffXd.cos, AutoDiffXd.sin
    if isinstance(x, complex):
        return cmath.cos, cmath.sin
    if type(x).__module__.startswith("casadi"):  # SX, MX, DM; imported only when a graph is built
        import casadi

        return casadi.cos, casadi.sin
    return math.cos, math.sin


class Coefficients:
    """The constants of one parameter set (or of an ensemble's, as read-only arrays).

    Attributes:
        a: alpha (4 x 4 nested tuples), kg m^2, Eq. (2-30).
        e: the end-effector lengths (a, b, c, d) of Eq. (2-10), m.
        s0: the base CM's lengths s[i, 0] (Eq. (2-5)): rho_0 = sum_i s[i, 0] e_i, m.
    """

    __slots__ = ("a", "e", "s0")

    def __init__(self, a, e, s0):
        self.a, self.e, self.s0 = a, e, s0


@functools.lru_cache(maxsize=256)
def coefficients(params: FFSMSParameters) -> Coefficients:
    """The float ``Coefficients`` of ``params``."""
    return Coefficients(tuple(tuple(float(v) for v in row) for row in inertia_coefficients(params)),
                        tuple(float(v) for v in end_effector_lengths(params)),
                        tuple(float(v) for v in barycentric_lengths(params)[:, 0]))


def stacked_coefficients(params_list) -> Coefficients:
    """``Coefficients`` whose entries are arrays: parameter set k drives entry k."""
    alpha = np.array([inertia_coefficients(p) for p in params_list])  # (N, 4, 4)
    e = np.array([end_effector_lengths(p) for p in params_list])  # (N, 4)
    s0 = np.array([barycentric_lengths(p)[:, 0] for p in params_list])  # (N, 4)
    return Coefficients(tuple(tuple(_read_only(alpha[:, i, j].copy()) for j in range(4)) for i in range(4)),
                        tuple(_read_only(e[:, k].copy()) for k in range(4)),
                        tuple(_read_only(s0[:, k].copy()) for k in range(4)))


def _read_only(v):
    v.setflags(write=False)
    return v


class Core:
    """The terms at one (q, q', h_CM) that every output is built from.

    Attributes:
        H: (H11, H12, H13, H22, H23, H33) of Eq. (2-57), kg m^2.
        b: C* q' + g_h of Eq. (2-56), N m.
        th0d: theta0' of Eq. (2-28), rad/s.
        D, Dq: 0D and (0Dq1, 0Dq2, 0Dq3), the first row of H* (Eq. (2-29)), kg m^2.
        P: the column sums 0D_j = sum_i A_ij (j = 0..3) of Eq. (2-39), kg m^2.
        g: 0Dq / 0D.
        asin: alpha_ij sin(psi_j - psi_i) for the pairs 01, 02, 03, 12, 13, 23.
        trig: the cosines then the sines of psi_j - psi_i for those pairs.
        w: the absolute body rates (w0..w3), rad/s.
        key: free for a cache that keeps the core (``ReducedModel``'s memo); not set here.
    """

    __slots__ = ("H", "b", "th0d", "D", "Dq", "P", "g", "asin", "trig", "w", "key")

    def __init__(self, H, b, th0d, D, Dq, P, g, asin, trig_, w):
        self.H, self.b, self.th0d, self.D, self.Dq, self.P = H, b, th0d, D, Dq, P
        self.g, self.asin, self.trig, self.w = g, asin, trig_, w


def evaluate(coef: Coefficients, q1, q2, q3, u1, u2, u3, h) -> Core:
    """The ``Core`` at joint angles (q1, q2, q3), rates (u1, u2, u3) and momentum h = h_CM."""
    (a00, a01, a02, a03), (_, a11, a12, a13), (_, _, a22, a23), (_, _, _, a33) = coef.a
    # d_ij = psi_j - psi_i for i < j: sums of joint angles, free of theta0
    d02 = q1 + q2
    d13 = q2 + q3
    d03 = d02 + q3
    # the sum has the widest type of the three (float, array, AutoDiffXd); floats without a call
    cos, sin = _FLOAT_TRIG if type(d03) is float else trig(d03)
    c01, c02, c03, c12, c13, c23 = cos(q1), cos(d02), cos(d03), cos(q2), cos(d13), cos(q3)
    s01, s02, s03, s12, s13, s23 = sin(q1), sin(d02), sin(d03), sin(q2), sin(d13), sin(q3)
    m01, m02, m03 = a01 * c01, a02 * c02, a03 * c03  # A_ij = alpha_ij cos(psi_i - psi_j), Eq. (2-46)
    m12, m13, m23 = a12 * c12, a13 * c13, a23 * c23
    D, D1, D2, D3, H11, H12, H13, H22, H23, H33, P = _star_sums(
        a00, a11, a22, a33, m01, m02, m03, m12, m13, m23)
    th0d = (h - (D1 * u1 + D2 * u2 + D3 * u3)) / D  # Eq. (2-28)
    w0 = th0d
    w1 = w0 + u1
    w2 = w1 + u2
    w3 = w2 + u3
    asin = (a01 * s01, a02 * s02, a03 * s03, a12 * s12, a13 * s13, a23 * s23)
    Dq = (D1, D2, D3)
    g1, g2, g3 = D1 / D, D2 / D, D3 / D
    return Core((H11 - D1 * g1, H12 - D1 * g2, H13 - D1 * g3,
                 H22 - D2 * g2, H23 - D2 * g3, H33 - D3 * g3),  # Eq. (2-57)
                _reduced_bias(asin, (w0 * w0, w1 * w1, w2 * w2, w3 * w3), D, Dq),  # Eq. (2-56): C* q' + g_h
                th0d, D, Dq, P, (g1, g2, g3), asin,
                (c01, c02, c03, c12, c13, c23, s01, s02, s03, s12, s13, s23),
                (w0, w1, w2, w3))


def generalized_inertia(coef: Coefficients, c: Core):
    """H* of Eq. (2-48) in [theta0, q1, q2, q3] as its 10 entries (H*_00, H*_01, H*_02, H*_03,
    H*_11, H*_12, H*_13, H*_22, H*_23, H*_33), kg m^2, from the core's cosines."""
    (a00, a01, a02, a03), (_, a11, a12, a13), (_, _, a22, a23), (_, _, _, a33) = coef.a
    c01, c02, c03, c12, c13, c23 = c.trig[:6]
    return _star_sums(a00, a11, a22, a33, a01 * c01, a02 * c02, a03 * c03,
                      a12 * c12, a13 * c13, a23 * c23)[:10]


# ---- dynamics -------------------------------------------------------------------------------

def rates(c: Core, tau):
    """(theta0', q1'', q2'', q3''): q'' = H^-1 (tau - C* q' - g_h), Eq. (2-28), Eq. (2-56)."""
    b1, b2, b3 = c.b
    x1, x2, x3 = _solve_sym3(c.H, tau[0] - b1, tau[1] - b2, tau[2] - b3)
    return c.th0d, x1, x2, x3


def joint_torque(c: Core, a):
    """tau = H a + C* q' + g_h (Eq. (2-56)); with a = a_cmd, Eq. (4-3), Eq. (4-6), Eq. (4-8)."""
    H11, H12, H13, H22, H23, H33 = c.H
    b1, b2, b3 = c.b
    x, y, z = a[0], a[1], a[2]
    return (H11 * x + H12 * y + H13 * z + b1,
            H12 * x + H22 * y + H23 * z + b2,
            H13 * x + H23 * y + H33 * z + b3)


def polar_bias(c: Core, v):
    """C*(q, q') v for h_CM = 0 from the core ``c`` of (q, q') at h_CM = 0, Eq. (2-57).

    The bias is the quadratic form b(u) = C*(q, u) u, and Christoffel symbols are symmetric in
    their last two indices, so C*(q, u) v is its polar bilinear form: in absolute rates,
    n_i = sum_j alpha_ij sin(psi_i - psi_j) w_j(u) w_j(v) with w(u) = S [theta0'(u), u] and
    theta0'(u) = -0Dq u / 0D, then reduced by the base row as the bias is.
    """
    D1, D2, D3 = c.Dq
    v1, v2, v3 = v[0], v[1], v[2]
    x0, x1, x2, x3 = c.w  # w(q'), from the core at h_CM = 0
    y0 = -(D1 * v1 + D2 * v2 + D3 * v3) / c.D  # Eq. (2-28), h_CM = 0
    y1 = y0 + v1
    y2 = y1 + v2
    y3 = y2 + v3
    return _reduced_bias(c.asin, (x0 * y0, x1 * y1, x2 * y2, x3 * y3), c.D, c.Dq)


def star_rates(c: Core, w):
    """The rates of (0D, 0Dq1, 0Dq2, 0Dq3, H*_11, H*_12, H*_13, H*_22, H*_23, H*_33) and of the column
    sums P along body rates w = (w0..w3): A_ij' = -alpha_ij sin(d_ij) (w_j - w_i), d_ij = psi_j - psi_i.

    With w the body rates of q' this is dH*/dt; with w = (0, 0, 1, 1) (q' = e_2) it is dH*/dq2.
    """
    as01, as02, as03, as12, as13, as23 = c.asin
    w0, w1, w2, w3 = w
    return _star_sums(0.0, 0.0, 0.0, 0.0, -as01 * (w1 - w0), -as02 * (w2 - w0), -as03 * (w3 - w0),
                      -as12 * (w2 - w1), -as13 * (w3 - w1), -as23 * (w3 - w2))


#: body rates (w0..w3) of a unit rate of q1, q2, q3 (the directions of the q-derivatives)
UNIT_RATES = ((0.0, 1.0, 1.0, 1.0), (0.0, 0.0, 1.0, 1.0), (0.0, 0.0, 0.0, 1.0))


def mass_matrix_rate(c: Core, w):
    """The rate of H (its 6 entries, as ``Core.H``) along body rates w, from Eq. (2-57):
    H' = H*_qq' - 0Dq' g^T - g 0Dq'^T + g g^T 0D', g = 0Dq / 0D."""
    dD, dD1, dD2, dD3, dH11, dH12, dH13, dH22, dH23, dH33, _ = star_rates(c, w)
    g1, g2, g3 = c.g
    return (dH11 - 2.0 * dD1 * g1 + g1 * g1 * dD, dH12 - dD1 * g2 - g1 * dD2 + g1 * g2 * dD,
            dH13 - dD1 * g3 - g1 * dD3 + g1 * g3 * dD, dH22 - 2.0 * dD2 * g2 + g2 * g2 * dD,
            dH23 - dD2 * g3 - g2 * dD3 + g2 * g3 * dD, dH33 - 2.0 * dD3 * g3 + g3 * g3 * dD)


def gyroscopic(c: Core, h):
    """C_h = h_CM (W - W^T), W_ij = d(0Dq_i / 0D)/dq_j (Eq. (2-57)): the 3 x 3 entries as nested tuples."""
    D = c.D
    W = []
    for w in UNIT_RATES:  # column j of W: the q_j-derivative of g = 0Dq / 0D
        dD, dD1, dD2, dD3 = star_rates(c, w)[:4]
        W.append(((dD1 - c.g[0] * dD) / D, (dD2 - c.g[1] * dD) / D, (dD3 - c.g[2] * dD) / D))
    return tuple(tuple(h * (W[j][i] - W[i][j]) for j in range(3)) for i in range(3))


def momentum_gradient_term(c: Core, h):
    """g_h = (h_CM^2 / 2) d(1/0D)/dq of Eq. (2-56), N m (3-tuple)."""
    k = -0.5 * h * h / (c.D * c.D)
    return tuple(k * star_rates(c, w)[0] for w in UNIT_RATES)


# ---- kinematics -----------------------------------------------------------------------------

def suffix(coef: Coefficients, c: Core):
    """Suffix sums sum_{i>=k} e_i (cos psi_i, sin psi_i) in the base frame (psi_0 = 0), k = 0..3:
    (cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3); (cs0, ss0) is the end-effector of Eq. (2-9) in the
    base frame, and (-ss_k, cs_k) its derivative in q_k."""
    e0, e1, e2, e3 = coef.e
    c01, c02, c03, _, _, _, s01, s02, s03, _, _, _ = c.trig
    cs3, ss3 = e3 * c03, e3 * s03
    cs2, ss2 = e2 * c02 + cs3, e2 * s02 + ss3
    cs1, ss1 = e1 * c01 + cs2, e1 * s01 + ss2
    return e0 + cs1, ss1, cs1, ss1, cs2, ss2, cs3, ss3


def end_effector_pose(coef: Coefficients, c: Core, theta0, q):
    """[x_E, y_E, theta_E] of Eq. (2-9) from the system CM, m and rad: the base-frame sums rotated by theta0."""
    cs0, ss0 = suffix(coef, c)[:2]
    cos, sin = trig(theta0)
    ct, st = cos(theta0), sin(theta0)
    return ct * cs0 - st * ss0, st * cs0 + ct * ss0, theta0 + q[0] + q[1] + q[2]


def end_effector_pose_gradient(coef: Coefficients, c: Core, theta0):
    """(d pose / dq as 3 rows of 3, d pose / dtheta0 as 3): the q-derivative of the base-frame
    position of joint k's suffix is (-ss_k, cs_k), rotated by theta0; theta_E has ones."""
    cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = suffix(coef, c)
    cos, sin = trig(theta0)
    ct, st = cos(theta0), sin(theta0)
    cols = ((-ss1, cs1), (-ss2, cs2), (-ss3, cs3))
    dq = (tuple(ct * x - st * y for x, y in cols), tuple(st * x + ct * y for x, y in cols), (1.0, 1.0, 1.0))
    return dq, (-(st * cs0 + ct * ss0), ct * cs0 - st * ss0, 1.0)


def base_position_and_velocity(coef: Coefficients, c: Core, theta0):
    """(x, y, x', y') of the base CM from the system CM, m and m/s, at the core's rates: rho_0 =
    sum_i s[i, 0] e_i (Eq. (2-5)) and rho_0' = sum_i s[i, 0] w_i e_i^perp, rotated by theta0."""
    s0, s1, s2, s3 = coef.s0
    c01, c02, c03, _, _, _, s01, s02, s03, _, _, _ = c.trig
    w0, w1, w2, w3 = c.w
    t1, t2, t3 = s1 * c01, s2 * c02, s3 * c03
    u1, u2, u3 = s1 * s01, s2 * s02, s3 * s03
    xb, yb = s0 + t1 + t2 + t3, u1 + u2 + u3
    vxb, vyb = -(u1 * w1 + u2 * w2 + u3 * w3), s0 * w0 + t1 * w1 + t2 * w2 + t3 * w3
    cos, sin = trig(theta0)
    ct, st = cos(theta0), sin(theta0)
    return ct * xb - st * yb, st * xb + ct * yb, ct * vxb - st * vyb, st * vxb + ct * vyb


def measured(coef: Coefficients, c: Core, theta0, q, qdot):
    """The 14 measured signals of Section 4.4 (layout ``signals.MEASURED_NAMES``), a list.

    End-effector pose, Eq. (2-9), and rates, Eq. (2-20) to Eq. (2-21), from the system CM, with
    theta0' from Eq. (2-28) (the core's).
    """
    q1, q2, q3 = q[0], q[1], q[2]
    u1, u2, u3 = qdot[0], qdot[1], qdot[2]
    cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = suffix(coef, c)
    th0d = c.th0d
    vx = -(ss0 * th0d + ss1 * u1 + ss2 * u2 + ss3 * u3)  # base-frame velocity, Eq. (2-20)
    vy = cs0 * th0d + cs1 * u1 + cs2 * u2 + cs3 * u3
    cos, sin = trig(theta0)
    ct, st = cos(theta0), sin(theta0)
    return [q1, q2, q3, u1, u2, u3, theta0, th0d,
            ct * cs0 - st * ss0, st * cs0 + ct * ss0, theta0 + q1 + q2 + q3,  # Eq. (2-9)
            ct * vx - st * vy, st * vx + ct * vy, th0d + u1 + u2 + u3]  # Eq. (2-21)


def jacobian_star_and_dot(coef: Coefficients, c: Core, qdot):
    """(J*, J*', det J*) as row-major 9-tuples and a scalar, Eq. (2-37), from the core of (q, q')
    at h_CM = 0.

    J* = B - c w^T with B = [0J12; 0j22], c = [0j11; 1] and w = 0Dq / 0D (theta0' = -w q' for
    h_CM = 0); J*' differentiates each factor along q'.
    """
    cs0, ss0, cs1, ss1, cs2, ss2, cs3, ss3 = suffix(coef, c)
    # rates relative to the base: d(cs_k)/dt = -sum_{i>=k} s_i r_i, d(ss_k)/dt = sum c_i r_i
    r1 = qdot[0]
    r2 = r1 + qdot[1]
    r3 = r2 + qdot[2]
    e1, e2, e3 = coef.e[1:]
    c01, c02, c03, _, _, _, s01, s02, s03, _, _, _ = c.trig
    c1, c2, c3 = e1 * c01, e2 * c02, e3 * c03  # e_i (cos, sin) psi_i, the suffix sums' terms
    s1, s2, s3 = e1 * s01, e2 * s02, e3 * s03
    dcs3, dss3 = -s3 * r3, c3 * r3
    dcs2, dss2 = dcs3 - s2 * r2, dss3 + c2 * r2
    dcs1, dss1 = dcs2 - s1 * r1, dss2 + c1 * r1
    D = c.D
    w1, w2, w3 = c.g  # theta0' = -w q' at h_CM = 0
    Dd, D1d, D2d, D3d = star_rates(c, c.w)[:4]
    wd1, wd2, wd3 = (D1d - w1 * Dd) / D, (D2d - w2 * Dd) / D, (D3d - w3 * Dd) / D
    Js = (-ss1 + ss0 * w1, -ss2 + ss0 * w2, -ss3 + ss0 * w3,
          cs1 - cs0 * w1, cs2 - cs0 * w2, cs3 - cs0 * w3,
          1.0 - w1, 1.0 - w2, 1.0 - w3)  # Eq. (2-37)
    # d/dt of cvec = [-ss0, cs0, 1]: ss0 = ss1 and cs0 = e0 + cs1
    Jd = (-dss1 + dss1 * w1 + ss0 * wd1, -dss2 + dss1 * w2 + ss0 * wd2, -dss3 + dss1 * w3 + ss0 * wd3,
          dcs1 - dcs1 * w1 - cs0 * wd1, dcs2 - dcs1 * w2 - cs0 * wd2, dcs3 - dcs1 * w3 - cs0 * wd3,
          -wd1, -wd2, -wd3)
    det = (Js[0] * (Js[4] * Js[8] - Js[5] * Js[7]) - Js[1] * (Js[3] * Js[8] - Js[5] * Js[6])
           + Js[2] * (Js[3] * Js[7] - Js[4] * Js[6]))
    return Js, Jd, det


def j_star(coef: Coefficients, c: Core):
    """j* of Eq. (2-39), the numerator of det J*: zero exactly on dynamic singularities, kg m^4."""
    a, b, cc, _ = coef.e
    P0, P1, P2, _ = c.P
    s01, s02, _, s12, _, _ = c.trig[6:]
    return a * b * P2 * s01 + b * cc * P0 * s12 - a * cc * P1 * s02  # Eq. (2-39)


def det_J_star(coef: Coefficients, c: Core):
    """det J* = j* / 0D by the closed form of Eq. (2-38), m^2."""
    return j_star(coef, c) / c.D  # Eq. (2-38)


def det_J_star_gradient(coef: Coefficients, c: Core):
    """d(det J*)/dq (3-tuple), m^2 / rad: Eq. (2-38), Eq. (2-39) differentiated factor by factor."""
    a, b, cc, _ = coef.e
    P0, P1, P2, _ = c.P
    c01, c02, _, c12, _, _, s01, s02, _, s12, _, _ = c.trig
    det = det_J_star(coef, c)
    out = []
    for k, w in enumerate(UNIT_RATES):
        r = star_rates(c, w)
        dD, (dP0, dP1, dP2, _) = r[0], r[10]
        dj = a * b * dP2 * s01 + b * cc * dP0 * s12 - a * cc * dP1 * s02
        if k == 0:  # sin q1 and sin(q1 + q2) depend on q1
            dj = dj + a * b * P2 * c01 - a * cc * P1 * c02
        elif k == 1:  # sin q2 and sin(q1 + q2) on q2
            dj = dj + b * cc * P0 * c12 - a * cc * P1 * c02
        out.append((dj - det * dD) / c.D)
    return tuple(out)


def base_rate_gradient(c: Core, qdot):
    """(d theta0'/dq, d theta0'/dq') of Eq. (2-28) at the core's (q, q', h_CM), (rad/s) / rad and 1."""
    D = c.D
    f = c.th0d
    dq = []
    for w in UNIT_RATES:
        dD, dD1, dD2, dD3 = star_rates(c, w)[:4]
        dq.append(-((dD1 * qdot[0] + dD2 * qdot[1] + dD3 * qdot[2]) + f * dD) / D)
    g1, g2, g3 = c.g
    return tuple(dq), (-g1, -g2, -g3)


# ---- the Cartesian law ----------------------------------------------------------------------

def cartesian_torque(c: Core, jac, theta0, theta0dot, a_cmd, xdot):
    """tau = J^T [H_x a_cmd + C_x* x'] of Eq. (4-19) to Eq. (4-20), for h_CM = 0 (Section 4.3.1).

    With J = R0 J*, Eq. (4-13), H_x = J^-T H J^-1 and C_x* = J^-T (C* - H J^-1 J') J^-1 this is
    tau = H J^-1 (a_cmd - J' w) + C* w with w = J^-1 x', Eq. (4-15), and J^-1 = J*^-1 R0^T,
    R0^T R0' = theta0' [[0, -1, 0], [1, 0, 0], [0, 0, 0]].

    Args:
        c: the core at (q, q') and h_CM = 0.
        jac: ``jacobian_star_and_dot`` of that core; its det J* must be non-zero.
    """
    Js, Jd, det = jac
    cos, sin = trig(theta0)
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
    H11, H12, H13, H22, H23, H33 = c.H
    c1, c2, c3 = polar_bias(c, (w1, w2, w3))
    x1, x2, x3 = qdd
    return (H11 * x1 + H12 * x2 + H13 * x3 + c1,
            H12 * x1 + H22 * x2 + H23 * x3 + c2,
            H13 * x1 + H23 * x2 + H33 * x3 + c3)


# ---- the shared sums ------------------------------------------------------------------------

def _reduced_bias(asin, p, D, Dq):
    """b*_q - 0Dq b*_0 / 0D with b* = S^T n and n_i = sum_j alpha_ij sin(psi_i - psi_j) p_j.

    With p_j = w_j^2 this is the bias C* q' + g_h (Eq. (2-56)); with p_j = w_j(u) w_j(v) its
    polar form C*(q, u) v. ``asin`` holds alpha_ij sin(d_ij), d_ij = psi_j - psi_i, for i < j
    (so sin(psi_i - psi_j) = -sin d_ij).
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
    """(H*_00, H*_01, H*_02, H*_03, H*_11, H*_12, H*_13, H*_22, H*_23, H*_33, P) of H* = S^T A S,
    Eq. (2-48), for the symmetric A with diagonal a_ii and off-diagonal m_ij.

    H*_kl = sum_{j >= l} P_k[j] with P_k[j] = sum_{i >= k} A_ij; P = P_0, the column sums.
    """
    # P_3 = (m03, m13, m23, a33); scalars rather than tuples: the hot path, the same sums
    p20, p21, p22, p23 = m03 + m02, m13 + m12, m23 + a22, a33 + m23
    p10, p11, p12, p13 = p20 + m01, p21 + a11, p22 + m12, p23 + m13
    p00, p01, p02, p03 = p10 + a00, p11 + m01, p12 + m02, p13 + m03
    H33 = a33
    H23 = p23
    H22 = p22 + H23
    H13 = p13
    H12 = p12 + H13
    H11 = p11 + H12
    D3 = p03
    D2 = p02 + D3
    D1 = p01 + D2
    D = p00 + D1
    return D, D1, D2, D3, H11, H12, H13, H22, H23, H33, (p00, p01, p02, p03)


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
