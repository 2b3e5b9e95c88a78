"""The planner's path representation: a clamped uniform quintic B-spline on [0, T].

The free control points x map affinely to q, q', q'' at any time (``_Spline``); the smoothness
integral is an exact quadratic form in x (``_smoothness_quadratic``) and the rate and
acceleration limits are linear bounds on the control points of the derivatives
(``_limit_rows``). ``_evaluate_pieces`` evaluates the monomial pieces a solved spline is
stored as. See ``ffsms_drake.planning.pdw_planner`` for the planner as a whole.
"""

from __future__ import annotations

import math

import numpy as np

DEGREE = 5


class _Spline:
    """Affine maps from the free control points x to q, q', q'' anywhere on [0, T].

    q(t) = sum_i N_i(t) C_i, the N_i the degree-5 B-spline basis on the clamped knots
    (0 x 6, h, 2h, ..., T - h, T x 6), h = T / segments: n = segments + 5 control points C_i
    (each a vector of the nj joints). q(0) = C_0, q'(0) ~ C_1 - C_0, q''(0) ~ C_2 - 2 C_1 + C_0 (and alike at
    T), so C_0 = C_1 = C_2 = q0 and C_{n-3} = C_{n-2} = C_{n-1} = q(T) give rest-to-rest ends.
    The free variables: C_3 .. C_{n-4} (segments - 1 points), then q(T): x = (nj segments,),
    point-major.
    """

    def __init__(self, q0, t_final, segments):
        from scipy.interpolate import BSpline

        self.S, self.T, self.q0 = segments, t_final, np.asarray(q0, float)
        self.nj = self.q0.size
        self.h = t_final / segments
        self.knots = np.concatenate([np.zeros(DEGREE), np.linspace(0.0, t_final, segments + 1),
                                     np.full(DEGREE, t_final)])
        self.n = segments + DEGREE
        self.nx = self.nj * segments
        self._basis = [BSpline(self.knots, np.eye(self.n), DEGREE, extrapolate=False)]
        for r in (1, 2, 3, 4, 5):
            self._basis.append(self._basis[0].derivative(r))
        # C (n, nj) = E @ X + e0 q0^T, X = x.reshape(segments, nj)
        self.E = np.zeros((self.n, segments))
        self.E[3:self.n - 3, :segments - 1] = np.eye(segments - 1)
        self.E[self.n - 3:, segments - 1] = 1.0
        self.e0 = np.zeros(self.n)
        self.e0[:3] = 1.0

    def control_points(self, x):
        return self.E @ np.asarray(x, float).reshape(self.S, self.nj) + np.outer(self.e0, self.q0)

    def basis(self, t, order=0):
        """(N, n) values of the basis functions' order-th derivatives at times t (right limits)."""
        t = np.clip(np.asarray(t, float), 0.0, self.T)
        B = self._basis[order](t)
        # at t = T (the end of the last interval) take the left limit
        end = t >= self.T
        if end.any():
            B[end] = self._basis[order](np.full(end.sum(), np.nextafter(self.T, 0.0)))
        return np.nan_to_num(B)

    def affine_from_rows(self, W):
        """(A (N, nj, nx), b (N, nj)) with joint values = A x + b for rows W (N, n) over the C_i."""
        WE = W @ self.E  # (N, S)
        nj = self.nj
        A = np.zeros((W.shape[0], nj, self.S, nj))
        for j in range(nj):
            A[:, j, :, j] = WE
        return A.reshape(W.shape[0], nj, self.nx), np.outer(W @ self.e0, self.q0)

    def affine(self, t, order=0):
        return self.affine_from_rows(self.basis(t, order))

    def derivative_control_map(self, order):
        """M (n - order, n): the control points of d^order q / dt^order (a B-spline too) = M C."""
        M = np.eye(self.n)
        t, p = self.knots, DEGREE
        for r in range(order):
            m = M.shape[0]
            step = np.zeros((m - 1, m))
            deg = p - r  # the degree of the spline being differentiated, on knots t
            for i in range(m - 1):
                span = t[i + deg + 1] - t[i + 1]
                step[i, i], step[i, i + 1] = -deg / span, deg / span
            t = t[1:-1]
            M = step @ M
        return M

    def x_quintic(self, qf):
        """The free control points of the rest-to-rest joint quintic from q0 to qf.

        The quintic q0 + (qf - q0) (10 u^3 - 15 u^4 + 6 u^5), u = t / T, lies in this spline
        space; its blend's control points are fitted once (exact to rounding).
        """
        if not hasattr(self, "_blend"):
            t = np.linspace(0.0, self.T, 8 * self.S + 1)
            u = t / self.T
            B = self.basis(t)
            self._blend, *_ = np.linalg.lstsq(B, 10 * u**3 - 15 * u**4 + 6 * u**5, rcond=None)
        C = np.outer(1 - self._blend, self.q0) + np.outer(self._blend, qf)
        return np.concatenate([C[3:self.n - 3].ravel(), qf])

    def monomials(self, x):
        """(S, 6, nj) coefficients of q on each interval in the time since its start, s."""
        C = self.control_points(x)
        # Taylor coefficients at each interval's midpoint (well inside it, away from the jumps of
        # the fifth derivative at the knots), shifted to its start
        mids = (np.arange(self.S) + 0.5) * self.h
        d = np.stack([self._basis[r](mids) @ C / math.factorial(r) for r in range(DEGREE + 1)], axis=1)
        out = np.zeros((self.S, DEGREE + 1, self.nj))
        for i in range(DEGREE + 1):
            for r in range(i, DEGREE + 1):
                out[:, i] += d[:, r] * math.comb(r, i) * (-self.h / 2) ** (r - i)
        return out


