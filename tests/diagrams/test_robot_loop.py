"""Closed loops on robots from model files, through the one loop builder: the thesis's S1 with its arm
given as a URDF file, perfect-model tracking of the shipped examples, and configurations refused
before anything runs."""

import copy
import re

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.diagrams.loop_config import LoopConfig, TrajectoryConfig
from ffsms_drake.diagrams.loop_start import initial_configuration
from ffsms_drake.diagrams.robot_spec import EndEffectorConfig, RobotConfig
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.scenarios.robot import ROBOT_SCENARIOS, load_robot_scenario
from ffsms_drake.scenarios.scenario import load_scenario
from ffsms_drake.systems.controllers import DynamicSingularityError


@pytest.fixture(scope="module")
def thesis_urdf(tmp_path_factory):
    f = tmp_path_factory.mktemp("thesis") / "thesis.urdf"
    f.write_text(ffsms_urdf(FFSMSParameters.nominal()))
    return f


def _s1_as_robot(cfg, urdf):
    """Scenario 1's run ``cfg`` with the arm as a model file: the same start, path and disturbance."""
    q0, _, th0 = initial_configuration(cfg, cfg.plant_parameters())
    tr = cfg.trajectory
    controller = copy.deepcopy(cfg.controller)
    controller.singularity_threshold = cfg.singularity_threshold()
    return LoopConfig(
        name="s1_general", robot=RobotConfig(file=str(urdf), mode="planar",
                                             end_effector=EndEffectorConfig("end_effector", [0.0, 0.0, 0.0])),
        trajectory=TrajectoryConfig(space="cartesian", t_f=tr.t_f, q0=list(np.degrees(q0)),
                                    end=list(tr.end), theta0=float(np.degrees(th0))),
        controller=controller, disturbance=list(cfg.disturbance), t_final=cfg.t_final)


@pytest.mark.parametrize("run", ["pid", "pd_mpc"])
def test_s1_through_the_general_path_equals_todays_logs(thesis_urdf, run):
    """The thesis's system as a URDF, its MultibodyPlant, the n-joint law and the same MPC: the S1
    logs of today's MultibodyPlant loop to 1e-9 (tracked pose, joints, base, torques, u_MPC)."""
    cfg = load_scenario("s1").run_config(run, plant="multibody")
    a, b = simulate(cfg), simulate(_s1_as_robot(cfg, thesis_urdf))
    assert np.array_equal(a.t, b.t)
    assert np.abs(a.desired - b.desired).max() < 1e-12
    assert a.measured.shape == b.measured.shape  # one layout: the thesis's 14 signals for n = 3
    assert np.abs(a.measured - b.measured).max() < 1e-9
    assert np.abs(a.error - b.error).max() < 1e-9
    assert np.abs(a.tau - b.tau).max() < 1e-9
    if a.u_mpc is not None:
        assert np.abs(a.u_mpc - b.u_mpc).max() < 1e-9
    # the disturbance is there (errors of order 1e-4, not rounding), so the agreement means something
    assert np.abs(a.error[:, :3]).max() > 1e-5


def _perfect(name, kind, t_final=None):
    s = load_robot_scenario(name)
    run = next(r for r, c in s.controllers.items() if c.kind == kind)
    cfg = s.run_config(run, t_final=t_final)
    cfg.disturbance = []
    cfg.noise_variance = 0.0  # an estimator keeps its R (measurement_variance) and reads exact signals
    cfg.model.inertia_factors, cfg.model.momentum = {}, None  # the plant's (S2's and S5's misestimates off)
    return cfg


@pytest.mark.parametrize("name", ROBOT_SCENARIOS)
def test_perfect_model_tracks_to_rounding(name):
    """Each shipped example with a perfect model and no disturbance: final error below 1e-6 (it is
    ~1e-12: the model-based law cancels the dynamics exactly), spatial7_s5 with its momentum."""
    cfg = _perfect(name, "pid")
    r = simulate(cfg)
    m = r.error.shape[1] // 2
    assert np.abs(r.error[-1, :m]).max() < 1e-6
    if cfg.controller.sampling == "continuous":  # a sampled law (spatial7_s4's, 1/256 s) lags by its hold
        assert np.abs(r.error[:, :m]).max() < 1e-9
    # and the robot really moved
    assert np.abs(r.desired[-1, :m] - r.desired[0, :m]).max() > 0.1


