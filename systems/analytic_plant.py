"""The analytic FFSMS plant: Eq. (2-56) integrated as a Drake LeafSystem."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.systems.watched_parameters import WatchedParameters


class AnalyticFFSMSPlant(WatchedParameters, LeafSystem):
    """Free-floating planar 3-DoF manipulator integrated from its reduced dynamics.

    .. pydrake_system::

        name: AnalyticFFSMSPlant
        input_ports:
        - tau
        output_ports:
        - measured
        - state
        - acceleration

    - ``tau`` (3): joint torques, N m.
    - ``measured`` (14): q1..q3 (rad), q1'..q3' (rad/s), theta0 (rad),
      theta0' (rad/s), x_E, y_E (m, from the system CM), theta_E (rad),
      x_E', y_E' (m/s), theta_E' (rad/s); see ``ffsms_drake.model.signals``.
    - ``state`` (8): theta0, q1..q3, theta0', q1'..q3'.
    - ``acceleration`` (3): q1''..q3'' (rad/s^2), the state derivative's (Drake's cached time
      derivatives, the integrator's own): direct feedthrough from ``tau``.

    Continuous state (7): theta0, q1..q3, q1'..q3'. theta0' is not a state:
    it follows from the conserved angular momentum h_CM (Eq. (2-28)).

    Numeric parameters (in the Context, so one diagram serves a sweep's samples): the Table 5-1
    parameters (15: m0..m3 kg, I0..I3 kg m^2, l1..l3 m, r0..r3 m) and h_CM (1, kg m^2/s), set by
    :meth:`set_parameters`; ``params`` and ``h_cm`` are their defaults. The calcs read them from the
    Context once they may have left the defaults (``systems.watched_parameters``: set_parameters, or
    a Context found different at the Simulator's initialization); until then they use the defaults'
    evaluation, which saves 17-20 % of a thesis run.

    Args:
        params: the true plant parameters.
        h_cm: the system's angular momentum about its CM, kg m^2/s (default 0,
            as in the thesis).
    """

    def __init__(self, params: FFSMSParameters, h_cm: float = 0.0):
        super().__init__()
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self.params = params
        self.h_cm = float(h_cm)
        self._params_index = self._declare_watched_parameter(_vector(params))
        self._h_index = self._declare_watched_parameter([self.h_cm])
        # the shared scalar evaluator of the Context's parameters (``reduced_model``, one per
        # parameter set): the measured output, the derivatives and a controller with the same
        # (perfect) model share one evaluation per stage
        self._last = (_vector(params).tobytes(), reduced_model(params))
        self._default = (self._last[1], self.h_cm)
        self.DeclareContinuousState(7)
        self.tau_port = self.DeclareVectorInputPort("tau", 3)
        self.DeclareVectorOutputPort(
            "measured", BasicVector(14), self._calc_measured,
            prerequisites_of_calc={self.all_state_ticket(), self.all_parameters_ticket()},
        )
        self.DeclareVectorOutputPort(
            "state", BasicVector(8), self._calc_state,
            prerequisites_of_calc={self.all_state_ticket(), self.all_parameters_ticket()},
        )
        self.DeclareVectorOutputPort(
            "acceleration", BasicVector(3), self._calc_acceleration,
            prerequisites_of_calc={self.xcdot_ticket()},
        )

    def set_parameters(self, context, params: FFSMSParameters, h_cm: float = 0.0) -> None:
        """Put the plant's parameters and h_CM (kg m^2/s) in this system's ``context``."""
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self._mark_parameters_moved()
        context.get_mutable_numeric_parameter(self._params_index).SetFromVector(_vector(params))
        context.get_mutable_numeric_parameter(self._h_index).SetFromVector([float(h_cm)])

    def _model(self, context):
        """(ReducedModel of the Context's parameters, its h_CM)."""
        if not self.parameters_moved:
            return self._default
        v = context.get_numeric_parameter(self._params_index).value()
        key = v.tobytes()
        if key != self._last[0]:
            r = v.tolist()
            self._last = (key, reduced_model(FFSMSParameters(m=r[0:4], I=r[4:8], l=r[8:11], r=r[11:15])))
        return self._last[1], context.get_numeric_parameter(self._h_index).GetAtIndex(0)

    def set_initial_state(self, context, q, qdot=(0.0, 0.0, 0.0), theta0: float = 0.0):
        """Set theta0 (rad), q (rad) and q' (rad/s) in this system's ``context``."""
        x = np.concatenate([[theta0], np.asarray(q, float), np.asarray(qdot, float)])
        if x.shape != (7,):
            raise ValueError("q and qdot must have 3 entries each")
        context.SetContinuousState(x)

    def DoCalcTimeDerivatives(self, context, derivatives):
        """theta0', q' and q'' from the reduced dynamics at the input torques."""
        x = context.get_continuous_state_vector().CopyToVector().tolist()
        qdot = x[4:7]
        tau = self.tau_port.Eval(context).tolist()
        model, h_cm = self._model(context)
        th0dot, a1, a2, a3 = model.rates(x[1:4], qdot, tau, h_cm)  # Eq. (2-28), Eq. (2-56)
        derivatives.SetFromVector([th0dot, *qdot, a1, a2, a3])

    def _calc_acceleration(self, context, output):
        output.SetFromVector(self.EvalTimeDerivatives(context).CopyToVector()[4:7])

    def _calc_measured(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector().tolist()
        model, h_cm = self._model(context)
        output.SetFromVector(model.measured(x[0], x[1:4], x[4:7], h_cm))

    def _calc_state(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector().tolist()
        model, h_cm = self._model(context)
        th0dot = model.bias(x[1:4], x[4:7], h_cm)[2]  # Eq. (2-28)
        output.SetFromVector(np.array([*x[:4], th0dot, *x[4:7]]))


def _vector(params: FFSMSParameters) -> np.ndarray:
    """The numeric parameter of ``params``: m0..m3, I0..I3, l1..l3, r0..r3."""
    return np.array([*params.m, *params.I, *params.l, *params.r], dtype=float)
