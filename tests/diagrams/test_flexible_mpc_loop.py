"""controller.kind: flexible_mpc through the one loop: it tracks to rounding with a perfect model
(planar and spatial file robots, flexible joints and links), on the thesis arm it keeps S1's
disturbance out, and its refusals name their field."""

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.flexibility_config import (
    FlexibilityConfig,
    FlexibleJointsConfig,
    FlexibleLinksConfig,
    simulate_flexible,
)
from ffsms_drake.scenarios.robot import load_robot_scenario
from ffsms_drake.scenarios.scenario import load_scenario


def _robot(name, t_f, t_final, links=None, k=1e5):
    cfg = load_robot_scenario(name).run_config("pid", t_final=t_final)
    cfg.trajectory.t_f = t_f
    cfg.controller.kind = "flexible_mpc"
    cfg.robot.flexibility = FlexibilityConfig(joints=FlexibleJointsConfig(stiffness=[k], damping=[10.0]), links=links)
    return cfg


def test_a_perfect_model_tracks_a_planar_robot_with_flexible_joints_and_a_flexible_link_to_rounding():
    links = FlexibleLinksConfig(links=["link2"], EI=[2e4], damping=[2.0], segments=2)
    r, y = simulate_flexible(_robot("planar4_joint", 0.5, 1.25, links))
    assert y.shape[1] == r.layout.size + 2 * 4 + 2 * 2  # the motors, then the 2 pieces' bending (strain gauges)
    assert np.abs(r.error[:, :4]).max() < 2e-3  # the motion itself, through the springs
    assert np.abs(r.error[-1]).max() < 1e-6


def test_a_perfect_model_tracks_a_spatial_robots_pose_to_rounding():
    r, _ = simulate_flexible(_robot("spatial7_cartesian", 0.25, 0.75))
    assert r.error.shape[1] == 12  # position and rotation errors, as the rigid law computes them
    assert np.abs(r.error[-1]).max() < 1e-6


def test_on_the_thesis_arm_it_is_offset_free_under_s1s_disturbance():
    cfg = load_scenario("s1").run_config("pid", t_final=1.0)
    cfg.trajectory.t_f = 0.5
    cfg.controller.kind = "flexible_mpc"
    cfg.robot.flexibility = FlexibilityConfig(joints=FlexibleJointsConfig(stiffness=[1e5], damping=[12.6]))
    r, _ = simulate_flexible(cfg)
    assert np.any(np.asarray(cfg.disturbance) != 0)
    assert np.abs(r.error[-1]).max() < 1e-6  # the estimate of d takes it out


def test_refusals_name_the_field():
    cfg = load_scenario("s1").run_config("pid")
    cfg.controller.kind = "flexible_mpc"
    with pytest.raises(ConfigError, match="controller.kind: flexible_mpc predicts with the flexible"):
        cfg.validate()
    cfg = _robot("planar4_joint", 0.5, 1.0)
    cfg.controller.flexible_mpc.dt = 0.01
    with pytest.raises(ConfigError, match="controller.flexible_mpc.dt"):
        cfg.validate()
    cfg = _robot("planar4_joint", 0.5, 1.0)
    cfg.controller.flexible_mpc.tau_max = [1.0, 2.0]
    with pytest.raises(ConfigError, match="controller.flexible_mpc.tau_max: one value, or one per entry"):
        simulate_flexible(cfg)
    cfg = _robot("planar4_joint", 0.5, 1.0)
    cfg.controller.deflection_damping = [10.0]
    with pytest.raises(ConfigError, match="controller.deflection_damping: not with flexible_mpc"):
        cfg.validate()
