"""The planner's checks before any solve: its arguments, the reach, the margin and the time.

``_precheck`` raises ``PlanningInfeasible`` (one line with the reason) for a start within the
singularity margin, a target outside the reach (the link-3 barycenter radius R of Eq. (2-45)),
a target radius where no configuration keeps the margin with the start's sign, and a T too
short for the limits to reach the target's radius.
"""

from __future__ import annotations

import math

import numpy as np

from ffsms_drake.model.barycentric import abcd
from ffsms_drake.model.kinematics import det_generalized_jacobian
from ffsms_drake.model.workspace import barycenter_radius, workspace
from ffsms_drake.planning.pdw_path import PlanLimits, PlanningInfeasible


def _vector(name, v, n):
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a


def _vector3(name, v):
    return _vector(name, v, 3)


def _finite(name, v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {v!r}") from None
    if isinstance(v, bool) or not math.isfinite(f):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    return f


def target_radius(params, target) -> float:
    """R of Eq. (2-45) the target asks for: |r_E - d e_3|, the link-3 barycenter from the CM, m."""
    d = abcd(params)[3]
    x, y, th = target
    return float(math.hypot(x - d * math.cos(th), y - d * math.sin(th)))


def max_joint_travel(t_final, limits: PlanLimits) -> float:
    """The largest rest-to-rest joint motion in t_final under the rate and acceleration limits, rad."""
    v, a = limits.qdot_max, limits.qddot_max
    if t_final <= 2 * v / a:
        return a * t_final**2 / 4
    return v * (t_final - v / a)


def _q2_at_radius(params, q1, R):
    """The (two) q2 with R(q1, q2) = R for each q1 (NaN where none), Eq. (2-45) solved for q2."""
    a, b, c, _ = abcd(params)
    # R^2 - a^2 - b^2 - c^2 - 2ab cos q1 = 2c [(a cos q1 + b) cos q2 - a sin q1 sin q2]
    P, Qs = 2 * c * (a * np.cos(q1) + b), 2 * c * a * np.sin(q1)
    K = R**2 - a**2 - b**2 - c**2 - 2 * a * b * np.cos(q1)
    rho, phi = np.hypot(P, Qs), np.arctan2(-Qs, P)  # K = rho cos(q2 - phi)
    with np.errstate(invalid="ignore"):
        u = np.where(np.abs(K) <= rho, np.arccos(np.clip(K / np.where(rho > 0, rho, 1.0), -1, 1)), np.nan)
    return phi + u, phi - u


def _precheck(params, kin, q0, theta0, target, t_final, limits):
    margin = limits.margin
    det0 = float(det_generalized_jacobian(params, q0))
    if abs(det0) < margin:
        raise PlanningInfeasible(
            f"the start configuration q0 = ({', '.join(f'{v:.2f}' for v in np.degrees(q0))}) deg has "
            f"|det J*| = {abs(det0):.4g} m^2, below the margin {margin:.4g} m^2")
    R = target_radius(params, target)
    ws = workspace(params)
    lo, hi = ws.reach
    if not (lo <= R <= hi):
        raise PlanningInfeasible(
            f"target ({target[0]:.4g} m, {target[1]:.4g} m, {math.degrees(target[2]):.4g} deg) is outside "
            f"the reach: its link-3 barycenter radius R = {R:.4g} m is not in [{lo:.4g}, {hi:.4g}] m")
    sign = math.copysign(1.0, det0)
    q1 = np.linspace(-np.pi, np.pi, 721)
    q3 = np.linspace(-np.pi, np.pi, 37)
    best = -np.inf
    for q2 in _q2_at_radius(params, q1, R):
        ok = np.isfinite(q2)
        if ok.any():
            Q = np.stack(np.broadcast_arrays(q1[ok][:, None], q2[ok][:, None], q3[None, :]), -1).reshape(-1, 3)
            best = max(best, float((sign * kin.det(Q)[0]).max()))
    if best < margin:
        raise PlanningInfeasible(
            f"no configuration at the target's link-3 barycenter radius R = {R:.4g} m keeps "
            f"{'+' if sign > 0 else '-'}det J* >= {margin:.4g} m^2 (the start's sign; best {best:.4g} m^2): "
            f"the target lies in the singular band of the PDW")
    travel = max_joint_travel(t_final, limits)
    g = np.linspace(-travel, travel, 201)
    Rbox = barycenter_radius(params, q0[0] + g[:, None], q0[1] + g[None, :])
    if not (Rbox.min() <= R <= Rbox.max()):
        raise PlanningInfeasible(
            f"t_final = {t_final:.4g} s is too short for the limits (qdot_max {limits.qdot_max:g} rad/s, "
            f"qddot_max {limits.qddot_max:g} rad/s^2): a joint moves at most {travel:.4g} rad in that time, "
            f"and no (q1, q2) that close to the start reaches the target's radius R = {R:.4g} m "
            f"(only [{Rbox.min():.4g}, {Rbox.max():.4g}] m)")
    return sign, R
