"""Closed loops: planner -> controller (+ MPC) -> (+ disturbance) -> plant -> (+ noise) -> controller.

``build_closed_loop(config)`` wires the diagram from a :class:`ClosedLoopConfig`
and returns it with handles to its systems and loggers; ``simulate(config)``
runs it and returns a :class:`ClosedLoopResult`.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, TriggerType
from pydrake.systems.primitives import Adder, LogVectorOutput, MatrixGain, ZeroOrderHold

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.diagrams.loop_config import ClosedLoopConfig
from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.estimation.ekf import ExtendedKalmanFilter, default_covariances
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    inverse_kinematics,
    jacobian,
    momentum_drift,
)
from ffsms_drake.model.signals import tracked_slices, tracking_error
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.mpc.constraints import ConstraintSchedule, Limits, TimeWindow
from ffsms_drake.mpc.design import error_model_design
from ffsms_drake.mpc.discrete_laguerre import error_model_discrete_design
from ffsms_drake.planning.quintic import QuinticTrajectory
from ffsms_drake.systems.controllers import CartesianController, JointSpaceController, TrackingError
from ffsms_drake.systems.discrete_laguerre_mpc import DiscreteLaguerreMPCController
from ffsms_drake.systems.disturbance import TorqueDisturbance
from ffsms_drake.systems.estimators import KalmanEstimator
from ffsms_drake.systems.free_floating_controllers import FreeFloatingController
from ffsms_drake.systems.laguerre_mpc import LaguerreMPCController
from ffsms_drake.systems.noise import MeasurementNoise
from ffsms_drake.systems.planner import JointTrajectoryPlanner, QuinticPlanner


def mpc_designs(gains: ControlGains, mpc_cfg) -> list:
    """One error-model design per axis (Eq. (4-10), Eq. (4-11)), computed once per distinct (K_P, K_D):
    the axes usually share one."""
    by_gains = {}
    for kp_kd in zip(gains.kp, gains.kd):
        if kp_kd not in by_gains:
            by_gains[kp_kd] = error_model_design(*kp_kd, N=mpc_cfg.N, Tp=mpc_cfg.Tp, R=mpc_cfg.R, p=mpc_cfg.p)
    return [by_gains[kp_kd] for kp_kd in zip(gains.kp, gains.kd)]


def discrete_mpc_designs(gains: ControlGains, mpc_cfg) -> list:
    """One discrete Laguerre design per axis (Wang Chapter 3) on the exact ZOH error model at
    ``mpc.dt``, with the continuous design's N, Tp and R (``error_model_discrete_design``); the
    Laguerre pole a = exp(-p dt) when ``mpc.p`` is set, else the discrete LQR's dominant pole."""
    by_gains = {}
    for kp, kd in zip(gains.kp, gains.kd):
        if (kp, kd) not in by_gains:
            a = None if mpc_cfg.p is None else math.exp(-mpc_cfg.p * mpc_cfg.dt)
            by_gains[(kp, kd)] = error_model_discrete_design(kp, kd, mpc_cfg.dt, a=a, N=mpc_cfg.N, Tp=mpc_cfg.Tp,
                                                            R=mpc_cfg.R)
    return [by_gains[k] for k in zip(gains.kp, gains.kd)]


def logged(handles, context, name):
    """The log of ``handles[name]`` (samples x signals), or None when that logger is absent."""
    lg = handles.get(name)
    return None if lg is None else lg.FindLog(context).data().T.copy()


