"""What a scenario on a robot from a URDF/SDFormat file needs beside the thesis's: loading it, its
path check, its figures (the one scenario driver, ``chapter5.run``, writes the results folder).

    ffsms-drake run planar4_joint|planar4_cartesian|planar4_s6|spatial7_joint|spatial7_cartesian|spatial7_s4|
        spatial7_constrained --out DIR
    ffsms-drake run spatial7_s1|spatial7_s2|spatial7_s5 --out DIR [--plant analytic]
    ffsms-drake run my_robot.yaml --out DIR

A robot scenario is a scenario file (``scenario.ScenarioConfig``, the same schema as the thesis's)
whose ``base.robot`` names a model ``file``. The error measure is the thesis's: the largest absolute error over the run
per axis, and ``reduction_vs_pid`` is 100 (1 - max|e|_run / max|e|_PID).
Note: no ``from __future__ import annotations`` here (pydrake's typed loader reads the types).
"""

import copy

import numpy as np
from pydrake.common.yaml import yaml_load

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_config import ControllerConfig, EstimatorConfig
from ffsms_drake.diagrams.loop_start import file_model, loop_start
from ffsms_drake.scenarios.scenario import (  # SCENARIO_DIR: where the shipped robot scenarios are
    SCENARIO_DIR,
    ScenarioConfig,
    load_scenario,
    scenario_path,
)

#: The shipped robot scenarios (``scenarios/<name>.yaml``).
ROBOT_SCENARIOS = ("planar4_joint", "planar4_cartesian", "planar4_s6", "spatial7_joint", "spatial7_cartesian",
                   "spatial7_s4", "spatial7_constrained",
                   # the spatial arm's analogues of Chapter 5's S1, S2 and S5 (issue #27)
                   "spatial7_s1", "spatial7_s2", "spatial7_s5")


def is_robot_scenario(path) -> bool:
    """Whether a scenario file's ``base.robot`` names a model ``file`` (so it runs on that robot)."""
    try:
        data = yaml_load(filename=str(path))
    except Exception:  # noqa: BLE001 - a broken file is reported by the loader that owns it
        return False
    base = data.get("base") if isinstance(data, dict) else None
    robot = base.get("robot") if isinstance(base, dict) else None
    return isinstance(robot, dict) and bool(robot.get("file"))


def load_robot_scenario(name_or_path) -> ScenarioConfig:
    """Load and validate a scenario on a robot from a model file (ConfigError if it is the thesis's arm)."""
    p = scenario_path(name_or_path)
    if not p.is_file():
        raise ConfigError(f"scenario file {p} does not exist")
    scenario = load_scenario(p)
    if scenario.base.is_thesis_arm:
        raise ConfigError(f"{p}: base.robot names no model file (this is the thesis's arm)")
    return scenario


