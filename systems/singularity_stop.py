"""The dynamic-singularity stop of the Cartesian torque laws, through the Simulator's monitor.

A Cartesian law divides by its task Jacobian J*: near a dynamic singularity its torques grow as
1 / det J* and the run is meaningless. The law does not raise from its calc method; instead:

- its measure is det J* (a square J*; signed) or the manipulability sqrt(det(J* J*^T)), taken as
  sigma_0 * measure with sigma_0 the sign at the start (:class:`SingularitySign`, a discrete state
  set by an initialization event, fed to the law; 0, "not known", takes |measure|): it stays
  above the threshold exactly while the run is allowed to go on, and it cannot jump from one side
  of det J* = 0 to the other unseen;
- the law's output ``tau_and_shortfall`` carries, after the torque, the shortfall rate
  max(0, threshold - sigma_0 * measure), computed with the torque (no second evaluation); a Drake
  Integrator (C++; a DiscreteTimeIntegrator for a sampled law) turns it into the shortfall s,
  zero as long as every integrator stage is clear of the threshold, so it changes nothing else in
  a run until the measure dips below it;
- :meth:`SingularityStop.singularity_status` is what the monitor calls at every step's end: a
  ``ReachedTermination`` naming the time and configuration once s is above the tolerance, i.e. at
  the end of the step in which an integrator stage first went below the threshold. A step end
  alone would miss both failures seen at fixed steps: the measure dipping and coming back between
  two step ends (planar4's path through the stretched arm at 1/128 s: manipulability 0.041 and
  0.048 at two step ends, 0.032 at a stage between, threshold 0.035), and det J* jumping clean over
  zero (|det J*| 0.116 at one step end, 0.690 at the next on S1's path to (-3.5, 2.5, 150 deg) at
  1/128 s). A witness function isolating the crossing within the step was tried and left out: it
  cost 3 % of Scenario 1's PD + MPC run (a Python call and a context copy at every step) for a
  stop time finer than one step.

While an integrator stage of that last step is below the threshold the law outputs zero torque
rather than 1 / det J*-sized values that would turn the step into NaN.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, InputPortIndex, LeafSystem
from pydrake.systems.primitives import Demultiplexer, DiscreteTimeIntegrator, Integrator

from ffsms_drake.common.checks import positive

#: |s| (threshold x s) above which the stop fires: a dip of the whole threshold lasting 1e-12 s;
#: any stage really below the threshold adds far more (its weight x step x depth)
SHORTFALL_TOLERANCE = 1e-12


class BelowThreshold(Exception):
    """Raised inside a law's torque calculation (and caught there) at a stage below the threshold."""


class SingularitySign(LeafSystem):
    """sigma_0, the sign of each singularity measure at the start of a run (+1 for a zero measure).

    .. pydrake_system::

        name: SingularitySign
        input_ports:
        - measure
        output_ports:
        - sigma_0

    Discrete state: sigma_0 (k), 0 until the Simulator's initialization event reads ``measure``;
    the output depends on the state alone (no feedthrough), so it is computed once a run.
    """

    def __init__(self, size: int):
        super().__init__()
        self._measure = self.DeclareVectorInputPort("measure", size)
        self._sigma = self.DeclareDiscreteState(np.zeros(size))
        self.DeclareInitializationDiscreteUpdateEvent(self._initial_sign)
        self.DeclareStateOutputPort("sigma_0", self._sigma)

    def _initial_sign(self, context, discrete_state):
        discrete_state.set_value(self._sigma, np.where(self._measure.Eval(context) < 0.0, -1.0, 1.0))
        return EventStatus.Succeeded()


