"""A robot file's collision geometry and joint limits in the loop (diagrams.run_guard): stop, ignore
and simulate for self-collision, refuse, report and ignore for joint limits, and the path pre-check.

The robot: a planar 2-joint arm on a 1000 kg base whose link 2 carries a sphere at its tip; folding
q2 past about 143 deg brings the sphere into the base's box (base and link 2 are not joined by a
joint, so Drake does not filter the pair)."""

import numpy as np
import pytest
import yaml

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.loop_config import load_loop_config
from ffsms_drake.diagrams.run_guard import JointLimitError, SelfCollisionError

_JOINT2 = '<joint name="q2" type="continuous">'
FOLD = f"""<?xml version="1.0"?>
<robot name="fold">
  <link name="base">
    <inertial><mass value="1000"/><inertia ixx="375" iyy="375" izz="375" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="1.5 1.5 1.5"/></geometry></collision>
  </link>
  <link name="link1">
    <inertial><origin xyz="0.4 0 0"/><mass value="15"/><inertia ixx="0.03" iyy="0.8" izz="0.8" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="10"/><inertia ixx="0.02" iyy="0.85" izz="0.85" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="1.0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="q1" type="continuous"><parent link="base"/><child link="link1"/><origin xyz="0.8 0 0"/><axis xyz="0 0 1"/></joint>
  {_JOINT2}<parent link="link1"/><child link="link2"/><origin xyz="0.8 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""
# q2 limited to [-30, 100] deg
LIMITED = FOLD.replace(_JOINT2, '<joint name="q2" type="revolute"><limit lower="-0.5235987755982988" '
                       'upper="1.7453292519943295" effort="100" velocity="10"/>')


def _config(tmp_path, text=FOLD, end=170.0, t_f=2.0, mode="planar", **robot):
    path = tmp_path / "fold.urdf"
    path.write_text(text)
    data = dict(robot=dict(file=str(path), mode=mode, end_effector=dict(link="link2", offset=[1.0, 0, 0]), **robot),
                trajectory=dict(space="joint", start=[0.0, 0.0], end=[0.0, end], t_f=t_f), t_final=t_f,
                controller=dict(kind="pd"))
    return load_loop_config(data=yaml.safe_dump(data))


@pytest.mark.parametrize("mode", ["planar", "spatial"])
def test_stop_is_the_default_and_names_the_two_bodies_the_time_and_the_configuration(tmp_path, mode):
    cfg = _config(tmp_path, mode=mode)
    assert cfg.robot.self_collision == "stop" and cfg.robot.collision_margin == 0.0
    with pytest.raises(SelfCollisionError, match=r"^self-collision: bodies 'base' and 'link2' at signed distance "
                       r"-[0-9.e-]+ m < margin 0 m at t = 1\.[0-9]+ s, q = \[.* deg, 14[3-5]\.[0-9]+ deg\]") as e:
        simulate(cfg)
    assert "\n" not in str(e.value)


def test_a_callers_own_monitor_is_kept_beside_the_guard(tmp_path):
    from pydrake.systems.framework import EventStatus

    seen = []

    def hook(sim):
        sim.set_monitor(lambda ctx: seen.append(ctx.get_time()) or EventStatus.Succeeded())

    with pytest.raises(SelfCollisionError):
        simulate(_config(tmp_path), on_simulator=hook)
    assert 1.0 < seen[-1] < 2.0  # it ran at every step up to the stop


def test_a_margin_stops_earlier_before_contact(tmp_path):
    with pytest.raises(SelfCollisionError, match=r"signed distance 0\.0[0-9]+ m < margin 0\.1 m at t = 1\.[0-9]+ s") as e:
        simulate(_config(tmp_path, collision_margin=0.1))
    q2 = float(str(e.value).split(", ")[-1].split(" deg")[0])
    assert 120.0 < q2 < 143.0  # still apart: the sphere touches the box at about 143 deg


def test_ignore_runs_through_and_says_it_filtered_the_geometry(tmp_path):
    r = simulate(_config(tmp_path, self_collision="ignore"))
    assert r.t[-1] == 2.0 and np.degrees(r.measured[-1, 1]) == pytest.approx(170.0, abs=1e-6)
    assert r.contact_and_limits["self_collision"] == "ignore"
    assert r.contact_and_limits["filtered_collision_geometries"] == 2


def _sphere_depth(q):
    """How deep link 2's sphere is in the base's box (m, < 0 apart), from q (the base frame: the
    box [-0.75, 0.75]^2 about its origin, joint 1 at x = 0.8, the sphere 1 m along link 2)."""
    q1, q12 = q[:, 0], q[:, 0] + q[:, 1]
    p = np.stack([0.8 + 0.8 * np.cos(q1) + np.cos(q12), 0.8 * np.sin(q1) + np.sin(q12)], axis=1)
    outside = np.linalg.norm(np.maximum(np.abs(p) - 0.75, 0.0), axis=1)
    inside = np.minimum(0.75 - np.abs(p), 1.0).min(axis=1)
    return np.where(outside > 0, -outside, inside) + 0.05


def test_simulate_lets_contact_hold_the_link_back(tmp_path):
    r = simulate(_config(tmp_path, self_collision="simulate", t_f=1.5))
    through = simulate(_config(tmp_path, self_collision="ignore", t_f=1.5))
    assert r.t[-1] == through.t[-1] == 1.5
    assert _sphere_depth(through.measured[:, :2]).max() > 0.15  # 0.18 m deep at 170 deg: right into the box
    assert 0.0 < _sphere_depth(r.measured[:, :2]).max() < 0.005  # contact: a few mm of point-contact penetration


def test_contact_forces_are_internal_the_total_momentum_is_kept(tmp_path):
    """Free motion (no torque) of link 2 into the base: the contact impulse changes link 2's momentum
    by several kg m/s, the system's by integration error only."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

    from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant

    path = tmp_path / "fold.urdf"
    path.write_text(FOLD)
    fp = FreeFloatingPlant(path, mode="planar", end_effector=("link2", [1.0, 0, 0]))
    sim = Simulator(fp)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-8, max_step_size=1 / 128,
                                         use_error_control=True), sim)
    ctx = sim.get_mutable_context()
    fp.GetInputPort("tau").FixValue(ctx, np.zeros(2))
    fp.set_initial_state(ctx, np.radians([0.0, 130.0]), [0.0, 2.0])
    plant, pc = fp.plant, fp.plant_context(ctx)
    link2 = plant.GetBodyByName("link2")

    def momenta():
        p_cm = plant.CalcCenterOfMassPositionInWorld(pc)
        X, V = link2.EvalPoseInWorld(pc), link2.EvalSpatialVelocityInWorld(pc)
        M = link2.CalcSpatialInertiaInBodyFrame(pc).ReExpress(X.rotation())
        return (plant.CalcSpatialMomentumInWorldAboutPoint(pc, p_cm).get_coeffs(),
                (M * V).Shift(p_cm - X.translation()).get_coeffs())

    total0, link0 = momenta()
    sim.AdvanceTo(1.0)
    total1, link1 = momenta()
    assert np.abs(link1 - link0).max() > 5.0  # kg m/s (kg m^2/s): the contact acted
    assert np.abs(total0).max() < 1e-12 and np.abs(total1 - total0).max() < 1e-7


