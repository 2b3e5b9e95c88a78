"""The fast part of a singular-perturbation composite controller for flexible joints.

Spong's composite law for flexible joints: tau = tau_s + tau_f, with tau_s the rigid (slow) law
computed on the link-side signals and tau_f = -K_v (theta' - q') a damping of the springs'
deflection rate, which makes the fast (spring) subsystem a damped oscillator whatever the rigid
law is; on the slow manifold theta' = q' and tau_f vanishes, so the rigid design is kept.

That holds for a constant torque only: while tau_s changes, the springs' deflection on the slow
manifold is tau_s / k (the spring transmits the rigid law's torque), its rate tau_s' / k, and the
plain term damps that too, a torque lag the rigid design does not have. With the stiffness given
the fast term damps the deflection rate about the slow manifold's,
tau_f = -K_v (theta' - q' - tau_s' / k), tau_s' by a first-order derivative filter.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class DeflectionDamping(LeafSystem):
    """tau = tau_rigid - K_v (theta' - q' [- tau_rigid' / k]), per joint.

    .. pydrake_system::

        name: DeflectionDamping
        input_ports:
        - tau_rigid
        - flexible_measured
        output_ports:
        - tau

    ``tau_rigid`` (n, N m): the rigid law's torque. ``flexible_measured``: a flexible plant's
    signals (``MeasuredLayout(n, mode, motors=True)``: q' and the motor rates theta', rad/s).
    ``tau`` (n, N m). No state without ``stiffness``; with it, the derivative filter's state x
    (n, N m), x' = (tau_rigid - x) / T, tau_rigid' ~ (tau_rigid - x) / T, x = tau_rigid at the start.
    Args: ``layout`` (that layout), ``k_v`` (n gains, N m s/rad), ``stiffness`` (n, N m/rad, the
    joints' k; ``inf``: a rigid joint; None: the plain term), ``filter_time`` (T, s).
    """

    def __init__(self, layout, k_v, stiffness=None, filter_time: float = 1.0 / 256.0):
        super().__init__()
        self._k_v = np.asarray(k_v, float)
        n = layout.n
        if self._k_v.shape != (n,):
            raise ValueError(f"k_v must have {n} entries, got {self._k_v.shape}")
        self._qdot, self._motor_rate = layout.qdot, layout.theta_mdot
        self._tau = self.DeclareVectorInputPort("tau_rigid", n)
        self._y = self.DeclareVectorInputPort("flexible_measured", layout.size)
        self._compliance = None
        if stiffness is not None:
            k = np.asarray(stiffness, float)
            if k.shape != (n,) or not np.all(k > 0) or not filter_time > 0:
                raise ValueError(f"stiffness must have {n} entries > 0 and filter_time be > 0, got {k}, {filter_time}")
            self._compliance, self._T = 1.0 / k, float(filter_time)  # 1 / inf = 0: a rigid joint
            self.DeclareContinuousState(n)
            self.DeclareInitializationUnrestrictedUpdateEvent(self._start_filter)
        self.DeclareVectorOutputPort("tau", BasicVector(n), self._calc)

    def _rate(self, context):
        """The filtered tau_rigid' (N m/s)."""
        x = context.get_continuous_state_vector().CopyToVector()
        return (self._tau.Eval(context) - x) / self._T

    def _start_filter(self, context, state):
        state.get_mutable_continuous_state().SetFromVector(self._tau.Eval(context))

    def DoCalcTimeDerivatives(self, context, derivatives):
        """The derivative filter's x' = (tau_rigid - x) / T (N m/s)."""
        if self._compliance is not None:  # the plain term has no state
            derivatives.SetFromVector(self._rate(context))

    def _calc(self, context, output):
        y = self._y.Eval(context)
        rate = y[self._motor_rate] - y[self._qdot]
        if self._compliance is not None:
            rate = rate - self._compliance * self._rate(context)
        output.SetFromVector(self._tau.Eval(context) - self._k_v * rate)


__all__ = ["DeflectionDamping"]
