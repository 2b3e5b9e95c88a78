"""Model-based PD, PID and PD + MPC controllers in joint and Cartesian space (Chapter 4), for every robot.

One controller Diagram, :class:`ModelBasedController`: a torque law (``torque_laws``), the tracking
error and, for PID, its integral (a Drake Integrator, in C++). What differs between robots is the
law it is given: the thesis arm's closed forms (:class:`JointSpaceController`,
:class:`CartesianController`, their error from a Drake MatrixGain) or the general law on any
``ArmModel`` (:class:`FreeFloatingController`, its error from the law itself, which in spatial mode
is a rotation error). Ports, state and the singularity stop are the same for both.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import DiscreteTimeIntegrator, Integrator, MatrixGain, Multiplexer

from ffsms_drake.common.checks import positive
from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.systems.torque_laws import (
    DEFAULT_SINGULARITY_THRESHOLD,
    CartesianTorqueLaw,
    DynamicSingularityError,
    FreeFloatingTorqueLaw,
    JointSpaceTorqueLaw,
    free_floating_torque_law,
)
from ffsms_drake.systems.singularity_stop import wire_singularity_stop
from ffsms_drake.systems.tracking_error import TrackingError, tracking_error_matrix


class ModelBasedController(Diagram):
    """A torque law with its tracking error and optional integral, with the ports of a controller.

    .. pydrake_system::

        name: ModelBasedController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error
        - integral (only with K_I)

    - ``desired`` (3m): [x_d, x_d', x_d''] of the m tracked axes; ``measured``: the plant's
      measured vector (``model.signals.MeasuredLayout``; a joint-space general law reads [q, q']).
    - ``u_mpc`` (m): the MPC's auxiliary acceleration; ``tau`` (n): N m (N for a prismatic joint).
    - ``error`` (2m): [e, e'], for the MPC and the logs; ``integral`` (m): int e dt, the PID state.

    Continuous state: int e (m) for PID, else none. ``integral_time_step``: None integrates e
    exactly (a Drake Integrator); a period h (s) sums it by forward Euler, z_{k+1} = z_k + h e(t_k)
    (a Drake DiscreteTimeIntegrator, discrete state), for a controller sampled at h.
    A closed-form law (``inputs`` port) gets its error from a Drake MatrixGain
    (:class:`TrackingError`, in C++) and its inputs stacked by a Multiplexer; the general law
    computes its own error (an ``error`` output) and the integral integrates its first half.
    """

    def __init__(self, law, integral_time_step: float | None = None):
        super().__init__()
        if integral_time_step is not None:
            integral_time_step = positive("integral_time_step", integral_time_step)
        self.integral_time_step = integral_time_step
        self.law, self.use_mpc, self.space = law, law.use_mpc, law.space
        self._closed_form = hasattr(law, "set_model_vector")  # the thesis arm's closed forms: model in the Context
        m = law.m
        builder = DiagramBuilder()
        builder.AddNamedSystem("law", law)
        self._integrator = None
        if law.has_integral:
            self._integrator = builder.AddNamedSystem("integral", Integrator(m) if integral_time_step is None
                                                      else DiscreteTimeIntegrator(m, integral_time_step))
        if law.HasInputPort("inputs"):  # a closed-form law: one stacked input, the error in C++
            stack = builder.AddNamedSystem("law_inputs", Multiplexer(law.input_sizes))
            builder.Connect(stack.get_output_port(0), law.GetInputPort("inputs"))
            err = builder.AddNamedSystem("tracking_error", TrackingError(law.space))
            for i, name in enumerate(("desired", "measured")):
                builder.ConnectInput(builder.ExportInput(stack.get_input_port(i), name), err.GetInputPort(name))
            if self._integrator is not None:
                builder.Connect(err.GetOutputPort("position_error"), self._integrator.get_input_port())
                builder.Connect(self._integrator.get_output_port(), stack.get_input_port(2))
            if law.use_mpc:
                builder.ExportInput(stack.get_input_port(2 + law.has_integral), "u_mpc")  # before sigma_0
            error = err.GetOutputPort("error")
        else:  # the general law: its own ports, its own error (a rotation error in spatial mode)
            for name in ("desired", "measured") + (("u_mpc",) if law.use_mpc else ()) + \
                    (("theta_hat",) if law.HasInputPort("theta_hat") else ()):
                builder.ExportInput(law.GetInputPort(name), name)
            error = law.GetOutputPort("error")
            if self._integrator is not None:
                # e is the first half of [e, e'], picked in C++
                pick = builder.AddNamedSystem("position_error", MatrixGain(np.eye(m, 2 * m)))
                builder.Connect(error, pick.get_input_port())
                builder.Connect(pick.get_output_port(), self._integrator.get_input_port())
                builder.Connect(self._integrator.get_output_port(), law.GetInputPort("integral"))
        # a Cartesian law's torque comes with the singularity stop's shortfall, integrated here in C++
        # (forward Euler at the law's samples when it is sampled: the law is not evaluated between them)
        tau = law.GetOutputPort("tau")
        if getattr(law, "stops_at_singularity", False):
            sigma = stack.get_input_port(stack.num_input_ports() - 1) if law.HasInputPort("inputs") else None
            tau = wire_singularity_stop(builder, law, integral_time_step, sigma)
        builder.ExportOutput(tau, "tau")
        builder.ExportOutput(error, "error")
        if self._integrator is not None:
            builder.ExportOutput(self._integrator.get_output_port(), "integral")
        builder.BuildInto(self)

    def set_model_parameters(self, context, params, h_cm: float = 0.0) -> None:
        """Put a closed-form law's model (FFSMSParameters; h_CM kg m^2/s, 0 for the Cartesian law,
        Eq. (4-18)) in this controller's ``context``."""
        if not self._closed_form:
            raise TypeError("the general law's model is its own FreeFloatingModel, not a parameter")
        if self.space == "cartesian" and float(h_cm) != 0.0:
            raise ValueError(f"the Cartesian closed-form law holds at h_CM = 0 only (Eq. (4-18)), got {h_cm}")
        v = self._model_vector(context)
        extra = float(h_cm) if self.space == "joint" else v[-1]  # the Cartesian law's threshold stays
        self._set_model_vector(context, self.law.model_vector(params, extra))

    def set_singularity_threshold(self, context, value: float) -> None:
        """Put the Cartesian law's singularity threshold (> 0) in this controller's ``context``."""
        if not getattr(self.law, "stops_at_singularity", False):
            raise TypeError("a joint-space law has no singularity threshold")
        if not self._closed_form:
            self.law.set_singularity_threshold(self.GetMutableSubsystemContext(self.law, context), value)
        else:
            v = self._model_vector(context)
            self._set_model_vector(context, v[:-1] + [positive("singularity_threshold", value)])

    def _model_vector(self, context) -> list:
        return self.law.get_model_vector(self.GetSubsystemContext(self.law, context))

    def _set_model_vector(self, context, v) -> None:
        self.law.set_model_vector(self.GetMutableSubsystemContext(self.law, context), v)

    def torque_series(self, context, desired, measured, integral=None, u_mpc=None):
        """The torque (rows per sample, N m) of this controller's law for logged inputs, with the
        model in this controller's ``context`` (a closed-form law's)."""
        if not self._closed_form:
            return self.law.torque_series(desired, measured, integral, u_mpc)
        return self.law.torque_series(desired, measured, integral, u_mpc, model=self._model_vector(context))

    def set_initial_integral(self, context, value):
        """Set int e (m) in this controller's ``context`` (default zero); PID only."""
        if self._integrator is None:
            raise ValueError("this controller has no integral term (all K_I are zero)")
        sub = self.GetMutableSubsystemContext(self._integrator, context)
        self._integrator.set_integral_value(sub, np.asarray(value, float))


class JointSpaceController(ModelBasedController):
    """Model-based joint-space PD (Eq. (4-3)), PID (Eq. (4-6)) or PD + MPC (Eq. (4-8)).

    .. pydrake_system::

        name: JointSpaceController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error
        - integral (only with K_I)

    - ``desired`` (9): q_d, q_d', q_d'' (rad, rad/s, rad/s^2).
    - ``measured`` (14): the sensor vector of Section 4.4 (reads q, q').
    - ``u_mpc`` (3): auxiliary MPC input, rad/s^2.
    - ``tau`` (3): N m, tau = H^[q_d'' + K_D e' + K_P e (+ K_I int e) (+ u_MPC)] + C^* q' + g^_h.
    - ``error`` (6): e = q_d - q and e' (rad, rad/s), for the MPC and the logs.
    - ``integral`` (3): int e dt (rad s), the PID state, for the logs.

    Continuous state: int e (3, rad s) when any K_I is non-zero (PID), else none
    (discrete state instead with ``integral_time_step``).
    Evaluated in continuous time (no zero-order hold); a sampled controller holds
    ``tau`` outside (``diagrams/closed_loop.py``, ``controller.sampling: zoh``).
    Internally: :class:`TrackingError` and a Drake Integrator (C++) and
    :class:`JointSpaceTorqueLaw`.

    Args:
        model_params: the controller's model ("hat") parameters, not the plant's.
        gains: ControlGains (ki all zero for PD).
        use_mpc: add the ``u_mpc`` input.
        h_cm: the model's angular momentum for C^*_h and g^_h, kg m^2/s (default 0).
        integral_time_step: None (exact integral) or the forward-Euler period of int e (s).
    """

    def __init__(self, model_params, gains, use_mpc=False, h_cm: float = 0.0,
                 integral_time_step: float | None = None):
        law = JointSpaceTorqueLaw(model_params, gains, use_mpc, h_cm)
        self.h_cm = law.h_cm
        super().__init__(law, integral_time_step)


class CartesianController(ModelBasedController):
    """Model-based transpose-Jacobian PD (Eq. (4-20)), PID (Eq. (4-23)) or PD + MPC (Eq. (4-25)).

    .. pydrake_system::

        name: CartesianController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error
        - integral (only with K_I)

    - ``desired`` (9): x_d, x_d', x_d'' of (x_E, y_E, theta_E) (m, m, rad and rates).
    - ``measured`` (14): reads q, q', theta0, theta0' (for J and J'), and the
      end-effector pose x and rates x' (cameras, Section 4.3).
    - ``tau`` (3): tau = J^T [H_x^ a_cmd + C_x^* x'], N m, with H_x, C_x* of Eq. (4-19).
    - ``error`` (6): e_x = x_d - x and e_x' (m, m, rad and rates).

    - ``integral`` (3): int e_x dt (PID only).

    Continuous state: int e_x (3) for PID, else none (discrete with ``integral_time_step``).
    Near a dynamic singularity (|det J*| < ``singularity_threshold``, m^2) the
    torque calculation raises :class:`DynamicSingularityError` with the time and
    configuration, which stops the simulation, instead of returning torques that
    grow as 1/det J*. The default threshold is ``DEFAULT_SINGULARITY_THRESHOLD``.

    Args:
        model_params: the controller's model parameters.
        gains: ControlGains (ki all zero for PD).
        use_mpc: add the ``u_mpc`` input.
        singularity_threshold: m^2, > 0.
        integral_time_step: None (exact integral) or the forward-Euler period of int e_x (s).
    """

    def __init__(self, model_params, gains, use_mpc=False,
                 singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD,
                 integral_time_step: float | None = None):
        law = CartesianTorqueLaw(model_params, gains, use_mpc, singularity_threshold)
        self.singularity_threshold = law.singularity_threshold
        super().__init__(law, integral_time_step)




class FreeFloatingController(ModelBasedController):
    """Model-based PD, PID (with K_I) or PD + MPC controller on any ``ArmModel`` (the general law).

    Ports and state as :class:`ModelBasedController` (m tracked axes, n joints); the law is
    :class:`~ffsms_drake.systems.torque_laws.FreeFloatingTorqueLaw`.

    Args:
        law: the FreeFloatingLaw (the controller's model, space, gains).
        use_mpc: add the ``u_mpc`` input.
        singularity_threshold: Cartesian space: the refusal threshold of the singularity measure.
        integral_time_step: None (exact integral) or the period of a forward-Euler sum, s.
        parameters: an adaptive law: the links whose inertial parameters (10 each) the input
            ``theta_hat`` carries into the law's model (``model.inertial_parameters``).
    """

    def __init__(self, law: FreeFloatingLaw, use_mpc: bool = False,
                 singularity_threshold: float | None = None, integral_time_step: float | None = None,
                 parameters=None):
        super().__init__(free_floating_torque_law(law, use_mpc, singularity_threshold, parameters),
                         integral_time_step)

    def set_model_factors(self, context, factors=None) -> None:
        """Put the controller model's inertia factors in this controller's ``context`` (see
        ``FreeFloatingTorqueLaw.set_model_factors``)."""
        self.law.set_model_factors(self.GetMutableSubsystemContext(self.law, context), factors)


__all__ = ["CartesianController", "DEFAULT_SINGULARITY_THRESHOLD", "DynamicSingularityError", "FreeFloatingController",
           "JointSpaceController", "ModelBasedController", "TrackingError", "tracking_error_matrix"]
