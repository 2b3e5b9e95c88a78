"""The model-based torque laws of Chapter 4 as Drake LeafSystems, evaluated at every integrator stage.

Two back-ends of one concept: the thesis arm's closed forms (:class:`JointSpaceTorqueLaw`,
:class:`CartesianTorqueLaw`, on ``ReducedModel``, its Chapter 2 dynamics written once in
``model.thesis_arm``) and the general law on any ``ArmModel`` (:class:`FreeFloatingTorqueLaw`,
``control.free_floating_law``: a file's robot on MultibodyPlant, or the thesis's arm with momentum
in Cartesian space). ``controllers.ModelBasedController`` wraps either into a controller.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive
from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.free_floating_law import FreeFloatingLaw, is_finite
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.model.signals import QDOT, THETA0, Measured, Q
from ffsms_drake.systems.singularity_stop import BelowThreshold, SingularityStop, shortfall_rate_one
from ffsms_drake.systems.watched_parameters import WatchedParameters

# |det J*| below this (m^2) stops a Cartesian run: 5.6 % of its value at the
# start of the Table 5-2 path (1.79 m^2). Driven towards the reach limit, det J*
# falls from 1 to 0.2 within 0.2 s while the torques grow to 1e4-1e5 N m; at
# 0.01 the fixed-step integrator had already diverged to NaN, 0.1 stops first.
DEFAULT_SINGULARITY_THRESHOLD = 0.1

#: The size of a closed-form law's ``model`` parameter: the Table 5-1 set (15) and h_CM or the threshold.
MODEL_SIZE = 16


class DynamicSingularityError(RuntimeError):
    """The Cartesian controller met a dynamic singularity (its singularity measure too small)."""


class _TorqueLaw(WatchedParameters, LeafSystem):
    """Shared ports of the model-based torque laws: stateless, evaluated in continuous time.

    One input port, ``inputs``: [desired (9), measured (14), integral (3, only
    with K_I), u_mpc (3, only with use_mpc), sigma_0 (1, Cartesian only)], stacked by a Drake
    Multiplexer in the controller Diagram. One port instead of four saves three Python->C++ port
    evaluations at every integrator stage (5 % of a PD + MPC run, by instruction count).

    Numeric parameter ``model`` (16, in the Context, so a sweep's sample sets its own model in a
    reused diagram): the model's Table 5-1 set (m0..m3 kg, I0..I3 kg m^2, l1..l3 m, r0..r3 m) and
    h_CM (kg m^2/s, joint space) or the singularity threshold (m^2, Cartesian space),
    :attr:`parameter_default` from the constructor's arguments, set by :meth:`set_model_vector`.
    Read at each stage only once it may have left the default (``systems.watched_parameters``):
    reading it always cost 2.5 % (fed as an input) to 7.8 % (read as a parameter) of S1's PID run.
    """

    def __init__(self, model_params: FFSMSParameters, gains: ControlGains, use_mpc: bool, with_sign: bool = False):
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
        extra = self.h_cm if self.space == "joint" else self.singularity_threshold
        #: the ``model`` parameter's default, from the constructor's arguments
        self.parameter_default = [*map(float, model_params.m), *map(float, model_params.I),
                                  *map(float, model_params.l), *map(float, model_params.r), float(extra)]
        self._last = (self.parameter_default, self._model)
        self._default = (self._model, self.parameter_default[MODEL_SIZE - 1])
        self._model_index = self._declare_watched_parameter(self.parameter_default)
        self._has_integral = self.has_integral = gains.has_integral
        self.m = 3  # the thesis arm's three tracked axes
        self.use_mpc = bool(use_mpc)
        #: sizes of the stacked pieces of ``inputs``, in order (+ sigma_0 of the singularity stop, 1)
        self.input_sizes = [9, 14] + [3] * (self._has_integral + self.use_mpc) + [1] * bool(with_sign)
        self._u_start = 23 + 3 * self._has_integral
        self.inputs_port = self.DeclareVectorInputPort("inputs", sum(self.input_sizes))
        self.DeclareVectorOutputPort("tau", BasicVector(3), self._calc_tau,
                                     prerequisites_of_calc={self.all_input_ports_ticket(),
                                                            self.all_parameters_ticket()})

    def model_vector(self, params: FFSMSParameters, extra: float) -> list:
        """The ``model`` parameter's value for ``params`` and h_CM or the threshold (``extra``)."""
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        return [*map(float, params.m), *map(float, params.I), *map(float, params.l), *map(float, params.r),
                float(extra)]

    def get_model_vector(self, context) -> list:
        """The ``model`` parameter in this law's ``context`` (16 values)."""
        return context.get_numeric_parameter(self._model_index).value().tolist()

    def set_model_vector(self, context, v) -> None:
        """Put the ``model`` parameter ``v`` (16 finite values, :meth:`model_vector`) in this law's ``context``."""
        v = np.asarray(v, dtype=float)
        if v.shape != (MODEL_SIZE,) or not np.all(np.isfinite(v)):
            raise ValueError(f"model: {MODEL_SIZE} finite values (model_vector), got {np.shape(v)}")
        self._mark_parameters_moved()
        context.get_mutable_numeric_parameter(self._model_index).SetFromVector(v)

    def _law_model(self, context):
        """(ReducedModel, h_CM or the threshold) of the ``model`` parameter in ``context``."""
        if not self.parameters_moved:
            return self._default
        p = context.get_numeric_parameter(self._model_index).value().tolist()
        return self._model_of(p), p[MODEL_SIZE - 1]

    def _model_of(self, p):
        """The ReducedModel of a ``model`` value ``p`` (a list): built once per value."""
        if p != self._last[0]:
            self._last = (p, reduced_model(FFSMSParameters(m=p[0:4], I=p[4:8], l=p[8:11], r=p[11:15])))
        return self._last[1]

    def torque_series(self, desired, measured, integral=None, u_mpc=None, model=None) -> np.ndarray:
        """The torque this law outputs for logged inputs (rows are samples), (n, 3), N m, with the
        ``model`` parameter of the run (default :attr:`parameter_default`).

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
        p = self.parameter_default if model is None else [float(x) for x in model]
        h_cm = p[MODEL_SIZE - 1] if self.space == "joint" else 0.0
        tau = model_based_torque(self._model_of(p), self.gains, self.space, cols["desired"], cols["measured"], z, u,
                                 h_cm)
        return np.column_stack(tau)

    def _inputs(self, context, v=None):
        """(desired, measured, integral, u_mpc) as lists (None when absent), refusing non-finite
        measurements; ``v``: the ``inputs`` vector as a list, if already read."""
        if v is None:
            v = self.inputs_port.Eval(context).tolist()
        d, y = v[:9], v[9:23]
        if not math.isfinite(sum(y)):  # one NaN or inf makes the sum non-finite
            if not all(math.isfinite(x) for x in y):
                raise FloatingPointError(
                    f"{self.get_name() or type(self).__name__}: non-finite measured signals at "
                    f"t = {context.get_time():.6f} s: {np.array2string(np.array(y), precision=4)}")
        z = v[23:26] if self._has_integral else None
        u = v[self._u_start:self._u_start + 3] if self.use_mpc else None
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
    u_MPC (3; only with use_mpc)]; the pieces as :class:`JointSpaceController`. Numeric parameter
    ``model`` (16): the model's Table 5-1 set and h_CM (kg m^2/s). No state.
    """

    space = "joint"

    def __init__(self, model_params, gains, use_mpc=False, h_cm: float = 0.0):
        self.h_cm = float(h_cm)
        super().__init__(model_params, gains, use_mpc)

    # one _calc_tau per law, not a shared one with a hook: an extra method call and attribute
    # per stage cost 1.8 % of a PID run (instructions.py), on pybind-derived objects
    def _calc_tau(self, context, output):
        d, y, z, u = self._inputs(context)
        model, h_cm = self._default if not self.parameters_moved else self._law_model(context)
        output.SetFromVector(model_based_torque(model, self.gains, "joint", d, y, z, u, h_cm))  # Eq. (4-3)


