"""The NMPC (controller.kind: nmpc) on the shipped robots from files, through the one loop: a
perfect model and no disturbance track to below 1e-6, joint and Cartesian space, planar and
spatial (issue #27, item 1); sizes the robot does not have are refused by name."""

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.scenarios.scenario import load_scenario


def _nmpc(scenario, t_final):
    cfg = load_scenario(scenario).run_config("pid", t_final=t_final)
    cfg.controller.kind = "nmpc"
    cfg.disturbance = []
    return cfg


@pytest.mark.parametrize("scenario", ["planar4_joint", "planar4_cartesian", "spatial7_joint", "spatial7_cartesian"])
def test_a_perfect_model_tracks_below_1e_6(scenario):
    # 1/4 s: 16 solves, the path already moving (its start is at rest, so a slower law lags at once)
    r = simulate(_nmpc(scenario, 0.25))
    s = r.nmpc_stats
    assert s["solves"] == 16 and s["failures"] == 0 and s["fallbacks"] == 0, s
    m = r.error.shape[1] // 2
    assert np.abs(r.error[:, :m]).max() < 1e-6  # positions (rad; m and rad)
    assert np.abs(r.error[-1]).max() < 1e-5  # rates too (rad/s; m/s and rad/s), sampled at 1/64 s
    # the reference has moved far more than the bound (the criterion means something)
    moved = np.abs(r.desired[-1, :m] - r.desired[0, :m]).max()
    assert moved > 1e-4, moved


def test_lengths_the_robot_does_not_have_are_refused():
    cfg = _nmpc("planar4_joint", 0.1)
    cfg.controller.nmpc.q_position = [1e8, 1e8, 1e8]  # 4 joints
    with pytest.raises(ConfigError, match=r"controller\.nmpc\.q_position: must be one number or 4 \(tracked axes\).*\(the robot has 4 joints\)"):
        build_loop(cfg)
    cfg = _nmpc("spatial7_cartesian", 0.1)
    cfg.controller.nmpc.tau_max = [10.0] * 6  # 7 joints
    with pytest.raises(ConfigError, match=r"controller\.nmpc\.tau_max: must be one number or 7 \(joints\).*\(the robot has 7 joints\)"):
        build_loop(cfg)
    cfg = _nmpc("planar4_joint", 0.1)
    cfg.momentum = [0.0, 0.0, 1.0]  # (P_x, P_y, h_z): the plant and, by default, the model drift
    with pytest.raises(ConfigError, match="nmpc predicts at zero momentum"):
        build_loop(cfg)
