"""The MPC kinds on robots from model files (issue #27): PD + Laguerre MPC with the thesis's output and
input constraints, the discrete-time Laguerre MPC and the tube MPC on m axes, planar and spatial,
joint and Cartesian space (the redundant arms with their null-space rule), through the one loop."""

import copy

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.diagrams.controller_config import ConstraintsConfig
from ffsms_drake.scenarios.comparison import violations
from ffsms_drake.scenarios.robot import load_robot_scenario

ROBOTS = ("planar4_joint", "planar4_cartesian", "spatial7_joint", "spatial7_cartesian")
#: the constrained PD + MPC, the discrete Laguerre MPC and the tube MPC, as the comparison's robots run them
KINDS = ("pd_mpc_constrained", "pd_dmpc", "tube_mpc")


def _kind_on(name, run, t_final):
    """Run ``run`` of the comparison's robot scenario moved onto robot scenario ``name`` (its path, m axes)."""
    robot = load_robot_scenario(name)
    donor = load_robot_scenario("spatial7_constrained" if name.startswith("spatial7") else "planar4_cartesian")
    cfg = robot.run_config(next(iter(robot.controllers)), t_final=t_final)
    c = copy.deepcopy(donor.controllers[run])
    m = cfg.task_axes(len(cfg.trajectory.q0) or len(cfg.trajectory.start))
    k = c.mpc.constraints
    if k is not None and len(k.output_max) != m:  # joint space: the limits per joint (deg), 1e-4 as theta_E's
        k.output_max, k.input_max = [1e-4] * m, [0.5] * m
    cfg.controller = c
    return cfg


