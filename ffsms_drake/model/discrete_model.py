"""A discrete-time model of the FFSMS at a sample period Ts, with its Jacobians by AutoDiffXd.

The state is x = (theta0, q1, q2, q3, q1', q2', q3') in rad and rad/s, optionally augmented
with a constant joint-torque disturbance d = (d1, d2, d3), N m (a random-walk state: the filter
adds its process noise, the model holds it constant). The input is the joint torque u = tau,
N m, held over the sample (zero-order hold). The continuous dynamics are the reduced ones:

    theta0' = (h_CM - 0Dq q') / 0D                     Eq. (2-28)
    H(q) q'' + C*(q, q', h_CM) q' + g_h(q, h_CM) = u + d  Eq. (2-56)
    d' = 0

theta0 is cyclic and its rate follows from the conserved angular momentum h_CM, so it is
integrated but never feeds back. One sample is ``substeps`` steps of the classical fourth-order
Runge-Kutta scheme (RK4: local error O(dt^5), global error O(dt^4), dt = Ts / substeps) on the
seven (theta0, q, q') states; d is carried over unchanged, so its block of the Jacobian is the
identity exactly. The output is the 14 measured signals of Section 4.4 in the order of
``ffsms_drake.model.signals.MEASURED_NAMES`` (what the analytic plant outputs at that state).

The rates and the signals are written once, in scalar operations that take floats, complex
numbers (for complex-step checks) or ``AutoDiffXd``: the same lines give x_{k+1} and y_k on
floats and, with forward-mode AutoDiffXd seeds, the exact Jacobians F = df/dx, G = df/du and
H = dh/dx (no finite differences). The formulas are those of
``ffsms_drake.model.reduced_model`` (the Euler-Lagrange bias in absolute body angles, reduced
by the base row), written here without its memo, which compares values only and so would hand
out stale derivatives for AutoDiffXd arguments of equal value.
"""

from __future__ import annotations

import cmath
import math
import numbers

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from ffsms_drake.common.checks import finite_vector, positive
from ffsms_drake.model.barycentric import end_effector_lengths, inertia_coefficients
from ffsms_drake.model.parameters import FFSMSParameters

N_Y = 14  # the measured signals of Section 4.4
# pairs (i, j), i < j, of the bodies 0..3; psi_j - psi_i = q_{i+1} + ... + q_j
_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def _trig(v):
    """(cos, sin) for the scalar type of ``v``: AutoDiffXd's, cmath's for complex, else math's."""
    if isinstance(v, AutoDiffXd):
        return AutoDiffXd.cos, AutoDiffXd.sin
    if isinstance(v, complex):
        return cmath.cos, cmath.sin
    return math.cos, math.sin


def _pair_trig(q1, q2, q3, cos, sin):
    """(cos, sin) of psi_j - psi_i for the pairs ``_PAIRS``: angles free of theta0."""
    d = (q1, q1 + q2, q1 + q2 + q3, q2, q2 + q3, q3)
    return [cos(v) for v in d], [sin(v) for v in d]


def _generalized_inertia(alpha, c):
    """H* = S^T A S of Eq. (2-48) (4x4 nested lists), A_ij = alpha_ij cos(psi_i - psi_j), Eq. (2-46).

    H*_kl = sum_{i >= k} sum_{j >= l} A_ij (S lower-triangular ones).
    """
    A = [[alpha[i][i] if i == j else None for j in range(4)] for i in range(4)]
    for p, (i, j) in enumerate(_PAIRS):
        A[i][j] = A[j][i] = alpha[i][j] * c[p]
    P = [None] * 4  # P[k][j] = sum_{i >= k} A_ij
    P[3] = A[3]
    for k in (2, 1, 0):
        P[k] = [P[k + 1][j] + A[k][j] for j in range(4)]
    Hs = []
    for k in range(4):
        row = [None] * 4
        row[3] = P[k][3]
        for l in (2, 1, 0):
            row[l] = row[l + 1] + P[k][l]
        Hs.append(row)
    return Hs


