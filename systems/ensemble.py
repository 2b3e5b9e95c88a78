"""Ensembles: N closed loops that differ only in their parameters, as one set of Drake systems.

A Monte-Carlo over parameters runs the same loop hundreds of times; evaluating N
members per Python call instead of one divides the interpreter's share of the
work by about N. Every vector port and state here holds N members per signal,
signal-major: entry ``k * N + i`` is signal k of member i. The arithmetic is
:class:`ffsms_drake.model.reduced_model.ReducedModel` on arrays, elementwise and in
the order of the single-member systems, so with a fixed-step integrator each
member's trajectory is bit for bit the one its own closed loop
(``diagrams.closed_loop``) produces; the tests check this.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive
from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.model.signals import tracked_slices
from ffsms_drake.mpc.design import LaguerreMPCDesign
from ffsms_drake.systems.controllers import DEFAULT_SINGULARITY_THRESHOLD
from ffsms_drake.systems.singularity_stop import SHORTFALL_TOLERANCE, SingularityStop, shortfall_rate


def _check_size(n: int) -> int:
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"ensemble size must be an integer >= 1, got {n!r}")
    return int(n)


# The Table 5-1 parameters of one member as a numeric parameter: m0..m3, I0..I3, l1..l3, r0..r3.
_FIELDS = ("m", "I", "l", "r")
PARAMETER_SIZE = 15


def parameter_vector(params_list) -> np.ndarray:
    """The members' parameter sets as one vector, member-major (``PARAMETER_SIZE`` entries each)."""
    return np.array([x for p in params_list for f in _FIELDS for x in getattr(p, f)], dtype=float)


def parameters_of(vector) -> tuple:
    """The FFSMSParameters of each member of a :func:`parameter_vector` (the same floats)."""
    v = np.asarray(vector, dtype=float).reshape(-1, PARAMETER_SIZE).tolist()
    return tuple(FFSMSParameters(m=row[0:4], I=row[4:8], l=row[8:11], r=row[11:15]) for row in v)


class _ModelOfContext:
    """The ReducedModel of the parameter sets in a system's numeric parameter: built once per value
    (the last few kept), so a diagram run for sample after sample builds each member set's model
    once and a run evaluates it as before (``stacked``: ``ReducedModel.stack``, else one shared
    ``ReducedModel``)."""

    _KEEP = 4

    def __init__(self, index: int, stacked: bool, default):
        self.index, self.stacked = index, stacked
        self._models = {}
        self._remember(parameter_vector(default.params if stacked else [default.params]).tobytes(), default)

    def _remember(self, key, model):
        self._models[key] = model
        while len(self._models) > self._KEEP:
            del self._models[next(iter(self._models))]
        self._last = (key, model)

    def __call__(self, context) -> ReducedModel:
        v = context.get_numeric_parameter(self.index).value()
        key = v.tobytes()
        if key == self._last[0]:
            return self._last[1]
        model = self._models.get(key)
        if model is None:
            params = parameters_of(v)
            model = ReducedModel.stack(params) if self.stacked else ReducedModel(params[0])
        self._remember(key, model)
        return model


