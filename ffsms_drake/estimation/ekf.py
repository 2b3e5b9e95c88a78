"""The Extended Kalman Filter on a discrete-time model, and what the filters share.

The filters work on any object with the interface of
:class:`ffsms_drake.model.discrete_model.DiscreteFFSMSModel` (a duck type)::

    model.n_x, model.n_u, model.n_y, model.Ts
    model.f(x, u) -> x_next     model.F(x, u) -> df/dx (n_x x n_x)
    model.h(x) -> y             model.H(x) -> dh/dx (n_y x n_x)
    model.state_from_measured(y) -> x   (an initial guess)

with additive noise: x_{k+1} = f(x_k, u_k) + w_k, w_k ~ N(0, Q), and y_k = h(x_k) + v_k,
v_k ~ N(0, R).

Error-state models (a state on a manifold, e.g. a unit quaternion: ``model.discrete_arm_model``'s
spatial base attitude) add ``model.state_size`` (the stored x, longer than the n_x of the
covariance), ``model.plus(x, dx)`` and ``model.minus(x1, x0)`` (x0 (+) dx = x1); F and H are then
the Jacobians in dx, the update is x (+) K nu and the noise w_k is in dx (a multiplicative
filter; the covariance is not re-expressed about the updated x, a second-order effect in K nu).
A model with ``measurement_signs(y, y_hat)`` (+-1 per signal) has signals defined up to sign (a
quaternion and its negative): the filters compare y with signs * h(x). A model whose state carries a disturbance d held constant by f (d_{k+1} = d_k)
gives, with a random-walk variance for d in Q, a disturbance observer: the filter estimates d
with the rest of the state.

Measurement subset: a filter uses the signals ``measurement_indices`` of the model's n_y (default
all, in the model's order); it always takes the full n_y-vector y and selects the rows itself, so
one measured port feeds any subset. R is given either for the n_y signals (its rows and columns of
the subset are taken) or for the subset alone.

Angles: the innovation is the plain difference y - h(x). The measured angles of the FFSMS (theta0,
q1..q3, theta_E) stay in a band far from +-pi in the thesis's manoeuvres and are not wrapped by
the plant, so no wrapping is done; a problem whose angles cross +-pi would need the difference
taken modulo 2 pi.

Order of one cycle (:meth:`KalmanFilterBase.step`): predict from (k-1|k-1) to (k|k-1) with the
input u_{k-1} applied over [t_{k-1}, t_k), then update with y_k, so that the estimate at t_k uses
y_k. The first sample has no prediction: the prior (x0, P0) is x_{0|-1}, P_{0|-1}.

Defaults tied to the noise (:func:`default_covariances`): R = sigma^2 I, the noise the thesis
injects (Section 4.4: variance sigma^2 on each of the 14 signals), Q a discretized white
acceleration on the joint rates and a random walk on d.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from ffsms_drake.common.checks import finite_vector

__all__ = [
    "FFSMS_VELOCITY_PAIRS",
    "ExtendedKalmanFilter",
    "FilterStep",
    "KalmanFilterBase",
    "Update",
    "check_covariance",
    "default_covariances",
    "predict",
    "state_size",
    "update",
]

#: (position, rate) index pairs of x = (theta0, q1, q2, q3, q1', q2', q3'[, d1, d2, d3]), the state
#: of DiscreteFFSMSModel: theta0 has no rate state (it follows from the momentum, Eq. (2-28)).
FFSMS_VELOCITY_PAIRS = ((1, 4), (2, 5), (3, 6))

_SYM_RTOL = 1e-9  # relative asymmetry accepted in a covariance (rounding of a product)
_PSD_RTOL = 1e-12  # relative negative eigenvalue accepted as rounding in a PSD covariance


class Update(NamedTuple):
    """Result of a measurement update: the posterior and the innovation's statistics."""

    x: np.ndarray  # x_{k|k}, n_x
    P: np.ndarray  # P_{k|k}, n_x x n_x, symmetric
    innovation: np.ndarray  # nu_k = y_k - h(x_{k|k-1}) on the used signals, m
    S: np.ndarray  # cov(nu_k) = H P H^T + R (or its unscented estimate), m x m
    nis: float  # nu^T S^-1 nu