def run_loop(diagram, handles, config: ClosedLoopConfig, start, *, on_simulator=None, seed=None):
    """Simulate ``diagram`` to ``config.t_final`` with the integrator of ``config``; returns (simulator, context).

    ``start`` is (q0, qdot0, theta0) as ``handles["plant"].set_initial_state`` takes it;
    ``seed`` seeds the diagram's random sources; ``on_simulator`` is given the configured
    Simulator before it runs.
    """
    sim = Simulator(diagram)
    ApplySimulatorConfig(config.simulator_config(), sim)
    if on_simulator is not None:
        on_simulator(sim)
    ctx = sim.get_mutable_context()
    if seed is not None:
        diagram.SetRandomContext(ctx, RandomGenerator(int(seed)))
    plant = handles["plant"]
    plant.set_initial_state(plant.GetMyMutableContextFromRoot(ctx), *start)
    est = handles.get("estimator")
    if est is not None:
        # the filter's prior x_{0|-1}: the state its first (noisy) measurement gives, before the
        # controller reads the estimate at t = 0 (the outputs would read zeros until the first sample)
        ectx = est.GetMyMutableContextFromRoot(ctx)
        y0 = est.GetInputPort("measured").Eval(ectx)
        est.set_initial_estimate(ctx, est.model.state_from_measured(y0), handles["estimator_P0"],
                                 from_first_measurement=True)
    hold = handles.get("torque_hold")
    if hold is not None:
        # the hold's value before its first sample is only logged (its update at t = 0 precedes the
        # first step): make it the law's torque at the start rather than zero
        hctx = hold.GetMyMutableContextFromRoot(ctx)
        hctx.SetDiscreteState(hold.get_input_port().Eval(hctx))
    sim.Initialize()
    sim.AdvanceTo(config.t_final)
    return sim, ctx


def read_logs(handles, context):
    """(t, desired, measured, u_mpc, integral, qp_stats) after a run: the logs every result is built from
    (None where that logger or the MPC is absent)."""
    t = handles["log_desired"].FindLog(context).sample_times().copy()
    return (t, logged(handles, context, "log_desired"), logged(handles, context, "log_measured"),
            logged(handles, context, "log_u_mpc"), logged(handles, context, "log_integral"),
            final_qp_stats(handles, context))


def final_qp_stats(handles, context):
    """The MPC's cumulative QP counts (``QP_STATS_FIELDS``) in ``context``, or None without an MPC."""
    mpc = handles.get("mpc")
    return None if mpc is None else mpc.GetOutputPort("qp_stats").Eval(mpc.GetMyContextFromRoot(context)).copy()


def trajectory_of(cfg: ClosedLoopConfig) -> QuinticTrajectory:
    """The configured quintic in SI units (rad for angular axes)."""
    tr = cfg.trajectory
    return QuinticTrajectory.from_boundary(tr.t_f, tr.si(tr.start), tr.si(tr.end), tr.si(tr.v0),
                                           tr.si(tr.vf), tr.si(tr.a0), tr.si(tr.af))


def gains_of(cfg: ClosedLoopConfig) -> ControlGains:
    """PID gains of Eq. (4-33) for "pid", PD gains of Eq. (4-29) for "pd", "pd_mpc" and "pd_dmpc"."""
    c = cfg.controller
    return ControlGains.pid(c.omega_n, c.zeta) if c.kind == "pid" else ControlGains.pd(c.omega_n, c.zeta)


def schedule_of(cfg: ClosedLoopConfig):
    """The MPC ConstraintSchedule in SI units, or None when unconstrained."""
    cons = cfg.controller.mpc.constraints
    if cons is None or (cons.output_max is None and cons.input_max is None):
        return None
    out = inp = None
    if cons.output_max is not None:
        out = Limits.symmetric(cfg.trajectory.si(cons.output_max), (TimeWindow(*cons.output_window),))
    if cons.input_max is not None:
        inp = Limits.symmetric(np.asarray(cons.input_max, float), (TimeWindow(*cons.input_window),))
    return ConstraintSchedule(input_limits=inp, output_limits=out, barrier_time=cons.barrier_time)


def initial_configuration(cfg: ClosedLoopConfig, plant_params):
    """(q0, qdot0, theta0) placing the true plant on the planned start (rad, rad/s, rad).

    Joint space: the start of the joint trajectory. Cartesian space: inverse
    kinematics of the start pose with the plant's own parameters (the arm is
    physically there), q' = J^-1 (x_d'(0) - (h / D) [-y_E, x_E, 1]): with the plant's
    momentum h_CM the base turns at h / D with the arm at rest (Eq. (2-28)), which turns the
    end-effector about the CM, and the arm starts moving against it.

    Raises:
        ConfigError: the start pose is unreachable.
    """
    tr = cfg.trajectory
    traj = trajectory_of(cfg)
    p0, v0, _ = traj.evaluate(0.0)
    th0 = np.radians(tr.theta0)
    if tr.space == "joint":
        return p0, v0, th0
    try:
        q0 = inverse_kinematics(plant_params, p0, th0, tr.elbow)
    except UnreachablePoseError as e:
        raise ConfigError(f"trajectory.start: {e}") from e
    v = np.asarray(v0, float) - cfg.h_cm * momentum_drift(plant_params, q0, th0)
    qd0 = np.linalg.solve(jacobian(plant_params, q0, th0), v) if np.any(v) else np.zeros(3)
    return q0, qd0, th0


