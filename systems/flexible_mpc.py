"""The linear MPC on the flexible robot's own model (``ffsms_drake.mpc.flexible_mpc``) as a sampled
Drake system: ``controller.kind: flexible_mpc`` (issue #33, item 3).

Each sample it rebuilds the model's state from the flexible plant's signals (link encoders, motor
encoders, the links' strain gauges, the base's attitude and rate), linearises the flexible
MultibodyPlant there by AutoDiffXd, predicts the tracking error, the springs' deflection rates and
the pieces' bending rates over its horizon and holds the first torque of the optimal sequence.
An input-disturbance estimate (the joint torque that explains the last sample's prediction error)
makes it offset-free under a constant disturbance, as the NMPC's observer does.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.blas_threads import single_blas_thread
from ffsms_drake.model.free_floating import END_EFFECTOR_FRAME
from ffsms_drake.mpc.flexible_mpc import (
    FlexibleMPC,
    FlexibleMPCSettings,
    discretise_affine,
    linearise_dynamics,
    prediction_matrices,
)

#: Rows of the end-effector's spatial velocity [w; v] that are the tracked axes' rates.
_TASK_ROWS = {"planar": [3, 4, 2], "spatial": [3, 4, 5, 0, 1, 2]}


class FlexibleMPCController(LeafSystem):
    """Linear MPC with the deflections in its state, re-linearised at every sample.

    .. pydrake_system::

        name: FlexibleMPCController
        input_ports:
        - desired
        - measured
        output_ports:
        - tau
        - error

    ``desired`` (3m): [x_d, x_d', x_d''] of the planner (for ``error``). ``measured``: the flexible
    plant's ``flexible_measured`` (``MeasuredLayout(n, mode, motors=True, segments=p)``). ``tau``
    (n, N m): the held torque. ``error`` (2m): [e, e'] as the rigid law computes it (the logs).
    Discrete state: the torque (n, N m), the disturbance estimate d_hat (n, N m), the state the
    last sample predicted for this one (the model's nq + nv) and a flag that it is set; one update
    per ``settings.dt``.

    Args:
        model: a ``FlexiblePlant`` of the controller's model (the robot as the controller knows it).
        law: the rigid ``FreeFloatingLaw`` whose ``error`` and ``space`` the MPC tracks.
        reference: t -> (x_d, x_d', x_d'') (the planner's trajectory, SI).
        settings: a ``FlexibleMPCSettings``.
        disturbance_gain: the disturbance estimate's gain per sample in [0, 1] (0: none).
        linear_momentum: the base's linear momentum the model assumes (kg m/s; default zero).
    """

    def __init__(self, model, law, reference, settings: FlexibleMPCSettings, *, disturbance_gain: float = 0.5,
                 linear_momentum=None):
        super().__init__()
        if not 0.0 <= disturbance_gain <= 1.0:
            raise ValueError(f"disturbance_gain must be in [0, 1], got {disturbance_gain}")
        self.model, self.rigid_law, self.reference, self.settings = model, law, reference, settings
        self.gain, self._P = float(disturbance_gain), linear_momentum
        n, plant = model.n, model.plant
        self.n, self.m = n, law.m
        self.mpc = FlexibleMPC(settings, n)
        self._plant_ad = plant.ToAutoDiffXd()
        self._ad_context = self._plant_ad.CreateDefaultContext()
        self._context = model.CreateDefaultContext()
        self._pc = model.plant_context(self._context)
        self._ee = plant.GetFrameByName(END_EFFECTOR_FRAME)
        self._B_tau = model.actuation_matrix()
        self._D = model.deflection_rate_rows()
        self._joint_rates = np.zeros((n, plant.num_velocities()))
        for i, j in enumerate(model.arm_joints):
            self._joint_rates[i, j.velocity_start()] = 1.0
        self._nq, nx = plant.num_positions(), plant.num_multibody_states()
        self._rigid = law.layout.size
        self._w_y = self.mpc.weights(self.m, self._D.shape[0])
        self._desired = self.DeclareVectorInputPort("desired", BasicVector(3 * self.m))
        self._measured = self.DeclareVectorInputPort("measured", BasicVector(model.flexible_layout.size))
        self._tau = self.DeclareDiscreteState(np.zeros(n))
        self._mem = self.DeclareDiscreteState(np.zeros(n + nx + 1))
        self.DeclareStateOutputPort("tau", self._tau)
        self.DeclareVectorOutputPort("error", BasicVector(2 * self.m), self._calc_error)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=settings.dt, offset_sec=0.0, update=self._update)

    def _calc_error(self, context, output):
        y = self._measured.Eval(context)[:self._rigid]
        output.SetFromVector(self.rigid_law.error(self._desired.Eval(context), y))

    def _output_rows(self) -> np.ndarray:
        """C of the prediction's outputs over z = x - x_0: the tracked positions (over q) and rates
        (over v), the springs' and pieces' rates, the arm joints' rates (over v)."""
        plant, pc, nq = self.model.plant, self._pc, self._nq
        nv = plant.num_velocities()
        if self.rigid_law.space == "joint":
            Jq = np.zeros((self.n, nq))
            Jv = np.zeros((self.n, nv))
            for i, j in enumerate(self.model.arm_joints):
                Jq[i, j.position_start()] = Jv[i, j.velocity_start()] = 1.0
        else:
            rows = _TASK_ROWS[self.model.mode]
            W = plant.world_frame()
            Jq = plant.CalcJacobianSpatialVelocity(pc, JacobianWrtVariable.kQDot, self._ee, np.zeros(3), W, W)[rows]
            Jv = plant.CalcJacobianSpatialVelocity(pc, JacobianWrtVariable.kV, self._ee, np.zeros(3), W, W)[rows]
        m, k = Jq.shape[0], self._D.shape[0]
        C = np.zeros((2 * m + k + self.n, nq + nv))
        C[:m, :nq], C[m:2 * m, nq:], C[2 * m:2 * m + k, nq:], C[2 * m + k:, nq:] = Jq, Jv, self._D, self._joint_rates
        return C

    def _update(self, context, discrete_state):
        with single_blas_thread():  # small matrices: threads only wait for each other (common.blas_threads)
            self._sample(context, discrete_state)

    def _sample(self, context, discrete_state):
        s, n, t = self.settings, self.n, context.get_time()
        y = np.asarray(self._measured.Eval(context))
        u_0 = np.asarray(context.get_discrete_state(self._tau).value())
        mem = np.asarray(context.get_discrete_state(self._mem).value()).copy()
        d_hat, x_pred, has = mem[:n], mem[n:-1], mem[-1]
        self.model.state_from_measured(self._context, y, self._P)
        plant = self.model.plant
        x_0 = plant.GetPositionsAndVelocities(self._pc)
        A, Bg, f = linearise_dynamics(self._plant_ad, self._ad_context, x_0, self._B_tau @ (u_0 + d_hat))
        B = Bg @ self._B_tau
        A_d, B_d, c_d = discretise_affine(A, B, f, s.dt)
        if has and self.gain > 0.0:  # the torque that explains what the last prediction missed
            nq = self._nq  # the rates only: the base's translation is not measured (state_from_measured)
            d_hat = d_hat + self.gain * np.linalg.lstsq(B_d[nq:], (x_0 - x_pred)[nq:], rcond=None)[0]
            A, Bg, f = linearise_dynamics(self._plant_ad, self._ad_context, x_0, self._B_tau @ (u_0 + d_hat))
            A_d, B_d, c_d = discretise_affine(A, Bg @ self._B_tau, f, s.dt)
        C = self._output_rows()
        G, s_y = prediction_matrices(A_d, B_d, c_d, C, s.N)
        y_rigid = y[:self._rigid]
        v_0 = x_0[self._nq:]
        rates = np.concatenate([-self._D @ v_0, -self._joint_rates @ v_0])
        r = []
        for k in range(1, s.N + 1):
            p, v, a = self.reference(t + k * s.dt)
            e = self.rigid_law.error(np.concatenate([p, v, a]), y_rigid)
            r.append(np.concatenate([e, rates]))
        W, _ = self.mpc.solve(G, s_y, np.concatenate(r), self._w_y, u_0)
        tau = u_0 + W[0]
        discrete_state.set_value(self._tau, tau)
        mem[:n], mem[n:-1], mem[-1] = d_hat, x_0 + B_d @ W[0] + c_d, 1.0
        discrete_state.set_value(self._mem, mem)


__all__ = ["FlexibleMPCController"]