def test_pd_mpc_tracks_a_spatial_pose_with_a_perfect_model():
    r = simulate(_perfect("spatial7_cartesian", "pd_mpc", t_final=2.0))
    assert r.error.shape[1] == 12 and r.tau.shape[1] == 7
    assert np.abs(r.error[:, :6]).max() < 1e-9


def test_disturbance_degrades_and_pd_mpc_recovers_part_of_it():
    s = load_robot_scenario("planar4_cartesian")
    pid, mpc = (simulate(s.run_config(r, t_final=2.0)) for r in ("pid", "pd_mpc"))
    e_pid, e_mpc = np.abs(pid.error[:, :3]).max(axis=0), np.abs(mpc.error[:, :3]).max(axis=0)
    assert np.all(e_pid > 1e-5)  # the disturbance moves the end-effector
    assert np.all(e_mpc < 0.8 * e_pid)  # PD + MPC cuts the peak by a third, as in the thesis's S1


def test_plant_inertia_factors_make_the_model_imperfect():
    cfg = _perfect("planar4_joint", "pid", t_final=1.0)
    cfg.robot.inertia_factors = {"base": 0.8, "link1": 1.05}
    r = simulate(cfg)
    assert np.abs(r.error[:, :4]).max() > 1e-7  # no longer rounding


def test_a_singular_path_stops_with_time_and_configuration():
    s = load_robot_scenario("planar4_cartesian")
    cfg = s.run_config("pid")
    cfg.trajectory.end = [1.2, 2.3, 110.0]  # drives joint 2 through the stretched arm
    cfg.disturbance = []
    with pytest.raises(DynamicSingularityError, match=r"t = [0-9.]+ s.*q = \[") as err:
        simulate(cfg)
    # at this fixed step the manipulability dips below the threshold only between two step ends (0.041,
    # 0.048; 0.032 at a stage between): the stages' shortfall stops the run at the step's end all the same
    assert re.search(r"the singularity measure went below [0-9.e+-]+ in the step ending here", str(err.value))


@pytest.mark.parametrize("change, fragment", [
    (lambda c: setattr(c.robot, "file", "missing.urdf"), "robot.file"),
    (lambda c: setattr(c.robot, "mode", "3d"), "robot.mode"),
    (lambda c: setattr(c.robot.end_effector, "link", "nope"), "end-effector link 'nope' does not exist"),
    (lambda c: setattr(c.trajectory, "q0", [1.0, 2.0]), "trajectory.q0: the robot has 4 joints"),
    (lambda c: setattr(c.trajectory, "end", [1.0, 2.0]), "trajectory.end"),
    (lambda c: setattr(c, "disturbance", [1.0]), "disturbance: the robot has 4 joints"),
    (lambda c: setattr(c.controller, "kind", "lqr"), "controller.kind"),
    (lambda c: setattr(c.robot, "inertia_factors", {"base": -1.0}), "robot.inertia_factors.base"),
    (lambda c: setattr(c.model, "inertia_factors", {"wing": 1.1}), "link 'wing': no such link"),
    (lambda c: setattr(c, "momentum", [1.0, 2.0]), "momentum"),
    (lambda c: setattr(c.controller, "singularity_threshold", 0.0), "controller.singularity_threshold"),
    (lambda c: setattr(c, "plant", "reduced"), "plant: must be one of multibody, analytic"),
    (lambda c: setattr(c.trajectory, "start", [1.0, 2.0, 3.0]), "trajectory.start: a file robot's Cartesian"),
])
def test_bad_configurations_are_refused_naming_the_field(change, fragment):
    cfg = load_robot_scenario("planar4_cartesian").run_config("pid")
    change(cfg)
    with pytest.raises(ConfigError) as e:
        build_loop(cfg)
    msg = str(e.value)
    assert fragment in msg and "\n" not in msg