@pytest.mark.parametrize("run", KINDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_every_mpc_kind_tracks_to_rounding_with_a_perfect_model(name, run):
    """Perfect model, no disturbance, 1 s of the 6 s path (the arm moving fastest there): the error at
    the end and over the run stays at rounding level, as PID's does."""
    cfg = _kind_on(name, run, 1.0)
    cfg.disturbance = []
    r = simulate(cfg)
    m = r.error.shape[1] // 2
    assert r.u_mpc is not None and r.u_mpc.shape[1] == m
    assert np.abs(r.error[-1, :m]).max() < 1e-6
    assert np.abs(r.error[:, :m]).max() < 1e-8
    assert np.abs(r.desired[-1, :m] - r.desired[0, :m]).max() > 0.01  # and the robot moved


@pytest.mark.slow
def test_every_kind_on_the_spatial_robot_over_the_whole_path():
    """The criterion at the scenario's length, once: every kind spatial7_constrained runs, perfect model."""
    s = load_robot_scenario("spatial7_constrained")
    for run in s.controllers:
        cfg = s.run_config(run)
        cfg.disturbance = []
        r = simulate(cfg)
        assert np.abs(r.error[-1, :6]).max() < 1e-6, run
        assert np.abs(r.desired[-1, :6] - r.desired[0, :6]).max() > 0.1


def test_the_constraints_bind_on_the_spatial_robot_and_keep_the_input_priority():
    """S1's limits on six axes under the disturbance: the QP solves while the windows are open and
    the errors in them fall below the unconstrained law's; u_MPC never passes its limit."""
    s = load_robot_scenario("spatial7_constrained")
    free, lim = (simulate(s.run_config(r, t_final=0.05)) for r in ("pd_mpc", "pd_mpc_constrained"))
    assert lim.qp_stats[0] > 0 and lim.qp_stats[3] == 0  # solves, none unconverged
    on = lim.t <= 0.01
    assert np.all(np.abs(lim.error[on, :6]).max(axis=0) < np.abs(free.error[on, :6]).max(axis=0))
    cfg = s.run_config("pd_mpc_constrained", t_final=0.05)
    assert violations(cfg, lim)["u_mpc"] == 0


def test_mathematical_program_cross_check_agrees_with_hildreth_on_the_spatial_robot():
    s = load_robot_scenario("spatial7_constrained")
    runs = []
    for solver in ("hildreth", "clarabel"):
        cfg = s.run_config("pd_mpc_constrained", t_final=0.02)
        cfg.controller.mpc.solver = solver
        runs.append(simulate(cfg))
    a, b = runs
    assert a.qp_stats[0] > 0
    scale = np.abs(a.u_mpc).max()
    assert np.abs(a.u_mpc - b.u_mpc).max() < 1e-6 * scale


def test_the_tube_keeps_its_error_bound_on_an_uncertain_planar_robot():
    """The set from the declared uncertainty (+-5 % on every link's inertias, the disturbance as the torque
    bound): a plant inside it, with that disturbance, never leaves the tube's e_max (measured: the error
    reaches 4 %, 0.4 %, 1 % of it, the set being a worst case over the pairs, times the safety factor 2)."""
    cfg = load_robot_scenario("planar4_cartesian").run_config("tube_mpc", t_final=2.0)
    cfg.controller.tube.parameter_spread = 0.05
    cfg.robot.inertia_factors = {"base": 0.96, "link1": 1.04, "link3": 0.97}
    r = simulate(cfg)
    assert r.tube_e_max is not None and r.tube_e_max.shape == (3,)
    v = violations(cfg, r)
    assert v["error"] == 0 and v["checked"] == len(r.t)
    assert np.all(np.abs(r.error[:, :3]).max(axis=0) > 1e-5)  # the uncertainty acts: not rounding


def test_every_controller_kind_is_accepted_on_a_file_robot():
    """No kind is the thesis arm's alone any more (the NMPC on a file's robot: issue #27)."""
    from ffsms_drake.diagrams.controller_config import CONTROLLER_KINDS

    for kind in CONTROLLER_KINDS:
        cfg = load_robot_scenario("spatial7_joint").run_config("pd")
        cfg.controller.kind = kind
        if kind == "multistage_nmpc":  # its tree needs the robot's declared uncertainty (no thesis default)
            cfg.controller.multistage.parameter_spread = 0.05
        if kind == "flexible_mpc":  # it predicts with the flexible robot's model
            from ffsms_drake.diagrams.flexibility_config import (
                FlexibilityConfig,
                FlexibleJointsConfig,
            )

            cfg.robot.flexibility = FlexibilityConfig(joints=FlexibleJointsConfig(stiffness=[1e5]))
        cfg.validate()


@pytest.mark.parametrize("name, change, fragment", [
    ("spatial7_cartesian", lambda c: setattr(c.controller.mpc, "constraints", ConstraintsConfig(output_max=[1.0] * 3)),
     "controller.mpc.constraints.output_max: must be 6 numbers > 0"),
    ("planar4_joint", lambda c: setattr(c.controller.mpc, "constraints", ConstraintsConfig(input_max=[1.0] * 3)),
     "controller.mpc.constraints.input_max: must be 4 numbers > 0, got [1.0, 1.0, 1.0] (the robot has 4 joints)"),
    ("spatial7_joint", lambda c: (setattr(c.controller, "kind", "tube_mpc"),
                                  setattr(c.controller.tube, "torque_bound", [1.0] * 3)),
     "controller.tube.torque_bound: must be 7 finite numbers >= 0"),
    ("planar4_cartesian", lambda c: (setattr(c.controller, "kind", "tube_mpc"),
                                     setattr(c.controller.tube, "e_max", [1.0] * 4)),
     "controller.tube.e_max: must be 3 finite numbers > 0"),
    ("planar4_cartesian", lambda c: (setattr(c.controller, "kind", "tube_mpc"),
                                     setattr(c.controller.tube, "parameter_ranges", "eq_5_15")),
     "controller.tube.parameter_ranges: eq_5_15 are the thesis arm's ranges"),
])
def test_per_axis_lists_of_the_wrong_length_are_refused_naming_the_field(name, change, fragment):
    cfg = load_robot_scenario(name).run_config("pd_mpc")
    change(cfg)
    with pytest.raises(ConfigError) as e:
        build_loop(cfg)
    assert fragment in str(e.value) and "\n" not in str(e.value)