class CartesianTorqueLaw(SingularityStop, _TorqueLaw):
    """tau = J^T [H_x^ a_cmd + C_x^* x'], Eq. (4-19), Eq. (4-20), Eq. (4-23), Eq. (4-25).

    .. pydrake_system::

        name: CartesianTorqueLaw
        input_ports:
        - inputs
        output_ports:
        - tau
        - singularity_measure

    ``inputs`` stacked as for :class:`JointSpaceTorqueLaw`, then sigma_0 (1); the pieces as
    :class:`CartesianController`. Numeric parameter ``model`` (16): the Table 5-1 set and the
    singularity threshold (m^2).
    ``singularity_measure`` (1): det J* (m^2, signed), with the monitor status of
    ``singularity_stop.SingularityStop``. No state.
    """

    space = "cartesian"

    def __init__(self, model_params, gains, use_mpc=False,
                 singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD):
        self.singularity_threshold = positive("singularity_threshold", singularity_threshold)
        self.h_cm = 0.0  # the Cartesian dynamics, Eq. (4-18), are derived for h_CM = 0
        super().__init__(model_params, gains, use_mpc, with_sign=True)  # sigma_0 last in ``inputs``
        self._declare_singularity_stop(3, 1, own_threshold=False)  # the threshold ends ``model``

    def threshold(self, context) -> float:
        """The singularity threshold of this law's ``context`` (the last of its ``model`` parameter), m^2."""
        return self._law_model(context)[1]

    def _torque_and_rate(self, context):
        v = self.inputs_port.Eval(context).tolist()
        d, y, z, u = self._inputs(context, v)
        model, threshold = self._default if not self.parameters_moved else self._law_model(context)
        jac = model.jacobian_star_and_dot(y[Q], y[QDOT])  # J*, J*', det J*: Eq. (2-37), Eq. (2-38)
        rate = shortfall_rate_one(threshold, v[-1], jac[2])  # sigma_0 ends ``inputs``
        if rate > 0.0:
            return (0.0, 0.0, 0.0), rate  # a stage below the threshold: the run stops at this step's end
        return model_based_torque(model, self.gains, "cartesian", d, y, z, u, jac=jac), rate  # Eq. (4-20)

    def _calc_tau(self, context, output):
        output.SetFromVector(self._torque_and_rate(context)[0])

    def _signed_measure(self, context):
        y = self._inputs(context)[1]
        return [self._law_model(context)[0].jacobian_star_and_dot(y[Q], y[QDOT])[2]]  # det J*, Eq. (2-37)

    def _singularity_message(self, context, w):
        y = self.inputs_port.Eval(context)[9:23]
        qd, m = np.degrees(y[Q]), Measured(y)
        return (f"dynamic singularity at t = {context.get_time():.6f} s: |det J*| went below "
                f"{self.threshold(context):g} m^2 in the step ending here ({w[0]:.6g} m^2 now) at "
                f"q = ({qd[0]:.3f}, {qd[1]:.3f}, {qd[2]:.3f}) deg, theta0 = {np.degrees(y[THETA0]):.3f} deg, "
                f"end-effector ({m.x_E:.4f} m, {m.y_E:.4f} m, {np.degrees(m.theta_E):.3f} deg)")