class EnsembleAnalyticPlant(LeafSystem):
    """N analytic FFSMS plants (Eq. (2-56)), one parameter set each.

    .. pydrake_system::

        name: EnsembleAnalyticPlant
        input_ports:
        - tau
        output_ports:
        - measured

    - ``tau`` (3N): joint torques, N m.
    - ``measured`` (14N): the 14 signals of :class:`AnalyticFFSMSPlant` per member.

    Continuous state (7N): theta0, q1..q3, q1'..q3' (rad, rad/s), signal-major.

    Numeric parameters (in the Context, so one diagram runs chunk after chunk of a sweep): the
    members' Table 5-1 parameter sets (``parameter_vector``, 15N) and the angular momentum about
    the CM (1, kg m^2/s, the same for all members); :meth:`set_parameters` sets them.

    Args:
        params_list: the N true parameter sets (the default parameters).
        h_cm: angular momentum about the CM, kg m^2/s, the same for all members (default parameter).
    """

    def __init__(self, params_list, h_cm: float = 0.0):
        super().__init__()
        self.params_list = tuple(params_list)
        self.n = _check_size(len(self.params_list))
        self.h_cm = float(h_cm)
        self._params_index = self.DeclareNumericParameter(BasicVector(parameter_vector(self.params_list)))
        self._h_index = self.DeclareNumericParameter(BasicVector([self.h_cm]))
        self._model = _ModelOfContext(self._params_index, True, ReducedModel.stack(self.params_list))
        self.DeclareContinuousState(7 * self.n)
        self.tau_port = self.DeclareVectorInputPort("tau", 3 * self.n)
        self.DeclareVectorOutputPort("measured", BasicVector(14 * self.n), self._calc_measured,
                                     prerequisites_of_calc={self.all_state_ticket()})

    def set_parameters(self, context, params_list, h_cm: float = 0.0) -> None:
        """Put the N members' parameter sets and h_CM (kg m^2/s) in this system's ``context``."""
        params_list = tuple(params_list)
        if len(params_list) != self.n or not all(isinstance(p, FFSMSParameters) for p in params_list):
            raise ValueError(f"params_list must be {self.n} FFSMSParameters, got {len(params_list)} entries")
        context.get_mutable_numeric_parameter(self._params_index).SetFromVector(parameter_vector(params_list))
        context.get_mutable_numeric_parameter(self._h_index).SetFromVector([float(h_cm)])

    def _h_cm(self, context) -> float:
        return context.get_numeric_parameter(self._h_index).GetAtIndex(0)

    def set_initial_state(self, context, q, qdot, theta0):
        """q, qdot (N x 3, rad and rad/s) and theta0 (N, rad), one row per member."""
        q, qdot = np.asarray(q, float).reshape(self.n, 3), np.asarray(qdot, float).reshape(self.n, 3)
        theta0 = np.asarray(theta0, float).reshape(self.n)
        context.SetContinuousState(np.concatenate([theta0, q.T.ravel(), qdot.T.ravel()]))

    def DoCalcTimeDerivatives(self, context, derivatives):
        """Every member's theta0', q' and q'' from the reduced dynamics, as arrays."""
        x = context.get_continuous_state_vector().CopyToVector().reshape(7, self.n)
        tau = self.tau_port.Eval(context).reshape(3, self.n)
        th0d, a1, a2, a3 = self._model(context).rates([x[1], x[2], x[3]], [x[4], x[5], x[6]],
                                                      [tau[0], tau[1], tau[2]], self._h_cm(context))  # Eq. (2-28), Eq. (2-56)
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([th0d, x[4:7].ravel(), a1, a2, a3]))

    def _calc_measured(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector().reshape(7, self.n)
        y = self._model(context).measured(x[0], [x[1], x[2], x[3]], [x[4], x[5], x[6]], self._h_cm(context))
        output.SetFromVector(np.concatenate(y))


class EnsembleTrackingError(LeafSystem):
    """e = x_d - x, e' = x_d' - x' per member (the ensemble's :class:`TrackingError`).

    .. pydrake_system::

        name: EnsembleTrackingError
        input_ports:
        - desired
        - measured
        output_ports:
        - error
        - position_error

    ``desired`` (9) is shared; ``measured`` (14N); ``error`` (6N); ``position_error`` (3N).
    """

    def __init__(self, space: str, n: int):
        super().__init__()
        self.n = _check_size(n)
        self._pos, self._vel = tracked_slices(space)
        self.desired_port = self.DeclareVectorInputPort("desired", 9)
        self.measured_port = self.DeclareVectorInputPort("measured", 14 * self.n)
        self.DeclareVectorOutputPort("error", BasicVector(6 * self.n), self._calc_error)
        self.DeclareVectorOutputPort("position_error", BasicVector(3 * self.n), self._calc_position_error)

    def _differences(self, context, which):
        """[x_d - x] (and [x_d' - x'] with ``which`` = 2) for every member, signal-major."""
        d = self.desired_port.Eval(context)
        y = self.measured_port.Eval(context).reshape(14, self.n)
        return np.concatenate([d[3 * k + i] - y[rows][i]
                               for k, rows in enumerate((self._pos, self._vel)[:which]) for i in range(3)])

    def _calc_error(self, context, output):
        output.SetFromVector(self._differences(context, 2))

    def _calc_position_error(self, context, output):
        output.SetFromVector(self._differences(context, 1))


class EnsembleTorqueLaw(SingularityStop, LeafSystem):
    """The model-based torque laws of Chapter 4 for N members: joint space Eq. (4-3), Eq. (4-6), Eq. (4-8)
    or Cartesian space Eq. (4-20), Eq. (4-23), Eq. (4-25).

    .. pydrake_system::

        name: EnsembleTorqueLaw
        input_ports:
        - desired
        - measured
        - integral (only with K_I)
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - singularity_measure (Cartesian space only)

    ``desired`` (9) shared; ``measured`` (14N); ``integral`` and ``u_mpc`` (3N); ``tau`` (3N).
    No state. A non-finite measurement raises FloatingPointError naming the member. In Cartesian
    space ``singularity_measure`` (N) is each member's det J* (m^2, signed), with the
    monitor status of ``singularity_stop.SingularityStop``: the run stops when any member's
    |det J*| falls below ``singularity_threshold``, the message naming the member.

    Numeric parameter (in the Context): the controllers' Table 5-1 parameter set(s) of ``model``
    (``parameter_vector``: 15 shared, or 15N, one set per member), set by :meth:`set_parameters`.

    Args:
        model: the controllers' model (its parameters are the default ones): ``ReducedModel(params)``
            when all members share it, ``ReducedModel.stack(params_list)`` when each has its own.
        n: ensemble size.
        gains: ControlGains, shared.
        use_mpc: add ``u_mpc``.
        space: "joint" or "cartesian".
        singularity_threshold: m^2 (Cartesian).
    """

    def __init__(self, model: ReducedModel, n: int, gains: ControlGains, use_mpc: bool = False,
                 space: str = "joint", singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD):
        super().__init__()
        if not isinstance(model, ReducedModel):
            raise TypeError(f"model must be a ReducedModel, got {type(model).__name__}")
        if not isinstance(gains, ControlGains):
            raise TypeError(f"gains must be ControlGains, got {type(gains).__name__}")
        self.n = _check_size(n)
        if isinstance(model.params, tuple) and len(model.params) != self.n:
            raise ValueError(f"model has {len(model.params)} parameter sets, the ensemble {self.n} members")
        tracked_slices(space)  # refuses an unknown space
        self.space = space
        self.gains = gains
        self.use_mpc = bool(use_mpc)
        self.singularity_threshold = positive("singularity_threshold", singularity_threshold)
        self.stacked = isinstance(model.params, tuple)
        self._params_index = self.DeclareNumericParameter(BasicVector(
            parameter_vector(model.params if self.stacked else [model.params])))
        self._model = _ModelOfContext(self._params_index, self.stacked, model)
        self._default_model = model
        self.desired_port = self.DeclareVectorInputPort("desired", 9)
        self.measured_port = self.DeclareVectorInputPort("measured", 14 * self.n)
        self.integral_port = self.DeclareVectorInputPort("integral", 3 * self.n) if gains.has_integral else None
        self.u_mpc_port = self.DeclareVectorInputPort("u_mpc", 3 * self.n) if self.use_mpc else None
        self.DeclareVectorOutputPort("tau", BasicVector(3 * self.n), self._calc_tau,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})
        if space == "cartesian":
            self.sigma_port = self.DeclareVectorInputPort("sigma_0", self.n)
            self._declare_singularity_stop(3 * self.n, self.n)

    def set_parameters(self, context, params) -> None:
        """Put the controllers' parameters in this system's ``context``: one FFSMSParameters for a
        shared model, N (a sequence) for a stacked one, as the model it was built with."""
        params_list = tuple(params) if self.stacked else (params,)
        if len(params_list) != (self.n if self.stacked else 1) or not all(
                isinstance(p, FFSMSParameters) for p in params_list):
            raise ValueError(f"params must be {f'{self.n} FFSMSParameters' if self.stacked else 'one FFSMSParameters'}"
                             f" (the model this law was built with), got {params!r}"[:200])
        context.get_mutable_numeric_parameter(self._params_index).SetFromVector(parameter_vector(params_list))

    def torque_series(self, desired, measured, integral=None, u_mpc=None, context=None) -> np.ndarray:
        """The ``tau`` this law outputs for logged inputs (rows are samples): (T, 3N), N m; with the
        model parameters of ``context`` (this system's; default the ones it was built with).

        ``model_based_torque`` on (T, N) arrays, elementwise in the loop's order, so bit for bit
        what a logger on ``tau`` records (``tests/test_ensemble.py`` checks it against single runs).

        Args:
            desired (T, 9); measured (T, 14N); integral (T, 3N), PID only; u_mpc (T, 3N), MPC only.
        """
        n, T = self.n, np.shape(desired)[0]
        d = np.asarray(desired, dtype=float)
        y = np.asarray(measured, dtype=float).reshape(T, 14, n)

        def rows(value):
            return None if value is None else list(np.asarray(value, dtype=float).reshape(T, 3, n).transpose(1, 0, 2))

        if (integral is None) == (self.integral_port is not None) or (u_mpc is None) == self.use_mpc:
            raise ValueError("torque_series needs integral exactly for PID and u_mpc exactly with the MPC")
        model = self._default_model if context is None else self._model(context)
        tau = model_based_torque(model, self.gains, self.space, [d[:, k, None] for k in range(9)],
                                 list(y.transpose(1, 0, 2)), rows(integral), rows(u_mpc))
        return np.concatenate(tau, axis=1)

    def _member_error(self, context, what, bad):
        i = int(np.flatnonzero(bad)[0])
        return f"ensemble member {i} of {self.n}: {what} at t = {context.get_time():.6f} s"

    def _torque_and_rate(self, context):
        n = self.n
        d = self.desired_port.Eval(context).tolist()
        y = self.measured_port.Eval(context).reshape(14, n)
        finite = np.isfinite(y).all(axis=0)
        if not finite.all():
            raise FloatingPointError(self._member_error(context, "non-finite measured signals", ~finite))
        z = self.integral_port.Eval(context).reshape(3, n) if self.integral_port is not None else None
        u = self.u_mpc_port.Eval(context).reshape(3, n) if self.use_mpc else None

        # Eq. (4-3) to Eq. (4-8), Eq. (4-20) to Eq. (4-25), the same function as the single-member laws
        model = self._model(context)
        if self.space == "joint":
            return np.concatenate(model_based_torque(model, self.gains, self.space, d, list(y), z, u)), None
        jac = model.jacobian_star_and_dot(list(y[0:3]), list(y[3:6]))  # J*, J*', det J*: Eq. (2-37)
        rate = shortfall_rate(self.threshold(context), self.sigma_port.Eval(context), jac[2])
        with np.errstate(divide="ignore", invalid="ignore"):  # a member at det J* = 0 is zeroed below
            tau = model_based_torque(model, self.gains, self.space, d, list(y), z, u, jac=jac)
        below = rate > 0.0
        if below.any():  # those members' stages below the threshold: the run stops at this step's end
            tau = [np.where(below, 0.0, t) for t in tau]
        return np.concatenate(tau), rate

    def _calc_tau(self, context, output):
        output.SetFromVector(self._torque_and_rate(context)[0])

    def _signed_measure(self, context):
        y = self.measured_port.Eval(context).reshape(14, self.n)
        return self._model(context).jacobian_star_and_dot(list(y[0:3]), list(y[3:6]))[2]  # det J*, Eq. (2-37)

    def _singularity_message(self, context, w):
        thr = self.threshold(context)
        bad = np.abs(self.shortfall_port.Eval(context)) > SHORTFALL_TOLERANCE * thr
        i = int(np.flatnonzero(bad)[0])
        return self._member_error(context, f"dynamic singularity, |det J*| went below {thr:g} m^2 in the "
                                           f"step ending here ({w[i]:.6g} m^2 now)", bad)