def control_space(cfg: ClosedLoopConfig) -> str:
    """The space the controller tracks in: the trajectory's, or joint space for an optimized plan
    (the planner turns the Cartesian target into joint paths, issue #20)."""
    return "joint" if cfg.trajectory.planner == "optimized" else cfg.trajectory.space


def planned_path(cfg: ClosedLoopConfig, plant_params=None, model_params=None):
    """The optimized joint path of ``cfg`` (``trajectory.planner: optimized``): planned on the
    controller's model from where the arm is (the start pose by inverse kinematics with the
    plant's parameters) to the end pose, in ``trajectory.t_f``; cached, the plan being deterministic.

    Raises:
        ConfigError: the planner finds no path within the limits (the reason in the message).
    """
    # imported here: an IPOPT program only when a run asks for a plan
    from ffsms_drake.planning.pdw_planner import PlanLimits, PlanningInfeasible, plan_pdw_path

    plant_params = plant_params or cfg.plant_params.build("plant_params")
    model_params = model_params or cfg.model_params.build("model_params")
    q0, _, th0 = initial_configuration(cfg, plant_params)
    tr, pl = cfg.trajectory, cfg.trajectory.plan
    limits = PlanLimits(qdot_max=pl.qdot_max, qddot_max=pl.qddot_max,
                        singularity_threshold=cfg.controller.singularity_threshold, margin_factor=pl.margin_factor)
    th_target = None if pl.theta0_target is None else float(np.radians(pl.theta0_target))
    key = (model_params, tuple(np.round(q0, 15)), float(th0), tuple(tr.si(tr.end)), float(tr.t_f), pl.cost, limits,
           float(cfg.controller_h_cm()), th_target, int(pl.segments))
    if key not in _PLANS:
        try:
            _PLANS[key] = plan_pdw_path(model_params, q0, th0, tr.si(tr.end), tr.t_f, cost=pl.cost, limits=limits,
                                        h_cm=cfg.controller_h_cm(), theta0_target=th_target, segments=pl.segments)
        except PlanningInfeasible as e:
            raise ConfigError(f"trajectory.plan: {e}") from e
    return _PLANS[key]


_PLANS: dict = {}  # plans by their inputs (a plan takes seconds; every run of a scenario reuses it)


def make_estimator(cfg: ClosedLoopConfig, model_params, zoh: bool = False):
    """The KalmanEstimator of ``cfg.estimator`` on the controller's model (see ``EstimatorConfig``)."""
    e = cfg.estimator
    Ts = cfg.estimator_period()
    model = DiscreteFFSMSModel(model_params, Ts, h_cm=cfg.controller_h_cm(), with_disturbance=e.disturbance)
    r = e.measurement_variance if e.measurement_variance is not None else cfg.noise_variance
    Q, R = default_covariances(r, model.n_x, e.disturbance, Ts, acceleration_std=e.acceleration_std,
                               disturbance_rate_std=e.disturbance_rate_std)
    filt = (ExtendedKalmanFilter if e.kind == "ekf" else UnscentedKalmanFilter)(model, Q, R)
    p0 = np.full(model.n_x, e.initial_variance if e.initial_variance is not None else r)
    if e.disturbance:
        p0[-3:] = e.initial_disturbance_std**2
    # with a sampled torque law the estimate must be ready when the hold samples at t_k
    est = KalmanEstimator(filt, np.diag(p0), None, update_event="unrestricted" if zoh else "discrete")
    est.P0 = np.diag(p0)  # run_loop restarts the filter from its first measurement with it
    return est