class FreeFloatingTorqueLaw(LeafSystem):
    """tau = H* a_cmd + b* (joint space) or H* q''_cmd + b* (Cartesian space), no state.

    .. pydrake_system::

        name: FreeFloatingTorqueLaw
        input_ports:
        - desired
        - measured
        - integral (only with K_I)
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error
        - singularity_measure (Cartesian space only)

    - ``desired`` (3m): [x_d, x_d', x_d''] of the m tracked axes (``FreeFloatingLaw``).
    - ``measured``: the plant's measured vector (``model.signals.MeasuredLayout``: 2n + 8 planar,
      2n + 26 spatial; for the thesis's arm its 14 signals).
    - ``integral`` (m): int e dt; ``u_mpc`` (m): the MPC's auxiliary acceleration.
    - ``tau`` (n): N m (N for a prismatic joint); ``error`` (2m): [e, e'].

    - ``singularity_measure`` (1): det J* (signed) for a square J*, else the manipulability,
      with the monitor status of ``singularity_stop.SingularityStop``: the run
      stops when it falls below ``singularity_threshold``.

    Numeric parameter (joint space, a FreeFloatingModel): ``model_factors``, the controller model's
    inertia factors of its ``body_names`` (Eq. (5-15); default the model's own), read by a torque
    compiled with them as inputs (``FreeFloatingLaw.compile_joint_torque(factors=True)``), so one
    diagram serves a sweep's ``--perturb model`` samples; :meth:`set_model_factors` sets them.
    """

    def __init__(self, law: FreeFloatingLaw, use_mpc: bool = False,
                 singularity_threshold: float | None = None, parameters=None):
        super().__init__()
        if not isinstance(law, FreeFloatingLaw):
            raise TypeError(f"law must be a FreeFloatingLaw, got {type(law).__name__}")
        # an adaptive law: the links whose inertial parameters arrive at ``theta_hat`` (10 each)
        self._parameters, self._applied = (None if parameters is None else tuple(parameters)), None
        self.law, self.use_mpc, self.space = law, bool(use_mpc), law.space
        self.m, self.has_integral = law.m, law.has_integral
        if law.space == "cartesian":
            if singularity_threshold is None:
                raise ValueError("singularity_threshold is needed in Cartesian space")
            singularity_threshold = positive("singularity_threshold", singularity_threshold)
        self.singularity_threshold = singularity_threshold
        m = law.m
        self.desired_port = self.DeclareVectorInputPort("desired", 3 * m)
        self.measured_port = self.DeclareVectorInputPort("measured", law.layout.size)
        self.integral_port = self.DeclareVectorInputPort("integral", m) if law.has_integral else None
        self.u_port = self.DeclareVectorInputPort("u_mpc", m) if self.use_mpc else None
        self.theta_port = (None if self._parameters is None else
                           self.DeclareVectorInputPort("theta_hat", 10 * len(self._parameters)))
        self.DeclareVectorOutputPort("tau", BasicVector(law.n), self._calc_tau,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})
        # the error reads desired and measured alone: an outer loop fed by it whose output comes back
        # at u_mpc without a state in between (pd_hinf) is no algebraic loop
        self.DeclareVectorOutputPort("error", BasicVector(2 * m), self._calc_error,
                                     prerequisites_of_calc={self.desired_port.ticket(),
                                                            self.measured_port.ticket()})
        self._factors_index = None
        names = getattr(law.model, "body_names", None) if law.space == "joint" else None
        own = getattr(law.model, "inertia_factors", None)
        if names is not None and own is not None:
            self._factors_index = self.DeclareNumericParameter(BasicVector([float(own.get(x, 1.0)) for x in names]))
        if law.space == "cartesian":
            if type(self) is FreeFloatingTorqueLaw:
                raise TypeError("a Cartesian law is a CartesianFreeFloatingTorqueLaw (free_floating_torque_law())")
            self.sigma_port = self.DeclareVectorInputPort("sigma_0", 1)
            self._declare_singularity_stop(law.n, 1)

    def _measured(self, context):
        y = self.measured_port.Eval(context)
        if not is_finite(y):
            raise FloatingPointError(f"{self.get_name()}: non-finite measured signals at "
                                     f"t = {context.get_time():.6f} s")
        return y

    def _calc_error(self, context, output):
        output.SetFromVector(self.law.error(self.desired_port.Eval(context), self._measured(context)))

    def _apply_parameters(self, context):
        """Load the estimate at ``theta_hat`` into the law's model when it changed (an adaptive law)."""
        if self.theta_port is None:
            return
        theta = self.theta_port.Eval(context)
        key = theta.tobytes()
        if key != self._applied:
            self.law.model.set_inertial_parameters(self._parameters, theta)
            self._applied = key

    def _inputs(self, context):
        self._apply_parameters(context)
        d, y = self.desired_port.Eval(context), self._measured(context)
        z = self.integral_port.Eval(context) if self.integral_port is not None else None
        u = self.u_port.Eval(context) if self.u_port is not None else None
        return d, y, z, u

    def _calc_tau(self, context, output):
        if self.law.factor_names is None:
            output.SetFromVector(self.law.torque(*self._inputs(context)))
            return
        factors = context.get_numeric_parameter(self._factors_index).value()
        output.SetFromVector(self.law.torque(*self._inputs(context), factors=factors))

    def set_model_factors(self, context, factors=None) -> None:
        """Put the controller model's inertia factors ({link name: factor > 0}; links not named: 1;
        None: all 1) in this system's ``context``. ValueError unless the law's torque takes them
        (``FreeFloatingLaw.compile_joint_torque(factors=True)``) or for a link it does not know."""
        names = self.law.factor_names
        if names is None:
            raise ValueError("model_factors: this law's torque holds its model's inertias "
                             "(compile_joint_torque(factors=True) first)")
        factors = dict(factors or {})
        unknown = sorted(set(factors) - set(names))
        if unknown:
            raise ValueError(f"model_factors: no link with mass named {', '.join(unknown)} (links: {', '.join(names)})")
        context.get_mutable_numeric_parameter(self._factors_index).SetFromVector(
            [float(factors.get(x, 1.0)) for x in names])

    def torque_series(self, desired, measured, integral=None, u_mpc=None) -> np.ndarray:
        """The torque (rows per sample, N m) this law outputs for logged inputs (no singularity stop)."""
        rows = []
        for i in range(len(desired)):
            z = None if integral is None else integral[i]
            u = None if u_mpc is None else u_mpc[i]
            rows.append(self.law.torque(desired[i], measured[i], z, u))
        return np.array(rows)


