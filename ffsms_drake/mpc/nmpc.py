"""A nonlinear MPC (NMPC) of the thesis's arm: a multiple-shooting optimal-control problem.

Pure math (no Simulator, no LeafSystem); ``ffsms_drake.systems.nmpc`` samples it as a Drake
controller (GitHub issue #21, items 1 and 4).

The problem, at a sample with measured state x_0 = (theta0, q, q'), the torque applied last
u_{-1} and a joint-torque disturbance estimate d_hat (N m), over N intervals of h = horizon / N:

    min   sum_{k=1..N} w_k |y(x_k) - y_ref,k|^2_W + sum_{k=0..N-1} |u_k - u_{k-1}|^2_R
    s.t.  x_{k+1} = f(x_k, u_k + d_hat),  k = 0..N-1   (x_0 fixed to the measurement)
          |u_k| <= tau_max (per joint, if set)

with w_k = 1 and w_N = ``terminal_factor``, W = diag(q_position, q_rate), R = diag(r_rate).
f is ``substeps`` classical RK4 steps of the reduced dynamics, Eq. (2-28) and Eq. (2-56), with
u + d_hat held over the interval: the scalar code of
``ffsms_drake.model.discrete_model.DiscreteFFSMSModel`` (``step_scalar``), whose exact
derivatives come from forward-mode AutoDiffXd seeds (no finite differences). The tracked
outputs y are (q, q') in joint space and the end-effector pose and rate (x_E, y_E, theta_E and
their rates, Eq. (2-9), Eq. (2-21): the measured signals 8..13) in Cartesian space.

Decision variables: z = (x_1..x_N (7 each), u_0..u_{N-1} (3 each)). The program is built once;
a solve only writes the measurement, the disturbance estimate, the reference and u_{-1} into it:
the N defects are one Python constraint (a closure over mutable arrays for x_0 and d_hat) whose
Jacobian is assembled from one AutoDiffXd pass per interval (seeded on (x_k, u_k); on u_0 alone
for k = 0); the torque-change cost is a QuadraticCost and, in joint space, so is the tracking
cost (y is linear in x), both rewritten by ``UpdateCoefficients``; in Cartesian space the
tracking cost is one Python cost over all nodes with its gradient from AutoDiffXd passes of the
output map. The box |u| <= tau_max is a linear constraint (bounds updated per solve).
Evaluations are cached on the point, so a solver asking for the same z twice pays once.

Preconditioning (``NonlinearMPC._preconditioner``): the program's variables are not z but
delta, z = z_g + T delta, with T from the linearization at the guess z_g, chosen so that the
cost is |v|^2 + linear in the torque coordinates v on the linearized dynamics. SNOPT and IPOPT
(through pydrake) use quasi-Newton Hessians that start at the identity, which is then nearly
exact: on the raw variables SNOPT needed about 50 gradient evaluations per solve (140 ms,
N = 4); with T it needs about 11 and IPOPT 2.4 (9 ms), the preconditioner's pass included.

Warm start: ``solve(..., warm_start=previous, elapsed=s)`` samples the previous plan's
piecewise-constant torques at the new node times (its last torque held beyond its end); without
one the torque applied last is held. Either way the states are the rollout of those torques
from x_0, so the guess satisfies the dynamics exactly.

Defaults (``NMPCSettings()``): IPOPT; horizon 1/16 s in 4 intervals of 1/64 s (to be sampled at
1/64 s), 1 RK4 step per interval; the reasons and the numbers are in ``NMPCSettings``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.mpc.nmpc_model import FreeFloatingPrediction, ThesisPrediction
from ffsms_drake.mpc.nmpc_settings import SOLVERS, SPACES, NMPCSettings, NMPCSolution

__all__ = ["MAX_STATE", "N_U", "N_X", "SOLVERS", "SPACES", "NMPCSettings", "NMPCSolution", "NonlinearMPC"]

N_X = 7  # the thesis arm's states (theta0, q1, q2, q3, q1', q2', q3')
N_U = 3  # the thesis arm's joint torques, N m
# |z| (rad, rad/s, N m) beyond which a guess is not handed to the solvers: the loop has diverged
MAX_STATE = 1e6


class NonlinearMPC:
    """The NMPC's optimal-control problem on the controller's own ("hat") model; see the module.

    Args:
        params: the controller's model: the thesis arm's FFSMSParameters (its closed forms) or a
            file robot's FreeFloatingModel (its AutoDiffXd plant; ``mpc.nmpc_model``).
        space: "joint" (y = (q, q')) or "cartesian" (y = end-effector pose and rate; spatial:
            position and attitude, the attitude error on SO(3)).
        settings: an :class:`NMPCSettings` (its per-axis vectors broadcast from one number).
        h_cm: the model's angular momentum about the system CM, kg m^2/s (thesis arm only).
        R_ref: spatial Cartesian: the attitude the reference's rotation vectors are measured from.

    Attributes: ``n_x`` states, ``n_u`` joints, ``m`` tracked axes, ``prediction`` (the interval
    map of ``mpc.nmpc_model``), ``model`` (its DiscreteFFSMSModel or FreeFloatingModel).

    Raises:
        ValueError: a bad argument, named in one line.
    """

    backend = "drake"

    def __init__(self, params, space: str, settings: NMPCSettings, *, h_cm: float = 0.0, R_ref=None):
        if isinstance(params, FreeFloatingModel):
            if space not in SPACES:
                raise ValueError(f"space must be one of {', '.join(SPACES)}, got {space!r}")
            if h_cm:
                raise ValueError("a FreeFloatingModel's NMPC predicts at zero momentum only")
            prediction = FreeFloatingPrediction(params, space, settings.interval, substeps=settings.substeps,
                                                R_ref=R_ref)
        elif isinstance(params, FFSMSParameters):
            prediction = None
        else:
            raise ValueError(f"params must be FFSMSParameters or a FreeFloatingModel, got {type(params).__name__}")
        if space not in SPACES:
            raise ValueError(f"space must be one of {', '.join(SPACES)}, got {space!r}")
        if not isinstance(settings, NMPCSettings):
            raise ValueError(f"settings must be NMPCSettings, got {type(settings).__name__}")
        if settings.backend != self.backend:  # mpc.nmpc_casadi.nonlinear_mpc picks the class
            raise ValueError(f"NMPCSettings.backend {settings.backend!r} is not {type(self).__name__}'s")
        if prediction is None:
            # the interval's map: ``substeps`` RK4 steps of Eq. (2-56) with the torque held
            prediction = ThesisPrediction(params, settings.interval, h_cm=h_cm, substeps=settings.substeps)
        self.params, self.space, self.settings = params, space, settings
        self.prediction = p = prediction
        self.model = getattr(p, "model")
        self.n_x, self.n_u, self.m, self.n_att = p.n_x, p.n, p.m, p.n_att
        N = self.N = settings.intervals
        self.dt = settings.interval
        self.h_cm = p.h_cm
        w = np.ones(N)
        w[-1] = settings.terminal_factor
        self._node_w = w
        self._q_pos = settings.axis_vector("q_position", self.m)
        self._W = np.concatenate([self._q_pos, settings.axis_vector("q_rate", self.m)])
        self._r_rate = settings.axis_vector("r_rate", self.n_u)
        self._tau_max = None if settings.tau_max is None else settings.axis_vector("tau_max", self.n_u)
        self._x0 = np.zeros(self.n_x)  # written by solve(): the evaluators read these arrays
        self._d = np.zeros(self.n_u)
        self._yref = np.zeros((N, 2 * self.m))
        self._cache_key = None
        self._cache = None
        self._evaluations = 0
        self._build()

    # -- the program ----------------------------------------------------------------------

    def _build(self):
        N, s = self.N, self.settings
        prog = self.prog = MathematicalProgram()
        N_X, N_U = self.n_x, self.n_u
        self._X = prog.NewContinuousVariables(N, N_X, "x")
        self._U = prog.NewContinuousVariables(N, N_U, "u")
        self._z = np.concatenate([self._X.ravel(), self._U.ravel()])
        nz = self._z.size
        self._iu = N * N_X  # the first u in z

        # the N defects x_{k+1} - f(x_k, u_k + d_hat) in one evaluator; Eq. (2-56) inside f. Its
        # Jacobian in the program's variables is dense (see _preconditioner), so no sparsity is declared.
        self._dyn = prog.AddConstraint(self._defect_eval, np.zeros(N * N_X), np.zeros(N * N_X), self._z,
                                       description="dynamics defects")

        # torque changes: sum_k (u_k - u_{k-1})^T R (u_k - u_{k-1}), u_{-1} the torque applied last;
        # a quadratic in U, rewritten in the program's variables by solve()
        D = np.eye(N * N_U) - np.eye(N * N_U, k=-N_U)
        R = np.diag(np.tile(self._r_rate, N))
        self._rate_Q = 2.0 * D.T @ R @ D
        self._rate = prog.AddQuadraticCost(np.eye(nz), np.zeros(nz), 0.0, self._z, is_convex=True)

        if self.space == "joint":
            # y_k = (q_k, q_k') = x_k[1:7]: the tracking cost is quadratic in X
            self._track_Wd = np.concatenate([np.concatenate([np.zeros(self.n_att), self._W]) * wk
                                             for wk in self._node_w])
            self._track = prog.AddQuadraticCost(np.eye(nz), np.zeros(nz), 0.0, self._z, is_convex=True)
        else:
            self._track = prog.AddCost(self._cartesian_cost_eval, self._z, description="Cartesian tracking")

        self._box = None
        if self._tau_max is not None:
            tm = np.tile(self._tau_max, N)
            self._box = prog.AddLinearConstraint(np.zeros((N * N_U, nz)), -tm, tm, self._z)
        self._nz = nz
        # the program's variables are delta, z = z_g + T delta (see _preconditioner); solve() writes z_g, T
        self._zg = np.zeros(nz)
        self._T = np.eye(nz)

        if s.solver == "snopt":
            self._solver = SnoptSolver()
        else:
            self._solver = IpoptSolver()
        if not (self._solver.available() and self._solver.enabled()):
            raise ValueError(f"NMPCSettings.solver {s.solver!r} is not available in this pydrake")
        opts = self._options = SolverOptions()
        sid = self._solver.solver_id()
        if s.solver == "snopt":
            opts.SetOption(sid, "Major iterations limit", s.max_iterations)
            opts.SetOption(sid, "Major feasibility tolerance", s.tolerance)
            opts.SetOption(sid, "Major optimality tolerance", s.tolerance)
            # no wall-time option: SNOPT's "Time limit" did not stop pydrake's SNOPT in a test, so
            # the budget is checked after the solve (IPOPT's max_wall_time does stop it)
        else:
            opts.SetOption(sid, "max_iter", s.max_iterations)
            opts.SetOption(sid, "tol", s.tolerance)
            opts.SetOption(sid, "constr_viol_tol", s.tolerance)
            opts.SetOption(sid, "print_level", 0)
            if s.time_budget is not None:
                opts.SetOption(sid, "max_wall_time", s.time_budget)

    # -- evaluators (closures over self._x0, self._d, self._yref) ---------------------------

    def _split(self, z):
        return z[: self._iu].reshape(self.N, self.n_x), z[self._iu:].reshape(self.N, self.n_u)

    # The evaluators run inside the solvers' C++ callbacks: a Python exception there (math.cos of
    # an overflowed angle raises "math domain error") crashed the process in a diverging loop, so
    # they answer NaN instead, which both solvers treat as a failed evaluation.
    _ARITHMETIC = (ArithmeticError, ValueError)

    def _defects_values(self, z):
        try:
            return self._defects_values_raw(z)
        except self._ARITHMETIC:
            return np.full(self.N * self.n_x, np.nan)

    def _defects_values_raw(self, z):
        X, U = self._split(z)
        step = self.prediction.step_value
        out = np.empty((self.N, self.n_x))
        prev = self._x0
        for k in range(self.N):
            out[k] = X[k] - step(prev, U[k] + self._d)
            prev = X[k]
        return out.ravel()

    def _defects_with_jacobian(self, z):
        """(defects, d defects / dz) at z, the Jacobian from one AutoDiffXd pass per interval."""
        key = np.concatenate([z, self._x0, self._d])
        if self._cache_key is not None and np.array_equal(key, self._cache_key):
            return self._cache
        self._evaluations += 1
        try:
            out = self._defects_with_jacobian_raw(z)
        except self._ARITHMETIC:
            out = (np.full(self.N * self.n_x, np.nan), np.full((self.N * self.n_x, self._nz), np.nan))
        self._cache_key, self._cache = key, out
        return out

    def _defects_with_jacobian_raw(self, z):
        X, U = self._split(z)
        N, iu, N_X, N_U = self.N, self._iu, self.n_x, self.n_u
        step = self.prediction.step
        val = np.empty((N, N_X))
        J = np.zeros((N * N_X, self._nz))
        for k in range(N):
            tau = U[k] + self._d  # u_k + d_hat, held over the interval
            r = slice(k * N_X, (k + 1) * N_X)
            # x_0 is the measurement: the first interval seeds the torque only; Eq. (2-28), Eq. (2-56)
            f, F, G = step(self._x0 if k == 0 else X[k - 1], tau, k > 0)
            if k > 0:
                J[r, (k - 1) * N_X: k * N_X] = -F
            val[k] = X[k] - f
            J[r, k * N_X: (k + 1) * N_X] += np.eye(N_X)
            J[r, iu + k * N_U: iu + (k + 1) * N_U] = -G
        return val.ravel(), J

    def _defect_eval(self, delta):
        if delta.dtype == object:
            val, J = self._defects_with_jacobian(self._zg + self._T @ ExtractValue(delta).ravel())
            return InitializeAutoDiff(val, (J @ self._T) @ ExtractGradient(delta)).ravel()
        return self._defects_values(self._zg + self._T @ np.asarray(delta, float))

    def _cartesian_terms(self, Xflat, with_gradient):
        try:
            return self._cartesian_terms_raw(Xflat, with_gradient)
        except self._ARITHMETIC:
            return math.nan, (np.full(Xflat.size, np.nan) if with_gradient else None)

    def _cartesian_terms_raw(self, Xflat, with_gradient):
        X = Xflat.reshape(self.N, self.n_x)
        err = self.prediction.cartesian_error  # Eq. (2-9), Eq. (2-21); spatial: the attitude on SO(3)
        val = 0.0
        grad = np.zeros(Xflat.size) if with_gradient else None
        for k in range(self.N):
            wk = self._node_w[k]
            e, H = err(X[k], self._yref[k], with_gradient)
            val += wk * float(e @ (self._W * e))
            if with_gradient:
                grad[k * self.n_x: (k + 1) * self.n_x] = 2.0 * wk * (H.T @ (self._W * e))
        return val, grad

    def _cartesian_cost_eval(self, delta):
        Tx = self._T[: self._iu]
        if delta.dtype == object:
            val, g = self._cartesian_terms(self._zg[: self._iu] + Tx @ ExtractValue(delta).ravel(), True)
            return InitializeAutoDiff(np.array([val]), (g @ Tx)[None, :] @ ExtractGradient(delta))[0, 0]
        return self._cartesian_terms(self._zg[: self._iu] + Tx @ np.asarray(delta, float), False)[0]

    def _output_jacobians(self, Xflat):
        """(N, 2m, n_x): d e / d x of the tracked error at the nodes x_1..x_N (AutoDiffXd in
        Cartesian space)."""
        m, N_X = self.m, self.n_x
        if self.space == "joint":
            C = np.zeros((2 * m, N_X))
            C[:, self.n_att:] = np.eye(2 * m)
            return np.broadcast_to(C, (self.N, 2 * m, N_X))
        X = Xflat.reshape(self.N, N_X)
        return np.array([self.prediction.cartesian_error(X[k], self._yref[k], True)[1] for k in range(self.N)])

    # -- guesses -----------------------------------------------------------------------------

    def shift_plan(self, previous, elapsed: float) -> np.ndarray:
        """(N, 3) torques: ``previous`` (an NMPCSolution or an (N, 3) array) sampled ``elapsed``
        seconds later at the node times (piecewise constant; its last torque held beyond its end)."""
        U = np.asarray(previous.u if isinstance(previous, NMPCSolution) else previous, dtype=float)
        if U.shape != (self.N, self.n_u):
            raise ValueError(f"warm_start must have {self.N} x {self.n_u} torques, got shape {U.shape}")
        elapsed = float(elapsed)
        if not math.isfinite(elapsed) or elapsed < 0:
            raise ValueError(f"elapsed must be a finite number >= 0, got {elapsed!r}")
        idx = np.floor(elapsed / self.dt + np.arange(self.N) + 1e-9).astype(int)
        return U[np.minimum(idx, self.N - 1)]

    def rollout(self, x0, U, d_hat=None) -> np.ndarray:
        """(N + 1, n_x) states from x0 under the torques U (N, n) plus d_hat, held per interval."""
        d = np.zeros(self.n_u) if d_hat is None else np.asarray(d_hat, float)
        xs = [np.asarray(x0, float)]
        try:
            for k in range(self.N):
                xs.append(self.prediction.step_value(xs[-1], U[k] + d))
        except self._ARITHMETIC:  # an overflowed state: NaN from there on
            xs += [np.full(self.n_x, np.nan)] * (self.N + 1 - len(xs))
        return np.array(xs)

    # -- solve -------------------------------------------------------------------------------

    def _initial_guess(self, x0, u_prev, d, warm_start, elapsed):
        """(U0, X0, z) the solvers start from: the previous plan shifted by ``elapsed`` (default one
        period), else u_prev held, clipped to tau_max, rolled out from x0 (x0 held where that
        rollout is not finite); z stacks X0[1:] and U0."""
        N = self.N
        if warm_start is not None:
            U0 = self.shift_plan(warm_start, self.dt if elapsed is None else elapsed)
        else:
            U0 = np.tile(u_prev, (N, 1))
        if self._tau_max is not None:
            U0 = np.clip(U0, -self._tau_max, self._tau_max)
        X0 = self.rollout(x0, U0, d)
        if not np.all(np.isfinite(X0)):
            X0 = np.tile(x0, (N + 1, 1))
        return U0, X0, np.concatenate([X0[1:].ravel(), U0.ravel()])

    def solve(self, x0, y_ref, u_prev, d_hat=None, warm_start=None, elapsed: float | None = None) -> NMPCSolution:
        """Solve the problem at the measured state ``x0``; see the module.

        Args:
            x0: (n_x,) measured state (the thesis arm: (theta0, q, q'); see ``nmpc_model``), rad, rad/s.
            y_ref: (N + 1, 2m) reference [position, rate] of the tracked coordinates at the node
                times t0 + k horizon / N (row 0, at t0, is not weighted: x_0 is fixed); spatial
                Cartesian: [p, r, v, w], r the rotation vector of R_d R_ref^T.
            u_prev: (n,) the torque applied last, N m (the first torque change is against it).
            d_hat: (n,) joint-torque disturbance estimate, N m, added to every u_k (default 0).
            warm_start: the previous NMPCSolution (or its (N, n) torques), or None: hold u_prev.
            elapsed: s since ``warm_start``'s x_0 (default one interval).

        Returns:
            An :class:`NMPCSolution`; ``success`` False when the solver failed, a number is not
            finite or the time budget was exceeded (the caller decides what to apply).
        """
        t_start = time.perf_counter()
        s, N, N_U = self.settings, self.N, self.n_u
        x0 = self._array("x0", x0, (self.n_x,))
        y_ref = self._array("y_ref", y_ref, (N + 1, 2 * self.m))
        u_prev = self._array("u_prev", u_prev, (N_U,))
        d = np.zeros(N_U) if d_hat is None else self._array("d_hat", d_hat, (N_U,))
        self._x0[:], self._d[:] = x0, d
        self._yref[:] = y_ref[1:]
        self._cache_key = None
        ev0 = self._evaluations  # the preconditioner's pass included

        U0, X0, zg = self._initial_guess(x0, u_prev, d, warm_start, elapsed)
        self._zg[:] = zg
        T = self._preconditioner(zg) if np.all(np.abs(zg) <= MAX_STATE) else None
        if T is None:
            # a state far off (a diverging loop): IPOPT was seen to crash the process (a segmentation
            # fault) on the overflowing numbers of such a program, so it is not called
            return NMPCSolution(u=np.full((N, N_U), np.nan), x=np.vstack([x0, X0[1:]]), success=False,
                                status=f"not solved: the guess leaves |z| <= {MAX_STATE:g} or its linearization "
                                       "is not finite", solver=s.solver, solve_time=time.perf_counter() - t_start,
                                iterations=-1, cost=math.inf, max_defect=math.inf,
                                evaluations=self._evaluations - ev0)
        self._T[:] = T
        iu = self._iu
        Tx, Tu, Xg, Ug = T[:iu], T[iu:], zg[:iu], zg[iu:]

        # torque changes in delta: U = U_g + T_u delta; the first change against u_prev
        R = self._r_rate
        b = np.zeros(N * N_U)
        b[:N_U] = -2.0 * R * u_prev
        Q = self._rate_Q
        with np.errstate(all="ignore"):
            rate = (Tu.T @ Q @ Tu, Tu.T @ (Q @ Ug + b), float(0.5 * Ug @ Q @ Ug + b @ Ug + u_prev @ (R * u_prev)))
            if self.space == "joint":
                ref = np.concatenate([np.zeros((N, self.n_att)), y_ref[1:]], axis=1).ravel()  # the x layout
                Wd = self._track_Wd
                e = Xg - ref
                track = (2.0 * Tx.T @ (Wd[:, None] * Tx), 2.0 * Tx.T @ (Wd * e), float(e @ (Wd * e)))
            else:
                track = ()
        if not all(np.all(np.isfinite(a)) for a in (*rate, *track)):
            return NMPCSolution(u=np.full((N, N_U), np.nan), x=np.vstack([x0, X0[1:]]), success=False,
                                status="not solved: the costs at the guess are not finite", solver=s.solver,
                                solve_time=time.perf_counter() - t_start, iterations=-1, cost=math.inf,
                                max_defect=math.inf, evaluations=self._evaluations - ev0)
        self._rate.evaluator().UpdateCoefficients(*rate)
        if track:
            self._track.evaluator().UpdateCoefficients(*track)
        if self._box is not None:
            tm = np.tile(self._tau_max, N)
            self._box.evaluator().UpdateCoefficients(Tu, -tm - Ug, tm - Ug)

        result = self._solver.Solve(self.prog, np.zeros(self._nz), self._options)
        zs = zg + T @ result.GetSolution(self._z)
        solve_time = time.perf_counter() - t_start
        Xs, Us = self._split(zs)
        status = str(result.get_solution_result()).split(".")[-1]
        if s.solver == "snopt":
            status += f" (SNOPT info {result.get_solver_details().info})"
        success = bool(result.is_success())
        x_all = np.vstack([x0, Xs])
        finite = bool(np.all(np.isfinite(zs)))
        max_defect = float(np.max(np.abs(self._defects_values(zs)))) if finite else math.inf
        cost = float(result.get_optimal_cost())
        if success and not finite:
            success, status = False, status + "; not finite"
        if s.time_budget is not None and solve_time > s.time_budget:
            success, status = False, status + f"; over the time budget ({solve_time:.3g} s > {s.time_budget:g} s)"
        return NMPCSolution(u=Us.copy(), x=x_all, success=success, status=status, solver=s.solver,
                            solve_time=solve_time, iterations=-1, cost=cost, max_defect=max_defect,
                            evaluations=self._evaluations - ev0)

    def _preconditioner(self, zg) -> np.ndarray:
        """T of z = z_g + T delta, delta = (eps (7N), v (3N)): a preconditioning by condensing.

        Both solvers' quasi-Newton Hessians start at the identity; on the raw variables, whose
        curvatures span 1e-6 to 1e8, SNOPT needed about 50 gradient evaluations per solve. Here
        the linearization at the guess (F_k, G_k, and the output Jacobians C_k, from the same
        AutoDiffXd passes the solver's first evaluation then reuses) gives the states' response
        x = Gamma u to the torques, and the torque coordinates v are whitened by the reduced
        Hessian: u = u_g + L^-T v, x = x_g + Gamma L^-T v + S eps with L L^T = 2 (Gamma^T C^T W C
        Gamma + D^T R D). So the cost is |v|^2 + linear on the linearized dynamics, and eps (the
        states' departures from the linearized rollout, scaled by s_p = 1 / sqrt(mean
        q_position) for angles and s_p / h for rates) is pinned by the defects.
        """
        with np.errstate(all="ignore"):
            return self._preconditioner_of(zg)

    def _preconditioner_of(self, zg):
        """:meth:`_preconditioner`'s T, or None where the linearization is not finite."""
        N, iu, N_X, N_U = self.N, self._iu, self.n_x, self.n_u
        _, J = self._defects_with_jacobian(zg)
        Gam = np.zeros((N * N_X, N * N_U))  # d x_{1..N} / d u_{0..N-1} on the linearized dynamics
        for k in range(N):
            r = slice(k * N_X, (k + 1) * N_X)
            G = -J[r, iu + k * N_U: iu + (k + 1) * N_U]
            Gam[r, k * N_U:(k + 1) * N_U] = G
            if k > 0:
                F = -J[r, (k - 1) * N_X: k * N_X]
                Gam[r, : k * N_U] += F @ Gam[(k - 1) * N_X: k * N_X, : k * N_U]
        C = self._output_jacobians(zg[:iu])
        Hr = self._rate_Q.copy()
        for k in range(N):
            CG = C[k] @ Gam[k * N_X:(k + 1) * N_X]
            Hr += 2.0 * self._node_w[k] * CG.T @ (self._W[:, None] * CG)
        qp = float(np.mean(self._q_pos))
        sp = 1.0 / math.sqrt(qp) if qp > 0 else 1e-3
        eps = np.tile([sp] * (self.n_att + N_U) + [sp / self.dt] * N_U, N)
        try:
            Hr += 1e-12 * max(np.trace(Hr), 1e-300) * np.eye(N * N_U)
            Tv = np.linalg.inv(np.linalg.cholesky(Hr)).T  # L^-T: Tv^T Hr Tv = I
        except np.linalg.LinAlgError:
            Tv = None
        if Tv is None or not (np.all(np.isfinite(Tv)) and np.all(np.isfinite(Gam))):
            return None  # solve() does not call the solver
        T = np.zeros((self._nz, self._nz))
        T[:iu, :iu] = np.diag(eps)
        T[:iu, iu:] = Gam @ Tv
        T[iu:, iu:] = Tv
        return T

    @staticmethod
    def _array(name, v, shape):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be an array of shape {shape}, got {v!r}") from None
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        return a