def _solve_sym3(H, r):
    """y with H y = r for a symmetric 3x3 H (nested lists), by the adjugate."""
    (a, b, c), (_, e, f), (_, _, i) = H
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    E = a * i - c * c
    F = b * c - a * f
    I_ = a * e - b * b
    r1, r2, r3 = r
    return [(A * r1 + B * r2 + C * r3) / det,
            (B * r1 + E * r2 + F * r3) / det,
            (C * r1 + F * r2 + I_ * r3) / det]


def _base_rate(Hs, h_cm, qd):
    """theta0' = (h_CM - 0Dq q') / 0D, Eq. (2-28), with 0D, 0Dq the first row of H*."""
    return (h_cm - (Hs[0][1] * qd[0] + Hs[0][2] * qd[1] + Hs[0][3] * qd[2])) / Hs[0][0]


def _rates(alpha, h_cm, q, qd, tau):
    """(theta0', q'') at (q, q') under joint torque ``tau``: Eq. (2-28), Eq. (2-56).

    The Euler-Lagrange equations in the absolute body angles psi_i read
    sum_j alpha_ij [cos(psi_i - psi_j) w_j' + sin(psi_i - psi_j) w_j^2] = Q_i, w = S [theta0', q'];
    in [theta0, q] they are H* [theta0''; q''] + b* = [0; tau], b* = S^T n. Eliminating
    theta0'' with the base row gives H q'' + b = tau with H = H*_qq - 0Dq 0Dq^T / 0D
    (Eq. (2-57)) and b = b*_q - 0Dq b*_0 / 0D = C* q' + g_h (Eq. (2-56)).
    """
    cos, sin = _trig(q[0])
    c, s = _pair_trig(q[0], q[1], q[2], cos, sin)
    Hs = _generalized_inertia(alpha, c)
    th0d = _base_rate(Hs, h_cm, qd)  # Eq. (2-28)
    w0 = th0d
    w = (w0, w0 + qd[0], w0 + qd[0] + qd[1], w0 + qd[0] + qd[1] + qd[2])  # absolute body rates
    p = [wi * wi for wi in w]
    # n_i = sum_j alpha_ij sin(psi_i - psi_j) w_j^2, and sin(psi_i - psi_j) = -s_p for pair p = (i, j)
    n = [0.0, 0.0, 0.0, 0.0]
    for k, (i, j) in enumerate(_PAIRS):
        a_s = alpha[i][j] * s[k]
        n[i] = n[i] - a_s * p[j]
        n[j] = n[j] + a_s * p[i]
    bs = [None] * 4  # b*_k = sum_{i >= k} n_i
    bs[3] = n[3]
    for k in (2, 1, 0):
        bs[k] = bs[k + 1] + n[k]
    D = Hs[0][0]
    g = [Hs[0][1] / D, Hs[0][2] / D, Hs[0][3] / D]
    H = [[Hs[a + 1][b + 1] - Hs[0][a + 1] * g[b] for b in range(3)] for a in range(3)]  # Eq. (2-57)
    k0 = bs[0] / D
    rhs = [tau[a] - (bs[a + 1] - Hs[0][a + 1] * k0) for a in range(3)]  # tau - C* q' - g_h, Eq. (2-56)
    return th0d, _solve_sym3(H, rhs)


def _measured(alpha, e, h_cm, theta0, q, qd):
    """The 14 measured signals of Section 4.4 at (theta0, q, q') (order ``signals.MEASURED_NAMES``).

    End-effector pose from the system CM, Eq. (2-9), and its rates, Eq. (2-20) to Eq. (2-21),
    with theta0' from Eq. (2-28): computed in the base frame and rotated by theta0.
    """
    cos, sin = _trig(q[0])
    c, s = _pair_trig(q[0], q[1], q[2], cos, sin)
    th0d = _base_rate(_generalized_inertia(alpha, c), h_cm, qd)  # Eq. (2-28)
    w = (th0d, th0d + qd[0], th0d + qd[0] + qd[1], th0d + qd[0] + qd[1] + qd[2])
    # body i's angle from the base is psi_i = psi_i - psi_0: the pairs (0, i)
    ec = [e[i] * c[i - 1] for i in (1, 2, 3)]
    es = [e[i] * s[i - 1] for i in (1, 2, 3)]
    xb = e[0] + ec[0] + ec[1] + ec[2]  # Eq. (2-9) in the base frame
    yb = es[0] + es[1] + es[2]
    vxb = -(es[0] * w[1] + es[1] * w[2] + es[2] * w[3])  # Eq. (2-20) in the base frame
    vyb = e[0] * w[0] + ec[0] * w[1] + ec[1] * w[2] + ec[2] * w[3]
    cos0, sin0 = _trig(theta0)
    ct, st = cos0(theta0), sin0(theta0)
    return [q[0], q[1], q[2], qd[0], qd[1], qd[2], theta0, th0d,
            ct * xb - st * yb, st * xb + ct * yb, theta0 + q[0] + q[1] + q[2],  # Eq. (2-9)
            ct * vxb - st * vyb, st * vxb + ct * vyb, w[3]]  # Eq. (2-21)