def _evaluate_pieces(coef, h, t_final, t):
    """(q, q', q'') (N, nj) of the pieces at times t (clamped to [0, T])."""
    t = np.clip(np.asarray(t, float), 0.0, t_final)
    S = coef.shape[0]
    seg = np.minimum((t / h).astype(int), S - 1)
    tau = t - seg * h
    c = coef[seg]  # (N, 6, nj)
    p = np.zeros((len(t), coef.shape[2]))
    v = np.zeros_like(p)
    a = np.zeros_like(p)
    for i in range(5, -1, -1):  # Horner
        p = p * tau[:, None] + c[:, i]
        if i >= 1:
            v = v * tau[:, None] + i * c[:, i]
        if i >= 2:
            a = a * tau[:, None] + i * (i - 1) * c[:, i]
    return p, v, a


def _smoothness_quadratic(spline):
    """(H, g, c): integral of |q''|^2 = x^T H x + g^T x + c (exact: 4 Gauss nodes on the cubic^2)."""
    xg, wg = np.polynomial.legendre.leggauss(4)
    h = spline.h
    t = (np.arange(spline.S)[:, None] * h + (xg[None, :] + 1) * (h / 2)).ravel()
    w = np.tile(wg * (h / 2), spline.S)
    A, b = spline.affine(t, 2)
    H = np.einsum("n,njx,njy->xy", w, A, A)
    g = 2 * np.einsum("n,njx,nj->x", w, A, b)
    c = float(np.einsum("n,nj,nj->", w, b, b))
    return H, g, c


def _limit_rows(spline):
    """(A, b) per limit: the control points of q' and q'' (B-splines too) = A x + b, all joints.

    A B-spline lies in the convex hull of its control points, so bounding these bounds q' and
    q'' on the whole of [0, T].
    """
    rows = {}
    for order, name in ((1, "joint rate"), (2, "joint acceleration")):
        A, b = spline.affine_from_rows(spline.derivative_control_map(order))
        rows[name] = (A.reshape(-1, spline.nx), b.reshape(-1))
    return rows
