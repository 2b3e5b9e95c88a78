"""Model-based PD, PID and PD + MPC controllers in joint and Cartesian space (Chapter 4)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.control_laws import ControlGains
from ffsms_drake.parameters import FFSMSParameters
from ffsms_drake.reduced_model import ReducedModel
from ffsms_drake.signals import QDOT, THETA0, THETA0DOT, XDOT, Q, X

# |det J*| below this (m^2) stops a Cartesian run: 5.6 % of its value at the
# start of the Table 5-2 path (1.79 m^2). Driven towards the reach limit, det J*
# falls from 1 to 0.2 within 0.2 s while the torques grow to 1e4-1e5 N m; at
# 0.01 the fixed-step integrator had already diverged to NaN, 0.1 stops first.
DEFAULT_SINGULARITY_THRESHOLD = 0.1


class DynamicSingularityError(RuntimeError):
    """The Cartesian controller met a dynamic singularity (|det J*| too small)."""


class _ModelBasedController(LeafSystem):
    """Shared ports and state of the model-based controllers."""

    def __init__(self, model_params: FFSMSParameters, gains: ControlGains, use_mpc: bool, space: str):
        super().__init__()
        if not isinstance(model_params, FFSMSParameters):
            raise TypeError(f"model_params must be FFSMSParameters, got {type(model_params).__name__}")
        if not isinstance(gains, ControlGains):
            raise TypeError(f"gains must be ControlGains, got {type(gains).__name__}")
        self.model_params = model_params
        self.gains = gains
        self._model = ReducedModel(model_params)  # scalar hot path of the model terms
        self._has_integral = gains.has_integral
        self.use_mpc = bool(use_mpc)
        self.space = space
        self.desired_port = self.DeclareVectorInputPort("desired", 9)
        self.measured_port = self.DeclareVectorInputPort("measured", 14)
        self.u_mpc_port = self.DeclareVectorInputPort("u_mpc", 3) if self.use_mpc else None
        inputs = {self.input_port_ticket(self.desired_port.get_index()),
                  self.input_port_ticket(self.measured_port.get_index())}
        if gains.has_integral:
            self.DeclareContinuousState(3)  # integral of the position error
        tau_deps = set(inputs) | {self.all_state_ticket()}
        if self.use_mpc:
            tau_deps.add(self.input_port_ticket(self.u_mpc_port.get_index()))
        self.DeclareVectorOutputPort("tau", BasicVector(3), self._calc_tau, prerequisites_of_calc=tau_deps)
        self.DeclareVectorOutputPort("error", BasicVector(6), self._calc_error, prerequisites_of_calc=inputs)

    def _tracked(self, y):
        raise NotImplementedError

    def _inputs(self, context):
        """(desired, measured) as lists, refusing non-finite measurements with a clear error."""
        y = self.measured_port.Eval(context).tolist()
        if not math.isfinite(sum(y)):  # one NaN or inf makes the sum non-finite
            if not all(math.isfinite(v) for v in y):
                raise FloatingPointError(
                    f"{self.get_name() or type(self).__name__}: non-finite measured signals at "
                    f"t = {context.get_time():.6f} s: {np.array2string(np.array(y), precision=4)}")
        return self.desired_port.Eval(context).tolist(), y

    def _calc_error(self, context, output):
        d, y = self._inputs(context)
        x, xdot = self._tracked(y)
        output.SetFromVector(np.array([d[0] - x[0], d[1] - x[1], d[2] - x[2],
                                       d[3] - xdot[0], d[4] - xdot[1], d[5] - xdot[2]]))

    def DoCalcTimeDerivatives(self, context, derivatives):
        if not self._has_integral:
            return
        d, y = self._inputs(context)
        x = self._tracked(y)[0]
        derivatives.get_mutable_vector().SetFromVector(
            np.array([d[0] - x[0], d[1] - x[1], d[2] - x[2]]))  # d/dt int e = e

    def _a_cmd(self, context, d, x, xdot):
        """x_d'' + K_D e' + K_P e (+ K_I int e) (+ u_MPC), Eqs. (4-3)-(4-8), (4-20)-(4-25)."""
        (kp1, kp2, kp3), (kd1, kd2, kd3) = self.gains.kp, self.gains.kd
        a1 = d[6] + kd1 * (d[3] - xdot[0]) + kp1 * (d[0] - x[0])
        a2 = d[7] + kd2 * (d[4] - xdot[1]) + kp2 * (d[1] - x[1])
        a3 = d[8] + kd3 * (d[5] - xdot[2]) + kp3 * (d[2] - x[2])
        if self._has_integral:
            ki1, ki2, ki3 = self.gains.ki
            z1, z2, z3 = context.get_continuous_state_vector().CopyToVector().tolist()
            a1, a2, a3 = a1 + ki1 * z1, a2 + ki2 * z2, a3 + ki3 * z3
        if self.use_mpc:
            u1, u2, u3 = self.u_mpc_port.Eval(context).tolist()
            a1, a2, a3 = a1 + u1, a2 + u2, a3 + u3
        return a1, a2, a3

    def set_initial_integral(self, context, value):
        """Set the integral-of-error state (default zero)."""
        context.SetContinuousState(np.asarray(value, float))


