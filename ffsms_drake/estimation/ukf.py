"""The Unscented Kalman Filter (Julier and Uhlmann 1997, the thesis's reference [11]).

The unscented transform (UT) propagates a mean and covariance through a nonlinear map by a set
of 2n + 1 deterministic sigma points, with no Jacobian. This module uses Julier's scaled UT
(Julier 2002, "The scaled unscented transformation", in the parametrization of Wan and van der
Merwe 2000), which contains Julier and Uhlmann's 1997 set as alpha = 1, beta = 0:

    lambda = alpha^2 (n + kappa) - n,   c = n + lambda (> 0)
    X_0 = x,   X_i = x + (sqrt(c P))_i,   X_{n+i} = x - (sqrt(c P))_i,   i = 1..n
    Wm_0 = lambda / c,   Wc_0 = lambda / c + 1 - alpha^2 + beta,   Wm_i = Wc_i = 1 / (2 c)

(sqrt(c P))_i the i-th column of the lower Cholesky factor of c P; for a singular P, of
V diag(sqrt(max(w, 0))) from its eigen-decomposition). Mean sum_i Wm_i Y_i, covariance
sum_i Wc_i (Y_i - y)(Y_i - y)^T.

Defaults alpha = 1, beta = 2, kappa = 0: lambda = 0, so Wm_0 = 0, Wc_0 = 2 and every weight is
>= 0, which keeps the predicted covariances positive semidefinite whatever n (beta = 2 is the
optimal fourth-moment correction for a Gaussian prior, Julier 2002). The other usual choices
are open through the arguments: Julier and Uhlmann 1997's set (alpha = 1, beta = 0,
kappa = 3 - n, which matches the Gaussian's kurtosis but has W_0 < 0 for n > 3) and the small
spread of Wan and van der Merwe (alpha = 1e-3, beta = 2, kappa = 0). On a linear model every
choice with c > 0 gives the Kalman filter exactly: the UT is exact for affine maps.

Filter (additive noise, as the EKF of ``ffsms_drake.estimation.ekf``): the prediction draws
sigma points from (x, P), maps them by f and adds Q; the update redraws them from the predicted
(x, P), maps them by h (the used signals) and

    S = sum_i Wc_i (Y_i - y)(Y_i - y)^T + R,   C = sum_i Wc_i (X_i - x)(Y_i - y)^T,
    K = C S^-1,   x+ = x + K (y_k - y),   P+ = P - K S K^T (symmetrized).

Error-state models (``ffsms_drake.estimation.ekf``: ``plus``, ``minus``, a stored state longer
than n_x): the sigma points are x (+) (sqrt(c P))_i; the mean of mapped points Y_i is
Y_0 (+) sum_i Wm_i (Y_i (-) Y_0) and the deviations Y_i (-) mean (one step of the iterated mean on
the manifold, exact to the second order in the spread); the update is x (+) K nu. Signals defined
up to sign (``measurement_signs``) are turned into the measured one's hemisphere per point.

Angles are not wrapped (see ``ffsms_drake.estimation.ekf``): the sigma points of theta0, q and
theta_E spread a few standard deviations around the estimate, far from +-pi in this problem.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ffsms_drake.common.checks import finite_vector
from ffsms_drake.estimation.ekf import (
    KalmanFilterBase,
    Update,
    _gain_and_nis,
    _model_vector,
    _symmetric,
    check_covariance,
    check_indices,
    measurement_covariance,
    state_size,
)

__all__ = ["UnscentedKalmanFilter", "predict", "sigma_points", "unscented_transform", "update",
           "ut_weights"]


def ut_weights(n: int, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0):
    """(c, Wm, Wc) of the scaled UT for dimension n: c = n + lambda, weights of the 2n + 1 points.

    Raises ValueError naming ``alpha``, ``beta`` or ``kappa`` when not finite, alpha <= 0, or
    c = alpha^2 (n + kappa) <= 0.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    vals = {}
    for name, v in (("alpha", alpha), ("beta", beta), ("kappa", kappa)):
        try:
            vals[name] = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a finite number, got {v!r}") from None
        if not math.isfinite(vals[name]):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    a, b, k = vals["alpha"], vals["beta"], vals["kappa"]
    if not a > 0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    c = a * a * (n + k)
    if not c > 0:
        raise ValueError(f"kappa must make alpha^2 (n + kappa) > 0, got kappa = {kappa!r} for n = {n}")
    lam = c - n
    Wm = np.full(2 * n + 1, 0.5 / c)
    Wc = Wm.copy()
    Wm[0] = lam / c
    Wc[0] = lam / c + 1.0 - a * a + b
    return c, Wm, Wc


def _sqrt_psd(A: np.ndarray) -> np.ndarray:
    """L with L L^T = A: Cholesky, or for a singular PSD A its eigen-decomposition."""
    try:
        return np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(A)
        return V * np.sqrt(np.clip(w, 0.0, None))


def _points(x, P, c):
    L = _sqrt_psd(c * P)
    return np.vstack([x, x + L.T, x - L.T])  # rows: X_0, X_1..X_n, X_{n+1}..X_{2n}


def sigma_points(x, P, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0):
    """The 2n + 1 scaled sigma points of (x, P) as rows (2n + 1 x n), and (Wm, Wc).

    Raises ValueError naming ``x``, ``P`` (not symmetric PSD) or the UT parameters.
    """
    x = finite_vector("x", x, np.size(x))
    P = check_covariance("P", P, x.size)
    c, Wm, Wc = ut_weights(x.size, alpha, beta, kappa)
    return _points(x, P, c), Wm, Wc


def _moments(Y, Wm, Wc):
    mean = Wm @ Y
    D = Y - mean
    return mean, D, _symmetric((D * Wc[:, None]).T @ D)