class FilterStep(NamedTuple):
    """One filter cycle at t_k: the prediction (k|k-1) and the update (k|k)."""

    x: np.ndarray  # x_{k|k}
    P: np.ndarray  # P_{k|k}
    x_pred: np.ndarray  # x_{k|k-1} (the prior itself at the first sample)
    P_pred: np.ndarray  # P_{k|k-1}
    innovation: np.ndarray  # nu_k, m
    S: np.ndarray  # cov(nu_k), m x m
    nis: float  # nu_k^T S_k^-1 nu_k


# -- checks ----------------------------------------------------------------------------------




def check_covariance(name: str, A, n: int, *, definite: bool = False) -> np.ndarray:
    """``A`` as a symmetric positive semidefinite (``definite``: positive definite) n x n array.

    Asymmetry up to 1e-9 of the largest entry (rounding) is accepted and removed ((A + A^T) / 2);
    eigenvalues down to -1e-12 of the largest count as zero. Raises ValueError naming ``name``
    otherwise (wrong shape, not finite, not symmetric, a negative (or, definite, a non-positive)
    eigenvalue).
    """
    try:
        a = np.array(A, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a {n} x {n} matrix of numbers, got {A!r}") from None
    if a.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    scale = float(np.max(np.abs(a))) if a.size else 0.0
    if np.max(np.abs(a - a.T), initial=0.0) > _SYM_RTOL * scale:
        raise ValueError(f"{name} must be symmetric")
    a = 0.5 * (a + a.T)
    eig = np.linalg.eigvalsh(a) if n else np.zeros(0)
    lo = float(eig.min()) if n else 0.0
    if definite and not lo > 0.0:
        raise ValueError(f"{name} must be positive definite, smallest eigenvalue {lo:.3g}")
    if lo < -_PSD_RTOL * max(scale, float(eig.max()) if n else 0.0):
        raise ValueError(f"{name} must be positive semidefinite, smallest eigenvalue {lo:.3g}")
    return a


def check_model(model, *, jacobians: bool) -> None:
    """TypeError/ValueError unless ``model`` has the duck-type interface (module docstring)."""
    needed = ("n_x", "n_u", "n_y", "Ts", "f", "h", "state_from_measured")
    if jacobians:
        needed += ("F", "H")
    missing = [a for a in needed if not hasattr(model, a)]
    if missing:
        raise TypeError(f"model lacks {', '.join(missing)} (see ffsms_drake.estimation.ekf)")
    for a in ("n_x", "n_u", "n_y"):
        v = getattr(model, a)
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0 or (a != "n_u" and v < 1):
            raise ValueError(f"model.{a} must be a positive integer, got {v!r}")
    ts = model.Ts
    if not (isinstance(ts, numbers.Real) and math.isfinite(ts) and ts > 0):
        raise ValueError(f"model.Ts must be positive and finite, got {ts!r}")


def check_indices(indices, n_y: int) -> np.ndarray:
    """The measurement subset as an int array: distinct indices in [0, n_y), at least one."""
    if indices is None:
        return np.arange(n_y)
    try:
        idx = np.array(indices)
    except (TypeError, ValueError):
        raise ValueError(f"measurement_indices must be integers, got {indices!r}") from None
    if idx.ndim != 1 or idx.size == 0 or not (np.issubdtype(idx.dtype, np.integer)):
        raise ValueError(f"measurement_indices must be a non-empty sequence of integers, got {indices!r}")
    if np.any(idx < 0) or np.any(idx >= n_y):
        raise ValueError(f"measurement_indices must lie in [0, {n_y}), got {indices!r}")
    if np.unique(idx).size != idx.size:
        raise ValueError(f"measurement_indices must be distinct, got {indices!r}")
    return idx.astype(int)


def measurement_covariance(R, idx: np.ndarray, n_y: int) -> np.ndarray:
    """R for the used signals from an n_y x n_y R (its subset) or an m x m one; positive definite."""
    m = idx.size
    if np.shape(R) == (n_y, n_y) and m != n_y:
        R = check_covariance("R", R, n_y, definite=True)
        return R[np.ix_(idx, idx)]
    return check_covariance("R", R, m, definite=True)


def _symmetric(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + P.T)


def _model_vector(name: str, v, n: int) -> np.ndarray:
    """A model output as a float vector of length n (ValueError naming the model function)."""
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"{name} returned {a.size} values, expected {n}")
    return a