def check_robot_scenario(scenario: ScenarioConfig, *, t_final=None) -> dict | None:
    """Refuse, before anything is written, a Cartesian path that meets a dynamic singularity, brings
    two links together (``robot.self_collision: stop``) or leaves a joint limit (``robot.joint_limits:
    refuse``); a joint-space path is checked for collisions at its samples (every 1/256 s, exact
    there: self-collision depends on q alone) and for its limits exactly where the loop starts.

    The planned path is followed as a perfect controller would follow it: the same loop with the
    plant's own model (its inertia factors and momentum), PD gains, no disturbance and no noise,
    over the whole plan; at a perfect model that loop tracks to rounding, so where it stops the
    path itself is singular. Returns {min_singularity_measure (on 400 samples of the path),
    threshold} (None in joint space). The measure is invariant to the base attitude.

    Raises:
        ConfigError: naming the time and the configuration where the measure falls below the
            threshold.
    """
    base = scenario.base
    if base.trajectory.planner == "optimized":
        return _plan_check(scenario, t_final)
    if base.trajectory.space != "cartesian":
        _refuse_colliding_joint_path(base, t_final)
        return None
    from ffsms_drake.diagrams.run_guard import JointLimitError, SelfCollisionError
    from ffsms_drake.systems.controllers import DynamicSingularityError

    cfg = copy.deepcopy(base)
    cfg.name = f"{scenario.name}_path_check"
    first = next(iter(scenario.controllers.values()))
    cfg.controller = ControllerConfig(kind="pd", omega_n=first.omega_n, singularity_threshold=first.singularity_threshold)
    cfg.model.inertia_factors, cfg.model.momentum = dict(cfg.robot.inertia_factors), None
    cfg.disturbance, cfg.noise_variance = [], 0.0
    cfg.estimator = EstimatorConfig()  # the path's own check: exact measurements, no filter
    cfg.t_final = max(t_final or base.t_final, base.trajectory.t_f)
    cfg.publish_period = None
    try:
        result = simulate(cfg)
    except DynamicSingularityError as e:
        raise ConfigError(f"trajectory: the planned path meets a {e}") from e
    except (SelfCollisionError, JointLimitError) as e:  # the path itself, tracked perfectly
        raise ConfigError(f"trajectory: the planned path, tracked perfectly, ends in a {e}") from e
    model = file_model(cfg, cfg.robot.inertia_factors)
    n = model.n
    every = max(1, len(result.t) // 400)
    measure = min(model.singularity_measure(y[:n]) for y in result.measured[::every])
    return {"min_singularity_measure": float(measure), "threshold": float(result.singularity_threshold)}


def _refuse_colliding_joint_path(base, t_final=None) -> None:
    """ConfigError when a joint path, followed exactly, brings two bodies together
    (``robot.self_collision: stop``; its limits are refused where the loop starts)."""
    from ffsms_drake.diagrams.closed_loop import build_loop

    _, h = build_loop(base)
    guard = h["guard"]
    if guard is None:  # a flexible plant has no contact or limit guard (docs/flexibility.md, "Not done")
        return
    problem = guard.path_collision(h["start"].trajectory, max(t_final or base.t_final, base.trajectory.t_f))
    if problem is not None:
        raise ConfigError(f"trajectory: {problem}")


def _plan_check(scenario: ScenarioConfig, t_final) -> dict:
    """An optimized plan's check (Scenario 6 on any robot): the straight quintic Cartesian path to
    the same end pose, checked as above (its refusal's message, or None when it passes), then the
    plan the runs track (ConfigError when the planner finds none), with its numbers."""
    straight = copy.deepcopy(scenario)
    straight.base.trajectory.planner = "quintic"
    try:
        check_robot_scenario(straight, t_final=t_final)
        refusal = None
    except ConfigError as e:
        refusal = str(e)
    return {"straight_path_refused": refusal, "plan": _plan_numbers(planned_path_of(scenario, t_final))}


def plan_costs(scenario: ScenarioConfig, t_final=None) -> dict:
    """The plan of every cost of ``PLAN_COSTS`` from the scenario's start to its end pose (the one
    its runs track first; the others planned for comparison, not tracked), by cost, with their
    numbers (ConfigError when the planner finds no path for one)."""
    from ffsms_drake.diagrams.loop_config import PLAN_COSTS

    costs = {}
    for cost in dict.fromkeys([scenario.base.trajectory.plan.cost, *PLAN_COSTS]):
        other = copy.deepcopy(scenario)
        other.base.trajectory.plan.cost = cost
        costs[cost] = _plan_numbers(planned_path_of(other, t_final))
    return costs


def _plan_numbers(path) -> dict:
    lim = path.limits
    return {"cost": path.cost, "min_singularity_measure": float(path.min_abs_det_J_star),
            "threshold": lim.singularity_threshold, "margin": lim.margin,
            "base_excursion_deg": float(np.degrees(path.base_excursion)),
            "final_theta0_deg": float(np.degrees(path.theta0[-1])),
            "final_pose_error": np.asarray(path.final_pose_error).tolist(), "objective": float(path.objective),
            "solver": path.solver, "solver_status": path.solver_status, "solve_time_s": float(path.solve_time_s)}


def planned_path_of(scenario: ScenarioConfig, t_final=None):
    """The optimized plan a scenario's runs track (``loop_start.file_planned_path``; cached)."""
    return loop_start(scenario.run_config(next(iter(scenario.controllers)), t_final=t_final)).trajectory


def final_pose_errors(scenario: ScenarioConfig, results: dict) -> dict:
    """Each run's end-effector pose at its end against ``trajectory.end``, for a run that tracked an
    optimized plan in joint space (the pose is its goal, not its error): planar (m, m, rad),
    spatial [p - p_target (m); log(R_target^T R_E) (rad)]."""
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RollPitchYaw, RotationMatrix

    from ffsms_drake.planning.pdw_attitude import so3_log

    tr = scenario.base.trajectory
    out = {}
    for r, v in results.items():
        y, lay = v.measured[-1], v.layout
        if lay.mode == "planar":
            out[r] = (y[lay.ee_pose] - np.array([tr.end[0], tr.end[1], np.radians(tr.end[2])])).tolist()
            continue
        qv = y[lay.ee_quaternion]
        R_E = RotationMatrix(Quaternion(qv / np.linalg.norm(qv))).matrix()
        R_t = RotationMatrix(RollPitchYaw(np.radians(tr.end[3:6]))).matrix()
        out[r] = np.concatenate([y[lay.ee_position] - np.asarray(tr.end[0:3], float), so3_log(R_t.T @ R_E)]).tolist()
    return out


def plan_figure(scenario: ScenarioConfig, put, t_final=None) -> None:
    """The plan's joint angles, base attitude and singularity measure against its margin."""
    from ffsms_drake.scenarios import figures  # here: a sweep's workers never draw (no matplotlib import)

    path, name = planned_path_of(scenario, t_final), scenario.name
    n = path.q.shape[1]
    put(figures.grid_panels(path.t, {"plan": (path.t, np.column_stack([path.q, np.degrees(path.theta0)]))},
                            [f"q{i + 1}" for i in range(n)] + ["base attitude"],
                            ["q (rad)"] * n + ["theta0 (deg)" if path.base_rotation is None else "turn from start (deg)"],
                            f"{name}: the optimized joint path"), "fig_plan.png")
    m = {"plan": (path.t, path.singularity_measure[:, None]),
         "margin": (path.t, np.full((len(path.t), 1), path.limits.margin)),
         "threshold": (path.t, np.full((len(path.t), 1), path.limits.singularity_threshold))}
    put(figures.single_panel(path.t, m, "singularity measure", f"{name}: the measure along the plan"),
        "fig_plan_measure.png")


def _axis_labels(result):
    m = result.error.shape[1] // 2
    if result.space == "joint":
        return list(result.axis_names), ["e (rad or m)"] * m
    if m == 3:
        return list(result.axis_names), ["e_x (m)", "e_y (m)", "e_theta (rad)"]
    return list(result.axis_names), ["e (m)"] * 3 + ["e_R (rad)"] * 3


def write_figures(results: dict, put, name: str) -> None:
    """Errors and torques of every run, and the singularity measure (Cartesian)."""
    from ffsms_drake.scenarios import figures  # here: a sweep's workers import this module, never draw

    first = next(iter(results.values()))
    labels, ylabels = _axis_labels(first)
    m = len(labels)
    put(figures.grid_panels(first.t, {r: (v.t, v.error[:, :m]) for r, v in results.items()}, labels, ylabels,
                            f"{name}: tracking errors (true plant output)"), "fig_errors.png")
    n = first.tau.shape[1]
    put(figures.grid_panels(first.t, {r: (v.t, v.tau) for r, v in results.items()}, list(first.joint_names),
                            ["tau (N m)"] * n, f"{name}: joint torques"), "fig_torques.png")


__all__ = ["ROBOT_SCENARIOS", "SCENARIO_DIR", "check_robot_scenario", "final_pose_errors", "is_robot_scenario",
           "load_robot_scenario", "plan_costs", "plan_figure", "planned_path_of", "scenario_path", "write_figures"]
