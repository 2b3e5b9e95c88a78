"""Joint paths through the path-dependent workspace that keep clear of dynamic singularities.

``plan_pdw_path`` finds joint trajectories q(t) on [0, T] from a start state (theta0(0), q0) at
rest to a target end-effector pose (x_E, y_E, theta_E) from the system CM, at rest, such that

* the base attitude follows Eq. (2-28), theta0' = (h_CM - 0Dq q') / 0D, along the path, and the
  final pose of Eq. (2-9) at (q(T), theta0(T)) equals the target;
* sign(det J*(q0)) det J*(q(t)) >= margin_factor * singularity_threshold on the whole path
  (det J* of Eq. (2-38) is continuous, so it keeps the start's sign; the controllers refuse at
  ``singularity_threshold``), and |q_i'| <= qdot_max, |q_i''| <= qddot_max;
* one of ``COSTS`` is minimal:

  - ``"smooth"``: the integral of |q''|^2 over [0, T];
  - ``"base"``: the base attitude excursion max_t |theta0(t) - theta0(0)| (an epigraph variable
    bounding theta0 at every knot and mid-knot), plus 1e-3 times the smoothness integral,
    which picks one path among the many with the same maximum;
  - ``"base-return"``: arrive with theta0(T) = theta0_target (default theta0(0)), imposed as an
    equality constraint (to the same tolerance as the pose), and among those paths the
    smoothest one. With the pose and theta0(T) both fixed, q(T) is the inverse kinematics of
    the target at theta0_target, and the path has to turn the base by exactly the net angle
    that leaves it there (a closed-loop, non-holonomic manoeuvre).

Representation. q(t) is a clamped uniform quintic B-spline with ``segments`` knot intervals
(C4 at the interior knots; ``segments + 5`` control points per joint). The first three control
points equal q0 and the last three q(T), which gives q(0) = q0 and zero joint rate and
acceleration at both ends exactly; the decision variables are the ``segments - 1`` interior
control points and q(T) (3 ``segments`` numbers), so q, q', q'' at any time are linear in them.
The derivatives of a B-spline are B-splines whose control points are differences of its own,
and a B-spline lies in the convex hull of its control points: the rate and acceleration limits
are imposed as linear bounds on those derivative control points, which bounds q' and q'' on the
whole of [0, T], not at samples (slightly conservatively). The smoothness integral is an exact
quadratic form (4 Gauss nodes per interval on the cubic q''). (A C2 quintic Hermite spline on
free knot values (q, q', q'') was tried first: with 3.5 times as many variables SNOPT's
quasi-Newton iterations had not converged on S6 after 1000 major iterations (18 s).)

Base attitude. theta0 is cyclic: its rate depends on (q, q') only, so along a given spline
theta0(t) = theta0(0) + int_0^t (h_CM - 0Dq q') / 0D dt is a quadrature, not an ODE to step.
The planner computes it by Gauss-Legendre quadrature, two panels per knot interval and
``QUAD_NODES`` = 6 nodes per panel (exact for polynomials of degree 11; the integrand is
analytic on each interval, so the error falls geometrically with the nodes). The final-pose and
the base-return constraints use theta0(T) from this quadrature; the excursion bound uses it at
the panel ends (the knots and mid-knots). Measured on the three S6 paths against adaptive
Gauss-Kronrod (``scipy.integrate.quad``, per interval, to 1e-14): 3 nodes per panel are off by
up to 1e-9 rad, 4 by 3e-10, 6 by 1.4e-15. The returned ``theta0`` is the independent check:
Eq. (2-28) integrated along the spline by scipy's ``solve_ivp`` (DOP853, rtol 1e-13, atol 1e-15,
restarted at each knot, where the fifth derivative of q jumps), with
``ffsms_drake.model.kinematics``; it agrees with the planner's theta0(T) to 7e-13 rad on S6
(``PlannedPath.quadrature_error``, the integrator's own tolerance), and the final pose from it
meets the target to 1.3e-11 (m, rad; the solvers' feasibility tolerance), far inside the 1e-8
the path is checked against.

Gradients. The constraints are Python functions that MathematicalProgram evaluates on
AutoDiffXd; each one computes its value and its exact Jacobian with respect to the control
points in closed form (``ffsms_drake.model.thesis_arm`` on arrays of one entry per node:
theta0' of Eq. (2-28), det J* = j* / 0D of Eq. (2-38) and Eq. (2-39), the pose of Eq. (2-9),
and their closed-form q-derivatives) and chains it into the AutoDiffXd gradient it was given.
No finite differences; the tests check the closed-form derivatives against AutoDiffXd through
the same closed forms. |det J*| >= margin is imposed at ``DET_POINTS`` = 4 points per interval.

Solver. Both solvers pydrake ships solve S6 to the same optimum; SNOPT (SQP) is the faster:
median whole-planning times for S6 (benchmarks/bench_planner.py, 3 repeats) SNOPT 0.22 / 0.50 /
0.21 s, IPOPT 0.36 / 1.15 / 0.33 s for smooth / base / base-return. ``solver="auto"`` takes
SNOPT and, if it finds no path, IPOPT from the best guess (on 30 random targets from S1's start
at 16 intervals, SNOPT alone had missed 2 of the 90 plans IPOPT found); without SNOPT, IPOPT.
The program's variables are the control points in the coordinates that make the smoothness
Hessian the identity (x = x0 + L^-T y, L L^T its Cholesky factorization), which conditions both
solvers' quasi-Newton Hessians (on S6's smooth cost it took IPOPT from 2.8 s to 0.36 s, and
SNOPT at 32 intervals from 15 s to 0.6 s). Constraint feasibility 1e-10 (SNOPT) and 1e-12
(IPOPT), optimality 1e-7 / 1e-8 (``SNOPT_OPTIONS``, ``IPOPT_OPTIONS``). SNOPT's exit 41
("current point cannot be improved"), which it gives on the "base" cost's many simultaneously
active excursion bounds at 24 and more intervals, is taken as a solution when every constraint
holds to 1e-7 (the path is then verified like any other; ``solver_status`` says so). More
intervals cost time: at 32, S6's "base" plan takes about 40 s. The initial guess is a
joint-space quintic from q0 to the inverse kinematics of the target at a base attitude th: th
is the fixed point theta0(T) = th of that family if it has one (a scan over a turn refined by
Brent's method), else the th that comes closest. Both elbow branches are tried, the one whose
final det J* has the start's sign first.

Any robot. The same spline, program and check plan a robot from a file (a FreeFloatingModel,
n joints, planar or spatial) on another kinematics back-end, ``pdw_model.ModelKinematics``: the
base rate, the singularity measure of the arm-model interface (the product of J*'s singular
values, sqrt(det(J* J*^T)) for a redundant arm; it has no sign, so the margin bounds it alone)
and the pose, with exact q-gradients from the plant on AutoDiffXd (0.4 ms a point on spatial7).
Its initial guess is a joint quintic to the configuration nearest q0 at the target
(``pdw_model.model_guess``: a small MathematicalProgram, as a file has no closed-form inverse
kinematics). Planar targets are (x_E, y_E, theta_E); a spatial target is a RigidTransform, the
start attitude a rotation, and the base attitude is integrated by the Magnus expansion on the
panels (``pdw_attitude``, 6 panels of 3 nodes per interval, at zero momentum), the final pose
constraint being [p_E - p_target; log(R_target^T R_E)] = 0; "base" bounds each component of the
base's rotation vector from its start, "base-return" returns it to the start attitude (or
``theta0_target``, a rotation). The refusals before a solve are the start within the margin;
the reach and time checks below are the thesis arm's (Eq. (2-45)). Measured (this module's
defaults, 16 intervals unless said): planar4_s6's target, smooth / base / base-return in
4.6 / 13.9 / 9.6 s (SNOPT), the base turned by 7.3 / 0.59 / 7.5 deg (base-return ends at
theta0(T) = theta0(0)); spatial7_cartesian's end pose at 8 intervals, 1.6 / 14.5 / 19.6 s,
base turned by 3.7 / 0.19 / 4.2 deg.

Refusals (``PlanningInfeasible``, one line with the reason), before any solve: the start
within the singularity margin; the target outside the reach (the link-3 barycenter radius
R = |r_E - d e_3| of Eq. (2-45) lies outside the annulus the arm reaches, for every theta0); no
configuration at the target's radius keeps the margin with the start's sign; T too short (in
time T a rest-to-rest motion under the limits moves a joint by at most Delta(T), and no
(q1, q2) within Delta(T) of the start reaches the target's radius). After the solve: the solver
failed (its status and the most violated constraint); or the path, checked on a uniform
resampling at 1/256 s against the independent integration, misses a limit, the margin or the
pose (the margin is retried twice with the constraint raised by twice the shortfall, as it is
imposed at ``DET_POINTS`` points per interval only). No path is returned unless it passed.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ffsms_drake.model.kinematics import end_effector_pose
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.planning.path_check import InfeasiblePathError, predict_cartesian_path
from ffsms_drake.planning.pdw_checks import (
    _finite,
    _precheck,
    _vector,
    _vector3,
    max_joint_travel,
    target_radius,
)
from ffsms_drake.planning.pdw_path import PlanLimits, PlannedPath, PlanningInfeasible
from ffsms_drake.planning.pdw_problem import (
    BASE_REGULARIZATION,
    DET_POINTS,
    IPOPT_OPTIONS,
    QUAD_NODES,
    SNOPT_OPTIONS,
    _joint_quintic_guess,
    _Kinematics,
    _Problem,
    _solver_instance,
)
from ffsms_drake.planning.pdw_spline import DEGREE, _Spline
from ffsms_drake.planning.pdw_verify import POSE_TOL, RESAMPLE_DT, _attempt
from ffsms_drake.planning.quintic import QuinticTrajectory

# The public names of the planner, importable from here as before the split into modules.
__all__ = [
    "BASE_REGULARIZATION", "COSTS", "DEGREE", "DET_POINTS", "IPOPT_OPTIONS", "POSE_TOL", "QUAD_NODES",
    "RESAMPLE_DT", "S6_START_POSE", "S6_TARGET", "S6_T_FINAL", "SNOPT_OPTIONS", "SOLVERS", "PlanLimits",
    "PlannedPath", "PlanningInfeasible", "max_joint_travel", "plan_pdw_path", "straight_path_is_singular",
    "target_radius",
]

COSTS = ("smooth", "base", "base-return")
SOLVERS = ("auto", "snopt", "ipopt")

# S6: S1's start (Table 5-2: (0.2675 m, 1.9220 m, 195 deg), theta0 = 0, IK elbow +1, so
# q0 = (45, 110, 40) deg) to (-2.2 m, 2.0 m, 170 deg) in 6 s, h_CM = 0. The lead measured that the
# straight quintic Cartesian path to it is refused by path_check; checked here
# (straight_path_is_singular): the perfect-tracking joints stretch the arm and |det J*| falls
# below 0.1 m^2 at t = 4.83 s, at q = (167.3, 3.5, 35.0) deg, with the base turned to -34.4 deg.
# The target's link-3 barycenter radius 2.570 m lies in the outer PDW annulus [2.457, 4.857] m;
# its inverse kinematics exists only for a final base attitude above about -17.3 deg (elbow +1:
# det J* = 0.20 m^2 at -17 deg, 0.69 at -10 deg, > 1 from 0 to 60 deg), and a joint-space
# quintic to it turns the base to about -33 deg. plan_pdw_path finds a path for all three costs,
# with min |det J*| = 0.219 / 0.201 / 1.067 m^2 (margin 0.2 = 2 x 0.1) and base excursions of
# 25.5 / 3.2 / 19.4 deg (smooth / base / base-return; tests/systems/test_pdw_planner.py).
S6_TARGET = (-2.2, 2.0, math.radians(170.0))
S6_T_FINAL = 6.0
S6_START_POSE = (0.2675, 1.9220, math.radians(195.0))


def _kinematics(model, h_cm):
    """(kinematics back-end, FFSMSParameters or None) of the model the planner was given."""
    from ffsms_drake.model.free_floating import FreeFloatingModel
    from ffsms_drake.model.thesis_arm_model import ThesisArmModel

    if isinstance(model, ThesisArmModel):
        model = model.params
    if isinstance(model, FFSMSParameters):
        return _Kinematics(model), model
    if isinstance(model, FreeFloatingModel):
        from ffsms_drake.planning.pdw_model import ModelKinematics

        if model.mode == "spatial" and h_cm:
            raise ValueError("a spatial robot is planned at zero momentum (its base rate then depends on q, q' "
                             f"alone), got h_cm = {h_cm!r}")
        return ModelKinematics(model, h_cm if model.mode == "planar" else None), None
    raise ValueError(f"model must be FFSMSParameters, a ThesisArmModel or a FreeFloatingModel, "
                     f"got {type(model).__name__}")


def _rotation(name, R):
    """A base attitude in spatial mode: a RotationMatrix or a 3 x 3 rotation, as an array."""
    from pydrake.math import RotationMatrix

    if isinstance(R, RotationMatrix):
        return R.matrix()
    a = np.asarray(R, dtype=float) if not isinstance(R, (str, bytes)) else None
    if a is None or a.shape != (3, 3) or not np.all(np.isfinite(a)) or np.abs(a @ a.T - np.eye(3)).max() > 1e-9:
        raise ValueError(f"{name} must be a rotation (RotationMatrix or 3 x 3) in spatial mode, got {R!r}")
    return a


def _transform(name, X):
    from pydrake.math import RigidTransform

    if not isinstance(X, RigidTransform):
        raise ValueError(f"{name} must be a RigidTransform (the end-effector pose) in spatial mode, got {X!r}")
    return X


def _start_margin(kin, q0, margin):
    """A file robot's refusal before any solve: the start within the margin (its measure has no sign)."""
    m0 = float(kin.det(np.asarray(q0, float)[None])[0][0])
    if m0 < margin:
        raise PlanningInfeasible(
            f"the start configuration q0 = ({', '.join(f'{v:.2f}' for v in np.degrees(q0))}) deg has a "
            f"singularity measure {m0:.4g}, below the margin {margin:.4g}")
    return 1.0


