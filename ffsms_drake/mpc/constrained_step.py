"""One axis's constrained Laguerre MPC step in Hildreth's dual, with its constant matrices precomputed.

On the error model (4-11) the constraint rows of both families are constant: the input limits
(3-46) are +-dt L0 eta and the output limits (3-50)-(3-51) are +-b_1 L0 eta (row e'' of
x' = A x + B L0 eta); only their bounds change with the sample. So everything Hildreth's
procedure builds from the rows is constant too (Eqs. (3-38)-(3-43)):

    M = Omega^-1 A_cons^T,   H = A_cons M,   A_cons eta_unc = C x  with C = -A_cons Omega^-1 Psi,

and u' = L0 eta = -K x - (L0 M) lam. A step then costs a few dozen float operations and the
sweeps over 2 multipliers, instead of forming (n_cons x N) arrays at every sample.

:class:`ConstrainedStep` is the same computation as building the rows with
``input_amplitude_constraints`` / ``error_output_constraints``, solving with
``solve_with_input_priority`` and ``qp.hildreth``, and taking u' = L0 eta: the same rows, the
same bounds, the same stopping rule and the same input-priority rule (module docstring of
``mpc_constraints``); only the association of a few sums differs, so the answers agree to
rounding (``tests/test_constrained_step.py`` compares the two). So do the QP counts, except
where the unconstrained answer lies within rounding of a bound: the general path checks it
with Omega^-1 Psi x before Hildreth and with Omega^-1 (Psi x) inside it, this one with C x
in both places, so there one of them may run a QP that returns the same answer and the other
not. The inputs must be finite (the MPC system sends non-finite samples to the general path,
which drops rows whose bounds are not finite).
"""

from __future__ import annotations

import math

import numpy as np

from ffsms_drake.mpc.constraints import VIOLATION_RTOL, check_error_design
from ffsms_drake.mpc.design import LaguerreMPCDesign
from ffsms_drake.mpc.qp import hildreth_sweeps

__all__ = ["ConstrainedStep", "StepOutcome"]


class StepOutcome:
    """u' of one constrained step and the QP solves it took (for the MPC's statistics).

    Attributes:
        udot: u' (units of u per s).
        fell_back: True when the QP that should give eta did not converge (or was not
            finite): u' is then the unconstrained -K x, as in the general path.
        solves: (iterations, converged) of each QP solved, in order.
    """

    __slots__ = ("udot", "fell_back", "solves")

    def __init__(self, udot, fell_back, solves):
        self.udot, self.fell_back, self.solves = udot, fell_back, solves


class _Family:
    """The two constant rows [g; -g] of one constraint family and their dual quantities."""

    __slots__ = ("A", "C", "H", "hd", "cn", "w", "M")

    def __init__(self, g: np.ndarray, design: LaguerreMPCDesign):
        A_cons = np.vstack([g, -g])  # the row order of mpc_constraints._rows: upper, then lower
        M = design.Omega_inv @ A_cons.T  # Eq. (3-38): eta = eta_unc - M lam
        H = A_cons @ M  # Eq. (3-41)
        self.C = tuple(tuple(float(v) for v in row) for row in -(A_cons @ design.Omega_inv_Psi))
        self.H = tuple(tuple(float(v) for v in row) for row in H)
        self.hd = (float(H[0, 0]), float(H[1, 1]))
        self.cn = tuple(float(v) for v in np.sqrt(np.einsum("ij,ij->j", M, M)))  # |d eta / d lam_i|
        self.w = tuple(float(v) for v in design.L0[0] @ M)  # d u' / d lam
        self.A, self.M = A_cons, M