def make_nmpc(cfg: ClosedLoopConfig, model_params, gains: ControlGains):
    """The NonlinearMPCController of ``cfg.controller.nmpc`` on the controller's model, tracking the
    configured quintic (SI units); the PD law of ``gains`` is its fallback."""
    # imported here: SNOPT / IPOPT programs only when a run asks for the NMPC
    from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
    from ffsms_drake.systems.nmpc import NonlinearMPCController

    n = cfg.controller.nmpc
    ocp = NonlinearMPC(model_params, control_space(cfg), NMPCSettings(**n.settings_kwargs()),
                       h_cm=cfg.controller_h_cm())
    kw = {} if n.disturbance_gain is None else {"disturbance_gain": float(n.disturbance_gain)}
    return NonlinearMPCController(ocp, trajectory_of(cfg).evaluate, period=n.period, fallback_gains=gains, **kw)


def tube_designs(cfg: ClosedLoopConfig, model_params, gains: ControlGains) -> list:
    """One tube-MPC design per axis (``ffsms_drake.mpc.tube``) for ``cfg``: the error model at
    ``mpc.dt`` with the PD gains and ``mpc.R``, the disturbance set from ``controller.tube``'s
    declared uncertainty (``disturbance_set.disturbance_bounds`` on the controller's model along the
    planned path; cached) unless ``w_bar`` / ``delta_bar`` are given."""
    from ffsms_drake.mpc.tube import design_tube_mpc

    t, m, tr = cfg.controller.tube, cfg.controller.mpc, cfg.trajectory
    if t.w_bar is not None:
        w_bar, delta_bar = np.asarray(t.w_bar, float), np.asarray(t.delta_bar, float)
    else:
        b = tube_disturbance_bounds(cfg, model_params, gains)
        w_bar, delta_bar = b.w_bar, b.delta_bar
    u_max = None if t.u_max is None else np.asarray(t.u_max, float)
    kw = {"cost": t.cost} if t.horizon is None else {"cost": t.cost, "horizon": int(t.horizon)}
    designs = []
    for j in range(3):
        args = (gains.kp[j], gains.kd[j], m.dt)
        common = dict(R=m.R, w_bar=float(w_bar[j]), delta_bar=float(delta_bar[j]),
                      u_max=None if u_max is None else float(u_max[j]), **kw)
        if t.e_max_factor is not None:
            # the tube's largest tightening (the nominal MPC gets the same constraint, untightened)
            e_j = t.e_max_factor * design_tube_mpc(*args, e_max=None, tighten=True, **common).t_first_max
        else:
            e_j = None if t.e_max is None else float(tr.si(t.e_max)[j])
        designs.append(design_tube_mpc(*args, e_max=e_j, tighten=t.tighten, **common))
    return designs


def tube_disturbance_bounds(cfg: ClosedLoopConfig, model_params, gains: ControlGains):
    """The disturbance set of ``cfg.controller.tube`` (``disturbance_set.disturbance_bounds``), cached by
    its inputs: every sample of a sweep with the same declared uncertainty reuses it."""
    from ffsms_drake.mpc.disturbance_set import EQ_5_15_RANGES, disturbance_bounds

    t, tr = cfg.controller.tube, cfg.trajectory
    key = (model_params, control_space(cfg), tuple(tr.si(tr.start)), tuple(tr.si(tr.end)), tuple(tr.si(tr.vf)),
           float(tr.t_f), tuple(gains.kp), tuple(gains.kd), float(cfg.controller.mpc.dt), tuple(t.torque_bound),
           float(t.parameter_spread), t.parameter_ranges, t.samples, int(t.seed), t.safety_factor, float(tr.theta0), int(tr.elbow),
           float(cfg.controller_h_cm()))
    if key not in _BOUNDS:
        kw = {k: v for k, v in (("samples", t.samples), ("safety_factor", t.safety_factor)) if v is not None}
        if t.parameter_ranges == "eq_5_15":
            kw["parameter_ranges"] = EQ_5_15_RANGES
        _BOUNDS[key] = disturbance_bounds(model_params, control_space(cfg), trajectory_of(cfg), gains,
                                          cfg.controller.mpc.dt, torque_bound=tuple(t.torque_bound),
                                          parameter_spread=float(t.parameter_spread), seed=int(t.seed),
                                          theta0=float(np.radians(tr.theta0)), elbow=int(tr.elbow),
                                          h_cm=cfg.controller_h_cm(), **kw)
    return _BOUNDS[key]


