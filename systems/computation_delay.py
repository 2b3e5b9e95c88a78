"""The computation delay of a sampled controller: its command applied late (issue #28, item 4)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive

__all__ = ["DELAY_MODES", "ComputationDelay"]

#: ``controller.nmpc.delay``: none (the command applied at t_k, what a run assumed before), the
#: measured solve time, or one sample.
DELAY_MODES = ("none", "solve_time", "sample")


class ComputationDelay(LeafSystem):
    """The command u_k computed at t_k = k ``period`` reaches the plant only at t_k + delay.

    .. pydrake_system::

        name: ComputationDelay
        input_ports:
        - command
        - solve_time
        output_ports:
        - applied

    Modes:

    * ``sample``: the command held one period, applied(t) = u_{k-1} on [t_k, t_{k+1}) (the
      classical remedy for a solve that may take up to a period: apply at t_{k+1} what was
      computed from x_k). Exactly command(t - period) after the first period.
    * ``solve_time``: applied(t) = u_{k-1} on [t_k, t_k + s_k), u_k on [t_k + s_k, t_{k+1}), with
      s_k the wall time the controller measured for the solve at t_k (its ``solve_time`` output,
      entry 1), capped at the period (a longer solve would in reality miss the next sample as well;
      the run's metrics count those solves). The switch is a function of the context's time, so an
      integrator stage inside [t_k, t_{k+1}) sees the torque that was on the actuator then; with a
      fixed step the switch is resolved to the integrator's stages, not isolated exactly.

    At t_k the periodic update reads the controller's output before the controller's own update
    (Drake evaluates every discrete update of a time on the state before it), i.e. u_{k-1}.

    Ports:
        command (input, n, N m): the controller's held torque (``NonlinearMPCController.tau``).
        solve_time (input, 3): the controller's ``solve_time`` output [samples, s_k (s), solved];
            read in ``solve_time`` mode only.
        applied (output, n, N m): the torque the actuator receives.

    Discrete state: [u_{k-1} (n, N m), t_k (1, s)].

    Args:
        n: the number of joints.
        period: the controller's sample period, s.
        mode: ``sample`` or ``solve_time`` (``none`` is no system at all).
        u_initial: the torque before the first sample (n, N m; default 0), the controller's.
    """

    def __init__(self, n: int, period: float, mode: str, u_initial=None):
        super().__init__()
        if mode not in DELAY_MODES[1:]:
            raise ValueError(f"mode must be one of {', '.join(DELAY_MODES[1:])}, got {mode!r}")
        self.period = positive("period", period)
        self.mode = mode
        self._n = int(n)
        u0 = np.zeros(self._n) if u_initial is None else np.asarray(u_initial, float).reshape(self._n)
        self._command = self.DeclareVectorInputPort("command", BasicVector(self._n))
        self._solve_time = self.DeclareVectorInputPort("solve_time", BasicVector(3))
        self._state = self.DeclareDiscreteState(np.concatenate([u0, [0.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self.period, offset_sec=0.0, update=self._latch)
        if mode == "sample":
            self.DeclareVectorOutputPort("applied", BasicVector(self._n), self._held,
                                         prerequisites_of_calc={self.xd_ticket()})
        else:
            self.DeclareVectorOutputPort("applied", BasicVector(self._n), self._switched,
                                         prerequisites_of_calc={self.xd_ticket(), self.time_ticket(),
                                                                self.all_input_ports_ticket()})

    def _latch(self, context, discrete_state):
        x = discrete_state.get_mutable_vector(self._state).get_mutable_value()
        x[:self._n] = self._command.Eval(context)
        x[self._n] = context.get_time()

    def _held(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._n])

    def _switched(self, context, output):
        x = context.get_discrete_state(self._state).get_value()
        s = float(self._solve_time.Eval(context)[1])
        # a solve of a period or more is a sample's delay (up to the next sample's update)
        late = not (s < self.period) or context.get_time() < x[self._n] + max(s, 0.0)
        output.SetFromVector(x[:self._n] if late else self._command.Eval(context))
