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

The rates and the signals are the closed forms of ``ffsms_drake.model.thesis_arm``, scalar
operations that take floats, complex numbers (for complex-step checks) or ``AutoDiffXd``: the
same lines give x_{k+1} and y_k on floats and, with forward-mode AutoDiffXd seeds, the exact
Jacobians F = df/dx, G = df/du and H = dh/dx (no finite differences). They are called without
``ReducedModel``'s memo, which compares values only and so would hand out stale derivatives
for AutoDiffXd arguments of equal value.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from ffsms_drake.common.checks import finite_vector, positive
from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.parameters import FFSMSParameters

N_Y = 14  # the measured signals of Section 4.4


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
        self._coef = arm.coefficients(params)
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
        c = arm.evaluate(self._coef, z[1], z[2], z[3], z[4], z[5], z[6], self.h_cm)
        th0d, *qdd = arm.rates(c, tau)  # Eq. (2-28), Eq. (2-56)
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
        c = arm.evaluate(self._coef, x[1], x[2], x[3], x[4], x[5], x[6], self.h_cm)
        return arm.measured(self._coef, c, x[0], x[1:4], x[4:7])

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
