"""The tube MPC's disturbance set on any arm model (``ArmModel``): a file robot's own w_bar, delta_bar.

The same bound as ``ffsms_drake.mpc.disturbance_set`` (read its docstring for the definitions),
with the law and the plant taken through the arm-model interface, so it holds for n joints and
m axes, planar or spatial, joint or Cartesian space, redundant arms with their null-space rule:

* w = a_cmd - x'', a_cmd the law's commanded acceleration (``FreeFloatingLaw``), x'' the plant's
  answer to the law's torque: q'' = H*^-1 (tau + d - b*) (Eq. (2-56)), x'' = q'' (joint space) or
  J* q'' + a_0 (Cartesian, Eq. (4-14)); w is affine in the joint-torque disturbance d, w = w_0 + M d
  with M = -H*^-1 or -J* H*^-1, so the worst vertex of the torque box is |w_0| + |M| d_max;
* the declared uncertainty is a spread on the links' inertia factors (each link's mass with its
  rotational inertia, Eq. (5-15)), the pairs (controller model, plant) as for the thesis's arm:
  (P, P), (P f, P), (P, P f), (P, P / f), f drawn uniformly in [1 - s, 1 + s] per link (``samples``,
  ``seed``) plus every link low, every link high, and each link alone at either end;
* the states are the ones the declared model's own loop visits along the path (the caller's
  recorded [desired, measured] at e ~ 0: a perfect PD run), NOT each plant's own path: where the
  thesis's set integrates every plant's Cartesian path, this one evaluates every pair on the
  nominal states, and the ``safety_factor`` (default 2) covers the difference as it covers the
  closed-loop state's effect (e, u != 0) and the slope between samples.

Units: w in the axis' unit per s^2, torques in N m (N for a prismatic joint).
"""

from __future__ import annotations

import math

import numpy as np

from ffsms_drake.common.checks import positive
from ffsms_drake.control.free_floating_law import _POSITION_FIRST, FreeFloatingLaw
from ffsms_drake.model.arm_model import ArmModel
from ffsms_drake.mpc.disturbance_set import DisturbanceBounds

__all__ = ["arm_disturbance_bounds", "arm_disturbance_series", "factor_pairs"]


def factor_pairs(body_names, parameter_spread: float, *, samples: int = 20, seed: int = 0) -> list:
    """The (model factors, plant factors) pairs of the module docstring, {link: factor} each (None:
    the declared values), (None, None) first."""
    s = float(parameter_spread)
    if not (math.isfinite(s) and 0.0 <= s < 1.0):
        raise ValueError(f"parameter_spread must be a fraction in [0, 1), got {parameter_spread!r}")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise ValueError(f"samples must be an integer >= 0, got {samples!r}")
    pairs = [(None, None)]
    if s == 0.0:
        return pairs
    k = len(body_names)
    lo, hi = np.full(k, 1.0 - s), np.full(k, 1.0 + s)
    rng = np.random.default_rng(int(seed))
    factors = [lo + (hi - lo) * rng.random(k) for _ in range(int(samples))] + [lo, hi]
    for i in range(k):
        for end in (lo[i], hi[i]):
            f = np.ones(k)
            f[i] = end
            factors.append(f)
    for f in factors:
        d, inv = dict(zip(body_names, map(float, f))), dict(zip(body_names, map(float, 1.0 / f)))
        pairs += [(d, None), (None, d), (None, inv)]
    return pairs


def _plant_terms(law: FreeFloatingLaw, plant: ArmModel, y, momentum):
    """(x''(tau = 0) as the affine part's offset, x'' per unit torque) of the plant at measured y:
    x'' = X0 + Xt tau, rows the law's axes."""
    L = law.layout
    q, qd = y[L.q], y[L.qdot]
    if law.space == "joint":
        H, b = plant.arm_dynamics(q, qd, momentum)
        Hinv = np.linalg.inv(H)
        return -Hinv @ b, Hinv
    H, b, J, a0 = plant.task_terms(q, qd, momentum, law.base_pose(y))
    if law.mode == "spatial":
        J, a0 = J[_POSITION_FIRST], a0[_POSITION_FIRST]
    JHinv = J @ np.linalg.inv(H)
    return a0 - JHinv @ b, JHinv