def _model_matrix(name: str, M, shape) -> np.ndarray:
    a = np.asarray(M, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} returned shape {a.shape}, expected {shape}")
    return a


# -- the EKF equations -----------------------------------------------------------------------


def predict(x, P, u, model, Q):
    """EKF time update: x_{k+1|k} = f(x, u), P_{k+1|k} = F P F^T + Q, F = df/dx at (x, u).

    Args:
        x, P: the estimate and its covariance at k (n_x, n_x x n_x).
        u: the input held over [t_k, t_{k+1}) (n_u).
        model: the discrete model (module docstring).
        Q: the process-noise covariance (n_x x n_x, symmetric PSD).

    Returns:
        (x_pred, P_pred), P_pred symmetric.

    Raises:
        ValueError naming ``x``, ``P``, ``u`` or ``Q`` when it has the wrong size, is not finite,
        or (P, Q) is not symmetric PSD.
    """
    n = model.n_x
    x = finite_vector("x", x, state_size(model))
    P = check_covariance("P", P, n)
    u = finite_vector("u", u, model.n_u)
    Q = check_covariance("Q", Q, n)
    return _ekf_predict(x, P, u, model, Q)


def state_size(model) -> int:
    """The stored state's length: ``model.state_size`` for an error-state model, else n_x."""
    return int(getattr(model, "state_size", model.n_x))


def _ekf_predict(x, P, u, model, Q):
    n = model.n_x
    # F first: a model may give f(x, u) from the same pass (DiscreteArmModel does)
    F = _model_matrix("model.F", model.F(x, u), (n, n))
    xp = _model_vector("model.f", model.f(x, u), state_size(model))
    return xp, _symmetric(F @ P @ F.T + Q)


def update(x, P, y, model, R, measurement_indices=None) -> Update:
    """EKF measurement update in Joseph form.

    nu = y_s - h(x)_s, H = (dh/dx)_s (s: the used signals), S = H P H^T + R, K = P H^T S^-1,
    x+ = x + K nu, P+ = (I - K H) P (I - K H)^T + K R K^T (Joseph form: symmetric and PSD
    for any gain, so rounding cannot make P+ indefinite), symmetrized.

    Args:
        x, P: the prior x_{k|k-1}, P_{k|k-1}.
        y: the full measured vector (model.n_y); only ``measurement_indices`` are used.
        model: the discrete model.
        R: measurement-noise covariance, n_y x n_y or m x m for the m used signals; positive definite.
        measurement_indices: the used signals (default all).

    Returns:
        :class:`Update` (x, P, innovation, S, nis).

    Raises:
        ValueError naming ``x``, ``P``, ``y``, ``R`` or ``measurement_indices``.
    """
    n = model.n_x
    x = finite_vector("x", x, state_size(model))
    P = check_covariance("P", P, n)
    y = finite_vector("y", y, model.n_y)
    idx = check_indices(measurement_indices, model.n_y)
    R = measurement_covariance(R, idx, model.n_y)
    return _ekf_update(x, P, y, model, R, idx)


def _gain_and_nis(PHt, S, nu):
    """K = PHt S^-1 and nu^T S^-1 nu with one solve (S symmetric positive definite)."""
    n = PHt.shape[0]
    sol = np.linalg.solve(S, np.concatenate([PHt.T, nu.reshape(-1, 1)], axis=1))
    return sol[:, :n].T, float(nu @ sol[:, n])