_BOUNDS: dict = {}  # disturbance sets by their inputs (each takes seconds)


def momentum_law(model_params, gains: ControlGains, h_cm: float) -> FreeFloatingLaw:
    """The general Cartesian law on the thesis's arm (its URDF from ``model_params``) at momentum h_CM."""
    model = FreeFloatingModel.from_string(ffsms_urdf(model_params), mode="planar")
    return FreeFloatingLaw(model, "cartesian", gains.kp, gains.kd, gains.ki, momentum=float(h_cm))


def log_output(port, builder, period):
    """A VectorLogSink on ``port``: every integrator step (period None) or periodic."""
    if period is None:
        return LogVectorOutput(port, builder, publish_triggers={TriggerType.kForced, TriggerType.kPerStep},
                               publish_period=0.0)
    return LogVectorOutput(port, builder, period)


def build_closed_loop(cfg: ClosedLoopConfig, *, log_torque: bool = False):
    """Wire the closed loop of ``cfg``. Returns (diagram, handles).

    handles: "plant", "planner", "controller", "mpc" (or None), "noise" (or
    None), "disturbance" (or None), "torque_hold" (the ZeroOrderHold of
    ``controller.sampling: zoh``, or None), and the loggers "log_desired",
    "log_measured" (true plant output), "log_measured_used" (what the
    controller sees, with noise), "log_error" (as the controller computes
    it), "log_u_mpc", "log_integral" (PID). The QP counts are
    cumulative: ``final_qp_stats`` reads them once, after the run.

    The commanded torque is not logged in the loop by default: a logger on
    ``tau`` would evaluate the torque law once more per step (about 7 % of a
    sampled PD + MPC run), at the step's end, where no integrator stage reuses
    it. :func:`simulate` recomputes it from the logged inputs of the law
    instead (``torque_series``, the same arithmetic). ``log_torque=True`` adds
    the loggers "log_tau" (commanded) and "log_tau_applied" (with the
    disturbance) as well.

    With ``controller.sampling: zoh`` the law's torque goes through a Drake
    ZeroOrderHold of period ``mpc.dt`` (sampled at t_k, held to t_{k+1}), the
    PID integral is a forward-Euler sum at that period, and the MPC updates by
    an unrestricted event, which the Simulator applies before the hold samples,
    so tau(t_k) uses u_MPC(t_k) (no computational delay). "log_tau" (and
    "log_tau_applied") are then always added: they log the held torque, which
    :func:`simulate` returns as ``tau``.
    """
    cfg.validate()
    plant_params = cfg.plant_params.build("plant_params")
    model_params = cfg.model_params.build("model_params")
    c = cfg.controller
    builder = DiagramBuilder()
    h = {}
    plant = h["plant"] = builder.AddNamedSystem("plant", make_plant(cfg.plant, plant_params, cfg.h_cm))
    h["plan"] = None
    if cfg.trajectory.planner == "optimized":
        h["plan"] = planned_path(cfg, plant_params, model_params)
        planner = h["planner"] = builder.AddNamedSystem(
            "planner", JointTrajectoryPlanner(h["plan"].to_piecewise_polynomial()))
    else:
        planner = h["planner"] = builder.AddNamedSystem("planner", QuinticPlanner(trajectory_of(cfg)))
    gains = gains_of(cfg)
    use_mpc = c.kind in ("pd_mpc", "pd_dmpc", "tube_mpc")
    zoh = c.sampling == "zoh"
    integral_step = c.mpc.dt if zoh else None
    h_model = cfg.controller_h_cm()
    if c.kind == "nmpc":
        ctrl = make_nmpc(cfg, model_params, gains)
        log_torque = True  # its torque is a held discrete state, no law to recompute it from
    elif control_space(cfg) == "joint":
        ctrl = JointSpaceController(model_params, gains, use_mpc, h_cm=h_model,  # Eq. (4-3) with C*_h, g_h
                                    integral_time_step=integral_step)
    elif h_model == 0.0:
        ctrl = CartesianController(model_params, gains, use_mpc, c.singularity_threshold,
                                   integral_time_step=integral_step)
    else:
        # the thesis's Cartesian law holds at h_CM = 0 only (Eq. (4-18)): the general law on its URDF,
        # which reads the same 14 signals (one measured layout, ``model.signals``)
        ctrl = FreeFloatingController(momentum_law(model_params, gains, h_model), use_mpc,
                                      c.singularity_threshold, integral_time_step=integral_step)
        log_torque = True  # the general law's torque is not recomputed from the logs
    ctrl = h["controller"] = builder.AddNamedSystem("controller", ctrl)
    builder.Connect(planner.GetOutputPort("desired"), ctrl.GetInputPort("desired"))
    if c.kind == "nmpc":
        # the error the run logs: the NMPC computes none of its own (it tracks a reference over a horizon)
        err = builder.AddNamedSystem("tracking_error", TrackingError(control_space(cfg)))
        builder.Connect(planner.GetOutputPort("desired"), err.GetInputPort("desired"))
        error_port = err.GetOutputPort("error")
    else:
        error_port = ctrl.GetOutputPort("error")

    measured = plant.GetOutputPort("measured")
    h["noise"] = None
    if cfg.noise_variance > 0:
        noise = h["noise"] = builder.AddNamedSystem(
            "noise", MeasurementNoise(cfg.noise_variance, 14, cfg.noise_sampling_interval))
        builder.Connect(measured, noise.GetInputPort("measured"))
        measured = noise.GetOutputPort("noisy")
    h["estimator"] = None
    if cfg.estimator.kind != "none":
        # the NMPC is sampled like a zoh law: the estimate must be ready when it samples
        est = h["estimator"] = builder.AddNamedSystem("estimator", make_estimator(cfg, model_params,
                                                                                zoh or c.kind == "nmpc"))
        h["estimator_P0"] = est.P0
        builder.Connect(measured, est.GetInputPort("measured"))
        measured = est.GetOutputPort("measured_estimate")  # the controller reads the estimate
        log_torque = True  # the law's inputs are the estimate's, not the logged measurements
    builder.Connect(measured, ctrl.GetInputPort("measured"))
    if c.kind == "nmpc":
        builder.Connect(measured, err.GetInputPort("measured"))

    tau = ctrl.GetOutputPort("tau")
    if cfg.estimator.feedforward:
        # tau = law - d_hat: the estimated joint disturbance fed forward (Eq. (5-5)'s d, estimated)
        n_x = h["estimator"].n_x
        minus_d = builder.AddNamedSystem("disturbance_feedforward",
                                         MatrixGain(-np.eye(3, n_x, n_x - 3)))
        builder.Connect(h["estimator"].GetOutputPort("estimate"), minus_d.get_input_port())
        total = builder.AddNamedSystem("torque_with_feedforward", Adder(2, 3))
        builder.Connect(tau, total.get_input_port(0))
        builder.Connect(minus_d.get_output_port(), total.get_input_port(1))
        tau = total.get_output_port()
    h["torque_hold"] = None
    if zoh:
        hold = h["torque_hold"] = builder.AddNamedSystem("torque_hold", ZeroOrderHold(c.mpc.dt, 3))
        builder.Connect(tau, hold.get_input_port())
        tau = hold.get_output_port()
        log_torque = True  # the law's output between samples is not what the plant receives
    if h["estimator"] is not None:
        # what the plant is commanded (held, with the feed-forward), without the unknown d: at t_k the
        # estimator reads the hold's value over [t_{k-1}, t_k), the input its prediction needs
        builder.Connect(tau, h["estimator"].GetInputPort("tau"))
    h["disturbance"] = None
    if np.any(np.asarray(cfg.disturbance) != 0):
        dist = h["disturbance"] = builder.AddNamedSystem("disturbance", TorqueDisturbance(cfg.disturbance))
        builder.Connect(tau, dist.GetInputPort("tau"))
        tau_applied = dist.GetOutputPort("tau_total")
    else:
        tau_applied = tau
    builder.Connect(tau_applied, plant.GetInputPort("tau"))

    h["mpc"] = None
    # Drake applies all unrestricted updates of an instant on the state before it, then the discrete
    # ones: with zoh the MPC updates first so the held torque uses u_MPC(t_k); with an estimator
    # (itself an unrestricted update) the MPC must read the estimate x_{k|k}, so it updates with the
    # hold, which then uses u_MPC(t_{k-1}) (a one-sample delay of the MPC's increment only; an
    # error x_d(t_k) - x_{k-1|k-1} would instead feed it the path's speed times the period)
    mpc_event = "unrestricted" if zoh and h["estimator"] is None else "discrete"
    if use_mpc:
        m = c.mpc
        if c.kind == "pd_dmpc":
            mpc = h["mpc"] = builder.AddNamedSystem("mpc", DiscreteLaguerreMPCController(
                discrete_mpc_designs(gains, m), dt=m.dt))
        elif c.kind == "tube_mpc":
            from ffsms_drake.systems.tube_mpc import TubeMPCController

            mpc = h["mpc"] = builder.AddNamedSystem("mpc", TubeMPCController(
                tube_designs(cfg, model_params, gains), dt=m.dt))
        else:
            mpc = h["mpc"] = builder.AddNamedSystem("mpc", LaguerreMPCController(
                mpc_designs(gains, m), dt=m.dt, schedule=schedule_of(cfg), solver=m.solver,
                acceleration_error=m.acceleration_error, update_event=mpc_event))
        builder.Connect(error_port, mpc.GetInputPort("x_m"))
        builder.Connect(mpc.GetOutputPort("u"), ctrl.GetInputPort("u_mpc"))
        h["log_u_mpc"] = log_output(mpc.GetOutputPort("u"), builder, cfg.publish_period)

    period = cfg.publish_period
    h["log_desired"] = log_output(planner.GetOutputPort("desired"), builder, period)
    h["log_measured"] = log_output(plant.GetOutputPort("measured"), builder, period)
    h["log_measured_used"] = log_output(measured, builder, period) if h["noise"] or h["estimator"] else None
    if h["estimator"] is not None:
        h["log_estimate"] = log_output(h["estimator"].GetOutputPort("estimate"), builder, period)
        h["log_covariance"] = log_output(h["estimator"].GetOutputPort("covariance"), builder, period)
        h["log_nis"] = log_output(h["estimator"].GetOutputPort("nis"), builder, period)
    h["log_integral"] = log_output(ctrl.GetOutputPort("integral"), builder, period) if gains.has_integral else None
    h["log_tau"] = log_output(tau, builder, period) if log_torque else None
    h["log_tau_applied"] = log_output(tau_applied, builder, period) if log_torque and h["disturbance"] else None
    h["log_error"] = log_output(error_port, builder, period)
    diagram = builder.Build()
    diagram.set_name(f"closed_loop_{cfg.name}")
    h["plant_params"], h["model_params"], h["gains"] = plant_params, model_params, gains
    return diagram, h