class DiscreteFFSMSModel:
    """x_{k+1} = f(x_k, u_k), y_k = h(x_k) of the FFSMS at sample period ``Ts``, and their Jacobians.

    Args:
        params: the model's parameter set.
        Ts: the sample period, s (> 0).
        h_cm: the system's angular momentum about its CM, kg m^2/s (the model's, held fixed).
        with_disturbance: append a constant joint-torque disturbance d (3, N m) to the state;
            the plant is then driven by u + d.
        substeps: RK4 steps per sample (an integer >= 1), each of Ts / substeps.

    Attributes:
        n_x: 7, (theta0, q1, q2, q3, q1', q2', q3'), or 10 with (d1, d2, d3) appended.
        n_u: 3, the joint torques, N m.
        n_y: 14, the measured signals of Section 4.4.
        Ts: the sample period, s.

    Raises:
        TypeError: ``params`` is not an FFSMSParameters.
        ValueError: Ts not positive and finite, substeps not an integer >= 1, or h_cm not
            finite; the message names the argument. The methods raise ValueError naming
            ``x``, ``u`` or ``y`` when it is not a finite vector of the right length.

    ``f`` and ``h`` take and return float arrays. ``F`` and ``G`` come from one AutoDiffXd pass
    seeded on (x, u) together, remembered for the last (x, u), so G after F at the same point
    costs nothing.
    """

    n_u = 3
    n_y = N_Y

    def __init__(self, params: FFSMSParameters, Ts: float, *, h_cm: float = 0.0,
                 with_disturbance: bool = False, substeps: int = 1):
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self.Ts = positive("Ts", Ts)
        if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        try:
            h_cm = float(h_cm)
        except (TypeError, ValueError):
            raise ValueError(f"h_cm must be a finite number, got {h_cm!r}") from None
        if not math.isfinite(h_cm):
            raise ValueError(f"h_cm must be a finite number, got {h_cm!r}")
        self.params = params
        self.h_cm = h_cm
        self.with_disturbance = bool(with_disturbance)
        self.substeps = int(substeps)
        self.n_x = 10 if self.with_disturbance else 7
        self._alpha = tuple(tuple(float(v) for v in row) for row in inertia_coefficients(params))
        self._e = tuple(float(v) for v in end_effector_lengths(params))  # (a, b, c, d), Eq. (2-10)
        self._jac_key = None  # (x, u) of the last F/G pass, and its (F, G)
        self._jac = None

    def __repr__(self):
        return (f"DiscreteFFSMSModel(Ts={self.Ts!r}, h_cm={self.h_cm!r}, "
                f"with_disturbance={self.with_disturbance!r}, substeps={self.substeps!r})")

    # -- checks ---------------------------------------------------------------------------

    @staticmethod
    def _vector(v, n, name):
        return finite_vector(name, v, n)

    def _x(self, x):
        return self._vector(x, self.n_x, "x")

    def _u(self, u):
        return self._vector(u, self.n_u, "u")

    # -- the scalar code, any scalar type -------------------------------------------------

    def _continuous(self, z, tau):
        """(theta0', q', q'') of the seven integrated states z under torque ``tau`` (lists)."""
        th0d, qdd = _rates(self._alpha, self.h_cm, z[1:4], z[4:7], tau)  # Eq. (2-28), Eq. (2-56)
        return [th0d, z[4], z[5], z[6], *qdd]

    def _step(self, x, u):
        """x_{k+1} (a list) from x_k and u_k (lists of one scalar type): ``substeps`` RK4 steps."""
        z = list(x[:7])
        d = list(x[7:])
        tau = [u[i] + d[i] for i in range(3)] if d else list(u)  # u + d held over the sample
        dt = self.Ts / self.substeps
        half = 0.5 * dt
        sixth = dt / 6.0
        g = self._continuous
        for _ in range(self.substeps):
            k1 = g(z, tau)
            k2 = g([zi + half * ki for zi, ki in zip(z, k1)], tau)
            k3 = g([zi + half * ki for zi, ki in zip(z, k2)], tau)
            k4 = g([zi + dt * ki for zi, ki in zip(z, k3)], tau)
            z = [zi + sixth * (a + 2.0 * b + 2.0 * c + e)
                 for zi, a, b, c, e in zip(z, k1, k2, k3, k4)]
        return z + d  # d' = 0: carried over unchanged

    def _output(self, x):
        """The 14 measured signals (a list) at x (a list of one scalar type)."""
        return _measured(self._alpha, self._e, self.h_cm, x[0], x[1:4], x[4:7])

    # -- the interface --------------------------------------------------------------------

    def step_scalar(self, x, u) -> list:
        """x_{k+1} as a list from lists ``x`` (n_x) and ``u`` (3) of one scalar type (float,
        complex or AutoDiffXd), unchecked: the scalar code of ``f`` for callers that seed their
        own derivatives (the nonlinear MPC)."""
        return self._step(list(x), list(u))

    def measured_scalar(self, x) -> list:
        """The 14 measured signals as a list from a list ``x`` of one scalar type, unchecked:
        the scalar code of ``h`` for callers that seed their own derivatives."""
        return self._output(list(x))

    def rates(self, x, u) -> np.ndarray:
        """dx/dt at (x, u): (theta0', q', q'' [, d' = 0]), Eq. (2-28), Eq. (2-56)."""
        x, u = self._x(x).tolist(), self._u(u).tolist()
        d = x[7:]
        tau = [u[i] + d[i] for i in range(3)] if d else u
        return np.array(self._continuous(x[:7], tau) + [0.0] * len(d))

    def f(self, x, u) -> np.ndarray:
        """x_{k+1}: ``substeps`` classical RK4 steps of Ts / substeps with u (+ d) held; d constant."""
        return np.array(self._step(self._x(x).tolist(), self._u(u).tolist()))

    def _jacobians(self, x, u):
        x, u = self._x(x), self._u(u)
        key = np.concatenate([x, u])
        if self._jac_key is None or not np.array_equal(self._jac_key, key):
            z = InitializeAutoDiff(key).ravel().tolist()
            out = self._step(z[: self.n_x], z[self.n_x:])
            J = ExtractGradient(np.array(out, dtype=object))
            self._jac_key, self._jac = key, (J[:, : self.n_x], J[:, self.n_x:])
        return self._jac

    def F(self, x, u) -> np.ndarray:
        """df/dx at (x, u), n_x x n_x, by AutoDiffXd (the d block is the identity)."""
        return self._jacobians(x, u)[0].copy()

    def G(self, x, u) -> np.ndarray:
        """df/du at (x, u), n_x x n_u, by AutoDiffXd."""
        return self._jacobians(x, u)[1].copy()

    def h(self, x) -> np.ndarray:
        """The 14 measured signals at x (order ``signals.MEASURED_NAMES``), Section 4.4."""
        return np.array(self._output(self._x(x).tolist()))

    def H(self, x) -> np.ndarray:
        """dh/dx at x, 14 x n_x, by AutoDiffXd (the d columns are zero)."""
        z = InitializeAutoDiff(self._x(x)).ravel().tolist()
        out = self._output(z)
        # signals that are a state itself are AutoDiffXd already; all carry n_x derivatives
        return ExtractGradient(np.array(out, dtype=object))

    def state_from_measured(self, y) -> np.ndarray:
        """x from a noise-free vector of the 14 measured signals (d = 0), to initialise a filter."""
        y = self._vector(y, self.n_y, "y")
        x = np.concatenate([y[6:7], y[0:3], y[3:6]])
        return np.concatenate([x, np.zeros(3)]) if self.with_disturbance else x
