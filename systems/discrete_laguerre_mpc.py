"""The discrete-time Laguerre MPC of Wang Chapter 3 (``ffsms_drake.mpc.discrete_laguerre``) as a
sampled Drake system, beside the sampled continuous-time one (``systems/laguerre_mpc.py``)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.constraints import Limits
from ffsms_drake.mpc.discrete_laguerre import (
    DiscreteLaguerreMPCDesign,
    check_incremental_error_design,
    cumulative_input_constraints,
    input_constraints,
)
from ffsms_drake.mpc.qp import hildreth
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, per_axis_designs, per_axis_vector

__all__ = ["DiscreteLaguerreMPCController", "QP_STATS_FIELDS"]


class DiscreteLaguerreMPCController(LeafSystem):
    """Sampled discrete-time Laguerre MPC (Wang Chapter 3), one single-input design per axis.

    .. pydrake_system::

        name: DiscreteLaguerreMPCController
        input_ports:
        - x_m
        output_ports:
        - u
        - qp_stats

    Each axis j runs ``designs[j]``, a design on Wang's augmented model of the
    zero-order-hold error model (``ffsms_drake.mpc.discrete_laguerre.error_model_discrete_design``):
    x_j(k) = [Delta e_j(k), Delta e_j'(k), e_j(k)] with Delta z(k) = z(k) - z(k - 1), input
    Delta u_j. That model is exact for this controller, which holds u between samples, and its
    state is formed exactly from two consecutive samples of the input port (no derivative is
    estimated); it is the discrete counterpart of the continuous design's [e', e'', e] with u',
    an integrator in the loop in both. At every sample t_k = k dt (from t = 0):

    1. x_j = [e_j(t_k) - e_j(t_{k-1}), e_j'(t_k) - e_j'(t_{k-1}), e_j(t_k)]; at the first sample
       the differences are 0 (x_m(t_{-1}) taken equal to x_m(t_0));
    2. Delta u_j = -K_j x_j (K_j = L(0)^T Omega^-1 Psi, the receding-horizon law); if limits are
       active on the axis and the unconstrained eta_j = -Omega^-1 Psi x_j violates one of their
       rows over the first ``constraint_samples`` samples (amplitude rows on
       u(k + i) = u(k - 1) + sum_{l <= i} L(l)^T eta, increment rows on L(i)^T eta; Wang's
       ``Mdu`` and its cumulative sum), the QP min eta^T Omega eta + 2 eta^T Psi x_j subject
       to them is solved by Hildreth's procedure (``ffsms_drake.mpc.qp.hildreth``) and
       Delta u_j = L(0)^T eta;
    3. u_j(t_k) = u_j(t_{k-1}) + Delta u_j, held until t_{k+1}. When a family is active its
       limits are enforced on the result by clipping (Delta u first, then u), which only
       removes the solver's tolerance unless the rows are infeasible (both families active
       and u(t_{k-1}) farther outside the amplitude limits than one allowed increment: the
       QP does not converge, the fallback below applies and the amplitude limits win).

    When no row is violated (in particular without limits) Delta u_j is exactly -K_j x_j.

    Fallback: if the QP does not converge or its answer is not finite, the unconstrained
    Delta u_j is used and clipped as in step 3; if u_j would still not be finite it is held.
    Each such axis-sample is counted in ``fallbacks``.

    Ports:
        x_m (input, size 2m): [e_1..e_m, e_1'..e_m'], error and its rate (units of e, e per s).
        u (output, size m): u_MPC (units of e per s^2), a discrete state held between samples.
        qp_stats (output, size 5): cumulative [solves, total_iterations, max_iterations,
            nonconverged, fallbacks] (``QP_STATS_FIELDS``, as the continuous controller).

    Discrete state (groups): 0: u (m); 1: memory [e(t_{k-1}) (m), e'(t_{k-1}) (m), started (1)];
    2: qp_stats (5).

    Args:
        designs: one DiscreteLaguerreMPCDesign per axis (or a single design for one axis), each
            single-input on x = [Delta e, Delta e', e] (``check_incremental_error_design``).
        dt: sample period (s); None (default) takes the designs' Ts, which must then be
            recorded and equal; a dt that differs from a recorded Ts is an error (the design's
            model is the discretisation at its Ts).
        input_limits: limits on u per axis (``ffsms_drake.mpc.constraints.Limits``, with its
            time windows), or None.
        increment_limits: limits on Delta u per sample and axis (a ``Limits``), or None.
        constraint_samples: the number of samples k, ..., k + constraint_samples - 1 the limits
            are imposed on (Wang's constraint horizon), >= 1.
        hildreth_tol: Hildreth's stopping tolerance (relative, see ``hildreth``).
        hildreth_max_iter: Hildreth's sweep limit.
        u_initial: u at t = 0^- (m entries, default 0).
    """

    def __init__(
        self,
        designs: DiscreteLaguerreMPCDesign | Sequence[DiscreteLaguerreMPCDesign],
        *,
        dt: float | None = None,
        input_limits: Limits | None = None,
        increment_limits: Limits | None = None,
        constraint_samples: int = 1,
        hildreth_tol: float = 1e-10,
        hildreth_max_iter: int = 1000,
        u_initial=None,
    ):
        super().__init__()
        designs = per_axis_designs(designs, DiscreteLaguerreMPCDesign)
        for d in designs:
            check_incremental_error_design(d)
        m = len(designs)
        dt = self._sample_period(designs, dt)
        for name, lim in (("input_limits", input_limits), ("increment_limits", increment_limits)):
            if lim is not None:
                if not isinstance(lim, Limits):
                    raise ValueError(f"{name} must be a Limits or None")
                if lim.size != m:
                    raise ValueError(f"{name} has {lim.size} axes, designs have {m}")
        if (isinstance(constraint_samples, (bool, np.bool_))
                or not isinstance(constraint_samples, (int, np.integer)) or constraint_samples < 1):
            raise ValueError(
                f"constraint_samples must be an integer >= 1, got {constraint_samples!r}")
        u0 = per_axis_vector("u_initial", u_initial, m)

        self._designs = designs
        self._m = m
        self._dt = dt
        self._input_limits = input_limits
        self._increment_limits = increment_limits
        self._samples = int(constraint_samples)
        self._tol = float(hildreth_tol)
        self._max_iter = int(hildreth_max_iter)
        self._K = [tuple(float(k) for k in d.K[0]) for d in designs]  # (Delta e, Delta e', e)

        self._x_port = self.DeclareVectorInputPort("x_m", BasicVector(2 * m))
        self._u_index = self.DeclareDiscreteState(u0)
        self._mem_index = self.DeclareDiscreteState(np.zeros(2 * m + 1))
        self._stats_index = self.DeclareDiscreteState(np.zeros(len(QP_STATS_FIELDS)))
        self.DeclareStateOutputPort("u", self._u_index)
        self.DeclareStateOutputPort("qp_stats", self._stats_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=dt, offset_sec=0.0, update=self._update)

    @staticmethod
    def _sample_period(designs, dt) -> float:
        recorded = {d.Ts for d in designs}
        if dt is None:
            if None in recorded or len(recorded) != 1:
                raise ValueError("dt=None needs every design to record the same Ts")
            return float(recorded.pop())
        dt = positive("dt", dt)
        for Ts in recorded:
            if Ts is not None and Ts != dt:
                raise ValueError(f"dt={dt} differs from a design's Ts={Ts}")
        return dt

    @property
    def designs(self) -> tuple:
        """The per-axis designs."""
        return self._designs

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return self._dt

    @property
    def input_limits(self) -> Limits | None:
        """Limits on u, or None."""
        return self._input_limits

    @property
    def increment_limits(self) -> Limits | None:
        """Limits on Delta u, or None."""
        return self._increment_limits

    @property
    def constraint_samples(self) -> int:
        """Number of samples the limits are imposed on."""
        return self._samples

    def _update(self, context, discrete_state):
        m = self._m
        t = context.get_time()
        xm = self._x_port.Eval(context).tolist()
        u_view = discrete_state.get_mutable_vector(self._u_index).get_mutable_value()
        mem_view = discrete_state.get_mutable_vector(self._mem_index).get_mutable_value()
        u_prev, mem = u_view.tolist(), mem_view.tolist()
        e, ed = xm[:m], xm[m:]
        if mem[2 * m] > 0.5:
            de = [e[j] - mem[j] for j in range(m)]
            ded = [ed[j] - mem[m + j] for j in range(m)]
        else:  # first sample: the plant taken at rest before t = 0
            de = ded = [0.0] * m
        amp = self._input_limits is not None and self._input_limits.active(t)
        inc = self._increment_limits is not None and self._increment_limits.active(t)
        if not (amp or inc):  # the common sample: Delta u = -K x on every axis
            u_new = [u - (k0 * a + k1 * b + k2 * c)
                     for u, (k0, k1, k2), a, b, c in zip(u_prev, self._K, de, ded, e)]
            if math.isfinite(sum(u_new)):
                u_view[:] = u_new
                mem_view[:] = [*e, *ed, 1.0]
                return
        stats = discrete_state.get_mutable_vector(self._stats_index).get_mutable_value()
        u_new = [0.0] * m
        for j in range(m):
            k0, k1, k2 = self._K[j]
            du = -(k0 * de[j] + k1 * ded[j] + k2 * e[j])
            fell_back = False
            if amp or inc:
                du, fell_back = self._constrained_du(j, (de[j], ded[j], e[j]), u_prev[j], du, amp,
                                                     inc, stats)
            if inc or (fell_back and self._increment_limits is not None):
                du = min(max(du, self._increment_limits.lower[j]), self._increment_limits.upper[j])
            uj = u_prev[j] + du
            if amp or (fell_back and self._input_limits is not None):
                uj = min(max(uj, self._input_limits.lower[j]), self._input_limits.upper[j])
            if not math.isfinite(uj):
                uj = u_prev[j]
                fell_back = True
            if fell_back:
                stats[4] += 1
            u_new[j] = uj
        u_view[:] = u_new
        mem_view[:] = [*e, *ed, 1.0]

    def _constrained_du(self, j, x, u_prev_j, du_unc, amp, inc, stats):
        """Delta u on axis j with the active families; returns (Delta u, fell_back)."""
        d = self._designs[j]
        if not math.isfinite(sum(x) + u_prev_j):
            return du_unc, True
        rows = []
        if amp:
            lim = self._input_limits
            rows.append(cumulative_input_constraints(d, [u_prev_j], lim.lower[j], lim.upper[j],
                                                     self._samples))
        if inc:
            lim = self._increment_limits
            rows.append(input_constraints(d, lim.lower[j], lim.upper[j], self._samples))
        A_cons = np.vstack([r[0] for r in rows])
        b = np.concatenate([r[1] for r in rows])
        if A_cons.shape[0] == 0:  # only infinite bounds
            return du_unc, False
        r = hildreth(d.Omega, d.Psi @ np.array(x), A_cons, b, tol=self._tol,
                     max_iter=self._max_iter, E_inv=d.Omega_inv)
        if r.status == "unconstrained":  # no row violated: the unconstrained law, no QP solved
            return du_unc, False
        stats[0] += 1
        stats[1] += max(r.iterations, 0)
        stats[2] = max(stats[2], r.iterations)
        if not r.converged:
            stats[3] += 1
        du = float(d.L0[0] @ r.eta)
        if not r.converged or not math.isfinite(du):
            return du_unc, True
        return du, False
