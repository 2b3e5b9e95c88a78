"""``--animate`` for robots from a model file: ``animation.html`` (Meshcat, the file's geometry)."""

from __future__ import annotations

import numpy as np

from ffsms_drake.diagrams.robot_replay import robot_replay_html
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant


def write_robot_animation(out, scenario, result, run_name: str) -> list:
    """Write ``out/animation.html`` for one run of a robot scenario; returns the file names.

    The desired end-effector path is drawn for Cartesian runs (its position axes).
    """
    r = scenario.base.robot
    robot = FreeFloatingPlant(scenario.base.robot_path(), base=r.base, mode=r.resolved_mode,
                              end_effector=(r.end_effector.link, r.end_effector.offset))
    desired_path = None
    if scenario.base.trajectory.space == "cartesian":
        k = 2 if r.resolved_mode == "planar" else 3
        desired_path = np.asarray(result.desired)[:, :k]
    html = robot_replay_html(robot, result.t, result.measured, desired_path=desired_path)
    (out / "animation.html").write_text(html)
    return ["animation.html"]


__all__ = ["write_robot_animation"]