@pytest.mark.parametrize("robot, fragment", [
    (dict(self_collision="off"), "robot.self_collision: must be one of ignore, stop, simulate, got 'off'"),
    (dict(collision_margin=-0.01), "robot.collision_margin: must be a finite distance >= 0 (m), got -0.01"),
    (dict(joint_limits="warn"), "robot.joint_limits: must be one of refuse, report, ignore, got 'warn'"),
    (dict(self_collision="ignore", collision_margin=0.01), "robot.collision_margin: is the distance at which "
     "self_collision: stop ends a run; it does nothing with self_collision: ignore"),
])
def test_bad_modes_are_refused_naming_the_field(tmp_path, robot, fragment):
    with pytest.raises(ConfigError) as e:
        _config(tmp_path, **robot)
    assert fragment in str(e.value)


# ---- joint limits --------------------------------------------------------------------------

def test_a_path_beyond_a_limit_is_refused_before_the_run_naming_joint_limit_and_time(tmp_path):
    cfg = _config(tmp_path, LIMITED, end=120.0, self_collision="ignore")
    with pytest.raises(ConfigError, match=r"^trajectory: the planned path takes joint 'q2' beyond its upper limit "
                       r"100 deg at t = 1\.[0-9]{6} s") as e:
        simulate(cfg)
    # the quintic 0 -> 120 deg in 2 s reaches 100 deg where 120 s^3 (10 - 15 s + 6 s^2) = 100, s = t / 2
    t = float(str(e.value).split("t = ")[1].split(" s")[0])
    s = t / 2.0
    # (t printed to 1e-6 s, at about 110 deg/s there: 1e-4 deg)
    assert 120.0 * s**3 * (10 - 15 * s + 6 * s**2) == pytest.approx(100.0, abs=1e-4)


def test_report_runs_through_and_gives_the_worst_excursion(tmp_path):
    r = simulate(_config(tmp_path, LIMITED, end=120.0, self_collision="ignore", joint_limits="report"))
    summary = r.contact_and_limits
    assert summary["limits"] == {"q2": [pytest.approx(-30.0), pytest.approx(100.0)]}
    worst = summary["worst_excursion"]["q2"]
    assert worst["side"] == "upper" and worst["t_s"] == pytest.approx(2.0, abs=0.01)
    assert worst["unit"] == "deg" and worst["beyond"] == pytest.approx(20.0, abs=1e-6)  # 120 deg, tracked to rounding