class CartesianFreeFloatingTorqueLaw(SingularityStop, FreeFloatingTorqueLaw):
    """:class:`FreeFloatingTorqueLaw` in Cartesian space, with the singularity stop
    (``singularity_stop.SingularityStop``: input ``shortfall`` (1), output ``tau_and_shortfall``
    (n + 1), ``singularity_measure`` (1), discrete state sigma_0 (1))."""

    def _torque_and_rate(self, context):
        sigma, thr, rate = self.sigma_port.Eval(context)[0], self.threshold(context), None

        def check(measure):
            nonlocal rate
            rate = shortfall_rate_one(thr, sigma, measure)
            if rate > 0.0:
                raise BelowThreshold

        try:
            tau = self.law.torque(*self._inputs(context), check=check)
        except BelowThreshold:
            tau = np.zeros(self.law.n)  # a stage below the threshold: the run stops at this step's end
        return tau, rate

    def _calc_tau(self, context, output):
        output.SetFromVector(self._torque_and_rate(context)[0])

    def _signed_measure(self, context):
        self._apply_parameters(context)
        return [self.law.signed_singularity_measure(self._measured(context))]

    def _singularity_message(self, context, w):
        q = self.measured_port.Eval(context)[self.law.layout.q]
        return (f"dynamic singularity at t = {context.get_time():.6f} s: the singularity measure went below "
                f"{self.threshold(context):g} in the step ending here ({w[0]:.6g} now) at q = "
                f"{np.array2string(np.degrees(q), precision=3)} deg")


def free_floating_torque_law(law: FreeFloatingLaw, use_mpc: bool = False,
                             singularity_threshold: float | None = None, parameters=None) -> FreeFloatingTorqueLaw:
    """The torque-law system of ``law``: with the singularity stop in Cartesian space; ``parameters``
    (link names) adds the adaptive law's ``theta_hat`` input."""
    cls = CartesianFreeFloatingTorqueLaw if getattr(law, "space", None) == "cartesian" else FreeFloatingTorqueLaw
    return cls(law, use_mpc, singularity_threshold, parameters)



__all__ = ["CartesianFreeFloatingTorqueLaw", "CartesianTorqueLaw", "DEFAULT_SINGULARITY_THRESHOLD", "DynamicSingularityError",
           "FreeFloatingTorqueLaw", "free_floating_torque_law",
           "JointSpaceTorqueLaw"]