class SingularityStop:
    """Mixin for a Cartesian LeafSystem law: the stop's ports and the monitor's status.

    The law calls :meth:`_declare_singularity_stop` in its constructor after its own ports and
    implements ``_torque_and_rate(context) -> (tau, rate)`` (a single law: a sequence of n floats and
    the float of :func:`shortfall_rate_one`; an ensemble: arrays from :func:`shortfall_rate`),
    ``_signed_measure(context)`` (the measure(s) at its inputs, signed) and
    ``_singularity_message(context, measure)``; it reads sigma_0 (k) from an input of its own.

    Ports it adds: input ``shortfall`` (k, the integrated shortfall, threshold x s), outputs
    ``tau_and_shortfall`` (n + k) and ``singularity_measure`` (k, signed). Numeric parameter it adds
    (in the Context, so a sweep's sample sets its own in a reused diagram): the threshold (1, the
    measure's unit), default ``singularity_threshold``; :meth:`set_singularity_threshold` sets it
    and :meth:`threshold` reads it.
    """

    @property
    def stops_at_singularity(self) -> bool:
        """Whether this law has the stop (Cartesian space): ``closed_loop.run_loop`` installs the monitor."""
        return getattr(self, "n_stop", 0) > 0

    def _declare_singularity_stop(self, n_tau: int, size: int, own_threshold: bool = True) -> None:
        """Declare the stop's ports and (``own_threshold``) the threshold parameter; a law that reads
        its threshold from an input instead overrides :meth:`threshold`."""
        self.n_tau, self.n_stop = int(n_tau), int(size)
        self._threshold_index = (self.DeclareNumericParameter(BasicVector([float(self.singularity_threshold)]))
                                 if own_threshold else None)
        # the law's own inputs, not the shortfall it feeds
        inputs = {self.input_port_ticket(InputPortIndex(i)) for i in range(self.num_input_ports())}
        self.shortfall_port = self.DeclareVectorInputPort("shortfall", size)
        self.DeclareVectorOutputPort("tau_and_shortfall", BasicVector(n_tau + size), self._calc_tau_and_shortfall,
                                     prerequisites_of_calc=inputs)
        self.singularity_measure_port = self.DeclareVectorOutputPort(
            "singularity_measure", BasicVector(size), lambda c, o: o.SetFromVector(self._signed_measure(c)),
            prerequisites_of_calc=inputs)

    def threshold(self, context) -> float:
        """The threshold in this law's ``context`` (its numeric parameter)."""
        return context.get_numeric_parameter(self._threshold_index).GetAtIndex(0)

    def set_singularity_threshold(self, context, value: float) -> None:
        """Put the threshold ``value`` (> 0, finite) in this law's ``context`` (a law with a threshold
        parameter of its own; the thesis arm's closed forms take theirs from their controller)."""
        if self._threshold_index is None:
            raise TypeError(f"{type(self).__name__} reads its threshold from its inputs: set it on its controller")
        context.get_mutable_numeric_parameter(self._threshold_index).SetAtIndex(
            0, positive("singularity_threshold", value))

    def _worst_shortfall(self, context) -> float:
        s = self.shortfall_port.Eval(context)
        return abs(s[0]) if self.n_stop == 1 else float(np.max(np.abs(s)))

    def _calc_tau_and_shortfall(self, context, output):
        tau, rate = self._torque_and_rate(context)
        output.SetFromVector(np.concatenate([tau, rate]) if self.n_stop > 1 else [*tau, rate])

    def singularity_status(self, context) -> EventStatus:
        """``ReachedTermination`` with the stop's message once the shortfall at this law's ``context``
        is above the tolerance, else ``DidNothing``."""
        s = self._worst_shortfall(context)
        # no shortfall (every stage clear, the whole run but its last step): no threshold to read
        if not (s > 0.0 and s > SHORTFALL_TOLERANCE * self.threshold(context)):
            return EventStatus.DidNothing()
        return EventStatus.ReachedTermination(self, self._singularity_message(context, np.abs(self._signed_measure(context))))


def shortfall_rate(threshold: float, sigma, measure) -> np.ndarray:
    """max(0, threshold - sigma_0 measure) per member, the stop's integrand (|measure| where sigma_0 is 0)."""
    m = np.asarray(measure, float)
    return np.maximum(0.0, threshold - np.where(np.asarray(sigma) == 0.0, np.abs(m), np.asarray(sigma) * m))


def shortfall_rate_one(threshold: float, sigma: float, measure: float) -> float:
    """:func:`shortfall_rate` of a single law, in floats (it runs at every integrator stage)."""
    r = threshold - (abs(measure) if sigma == 0.0 else sigma * measure)
    return r if r > 0.0 else 0.0


def wire_singularity_stop(builder, law, time_step: float | None = None, sigma_input=None):
    """Add the stop's Demultiplexer, shortfall integrator and :class:`SingularitySign` for ``law``
    (already in ``builder``) and return the torque output port. ``time_step``: a sampled law's
    period (a forward-Euler sum at the samples, so the law is not evaluated between them), else
    None (exact integral); ``sigma_input``: the input port sigma_0 goes to (default the law's
    ``sigma_0``; a law with stacked inputs takes it through its Multiplexer)."""
    sign = builder.AddNamedSystem(f"{law.get_name()}_sigma_0", SingularitySign(law.n_stop))
    builder.Connect(law.GetOutputPort("singularity_measure"), sign.GetInputPort("measure"))
    builder.Connect(sign.GetOutputPort("sigma_0"), sigma_input if sigma_input is not None else law.GetInputPort("sigma_0"))
    demux = builder.AddNamedSystem(f"{law.get_name()}_split", Demultiplexer([law.n_tau, law.n_stop]))
    integ = builder.AddNamedSystem(f"{law.get_name()}_shortfall", Integrator(law.n_stop) if time_step is None
                                   else DiscreteTimeIntegrator(law.n_stop, time_step))
    builder.Connect(law.GetOutputPort("tau_and_shortfall"), demux.get_input_port(0))
    builder.Connect(demux.get_output_port(1), integ.get_input_port())
    builder.Connect(integ.get_output_port(), law.GetInputPort("shortfall"))
    return demux.get_output_port(0)


__all__ = ["BelowThreshold", "SHORTFALL_TOLERANCE", "SingularitySign", "SingularityStop", "shortfall_rate",
           "shortfall_rate_one", "wire_singularity_stop"]