def test_refuse_stops_a_run_that_a_disturbance_pushes_past_the_limit(tmp_path):
    cfg = _config(tmp_path, LIMITED, end=99.0, self_collision="ignore")
    cfg.disturbance = [0.0, 10.0]  # N m on q2: the PD law's error d / (H*_22 omega_n^2), about 3 deg
    with pytest.raises(JointLimitError, match=r"^joint limit: joint 'q2' at 100\.[0-9]+ deg is beyond its upper "
                       r"limit 100 deg at t = 1\.[0-9]+ s, q = \[.* deg, 100\.[0-9]+ deg\]"):
        simulate(cfg)
    cfg.robot.joint_limits = "ignore"
    assert np.degrees(simulate(cfg).measured[:, 1].max()) > 100.0  # ignored: nothing checks


def test_limits_are_read_from_the_file_and_continuous_joints_have_none(tmp_path):
    from ffsms_drake.model.free_floating import FreeFloatingModel
    from ffsms_drake.model.joint_limits import joint_limits

    limits = joint_limits(FreeFloatingModel.from_string(LIMITED, end_effector=("link2", [0, 0, 0]), mode="planar"))
    assert limits.names == ("q1", "q2") and np.isinf(limits.lower[0]) and np.isinf(limits.upper[0])
    assert np.degrees([limits.lower[1], limits.upper[1]]) == pytest.approx([-30.0, 100.0])


def test_the_joint_path_check_finds_the_collision_where_the_run_stops(tmp_path):
    from ffsms_drake.scenarios.robot import check_robot_scenario
    from ffsms_drake.scenarios.scenario import ScenarioConfig

    cfg = _config(tmp_path)
    with pytest.raises(SelfCollisionError) as run:
        simulate(cfg)
    scenario = ScenarioConfig(name="fold", base=cfg, controllers={"pd": cfg.controller})
    with pytest.raises(ConfigError, match=r"^trajectory: the planned path brings bodies 'base' and 'link2' to signed "
                       r"distance -[0-9.e-]+ m < margin 0 m at t = 1\.[0-9]+ s") as check:
        check_robot_scenario(scenario)
    t_run, t_check = (float(str(e.value).split("t = ")[1].split(" s")[0]) for e in (run, check))
    assert t_run - 1.0 / 128 <= t_check <= t_run  # the check samples every 1/256 s, the run steps every 1/128 s
    cfg.robot.self_collision = "ignore"
    assert check_robot_scenario(scenario) is None


@pytest.mark.parametrize("text, robot, fragment", [
    (FOLD, "", r"self-collision: bodies 'base' and 'link2' .* at t = 1\.[0-9]+ s, q = \["),
    (LIMITED, ", self_collision: ignore", r"joint limit: joint 'q2' at 100\.[0-9]+ deg is beyond its upper limit 100 deg "
     r"at t = [0-9.]+ s"),
])
def test_a_cartesian_path_into_the_base_is_refused_by_the_path_check(tmp_path, text, robot, fragment):
    """A 3-joint version of the robot driven, in Cartesian space, to the system CM (inside the base,
    q2 passing 180 deg): the perfect-tracking path check stops on the collision, or on q2's limit,
    before anything is written."""
    from ffsms_drake.scenarios.robot import check_robot_scenario
    from ffsms_drake.scenarios.scenario import load_scenario

    link3 = ('<link name="link3"><inertial><origin xyz="0.15 0 0"/><mass value="3"/><inertia ixx="0.01" iyy="0.03" '
             'izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="q3" type="continuous"><parent '
             'link="link2"/><child link="link3"/><origin xyz="1.0 0 0"/><axis xyz="0 0 1"/></joint></robot>')
    (tmp_path / "fold3.urdf").write_text(text.replace("</robot>", link3))
    (tmp_path / "cart.yaml").write_text(
        "name: cart\nbase:\n  robot: {file: fold3.urdf, mode: planar, end_effector: {link: link3, offset: [0.3, 0, 0]}"
        f"{robot}}}\n"
        "  trajectory: {space: cartesian, q0: [0, 90, 0], end: [0.0, 0.0, 120.0], t_f: 2.0}\n  t_final: 2.0\n"
        "controllers:\n  pd: {kind: pd}\n")
    with pytest.raises(ConfigError, match=r"^trajectory: the planned path, tracked perfectly, ends in a " + fragment):
        check_robot_scenario(load_scenario(tmp_path / "cart.yaml"))


def test_a_start_in_collision_stops_at_t_0_before_any_step(tmp_path):
    cfg = _config(tmp_path)
    with pytest.raises(SelfCollisionError, match=r"signed distance -0\.0660254 m < margin 0 m at t = 0\.000000 s, "
                       r"q = \[0 deg, 150 deg\]"):
        # q2 = 150 deg puts the sphere 0.066 m deep in the box: (0.8 + 0.8 + cos 150, sin 150) = (0.734, 0.5)
        simulate(cfg, initial_state=(np.radians([0.0, 150.0]), np.zeros(2), 0.0))