def _ekf_update(x, P, y, model, R, idx) -> Update:
    n = model.n_x
    H = _model_matrix("model.H", model.H(x), (model.n_y, n))  # first, as F above
    hx = _model_vector("model.h", model.h(x), model.n_y)
    if hasattr(model, "measurement_signs"):
        s = model.measurement_signs(y, hx)
        hx, H = s * hx, s[:, None] * H
    hx, H = hx[idx], H[idx]
    nu = y[idx] - hx
    PHt = P @ H.T
    S = _symmetric(H @ PHt + R)
    K, nis = _gain_and_nis(PHt, S, nu)
    IKH = np.eye(n) - K @ H
    P_new = _symmetric(IKH @ P @ IKH.T + K @ R @ K.T)  # Joseph form
    x_new = model.plus(x, K @ nu) if hasattr(model, "plus") else x + K @ nu
    return Update(x_new, P_new, nu, S, nis)


# -- the filters -----------------------------------------------------------------------------


class KalmanFilterBase:
    """What the EKF and the UKF share: the model, Q, R, the measurement subset and the cycle.

    The filter holds no estimate: its methods map (x, P) to the next (x, P), so one filter can
    serve many runs (and a Drake system keeps x and P in its context).

    Args:
        model: the discrete model (module docstring); its ``Ts`` is the filter's sample period.
        Q: process-noise covariance, n_x x n_x, symmetric positive semidefinite.
        R: measurement-noise covariance, n_y x n_y (the rows and columns of the used signals
            are taken) or m x m for the m used signals; symmetric positive definite.
        measurement_indices: which of the model's n_y signals the filter uses (distinct
            integers, in the order given; default all n_y).

    Attributes:
        model, Q, R (m x m, for the used signals), measurement_indices (int array), n_x, n_u,
        n_y (the model's), m (signals used), Ts.

    Raises:
        TypeError if ``model`` lacks the interface; ValueError naming ``Q``, ``R`` or
        ``measurement_indices``.
    """

    _needs_jacobians = False

    def __init__(self, model, Q, R, measurement_indices=None):
        check_model(model, jacobians=self._needs_jacobians)
        self.model = model
        self.n_x, self.n_u, self.n_y = int(model.n_x), int(model.n_u), int(model.n_y)
        self.n_s = state_size(model)  # the stored x (n_x, or more for an error-state model)
        self.Ts = float(model.Ts)
        self.measurement_indices = check_indices(measurement_indices, self.n_y)
        self.m = int(self.measurement_indices.size)
        self.Q = check_covariance("Q", Q, self.n_x)
        self.R = measurement_covariance(R, self.measurement_indices, self.n_y)

    # the two halves, on checked arrays; subclasses implement them
    def _predict(self, x, P, u):
        raise NotImplementedError

    def _update(self, x, P, y) -> Update:
        raise NotImplementedError

    def predict(self, x, P, u):
        """(x_{k+1|k}, P_{k+1|k}) from (x, P) at k and u held over [t_k, t_{k+1})."""
        return self._predict(finite_vector("x", x, self.n_s), check_covariance("P", P, self.n_x),
                             finite_vector("u", u, self.n_u))

    def update(self, x, P, y) -> Update:
        """The measurement update with the full measured vector y (n_y): :class:`Update`."""
        return self._update(finite_vector("x", x, self.n_s), check_covariance("P", P, self.n_x),
                            finite_vector("y", y, self.n_y))

    def step(self, x, P, u, y) -> FilterStep:
        """One cycle at t_k: predict (x, P) at k-1 with ``u`` (applied over [t_{k-1}, t_k)),
        then update with y_k. ``u=None``: no prediction, (x, P) is already the prior at t_k
        (the first sample)."""
        x = finite_vector("x", x, self.n_s)
        P = check_covariance("P", P, self.n_x)
        y = finite_vector("y", y, self.n_y)
        return self._step(x, P, None if u is None else finite_vector("u", u, self.n_u), y)

    def _step(self, x, P, u, y) -> FilterStep:
        """:meth:`step` on arrays already checked (float, right sizes, finite, P symmetric PSD)."""
        if u is not None:
            x, P = self._predict(x, P, u)
        up = self._update(x, P, y)
        return FilterStep(up.x, up.P, x, P, up.innovation, up.S, up.nis)

    def run(self, x0, P0, us, ys):
        """Filter a whole record: ys (T x n_y) measured at t_0..t_{T-1}, us (T-1 or T rows x n_u),
        us[k] applied over [t_k, t_{k+1}) (a last row is not used).

        Returns a dict of arrays over k: "x" (T x n_x, x_{k|k}), "P" (T x n_x x n_x), "x_pred",
        "P_pred", "innovation" (T x m), "S" (T x m x m), "nis" (T).
        """
        ys = np.asarray(ys, dtype=float)
        us = np.asarray(us, dtype=float).reshape(-1, self.n_u) if self.n_u else np.zeros((len(ys), 0))
        if ys.ndim != 2 or ys.shape[1] != self.n_y:
            raise ValueError(f"ys must be T x {self.n_y}, got shape {ys.shape}")
        T = ys.shape[0]
        if us.shape[0] < T - 1:
            raise ValueError(f"us must have at least {T - 1} rows, got {us.shape[0]}")
        out = {k: [] for k in FilterStep._fields}
        x, P, u = x0, P0, None
        for k in range(T):
            s = self.step(x, P, u, ys[k])
            for name, v in zip(FilterStep._fields, s):
                out[name].append(v)
            x, P = s.x, s.P
            u = us[k] if k < us.shape[0] else None
        return {k: np.array(v) for k, v in out.items()}


