"""One axis's constrained Laguerre MPC sample, two ways: in Hildreth's dual with its rows precomputed, or general.

Both classes do the same job, with the same interface (``step``) and the same
code for everything but the QP itself: the rows come from the builders of
``ffsms_drake.mpc.constraints`` (the dual path derives its constant matrices
from them once), the bounds at a sample from its ``amplitude_bounds``,
``chain`` and ``rate_bounds``, and the order in which the families are solved
from its ``prioritize`` (input priority). A step returns None when no active
row is violated by the unconstrained answer (then u' = -K x, no QP), else a
:class:`StepOutcome`; if the QP that should give eta does not converge (or is
not finite), u' is the unconstrained -K x and the outcome says it fell back.

:class:`GeneralStep` builds (A_cons, b) at every sample and hands them to any
solver (Hildreth, OSQP, Clarabel), with an optional diagnostic hook that sees
every QP; it takes one-sided limits and non-finite samples (rows whose bounds
are not finite are dropped).

:class:`DualStep` is the fast path for Hildreth with two-sided limits on the
error model (Eq. (4-11)). There the rows of both families are constant: the
input limits (Eq. (3-46)) are +-dt L0 eta and the output limits (Eq. (3-50),
Eq. (3-51)) are +-b_1 L0 eta (row e'' of x' = A x + B L0 eta); only their
bounds change with the sample. So everything Hildreth's procedure builds from
the rows is constant too (Eq. (3-38) to Eq. (3-43)):

    M = Omega^-1 A_cons^T,   H = A_cons M,   A_cons eta_unc = C x  with C = -A_cons Omega^-1 Psi,

and u' = L0 eta = -K x - (L0 M) lam. A step then costs a few dozen float
operations and the sweeps over 2 multipliers, instead of forming (n_cons x N)
arrays at every sample. Its inputs must be finite.

Where both apply they solve the same QP with the same rows, bounds, stopping
rule and priority rule, and differ only in the association of a few sums:
a_j x of Eq. (3-50) is a 3-term sum here and a BLAS dot product there, the
unconstrained answer is checked with C x here and with Omega^-1 Psi x there,
and u' is -K x - (L0 M) lam here and L0 (eta_unc - M lam) there. So the
answers agree to rounding (``tests/mpc/test_constrained_step.py``), and so do
the QP counts except where the unconstrained answer lies within rounding of
a bound: there one of them may run a QP that returns the same answer and the
other not.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from ffsms_drake.mpc.constraints import (
    VIOLATION_RTOL,
    amplitude_bounds,
    chain,
    check_error_design,
    error_chain,
    error_output_constraints,
    input_amplitude_constraints,
    prioritize,
    rate_bounds,
    solve_with_input_priority,
)
from ffsms_drake.mpc.design import LaguerreMPCDesign
from ffsms_drake.mpc.qp import dual_matrices, hildreth, hildreth_sweeps, solve_qp_mathprog

__all__ = ["SOLVERS", "DualStep", "GeneralStep", "StepOutcome"]

#: The QP solvers of the general path; the dual path is Hildreth's.
SOLVERS = ("hildreth", "osqp", "clarabel")


class StepOutcome:
    """u' of one constrained step and the QP solves it took (for the MPC's statistics).

    Attributes:
        udot: u' (units of u per s).
        fell_back: True when the QP that should give eta did not converge (or was not
            finite): u' is then the unconstrained -K x.
        solves: one tuple per QP solved, in order, starting (iterations, converged).
    """

    __slots__ = ("udot", "fell_back", "solves")

    def __init__(self, udot, fell_back, solves):
        self.udot, self.fell_back, self.solves = udot, fell_back, solves


def _check_limits(name, lim):
    """(lower, upper) as floats, or None; lower <= upper, NaN refused."""
    if lim is None:
        return None
    lo, hi = float(lim[0]), float(lim[1])
    if not lo <= hi:
        raise ValueError(f"{name} must have lower <= upper, got {lim!r}")
    return lo, hi


class GeneralStep:
    """u' at one sample on one axis of the error model, rows built at every sample.

    Args:
        design: a single-input design on x = [e', e'', e] (Eq. (4-11)).
        dt: sample period (s).
        u_limits: (lower, upper) on u_MPC of this axis (+-inf for none), or None.
        e_limits: (lower, upper) on the error e of this axis (+-inf for none), or None.
        barrier_time: None for the thesis's chain over dt, or h > 0 (see
            ``constraints.error_output_constraints``).
        solver: "hildreth", "osqp" or "clarabel".
        tol, max_iter: Hildreth's stopping tolerance and sweep limit (``qp.hildreth``).
    """

    def __init__(self, design: LaguerreMPCDesign, dt: float, u_limits=None, e_limits=None, *,
                 barrier_time=None, solver: str = "hildreth", tol: float = 1e-10, max_iter: int = 1000):
        check_error_design(design)
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        self.design, self.dt = design, float(dt)
        self.u_limits = _check_limits("u_limits", u_limits)
        self.e_limits = _check_limits("e_limits", e_limits)
        self.barrier_time = barrier_time
        if solver == "hildreth":
            self._solve = partial(hildreth, tol=float(tol), max_iter=int(max_iter), E_inv=design.Omega_inv)
        else:
            self._solve = partial(solve_qp_mathprog, solver=solver)

    def step(self, x, x_prev, u_prev: float, udot_unc: float, input_active: bool, output_active: bool,
             hook=None):
        """The :class:`StepOutcome` (or None: no QP) at ``x`` = [e', e'', e], previous sample
        ``x_prev``, u(t_i - dt) = ``u_prev`` and the unconstrained u' = -K x ``udot_unc``.

        ``hook(E, f, A_cons, b, result)``, if given, is called after every QP solved.
        """
        x, x_prev = np.array(x), np.array(x_prev)
        d = self.design
        in_cons = out_cons = None
        if input_active and self.u_limits is not None:
            in_cons = input_amplitude_constraints(d.L0, self.dt, u_prev, *self.u_limits)
        if output_active and self.e_limits is not None:
            out_cons = error_output_constraints(d, x, x_prev, self.dt, *self.e_limits,
                                                barrier_time=self.barrier_time)
        rows = [c for c in (in_cons, out_cons) if c is not None and c[0].shape[0]]
        if not rows:
            return None
        eta_unc = -(d.Omega_inv_Psi @ x)  # Eq. (3-28)
        if all(np.all(A @ eta_unc <= b) for A, b in rows):
            return None

        f = d.Psi @ x  # Eq. (3-35), corrected: f = Psi x
        solve = self._solve
        if hook is not None:
            inner = solve

            def solve(E, f, A, b):
                r = inner(E, f, A, b)
                hook(E, f, A, b, r)
                return r

        outcome = solve_with_input_priority(d.Omega, f, in_cons, out_cons, solve)
        solves = tuple((r.iterations, r.converged, r) for r in outcome.solves)
        r = outcome.result
        if r.converged and np.all(np.isfinite(r.eta)):
            udot = float(d.L0[0] @ r.eta)  # Eq. (3-30)
            if math.isfinite(udot):
                return StepOutcome(udot, False, solves)
        return StepOutcome(udot_unc, True, solves)


class _Family:
    """The two constant rows [g; -g] of one constraint family and their dual quantities."""

    __slots__ = ("A", "C", "H", "hd", "cn", "w", "M")

    def __init__(self, A_cons: np.ndarray, design: LaguerreMPCDesign):
        if A_cons.shape[0] != 2:
            raise ValueError("a family of the dual path has two rows, upper and lower")
        M, H, cn = dual_matrices(design.Omega_inv, A_cons)  # Eq. (3-38), Eq. (3-41)
        self.C = tuple(tuple(float(v) for v in row) for row in -(A_cons @ design.Omega_inv_Psi))
        self.H = tuple(tuple(float(v) for v in row) for row in H)
        self.hd = (float(H[0, 0]), float(H[1, 1]))
        self.cn = tuple(float(v) for v in cn)
        self.w = tuple(float(v) for v in design.L0[0] @ M)  # d u' / d lam
        self.A, self.M = A_cons, M


class DualStep:
    """u' at one sample on one axis of the error model, in Hildreth's dual with the rows precomputed.

    Args:
        design: a single-input design on x = [e', e'', e] (Eq. (4-11)).
        dt: sample period (s).
        u_limits: (lower, upper) on u_MPC of this axis, both finite, or None.
        e_limits: (lower, upper) on the error e of this axis, both finite, or None.
        barrier_time: None for the thesis's chain over dt, or h > 0 (see
            ``constraints.error_output_constraints``).
        tol, max_iter: Hildreth's stopping tolerance and sweep limit (``qp.hildreth``).

    Raises:
        ValueError: a limit is not finite (one-sided limits need :class:`GeneralStep`).
    """

    def __init__(self, design: LaguerreMPCDesign, dt: float, u_limits=None, e_limits=None, *,
                 barrier_time=None, tol: float = 1e-10, max_iter: int = 1000):
        check_error_design(design)
        for name, lim in (("u_limits", u_limits), ("e_limits", e_limits)):
            if lim is not None and not (math.isfinite(lim[0]) and math.isfinite(lim[1]) and lim[0] <= lim[1]):
                raise ValueError(f"{name} must be finite with lower <= upper, got {lim!r}")
        self.dt = float(dt)
        self.u_limits = None if u_limits is None else (float(u_limits[0]), float(u_limits[1]))
        self.e_limits = None if e_limits is None else (float(e_limits[0]), float(e_limits[1]))
        self.barrier_time = None if barrier_time is None else float(barrier_time)
        self._steps, self._from_current = error_chain(self.dt, self.barrier_time)
        self.tol, self.max_iter = float(tol), int(max_iter)
        self._a1 = tuple(float(v) for v in design.A[1])  # row e'' of the model, Eq. (3-50)
        self._Oip = design.Omega_inv_Psi
        # the general builders' rows, at any sample with finite limits (only the bounds vary)
        zero = np.zeros(3)
        self._in = _Family(input_amplitude_constraints(design.L0, self.dt, 0.0, -1.0, 1.0)[0], design)
        self._out = _Family(error_output_constraints(design, zero, zero, self.dt, -1.0, 1.0,
                                                     barrier_time=self.barrier_time)[0], design)
        # the input rows at the output family's answer: A_in eta_out = C_in x - P lam_out
        self._P = tuple(tuple(float(v) for v in row) for row in self._in.A @ self._out.M)

    def bounds(self, x, x_prev, u_prev: float):
        """(input, output) bounds (upper, -lower) of the two families' rows at this sample, as
        :meth:`step` computes them; None for a family without limits."""
        b_in = None if self.u_limits is None else amplitude_bounds(u_prev, *self.u_limits)
        b_out = None if self.e_limits is None else self._output_bounds(x, x_prev)
        return b_in, b_out

    def _output_bounds(self, x, x_prev):
        """The output family's bounds at this sample, as constraints.error_output_constraints."""
        z = x if self._from_current else x_prev
        a = self._a1
        return rate_bounds(*chain(*self.e_limits, (z[2], z[0], z[1]), self._steps),
                           a[0] * x[0] + a[1] * x[1] + a[2] * x[2])

    def step(self, x, x_prev, u_prev: float, udot_unc: float, input_active: bool, output_active: bool):
        """The :class:`StepOutcome` (or None: no QP) at ``x`` = [e', e'', e], previous sample
        ``x_prev``, u(t_i - dt) = ``u_prev`` and the unconstrained u' = -K x ``udot_unc``."""
        x0, x1, x2 = x
        has_in = input_active and self.u_limits is not None
        has_out = output_active and self.e_limits is not None
        feasible = True
        if has_in:
            b_in = amplitude_bounds(u_prev, *self.u_limits)
            C0, C1 = self._in.C
            cx_in = (C0[0] * x0 + C0[1] * x1 + C0[2] * x2, C1[0] * x0 + C1[1] * x1 + C1[2] * x2)
            feasible = cx_in[0] <= b_in[0] and cx_in[1] <= b_in[1]
        if has_out:
            b_out = self._output_bounds(x, x_prev)
            C0, C1 = self._out.C
            cx_out = (C0[0] * x0 + C0[1] * x1 + C0[2] * x2, C1[0] * x0 + C1[1] * x1 + C1[2] * x2)
            feasible = feasible and cx_out[0] <= b_out[0] and cx_out[1] <= b_out[1]
        if feasible:
            return None  # no active row, or Eq. (3-28) is feasible: no QP

        # Hildreth's stopping threshold tol (1 + max |eta_unc|), as qp.hildreth
        thr = self.tol * (1.0 + float(np.abs(self._Oip @ np.asarray(x, dtype=float)).max()))
        inp = (self._in, b_in, cx_in, thr) if has_in else None
        out = (self._out, b_out, cx_out, thr) if has_out else None
        (_, ok, fam, lam), _, solves = prioritize(inp, out, self._solve, self._keep)
        udot = udot_unc - (fam.w[0] * lam[0] + fam.w[1] * lam[1])  # u' = L0 eta, Eq. (3-30), Eq. (3-38)
        if ok and math.isfinite(udot):
            return StepOutcome(udot, False, solves)
        return StepOutcome(udot_unc, True, solves)

    def _solve(self, family):
        """Hildreth's sweeps, Eq. (3-41) to Eq. (3-43), on one family [fam, b, C x, threshold]:
        (iterations, converged, fam, lam)."""
        fam, b, cx, thr = family
        v0, v1 = cx[0] - b[0], cx[1] - b[1]
        if max(v0, v1) <= 0.0:
            return 0, True, fam, (0.0, 0.0)  # the unconstrained optimum is feasible
        lam, _, it, converged = hildreth_sweeps(fam.H, [-v0, -v1], fam.hd, fam.cn, thr, self.max_iter)
        return it, converged, fam, lam

    def _keep(self, answer, inp) -> bool:
        """Whether the output family's answer stands: converged, and the input rows
        (A_in eta = C_in x - P lam) hold to VIOLATION_RTOL, as constraints.solve_with_input_priority."""
        _, ok, _, lam = answer
        if not ok:
            return False
        _, b, cx, _ = inp
        P0, P1 = self._P
        return not (cx[0] - (P0[0] * lam[0] + P0[1] * lam[1]) - b[0] > VIOLATION_RTOL * (1.0 + abs(b[0]))
                    or cx[1] - (P1[0] * lam[0] + P1[1] * lam[1]) - b[1] > VIOLATION_RTOL * (1.0 + abs(b[1])))
