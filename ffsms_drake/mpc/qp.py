"""Quadratic programs of the constrained MPC, Section 3.3.1.

    min_eta  1/2 eta^T E eta + eta^T f   subject to   A_cons eta <= b

with E = Omega and f = Psi x(t_i) (Eq. (3-35), corrected: docs/thesis-notes.md
Section 3). Two solvers return the same ``QPResult``:

* ``hildreth``: the thesis's dual coordinate ascent, Eq. (3-38) to Eq. (3-43),
  whose constant part (``dual_matrices``) and sweeps (``hildreth_sweeps``) the
  MPC's dual path (``ffsms_drake.mpc.constrained_step``) uses as well;
* ``solve_qp_mathprog``: the same QP through pydrake's MathematicalProgram
  with OSQP or Clarabel, as an independent check.

Multipliers follow the thesis's sign convention (Eq. (3-39)): lam >= 0 and
E eta + f + A_cons^T lam = 0 at the optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul

import numpy as np
import scipy.linalg
from pydrake.solvers import (
    ClarabelSolver,
    MathematicalProgram,
    OsqpSolver,
    SolutionResult,
    SolverOptions,
)

__all__ = ["QPResult", "active_set", "dual_matrices", "hildreth", "hildreth_sweeps", "solve_qp_mathprog"]


@dataclass(frozen=True, eq=False)
class QPResult:
    """Outcome of one QP solve.

    Attributes:
        eta: the primal answer, shape (n,). For Hildreth always finite (its
            near-optimal answer when not converged); for MathematicalProgram
            NaN unless the solver reported a solution.
        lam: Lagrange multipliers, shape (n_cons,), >= 0 (NaN as for eta).
        iterations: Hildreth sweeps, or the solver's iteration count.
        converged: True only when the solver reports an optimal solution.
        status: "unconstrained" (Hildreth: unconstrained optimum feasible,
            0 iterations), "solved", "max_iterations", "infeasible",
            "unbounded", "inaccurate" (the solver's own status is
            "solved inaccurate"/"almost solved"), or "failed".
        solver: "hildreth", "osqp" or "clarabel".
    """

    eta: np.ndarray
    lam: np.ndarray
    iterations: int
    converged: bool
    status: str
    solver: str


def _check(E, f, A_cons, b):
    E = np.asarray(E, dtype=float)
    f = np.asarray(f, dtype=float)
    if E.ndim != 2 or E.shape[0] != E.shape[1] or E.shape[0] == 0:
        raise ValueError(f"E must be a non-empty square matrix, got shape {E.shape}")
    n = E.shape[0]
    if f.shape != (n,):
        raise ValueError(f"f must have shape ({n},), got {f.shape}")
    A_cons = np.asarray(A_cons, dtype=float)
    if A_cons.size == 0:
        A_cons = np.zeros((0, n))
    if A_cons.ndim != 2 or A_cons.shape[1] != n:
        raise ValueError(f"A_cons must have shape (n_cons, {n}), got {A_cons.shape}")
    b = np.asarray(b, dtype=float).reshape(-1)
    if b.shape != (A_cons.shape[0],):
        raise ValueError(f"b must have shape ({A_cons.shape[0]},), got {b.shape}")
    return E, f, A_cons, b


def hildreth(
    E,
    f,
    A_cons,
    b,
    *,
    tol: float = 1e-10,
    max_iter: int = 1000,
    E_inv=None,
) -> QPResult:
    """Hildreth's quadratic programming procedure, Eq. (3-38) to Eq. (3-43).

    Starts from lam = 0; if the unconstrained optimum -E^-1 f is feasible it is
    returned with 0 iterations. Otherwise Gauss-Seidel sweeps of Eq. (3-43)
    on the dual of Eq. (3-42) run until, in one full sweep, no multiplier
    moves eta by more than ``tol * (1 + max|eta_unconstrained|)`` (infinity
    norm), or ``max_iter`` sweeps are done. The primal answer is Eq. (3-38),
    eta = -E^-1 (f + A_cons^T lam).

    A problem that does not converge is returned with converged=False and the
    answer of the last sweep (the thesis's "near-optimal solution"); its status
    is "infeasible" when the last sweep's multiplier increment y is a Farkas
    certificate (A_cons^T y ~ 0 to 1e-9 relative, b^T y < 0), else
    "max_iterations".

    Args:
        E: (n, n) symmetric positive definite Hessian.
        f: (n,) linear term.
        A_cons: (n_cons, n) constraint matrix.
        b: (n_cons,) bounds.
        tol: relative primal step tolerance of the stopping rule.
        max_iter: sweep limit.
        E_inv: optional precomputed E^-1 (the MPC's Omega^-1 is constant).
    """
    E, f, A_cons, b = _check(E, f, A_cons, b)
    if E_inv is None:
        try:
            E_inv = scipy.linalg.cho_solve(scipy.linalg.cho_factor(E), np.eye(E.shape[0]))
        except np.linalg.LinAlgError:
            raise ValueError("E must be positive definite") from None
    eta_unc = -(E_inv @ f)
    nc = A_cons.shape[0]
    viol = A_cons @ eta_unc - b
    if nc == 0 or viol.max() <= 0.0:
        return QPResult(eta_unc, np.zeros(nc), 0, True, "unconstrained", "hildreth")

    M, H, cn = dual_matrices(E_inv, A_cons)
    k = -viol  # k = b + A E^-1 f, Eq. (3-41)
    hd = np.diag(H).copy()
    zero_rows = hd <= 0.0
    infeasible_row = bool(np.any(zero_rows & (k < 0.0)))
    # A zero row is either always satisfied or can never be; it takes no part
    # in the sweeps (h_ii = 0 would divide by zero).
    hd[zero_rows] = np.inf
    Hl = H.tolist()
    kl = k.tolist()
    hdl = hd.tolist()
    thr = tol * (1.0 + float(np.abs(eta_unc).max()))
    lam, prev, it, converged = hildreth_sweeps(Hl, kl, hdl, cn.tolist(), thr, max_iter)
    lam_a = np.array(lam)
    eta = eta_unc - M @ lam_a  # Eq. (3-38)
    if converged and not infeasible_row:
        return QPResult(eta, lam_a, it, True, "solved", "hildreth")
    status = "max_iterations"
    if infeasible_row or _farkas(A_cons, b, lam_a - np.array(prev)):
        status = "infeasible"
    return QPResult(eta, lam_a, it, False, status, "hildreth")


def dual_matrices(E_inv, A_cons):
    """(M, H, cn) of Hildreth's dual for the rows A_cons, which do not depend on f or b.

    M = E^-1 A_cons^T, so that eta = eta_unc - M lam (Eq. (3-38)); H = A_cons M
    (Eq. (3-41)); cn_i = |M e_i|, how far eta moves per unit of lam_i (for the
    stopping rule).
    """
    M = E_inv @ A_cons.T
    H = A_cons @ M
    cn = np.sqrt(np.einsum("ij,ij->j", M, M))
    return M, H, cn


def hildreth_sweeps(H, k, hd, cn, thr: float, max_iter: int):
    """Gauss-Seidel sweeps of Eq. (3-43) on the dual of Eq. (3-42), from lam = 0.

    Args:
        H, k: the dual's matrix and vector of Eq. (3-41), as nested lists (floats);
        hd: the diagonal of H (inf for rows that take no part);
        cn: |d eta / d lam_i|, to weigh each multiplier's move in eta;
        thr: stop when no multiplier moves eta by more than this in a sweep;
        max_iter: sweep limit.

    Returns:
        (lam, lam before the last sweep, sweeps, converged), lam as a list.
    """
    lam = [0.0] * len(k)
    prev = lam
    it = 0
    rng = range(len(k))
    while it < max_iter:
        it += 1
        prev = lam.copy()
        dmax = 0.0
        for i in rng:
            # Eq. (3-43): w_i = -(k_i + sum_{j != i} h_ij lam_j) / h_ii
            li = lam[i]
            w = li - (k[i] + sum(map(mul, H[i], lam))) / hd[i]
            if w < 0.0:
                w = 0.0
            if w != li:
                d = abs(w - li) * cn[i]
                if d > dmax:
                    dmax = d
                lam[i] = w
        if dmax <= thr:
            return lam, prev, it, True
    return lam, prev, it, False


def _farkas(A_cons, b, y) -> bool:
    """True if y >= 0 certifies infeasibility: A^T y = 0 and b^T y < 0 (relative 1e-9)."""
    y = np.maximum(y, 0.0)
    scale = float(np.linalg.norm(A_cons, axis=1) @ y)
    if not math.isfinite(scale) or scale <= 0.0:
        return False
    return bool(np.linalg.norm(A_cons.T @ y) <= 1e-9 * scale and b @ y < -1e-9 * scale)


_SOLVERS = {"osqp": OsqpSolver, "clarabel": ClarabelSolver}

# Tight settings: the answers are compared with Hildreth's to 1e-6.
_OPTIONS = {
    "osqp": {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "eps_prim_inf": 1e-9,
        "eps_dual_inf": 1e-9,
        # Polishing adds nothing at these tolerances (same answers to 1e-12 on
        # the test set) and OSQP prints to stdout from it unconditionally.
        "polishing": 0,
        "polish_refine_iter": 10,
        "max_iter": 200000,
        "verbose": 0,
    },
    "clarabel": {
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-12,
        "tol_ktratio": 1e-10,
        "max_iter": 500,
    },
}


def solve_qp_mathprog(E, f, A_cons, b, solver: str = "osqp", *, polish: bool = True) -> QPResult:
    """The same QP through pydrake.solvers.MathematicalProgram.

    The outcome is read from the solver's SolutionResult only: anything but
    kSolutionFound gives converged=False with NaN eta and lam (OSQP, for one,
    returns finite values on an infeasible problem).

    Polishing (on by default): the solver's answer fixes an active set
    {i : lam_i > slack_i}, the equality-constrained KKT system of that set is
    solved, and the result replaces the solver's answer only if it is primal
    feasible with lam >= 0 (to 1e-9) -- the same step as OSQP's own polishing,
    done here because interior-point and ADMM answers on nearly degenerate
    MPC problems (multipliers ~1e-7 of the row scale, cond(Omega) ~ 1e6) are
    otherwise only accurate to ~1e-5 in eta. With polish=False the solver's
    raw answer is returned.

    Args:
        E, f, A_cons, b: as for ``hildreth``.
        solver: "osqp" or "clarabel".
        polish: refine the answer on its active set (see above).
    """
    if solver not in _SOLVERS:
        raise ValueError(f"solver must be one of {sorted(_SOLVERS)}, got {solver!r}")
    E, f, A_cons, b = _check(E, f, A_cons, b)
    n, nc = E.shape[0], A_cons.shape[0]
    prog = MathematicalProgram()
    eta_var = prog.NewContinuousVariables(n, "eta")
    prog.AddQuadraticCost(0.5 * (E + E.T), f, eta_var, is_convex=True)
    binding = None
    if nc:
        binding = prog.AddLinearConstraint(A_cons, np.full(nc, -np.inf), b, eta_var)
    s = _SOLVERS[solver]()
    options = SolverOptions()
    for key, value in _OPTIONS[solver].items():
        options.SetOption(s.solver_id(), key, value)
    result = s.Solve(prog, None, options)
    details = result.get_solver_details()
    iterations = int(getattr(details, "iter", getattr(details, "iterations", -1)))
    code = result.get_solution_result()
    if code == SolutionResult.kSolutionFound and not _exact(solver, details):
        # Drake maps OSQP's "solved inaccurate" and Clarabel's "almost solved"
        # to kSolutionFound; the solver's own status says they are not optimal.
        return QPResult(
            np.full(n, np.nan), np.full(nc, np.nan), iterations, False, "inaccurate", solver
        )
    if code == SolutionResult.kSolutionFound:
        eta = np.asarray(result.GetSolution(eta_var), dtype=float)
        # Drake's dual of an upper bound is <= 0; the thesis's lam is >= 0.
        lam = -np.asarray(result.GetDualSolution(binding)) if nc else np.zeros(0)
        if polish and nc:
            eta, lam = _polish(E, f, A_cons, b, eta, lam)
        return QPResult(eta, lam, iterations, True, "solved", solver)
    if code in (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded):
        status = "infeasible"
    elif code in (SolutionResult.kUnbounded, SolutionResult.kDualInfeasible):
        status = "unbounded"
    elif code == SolutionResult.kIterationLimit:
        status = "max_iterations"
    else:
        status = "failed"
    nan = np.full(n, np.nan)
    return QPResult(nan, np.full(nc, np.nan), iterations, False, status, solver)


def _polish(E, f, A_cons, b, eta, lam):
    """KKT solve on the active set the solver's answer suggests; see solve_qp_mathprog."""
    slack = b - A_cons @ eta
    S = np.flatnonzero(lam > slack)
    n, k = E.shape[0], S.size
    K = np.zeros((n + k, n + k))
    K[:n, :n] = E
    K[:n, n:] = A_cons[S].T
    K[n:, :n] = A_cons[S]
    rhs = np.concatenate([-f, b[S]])
    # lstsq: dependent active rows make K singular but leave eta unique
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    eta_p = sol[:n]
    lam_p = np.zeros_like(lam)
    lam_p[S] = sol[n:]
    feasible = np.all(A_cons @ eta_p - b <= 1e-9 * (1.0 + np.abs(b)))
    dual_ok = np.all(lam_p >= -1e-9 * (1.0 + np.abs(lam_p).max()))
    stationary = np.abs(E @ eta_p + f + A_cons.T @ lam_p).max() <= 1e-9 * (
        1.0 + np.abs(f).max() + np.abs(E @ eta_p).max()
    )
    if feasible and dual_ok and stationary:
        return eta_p, np.maximum(lam_p, 0.0)
    return eta, lam


def _exact(solver: str, details) -> bool:
    """Whether the solver's own status (not Drake's summary) is "solved"."""
    if solver == "osqp":
        return int(details.status_val) == 1  # OSQP_SOLVED
    return str(details.status) == "Solved"


def active_set(A_cons, b, eta, *, tol: float = 1e-6) -> np.ndarray:
    """Indices of the constraints within ``tol`` (distance in eta) of equality."""
    A_cons = np.asarray(A_cons, dtype=float)
    norms = np.linalg.norm(A_cons, axis=1)
    slack = (np.asarray(b, dtype=float) - A_cons @ np.asarray(eta, dtype=float))
    return np.flatnonzero(slack <= tol * np.maximum(norms, 1e-300))
