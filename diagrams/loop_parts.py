"""The plant, the controller and the outer loop of a loop, chosen from its configuration: the thesis
arm's closed forms or the general law (a file robot's, or the thesis arm's where its closed forms do
not hold), the NMPC, the adaptive law, the free-flying law, and the MPC or H-infinity feedback on the
error model. ``closed_loop.build_loop`` wires them."""

from __future__ import annotations

from ffsms_drake.diagrams.adaptive_parts import (
    adaptive_controller,
    joint_pick,
    thesis_general_law,
)
from ffsms_drake.diagrams.controller_config import NMPC_KINDS, OUTER_LOOP_KINDS
from ffsms_drake.diagrams.controller_parts import (
    discrete_mpc_designs,
    file_law,
    hinf_designs,
    make_file_nmpc,
    make_nmpc,
    minmax_controller,
    momentum_law,
    mpc_designs,
    schedule_of,
    tube_designs,
)
from ffsms_drake.diagrams.flexibility_config import make_flexible_plant
from ffsms_drake.diagrams.loop_config import LoopConfig
from ffsms_drake.diagrams.loop_start import (
    LoopStart,
    control_space,
    file_model,
    prismatic_flags,
)
from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.model.signals import THESIS_LAYOUT
from ffsms_drake.systems.controllers import (
    CartesianController,
    FreeFloatingController,
    JointSpaceController,
)
from ffsms_drake.systems.discrete_laguerre_mpc import DiscreteLaguerreMPCController
from ffsms_drake.systems.laguerre_mpc import LaguerreMPCController

THESIS_JOINTS = ("q1", "q2", "q3")


def thesis_parts(cfg: LoopConfig, h: dict, builder, start: LoopStart, integral_step):
    """The thesis arm's plant and controller: its closed forms (or the general law with momentum)."""
    plant_params, model_params = cfg.plant_parameters(), cfg.model_parameters()
    h["plant_params"], h["model_params"] = plant_params, model_params
    c, gains = cfg.controller, cfg.gains()
    plant = builder.AddNamedSystem("plant", make_plant(cfg.plant, plant_params, cfg.plant_h_cm())
                                   if cfg.robot.flexibility is None else make_flexible_plant(cfg))
    use_mpc = c.kind in OUTER_LOOP_KINDS
    h_model = cfg.controller_h_cm()
    recomputable = True  # the closed-form laws give their torque again from the logged inputs
    if cfg.thrusters is not None:  # a free-flying base: the general law at the measured momentum
        from ffsms_drake.diagrams.free_flying import thesis_free_flying_law

        law = h["free_flying_law"] = thesis_free_flying_law(cfg, model_params, gains, control_space(cfg))
        ctrl = FreeFloatingController(law, use_mpc, start.singularity_threshold, integral_time_step=integral_step)
        recomputable = False
    elif c.kind == "flexible_mpc":  # issue #33: the linear MPC on the flexible model
        from ffsms_drake.diagrams.flexible_mpc_config import make_flexible_mpc

        ctrl = make_flexible_mpc(cfg, thesis_general_law(model_params, gains, control_space(cfg), h_model), start)
        return plant, plant.GetOutputPort("flexible_measured"), ctrl, THESIS_LAYOUT, False
    elif c.kind in NMPC_KINDS:
        ctrl = make_nmpc(cfg, model_params, gains)
        recomputable = False  # its torque is a held discrete state, no law to recompute it from
    elif c.kind == "pd_adaptive":  # the general law on the thesis URDF, re-parametrised as it runs
        law = thesis_general_law(model_params, gains, control_space(cfg), h_model)
        ctrl, h["adaptive_regressor"] = adaptive_controller(law, start.singularity_threshold, integral_step)
        measured = plant.GetOutputPort("measured")
        if law.space == "joint":
            measured = joint_pick(builder, measured, 3)
        return plant, measured, ctrl, THESIS_LAYOUT, False
    elif control_space(cfg) == "joint":
        ctrl = JointSpaceController(model_params, gains, use_mpc, h_cm=h_model,  # Eq. (4-3) with C*_h, g_h
                                    integral_time_step=integral_step)
    elif h_model == 0.0:
        ctrl = CartesianController(model_params, gains, use_mpc, start.singularity_threshold,
                                   integral_time_step=integral_step)
    else:
        # the thesis's Cartesian law holds at h_CM = 0 only (Eq. (4-18)): the general law on its URDF,
        # which reads the same 14 signals (one measured layout, ``model.signals``)
        ctrl = FreeFloatingController(momentum_law(model_params, gains, h_model), use_mpc,
                                      start.singularity_threshold, integral_time_step=integral_step)
        recomputable = False
    return plant, plant.GetOutputPort("measured"), ctrl, THESIS_LAYOUT, recomputable


