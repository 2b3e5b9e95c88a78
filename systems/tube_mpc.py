"""The tube MPC of ``ffsms_drake.mpc.tube`` as a sampled Drake system, with the ports of the discrete
Laguerre MPC (``systems/discrete_laguerre_mpc.py``) so that it drops into the same wiring."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.tube import TubeMPCDesign, solve_tube_step
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, per_axis_designs, per_axis_vector

__all__ = ["QP_STATS_FIELDS", "TubeMPCController"]


class TubeMPCController(LeafSystem):
    """Sampled tube MPC (constraint tightening, Chisci, Rossiter & Zappa 2001), one design per axis.

    .. pydrake_system::

        name: TubeMPCController
        input_ports:
        - x_m
        output_ports:
        - u
        - qp_stats

    Each axis j runs ``designs[j]`` (``ffsms_drake.mpc.tube.design_tube_mpc``) on Wang's incremental
    error model X_j = [Delta e_j, Delta e_j', e_j], formed exactly from two consecutive samples of
    the input port. At every sample t_k = k dt (from t = 0):

    1. X_j = [e_j(t_k) - e_j(t_{k-1}), e_j'(t_k) - e_j'(t_{k-1}), e_j(t_k)]; at the first sample the
       differences are 0 (the plant taken at rest before t = 0, as the disturbance set assumes),
       and the first sample's margins (the w_bar ones) apply;
    2. Delta u_j = -K_j X_j + c_0 with c from ``solve_tube_step``: the unconstrained c (0 with the
       default cost: the ancillary LQR law exactly, no QP) unless a tightened row binds, then
       Hildreth's QP;
    3. u_j(t_k) = u_j(t_{k-1}) + Delta u_j, held until t_{k+1}.

    Fallback: a QP that does not converge gives c = 0 (the ancillary law); a state or u that is not
    finite holds u. Each such axis-sample is counted in ``fallbacks``; never NaN.

    Ports:
        x_m (input, size 2m): [e_1..e_m, e_1'..e_m'], error and its rate (units of e, e per s).
        u (output, size m): u_MPC (units of e per s^2), a discrete state held between samples.
        qp_stats (output, size 5): cumulative [solves, total_iterations, max_iterations,
            nonconverged, fallbacks] (``QP_STATS_FIELDS``).

    Discrete state (groups): 0: u (m); 1: memory [e(t_{k-1}) (m), e'(t_{k-1}) (m), started (1)];
    2: qp_stats (5).

    Args:
        designs: one TubeMPCDesign per axis (or a single design for one axis).
        dt: sample period (s); None takes the designs' (which must agree); a dt that differs from
            theirs is an error (each design is the discretisation at its dt).
        u_initial: u at t = 0^- (m entries, default 0).
    """

    def __init__(self, designs: TubeMPCDesign | Sequence[TubeMPCDesign], *, dt: float | None = None,
                 u_initial=None):
        super().__init__()
        designs = per_axis_designs(designs, TubeMPCDesign)
        m = len(designs)
        periods = {d.dt for d in designs}
        if dt is None:
            if len(periods) != 1:
                raise ValueError("dt=None needs every design to have the same dt")
            dt = periods.pop()
        else:
            dt = positive("dt", dt)
            if any(p != dt for p in periods):
                raise ValueError(f"dt={dt} differs from a design's dt={sorted(periods)}")
        u0 = per_axis_vector("u_initial", u_initial, m)
        self._designs, self._m, self._dt = designs, m, float(dt)
        self._x_port = self.DeclareVectorInputPort("x_m", BasicVector(2 * m))
        self._u_index = self.DeclareDiscreteState(u0)
        self._mem_index = self.DeclareDiscreteState(np.zeros(2 * m + 1))
        self._stats_index = self.DeclareDiscreteState(np.zeros(len(QP_STATS_FIELDS)))
        self.DeclareStateOutputPort("u", self._u_index)
        self.DeclareStateOutputPort("qp_stats", self._stats_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._dt, offset_sec=0.0, update=self._update)

    @property
    def designs(self) -> tuple:
        """The per-axis designs."""
        return self._designs

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return self._dt

    def _update(self, context, discrete_state):
        m = self._m
        xm = self._x_port.Eval(context)
        # read the previous values from the context (the update's output need not start as a copy)
        u_prev_all = context.get_discrete_state(self._u_index).CopyToVector()
        mem = context.get_discrete_state(self._mem_index).CopyToVector()
        stats = context.get_discrete_state(self._stats_index).CopyToVector()
        u_out = u_prev_all.copy()
        first = not mem[2 * m] > 0.5
        e, ed = xm[:m], xm[m:]
        if first:
            de = ded = np.zeros(m)
        else:
            de, ded = e - mem[:m], ed - mem[m:2 * m]
        for j, d in enumerate(self._designs):
            X = np.array([de[j], ded[j], e[j]])
            u_prev = float(u_prev_all[j])
            if not (np.all(np.isfinite(X)) and math.isfinite(u_prev)):
                stats[4] += 1  # hold u: nothing sound to act on
                continue
            step = solve_tube_step(d, X, u_prev, first=first)
            if step.qp is not None:
                stats[0] += 1
                stats[1] += step.iterations
                stats[2] = max(stats[2], step.iterations)
                if step.status in ("fallback", "feasible"):  # Hildreth did not converge
                    stats[3] += 1
            if step.status == "fallback":
                stats[4] += 1
            u_new = u_prev + step.du
            if not math.isfinite(u_new):
                stats[4] += 1
                continue
            u_out[j] = u_new
        mem[:m], mem[m:2 * m], mem[2 * m] = e, ed, 1.0
        discrete_state.get_mutable_vector(self._u_index).SetFromVector(u_out)
        discrete_state.get_mutable_vector(self._mem_index).SetFromVector(mem)
        discrete_state.get_mutable_vector(self._stats_index).SetFromVector(stats)
