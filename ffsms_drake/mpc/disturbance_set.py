"""The disturbance set of the tube MPC (``ffsms_drake.mpc.tube``) from the DECLARED uncertainty.

The law commands the acceleration a_cmd = x_d'' + K_D e' + K_P e + u_MPC through the controller's
model; the plant answers with x''. Their difference w = a_cmd - x'' is the disturbance of the
per-axis error model e'' = -K_D e' - K_P e - u + w. This module bounds, per axis,

    w_bar     >= |w(t)|, 0 <= t <= dt        (the first sample's increment: w appears whole at t = 0,
                                            the controller taking the plant at rest before it)
    delta_bar >= |w(t + dt) - w(t)|          (every later increment)
    w_max     >= |w(t)| along the whole path (for information: the tube needs only the two above)

from what the scenario declares, never from the true plant of a run:

* a joint-torque bound |d_i| <= d_max_i (Scenario 1: (12, 6, 4) N m). x'' is affine in tau, so
  w = w_0 + M d with M = -J H^-1 (Cartesian) or -H^-1 (joint) of the plant, and the worst vertex
  of the torque box gives |w_j| <= |w_0j| + sum_i |M_ji| d_max_i (the same for the change of w
  over a step, with the change of w_0 and of M);
* parameter ranges: per-parameter factors (Eq. (5-15)'s, ``EQ_5_15_RANGES``, or +-spread on
  every one), each moment of inertia scaling with its mass (``FFSMSParameters.perturbed``).

How it is evaluated (a sampled bound along the path, NOT a proof):

* pairs (controller model, plant) around the declared ``model_params`` P: (P, P); "model
  perturbed" (P f, P), Scenario 2's case; "plant perturbed" (P, P f) and (P, P / f), so a run whose
  model is a sample P f and whose plant is P (= (P f) / f) is covered too. The factors f are
  ``samples`` uniform draws (``numpy.random.default_rng(seed)``) plus the corners every factor
  low, every factor high, and each factor alone at its low and at its high end (2 + 22);
* the plant follows the path exactly (e = 0, u = 0): joint paths are given; a Cartesian path is
  integrated per plant from the start pose, q' = J^-1 x_d' and theta0' by Eq. (2-28) (what
  ``ffsms_drake.planning.path_check.predict_cartesian_path`` does, here by RK4 on ``grid`` points
  vectorized over the plants);
* the model's torque is the law's, tau = J^T [H_x a + C_x* x'] or H a + C* q' + g_h, Eq. (4-20),
  Eq. (4-3), at a = x_d''; the plant's q'' = H^-1 (tau + d - C* q' - g_h), Eq. (2-56), and
  x'' = J q'' + J' q' (J = R0 J*, Eq. (4-13));
* delta_bar is the largest change of w between grid points scaled to one sample (dt / grid
  step: the mean slope over a grid step, not its peak);
* both bounds are multiplied by ``safety_factor`` (default 2), which is what covers w's
  dependence on the closed-loop state (e, u != 0 change a_cmd and the configuration), the slope
  between grid points, and parameter sets between the ones evaluated.

Units: w in the axis' unit per s^2 (m/s^2 or rad/s^2), torques in N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ffsms_drake.common.checks import positive
from ffsms_drake.model.kinematics import inverse_kinematics
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import ReducedModel

__all__ = ["DisturbanceBounds", "EQ_5_15_RANGES", "FACTOR_ORDER", "SINGULARITY_THRESHOLD", "disturbance_bounds",
           "disturbance_series", "parameter_pairs"]

#: The factors' order: masses m0..m3, lengths l1..l3, barycentric radii r0..r3 (as
#: ``ffsms_drake.analysis.sampling.FACTOR_NAMES``; the mpc layer sits below analysis, so the
#: table is repeated here and a test keeps the two equal).
FACTOR_ORDER = ("m0", "m1", "m2", "m3", "l1", "l2", "l3", "r0", "r1", "r2", "r3")

#: |det J*| (m^2) below which a plant's path counts as singular: the Cartesian controller's default
#: stop (``ffsms_drake.systems.controllers.DEFAULT_SINGULARITY_THRESHOLD``, a layer above).
SINGULARITY_THRESHOLD = 0.1

#: Eq. (5-15)'s ranges as (low, high) factors in ``FACTOR_ORDER`` (r0 sampled too, as Table 5-3 shows).
EQ_5_15_RANGES = ((0.80, 1.05),) + ((0.95, 1.05),) * 10


@dataclass(frozen=True)
class DisturbanceBounds:
    """Per-axis bounds of w (module docstring), safety factor applied.

    Attributes:
        w_bar: (3,) bound of |w| over the first sample, axis unit / s^2: |w(0)| + delta.
        delta_bar: (3,) bound of |w(t + dt) - w(t)|.
        w_max: (3,) bound of |w| along the whole path.
        w_peak, delta_peak, w_max_peak: (3,) the same before the safety factor (largest over the
            pairs).
        rate_peak: (3,) the largest |dw/dt| seen (per s), delta_peak / dt.
        safety_factor: the factor applied.
        dt: the sample period the increments are for (s).
        n_pairs: the (model, plant) pairs evaluated.
        n_excluded: pairs left out because their plant's path meets a dynamic singularity
            (|det J*| < ``SINGULARITY_THRESHOLD``): such a run stops, it cannot violate a bound.
    """

    w_bar: np.ndarray
    delta_bar: np.ndarray
    w_max: np.ndarray
    w_peak: np.ndarray
    delta_peak: np.ndarray
    w_max_peak: np.ndarray
    rate_peak: np.ndarray
    safety_factor: float
    dt: float
    n_pairs: int
    n_excluded: int = 0


def _ranges(parameter_spread, parameter_ranges):
    if parameter_ranges is not None:
        try:
            r = np.array(parameter_ranges, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("parameter_ranges must be 11 (low, high) factor pairs") from None
        if r.shape != (len(FACTOR_ORDER), 2) or not np.all(np.isfinite(r)) or np.any(r[:, 0] > r[:, 1]) \
                or np.any(r <= 0):
            raise ValueError(f"parameter_ranges must be 11 (low, high) factor pairs with 0 < low <= high, "
                             f"got shape {r.shape}")
        return r
    try:
        s = float(parameter_spread)
    except (TypeError, ValueError):
        raise ValueError(f"parameter_spread must be a fraction in [0, 1), got {parameter_spread!r}") from None
    if not (math.isfinite(s) and 0.0 <= s < 1.0):
        raise ValueError(f"parameter_spread must be a fraction in [0, 1), got {parameter_spread!r}")
    return np.tile([1.0 - s, 1.0 + s], (len(FACTOR_ORDER), 1))


def _scaled(P: FFSMSParameters, f) -> FFSMSParameters:
    """P with the factors f (``FACTOR_ORDER``), each I with its mass (Section 5.3.1)."""
    f = [float(v) for v in f]
    return P.perturbed(m_scale=tuple(f[0:4]), l_scale=tuple(f[4:7]), r_scale=tuple(f[7:11]))


def parameter_pairs(model_params: FFSMSParameters, *, parameter_spread=0.0, parameter_ranges=None,
                    samples: int = 100, seed: int = 0):
    """The (controller model, plant) pairs the bound is evaluated on (module docstring).

    Returns a list of (model, plant) FFSMSParameters, (P, P) first.
    """
    if not isinstance(model_params, FFSMSParameters):
        raise ValueError("model_params must be FFSMSParameters")
    r = _ranges(parameter_spread, parameter_ranges)
    if isinstance(samples, (bool, np.bool_)) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise ValueError(f"samples must be an integer >= 0, got {samples!r}")
    P = model_params
    pairs = [(P, P)]
    if np.all(r == 1.0):
        return pairs
    lo, hi = r[:, 0], r[:, 1]
    rng = np.random.default_rng(int(seed))
    factors = [lo + (hi - lo) * rng.random(len(FACTOR_ORDER)) for _ in range(int(samples))]
    factors += [lo.copy(), hi.copy()]
    for i in range(len(FACTOR_ORDER)):
        for end in (lo[i], hi[i]):
            f = np.ones(len(FACTOR_ORDER))
            f[i] = end
            factors.append(f)
    for f in factors:
        pairs.append((_scaled(P, f), P))  # model perturbed (Scenario 2)
        pairs.append((P, _scaled(P, f)))  # plant perturbed
        pairs.append((P, _scaled(P, 1.0 / f)))  # the inverse: a sampled model, the declared plant
    return pairs


def _solve_batched(M, rhs):
    """x with M x = rhs for M (..., 3, 3), rhs (..., 3)."""
    return np.linalg.solve(M, rhs[..., None])[..., 0]


def _jstar(model: ReducedModel, q, qd):
    """(J*, J*') as (..., 3, 3) arrays from the model's row-major 9-tuples."""
    Js, Jd, _ = model.jacobian_star_and_dot(q, qd)
    shape = np.shape(q[0])
    Js = np.stack([np.broadcast_to(v, shape) for v in Js], axis=-1).reshape(shape + (3, 3))
    Jd = np.stack([np.broadcast_to(v, shape) for v in Jd], axis=-1).reshape(shape + (3, 3))
    return Js, Jd


def _rot(th):
    c, s = np.cos(th), np.sin(th)
    R = np.zeros(np.shape(th) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _cartesian_path(plants: ReducedModel, params, traj, ts, theta0, elbow):
    """(q (n_t, M) x3, q' x3, theta0 (n_t, M), theta0') along a Cartesian path, RK4 per plant."""
    p0, _, _ = traj.evaluate(0.0)
    M = len(params)
    q = np.array([inverse_kinematics(p, p0, theta0, elbow) for p in params]).T  # (3, M)
    th = np.full(M, float(theta0))
    zero = np.zeros(M)

    def rhs(t, q, th):
        _, v, _ = traj.evaluate(t)
        Js, _ = _jstar(plants, (q[0], q[1], q[2]), (zero, zero, zero))
        J = _rot(th) @ Js  # Eq. (4-13)
        qd = _solve_batched(J, np.broadcast_to(np.asarray(v, float), (M, 3))).T  # Eq. (4-15)
        thd = plants.bias((q[0], q[1], q[2]), (qd[0], qd[1], qd[2]), 0.0)[2]  # Eq. (2-28)
        return qd, np.asarray(thd)

    Q = np.empty((len(ts), 3, M))
    TH = np.empty((len(ts), M))
    Q[0], TH[0] = q, th
    for n in range(len(ts) - 1):
        t, h = ts[n], ts[n + 1] - ts[n]
        k1q, k1t = rhs(t, q, th)
        k2q, k2t = rhs(t + h / 2, q + h / 2 * k1q, th + h / 2 * k1t)
        k3q, k3t = rhs(t + h / 2, q + h / 2 * k2q, th + h / 2 * k2t)
        k4q, k4t = rhs(t + h, q + h * k3q, th + h * k3t)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        th = th + h / 6 * (k1t + 2 * k2t + 2 * k3t + k4t)
        Q[n + 1], TH[n + 1] = q, th
    return Q, TH


def disturbance_series(pairs, space, trajectory, ts, *, theta0=0.0, elbow=1, h_cm=0.0):
    """(w0, Md, min_det): w along the path at e = u = 0 and d = 0, (n_t, M, 3), dw/dd,
    (n_t, M, 3, 3), and each plant's smallest |det J*| on the path (m^2; inf in joint space).

    For each (model, plant) pair (module docstring); w = w0 + Md @ d for a torque disturbance d.
    """
    if space not in ("joint", "cartesian"):
        raise ValueError(f"space must be 'joint' or 'cartesian', got {space!r}")
    models_p = [m for m, _ in pairs]
    plants_p = [p for _, p in pairs]
    models = ReducedModel.stack(models_p)
    plants = ReducedModel.stack(plants_p)
    M, n_t = len(pairs), len(ts)
    des = [trajectory.evaluate(float(t)) for t in ts]
    X = np.array([d[0] for d in des])  # (n_t, 3)
    V = np.array([d[1] for d in des])
    Acc = np.array([d[2] for d in des])
    a = tuple(np.broadcast_to(Acc[:, j:j + 1], (n_t, M)) for j in range(3))
    if space == "joint":
        q = tuple(np.broadcast_to(X[:, j:j + 1], (n_t, M)).copy() for j in range(3))
        qd = tuple(np.broadcast_to(V[:, j:j + 1], (n_t, M)).copy() for j in range(3))
        tau = models.joint_torque(q, qd, a, h_cm)  # Eq. (4-3) at e = 0, u = 0
        qdd = np.stack(plants.rates(q, qd, tau, h_cm)[1:], axis=-1)  # Eq. (2-56)
        w0 = Acc[:, None, :] - qdd
        cols = []
        for i in range(3):
            t_i = tuple(tau[k] + (1.0 if k == i else 0.0) for k in range(3))
            cols.append(-(np.stack(plants.rates(q, qd, t_i, h_cm)[1:], axis=-1) - qdd))
        return w0, np.stack(cols, axis=-1), np.full(M, np.inf)
    if h_cm != 0.0:
        raise ValueError(f"h_cm must be 0 in Cartesian space (the thesis's law, Eq. (4-18)), got {h_cm!r}")
    Q, TH = _cartesian_path(plants, plants_p, trajectory, np.asarray(ts, float), theta0, elbow)
    q = (Q[:, 0], Q[:, 1], Q[:, 2])
    zero = np.zeros((n_t, M))
    Js, _ = _jstar(plants, q, (zero, zero, zero))
    R0 = _rot(TH)
    Vb = np.broadcast_to(V[:, None, :], (n_t, M, 3))
    qd_arr = _solve_batched(R0 @ Js, Vb)  # Eq. (4-15)
    qd = (qd_arr[..., 0], qd_arr[..., 1], qd_arr[..., 2])
    thd = np.asarray(plants.bias(q, qd, 0.0)[2])  # Eq. (2-28)
    xd = tuple(Vb[..., j] for j in range(3))
    tau = models.cartesian_torque(models.jacobian_star_and_dot(q, qd), q, qd, TH, thd, a, xd)  # Eq. (4-20)
    Jp, Jpd = _jstar(plants, q, qd)
    S = np.zeros((3, 3))
    S[0, 1], S[1, 0] = -1.0, 1.0
    # x'' = R0 [theta0' S J* q' + J*' q' + J* q''], from d/dt (R0 J* q')
    bias = (thd[..., None] * (S @ (Jp @ qd_arr[..., None]))[..., 0]
            + (Jpd @ qd_arr[..., None])[..., 0])

    def xdd(tau_):
        qdd = np.stack(plants.rates(q, qd, tau_, 0.0)[1:], axis=-1)  # Eq. (2-56)
        return (R0 @ (bias + (Jp @ qdd[..., None])[..., 0])[..., None])[..., 0]

    base = xdd(tau)
    w0 = Acc[:, None, :] - base
    cols = []
    for i in range(3):
        t_i = tuple(tau[k] + (1.0 if k == i else 0.0) for k in range(3))
        cols.append(-(xdd(t_i) - base))
    return w0, np.stack(cols, axis=-1), np.abs(np.linalg.det(Js)).min(axis=0)


def disturbance_bounds(model_params, space, trajectory, gains, dt, *, torque_bound=(0.0, 0.0, 0.0),
                       parameter_spread=0.0, parameter_ranges=None, samples: int = 100, seed: int = 0,
                       safety_factor: float = 2.0, theta0: float = 0.0, elbow: int = 1,
                       h_cm: float = 0.0, grid: int = 601, t_end=None) -> DisturbanceBounds:
    """w_bar and delta_bar per axis from the declared uncertainty (module docstring).

    Args:
        model_params: the declared (controller's) parameters P.
        space: "joint" or "cartesian" (the trajectory's axes).
        trajectory: an object with ``evaluate(t) -> (x_d, x_d', x_d'')`` and ``t_f`` (a
            QuinticTrajectory), SI units.
        gains: the ControlGains (w does not depend on them at e = 0; kept for the caller's cache
            key and checked for shape).
        dt: the MPC's sample period (s).
        torque_bound: d_max per joint (N m), >= 0.
        parameter_spread: +-fraction on every factor, in [0, 1); ignored if parameter_ranges.
        parameter_ranges: 11 (low, high) factors in ``FACTOR_ORDER`` (e.g. ``EQ_5_15_RANGES``).
        samples, seed: the uniform draws of factors (module docstring).
        safety_factor: >= 1, multiplies both bounds.
        theta0, elbow: the start's base attitude (rad) and elbow (Cartesian paths).
        h_cm: the model's angular momentum (joint space only; 0 in Cartesian space).
        grid: time points on [0, t_end]; t_end: default the trajectory's t_f.
    """
    dt = positive("dt", dt)
    try:
        d = np.array(torque_bound, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"torque_bound must be 3 numbers >= 0, got {torque_bound!r}") from None
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError(f"torque_bound must be 3 finite numbers >= 0 (N m), got {torque_bound!r}")
    sf = positive("safety_factor", safety_factor)
    if sf < 1.0:
        raise ValueError(f"safety_factor must be >= 1, got {safety_factor!r}")
    if isinstance(grid, (bool, np.bool_)) or not isinstance(grid, (int, np.integer)) or grid < 3:
        raise ValueError(f"grid must be an integer >= 3, got {grid!r}")
    if gains is not None and (len(getattr(gains, "kp", ())) != 3):
        raise ValueError("gains must be ControlGains (3 axes)")
    t_end = positive("t_end", trajectory.t_f if t_end is None else t_end)
    pairs = parameter_pairs(model_params, parameter_spread=parameter_spread,
                            parameter_ranges=parameter_ranges, samples=samples, seed=seed)
    ts = np.linspace(0.0, t_end, int(grid))
    w0, Md, min_det = disturbance_series(pairs, space, trajectory, ts, theta0=theta0, elbow=elbow, h_cm=h_cm)
    # a plant whose path meets a dynamic singularity cannot run it (the Cartesian controller stops
    # there, DynamicSingularityError): it bounds nothing and is left out, counted in n_excluded
    keep = min_det >= SINGULARITY_THRESHOLD
    if not keep[0]:
        raise ValueError("the declared model's own path meets a dynamic singularity "
                         f"(|det J*| = {min_det[0]:.3g} m^2 < {SINGULARITY_THRESHOLD} m^2)")
    w0, Md = w0[:, keep], Md[:, keep]
    # worst vertex of the torque box: |w0 + M d| <= |w0| + |M| d_max (w affine in d)
    w_abs = np.abs(w0) + np.abs(Md) @ d
    dw_abs = np.abs(np.diff(w0, axis=0)) + np.abs(np.diff(Md, axis=0)) @ d
    h = ts[1] - ts[0]
    w_max_peak = w_abs.max(axis=(0, 1))
    rate_peak = dw_abs.max(axis=(0, 1)) / h
    delta_peak = rate_peak * dt
    w_peak = w_abs[0].max(axis=0) + delta_peak  # |w| on [0, dt]: its value at 0 and one step's change
    if not (np.all(np.isfinite(w_max_peak)) and np.all(np.isfinite(delta_peak))):
        raise ValueError("the disturbance is not finite along the path (a singular configuration?)")
    return DisturbanceBounds(w_bar=sf * w_peak, delta_bar=sf * delta_peak, w_max=sf * w_max_peak,
                             w_peak=w_peak, delta_peak=delta_peak, w_max_peak=w_max_peak, rate_peak=rate_peak, safety_factor=sf, dt=dt,
                             n_pairs=int(keep.sum()), n_excluded=int((~keep).sum()))
