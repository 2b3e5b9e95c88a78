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

from ffsms_drake.mpc import LaguerreMPCDesign
from ffsms_drake.mpc_constraints import check_error_design
from ffsms_drake.qp import hildreth_sweeps

__all__ = ["ConstrainedStep", "StepOutcome"]

# the tolerance of mpc_constraints._violates: an output answer may exceed an input row by this
_VIOLATION_RTOL = 1e-12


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

    __slots__ = ("C", "H", "hd", "cn", "w", "M")

    def __init__(self, g: np.ndarray, design: LaguerreMPCDesign):
        A_cons = np.vstack([g, -g])  # the row order of mpc_constraints._rows: upper, then lower
        M = design.Omega_inv @ A_cons.T  # Eq. (3-38): eta = eta_unc - M lam
        H = A_cons @ M  # Eq. (3-41)
        self.C = tuple(tuple(float(v) for v in row) for row in -(A_cons @ design.Omega_inv_Psi))
        self.H = tuple(tuple(float(v) for v in row) for row in H)
        self.hd = (float(H[0, 0]), float(H[1, 1]))
        self.cn = tuple(float(v) for v in np.sqrt(np.einsum("ij,ij->j", M, M)))  # |d eta / d lam_i|
        self.w = tuple(float(v) for v in design.L0[0] @ M)  # d u' / d lam
        self.M = M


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
        self.tol, self.max_iter = float(tol), int(max_iter)
        L0 = np.asarray(design.L0[0], dtype=float)
        self._a1 = tuple(float(v) for v in design.A[1])  # row e'' of the model, Eq. (3-50)
        self._Oip = design.Omega_inv_Psi
        self._in = _Family(self.dt * L0, design)  # Eq. (3-46)
        self._out = _Family(float(design.B[1, 0]) * L0, design)  # Eq. (3-51)
        # the input rows at the output family's answer: A_in eta_out = C_in x - P lam_out
        self._P = tuple(tuple(float(v) for v in row)
                        for row in np.vstack([self.dt * L0, -self.dt * L0]) @ self._out.M)

    def _output_bounds(self, x, x_prev):
        """(upper, -lower) of b_1 L0 eta at this sample: Eqs. (3-47)-(3-51), as error_output_constraints."""
        lo, hi = self.e_limits
        if self.barrier_time is None:
            start, steps = (x_prev[2], x_prev[0], x_prev[1]), (self.dt,) * 3
        else:
            h = self.barrier_time
            start, steps = (x[2], x[0], x[1]), (3.0 * h, h, h / 3.0)
        for zk, h in zip(start, steps):  # Eq. (3-48)/(3-49), as derivative_bounds
            lo = (lo - zk) / h
            hi = (hi - zk) / h
        a = self._a1
        ax = a[0] * x[0] + a[1] * x[1] + a[2] * x[2]
        return hi - ax, -(lo - ax)

    def _hildreth(self, fam: _Family, b, x, eta_scale):
        """Hildreth's sweeps, Eqs. (3-41)-(3-43), on this family's two rows: (lam, iterations, converged)."""
        C = fam.C
        viol = [C[i][0] * x[0] + C[i][1] * x[1] + C[i][2] * x[2] - b[i] for i in (0, 1)]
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
        fams = []
        b_in = b_out = None
        if input_active and self.u_limits is not None:
            lo, hi = self.u_limits
            b_in = (hi - u_prev, -(lo - u_prev))  # Eq. (3-46), the rows of _rows
            fams.append((self._in, b_in))
        if output_active and self.e_limits is not None:
            b_out = self._output_bounds(x, x_prev)
            fams.append((self._out, b_out))
        if not fams:
            return None
        if all(C[0] * x[0] + C[1] * x[1] + C[2] * x[2] <= b[i]
               for fam, b in fams for i, C in enumerate(fam.C)):
            return None  # Eq. (3-28) is feasible: no QP

        scale = []

        def eta_scale():  # max |eta_unc|, for the stopping rule; formed only when a QP sweeps
            if not scale:
                scale.append(float(np.abs(self._Oip @ np.asarray(x, dtype=float)).max()))
            return scale[0]

        solves = []
        if b_out is not None:  # output rows first, the input rows take priority (solve_with_input_priority)
            lam, it, ok = self._hildreth(self._out, b_out, x, eta_scale)
            solves.append((it, ok))
            use = (self._out, lam, ok)
            if b_in is not None:
                switch = not ok
                if ok:
                    C, P = self._in.C, self._P
                    for i in (0, 1):
                        a_eta = C[i][0] * x[0] + C[i][1] * x[1] + C[i][2] * x[2] - (P[i][0] * lam[0] + P[i][1] * lam[1])
                        if a_eta - b_in[i] > _VIOLATION_RTOL * (1.0 + abs(b_in[i])):
                            switch = True
                if switch:
                    lam, it, ok = self._hildreth(self._in, b_in, x, eta_scale)
                    solves.append((it, ok))
                    use = (self._in, lam, ok)
        else:
            lam, it, ok = self._hildreth(self._in, b_in, x, eta_scale)
            solves.append((it, ok))
            use = (self._in, lam, ok)
        fam, lam, ok = use
        udot = udot_unc - (fam.w[0] * lam[0] + fam.w[1] * lam[1])  # u' = L0 eta, Eqs. (3-30), (3-38)
        if ok and math.isfinite(udot):
            return StepOutcome(udot, False, tuple(solves))
        return StepOutcome(udot_unc, True, tuple(solves))