def file_parts(cfg: LoopConfig, h: dict, builder, start: LoopStart, integral_step, plant):
    """A file robot's plant (already built, its inertias in the Context) and the general law on the
    controller's own FreeFloatingModel."""
    model = file_model(cfg, cfg.model.inertia_factors)
    law = h["law"] = file_law(cfg, model, start)
    if cfg.thrusters is not None:  # a free-flying base: the same law at the measured momentum
        from ffsms_drake.control.free_flying_law import FreeFlyingLaw

        law = h["law"] = h["free_flying_law"] = FreeFlyingLaw(law, cfg.model.inertia_factors)
    use_mpc = cfg.controller.kind in OUTER_LOOP_KINDS
    if cfg.controller.kind == "flexible_mpc":  # issue #33: reads every sensor of the flexible plant
        from ffsms_drake.diagrams.flexible_mpc_config import make_flexible_mpc

        return plant, plant.GetOutputPort("flexible_measured"), make_flexible_mpc(cfg, law, start), law.layout, False
    if cfg.controller.kind in NMPC_KINDS:
        ctrl = make_file_nmpc(cfg, model, law, start)
    elif cfg.controller.kind == "pd_adaptive":
        ctrl, h["adaptive_regressor"] = adaptive_controller(law, start.singularity_threshold, integral_step)
    else:
        ctrl = FreeFloatingController(law, use_mpc, start.singularity_threshold, integral_time_step=integral_step)
    # a joint-space law reads the encoders only: their C++ pick, not the whole measured vector (an
    # estimator reads every sensor, and the law the joint part of its estimate: ``build_loop``)
    joint = control_space(cfg) == "joint" and cfg.estimator.kind == "none" and cfg.thrusters is None
    measured = plant.GetOutputPort("joint_measured" if joint else "measured")
    return plant, measured, ctrl, law.layout, False


def outer_loop(cfg: LoopConfig, h: dict, ctrl, zoh: bool):
    """The outer loop of ``cfg``'s kind on the per-axis error model: the sampled MPC (pd_mpc, pd_dmpc,
    tube_mpc, minmax_mpc) or the continuous H-infinity feedback (pd_hinf)."""
    m, c = ctrl.GetInputPort("u_mpc").size(), cfg.controller
    law = h["law"]  # a file robot's: its own model, its m axes
    if c.kind == "pd_hinf":
        from ffsms_drake.systems.hinf_controller import HinfController

        return HinfController(hinf_designs(h["gains"], c.hinf, m))
    if c.kind == "pd_dmpc":
        return DiscreteLaguerreMPCController(discrete_mpc_designs(h["gains"], c.mpc, m), dt=c.mpc.dt)
    if c.kind == "minmax_mpc":
        return minmax_controller(cfg, h["gains"], m)
    if c.kind == "tube_mpc":
        from ffsms_drake.systems.tube_mpc import TubeMPCController

        set_law = None if law is None else file_law(cfg, file_model(cfg, cfg.model.inertia_factors), h["start"])
        return TubeMPCController(tube_designs(cfg, h["model_params"], h["gains"], m, set_law), dt=c.mpc.dt)
    # Drake applies all unrestricted updates of an instant on the state before it, then the discrete
    # ones: with zoh the MPC updates first so the held torque uses u_MPC(t_k); with an estimator
    # (itself an unrestricted update) the MPC must read the estimate x_{k|k}, so it updates with the
    # hold, which then uses u_MPC(t_{k-1}) (a one-sample delay of the MPC's increment only; an
    # error x_d(t_k) - x_{k-1|k-1} would instead feed it the path's speed times the period)
    event = "unrestricted" if zoh and h["estimator"] is None else "discrete"
    prismatic = None if law is None or cfg.trajectory.space != "joint" else prismatic_flags(law.model)
    return LaguerreMPCController(mpc_designs(h["gains"], c.mpc, m), dt=c.mpc.dt, schedule=schedule_of(cfg, prismatic),
                                 solver=c.mpc.solver, acceleration_error=c.mpc.acceleration_error, update_event=event)


__all__ = ["THESIS_JOINTS", "file_parts", "outer_loop", "thesis_parts"]
