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
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.barycentric import abcd
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    base_rate,
    det_generalized_jacobian,
    end_effector_pose,
    inverse_kinematics,
)
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.workspace import barycenter_radius, workspace
from ffsms_drake.planning.path_check import InfeasiblePathError, predict_cartesian_path
from ffsms_drake.planning.quintic import QuinticTrajectory

COSTS = ("smooth", "base", "base-return")
SOLVERS = ("auto", "snopt", "ipopt")
QUAD_NODES = 6  # Gauss-Legendre nodes per panel, two panels per knot interval
RESAMPLE_DT = 1.0 / 256.0  # s, the verification grid
POSE_TOL = 1e-8  # m, rad: the final pose against the independent integration
BASE_REGULARIZATION = 1e-3  # weight of the smoothness integral under the "base" cost
DET_POINTS = 4  # |det J*| constraint points per interval (then checked on the resampling)
_TIGHTEN = 1e-7  # the limits are imposed this much (relative) tighter than checked
_STUCK_VIOLATION = 1e-7  # SNOPT's "cannot be improved" is taken within this violation (then checked)
SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-10, "Major optimality tolerance": 1e-7,
                 "Major iterations limit": 1000}
IPOPT_OPTIONS = {"tol": 1e-8, "constr_viol_tol": 1e-12, "bound_relax_factor": 0.0, "print_level": 0,
                 "max_iter": 500}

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


class PlanningInfeasible(ValueError):
    """No path within the limits: the message (one line) gives the reason."""