class ExtendedKalmanFilter(KalmanFilterBase):
    """The Extended Kalman Filter: :func:`predict` and :func:`update` (Joseph form) with the
    model's Jacobians F = df/dx and H = dh/dx at the current estimate.

    Same arguments as :class:`KalmanFilterBase`; the model must have ``F`` and ``H`` too. On a
    linear model it is the Kalman filter, step for step.
    """

    _needs_jacobians = True

    def _predict(self, x, P, u):
        return _ekf_predict(x, P, u, self.model, self.Q)

    def _update(self, x, P, y) -> Update:
        return _ekf_update(x, P, y, self.model, self.R, self.measurement_indices)


# -- defaults tied to the noise --------------------------------------------------------------


def default_covariances(noise_variance, n_x: int = 7, with_disturbance: bool = False,
                        Ts: float = 1.0 / 1024.0, *, n_y: int = 14, measurement_indices=None,
                        acceleration_std=None, disturbance_rate_std: float = 1.0,
                        velocity_pairs=FFSMS_VELOCITY_PAIRS, n_d: int = 3):
    """(Q, R) for the FFSMS's filters, tied to the measurement noise sigma^2 = ``noise_variance``.

    R = sigma^2 I (n_y x n_y, or m x m for ``measurement_indices``): the noise the loop injects,
    independent with variance sigma^2 on every one of the 14 signals (Section 4.4,
    ``systems/noise.py``). sigma^2 must be > 0: a Kalman filter needs R positive definite (for a
    run without noise give a small floor, e.g. the rounding of the signals).

    Q, process noise: the discrete model integrates the exact rigid-body dynamics with RK4, whose
    error per sample is of order Ts^5 (negligible), so Q stands for what the model misses: an
    unknown joint acceleration a_i (unmodelled torque, parameter error), taken as white and
    constant over each sample with standard deviation sigma_a (the discretized white-noise
    acceleration model of Bar-Shalom, Li and Kirubarajan 2001, Chapter 6). For each
    (q_i, q_i') pair, with g = (Ts^2 / 2, Ts):

        Q[(q_i, q_i'), (q_i, q_i')] = sigma_a^2 g g^T
            = sigma_a^2 [[Ts^4 / 4, Ts^3 / 2], [Ts^3 / 2, Ts^2]],

    i.e. a rate variance (sigma_a Ts)^2 per sample: the acceleration uncertainty times Ts.
    Default sigma_a = 0.1 sigma / Ts: the model may miss a rate change of one tenth of the
    noise's standard deviation per sample (Q_rate = 0.01 sigma^2), so the filter weighs the
    model about 100 times more than one rate reading per sample, and its steady rate variance
    is about sqrt(Q_rate R) = 0.1 sigma^2 per independent reading. theta0 (no rate state, it
    follows from the momentum) gets no process noise. Raise ``acceleration_std`` to the
    model's acceleration error (rad/s^2) when the model is not exact, or the filter becomes
    overconfident and biased.

    Disturbance (``with_disturbance``: the last ``n_d`` states are d, N m, held constant by the
    model): a random walk d_{k+1} = d_k + w, var(w) = disturbance_rate_std^2 Ts per sample
    (``disturbance_rate_std`` in N m / sqrt(s), default 1: over one second d may drift by
    about 1 N m, small against the thesis's constant d = (12, 6, 4) N m of Eq. (5-5), which the
    filter learns from its initial P0 on d, yet enough to follow a slowly changing one).

    Args:
        noise_variance: sigma^2 (> 0) on each measured signal, in the signals' squared SI units.
        n_x: state size (7 for DiscreteFFSMSModel, 10 with the disturbance).
        with_disturbance: whether the last n_d states are the disturbance.
        Ts: sample period, s.
        n_y: number of measured signals (14).
        measurement_indices: the used signals (R is m x m for them; default all, n_y x n_y).
        acceleration_std: sigma_a, rad/s^2 (default 0.1 sqrt(noise_variance) / Ts).
        disturbance_rate_std: N m / sqrt(s), for the random walk of d.
        velocity_pairs: (position index, rate index) pairs that get the acceleration noise
            (default the FFSMS layout (q_i, q_i') = (1, 4), (2, 5), (3, 6)).
        n_d: disturbance entries (3).

    Returns:
        (Q, R) as float arrays.

    Raises:
        ValueError naming the argument (noise_variance not > 0, sizes inconsistent, ...).
    """
    try:
        var = float(noise_variance)
    except (TypeError, ValueError):
        raise ValueError(f"noise_variance must be a positive number, got {noise_variance!r}") from None
    if not (math.isfinite(var) and var > 0):
        raise ValueError(f"noise_variance must be positive and finite (R must be positive definite), got {noise_variance!r}")
    for name, v in (("n_x", n_x), ("n_y", n_y), ("n_d", n_d)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < (0 if name == "n_d" else 1):
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    try:
        Ts = float(Ts)
    except (TypeError, ValueError):
        raise ValueError(f"Ts must be a positive number, got {Ts!r}") from None
    if not (math.isfinite(Ts) and Ts > 0):
        raise ValueError(f"Ts must be positive and finite, got {Ts!r}")
    sigma = math.sqrt(var)
    sa = 0.1 * sigma / Ts if acceleration_std is None else float(acceleration_std)
    if not (math.isfinite(sa) and sa >= 0):
        raise ValueError(f"acceleration_std must be finite and >= 0, got {acceleration_std!r}")
    sd = float(disturbance_rate_std)
    if not (math.isfinite(sd) and sd >= 0):
        raise ValueError(f"disturbance_rate_std must be finite and >= 0, got {disturbance_rate_std!r}")
    n_plain = n_x - (n_d if with_disturbance else 0)
    if n_plain < 0:
        raise ValueError(f"n_x = {n_x} is smaller than n_d = {n_d} with the disturbance")
    Q = np.zeros((n_x, n_x))
    g = np.array([0.5 * Ts * Ts, Ts])
    block = sa * sa * np.outer(g, g)
    for pair in velocity_pairs:
        i, j = (int(v) for v in pair)
        if not (0 <= i < n_plain and 0 <= j < n_plain and i != j):
            raise ValueError(f"velocity_pairs entry {pair!r} outside the {n_plain} non-disturbance states")
        Q[np.ix_([i, j], [i, j])] += block
    if with_disturbance:
        Q[n_plain:, n_plain:] = sd * sd * Ts * np.eye(n_d)
    idx = check_indices(measurement_indices, n_y)
    R = var * np.eye(idx.size)
    return Q, R
