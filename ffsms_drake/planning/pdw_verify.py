"""The check of a solved path: the independent integration of theta0 and the resampling.

``_attempt`` solves once from a guess (``pdw_problem._solve_once``) and checks the path on a
uniform resampling at ``RESAMPLE_DT`` against the limits, the singularity margin (raising it
and re-solving twice when the path dips between the constraint points) and the target pose,
with theta0 of Eq. (2-28) integrated along the spline by solve_ivp (``_integrate_theta0``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ffsms_drake.planning.pdw_path import PlannedPath, PlanningInfeasible
from ffsms_drake.planning.pdw_problem import _TIGHTEN, _solve_once, _violations
from ffsms_drake.planning.pdw_spline import _evaluate_pieces, _smoothness_quadratic

RESAMPLE_DT = 1.0 / 256.0  # s, the verification grid
POSE_TOL = 1e-8  # m, rad: the final pose against the independent integration
_STUCK_VIOLATION = 1e-7  # SNOPT's "cannot be improved" is taken within this violation (then checked)


def _integrate_theta0(kin, coef, h, t_final, theta0, h_cm, t_grid):
    """theta0 on t_grid: Eq. (2-28) along the spline by solve_ivp (DOP853), restarted at each knot."""
    S = coef.shape[0]
    out = np.empty(len(t_grid))
    th = theta0

    def rhs(t, y):
        q, v, _ = _evaluate_pieces(coef, h, t_final, [t])
        return [kin.check_base_rate(q[0], v[0], h_cm)]

    for k in range(S):
        t0, t1 = k * h, (k + 1) * h if k < S - 1 else t_final
        sel = (t_grid >= t0) & (t_grid < t1)
        sol = solve_ivp(rhs, (t0, t1), [th], method="DOP853", rtol=1e-13, atol=1e-15,
                        t_eval=np.concatenate([t_grid[sel], [t1]]))
        if not sol.success:
            raise PlanningInfeasible(f"the check integration of theta0 failed on knot interval {k}: {sol.message}")
        out[sel] = sol.y[0, :-1]
        th = sol.y[0, -1]
    out[t_grid >= t_final] = th
    return out, th


def _attempt(kin, spline, quad, target, theta0, h_cm, limits, cost, theta0_target, sign, x0,
             solver_name, solver_obj):
    """One solve from x0 and the check of its path on the resampling: a PlannedPath or the reason."""
    margin = limits.margin
    t_final = spline.T
    internal = margin * (1 + _TIGHTEN)
    for _ in range(3):
        prog, result, xs, bindings = _solve_once(kin, spline, target, theta0, h_cm, limits, cost,
                                                   theta0_target, sign, internal, x0, solver_name, solver_obj,
                                                   quad)
        status = str(result.get_solution_result()).split(".")[-1]
        if not result.is_success():
            name, viol = _violations(prog, result, bindings)
            if not (solver_name == "snopt" and result.get_solver_details().info == 41 and viol <= _STUCK_VIOLATION):
                return f"{solver_name} returned {status}, the most violated constraint the {name} (by {viol:.3g})"
            # SNOPT 41, "current point cannot be improved": at a minimum up to rounding, every
            # constraint met to _STUCK_VIOLATION; the path is then checked like any other
            status = "SNOPT 41: current point cannot be improved"
        coef = spline.monomials(xs)
        n = int(math.ceil(t_final / RESAMPLE_DT - 1e-9))
        t_grid = np.linspace(0.0, t_final, n + 1)
        qg, vg, ag = _evaluate_pieces(coef, spline.h, t_final, t_grid)
        dets = np.array([kin.check_measure(qi) for qi in qg])
        worst = float((sign * dets).min())
        if worst >= margin:
            break
        # between the constraint points: raise the imposed margin by twice the shortfall, re-solve
        internal += 2 * (margin - worst)
        x0 = xs
    else:
        return (f"{solver_name}'s path dips to det J* = {sign * worst:.4g} m^2 between its constraint points, "
                f"inside the margin, after raising it twice")
    vmax, amax = float(np.abs(vg).max()), float(np.abs(ag).max())
    if vmax > limits.qdot_max * (1 + 1e-9) or amax > limits.qddot_max * (1 + 1e-9):
        return (f"{solver_name}'s path breaks a limit on the resampling: max |q'| = {vmax:.6g} rad/s, "
                f"max |q''| = {amax:.6g} rad/s^2")
    if quad.spatial:
        return _check_spatial(kin, spline, quad, coef, target, theta0, cost, theta0_target, solver_name, status,
                              result, xs, t_grid, qg, vg, ag, dets, limits)
    th_grid, th_T = _integrate_theta0(kin, coef, spline.h, t_final, theta0, h_cm, t_grid)
    pose = kin.check_pose(qg[-1], th_T)
    err = pose - target
    if np.abs(err).max() > POSE_TOL:
        return (f"{solver_name}'s path misses the target pose by {np.abs(err).max():.3g} (m or rad) against "
                f"the independent integration of theta0")
    if cost == "base-return" and abs(th_T - theta0_target) > POSE_TOL:
        return f"{solver_name}'s path arrives with theta0 {th_T - theta0_target:.3g} rad off the requested one"
    H, g, c = _smoothness_quadratic(spline)
    return PlannedPath(
        t=t_grid, q=qg, qdot=vg, qddot=ag, theta0=th_grid, t_final=t_final, cost=cost,
        objective=float(result.get_optimal_cost()), min_abs_det_J_star=float(np.abs(dets).min()),
        final_pose=pose, final_pose_error=err, base_excursion=float(np.abs(th_grid - theta0).max()),
        solver=solver_name, solver_status=status, solve_time_s=float("nan"), coefficients=coef,
        smoothness=float(xs @ H @ xs + g @ xs + c), quadrature_error=float(quad.final_theta0(xs)[0] - th_T),
        theta0_target=theta0_target, limits=limits, singularity_measure=dets)


def _integrate_rotation(kin, coef, h, t_final, R0, t_grid):
    """R0 on t_grid (K, 3, 3): R0' = R0 [w_b]x along the spline by solve_ivp (DOP853), restarted at
    each knot, w_b from ``FreeFloatingModel.base_velocity`` (the independent check of the Magnus
    expansion ``pdw_attitude`` plans with)."""
    from ffsms_drake.planning.pdw_model import skew

    S = coef.shape[0]
    out = np.empty((len(t_grid), 3, 3))
    R = np.asarray(R0, float)

    def rhs(t, y):
        q, v, _ = _evaluate_pieces(coef, h, t_final, [t])
        return (y.reshape(3, 3) @ skew(kin.check_base_rate(q[0], v[0]))).ravel()

    for k in range(S):
        t0, t1 = k * h, (k + 1) * h if k < S - 1 else t_final
        sel = (t_grid >= t0) & (t_grid < t1)
        sol = solve_ivp(rhs, (t0, t1), R.ravel(), method="DOP853", rtol=1e-13, atol=1e-15,
                        t_eval=np.concatenate([t_grid[sel], [t1]]))
        if not sol.success:
            raise PlanningInfeasible(f"the check integration of the base attitude failed on knot interval {k}: "
                                     f"{sol.message}")
        out[sel] = sol.y[:, :-1].T.reshape(-1, 3, 3)
        R = sol.y[:, -1].reshape(3, 3)
    out[t_grid >= t_final] = R
    return out, R


def _check_spatial(kin, spline, quad, coef, target, R0, cost, R_target, solver_name, status, result, xs, t_grid,
                   qg, vg, ag, dets, limits):
    """The spatial end of ``_attempt``: the pose and base attitude against the independent integration."""
    from ffsms_drake.planning.pdw_attitude import so3_log

    R_grid, R_T = _integrate_rotation(kin, coef, spline.h, spline.T, R0, t_grid)
    X = kin.check_pose(qg[-1], R_T)
    R_t = target.rotation().matrix()
    err = np.concatenate([X.translation() - target.translation(), so3_log(R_t.T @ X.rotation().matrix())])
    if np.abs(err).max() > POSE_TOL:
        return (f"{solver_name}'s path misses the target pose by {np.abs(err).max():.3g} (m or rad) against "
                f"the independent integration of the base attitude")
    off = np.linalg.norm(so3_log(np.asarray(R_target).T @ R_T)) if cost == "base-return" else 0.0
    if off > POSE_TOL:
        return f"{solver_name}'s path arrives with the base {off:.3g} rad off the requested attitude"
    angles = np.array([np.linalg.norm(so3_log(R0.T @ R)) for R in R_grid])
    H, g, c = _smoothness_quadratic(spline)
    RT_plan, _ = quad.final_rotation(xs)
    return PlannedPath(
        t=t_grid, q=qg, qdot=vg, qddot=ag, theta0=angles, t_final=spline.T, cost=cost,
        objective=float(result.get_optimal_cost()), min_abs_det_J_star=float(np.abs(dets).min()),
        final_pose=np.concatenate([X.translation(), so3_log(X.rotation().matrix())]), final_pose_error=err,
        base_excursion=float(angles.max()), solver=solver_name, solver_status=status, solve_time_s=float("nan"),
        coefficients=coef, smoothness=float(xs @ H @ xs + g @ xs + c),
        quadrature_error=float(np.linalg.norm(so3_log(R_T.T @ RT_plan))), theta0_target=None, limits=limits,
        singularity_measure=dets, base_rotation=R_grid)
