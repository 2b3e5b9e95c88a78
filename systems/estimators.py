"""Kalman estimators (EKF, UKF) as sampled Drake systems (issue #19)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiscreteStateIndex, LeafSystem

from ffsms_drake.common.checks import finite_vector
from ffsms_drake.estimation.ekf import (
    ExtendedKalmanFilter,
    FilterStep,
    KalmanFilterBase,
    check_covariance,
)
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter

__all__ = ["EKFEstimator", "KalmanEstimator", "UKFEstimator", "UPDATE_EVENTS"]

#: Values of the ``update_event`` argument (see :class:`KalmanEstimator`).
UPDATE_EVENTS = ("discrete", "unrestricted")

# discrete state groups
_X, _P, _NU, _FLAGS = 0, 1, 2, 3
# entries of the flags group (_FROM_MEASURED: 0 no, 1 take x from the first y, 2 x0 is that y's state)
_NIS, _STARTED, _FROM_MEASURED = 0, 1, 2


class KalmanEstimator(LeafSystem):
    """A discrete-time Kalman filter (``ExtendedKalmanFilter`` or ``UnscentedKalmanFilter``)
    sampled at the model's period Ts.

    .. pydrake_system::

        name: KalmanEstimator
        input_ports:
        - measured
        - tau
        output_ports:
        - estimate
        - covariance
        - measured_estimate
        - innovation
        - nis

    Every sample t_k = k Ts (from t = 0) one periodic update performs one filter cycle
    (:meth:`~ffsms_drake.estimation.ekf.KalmanFilterBase.step`):

    1. predict (x_{k-1|k-1}, P_{k-1|k-1}) to (x_{k|k-1}, P_{k|k-1}) with the ``tau`` input
       read at t_k, taken as the torque held over [t_{k-1}, t_k) (at the first sample, k = 0,
       there is no prediction);
    2. update with the ``measured`` input y_k read at t_k; at the first sample of a filter that
       starts from its first measurement (``x0=None``, or ``from_first_measurement``) the estimate
       is that measurement's state, not updated with it a second time.

    The state then holds x_{k|k}, P_{k|k}, so the ``estimate`` output over [t_k, t_{k+1}) uses
    y_k. Drake evaluates an update at t_k on the inputs as they are at t_k before any update of
    that instant: a torque zero-order held at the same samples (a ZeroOrderHold of period Ts,
    or a discrete controller's output) still shows the value it held over [t_{k-1}, t_k), which
    is exactly the torque the prediction needs. A torque that varies between samples is taken
    at its value at t_k^-, an O(Ts) approximation of the model's zero-order hold.

    With ``update_event="unrestricted"`` the same cycle runs as a periodic unrestricted
    update, which the Simulator applies before the discrete updates (and so before a
    ZeroOrderHold samples) at the same instant: a torque law reading ``estimate`` and sampled
    by a hold at t_k then uses x_{k|k} (no one-sample delay), as the loop's MPC does with
    ``controller.sampling: zoh``. The inputs are still those before the instant's updates.

    The outputs depend on the state only (no direct feedthrough), so the estimator may close a
    loop through a controller with feedthrough.

    Ports:
        measured (input, n_y): the (noisy) measured signals, the model's order (the 14 of
            Section 4.4 for DiscreteFFSMSModel, the robot's ``MeasuredLayout`` for DiscreteArmModel; SI units, rad, rad/s, m, m/s). The filter uses
            its ``measurement_indices`` of them.
        tau (input, n_u): the applied (commanded) torque, N m, held over the sample; without
            an estimated disturbance (the filter estimates d when the model's state has it).
        estimate (output, n_s): x_{k|k} (the model's state units; n_s = n_x, or the stored state
            of an error-state model, ``model.state_size``: a spatial base's quaternion).
        covariance (output, n_x^2): P_{k|k} flattened row-major.
        measured_estimate (output, n_y): h(x_{k|k}), all the measured signals rebuilt from the
            estimate, for a controller to read in place of the noisy ``measured``.
        innovation (output, m): nu_k = y_k - h(x_{k|k-1}) on the used signals (0 before the
            first sample).
        nis (output, 1): nu_k^T S_k^-1 nu_k (0 before the first sample).

    Discrete state (groups): 0: x (n_s); 1: P (n_x^2, row-major); 2: innovation (m);
    3: [nis, started (0/1), initialise from the first measurement (0/1)].

    Args:
        filter: an ``ExtendedKalmanFilter`` or ``UnscentedKalmanFilter`` (any
            ``KalmanFilterBase``); its model's Ts is the period.
        P0: initial covariance, n_x x n_x, symmetric PSD.
        x0: initial estimate (n_x), or None: x_{0|0} = model.state_from_measured(y_0) at
            the first sample (before it, ``estimate`` reads zeros).
        update_event: "discrete" (default) or "unrestricted" (above).

    Raises:
        TypeError if ``filter`` is not a KalmanFilterBase; ValueError naming ``x0``, ``P0`` or
        ``update_event``. At a sample, ValueError naming ``measured`` or ``tau`` if an input is
        not finite.
    """

    def __init__(self, filter: KalmanFilterBase, P0, x0=None, *, update_event: str = "discrete"):
        super().__init__()
        if not isinstance(filter, KalmanFilterBase):
            raise TypeError(f"filter must be an ExtendedKalmanFilter or UnscentedKalmanFilter, got "
                            f"{type(filter).__name__}")
        if update_event not in UPDATE_EVENTS:
            raise ValueError(f"update_event must be one of {UPDATE_EVENTS}, got {update_event!r}")
        self.filter = filter
        self.model = filter.model
        n, m = filter.n_x, filter.m
        self.n_x, self.n_u, self.n_y, self.m, self.Ts = n, filter.n_u, filter.n_y, m, filter.Ts
        self.n_s = filter.n_s
        x_init, P_init, flags = self._initial(x0, P0)
        self._measured = self.DeclareVectorInputPort("measured", self.n_y)
        self._tau = self.DeclareVectorInputPort("tau", self.n_u)
        self.DeclareDiscreteState(x_init)
        self.DeclareDiscreteState(P_init.reshape(-1))
        self.DeclareDiscreteState(np.zeros(m))
        self.DeclareDiscreteState(flags)
        if update_event == "discrete":
            self.DeclarePeriodicDiscreteUpdateEvent(self.Ts, 0.0, self._discrete_update)
        else:
            self.DeclarePeriodicUnrestrictedUpdateEvent(self.Ts, 0.0, self._unrestricted_update)
        self.update_event = update_event
        self.DeclareStateOutputPort("estimate", DiscreteStateIndex(_X))
        self.DeclareStateOutputPort("covariance", DiscreteStateIndex(_P))
        self.DeclareVectorOutputPort("measured_estimate", self.n_y, self._calc_measured_estimate,
                                     prerequisites_of_calc={self.discrete_state_ticket(DiscreteStateIndex(_X))})
        self.DeclareStateOutputPort("innovation", DiscreteStateIndex(_NU))
        self.DeclareVectorOutputPort("nis", 1, self._calc_nis,
                                     prerequisites_of_calc={self.discrete_state_ticket(DiscreteStateIndex(_FLAGS))})

    def _initial(self, x0, P0):
        P = check_covariance("P0", P0, self.n_x)
        if x0 is None:
            # a valid state (a unit quaternion) for the outputs before the first sample
            x = self.model.origin() if hasattr(self.model, "origin") else np.zeros(self.n_s)
            return x, P, np.array([0.0, 0.0, 1.0])
        return finite_vector("x0", x0, self.n_s), P, np.array([0.0, 0.0, 0.0])

    def set_initial_estimate(self, context, x0, P0, *, from_first_measurement: bool = False) -> None:
        """Restart the filter in ``context`` (this system's or its diagram's root context) from
        the prior (x0, P0) at the next sample; ``x0=None`` takes it from that sample's y.

        ``from_first_measurement``: x0 is already the state of the next sample's measurement
        (``model.state_from_measured(y_0)``), so that sample starts the filter without updating
        with y_0 again (as ``x0=None`` does), while the outputs read x0 before it."""
        x, P, flags = self._initial(x0, P0)
        if from_first_measurement:
            if x0 is None:
                raise ValueError("from_first_measurement needs x0 (the first measurement's state)")
            flags = np.array([0.0, 0.0, 2.0])
        ctx = self.GetMyMutableContextFromRoot(context)
        ctx.SetDiscreteState(_X, x)
        ctx.SetDiscreteState(_P, P.reshape(-1))
        ctx.SetDiscreteState(_NU, np.zeros(self.m))
        ctx.SetDiscreteState(_FLAGS, flags)

    # -- the update ------------------------------------------------------------------------

    def cycle(self, context):
        """The :class:`~ffsms_drake.estimation.ekf.FilterStep` of the update at this context's
        time (the inputs as they are in ``context``), without changing the context."""
        y = self._measured.Eval(context)
        u = self._tau.Eval(context)
        if not np.all(np.isfinite(y)):
            raise ValueError(f"measured must be finite at t = {context.get_time()}, got {y!r}")
        if not np.all(np.isfinite(u)):
            raise ValueError(f"tau must be finite at t = {context.get_time()}, got {u!r}")
        n = self.n_x
        x = context.get_discrete_state(_X).value().copy()
        P = context.get_discrete_state(_P).value().reshape(n, n).copy()
        flags = context.get_discrete_state(_FLAGS).value()
        if flags[_STARTED]:
            return self.filter._step(x, P, u, y)
        if flags[_FROM_MEASURED]:
            # the first estimate IS the first measurement's state: updating it with that same y again
            # would count y_0 twice and make P overconfident (NEES 10.9 against a bound of 8.1 on S4)
            if flags[_FROM_MEASURED] == 1.0:
                x = finite_vector("model.state_from_measured(y)", self.model.state_from_measured(y), self.n_s)
            return FilterStep(x=x, P=P, x_pred=x.copy(), P_pred=P.copy(), innovation=np.zeros(self.m),
                              S=None, nis=0.0)
        return self.filter._step(x, P, None, y)

    def _write(self, s, discrete_state):
        discrete_state.get_mutable_vector(_X).SetFromVector(s.x)
        discrete_state.get_mutable_vector(_P).SetFromVector(s.P.reshape(-1))
        discrete_state.get_mutable_vector(_NU).SetFromVector(s.innovation)
        discrete_state.get_mutable_vector(_FLAGS).SetFromVector([s.nis, 1.0, 0.0])

    def _discrete_update(self, context, discrete_state):
        self._write(self.cycle(context), discrete_state)

    def _unrestricted_update(self, context, state):
        self._write(self.cycle(context), state.get_mutable_discrete_state())

    # -- outputs ---------------------------------------------------------------------------

    def _calc_measured_estimate(self, context, output):
        x = context.get_discrete_state(_X).value()
        output.SetFromVector(np.asarray(self.model.h(x), dtype=float))

    def _calc_nis(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(_FLAGS).GetAtIndex(_NIS))

    # -- readers ---------------------------------------------------------------------------

    def estimate(self, context) -> np.ndarray:
        """x in ``context`` (this system's or the root's), a copy."""
        return self.GetMyContextFromRoot(context).get_discrete_state(_X).value().copy()

    def covariance(self, context) -> np.ndarray:
        """P in ``context`` as an n_x x n_x array (a copy)."""
        ctx = self.GetMyContextFromRoot(context)
        return ctx.get_discrete_state(_P).value().reshape(self.n_x, self.n_x).copy()


class EKFEstimator(KalmanEstimator):
    """:class:`KalmanEstimator` with an :class:`~ffsms_drake.estimation.ekf.ExtendedKalmanFilter`
    (model, Q, R, measurement_indices); the other arguments are KalmanEstimator's.

    .. pydrake_system::

        name: EKFEstimator
        input_ports:
        - measured
        - tau
        output_ports:
        - estimate
        - covariance
        - measured_estimate
        - innovation
        - nis
    """

    def __init__(self, model, Q, R, P0, x0=None, *, measurement_indices=None,
                 update_event: str = "discrete"):
        super().__init__(ExtendedKalmanFilter(model, Q, R, measurement_indices), P0, x0,
                         update_event=update_event)


class UKFEstimator(KalmanEstimator):
    """:class:`KalmanEstimator` with an :class:`~ffsms_drake.estimation.ukf.UnscentedKalmanFilter`
    (model, Q, R, measurement_indices, alpha, beta, kappa); the other arguments are
    KalmanEstimator's.

    .. pydrake_system::

        name: UKFEstimator
        input_ports:
        - measured
        - tau
        output_ports:
        - estimate
        - covariance
        - measured_estimate
        - innovation
        - nis
    """

    def __init__(self, model, Q, R, P0, x0=None, *, measurement_indices=None, alpha: float = 1.0,
                 beta: float = 2.0, kappa: float = 0.0, update_event: str = "discrete"):
        super().__init__(UnscentedKalmanFilter(model, Q, R, measurement_indices, alpha=alpha,
                                               beta=beta, kappa=kappa), P0, x0,
                         update_event=update_event)
