"""What a scenario on a robot from a URDF/SDFormat file needs beside the thesis's: loading it, its
path check, its figures (the one scenario driver, ``chapter5.run``, writes the results folder).

    ffsms-drake run planar4_joint|planar4_cartesian|spatial7_joint|spatial7_cartesian --out DIR
    ffsms-drake run my_robot.yaml --out DIR

A robot scenario is a scenario file (``scenario.ScenarioConfig``, the same schema as the thesis's)
whose ``base.robot`` names a model ``file``. The error measure is the thesis's: the largest absolute error over the run
per axis, and ``reduction_vs_pid`` is 100 (1 - max|e|_run / max|e|_PID).
Note: no ``from __future__ import annotations`` here (pydrake's typed loader reads the types).
"""

import copy

from pydrake.common.yaml import yaml_load

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_config import ControllerConfig
from ffsms_drake.diagrams.loop_start import file_model
from ffsms_drake.scenarios.scenario import (  # SCENARIO_DIR: where the shipped robot scenarios are
    SCENARIO_DIR,
    ScenarioConfig,
    load_scenario,
    scenario_path,
)

#: The shipped robot scenarios (``scenarios/<name>.yaml``).
ROBOT_SCENARIOS = ("planar4_joint", "planar4_cartesian", "spatial7_joint", "spatial7_cartesian")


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
    """Refuse, before anything is written, a Cartesian path that meets a dynamic singularity.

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
    if base.trajectory.space != "cartesian":
        return None
    from ffsms_drake.systems.controllers import DynamicSingularityError

    cfg = copy.deepcopy(base)
    cfg.name = f"{scenario.name}_path_check"
    first = next(iter(scenario.controllers.values()))
    cfg.controller = ControllerConfig(kind="pd", omega_n=first.omega_n, singularity_threshold=first.singularity_threshold)
    cfg.model.inertia_factors, cfg.model.momentum = dict(cfg.robot.inertia_factors), None
    cfg.disturbance, cfg.noise_variance = [], 0.0
    cfg.t_final = max(t_final or base.t_final, base.trajectory.t_f)
    cfg.publish_period = None
    try:
        result = simulate(cfg)
    except DynamicSingularityError as e:
        raise ConfigError(f"trajectory: the planned path meets a {e}") from e
    model = file_model(cfg, cfg.robot.inertia_factors)
    n = model.n
    every = max(1, len(result.t) // 400)
    measure = min(model.singularity_measure(y[:n]) for y in result.measured[::every])
    return {"min_singularity_measure": float(measure), "threshold": float(result.singularity_threshold)}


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


__all__ = ["ROBOT_SCENARIOS", "SCENARIO_DIR", "check_robot_scenario", "is_robot_scenario", "load_robot_scenario", "scenario_path",
           "write_figures"]
