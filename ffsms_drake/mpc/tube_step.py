"""The tube MPC's online step: the tightened rows at the measured state and the QP on c (Hildreth).

``solve_tube_step`` returns the PD law's increment alone when no row is violated, else the
least-change perturbation c that meets every row (``TubeStep``); see ``ffsms_drake.mpc.tube``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ffsms_drake.mpc.qp import QPResult, hildreth
from ffsms_drake.mpc.tube_design import _ROUNDING, TubeMPCDesign


@dataclass(frozen=True)
class TubeStep:
    """One sample's answer: Delta u, c, and how it was found.

    status: "unconstrained" (no row violated, no QP), "solved", "feasible" (Hildreth stopped on
    its sweep limit with an answer that meets every row: kept), or "fallback" (no answer meeting
    the rows: c = 0, the ancillary law); iterations: Hildreth sweeps (0 without a QP).
    """

    du: float
    c: np.ndarray
    status: str
    iterations: int
    qp: QPResult | None


def solve_tube_step(design: TubeMPCDesign, X, u_prev: float = 0.0, *, first: bool = False,
                    tol: float = 1e-10, max_iter: int = 100) -> TubeStep:
    """Delta u at the measured X = [Delta e, Delta e', e] (module docstring).

    The unconstrained c = -F_unc X (0 with the default cost) is kept when it meets every row
    (no QP). Otherwise the QP min c^T H c + 2 c^T F X subject to the rows is solved by constraint
    generation: starting from the most violated row, the QP on the rows gathered so far is solved
    by Hildreth's procedure (``ffsms_drake.mpc.qp.hildreth``, at most ``max_iter`` sweeps), then the
    most violated remaining row joins, until none is (a subset's optimum that meets every row is
    the full QP's). Consecutive rows of a 1 ms prediction are nearly parallel, which makes Hildreth's
    dual ill-conditioned: when its answer stalls (a row of the subset still violated), the subset QP
    is solved exactly as a least-distance program (``_ldp_qp``). A plan meeting every row is all the
    guarantee needs, so a not-converged answer that meets them is kept ("feasible"). No such plan:
    c = 0, the ancillary law ("fallback").

    Args:
        design: the axis' design; X: (3,); u_prev: u(k-1) (for u_max rows);
        first: True at the first sample (the w_bar margins);
        tol, max_iter: Hildreth's tolerance and sweep limit.
    """
    d = design
    X = np.asarray(X, float)
    Nc = d.horizon
    c = -(d.F_unc @ X) if d.cost != "lqr" else np.zeros(Nc)
    du0 = float(-d.K @ X + c[0])
    if not _violates(d, X, c, u_prev, first):  # the common sample: no row binds, no QP
        return TubeStep(du0, c, "unconstrained", 0, None)
    A_rows, b_rows = _rows(d, X, u_prev, first)
    f = d.F @ X
    # accepted violation: a tenth of the rounding margin the tube's rows keep (``_ROUNDING``); the
    # nominal MPC keeps none, and accepts only rounding
    scale = (0.1 * _ROUNDING if d.tighten else 1e-12) * _row_scale(d, A_rows.shape[0])
    # constraint generation, one row at a time: consecutive rows of a 1 ms sampled prediction are
    # nearly parallel, and Hildreth's dual sweeps crawl on many of them at once; the few rows that
    # end up active are found by adding the most violated row until none is (a subset's optimum
    # that meets every row is the full QP's optimum)
    active = [int(np.argmax(A_rows @ c - b_rows))]
    iterations = 0
    result = None
    exact = False  # True once Hildreth stalled: the subset QPs are solved exactly (``_ldp_qp``)
    for _ in range(max(50, 4 * Nc)):
        if exact:
            result = _ldp_qp(d, f, A_rows[active], b_rows[active])
            if not result.converged:
                break
        else:
            result = hildreth(d.H, f, A_rows[active], b_rows[active], tol=tol, max_iter=max_iter,
                              E_inv=d.H_inv)
        iterations += max(result.iterations, 0)
        eta = result.eta
        if not np.all(np.isfinite(eta)):
            break
        viol = A_rows @ eta - b_rows
        if not exact and np.max(viol - scale) > 0.0:
            # Hildreth's dual crawls on nearly parallel rows: solve the KKT system of the rows it
            # found active exactly and keep that answer if it is feasible with lam >= 0
            eta = _polish(d, f, A_rows[active], b_rows[active], eta, result.lam)
            viol = A_rows @ eta - b_rows
        worst = int(np.argmax(viol - scale))
        if viol[worst] <= scale[worst]:
            # every row met: the guarantee needs a feasible plan, not the optimal one, so a
            # Hildreth answer that stopped on its sweep limit (nearly parallel rows make its dual
            # ill-conditioned) is kept when it meets them ("feasible", counted as not converged)
            c = eta
            status = "solved" if result.converged else "feasible"
            return TubeStep(float(-d.K @ X + c[0]), c, status, iterations, result)
        if worst in active:  # the row is in and still violated: Hildreth stalled on this subset
            if exact:
                break
            exact = True
            continue
        active.append(worst)
    return TubeStep(float(-d.K @ X), np.zeros(Nc), "fallback", iterations, result)


def _ldp_qp(d: TubeMPCDesign, f, A, b) -> QPResult:
    """min 1/2 c^T H c + f^T c subject to A c <= b, exactly, as a least-distance program.

    With H = R^T R and z = R c + R^-T f the problem is min |z| subject to G z >= h,
    G = -A R^-1, h = -(b + A H^-1 f), which Lawson & Hanson (Solving Least Squares Problems, 1974,
    Chapter 23) solve by one non-negative least-squares problem: u = argmin_{u >= 0}
    |[G^T; h^T] u - e_{n+1}|, r the residual, z = -r[:n] / r[n] (r = 0: infeasible). Used when
    Hildreth's sweeps stall on nearly parallel rows; SciPy's NNLS is an active-set method, exact to
    rounding.
    """
    n = d.horizon
    Rinv = d.R_inv
    G = -A @ Rinv
    h = -(b + A @ (d.H_inv @ f))
    Emat = np.vstack([G.T, h[None, :]])
    F = np.zeros(n + 1)
    F[n] = 1.0
    try:
        u, _ = scipy.optimize.nnls(Emat, F, maxiter=50 * (A.shape[0] + n))
    except RuntimeError:
        return QPResult(np.zeros(n), np.zeros(A.shape[0]), 0, False, "max_iterations", "nnls")
    r = Emat @ u - F
    if not abs(r[n]) > 1e-300:
        return QPResult(np.zeros(n), np.zeros(A.shape[0]), 0, False, "infeasible", "nnls")
    z = -r[:n] / r[n]
    c = Rinv @ (z - Rinv.T @ f)  # c = R^-1 (z - R^-T f)
    lam = u / abs(r[n])  # the multipliers, up to the LDP's scaling
    return QPResult(c, lam, 1, True, "solved", "nnls")


def _polish(d: TubeMPCDesign, f, A_act, b_act, eta, lam):
    """The equality-constrained optimum on the rows with lam > 0 (or ``eta`` if it fails)."""
    S = np.flatnonzero(lam > 0.0)
    if S.size == 0:
        return eta
    n = d.horizon
    K = np.zeros((n + S.size, n + S.size))
    K[:n, :n] = 2.0 * d.H  # J = c^T H c + 2 c^T F X: gradient 2 H c + 2 f
    K[:n, n:] = A_act[S].T
    K[n:, :n] = A_act[S]
    rhs = np.concatenate([-2.0 * f, b_act[S]])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    if not np.all(np.isfinite(sol)) or np.any(sol[n:] < 0.0):
        return eta
    return sol[:n]


def _violates(d: TubeMPCDesign, X, c, u_prev, first) -> bool:
    """Whether the perturbations c violate a row at X (without forming the rows)."""
    if d.e_max is not None:
        pred = d.free @ X
        if d.cost != "lqr":
            pred = pred + d.forced @ c
        bound = d.e_max * (1.0 - _rounding(d)) - (d.margins_first if first else d.margins)
        if np.any(np.abs(pred) > bound):
            return True
    if d.u_max is not None:
        pred = u_prev + d.u_free @ X + d.u_forced @ c
        bound = d.u_max * (1.0 - _rounding(d)) - (d.u_margins_first if first else d.u_margins)
        if np.any(np.abs(pred) > bound):
            return True
    return False


def _rounding(d: TubeMPCDesign) -> float:
    """The fraction of the limit the rows keep free: ``_ROUNDING`` for the tube, 0 for the nominal."""
    return _ROUNDING if d.tighten else 0.0


def _row_scale(d: TubeMPCDesign, n):
    """Per row, the limit it derives from (e_max or u_max), in the order ``_rows`` stacks them."""
    parts = []
    if d.e_max is not None:
        parts.append(np.full(2 * d.n_rows, d.e_max))
    if d.u_max is not None:
        parts.append(np.full(2 * d.horizon, d.u_max))
    out = np.concatenate(parts)
    assert out.size == n
    return out


def _rows(d: TubeMPCDesign, X, u_prev, first):
    """(A_cons, b) of the rows on c at the state X, or (None, None) without any."""
    mats, bs = [], []
    if d.e_max is not None:
        margin = d.margins_first if first else d.margins
        fe = d.free @ X
        bound = d.e_max * (1.0 - _rounding(d)) - margin
        mats += [d.forced, -d.forced]
        bs += [bound - fe, bound + fe]
    if d.u_max is not None:
        margin = d.u_margins_first if first else d.u_margins
        fu = u_prev + d.u_free @ X
        bound = d.u_max * (1.0 - _rounding(d)) - margin
        mats += [d.u_forced, -d.u_forced]
        bs += [bound - fu, bound + fu]
    if not mats:
        return None, None
    return np.vstack(mats), np.concatenate(bs)