def unscented_transform(fn, x, P, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0):
    """(mean, covariance, cross-covariance) of fn(X) for X ~ (x, P) by the scaled UT.

    ``fn`` maps an n-vector to a vector; the cross-covariance is sum_i Wc_i (X_i - x)(Y_i - mean)^T.
    """
    X, Wm, Wc = sigma_points(x, P, alpha, beta, kappa)
    Y = np.array([np.asarray(fn(xi), dtype=float).reshape(-1) for xi in X])
    mean, D, cov = _moments(Y, Wm, Wc)
    cross = ((X - X[0]) * Wc[:, None]).T @ D
    return mean, cov, cross


def _manifold_points(x, P, c, model):
    """Sigma points x (+) (sqrt(c P))_i of an error-state model (rows), and their offsets."""
    L = _sqrt_psd(c * P)
    dX = np.vstack([np.zeros(model.n_x), L.T, -L.T])
    return np.array([model.plus(x, d) for d in dX]), dX


def _ukf_predict(x, P, u, model, Q, c, Wm, Wc):
    if not hasattr(model, "plus"):
        n = model.n_x
        X = _points(x, P, c)
        Y = np.array([_model_vector("model.f", model.f(xi, u), n) for xi in X])
        mean, _, cov = _moments(Y, Wm, Wc)
        return mean, _symmetric(cov + Q)
    X, _ = _manifold_points(x, P, c, model)
    Y = [_model_vector("model.f", model.f(xi, u), state_size(model)) for xi in X]
    mean = model.plus(Y[0], Wm @ np.array([model.minus(yi, Y[0]) for yi in Y]))
    D = np.array([model.minus(yi, mean) for yi in Y])
    return mean, _symmetric((D * Wc[:, None]).T @ D + Q)


def _measured(model, xi, y, idx):
    yi = _model_vector("model.h", model.h(xi), model.n_y)
    if hasattr(model, "measurement_signs"):
        yi = model.measurement_signs(y, yi) * yi
    return yi[idx]


def _ukf_update(x, P, y, model, R, idx, c, Wm, Wc) -> Update:
    if hasattr(model, "plus"):
        X, dX = _manifold_points(x, P, c, model)
    else:
        X = _points(x, P, c)
        dX = X - x
    Y = np.array([_measured(model, xi, y, idx) for xi in X])
    y_hat, D, Pyy = _moments(Y, Wm, Wc)
    S = _symmetric(Pyy + R)
    C = (dX * Wc[:, None]).T @ D  # P_xy
    nu = y[idx] - y_hat
    K, nis = _gain_and_nis(C, S, nu)
    x_new = model.plus(x, K @ nu) if hasattr(model, "plus") else x + K @ nu
    # P - K S K^T (not Joseph's form, which needs an H): exact for the optimal gain, symmetrized
    return Update(x_new, _symmetric(P - K @ S @ K.T), nu, S, nis)


def predict(x, P, u, model, Q, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0):
    """UKF time update: sigma points of (x, P) mapped by model.f(., u); mean and covariance + Q.

    Returns (x_pred, P_pred). Raises ValueError naming ``x``, ``P``, ``u``, ``Q`` or a UT
    parameter.
    """
    n = model.n_x
    c, Wm, Wc = ut_weights(n, alpha, beta, kappa)
    return _ukf_predict(finite_vector("x", x, state_size(model)), check_covariance("P", P, n),
                        finite_vector("u", u, model.n_u), model, check_covariance("Q", Q, n), c, Wm, Wc)


def update(x, P, y, model, R, measurement_indices=None, alpha: float = 1.0, beta: float = 2.0,
           kappa: float = 0.0) -> Update:
    """UKF measurement update (module docstring) with the full measured y (model.n_y), using the
    signals ``measurement_indices`` (default all); R n_y x n_y or m x m. Returns :class:`Update`."""
    n = model.n_x
    c, Wm, Wc = ut_weights(n, alpha, beta, kappa)
    idx = check_indices(measurement_indices, model.n_y)
    R = measurement_covariance(R, idx, model.n_y)
    return _ukf_update(finite_vector("x", x, state_size(model)), check_covariance("P", P, n),
                       finite_vector("y", y, model.n_y), model, R, idx, c, Wm, Wc)


class UnscentedKalmanFilter(KalmanFilterBase):
    """The Unscented Kalman Filter with the scaled UT (module docstring).

    Same interface as :class:`~ffsms_drake.estimation.ekf.ExtendedKalmanFilter` (model, Q, R,
    measurement_indices; ``predict``, ``update``, ``step``, ``run``); the model needs no
    Jacobians. One cycle maps 2 (2 n_x + 1) sigma points (f once each, h once each).

    Args:
        alpha, beta, kappa: the scaled UT's parameters (default 1, 2, 0: all weights >= 0).

    Attributes:
        alpha, beta, kappa, c (= n + lambda), Wm, Wc (the 2 n_x + 1 weights).
    """

    def __init__(self, model, Q, R, measurement_indices=None, *, alpha: float = 1.0,
                 beta: float = 2.0, kappa: float = 0.0):
        super().__init__(model, Q, R, measurement_indices)
        self.c, self.Wm, self.Wc = ut_weights(self.n_x, alpha, beta, kappa)
        self.alpha, self.beta, self.kappa = float(alpha), float(beta), float(kappa)

    def _predict(self, x, P, u):
        return _ukf_predict(x, P, u, self.model, self.Q, self.c, self.Wm, self.Wc)

    def _update(self, x, P, y) -> Update:
        return _ukf_update(x, P, y, self.model, self.R, self.measurement_indices, self.c, self.Wm, self.Wc)