@dataclasses.dataclass
class ClosedLoopResult:
    """Logged signals of a closed-loop run; rows are samples at ``t`` (s).

    ``error`` is the true tracking error desired - actual (6: position, rate)
    from the plant's own output; ``error_seen`` what the controller computed
    (with noise). Angles in rad.
    """

    config: ClosedLoopConfig
    t: np.ndarray
    desired: np.ndarray  # (n, 9)
    measured: np.ndarray  # (n, 14), true plant output
    measured_used: np.ndarray  # (n, 14), what the controller saw
    tau: np.ndarray  # (n, 3), commanded
    tau_applied: np.ndarray  # (n, 3), with disturbance
    error: np.ndarray  # (n, 6), true
    error_seen: np.ndarray  # (n, 6)
    u_mpc: np.ndarray | None
    qp_stats: np.ndarray | None  # (5,), cumulative at the end
    wall_time_s: float
    q0: np.ndarray
    # with an estimator: x_hat (n, 7 or 10), P flattened (n, n_x^2), NIS (n, 1); else None
    estimate: np.ndarray | None = None
    covariance: np.ndarray | None = None
    nis: np.ndarray | None = None
    # the NMPC's cumulative counts by name (NMPC_STATS_FIELDS) and the wall time of each of its
    # solves, s (one per control step); None for the other controllers
    nmpc_stats: dict | None = None
    solve_times: np.ndarray | None = None
    # the tube MPC's error constraint per axis (SI; its designs' e_max), or None
    tube_e_max: np.ndarray | None = None

    @property
    def tracked(self) -> np.ndarray:
        """The tracked coordinates (joint angles or end-effector pose), (n, 3)."""
        return self.measured[:, tracked_slices(control_space(self.config))[0]]