class EnsembleLaguerreMPC(LeafSystem):
    """The unconstrained Laguerre MPC of :class:`LaguerreMPCController` for N members.

    .. pydrake_system::

        name: EnsembleLaguerreMPC
        input_ports:
        - x_m
        output_ports:
        - u
        - qp_stats

    ``x_m`` (6N): [e (3N), e' (3N)], signal-major; ``u`` (3N): u_MPC, a discrete
    state; ``qp_stats`` (5): all zero (no QP is solved unconstrained; the port
    keeps the single-member layout). Every dt (from t = 0):
    e'' = (e' - e'_prev) / dt (0 at the first sample), u' = -K x with
    x = [e', e'', e], Eq. (3-30); u += dt u', Eq. (3-32). A non-finite u raises
    FloatingPointError naming the member (the single-member controller holds it
    and counts a fallback; run such a member alone to see that). Constraints
    are not supported here: use the single-member systems.

    Args:
        designs: three LaguerreMPCDesign, one per axis, shared by the members.
        n: ensemble size.
        dt: sample period, s.
    """

    def __init__(self, designs, n: int, dt: float = 1.0 / 1024.0):
        super().__init__()
        designs = tuple(designs)
        if len(designs) != 3 or not all(isinstance(d, LaguerreMPCDesign) for d in designs):
            raise ValueError("designs must be three LaguerreMPCDesign (one per axis)")
        self.n = _check_size(n)
        self._dt = positive("dt", dt)
        self._K = [tuple(float(k) for k in d.K[0]) for d in designs]
        self._x_port = self.DeclareVectorInputPort("x_m", 6 * self.n)
        self._u_index = self.DeclareDiscreteState(3 * self.n)
        self._mem_index = self.DeclareDiscreteState(3 * self.n + 1)  # e' at the previous sample; started
        self.DeclareStateOutputPort("u", self._u_index)
        # no QP is ever solved here: a constant output, not a state the updates would copy
        self.DeclareVectorOutputPort("qp_stats", BasicVector(5), lambda context, out: out.SetZero(),
                                     prerequisites_of_calc={self.nothing_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self._dt, offset_sec=0.0, update=self._update)

    def _update(self, context, discrete_state):
        n, dt = self.n, self._dt
        xm = self._x_port.Eval(context).reshape(6, n)
        u_prev = context.get_discrete_state(self._u_index).value().reshape(3, n)
        mem = context.get_discrete_state(self._mem_index).value()
        started = mem[-1] > 0.5
        ed_prev = mem[:3 * n].reshape(3, n)
        u_new = np.empty((3, n))
        for j in range(3):
            e, ed = xm[j], xm[3 + j]
            edd = (ed - ed_prev[j]) / dt if started else np.zeros(n)
            k0, k1, k2 = self._K[j]
            udot = -(k0 * ed + k1 * edd + k2 * e)  # Eq. (3-30), as LaguerreMPCController
            uj = u_prev[j] + dt * udot  # Eq. (3-32)
            if not np.isfinite(uj).all():
                i = int(np.flatnonzero(~np.isfinite(uj))[0])
                raise FloatingPointError(f"ensemble member {i} of {n}: non-finite u_MPC at t = "
                                         f"{context.get_time():.6f} s")
            u_new[j] = uj
        discrete_state.get_mutable_vector(self._u_index).SetFromVector(u_new.ravel())
        discrete_state.get_mutable_vector(self._mem_index).SetFromVector(
            np.concatenate([xm[3:6].ravel(), [1.0]]))