@dataclasses.dataclass(frozen=True)
class PlanLimits:
    """Limits a planned path keeps.

    Attributes:
        qdot_max: joint-rate limit, rad/s, every joint.
        qddot_max: joint-acceleration limit, rad/s^2.
        singularity_threshold: m^2, the |det J*| at which the controllers refuse.
        margin_factor: the path keeps |det J*| >= margin_factor * singularity_threshold.
    """

    qdot_max: float = 1.0
    qddot_max: float = 2.0
    singularity_threshold: float = 0.1
    margin_factor: float = 2.0

    def __post_init__(self):
        for name in ("qdot_max", "qddot_max", "singularity_threshold", "margin_factor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"PlanLimits.{name} must be a positive finite number, got {v!r}")
            object.__setattr__(self, name, float(v))

    @property
    def margin(self) -> float:
        """The |det J*| the path keeps, m^2."""
        return self.margin_factor * self.singularity_threshold


# ---------------------------------------------------------------------------
# The arm's closed forms at many points, with their q-derivatives
# ---------------------------------------------------------------------------


class _Kinematics:
    """theta0', det J* and the pose with their closed-form derivatives, for one parameter set:
    ``thesis_arm`` on arrays of one entry per point (Q, V: (N, 3))."""

    def __init__(self, params):
        self.params = params
        self.coef = arm.coefficients(params)

    def base_rate(self, Q, V, h_cm):
        """theta0' of Eq. (2-28) at (Q, V) (N, 3), with d/dq and d/dq' (N, 3)."""
        V = V.T
        c = arm.evaluate(self.coef, *Q.T, *V, h_cm)
        dq, dv = arm.base_rate_gradient(c, V)
        return c.th0d, np.column_stack(dq), np.column_stack(dv)

    def det(self, Q):
        """det J* (N,) of Eq. (2-38) and d/dq (N, 3)."""
        c = arm.evaluate(self.coef, *Q.T, 0.0, 0.0, 0.0, 0.0)
        return arm.det_J_star(self.coef, c), np.column_stack(arm.det_J_star_gradient(self.coef, c))

    def pose(self, q, theta0):
        """Pose (3,) of Eq. (2-9) and its Jacobians d/dq (3, 3), d/dtheta0 (3,)."""
        q = np.asarray(q, float).tolist()
        theta0 = float(theta0)
        c = arm.evaluate(self.coef, *q, 0.0, 0.0, 0.0, 0.0)
        dq, dth = arm.end_effector_pose_gradient(self.coef, c, theta0)
        return np.array(arm.end_effector_pose(self.coef, c, theta0, q)), np.array(dq), np.array(dth)


# ---------------------------------------------------------------------------
# The spline: a clamped uniform quintic B-spline
# ---------------------------------------------------------------------------

DEGREE = 5


class _Spline:
    """Affine maps from the free control points x to q, q', q'' anywhere on [0, T].

    q(t) = sum_i N_i(t) C_i, the N_i the degree-5 B-spline basis on the clamped knots
    (0 x 6, h, 2h, ..., T - h, T x 6), h = T / segments: n = segments + 5 control points C_i
    (each a 3-vector). q(0) = C_0, q'(0) ~ C_1 - C_0, q''(0) ~ C_2 - 2 C_1 + C_0 (and alike at
    T), so C_0 = C_1 = C_2 = q0 and C_{n-3} = C_{n-2} = C_{n-1} = q(T) give rest-to-rest ends.
    The free variables: C_3 .. C_{n-4} (segments - 1 points), then q(T): x = (3 segments,),
    point-major.
    """

    def __init__(self, q0, t_final, segments):
        from scipy.interpolate import BSpline

        self.S, self.T, self.q0 = segments, t_final, np.asarray(q0, float)
        self.h = t_final / segments
        self.knots = np.concatenate([np.zeros(DEGREE), np.linspace(0.0, t_final, segments + 1),
                                     np.full(DEGREE, t_final)])
        self.n = segments + DEGREE
        self.nx = 3 * segments
        self._basis = [BSpline(self.knots, np.eye(self.n), DEGREE, extrapolate=False)]
        for r in (1, 2, 3, 4, 5):
            self._basis.append(self._basis[0].derivative(r))
        # C (n, 3) = E @ X + e0 q0^T, X = x.reshape(segments, 3)
        self.E = np.zeros((self.n, segments))
        self.E[3:self.n - 3, :segments - 1] = np.eye(segments - 1)
        self.E[self.n - 3:, segments - 1] = 1.0
        self.e0 = np.zeros(self.n)
        self.e0[:3] = 1.0

    def control_points(self, x):
        return self.E @ np.asarray(x, float).reshape(self.S, 3) + np.outer(self.e0, self.q0)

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
        """(A (N, 3, nx), b (N, 3)) with joint values = A x + b for rows W (N, n) over the C_i."""
        WE = W @ self.E  # (N, S)
        A = np.zeros((W.shape[0], 3, self.S, 3))
        for j in range(3):
            A[:, j, :, j] = WE
        return A.reshape(W.shape[0], 3, self.nx), np.outer(W @ self.e0, self.q0)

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
        """(S, 6, 3) coefficients of q on each interval in the time since its start, s."""
        C = self.control_points(x)
        # Taylor coefficients at each interval's midpoint (well inside it, away from the jumps of
        # the fifth derivative at the knots), shifted to its start
        mids = (np.arange(self.S) + 0.5) * self.h
        d = np.stack([self._basis[r](mids) @ C / math.factorial(r) for r in range(DEGREE + 1)], axis=1)
        out = np.zeros((self.S, DEGREE + 1, 3))
        for i in range(DEGREE + 1):
            for r in range(i, DEGREE + 1):
                out[:, i] += d[:, r] * math.comb(r, i) * (-self.h / 2) ** (r - i)
        return out


def _evaluate_pieces(coef, h, t_final, t):
    """(q, q', q'') (N, 3) of the pieces at times t (clamped to [0, T])."""
    t = np.clip(np.asarray(t, float), 0.0, t_final)
    S = coef.shape[0]
    seg = np.minimum((t / h).astype(int), S - 1)
    tau = t - seg * h
    c = coef[seg]  # (N, 6, 3)
    p = np.zeros((len(t), 3))
    v = np.zeros((len(t), 3))
    a = np.zeros((len(t), 3))
    for i in range(5, -1, -1):  # Horner
        p = p * tau[:, None] + c[:, i]
        if i >= 1:
            v = v * tau[:, None] + i * c[:, i]
        if i >= 2:
            a = a * tau[:, None] + i * (i - 1) * c[:, i]
    return p, v, a


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class PlannedPath:
    """A verified planned path.

    Attributes:
        t: (K,) s, a uniform resampling of [0, t_final] at <= 1/256 s.
        q, qdot, qddot: (K, 3) rad, rad/s, rad/s^2 of the spline at t.
        theta0: (K,) rad, Eq. (2-28) integrated along the spline by solve_ivp (DOP853).
        t_final: s.
        cost: one of ``COSTS``.
        objective: the solver's optimal objective: the smoothness integral (rad^2 s^-3) for
            "smooth" and "base-return", the excursion bound (rad) + 1e-3 x smoothness for "base".
        min_abs_det_J_star: min |det J*| on the resampling, m^2.
        final_pose: (3,) pose at (q(T), theta0(T)) of the independent integration.
        final_pose_error: (3,) final_pose - target (m, m, rad).
        base_excursion: max |theta0 - theta0(0)| on the resampling, rad.
        solver, solver_status, solve_time_s: the solver used, its status, and the wall time of
            the whole planning (all solves and the verification), s.
        coefficients: (segments, 6, 3) monomial coefficients of q on each knot interval of the
            B-spline, in the time since the interval's start.
        smoothness: the integral of |q''|^2, rad^2 s^-3 (exact).
        quadrature_error: theta0(T) of the planner's quadrature less the independent one, rad.
        theta0_target: the requested final base attitude ("base-return"), else None.
        limits: the PlanLimits kept.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    theta0: np.ndarray
    t_final: float
    cost: str
    objective: float
    min_abs_det_J_star: float
    final_pose: np.ndarray
    final_pose_error: np.ndarray
    base_excursion: float
    solver: str
    solver_status: str
    solve_time_s: float
    coefficients: np.ndarray = None
    smoothness: float = float("nan")
    quadrature_error: float = float("nan")
    theta0_target: float | None = None
    limits: PlanLimits = PlanLimits()

    @property
    def segments(self) -> int:
        return self.coefficients.shape[0]

    def evaluate(self, t) -> tuple:
        """(q, q', q'') (each (3,)) at time t; before 0 the start, after t_final q(T) at rest."""
        t = float(t)
        p, v, a = _evaluate_pieces(self.coefficients, self.t_final / self.segments, self.t_final, [t])
        if t >= self.t_final or t <= 0.0:
            return p[0], np.zeros(3), np.zeros(3)
        return p[0], v[0], a[0]

    def to_piecewise_polynomial(self):
        """q(t) on [0, t_final] as a Drake PiecewisePolynomial (one quintic per knot interval).

        Its derivatives are q' and q''; Drake holds the end value beyond t_final, where the path
        is at rest, so a TrajectorySource (output_derivative_order=2) continues at q(T), 0, 0.
        """
        from pydrake.polynomial import Polynomial
        from pydrake.trajectories import PiecewisePolynomial

        S = self.segments
        h = self.t_final / S
        pieces = [np.array([[Polynomial(self.coefficients[k, :, j].copy())] for j in range(3)])
                  for k in range(S)]
        breaks = [k * h for k in range(S)] + [self.t_final]
        return PiecewisePolynomial(pieces, breaks)


# ---------------------------------------------------------------------------
# Checks before the solve
# ---------------------------------------------------------------------------


def _vector3(name, v):
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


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


# ---------------------------------------------------------------------------
# The program
# ---------------------------------------------------------------------------


def _with_gradient(fn):
    """Wrap fn(x) -> (value, Jacobian) as a MathematicalProgram constraint on float or AutoDiffXd."""
    def f(x):
        if x.dtype == object:
            val, J = fn(ExtractValue(x).ravel())
            return InitializeAutoDiff(val, J @ ExtractGradient(x)).ravel()
        return fn(np.asarray(x, float))[0]
    return f


class _Problem:
    """The quadrature of theta0 and the constraint points on one spline."""

    def __init__(self, kin, spline, theta0, h_cm):
        self.kin, self.sp, self.theta00, self.h_cm = kin, spline, theta0, h_cm
        S, h = spline.S, spline.h
        xg, wg = np.polynomial.legendre.leggauss(QUAD_NODES)
        # two panels per interval, QUAD_NODES Gauss-Legendre nodes each
        self.n_panels = 2 * S
        starts = np.arange(self.n_panels) * (h / 2)
        t = (starts[:, None] + (xg[None, :] + 1) * (h / 4)).ravel()
        self.w = np.tile(wg * (h / 4), self.n_panels)
        self.panel = np.repeat(np.arange(self.n_panels), QUAD_NODES)
        self.t_nodes = t
        self.Aq, self.bq = spline.affine(t, 0)
        self.Av, self.bv = spline.affine(t, 1)
        # det J* constraint points: DET_POINTS per interval, h / DET_POINTS apart, up to T
        self.t_det = np.arange(1, DET_POINTS * S + 1) * (h / DET_POINTS)
        self.Ad, self.bd = spline.affine(self.t_det, 0)

    def panel_increments(self, x):
        """theta0 increments per panel (P,) and their Jacobian (P, nx)."""
        Q = self.Aq @ x + self.bq
        V = self.Av @ x + self.bv
        f, dq, dv = self.kin.base_rate(Q, V, self.h_cm)
        g = np.einsum("nk,nkx->nx", dq, self.Aq) + np.einsum("nk,nkx->nx", dv, self.Av)
        inc = np.zeros(self.n_panels)
        dinc = np.zeros((self.n_panels, x.size))
        np.add.at(inc, self.panel, self.w * f)
        np.add.at(dinc, self.panel, self.w[:, None] * g)
        return inc, dinc

    def theta0_panel_ends(self, x):
        """theta0 at the end of each panel (P,) and its Jacobian."""
        inc, dinc = self.panel_increments(x)
        return self.theta00 + np.cumsum(inc), np.cumsum(dinc, axis=0)

    def final_theta0(self, x):
        inc, dinc = self.panel_increments(x)
        return self.theta00 + inc.sum(), dinc.sum(axis=0)

    def det(self, x):
        Q = self.Ad @ x + self.bd
        d, dd = self.kin.det(Q)
        return d, np.einsum("nk,nkx->nx", dd, self.Ad)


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


def _joint_quintic_guess(params, q0, theta0, target, t_final, elbow, spline, problem):
    """Knot values of a joint quintic to the target's IK at the attitude it arrives with, or None.

    theta0(T) of the joint quintic to IK(target, th) is a function g(th); the guess takes a root
    of g(th) = th found by scanning th over a turn and refining with Brent's method (or, with no
    root, the th where |g(th) - th| is least).
    """
    def knots_for(th):
        try:
            qf = inverse_kinematics(params, target, th, elbow)
        except UnreachablePoseError:
            return None
        for i in (0, 1):  # nearest windings of q1, q2 to the start; q3 keeps theta_E's winding
            qf[i] += 2 * np.pi * np.round((q0[i] - qf[i]) / (2 * np.pi))
        qf[2] = target[2] - th - qf[0] - qf[1]
        return spline.x_quintic(qf)

    def residual(th):
        x = knots_for(th)
        return np.nan if x is None else problem.final_theta0(x)[0] - th

    ths = theta0 + np.linspace(-np.pi, np.pi, 73)
    r = np.array([residual(th) for th in ths])
    ok = np.isfinite(r)
    if not ok.any():
        return None
    for i in sorted((i for i in range(len(ths) - 1) if ok[i] and ok[i + 1] and r[i] * r[i + 1] <= 0),
                    key=lambda i: abs(ths[i] - theta0)):
        th = brentq(residual, ths[i], ths[i + 1], xtol=1e-13)
        if abs(residual(th)) < 1e-9:  # a root, not a jump of the windings
            return knots_for(th)
    return knots_for(ths[ok][np.argmin(np.abs(r[ok]))])


def _violations(prog, result, bindings):
    """(name, violation) of the most violated constraint at the result."""
    worst = ("none", 0.0)
    for name, b in bindings:
        v = np.atleast_1d(result.EvalBinding(b))
        lb, ub = b.evaluator().lower_bound(), b.evaluator().upper_bound()
        viol = float(np.max(np.concatenate([[0.0], lb - v, v - ub])))
        if viol > worst[1]:
            worst = (name, viol)
    return worst


def _solver_instance(name):
    from pydrake.solvers import IpoptSolver, SnoptSolver

    if name == "auto":
        s = SnoptSolver()
        if s.available() and s.enabled():
            return "snopt", s
        return "ipopt", IpoptSolver()
    s = SnoptSolver() if name == "snopt" else IpoptSolver()
    if not (s.available() and s.enabled()):
        raise ValueError(f"solver {name!r} is not available in this pydrake")
    return name, s


def _solve_once(kin, spline, params, target, theta0, h_cm, limits, cost, theta0_target, sign,
                margin, x0, solver_name, solver, quad):
    """One solve from x0; returns (program, result, the solution x or None, named bindings).

    The program's variables are y with x = x0 + T y, T = L^-T for the Cholesky factor L of the
    smoothness Hessian: the smoothness integral is |y|^2 + linear in y, which conditions the
    quasi-Newton Hessians of both solvers (without it SNOPT needed 15 s instead of 1 s at
    32 intervals).
    """
    from pydrake.solvers import MathematicalProgram, SolverOptions

    H, g, c = _smoothness_quadratic(spline)
    T = np.linalg.inv(np.linalg.cholesky(H).T)
    x0 = np.asarray(x0, float)

    def lift(fn):  # fn(x) -> (value, dvalue/dx) as a function of y
        def fy(y):
            val, J = fn(x0 + T @ y)
            return val, J @ T
        return fy

    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(spline.nx, "y")
    bindings = []
    smooth_scale = 1.0
    if cost == "base":
        s_var = prog.NewContinuousVariables(1, "excursion")
        prog.AddLinearCost(np.array([1.0]), 0.0, s_var)
        smooth_scale = BASE_REGULARIZATION
        prog.AddBoundingBoxConstraint(0.0, np.inf, s_var)
    # x^T H x + g^T x + c with x = x0 + T y; T^T H T = I
    prog.AddQuadraticCost(2 * smooth_scale * np.eye(spline.nx), smooth_scale * T.T @ (2 * H @ x0 + g),
                          smooth_scale * float(x0 @ H @ x0 + g @ x0 + c), y, is_convex=True)

    for name, (A, b) in _limit_rows(spline).items():
        lim = (limits.qdot_max if name == "joint rate" else limits.qddot_max) * (1 - _TIGHTEN)
        b0 = A @ x0 + b
        bindings.append((name, prog.AddLinearConstraint(A @ T, -lim - b0, lim - b0, y)))

    iq = np.arange(spline.nx - 3, spline.nx)  # q(T)

    def pose_fn(z):
        th, dth = quad.final_theta0(z)
        p, dq, dt = kin.pose(z[iq], th)
        J = np.outer(dt, dth)
        J[:, iq] += dq
        return p - target, J

    bindings.append(("final pose", prog.AddConstraint(_with_gradient(lift(pose_fn)), np.zeros(3), np.zeros(3),
                                                      y, description="final pose")))

    def det_fn(z):
        d, dd = quad.det(z)
        return sign * d, sign * dd

    nd = quad.Ad.shape[0]
    bindings.append(("|det J*| margin", prog.AddConstraint(_with_gradient(lift(det_fn)), np.full(nd, margin),
                                                          np.full(nd, np.inf), y, description="det J* margin")))
    if cost == "base-return":
        def ret_fn(z):
            th, dth = quad.final_theta0(z)
            return np.array([th - theta0_target]), dth[None, :]

        bindings.append(("final base attitude", prog.AddConstraint(_with_gradient(lift(ret_fn)), [0.0], [0.0], y,
                                                                   description="final theta0")))
    if cost == "base":
        def exc_fn(ys):
            z, s = x0 + T @ ys[:-1], ys[-1]
            th, dth = quad.theta0_panel_ends(z)
            dev = th - theta0
            val = np.concatenate([s - dev, s + dev])
            J = np.zeros((val.size, ys.size))
            J[: dev.size, :-1] = -dth @ T
            J[dev.size:, :-1] = dth @ T
            J[:, -1] = 1.0
            return val, J

        P = quad.n_panels
        bindings.append(("base excursion", prog.AddConstraint(_with_gradient(exc_fn), np.zeros(2 * P),
                                                              np.full(2 * P, np.inf), np.concatenate([y, s_var]),
                                                              description="base excursion")))
        th_guess, _ = quad.theta0_panel_ends(x0)
        prog.SetInitialGuess(s_var, [np.abs(th_guess - theta0).max()])
    prog.SetInitialGuess(y, np.zeros(spline.nx))

    opts = SolverOptions()
    for key, value in (SNOPT_OPTIONS if solver_name == "snopt" else IPOPT_OPTIONS).items():
        opts.SetOption(solver.solver_id(), key, value)
    result = solver.Solve(prog, None, opts)
    return prog, result, x0 + T @ result.GetSolution(y), bindings


def _integrate_theta0(params, coef, h, t_final, theta0, h_cm, t_grid):
    """theta0 on t_grid: Eq. (2-28) along the spline by solve_ivp (DOP853), restarted at each knot."""
    S = coef.shape[0]
    out = np.empty(len(t_grid))
    th = theta0

    def rhs(t, y):
        q, v, _ = _evaluate_pieces(coef, h, t_final, [t])
        return [base_rate(params, q[0], v[0], h_cm)]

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


def plan_pdw_path(params: FFSMSParameters, q0, theta0, target, t_final, *, cost="smooth",
                  limits: PlanLimits = PlanLimits(), h_cm=0.0, theta0_target=None, segments=16,
                  solver="auto") -> PlannedPath:
    """Plan q(t) from (theta0, q0) at rest to ``target`` at rest in ``t_final``; see the module.

    Args:
        params: the parameter set.
        q0: start joint angles, rad (3).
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
    if not isinstance(params, FFSMSParameters):
        raise ValueError(f"params must be FFSMSParameters, got {type(params).__name__}")
    q0 = _vector3("q0", q0)
    theta0 = _finite("theta0", theta0)
    target = _vector3("target", target)
    t_final = _finite("t_final", t_final)
    if t_final <= 0:
        raise ValueError(f"t_final must be > 0, got {t_final!r}")
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {COSTS}, got {cost!r}")
    if not isinstance(limits, PlanLimits):
        raise ValueError(f"limits must be PlanLimits, got {type(limits).__name__}")
    h_cm = _finite("h_cm", h_cm)
    if theta0_target is not None:
        if cost != "base-return":
            raise ValueError(f"theta0_target applies to cost='base-return' only, got cost={cost!r}")
        theta0_target = _finite("theta0_target", theta0_target)
    elif cost == "base-return":
        theta0_target = theta0
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 2:
        raise ValueError(f"segments must be an integer >= 2, got {segments!r}")
    segments = int(segments)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    solver_name, solver_obj = _solver_instance(solver)

    kin = _Kinematics(params)
    sign, _ = _precheck(params, kin, q0, theta0, target, t_final, limits)
    margin = limits.margin
    spline = _Spline(q0, t_final, segments)
    quad = _Problem(kin, spline, theta0, h_cm)

    # initial guesses: the elbow branch(es) whose final det J* has the start's sign first
    guesses = []
    for elbow in (1, -1):
        xg = _joint_quintic_guess(params, q0, theta0, target, t_final, elbow, spline, quad)
        if xg is not None:
            d_end = float(kin.det(xg[None, -3:])[0][0]) * sign
            guesses.append((-d_end, elbow, xg))
    if not guesses:  # the target is not reachable at the guess's own attitude: start at rest
        guesses.append((0.0, 0, np.tile(q0, segments)))
    guesses.sort(key=lambda g: g[0])

    attempts = [(solver_name, solver_obj, x0) for _, _, x0 in guesses]
    if solver == "auto" and solver_name == "snopt":  # IPOPT as the fallback from the best guess
        attempts.append(("ipopt", _solver_instance("ipopt")[1], guesses[0][2]))
    failures = []
    for name, solver_obj, x0 in attempts:
        out = _attempt(params, kin, spline, quad, target, theta0, h_cm, limits, cost, theta0_target, sign,
                       x0, name, solver_obj)
        if isinstance(out, str):
            failures.append(out)
            continue
        return dataclasses.replace(out, solve_time_s=time.perf_counter() - t_start)
    others = "".join(f"; then {f}" for f in dict.fromkeys(failures[1:]) if f != failures[0])
    raise PlanningInfeasible(
        f"no path found within the limits (t_final = {t_final:g} s, qdot_max {limits.qdot_max:g} rad/s, "
        f"qddot_max {limits.qddot_max:g} rad/s^2, |det J*| >= {margin:g} m^2): {failures[0]}{others}")


def _attempt(params, kin, spline, quad, target, theta0, h_cm, limits, cost, theta0_target, sign, x0,
             solver_name, solver_obj):
    """One solve from x0 and the check of its path on the resampling: a PlannedPath or the reason."""
    margin = limits.margin
    t_final = spline.T
    internal = margin * (1 + _TIGHTEN)
    for _ in range(3):
        prog, result, xs, bindings = _solve_once(kin, spline, params, target, theta0, h_cm, limits, cost,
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
        dets = np.array([det_generalized_jacobian(params, qi) for qi in qg])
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
    th_grid, th_T = _integrate_theta0(params, coef, spline.h, t_final, theta0, h_cm, t_grid)
    pose = end_effector_pose(params, qg[-1], th_T)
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
        theta0_target=theta0_target, limits=limits)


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