def arm_disturbance_series(law: FreeFloatingLaw, plant: ArmModel, desired, measured, momentum=None):
    """(w0 (n_t, m), M (n_t, m, n)): w = w0 + M d along the recorded states, the law on its own model
    and the plant ``plant`` (each with the factors already set), at zero joint-torque disturbance."""
    w0, Md = [], []
    for d, y in zip(np.asarray(desired, float), np.asarray(measured, float)):
        err = law.error(d, y)
        a = law.commanded_acceleration(d, err)
        tau = law.torque(d, y, err=err)
        X0, Xt = _plant_terms(law, plant, y, momentum)
        w0.append(a - (X0 + Xt @ tau))
        Md.append(-Xt)
    return np.array(w0), np.array(Md)


def arm_disturbance_bounds(law: FreeFloatingLaw, plant: ArmModel, t, desired, measured, dt, *,
                           torque_bound=None, parameter_spread: float = 0.0, samples: int = 20,
                           seed: int = 0, safety_factor: float = 2.0, momentum=None,
                           declared_factors=None) -> DisturbanceBounds:
    """w_bar, delta_bar per axis of ``law`` on any arm model (module docstring).

    Args:
        law: the controller's FreeFloatingLaw; its model is perturbed in turn and restored.
        plant: a second ArmModel of the same robot (the plants of the pairs), restored after.
        t, desired, measured: the recorded nominal states (n_t,), (n_t, 3m), (n_t, law's layout).
        dt: the MPC's sample period (s).
        torque_bound: d_max per joint (N m), n entries >= 0 (None or empty: zero).
        parameter_spread, samples, seed: the declared inertia-factor spread and its draws.
        safety_factor: >= 1, multiplies both bounds.
        momentum: the declared momentum (``ArmModel.base_velocity``).
        declared_factors: the declared model's own {link: factor} (None: the file's values), which
            the pairs' factors multiply.
    """
    dt = positive("dt", dt)
    sf = positive("safety_factor", safety_factor)
    if sf < 1.0:
        raise ValueError(f"safety_factor must be >= 1, got {safety_factor!r}")
    n = law.n
    d = np.zeros(n) if torque_bound is None or len(torque_bound) == 0 else np.asarray(torque_bound, float)
    if d.shape != (n,) or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError(f"torque_bound must be {n} finite numbers >= 0 (N m), got {torque_bound!r}")
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 3 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be at least 3 increasing times")
    base = dict(declared_factors or {})

    def scaled(f):
        if f is None:
            return base or None
        return {k: base.get(k, 1.0) * v for k, v in f.items()}

    pairs = factor_pairs(plant.body_names, parameter_spread, samples=samples, seed=seed)
    series = {}
    try:
        for fm, fp in pairs:
            key = (None if fm is None else tuple(fm.values()), None if fp is None else tuple(fp.values()))
            law.model.set_parameter_factors(scaled(fm))
            plant.set_parameter_factors(scaled(fp))
            series[key] = arm_disturbance_series(law, plant, desired, measured, momentum)
    finally:
        law.model.set_parameter_factors(base or None)
        plant.set_parameter_factors(base or None)
    w0 = np.stack([s[0] for s in series.values()], axis=1)  # (n_t, pairs, m)
    Md = np.stack([s[1] for s in series.values()], axis=1)  # (n_t, pairs, m, n)
    w_abs = np.abs(w0) + np.abs(Md) @ d
    # each step's change, as a rate: the recorded times need not be uniform
    h = np.diff(t)[:, None, None]
    rate = (np.abs(np.diff(w0, axis=0)) + np.abs(np.diff(Md, axis=0)) @ d) / h
    w_max_peak = w_abs.max(axis=(0, 1))
    rate_peak = rate.max(axis=(0, 1))
    delta_peak = rate_peak * dt
    w_peak = w_abs[0].max(axis=0) + delta_peak
    if not (np.all(np.isfinite(w_max_peak)) and np.all(np.isfinite(delta_peak))):
        raise ValueError("the disturbance is not finite along the path (a singular configuration?)")
    return DisturbanceBounds(w_bar=sf * w_peak, delta_bar=sf * delta_peak, w_max=sf * w_max_peak,
                             w_peak=w_peak, delta_peak=delta_peak, w_max_peak=w_max_peak, rate_peak=rate_peak,
                             safety_factor=sf, dt=dt, n_pairs=len(series), n_excluded=0)
