"""Closed loops for every robot: planner -> controller (+ MPC) -> (+ disturbance) -> plant -> (+ noise
/ estimator) -> controller.

``build_loop(config)`` wires the diagram of a :class:`~ffsms_drake.diagrams.loop_config.LoopConfig`
(the thesis's arm or a robot from a model file) and returns it with handles to its systems and
loggers; ``simulate(config)`` runs it and returns a :class:`~ffsms_drake.diagrams.loop_result.LoopResult`.
What differs between robots is the plant and the model-based law they are given (the thesis
arm's closed forms, or the general law on a FreeFloatingModel); the skeleton is one.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, ZeroOrderHold

from ffsms_drake.diagrams.adaptive_parts import (
    wire_adaptive,
)
from ffsms_drake.diagrams.controller_config import NMPC_KINDS, OUTER_LOOP_KINDS
from ffsms_drake.diagrams.controller_parts import (
    error_acceleration,
    make_estimator,
)
from ffsms_drake.diagrams.flexibility_config import (
    deflection_gains,
    deflection_stiffness,
    make_flexible_plant,
)
from ffsms_drake.diagrams.loop_config import LoopConfig
from ffsms_drake.diagrams.loop_parts import THESIS_JOINTS, file_parts, outer_loop, thesis_parts
from ffsms_drake.diagrams.loop_result import LoopResult, axis_names, log_output, logged, read_logs
from ffsms_drake.diagrams.loop_start import (
    control_space,
    loop_start,
    path_follows_plant,
)
from ffsms_drake.diagrams.run_guard import make_guard
from ffsms_drake.model.signals import MeasuredLayout, tracking_error
from ffsms_drake.systems.computation_delay import ComputationDelay
from ffsms_drake.systems.controllers import (
    FreeFloatingController,
    TrackingError,
)
from ffsms_drake.systems.deflection_damping import DeflectionDamping
from ffsms_drake.systems.disturbance import TorqueDisturbance
from ffsms_drake.systems.noise import MeasurementNoise
from ffsms_drake.systems.planner import PathPlanner, QuinticPlanner
from ffsms_drake.systems.torque_laws import DynamicSingularityError


def build_loop(cfg: LoopConfig, *, log_torque: bool = False):
    """Wire the closed loop of ``cfg`` (any robot). Returns (diagram, handles).

    handles: "plant", "planner", "controller", "mpc" (or None), "noise" (or None),
    "estimator" (or None), "disturbance" (or None), "torque_hold" (the ZeroOrderHold of
    ``controller.sampling: zoh``, or None), "computation_delay" (the ``ComputationDelay`` of
    ``controller.nmpc.delay``, or None) and its "log_tau_command" (the NMPC's own torque), "start" (the ``LoopStart``), "layout" (the
    measured layout the plant outputs), "law" (a file robot's ``FreeFloatingLaw``), the
    thesis arm's "plant_params", "model_params", "gains", and the loggers "log_desired",
    "log_measured" (true plant output), "log_measured_used" (what the controller sees, with
    noise or the estimate), "log_error" (as the controller computes it), "log_u_mpc",
    "log_integral" (PID). The QP counts are cumulative: ``final_qp_stats`` reads them once.

    The commanded torque of the thesis arm's closed-form laws is not logged in the loop by
    default: a logger on ``tau`` would evaluate the torque law once more per step (about 7 % of a
    sampled PD + MPC run), at the step's end, where no integrator stage reuses it.
    :func:`simulate` recomputes it from the logged inputs of the law instead (``torque_series``,
    the same arithmetic). ``log_torque=True`` adds the loggers "log_tau" (commanded) and
    "log_tau_applied" (with the disturbance); they are always there for the other laws, a
    sampled torque, an estimator.

    With ``controller.sampling: zoh`` the law's torque goes through a Drake ZeroOrderHold of
    period ``mpc.dt`` (sampled at t_k, held to t_{k+1}), the PID integral is a forward-Euler sum
    at that period, and the MPC updates by an unrestricted event, which the Simulator applies
    before the hold samples, so tau(t_k) uses u_MPC(t_k) (no computational delay).
    """
    cfg.validate()
    c = cfg.controller
    builder = DiagramBuilder()
    h = {"law": None, "plant_params": None, "model_params": None, "gains": cfg.gains(), "guard": None}
    zoh = c.sampling == "zoh"
    integral_step = c.mpc.dt if zoh else None
    if cfg.is_thesis_arm:
        start = loop_start(cfg)
        plant, measured, ctrl, layout, recomputable = thesis_parts(cfg, h, builder, start, integral_step)
    else:
        from ffsms_drake.diagrams.plants import make_file_plant
        from ffsms_drake.model.free_floating import ModelError

        r = cfg.robot
        try:
            fp = make_file_plant(cfg.plant, cfg.robot_path(), base=r.base, mode=r.resolved_mode,
                                 end_effector=(r.end_effector.link, r.end_effector.offset)) \
                if r.flexibility is None else make_flexible_plant(cfg)
            fp.model.set_inertia_factors(r.inertia_factors or None)  # the plant's start and threshold
        except ModelError as e:
            from ffsms_drake.common.yaml_config import ConfigError

            raise ConfigError(f"robot: {e}") from e
        plant = builder.AddNamedSystem("plant", fp)
        # the file's collision geometry and joint limits: a Simulator monitor (``run_guard``)
        h["guard"] = make_guard(cfg, fp) if r.flexibility is None else None  # a flexible plant has no contact
        start = loop_start(cfg, fp.model)
        plant, measured, ctrl, layout, recomputable = file_parts(cfg, h, builder, start, integral_step, plant)
    h["plant"], h["start"], h["layout"] = plant, start, MeasuredLayout(layout.n, layout.mode)
    if not recomputable:
        log_torque = True
    n = start.q0.size
    h["plan"] = start.trajectory if cfg.trajectory.planner == "optimized" else None
    if path_follows_plant(cfg):  # planned on the sample's plant: in the Context, for a sweep's reused diagram
        planner = builder.AddNamedSystem("planner", PathPlanner(start.trajectory.to_piecewise_polynomial()))
    else:
        planner = builder.AddNamedSystem("planner", QuinticPlanner(start.trajectory))
    h["planner"] = planner
    ctrl = h["controller"] = builder.AddNamedSystem("controller", ctrl)
    h["singularity_stop"] = getattr(ctrl, "law", None)  # its Cartesian law stops the run (run_loop)
    builder.Connect(planner.GetOutputPort("desired"), ctrl.GetInputPort("desired"))
    if c.kind == "pd_adaptive":
        wire_adaptive(builder, h, cfg, plant, ctrl)
    if c.kind in NMPC_KINDS:
        # the error the run logs: the NMPC computes none of its own (it tracks a reference over a horizon)
        # (a file robot's: its general law's error, a rotation error in spatial mode)
        err = builder.AddNamedSystem("tracking_error", TrackingError(control_space(cfg)) if cfg.is_thesis_arm
                                     else FreeFloatingController(h["law"], False, start.singularity_threshold))
        builder.Connect(planner.GetOutputPort("desired"), err.GetInputPort("desired"))
        error_port = err.GetOutputPort("error")
    else:
        error_port = ctrl.GetOutputPort("error")

    h["noise"] = None
    if cfg.noise_variance > 0:
        noise = h["noise"] = builder.AddNamedSystem("noise", MeasurementNoise(
            cfg.noise_variance, measured.size(), cfg.noise_sampling_interval))
        builder.Connect(measured, noise.GetInputPort("measured"))
        measured = noise.GetOutputPort("noisy")
    h["estimator"] = None
    if cfg.estimator.kind != "none":
        # the NMPC is sampled like a zoh law: the estimate must be ready when it samples
        est = h["estimator"] = builder.AddNamedSystem("estimator", make_estimator(cfg, h["model_params"],
                                                                                zoh or c.kind in NMPC_KINDS))
        h["estimator_P0"] = est.P0
        builder.Connect(measured, est.GetInputPort("measured"))
        measured = est.GetOutputPort("measured_estimate")  # the controller reads the estimate
        k = ctrl.GetInputPort("measured").size()
        if k < measured.size():  # a file robot's joint-space law: [q, q'] lead every layout
            pick = builder.AddNamedSystem("estimate_joints", MatrixGain(np.eye(k, measured.size())))
            builder.Connect(measured, pick.get_input_port())
            measured = pick.get_output_port()
        log_torque = True  # the law's inputs are the estimate's, not the logged measurements
    builder.Connect(measured, ctrl.GetInputPort("measured"))
    if c.kind in NMPC_KINDS:
        builder.Connect(measured, err.GetInputPort("measured"))

    tau = ctrl.GetOutputPort("tau")
    if c.deflection_damping:  # the composite law's fast part (systems.deflection_damping)
        fast = builder.AddNamedSystem("deflection_damping", DeflectionDamping(
            plant.flexible_layout, deflection_gains(cfg, n), deflection_stiffness(cfg, n)))
        builder.Connect(tau, fast.GetInputPort("tau_rigid"))
        builder.Connect(plant.GetOutputPort("flexible_measured"), fast.GetInputPort("flexible_measured"))
        tau = fast.GetOutputPort("tau")
        log_torque = True
    h["computation_delay"] = None
    if c.kind in NMPC_KINDS and c.nmpc.delay != "none":  # the solve's time accounted for (issue #28 item 4)
        delay = h["computation_delay"] = builder.AddNamedSystem("computation_delay", ComputationDelay(
            n, c.nmpc.period, c.nmpc.delay, ctrl.GetOutputPort("tau").Eval(ctrl.CreateDefaultContext())))
        builder.Connect(tau, delay.GetInputPort("command"))
        builder.Connect(ctrl.GetOutputPort("solve_time"), delay.GetInputPort("solve_time"))
        tau = delay.GetOutputPort("applied")
        if c.nmpc.delay == "sample" and c.nmpc.compensate_delay:
            ctrl.compensate_sample_delay()
        log_torque = True  # the controller's output is not what the plant receives
    if cfg.estimator.feedforward:
        # tau = law - d_hat: the estimated joint disturbance fed forward (Eq. (5-5)'s d, estimated)
        n_s = h["estimator"].n_s  # d is the estimate's last n entries
        minus_d = builder.AddNamedSystem("disturbance_feedforward", MatrixGain(-np.eye(n, n_s, n_s - n)))
        builder.Connect(h["estimator"].GetOutputPort("estimate"), minus_d.get_input_port())
        total = builder.AddNamedSystem("torque_with_feedforward", Adder(2, n))
        builder.Connect(tau, total.get_input_port(0))
        builder.Connect(minus_d.get_output_port(), total.get_input_port(1))
        tau = total.get_output_port()
    h["torque_hold"] = None
    if zoh:
        hold = h["torque_hold"] = builder.AddNamedSystem("torque_hold", ZeroOrderHold(c.mpc.dt, n))
        builder.Connect(tau, hold.get_input_port())
        tau = hold.get_output_port()
        log_torque = True  # the law's output between samples is not what the plant receives
    h["thruster_set"] = None
    if cfg.thrusters is not None:  # the thrusters on the base, and the law's feed-forward of their force
        from ffsms_drake.diagrams.free_flying import add_free_flying

        tau = add_free_flying(builder, cfg, h, plant, h["free_flying_law"], tau)
    if h["estimator"] is not None:
        # what the plant is commanded (held, with the feed-forward), without the unknown d: at t_k the
        # estimator reads the hold's value over [t_{k-1}, t_k), the input its prediction needs
        builder.Connect(tau, h["estimator"].GetInputPort("tau"))
    h["disturbance"] = None
    tau_applied = tau
    if np.any(np.asarray(cfg.disturbance) != 0):
        dist = h["disturbance"] = builder.AddNamedSystem("disturbance", TorqueDisturbance(cfg.disturbance))
        builder.Connect(tau, dist.GetInputPort("tau"))
        tau_applied = dist.GetOutputPort("tau_total")
    builder.Connect(tau_applied, plant.GetInputPort("tau"))

    h["mpc"] = None
    period = cfg.publish_period
    if c.kind in OUTER_LOOP_KINDS:
        h["mpc"] = mpc = builder.AddNamedSystem("mpc", outer_loop(cfg, h, ctrl, zoh))
        builder.Connect(error_port, mpc.GetInputPort("x_m"))
        builder.Connect(mpc.GetOutputPort("u"), ctrl.GetInputPort("u_mpc"))
        h["log_u_mpc"] = log_output(mpc.GetOutputPort("u"), builder, period)
        if c.kind == "pd_mpc" and c.mpc.acceleration_error == "plant_true":
            # the plant's own e'' at each update, with u_MPC(t_{k-1}) still applied: the MPC's u is a
            # state output, so the path torque -> acceleration -> e_ddot closes no algebraic loop
            acc = builder.AddNamedSystem("error_acceleration", error_acceleration(cfg, h["plant_params"]))
            builder.Connect(planner.GetOutputPort("desired"), acc.GetInputPort("desired"))
            builder.Connect(plant.GetOutputPort("state"), acc.GetInputPort("state"))
            builder.Connect(plant.GetOutputPort("acceleration"), acc.GetInputPort("acceleration"))
            builder.Connect(acc.GetOutputPort("e_ddot"), mpc.GetInputPort("e_ddot"))
    h["log_desired"] = log_output(planner.GetOutputPort("desired"), builder, period)
    h["log_measured"] = log_output(plant.GetOutputPort("measured"), builder, period)
    # a flexible plant's signals with its motor angles (``MeasuredLayout(n, mode, motors=True)``)
    h["log_flexible"] = log_output(plant.GetOutputPort("flexible_measured"), builder, period) \
        if plant.HasOutputPort("flexible_measured") else None
    h["log_measured_used"] = log_output(measured, builder, period) if h["noise"] or h["estimator"] else None
    if h["estimator"] is not None:
        h["log_estimate"] = log_output(h["estimator"].GetOutputPort("estimate"), builder, period)
        h["log_covariance"] = log_output(h["estimator"].GetOutputPort("covariance"), builder, period)
        h["log_nis"] = log_output(h["estimator"].GetOutputPort("nis"), builder, period)
    h["log_integral"] = log_output(ctrl.GetOutputPort("integral"), builder, period) \
        if ctrl.HasOutputPort("integral") else None
    h["log_tau"] = log_output(tau, builder, period) if log_torque else None
    h["log_tau_applied"] = log_output(tau_applied, builder, period) if log_torque and h["disturbance"] else None
    h["log_error"] = log_output(error_port, builder, period)
    if c.kind in NMPC_KINDS:  # its solve times live in its Context; logged every step, each sample's once
        h["log_solve_time"] = log_output(ctrl.GetOutputPort("solve_time"), builder, None)
    # with a computation delay, what the controller commanded (``tau`` logs what the plant received)
    h["log_tau_command"] = (log_output(ctrl.GetOutputPort("tau"), builder, period)
                            if h["computation_delay"] is not None else None)
    diagram = builder.Build()
    diagram.set_name(f"closed_loop_{cfg.name}")
    return diagram, h



def run_loop(diagram, handles, config: LoopConfig, start=None, *, on_simulator=None, seed=None):
    """Simulate ``diagram`` to ``config.t_final`` with the integrator of ``config``; returns (simulator, context).

    ``start``: where the plant starts, (q0, qdot0, base attitude) (default ``handles["start"]``);
    ``seed`` seeds the diagram's random sources; ``on_simulator`` is given the configured
    Simulator before it runs.
    """
    sim = Simulator(diagram)
    ApplySimulatorConfig(config.simulator_config(), sim)
    if on_simulator is not None:
        on_simulator(sim)
    guard = handles.get("guard")
    if guard is not None:
        guard.reset()
        if guard.active:  # after the caller's hook, keeping a monitor it may have set
            sim.set_monitor(guard.after(sim.get_monitor()))
    ctx = sim.get_mutable_context()
    if seed is not None:
        diagram.SetRandomContext(ctx, RandomGenerator(int(seed)))
    plant = handles["plant"]
    if start is None:
        s = handles["start"]
        start = (s.q0, s.qdot0, s.base_attitude)
    q0, qd0, att = start
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    if config.is_thesis_arm:
        plant.set_initial_state(pctx, q0, qd0, att)
    else:
        # the sample's inertias live in the Context (the plant's model keeps the file's values)
        plant.set_inertia_factors(pctx, config.robot.inertia_factors or None)
        plant.set_initial_state(pctx, q0, qd0, att, config.plant_momentum())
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
    if guard is not None:
        guard.check_start(ctx)
    stopped = _singularity_monitor(sim, handles.get("singularity_stop"), config)  # after the guard's
    sim.Initialize()
    status = sim.AdvanceTo(config.t_final)
    if guard is not None:
        guard.raise_if_stopped()  # a self-collision or a joint limit ended the run early
    if stopped and status.reason() == status.ReturnReason.kReachedTerminationCondition:
        raise DynamicSingularityError(status.message())
    return sim, ctx


def _singularity_monitor(sim, law, config: LoopConfig) -> bool:
    """Install the dynamic-singularity stop of a Cartesian ``law`` (``systems.singularity_stop``) as
    the Simulator's monitor, after any monitor a caller set (which keeps priority); True when
    installed."""
    if not getattr(law, "stops_at_singularity", False):
        return False
    ctx = sim.get_mutable_context()
    before = sim.get_monitor()
    law_ctx = law.GetMyContextFromRoot(ctx)  # the Simulator keeps this Context for the whole run

    def monitor(root):
        if before is not None:
            status = before(root)
            if status is not None and status.severity() in (status.Severity.kReachedTermination,
                                                            status.Severity.kFailed):
                return status
        return law.singularity_status(law_ctx)

    sim.set_monitor(monitor)
    return True


def simulate(config: LoopConfig, *, initial_state=None, on_simulator=None, log_torque: bool = False) -> LoopResult:
    """Build and run ``config`` (any robot) to ``config.t_final``; return the logs.

    The simulator's integrator and accuracy come from ``config.simulator`` (Drake
    SimulatorConfig). Noise is seeded with ``config.noise_seed``.

    Args:
        config: the run.
        initial_state: optional (q0, qdot0, base attitude) in rad, rad/s, rad (a file's spatial
            robot: a RotationMatrix) overriding the planned start (e.g. to start off the trajectory).
        on_simulator: optional callable given the Simulator after its configuration, before it
            runs (e.g. to set a monitor).
        log_torque: take the torque from loggers in the loop instead of recomputing it from the
            law's logged inputs (see :func:`build_loop`; the values are the same, bit for bit).
    """
    diagram, h = build_loop(config, log_torque=log_torque)
    return simulate_built(diagram, h, config, initial_state=initial_state, on_simulator=on_simulator)


def simulate_built(diagram, h, config: LoopConfig, *, initial_state=None, on_simulator=None,
                   start=None) -> LoopResult:
    """Run a diagram that :func:`build_loop` built, in a fresh Context, for ``config``: the one it was
    built from, or one that differs from it only in what the run puts in the Context (a file
    robot's ``robot.inertia_factors`` and ``momentum``, the noise seed, ``t_final``, ``name``), so a
    sweep builds one diagram for many samples. ``start``: the run's own LoopStart (its initial
    state, q0 and threshold in the result; default the built one's), whose path and threshold the
    caller has put in the Context (``scenarios.sweep_loop``). Returns the logs, as :func:`simulate`."""
    log_torque = h["log_tau"] is not None
    if start is None:
        start = h["start"]
    elif initial_state is None:
        initial_state = (start.q0, start.qdot0, start.base_attitude)
    if initial_state is not None:
        initial_state = (np.asarray(initial_state[0], float), np.asarray(initial_state[1], float),
                         float(initial_state[2]) if config.is_thesis_arm else initial_state[2])
    t_start = time.perf_counter()
    sim, ctx = run_loop(diagram, h, config, initial_state, on_simulator=on_simulator,
                        seed=config.noise_seed if h["noise"] is not None else None)
    t, desired, measured, u_mpc, integral, qp = read_logs(h, ctx)
    space = control_space(config)
    ctrl_size = h["controller"].GetInputPort("measured").size()
    measured_used = logged(h, ctx, "log_measured_used") if h["noise"] or h["estimator"] else measured[:, :ctrl_size]
    if log_torque:
        tau = logged(h, ctx, "log_tau")
        tau_applied = logged(h, ctx, "log_tau_applied") if h["disturbance"] else tau
    else:
        ctrl = h["controller"]  # with the model parameters of this run's Context
        tau = ctrl.torque_series(ctrl.GetMyContextFromRoot(ctx), desired, measured_used, integral, u_mpc)
        # the disturbance source adds a constant, elementwise, as here
        tau_applied = tau + np.asarray(config.disturbance, float) if h["disturbance"] else tau
    layout = h["layout"]
    if space == "cartesian" and layout.mode == "spatial":
        error = np.array([h["law"].error(d, y) for d, y in zip(desired, measured)])  # a rotation error
    else:
        error = tracking_error(desired, measured, space, layout)
    wall = time.perf_counter() - t_start  # the run and its logs, the torque recomputation included
    nmpc_stats = solve_times = None
    if config.controller.kind in NMPC_KINDS:
        from ffsms_drake.systems.nmpc import NMPC_STATS_FIELDS

        ctrl = h["controller"]
        counts = ctrl.GetOutputPort("stats").Eval(ctrl.GetMyContextFromRoot(ctx))
        nmpc_stats = {k: int(v) for k, v in zip(NMPC_STATS_FIELDS, counts)}
        from ffsms_drake.systems.nmpc import NonlinearMPCController

        solve_times = NonlinearMPCController.solve_times_from_log(logged(h, ctx, "log_solve_time"))
    tube_e_max = None
    if config.controller.kind == "tube_mpc" and all(d.e_max is not None for d in h["mpc"].designs):
        tube_e_max = np.array([d.e_max for d in h["mpc"].designs])
    joints = THESIS_JOINTS if config.is_thesis_arm else tuple(h["plant"].model.joint_names)
    q0 = start.q0 if initial_state is None else initial_state[0]
    return LoopResult(
        config=config, t=t, desired=desired, measured=measured, measured_used=measured_used,
        tau=tau, tau_applied=tau_applied, error=error, error_seen=logged(h, ctx, "log_error"),
        u_mpc=u_mpc, qp_stats=qp, wall_time_s=wall, q0=np.asarray(q0), layout=layout, joint_names=joints,
        axis_names=axis_names(config, joints, space), space=space, singularity_threshold=start.singularity_threshold,
        estimate=logged(h, ctx, "log_estimate"), covariance=logged(h, ctx, "log_covariance"),
        nis=logged(h, ctx, "log_nis"), nmpc_stats=nmpc_stats, solve_times=solve_times, tube_e_max=tube_e_max,
        contact_and_limits=h["guard"].summary() if h.get("guard") is not None else None,
        parameter_estimates=logged(h, ctx, "log_theta_hat"),
        free_flying=_free_flying_logs(h, ctx),
    )


def _free_flying_logs(h, ctx):
    if h.get("thruster_set") is None:
        return None
    from ffsms_drake.diagrams.free_flying import free_flying_logs

    return free_flying_logs(h, ctx)


__all__ = ["build_loop", "run_loop", "simulate", "simulate_built"]