class JointSpaceController(_ModelBasedController):
    """Model-based joint-space PD (4-3), PID (4-6) or PD + MPC (4-8).

    .. pydrake_system::

        name: JointSpaceController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error

    - ``desired`` (9): q_d, q_d', q_d'' (rad, rad/s, rad/s^2).
    - ``measured`` (14): the sensor vector of Section 4.4 (reads q, q').
    - ``u_mpc`` (3): auxiliary MPC input, rad/s^2.
    - ``tau`` (3): N m, tau = H^[q_d'' + K_D e' + K_P e (+ K_I int e) (+ u_MPC)] + C^* q' + g^_h.
    - ``error`` (6): e = q_d - q and e' (rad, rad/s), for the MPC and the logs.

    Continuous state: int e (3, rad s) when any K_I is non-zero (PID), else none.
    Evaluated in continuous time (no zero-order hold), as the thesis's Simulink model.

    Args:
        model_params: the controller's model ("hat") parameters, not the plant's.
        gains: ControlGains (ki all zero for PD).
        use_mpc: add the ``u_mpc`` input.
        h_cm: the model's angular momentum for C^*_h and g^_h, kg m^2/s (default 0).
    """

    def __init__(self, model_params, gains, use_mpc=False, h_cm: float = 0.0):
        self.h_cm = float(h_cm)
        super().__init__(model_params, gains, use_mpc, "joint")

    def _tracked(self, y):
        return y[Q], y[QDOT]

    def _calc_tau(self, context, output):
        d, y = self._inputs(context)
        q, qdot = y[Q], y[QDOT]
        a = self._a_cmd(context, d, q, qdot)
        output.SetFromVector(np.array(self._model.joint_torque(q, qdot, a, self.h_cm)))  # Eq. (4-3)


class CartesianController(_ModelBasedController):
    """Model-based transpose-Jacobian PD (4-20), PID (4-23) or PD + MPC (4-25).

    .. pydrake_system::

        name: CartesianController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error

    - ``desired`` (9): x_d, x_d', x_d'' of (x_E, y_E, theta_E) (m, m, rad and rates).
    - ``measured`` (14): reads q, q', theta0, theta0' (for J and J'), and the
      end-effector pose x and rates x' (cameras, Section 4.3).
    - ``tau`` (3): tau = J^T [H_x^ a_cmd + C_x^* x'], N m, with H_x, C_x* of (4-19).
    - ``error`` (6): e_x = x_d - x and e_x' (m, m, rad and rates).

    Near a dynamic singularity (|det J*| < ``singularity_threshold``, m^2) the
    torque calculation raises :class:`DynamicSingularityError` with the time and
    configuration, which stops the simulation, instead of returning torques that
    grow as 1/det J*. The default threshold is ``DEFAULT_SINGULARITY_THRESHOLD``.

    Args:
        model_params: the controller's model parameters.
        gains: ControlGains (ki all zero for PD).
        use_mpc: add the ``u_mpc`` input.
        singularity_threshold: m^2, > 0.
    """

    def __init__(self, model_params, gains, use_mpc=False,
                 singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD):
        if not (singularity_threshold > 0 and np.isfinite(singularity_threshold)):
            raise ValueError(f"singularity_threshold must be a finite number > 0, got {singularity_threshold!r}")
        self.singularity_threshold = float(singularity_threshold)
        super().__init__(model_params, gains, use_mpc, "cartesian")

    def _tracked(self, y):
        return y[X], y[XDOT]

    def _calc_tau(self, context, output):
        d, y = self._inputs(context)
        q, qdot = y[Q], y[QDOT]
        jac = self._model.jacobian_star_and_dot(q, qdot)  # J* and J*', Eqs. (2-37), (2-38)
        if not abs(jac[2]) >= self.singularity_threshold:
            q = np.degrees(y[Q])
            raise DynamicSingularityError(
                f"dynamic singularity at t = {context.get_time():.6f} s: |det J*| = "
                f"{abs(jac[2]):.3e} m^2 < {self.singularity_threshold:g} m^2 at "
                f"q = ({q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}) deg, theta0 = {np.degrees(y[THETA0]):.3f} deg, "
                f"end-effector ({y[8]:.4f} m, {y[9]:.4f} m, {np.degrees(y[10]):.3f} deg)"
            )
        xdot = y[XDOT]
        a = self._a_cmd(context, d, y[X], xdot)
        tau = self._model.cartesian_torque(jac, q, qdot, y[THETA0], y[THETA0DOT], a, xdot)  # Eq. (4-20)
        output.SetFromVector(np.array(tau))
