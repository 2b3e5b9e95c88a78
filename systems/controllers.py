"""Model-based PD, PID and PD + MPC controllers in joint and Cartesian space (Chapter 4).

Each controller is a small Diagram: the tracking error (a Drake Multiplexer and
MatrixGain), for PID its integral (a Drake Integrator), all evaluated in C++, and
the model-based torque law, a LeafSystem that evaluates H^, C^* (and J, J' in
Cartesian space) of the controller's own model at every integrator stage.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Demultiplexer,
    DiscreteTimeIntegrator,
    Integrator,
    MatrixGain,
    Multiplexer,
)

from ffsms_drake.common.checks import positive
from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.model.signals import THETA0, Measured, Q, tracked_slices

# |det J*| below this (m^2) stops a Cartesian run: 5.6 % of its value at the
# start of the Table 5-2 path (1.79 m^2). Driven towards the reach limit, det J*
# falls from 1 to 0.2 within 0.2 s while the torques grow to 1e4-1e5 N m; at
# 0.01 the fixed-step integrator had already diverged to NaN, 0.1 stops first.
DEFAULT_SINGULARITY_THRESHOLD = 0.1


class DynamicSingularityError(RuntimeError):
    """The Cartesian controller met a dynamic singularity (|det J*| too small)."""


def tracking_error_matrix(space: str) -> np.ndarray:
    """D (6 x 23) with [e; e'] = D [desired (9); measured (14)], e = x_d - x.

    Joint space tracks q, q' (measured 0:6); Cartesian space the end-effector
    pose and rates (measured 8:14), Section 4.4.
    """
    pos, vel = tracked_slices(space)
    D = np.zeros((6, 23))
    for i in range(3):
        D[i, i] = D[3 + i, 3 + i] = 1.0
        D[i, 9 + pos.start + i] = D[3 + i, 9 + vel.start + i] = -1.0
    return D


class TrackingError(Diagram):
    """e = x_d - x and e' = x_d' - x' from the desired and the measured signals, in C++.

    .. pydrake_system::

        name: TrackingError
        input_ports:
        - desired
        - measured
        output_ports:
        - error
        - position_error

    - ``desired`` (9): x_d, x_d', x_d'' (the planner's output).
    - ``measured`` (14): the sensor vector of Section 4.4.
    - ``error`` (6): [e, e'] (rad and rad/s in joint space; m, m, rad and rates in Cartesian space).
    - ``position_error`` (3): e alone (for the PID integral).

    A Multiplexer and a MatrixGain (:func:`tracking_error_matrix`); no state.

    Args:
        space: "joint" or "cartesian".
    """

    def __init__(self, space: str):
        super().__init__()
        builder = DiagramBuilder()
        mux = builder.AddNamedSystem("stack", Multiplexer([9, 14]))
        gain = builder.AddNamedSystem("difference", MatrixGain(tracking_error_matrix(space)))
        split = builder.AddNamedSystem("split", Demultiplexer([3, 3]))
        builder.Connect(mux.get_output_port(0), gain.get_input_port())
        builder.Connect(gain.get_output_port(), split.get_input_port(0))
        builder.ExportInput(mux.get_input_port(0), "desired")
        builder.ExportInput(mux.get_input_port(1), "measured")
        builder.ExportOutput(gain.get_output_port(), "error")
        builder.ExportOutput(split.get_output_port(0), "position_error")
        builder.BuildInto(self)
        self.set_name(f"tracking_error_{space}")


class _TorqueLaw(LeafSystem):
    """Shared ports of the model-based torque laws: stateless, evaluated in continuous time.

    One input port, ``inputs``: [desired (9), measured (14), integral (3, only
    with K_I), u_mpc (3, only with use_mpc)], stacked by a Drake Multiplexer in
    the controller Diagram. One port instead of four saves three Python->C++
    port evaluations at every integrator stage (5 % of a PD + MPC run, by instruction count).
    """

    def __init__(self, model_params: FFSMSParameters, gains: ControlGains, use_mpc: bool):
        super().__init__()
        if not isinstance(model_params, FFSMSParameters):
            raise TypeError(f"model_params must be FFSMSParameters, got {type(model_params).__name__}")
        if not isinstance(gains, ControlGains):
            raise TypeError(f"gains must be ControlGains, got {type(gains).__name__}")
        self.model_params = model_params
        self.gains = gains
        # shared per parameter set: with a perfect model the plant's evaluation at the same
        # (q, q') is reused (the memo is keyed by the inputs, so it is never stale)
        self._model = reduced_model(model_params)
        self._has_integral = gains.has_integral
        self.use_mpc = bool(use_mpc)
        #: sizes of the stacked pieces of ``inputs``, in order
        self.input_sizes = [9, 14] + [3] * (self._has_integral + self.use_mpc)
        self.inputs_port = self.DeclareVectorInputPort("inputs", sum(self.input_sizes))
        self.DeclareVectorOutputPort("tau", BasicVector(3), self._calc_tau,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})

    def torque_series(self, desired, measured, integral=None, u_mpc=None) -> np.ndarray:
        """The torque this law outputs for logged inputs (rows are samples), (n, 3), N m.

        ``model_based_torque`` on arrays, in the same order of operations as at
        every integrator stage: equal bit for bit to what a VectorLogSink on
        ``tau`` records (NumPy's elementwise cos/sin return what ``math`` does;
        ``tests/test_closed_loop.py`` checks it). The singularity stop is not
        applied: a run that met one has already stopped.

        Args:
            desired (n, 9), measured (n, 14): the law's inputs as logged;
            integral (n, 3): int e (PID only); u_mpc (n, 3): with use_mpc only.
        """
        pieces = {"desired": (desired, 9), "measured": (measured, 14),
                  "integral": (integral, 3 if self._has_integral else None),
                  "u_mpc": (u_mpc, 3 if self.use_mpc else None)}
        cols = {}
        for name, (value, size) in pieces.items():
            if (value is None) != (size is None):
                raise ValueError(f"{name}: this law {'needs' if size else 'has no'} {name}")
            if value is not None:
                v = np.asarray(value, dtype=float)
                if v.ndim != 2 or v.shape[1] != size or v.shape[0] != np.shape(desired)[0]:
                    raise ValueError(f"{name} must be (n, {size}) with n = len(desired), got {v.shape}")
                cols[name] = list(v.T)
        z, u = cols.get("integral"), cols.get("u_mpc")
        tau = model_based_torque(self._model, self.gains, self.space, cols["desired"], cols["measured"], z, u, self.h_cm)
        return np.column_stack(tau)

    def _inputs(self, context):
        """(desired, measured, integral, u_mpc) as lists (None when absent), refusing non-finite measurements."""
        v = self.inputs_port.Eval(context).tolist()
        d, y = v[:9], v[9:23]
        if not math.isfinite(sum(y)):  # one NaN or inf makes the sum non-finite
            if not all(math.isfinite(x) for x in y):
                raise FloatingPointError(
                    f"{self.get_name() or type(self).__name__}: non-finite measured signals at "
                    f"t = {context.get_time():.6f} s: {np.array2string(np.array(y), precision=4)}")
        z = v[23:26] if self._has_integral else None
        u = v[-3:] if self.use_mpc else None
        return d, y, z, u


class JointSpaceTorqueLaw(_TorqueLaw):
    """tau = H^(q) a_cmd + C^*(q, q') q' + g^_h, Eq. (4-3), Eq. (4-6), Eq. (4-8).

    .. pydrake_system::

        name: JointSpaceTorqueLaw
        input_ports:
        - inputs
        output_ports:
        - tau

    ``inputs``: [desired (9), measured (14), int e dt (3, rad s; only with K_I),
    u_MPC (3; only with use_mpc)]; the pieces as :class:`JointSpaceController`. No state.
    """

    space = "joint"

    def __init__(self, model_params, gains, use_mpc=False, h_cm: float = 0.0):
        self.h_cm = float(h_cm)
        super().__init__(model_params, gains, use_mpc)

    # one _calc_tau per law, not a shared one with a hook: an extra method call and attribute
    # per stage cost 1.8 % of a PID run (instructions.py), on pybind-derived objects
    def _calc_tau(self, context, output):
        d, y, z, u = self._inputs(context)
        output.SetFromVector(model_based_torque(self._model, self.gains, "joint", d, y, z, u, self.h_cm))  # Eq. (4-3)


class CartesianTorqueLaw(_TorqueLaw):
    """tau = J^T [H_x^ a_cmd + C_x^* x'], Eq. (4-19), Eq. (4-20), Eq. (4-23), Eq. (4-25).

    .. pydrake_system::

        name: CartesianTorqueLaw
        input_ports:
        - inputs
        output_ports:
        - tau

    ``inputs`` stacked as for :class:`JointSpaceTorqueLaw`; the pieces and the
    singularity stop as :class:`CartesianController`. No state.
    """

    space = "cartesian"

    def __init__(self, model_params, gains, use_mpc=False,
                 singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD):
        self.singularity_threshold = positive("singularity_threshold", singularity_threshold)
        self.h_cm = 0.0  # the Cartesian dynamics, Eq. (4-18), are derived for h_CM = 0
        super().__init__(model_params, gains, use_mpc)

    def _calc_tau(self, context, output):
        d, y, z, u = self._inputs(context)

        def check_det(det):
            if not abs(det) >= self.singularity_threshold:
                qd, m = np.degrees(y[Q]), Measured(y)
                raise DynamicSingularityError(
                    f"dynamic singularity at t = {context.get_time():.6f} s: |det J*| = "
                    f"{abs(det):.3e} m^2 < {self.singularity_threshold:g} m^2 at "
                    f"q = ({qd[0]:.3f}, {qd[1]:.3f}, {qd[2]:.3f}) deg, theta0 = {np.degrees(y[THETA0]):.3f} deg, "
                    f"end-effector ({m.x_E:.4f} m, {m.y_E:.4f} m, {np.degrees(m.theta_E):.3f} deg)"
                )

        output.SetFromVector(model_based_torque(self._model, self.gains, "cartesian", d, y, z, u,
                                                check_det=check_det))  # Eq. (4-20)


class _ModelBasedController(Diagram):
    """Tracking error, optional integral and the torque law, with the ports of a controller.

    ``integral_time_step``: None integrates e exactly (a Drake Integrator, continuous
    state); a period h (s) sums it by forward Euler, z_{k+1} = z_k + h e(t_k) (a Drake
    DiscreteTimeIntegrator, discrete state), for a controller sampled at h.
    """

    def __init__(self, law: _TorqueLaw, integral_time_step: float | None = None):
        super().__init__()
        if integral_time_step is not None:
            integral_time_step = positive("integral_time_step", integral_time_step)
        self.integral_time_step = integral_time_step
        space = law.space
        self.law = law
        self.model_params, self.gains, self.use_mpc, self.space = law.model_params, law.gains, law.use_mpc, space
        builder = DiagramBuilder()
        builder.AddNamedSystem("law", law)
        stack = builder.AddNamedSystem("law_inputs", Multiplexer(law.input_sizes))
        builder.Connect(stack.get_output_port(0), law.GetInputPort("inputs"))
        err = builder.AddNamedSystem("tracking_error", TrackingError(space))
        for i, name in enumerate(("desired", "measured")):
            builder.ConnectInput(builder.ExportInput(stack.get_input_port(i), name), err.GetInputPort(name))
        self._integrator = None
        if law.gains.has_integral:
            self._integrator = builder.AddNamedSystem("integral", Integrator(3) if integral_time_step is None
                                                      else DiscreteTimeIntegrator(3, integral_time_step))
            builder.Connect(err.GetOutputPort("position_error"), self._integrator.get_input_port())
            builder.Connect(self._integrator.get_output_port(), stack.get_input_port(2))
        if law.use_mpc:
            builder.ExportInput(stack.get_input_port(stack.num_input_ports() - 1), "u_mpc")
        builder.ExportOutput(law.GetOutputPort("tau"), "tau")
        builder.ExportOutput(err.GetOutputPort("error"), "error")
        if self._integrator is not None:
            builder.ExportOutput(self._integrator.get_output_port(), "integral")
        builder.BuildInto(self)

    def set_initial_integral(self, context, value):
        """Set int e (3) in this controller's ``context`` (default zero); PID only."""
        if self._integrator is None:
            raise ValueError("this controller has no integral term (all K_I are zero)")
        sub = self.GetMutableSubsystemContext(self._integrator, context)
        self._integrator.set_integral_value(sub, np.asarray(value, float))


class JointSpaceController(_ModelBasedController):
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


class CartesianController(_ModelBasedController):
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