class ConstrainedStep:
    """u' at one sample on one axis of the error model, with the active constraint families.

    Args:
        design: a single-input design on x = [e', e'', e] (Eq. (4-11)).
        dt: sample period (s).
        u_limits: (lower, upper) on u_MPC of this axis, both finite, or None.
        e_limits: (lower, upper) on the error e of this axis, both finite, or None.
        barrier_time: None for the thesis's chain over dt, or h > 0 (see
            ``mpc_constraints.error_output_constraints``).
        tol, max_iter: Hildreth's stopping tolerance and sweep limit (``qp.hildreth``).

    Raises:
        ValueError: a limit is not finite (one-sided limits take the general path).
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
        h = self.barrier_time
        # steps of the bound chain (3-48)/(3-49): dt per level, or (3h, h, h/3) for the barrier
        self._steps = (self.dt,) * 3 if h is None else (3.0 * h, h, h / 3.0)
        self.tol, self.max_iter = float(tol), int(max_iter)
        L0 = np.asarray(design.L0[0], dtype=float)
        self._a1 = tuple(float(v) for v in design.A[1])  # row e'' of the model, Eq. (3-50)
        self._Oip = design.Omega_inv_Psi
        self._in = _Family(self.dt * L0, design)  # Eq. (3-46)
        self._out = _Family(float(design.B[1, 0]) * L0, design)  # Eq. (3-51)
        # the input rows at the output family's answer: A_in eta_out = C_in x - P lam_out
        self._P = tuple(tuple(float(v) for v in row) for row in self._in.A @ self._out.M)

    def _output_bounds(self, x, x_prev):
        """(upper, -lower) of b_1 L0 eta at this sample: Eqs. (3-47)-(3-51), as error_output_constraints."""
        lo, hi = self.e_limits
        start = (x_prev[2], x_prev[0], x_prev[1]) if self.barrier_time is None else (x[2], x[0], x[1])
        for zk, h in zip(start, self._steps):  # Eq. (3-48)/(3-49), as derivative_bounds
            lo = (lo - zk) / h
            hi = (hi - zk) / h
        a = self._a1
        ax = a[0] * x[0] + a[1] * x[1] + a[2] * x[2]
        return hi - ax, -(lo - ax)

    def _hildreth(self, fam: _Family, b, cx, eta_scale):
        """Hildreth's sweeps, Eqs. (3-41)-(3-43), on this family's two rows, whose A eta_unc is ``cx``:
        (lam, iterations, converged)."""
        viol = [cx[0] - b[0], cx[1] - b[1]]
        if max(viol) <= 0.0:
            return [0.0, 0.0], 0, True  # the unconstrained optimum is feasible
        lam, _, it, converged = hildreth_sweeps(fam.H, [-viol[0], -viol[1]], fam.hd, fam.cn,
                                                self.tol * (1.0 + eta_scale()), self.max_iter)
        return lam, it, converged

    def step(self, x, x_prev, u_prev: float, udot_unc: float, input_active: bool, output_active: bool):
        """The :class:`StepOutcome` at augmented state ``x`` = [e', e'', e] (previous sample
        ``x_prev``), u(t_i - dt) = ``u_prev`` and the unconstrained u' = -K x ``udot_unc``.

        Returns None when no active row is violated by the unconstrained answer (u' = -K x,
        no QP), exactly as the general path.
        """
        x0, x1, x2 = x

        def rows(fam, b):  # (family, bounds, A eta_unc = C x)
            return fam, b, [C[0] * x0 + C[1] * x1 + C[2] * x2 for C in fam.C]

        inp = out = None
        if input_active and self.u_limits is not None:
            lo, hi = self.u_limits
            inp = rows(self._in, (hi - u_prev, -(lo - u_prev)))  # Eq. (3-46), the rows of _rows
        if output_active and self.e_limits is not None:
            out = rows(self._out, self._output_bounds(x, x_prev))
        active = [r for r in (inp, out) if r is not None]
        if not active or all(cx[i] <= b[i] for _, b, cx in active for i in (0, 1)):
            return None  # no active row, or Eq. (3-28) is feasible: no QP

        scale = []

        def eta_scale():  # max |eta_unc|, for the stopping rule; formed only when a QP sweeps
            if not scale:
                scale.append(float(np.abs(self._Oip @ np.asarray(x, dtype=float)).max()))
            return scale[0]

        solves = []

        def solve(fam, b, cx):
            lam, it, ok = self._hildreth(fam, b, cx, eta_scale)
            solves.append((it, ok))
            return fam, lam, ok

        # output rows first, the input rows take priority (solve_with_input_priority)
        fam, lam, ok = solve(*(out or inp))
        if out is not None and inp is not None:
            _, b_in, cx_in = inp
            P = self._P
            # the input rows at the output answer: A_in eta = C_in x - P lam
            if not ok or any(cx_in[i] - (P[i][0] * lam[0] + P[i][1] * lam[1]) - b_in[i]
                             > VIOLATION_RTOL * (1.0 + abs(b_in[i])) for i in (0, 1)):
                fam, lam, ok = solve(*inp)
        udot = udot_unc - (fam.w[0] * lam[0] + fam.w[1] * lam[1])  # u' = L0 eta, Eqs. (3-30), (3-38)
        if ok and math.isfinite(udot):
            return StepOutcome(udot, False, tuple(solves))
        return StepOutcome(udot_unc, True, tuple(solves))