def simulate(config: ClosedLoopConfig, *, initial_state=None, on_simulator=None,
             log_torque: bool = False) -> ClosedLoopResult:
    """Build and run ``config`` to ``config.t_final``; return the logs.

    The simulator's integrator and accuracy come from ``config.simulator``
    (Drake SimulatorConfig). Noise is seeded with ``config.noise_seed``.

    Args:
        config: the run.
        initial_state: optional (q0, qdot0, theta0) in rad, rad/s, rad
            overriding the planned start (e.g. to start off the trajectory).
        on_simulator: optional callable given the Simulator after its
            configuration, before it runs (e.g. to set a monitor).
        log_torque: take the torque from loggers in the loop instead of
            recomputing it from the law's logged inputs (see
            :func:`build_closed_loop`; the values are the same, bit for bit).
            Always so with ``controller.sampling: zoh``, where ``tau`` is the
            held torque: at t_k the value held over (t_{k-1}, t_k].
    """
    diagram, h = build_closed_loop(config, log_torque=log_torque)
    log_torque = h["log_tau"] is not None  # always with a sampled torque law (see build_closed_loop)
    if initial_state is None:
        q0, qd0, th0 = initial_configuration(config, h["plant_params"])
    else:
        q0, qd0, th0 = (np.asarray(initial_state[0], float), np.asarray(initial_state[1], float),
                        float(initial_state[2]))
    t_start = time.perf_counter()
    sim, ctx = run_loop(diagram, h, config, (q0, qd0, th0), on_simulator=on_simulator,
                      seed=config.noise_seed if h["noise"] is not None else None)
    t, desired, measured, u_mpc, integral, qp = read_logs(h, ctx)
    measured_used = logged(h, ctx, "log_measured_used") if h["noise"] or h["estimator"] else measured
    if log_torque:
        tau = logged(h, ctx, "log_tau")
        tau_applied = logged(h, ctx, "log_tau_applied") if h["disturbance"] else tau
    else:
        tau = h["controller"].law.torque_series(desired, measured_used, integral, u_mpc)
        # the disturbance source adds a constant, elementwise, as here
        tau_applied = tau + np.asarray(config.disturbance, float) if h["disturbance"] else tau
    wall = time.perf_counter() - t_start  # the run and its logs, the torque recomputation included
    nmpc_stats = solve_times = None
    if config.controller.kind == "nmpc":
        from ffsms_drake.systems.nmpc import NMPC_STATS_FIELDS

        ctrl = h["controller"]
        counts = ctrl.GetOutputPort("stats").Eval(ctrl.GetMyContextFromRoot(ctx))
        nmpc_stats = {k: int(v) for k, v in zip(NMPC_STATS_FIELDS, counts)}
        solve_times = np.asarray(ctrl.solve_times, float)
    tube_e_max = None
    if config.controller.kind == "tube_mpc" and all(d.e_max is not None for d in h["mpc"].designs):
        tube_e_max = np.array([d.e_max for d in h["mpc"].designs])
    return ClosedLoopResult(
        config=config, t=t, desired=desired, measured=measured, measured_used=measured_used,
        tau=tau, tau_applied=tau_applied,
        error=tracking_error(desired, measured, control_space(config)),
        error_seen=logged(h, ctx, "log_error"),
        u_mpc=u_mpc, qp_stats=qp,
        wall_time_s=wall, q0=np.asarray(q0),
        estimate=logged(h, ctx, "log_estimate"), covariance=logged(h, ctx, "log_covariance"),
        nis=logged(h, ctx, "log_nis"), nmpc_stats=nmpc_stats, solve_times=solve_times, tube_e_max=tube_e_max,
    )