def plan_pdw_path(model, q0, theta0, target, t_final, *, cost="smooth",
                  limits: PlanLimits = PlanLimits(), h_cm=0.0, theta0_target=None, segments=16,
                  solver="auto") -> PlannedPath:
    """Plan q(t) from (theta0, q0) at rest to ``target`` at rest in ``t_final``; see the module.

    Args:
        model: the controller's model: the thesis arm's parameters (FFSMSParameters, or a
            ThesisArmModel: its closed forms) or a FreeFloatingModel (any file, planar; the
            exact gradients of ``pdw_model.ModelKinematics``).
        q0: start joint angles, rad (n).
        theta0: start base attitude, rad.
        target: (x_E m, y_E m, theta_E rad) from the system CM; theta_E keeps its winding.
        t_final: duration, s.
        cost: one of ``COSTS``.
        limits: a ``PlanLimits``.
        h_cm: angular momentum about the system CM, kg m^2/s.
        theta0_target: final base attitude for "base-return", rad (default theta0).
        segments: knot intervals of the B-spline (>= 2).
        solver: "auto" (SNOPT, then IPOPT if SNOPT finds no path; IPOPT alone where SNOPT is
            not available), "snopt" or "ipopt" (that one only).

    Raises:
        ValueError: a bad argument, named.
        PlanningInfeasible: no path within the limits (the reason in one line).
    """
    t_start = time.perf_counter()
    h_cm = _finite("h_cm", h_cm)
    kin, params = _kinematics(model, h_cm)
    n = 3 if params is not None else kin.n
    spatial = params is None and kin.mode == "spatial"
    q0 = _vector("q0", q0, n)
    if spatial:
        theta0, target = _rotation("theta0", theta0), _transform("target", target)
    else:
        theta0, target = _finite("theta0", theta0), _vector3("target", target)
    t_final = _finite("t_final", t_final)
    if t_final <= 0:
        raise ValueError(f"t_final must be > 0, got {t_final!r}")
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {COSTS}, got {cost!r}")
    if not isinstance(limits, PlanLimits):
        raise ValueError(f"limits must be PlanLimits, got {type(limits).__name__}")
    if theta0_target is not None:
        if cost != "base-return":
            raise ValueError(f"theta0_target applies to cost='base-return' only, got cost={cost!r}")
        theta0_target = (_rotation if spatial else _finite)("theta0_target", theta0_target)
    elif cost == "base-return":
        theta0_target = theta0
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 2:
        raise ValueError(f"segments must be an integer >= 2, got {segments!r}")
    segments = int(segments)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    solver_name, solver_obj = _solver_instance(solver)

    margin = limits.margin
    if params is not None:
        sign, _ = _precheck(params, kin, q0, theta0, target, t_final, limits)
    else:
        sign = _start_margin(kin, q0, margin)
    spline = _Spline(q0, t_final, segments)
    if spatial:
        from ffsms_drake.planning.pdw_attitude import _SpatialProblem

        quad = _SpatialProblem(kin, spline, theta0)
    else:
        quad = _Problem(kin, spline, theta0, h_cm)

    # initial guesses: the elbow branch(es) whose final det J* has the start's sign first
    guesses = []
    if params is not None:
        for elbow in (1, -1):
            xg = _joint_quintic_guess(params, q0, theta0, target, t_final, elbow, spline, quad)
            if xg is not None:
                d_end = float(kin.det(xg[None, -3:])[0][0]) * sign
                guesses.append((-d_end, elbow, xg))
    else:
        from ffsms_drake.planning.pdw_model import model_guess

        xg = model_guess(kin, q0, theta0, target, spline, quad, margin * (1 + 1e-3), solver_obj)
        if xg is not None:
            guesses.append((0.0, 0, xg))
    if not guesses:  # the target is not reachable at the guess's own attitude: start at rest
        guesses.append((0.0, 0, np.tile(q0, segments)))
    guesses.sort(key=lambda g: g[0])

    attempts = [(solver_name, solver_obj, x0) for _, _, x0 in guesses]
    if solver == "auto" and solver_name == "snopt":  # IPOPT as the fallback from the best guess
        attempts.append(("ipopt", _solver_instance("ipopt")[1], guesses[0][2]))
    failures = []
    for name, solver_obj, x0 in attempts:
        out = _attempt(kin, spline, quad, target, theta0, h_cm, limits, cost, theta0_target, sign,
                       x0, name, solver_obj)
        if isinstance(out, str):
            failures.append(out)
            continue
        return dataclasses.replace(out, solve_time_s=time.perf_counter() - t_start)
    others = "".join(f"; then {f}" for f in dict.fromkeys(failures[1:]) if f != failures[0])
    what = "|det J*|" if params is not None else "the singularity measure"
    raise PlanningInfeasible(
        f"no path found within the limits (t_final = {t_final:g} s, qdot_max {limits.qdot_max:g} rad/s, "
        f"qddot_max {limits.qddot_max:g} rad/s^2, {what} >= {margin:g}): {failures[0]}{others}")


def straight_path_is_singular(params: FFSMSParameters, q0, theta0, target, t_final, threshold=0.1, *,
                              h_cm=0.0, start_pose=None) -> bool:
    """Whether the straight rest-to-rest quintic Cartesian path to ``target`` meets |det J*| < threshold.

    The path starts at the pose of (q0, theta0) (or ``start_pose``) and is checked by
    ``path_check.predict_cartesian_path``: the perfect-tracking joint motion integrated with
    the base attitude of Eq. (2-28).
    """
    q0 = _vector3("q0", q0)
    start = end_effector_pose(params, q0, theta0) if start_pose is None else _vector3("start_pose", start_pose)
    tr = QuinticTrajectory.from_boundary(t_final, start, _vector3("target", target))
    try:
        predict_cartesian_path(params, tr, q0, theta0, t_final, threshold=threshold, h_cm=h_cm)
    except InfeasiblePathError:
        return True
    return False
