"""The nonlinear MPC of ``ffsms_drake.mpc.nmpc`` as a sampled Drake controller (issue #21, items 1 and 4)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.common.checks import positive
from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.mpc.nmpc import NMPCSolution, NonlinearMPC
from ffsms_drake.mpc.nmpc_model import ThesisPrediction

__all__ = ["NMPC_STATS_FIELDS", "NonlinearMPCController"]

#: The cumulative counts of the ``stats`` output, in this order.
NMPC_STATS_FIELDS = ("solves", "failures", "fallbacks", "total_iterations", "max_iterations")

DISTURBANCE_GAIN = 0.5  # the default of ``disturbance_gain`` (see the class docstring)


class NonlinearMPCController(LeafSystem):
    """Sampled nonlinear MPC: one :class:`~ffsms_drake.mpc.nmpc.NonlinearMPC` solve per sample.

    .. pydrake_system::

        name: NonlinearMPCController
        input_ports:
        - measured
        - desired
        output_ports:
        - tau
        - stats

    At every sample t_k = k ``period`` (from t = 0), in a periodic discrete update:

    1. x_k = (theta0, q, q') from the measured signals (``DiscreteFFSMSModel.state_from_measured``).
    2. Offset-free disturbance estimate (the input-disturbance model of offset-free MPC:
       Pannocchia & Rawlings, "Disturbance models for offset-free model-predictive control",
       AIChE J. 49(2), 2003; here with a one-step gradient observer instead of their Kalman
       filter): with x_pred = f(x_{k-1},
       u_{k-1} + d_hat) predicted at the last sample over one period by the controller's model,
       d_hat += disturbance_gain * pinv(G) (x_k - x_pred), G = df/du there (AutoDiffXd). A
       constant joint-torque disturbance d (Scenario 1's) leaves x_k - x_pred = G (d - d_hat) up to
       second order, so d_hat converges to d geometrically with ratio 1 - disturbance_gain; the
       OCP then plans with u + d_hat, which removes the offset. pinv weighs the rad and rad/s
       rows alike (the rate rows dominate: G's position rows are O(period^2)).
    3. The reference (p, v) of ``reference`` at the node times t_k + j horizon / N, j = 0..N. In
       Cartesian space it is shifted by the output offset o = y_meas - h_hat(x_k) (the measured
       end-effector pose and rate minus the model's at the measured joint state: the output
       disturbance of offset-free MPC), the pose part extrapolated over the horizon with the
       rate part (the pose offset's derivative), so that the plan drives the measured pose, not
       the model's, onto the path. o is zero when the model's kinematics are the plant's (to
       1e-12 on either plant); a wrong length or mass distribution (S2's worst-case model) makes
       it centimetres: over S2's first 2 s (no disturbance) the max error is 4.5e-2 m without
       the offset, 5.8e-4 m with it held over the horizon and 5.7e-6 m extrapolated.
    4. The OCP solved from x_k, warm-started from the last successful plan shifted by the time
       since it was made; u_0 is applied and held to t_{k+1} (a zero-order hold).

    Failures (issue #21 item 4): when the solve fails, returns a non-finite torque or exceeds
    ``settings.time_budget``, the controller applies the last successful plan's input for the
    current time (the plan shifted), if it has one left and it is finite; otherwise the PD
    model-based torque of ``fallback_gains`` (``model_based_torque`` on the ``desired`` and
    ``measured`` inputs); if even that is not finite, the torque held. Whatever is applied is
    clipped to tau_max (the solver holds the box to its tolerance only). The
    torque is never NaN. A non-finite measurement skips the solve (the PD law, then the hold);
    a state the OCP refuses as diverged (``ffsms_drake.mpc.nmpc.MAX_STATE``) is a failed solve.

    The same controller serves a file robot's OCP (``NonlinearMPC`` on a FreeFloatingModel): its
    state, offset and observer come from the OCP's prediction model (``mpc.nmpc_model``), its
    fallback is ``fallback_law`` (the general law's torque); the spatial Cartesian output offset is
    not applied (an offset of the attitude is not wired; it is zero with the model's kinematics).

    Ports (the thesis arm's sizes; a file robot's n joints and m axes in brackets):
        measured (input, 14 [the robot's ``MeasuredLayout``; [q, q'] in joint space]): the signals
            of Section 4.4 (``ffsms_drake.model.signals.MEASURED_NAMES``), rad, rad/s, m, m/s.
        desired (input, 9 [3m]): [x_d, x_d', x_d''] from the planner, used only by the PD fallback.
        tau (output, 3 [n]): joint torques, N m, a discrete state held between samples.
        stats (output, 5): cumulative counts ``NMPC_STATS_FIELDS``: solves, failures (solves not
            used), fallbacks (samples that applied the PD law), total_iterations and
            max_iterations (the solver's iterations; as neither solver reports them through
            pydrake, the dynamics-gradient evaluations of a solve).

    Discrete state (groups; n_x states, n joints): 0: tau (n, N m); 1: stats (5); 2: memory
    [x_pred (n_x), d_hat (n, N m), pinv(G) (n n_x, row-major n x n_x), has_prediction (1)]; 3:
    plan [u_0..u_{N-1} (nN, N m),
    the plan's time (1, s), valid (1)]; 4: the latest solve [samples so far, wall time (s), solved]. Everything
    that changes during a run is in the Context, so one controller serves any number of contexts.

        solve_time (output, 3): [the samples so far, the wall time of the latest sample's solve
            (s), 1 if that sample solved, else 0]: any logger that records it at least once per
            sample gives every solve once (:meth:`solve_times_from_log`).

    Args:
        ocp: the NonlinearMPC (its model is the controller's).
        reference: t -> (p (m,), v (m,), a (m,)) of the tracked coordinates in SI units (e.g.
            ``QuinticTrajectory.evaluate``).
        period: the sample period, s (a binary fraction keeps the samples on the integrator's grid).
        fallback_gains: ControlGains of the PD fallback (e.g. ``ControlGains.pd()``).
        fallback_law: (desired, measured) -> tau, the fallback torque (required for a file
            robot's OCP; default the thesis arm's ``model_based_torque`` with ``fallback_gains``).
        disturbance_gain: the observer gain in [0, 2) (0: no estimate). Default 0.5: on the
            S1-like run (``benchmarks/bench_nmpc.py``'s loop, 0.5 s) the max error over [0.25,
            0.5] s is 1.5e-8 m with 0.5 or 1 and 6.5e-6 m without the estimate; 1 lowers the
            first samples' error (4.1e-6 against 4.8e-6 m) but, with the model's link 3 25 %
            too heavy and S1's disturbance, the loop diverges within 1 s at 1 and 1.5 and tracks
            to 4.8e-5 (rad, the worst axis) at 0.5.
        u_initial: the torque before the first sample (n, N m; default 0).
    """

    def __init__(self, ocp: NonlinearMPC, reference, *, period: float, fallback_gains: ControlGains,
                 disturbance_gain: float = DISTURBANCE_GAIN, u_initial=None, fallback_law=None):
        super().__init__()
        if not isinstance(ocp, NonlinearMPC):
            raise ValueError(f"ocp must be a NonlinearMPC, got {type(ocp).__name__}")
        if not callable(reference):
            raise ValueError("reference must be a callable t -> (p, v, a)")
        period = positive("period", period)
        if not isinstance(fallback_gains, ControlGains):
            raise ValueError(f"fallback_gains must be ControlGains, got {type(fallback_gains).__name__}")
        g = disturbance_gain
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (0.0 <= g < 2.0):
            raise ValueError(f"disturbance_gain must be a number in [0, 2), got {g!r}")
        nu, nx = ocp.n_u, ocp.n_x
        u0 = np.zeros(nu) if u_initial is None else np.asarray(u_initial, dtype=float).reshape(-1)
        if u0.shape != (nu,) or not np.all(np.isfinite(u0)):
            raise ValueError(f"u_initial must have {nu} finite entries, got {u_initial!r}")
        thesis = isinstance(ocp.prediction, ThesisPrediction)
        if fallback_law is None and not thesis:
            raise ValueError("a file robot's NMPC needs its fallback_law (the general law's torque)")
        if fallback_law is not None and not callable(fallback_law):
            raise ValueError("fallback_law must be a callable (desired, measured) -> tau")
        self.ocp = ocp
        self.reference = reference
        self.period = period
        self.fallback_gains = fallback_gains
        self.disturbance_gain = float(g)
        N = ocp.N
        # the one-period predictor of the disturbance observer (the OCP's interval may differ)
        self._predictor = ocp.prediction.with_interval(period)
        if fallback_law is None:
            law_model = reduced_model(ocp.params)
            fallback_law = (lambda desired, y: model_based_torque(law_model, fallback_gains, ocp.space, desired, y,
                                                                  h_cm=ocp.h_cm))
        self._fallback = fallback_law
        self._tau_max = ocp._tau_max
        self._nx, self._nu = nx, nu
        self.lead = 0.0  # s: see compensate_sample_delay

        self._measured = self.DeclareVectorInputPort("measured", BasicVector(ocp.prediction.layout.size))
        self._desired = self.DeclareVectorInputPort("desired", BasicVector(3 * ocp.m))
        self._tau_index = self.DeclareDiscreteState(u0)
        self._stats_index = self.DeclareDiscreteState(np.zeros(len(NMPC_STATS_FIELDS)))
        self._mem_index = self.DeclareDiscreteState(np.zeros(nx + nu + nu * nx + 1))
        self._plan_index = self.DeclareDiscreteState(np.zeros(nu * N + 2))
        self._solve_index = self.DeclareDiscreteState(np.zeros(3))
        self.DeclareStateOutputPort("tau", self._tau_index)
        self.DeclareStateOutputPort("stats", self._stats_index)
        self.DeclareStateOutputPort("solve_time", self._solve_index)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=period, offset_sec=0.0, update=self._update)

    def compensate_sample_delay(self) -> None:
        """Plan for a plant that receives each torque one period late (``ComputationDelay`` in
        ``sample`` mode): at t_k the torque over [t_k, t_{k+1}) is already u_{k-1}, so the OCP starts
        from x_{k+1} = f(x_k, u_{k-1} + d_hat), predicted over one period by the observer's model, with
        the reference from t_{k+1}; the observer predicts with the torque the plant receives. Without
        it S1's deadbeat NMPC diverges under the delay (``benchmarks/nmpc_real_time.py``). Call before
        the first Context is made."""
        self.lead = self.period

    @staticmethod
    def solve_times_from_log(rows) -> np.ndarray:
        """The wall time of every solve (s), once each, from logged ``solve_time`` rows (rows x 3; a
        sample's row may repeat, as a logger per integrator step records it)."""
        rows = np.asarray(rows, float).reshape(-1, 3)
        _, first = np.unique(rows[:, 0], return_index=True)
        once = rows[np.sort(first)]
        return once[(once[:, 0] > 0) & (once[:, 2] > 0.5), 1].copy()

    @staticmethod
    def solve_time_summary(solve_times) -> dict:
        """dict(median, p95, max, count) of a run's solve times (s; NaN when there were none)."""
        t = np.asarray(solve_times, float)
        if t.size == 0:
            return dict(median=math.nan, p95=math.nan, max=math.nan, count=0)
        return dict(median=float(np.median(t)), p95=float(np.percentile(t, 95)), max=float(t.max()),
                    count=int(t.size))

    def _prediction(self, x, tau):
        """(f(x, tau) over one period, pinv(df/du)) by one AutoDiffXd pass seeded on tau."""
        f, _, G = self._predictor.step(x, np.asarray(tau, float), False)
        return f, np.linalg.pinv(G)

    def _update(self, context, discrete_state):
        ocp, N = self.ocp, self.ocp.N
        nx, nu = self._nx, self._nu
        i_d, i_g, i_has = nx, nx + nu, nx + nu + nu * nx  # where d_hat, pinv(G), the flag sit in memory
        pN = nu * N
        t = context.get_time()
        y = self._measured.Eval(context)
        tau_view = discrete_state.get_mutable_vector(self._tau_index).get_mutable_value()
        stats = discrete_state.get_mutable_vector(self._stats_index).get_mutable_value()
        mem = discrete_state.get_mutable_vector(self._mem_index).get_mutable_value()
        plan = discrete_state.get_mutable_vector(self._plan_index).get_mutable_value()
        solve = discrete_state.get_mutable_vector(self._solve_index).get_mutable_value()
        solve[0], solve[1], solve[2] = solve[0] + 1.0, 0.0, 0.0
        u_prev = np.array(tau_view)
        x = ocp.prediction.state_from_measured(y) if np.all(np.isfinite(y)) else None
        ahead = self.lead  # 0, or one period: u_prev reaches the plant over [t_k, t_{k+1})

        d_hat = np.array(mem[i_d:i_g])
        if x is not None and mem[i_has] > 0.5 and self.disturbance_gain > 0:
            innovation = x - mem[0:nx]
            step = self.disturbance_gain * (mem[i_g:i_has].reshape(nu, nx) @ innovation)
            if np.all(np.isfinite(step)):
                d_hat = d_hat + step

        x_start = x
        if x is not None and ahead > 0:
            try:
                x_start, _ = self._prediction(x, u_prev + d_hat)
            except (ArithmeticError, ValueError, np.linalg.LinAlgError):
                x_start = None
            if x_start is not None and not np.all(np.isfinite(x_start)):
                x_start = None
        u = None
        if x_start is not None:
            has_plan = plan[pN + 1] > 0.5
            warm = plan[:pN].reshape(N, nu) if has_plan else None
            sol: NMPCSolution | None
            try:
                rows = []
                for j in range(N + 1):
                    p, v, _ = self.reference(t + ahead + j * ocp.dt)
                    rows.append(np.concatenate([p, v]))
                y_ref = np.array(rows)
                o = ocp.prediction.output_offset(y, x) if ocp.space == "cartesian" else None
                if o is not None:  # the output offset: pose, rate
                    lead = ahead + ocp.dt * np.arange(N + 1)[:, None]  # from t_k, where o was measured
                    y_ref = y_ref - np.hstack([o[:3] + lead * o[3:], np.broadcast_to(o[3:], (N + 1, 3))])
                sol = ocp.solve(x_start, y_ref, u_prev, d_hat, warm_start=warm,
                                elapsed=(t + ahead - plan[pN]) if has_plan else None)
            except (ValueError, RuntimeError):  # a non-finite reference, a solver error: a failure
                sol = None
            stats[0] += 1
            if sol is not None:
                solve[1], solve[2] = sol.solve_time, 1.0
                n_it = sol.iterations if sol.iterations >= 0 else sol.evaluations
                stats[3] += n_it
                stats[4] = max(stats[4], n_it)
            if sol is not None and sol.success and np.all(np.isfinite(sol.u)):
                u = sol.u[0].copy()
                plan[:pN] = sol.u.ravel()
                plan[pN], plan[pN + 1] = t + ahead, 1.0
            else:
                stats[1] += 1
        if u is None and plan[pN + 1] > 0.5:
            k = int(math.floor((t + ahead - plan[pN]) / ocp.dt + 1e-9))
            if 0 <= k < N and np.all(np.isfinite(plan[nu * k:nu * k + nu])):
                u = np.array(plan[nu * k:nu * k + nu])  # the last good plan, shifted
        if u is None:
            stats[2] += 1
            desired = self._desired.Eval(context)
            try:
                u = np.array(self._fallback(desired, y), dtype=float)
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                u = np.full(nu, np.nan)
            if not np.all(np.isfinite(u)):
                u = u_prev  # finite: it is a state that only ever receives finite values
        if self._tau_max is not None:
            # the box holds to the solver's tolerance only (IPOPT relaxes bounds by 1e-8
            # relative): the actuator saturates exactly at the limit
            u = np.clip(u, -self._tau_max, self._tau_max)
        tau_view[:] = u

        if x is not None:
            try:
                # the torque the plant receives until t_{k+1}: u, or with the lead (ahead) u_prev
                x_pred, pinv_g = self._prediction(x, (u_prev if ahead > 0 else u) + d_hat)
            except (ArithmeticError, ValueError, np.linalg.LinAlgError):  # an overflowed state
                x_pred = pinv_g = np.full(1, np.nan)
            if np.all(np.isfinite(x_pred)) and np.all(np.isfinite(pinv_g)):
                mem[0:nx], mem[i_g:i_has], mem[i_has] = x_pred, pinv_g.ravel(), 1.0
            else:
                mem[i_has] = 0.0
        else:
            mem[i_has] = 0.0
        mem[i_d:i_g] = d_hat
