"""Where a loop starts and what it follows, for every robot.

The thesis's arm starts on its trajectory by closed-form inverse kinematics (Cartesian space);
a file's robot, which has none, starts at its configuration ``q0`` and its Cartesian path at
the end-effector pose there. :func:`loop_start` gives both as one :class:`LoopStart`; the
thesis arm's pieces (:func:`trajectory_of`, :func:`initial_configuration`,
:func:`planned_path`) are what its scenarios, path checks and studies call directly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.control.task_space import rotation_vector
from ffsms_drake.diagrams.loop_config import LoopConfig
from ffsms_drake.diagrams.size_limits import check_file_momentum
from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.model.joint_limits import LIMIT_SLACK, joint_limits
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    inverse_kinematics,
    jacobian,
    momentum_drift,
)
from ffsms_drake.planning.path_check import quintic_limit_exit
from ffsms_drake.planning.quintic import QuinticTrajectory


@dataclasses.dataclass(frozen=True)
class LoopStart:
    """A run's start and reference: q0 (rad, m), q0' (rad/s), the base attitude (planar theta0
    in rad, spatial a RotationMatrix), the trajectory (a QuinticTrajectory, or the optimized
    plan), R_ref (spatial Cartesian: the attitude the path's rotation vector is measured from)
    and the Cartesian refusal threshold of the singularity measure (None in joint space)."""

    q0: np.ndarray
    qdot0: np.ndarray
    base_attitude: object
    trajectory: object
    R_ref: np.ndarray | None
    singularity_threshold: float | None


def control_space(cfg: LoopConfig) -> str:
    """The space the controller tracks in: the trajectory's, or joint space for an optimized plan
    (the planner turns the Cartesian target into joint paths, issue #20)."""
    return "joint" if cfg.trajectory.planner == "optimized" else cfg.trajectory.space


def trajectory_of(cfg: LoopConfig) -> QuinticTrajectory:
    """The thesis arm's configured quintic in SI units (rad for angular axes)."""
    tr = cfg.trajectory
    start, end = tr.boundary(True)
    return QuinticTrajectory.from_boundary(tr.t_f, tr.si(start), tr.si(end), tr.rates_si("v0", 3),
                                           tr.rates_si("vf", 3), tr.rates_si("a0", 3), tr.rates_si("af", 3))


def initial_configuration(cfg: LoopConfig, plant_params):
    """(q0, qdot0, theta0) placing the thesis arm's true plant on the planned start (rad, rad/s, rad).

    Joint space: the start of the joint trajectory. Cartesian space: inverse
    kinematics of the start pose with the plant's own parameters (the arm is
    physically there), q' = J^-1 (x_d'(0) - (h / D) [-y_E, x_E, 1]): with the plant's
    momentum h_CM the base turns at h / D with the arm at rest (Eq. (2-28)), which turns the
    end-effector about the CM, and the arm starts moving against it.

    Raises:
        ConfigError: the start pose is unreachable.
    """
    tr = cfg.trajectory
    p0, v0, _ = trajectory_of(cfg).evaluate(0.0)
    th0 = np.radians(tr.theta0)
    if tr.space == "joint":
        return p0, v0, th0
    try:
        q0 = inverse_kinematics(plant_params, p0, th0, tr.elbow)
    except UnreachablePoseError as e:
        raise ConfigError(f"trajectory.start: {e}") from e
    v = np.asarray(v0, float) - cfg.plant_h_cm() * momentum_drift(plant_params, q0, th0)
    qd0 = np.linalg.solve(jacobian(plant_params, q0, th0), v) if np.any(v) else np.zeros(3)
    return q0, qd0, th0


def planned_path(cfg: LoopConfig, plant_params=None, model_params=None):
    """The optimized joint path of ``cfg`` (``trajectory.planner: optimized``): planned on the
    controller's model from where the arm is (the start pose by inverse kinematics with the
    plant's parameters) to the end pose, in ``trajectory.t_f``; cached, the plan being deterministic.

    Raises:
        ConfigError: the planner finds no path within the limits (the reason in the message).
    """
    # imported here: an IPOPT program only when a run asks for a plan
    from ffsms_drake.planning.pdw_planner import PlanLimits, PlanningInfeasible, plan_pdw_path

    plant_params = plant_params or cfg.plant_parameters()
    model_params = model_params or cfg.model_parameters()
    q0, _, th0 = initial_configuration(cfg, plant_params)
    tr, pl = cfg.trajectory, cfg.trajectory.plan
    limits = PlanLimits(qdot_max=pl.qdot_max, qddot_max=pl.qddot_max,
                        singularity_threshold=cfg.singularity_threshold(), margin_factor=pl.margin_factor)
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


def file_model(cfg: LoopConfig, factors=None) -> FreeFloatingModel:
    """A FreeFloatingModel of ``cfg``'s model file with ``factors`` ({link: factor} or None) on its
    inertias (ConfigError naming the file's problem when it is refused)."""
    r = cfg.robot
    try:
        model = FreeFloatingModel.from_file(cfg.robot_path(), base=r.base, mode=r.resolved_mode,
                                            end_effector=(r.end_effector.link, r.end_effector.offset))
        model.set_inertia_factors(factors or None)
    except ModelError as e:
        raise ConfigError(f"robot: {e}") from e
    return model


def prismatic_flags(model: FreeFloatingModel) -> list:
    """Whether each arm joint is prismatic (its values are in m, not deg, in a file)."""
    return [model.plant.GetJointByName(j).type_name() == "prismatic" for j in model.joint_names]


def _refuse_beyond_limits(traj: QuinticTrajectory, t_end: float, limits) -> None:
    """ConfigError naming the joint, the limit and the time where a joint path leaves the file's
    limits (``robot.joint_limits: refuse``), before anything runs."""
    exit_ = quintic_limit_exit(traj, t_end, limits.lower, limits.upper, LIMIT_SLACK) if limits.any else None
    if exit_ is not None:
        t, i, side = exit_
        raise ConfigError(f"trajectory: the planned path takes joint '{limits.names[i]}' beyond its "
                          f"{limits.limit_text(i, side)} at t = {t:.6f} s (robot.joint_limits: refuse; "
                          "report to run it anyway)")


def _file_start(cfg: LoopConfig, plant_model: FreeFloatingModel) -> LoopStart:
    tr = cfg.trajectory
    pris = prismatic_flags(plant_model)
    cfg.validate_for(plant_model.n, pris)
    planar = plant_model.mode == "planar"
    base_att = float(np.radians(tr.theta0)) if planar else (
        RotationMatrix(RollPitchYaw(np.radians(tr.base_attitude))) if tr.base_attitude else RotationMatrix())
    R_ref = None
    if tr.space == "joint":
        start, end = tr.boundary(False)
        q0 = cfg.joint_si(start, pris)
        traj = QuinticTrajectory.from_boundary(tr.t_f, q0, cfg.joint_si(end, pris))
        if cfg.robot.joint_limits == "refuse":
            _refuse_beyond_limits(traj, max(cfg.t_final, tr.t_f), joint_limits(plant_model))
    else:
        q0 = cfg.joint_si(tr.q0, pris)
        pose0 = plant_model.end_effector_pose(q0, base_att)
        if planar:
            traj = QuinticTrajectory.from_boundary(tr.t_f, pose0, np.array([tr.end[0], tr.end[1],
                                                                            np.radians(tr.end[2])]))
        else:
            R0 = pose0.rotation().matrix()
            R1 = RotationMatrix(RollPitchYaw(np.radians(tr.end[3:6]))).matrix()
            r = rotation_vector(R1 @ R0.T)  # one fixed axis: R_d(t) = exp(s(t) r) R0
            traj = QuinticTrajectory.from_boundary(
                tr.t_f, np.concatenate([pose0.translation(), np.zeros(3)]),
                np.concatenate([np.asarray(tr.end[0:3], float), r]))
            R_ref = R0
    check_file_momentum(cfg, plant_model, q0, base_att)  # a momentum that makes the physics meaningless (#29)
    thr = cfg.singularity_threshold(plant_model.singularity_measure(q0)) if tr.space == "cartesian" else None
    if tr.planner == "optimized":  # the joint path to the end pose, tracked in joint space
        traj, R_ref = file_planned_path(cfg, q0, base_att, thr), None
        thr = None
    return LoopStart(q0, _start_rate(cfg, plant_model, q0, base_att), base_att, traj, R_ref, thr)


def _start_rate(cfg: LoopConfig, model: FreeFloatingModel, q0, base_att) -> np.ndarray:
    """q'(0) of a file robot: zero, but in Cartesian space with momentum the one that holds the
    end-effector still (the path's start rate) while the base drifts, q' = -J*^+ x'_drift, as the
    thesis arm's :func:`initial_configuration`: the end-effector twist is J* q' + x'_drift, x'_drift
    its twist with the arm at rest and the base carrying the plant's momentum (Eq. (2-28))."""
    n, m = model.n, cfg.plant_momentum()
    if control_space(cfg) != "cartesian" or m is None or not np.any(m):
        return np.zeros(n)
    rest = np.zeros(n)
    V = model.frame_states(q0, rest, base_att, model.base_velocity(q0, rest, m, base_att))[3]  # [w; v]
    drift = V[[3, 4, 2]] if model.mode == "planar" else V
    return -np.linalg.pinv(model.J_star(q0, base_att)) @ drift


def file_planned_path(cfg: LoopConfig, q0, theta0, threshold: float):
    """A file robot's optimized joint path (``trajectory.planner: optimized``): planned on the
    controller's model (``model.inertia_factors``, ``model.momentum``) from q0 at base attitude
    theta0 (planar rad, spatial a RotationMatrix) to ``trajectory.end`` in ``trajectory.t_f``
    (spatial: the position and the RollPitchYaw attitude), keeping the singularity measure above
    ``plan.margin_factor`` times ``threshold`` (the Cartesian refusal threshold at the start);
    cached, the plan being deterministic.

    Raises:
        ConfigError: the planner finds no path within the limits (the reason in the message).
    """
    from pydrake.math import RigidTransform

    from ffsms_drake.planning.pdw_planner import PlanLimits, PlanningInfeasible, plan_pdw_path

    tr, pl = cfg.trajectory, cfg.trajectory.plan
    if isinstance(theta0, RotationMatrix):  # spatial: the pose [x, y, z m, roll, pitch, yaw deg]
        target = RigidTransform(RotationMatrix(RollPitchYaw(np.radians(tr.end[3:6]))), np.asarray(tr.end[0:3], float))
        att_key, target_key = tuple(theta0.matrix().ravel()), tuple(tr.end)
    else:
        target = np.array([tr.end[0], tr.end[1], np.radians(tr.end[2])])
        att_key, target_key = float(theta0), tuple(target)
    limits = PlanLimits(qdot_max=pl.qdot_max, qddot_max=pl.qddot_max, singularity_threshold=float(threshold),
                        margin_factor=pl.margin_factor)
    momentum = cfg.controller_momentum()
    h = float(momentum if np.ndim(momentum) == 0 else momentum[-1]) if momentum is not None else 0.0
    th_target = None if pl.theta0_target is None else float(np.radians(pl.theta0_target))
    key = (str(cfg.robot_path()), tuple(sorted(cfg.model.inertia_factors.items())), tuple(np.round(q0, 15)),
           att_key, target_key, float(tr.t_f), pl.cost, limits, h, th_target, int(pl.segments))
    if key not in _PLANS:
        model = file_model(cfg, cfg.model.inertia_factors)
        try:
            _PLANS[key] = plan_pdw_path(model, q0, theta0, target, tr.t_f, cost=pl.cost, limits=limits, h_cm=h,
                                        theta0_target=th_target, segments=pl.segments)
        except PlanningInfeasible as e:
            raise ConfigError(f"trajectory.plan: {e}") from e
    return _PLANS[key]


def path_follows_plant(cfg: LoopConfig) -> bool:
    """Whether ``cfg``'s path depends on its plant (so a sweep's sample has its own): an optimized plan
    (planned from where the plant's arm is) or a file robot's Cartesian quintic (from the end-effector
    pose of its plant, whose CM is at the origin); the thesis arm's quintic and every joint-space
    quintic are the configuration's."""
    return cfg.trajectory.planner == "optimized" or (not cfg.is_thesis_arm and cfg.trajectory.space == "cartesian")


def loop_start(cfg: LoopConfig, plant_model=None) -> LoopStart:
    """The start of ``cfg``'s run on its plant (the arm is physically there): for the thesis's arm
    from its trajectory (inverse kinematics on the plant's parameters in Cartesian space, the
    optimized plan when asked for); for a file's robot ``plant_model`` (its FreeFloatingModel
    with the plant's inertias) at ``q0`` / ``start``.

    Raises:
        ConfigError: a start that is unreachable, or lengths that do not fit the robot.
    """
    if not cfg.is_thesis_arm:
        return _file_start(cfg, plant_model if plant_model is not None else file_model(cfg, cfg.robot.inertia_factors))
    plant_params = cfg.plant_parameters()
    q0, qd0, th0 = initial_configuration(cfg, plant_params)
    traj = planned_path(cfg, plant_params) if cfg.trajectory.planner == "optimized" else trajectory_of(cfg)
    thr = cfg.singularity_threshold() if control_space(cfg) == "cartesian" else None
    return LoopStart(np.asarray(q0, float), np.asarray(qd0, float), float(th0), traj, None, thr)


__all__ = ["LoopStart", "control_space", "file_model", "file_planned_path", "initial_configuration", "loop_start",
           "path_follows_plant", "planned_path", "prismatic_flags", "trajectory_of"]
