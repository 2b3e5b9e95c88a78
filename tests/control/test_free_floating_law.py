"""FreeFloatingLaw: the thesis's joint and Cartesian laws on the thesis arm as a URDF, exact
task tracking of the Cartesian law through the full plant's forward dynamics (planar4 redundant,
spatial7 redundant in 6 axes), and the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.free_floating_law import FreeFloatingLaw, task_size
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.control.task_space import RedundancyRule
from ffsms_drake.model.free_floating import END_EFFECTOR_FRAME, FreeFloatingModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.model.signals import MEASURED_NAMES, MeasuredLayout, measured_from_state
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant

ROBOTS = Path(__file__).parents[2] / "scenarios" / "robots"
EE = ("end_effector", [0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def thesis():
    p = FFSMSParameters.nominal()
    text = ffsms_urdf(p)
    model = FreeFloatingModel.from_string(text, end_effector=EE, mode="planar")
    plant = FreeFloatingPlant(text, end_effector=EE, mode="planar")
    return p, model, plant, plant.CreateDefaultContext(), reduced_model(p)


def _thesis_states(rng, thesis, count):
    """(q, q', theta0, the 14 thesis signals from the closed forms, the plant's measured vector)
    away from singularities."""
    p, model, plant, ctx, _ = thesis
    out = []
    while len(out) < count:
        q, qdot, theta0 = rng.uniform(-2.5, 2.5, 3), rng.normal(size=3), rng.uniform(-3, 3)
        if model.singularity_measure(q) < 0.2:
            continue
        y14 = measured_from_state(p, theta0, q, qdot)
        plant.set_initial_state(ctx, q, qdot, theta0)
        y = plant.GetOutputPort("measured").Eval(ctx).copy()
        out.append((q, qdot, theta0, y14, y))
    return out


def test_layouts_and_sizes():
    assert MeasuredLayout(3, "planar").size == 14 and MeasuredLayout(7, "spatial").size == 40
    assert MeasuredLayout(3, "planar").names == MEASURED_NAMES  # the thesis's 14, in its order
    assert MeasuredLayout(4, "planar").names[8:] == ("theta0", "theta0dot", "x_E", "y_E", "theta_E",
                                                    "x_Edot", "y_Edot", "theta_Edot")
    assert task_size("joint", "spatial", 7) == 7 and task_size("cartesian", "planar", 4) == 3
    assert task_size("cartesian", "spatial", 7) == 6
    with pytest.raises(ValueError, match="space must be one of"):
        task_size("task", "planar", 3)
    with pytest.raises(ValueError, match="mode must be"):
        MeasuredLayout(3, "flat")


def test_plants_agree_on_the_thesis_state(rng, thesis):
    """Precondition of the comparison: both plants describe the same physical state (x_E, y_E
    from the system CM in both)."""
    for *_, y14, y in _thesis_states(rng, thesis, 10):
        assert np.abs(y - y14).max() <= 1e-13


@pytest.mark.parametrize("space", ["joint", "cartesian"])
@pytest.mark.parametrize("kind", ["pd", "pid", "pd+mpc"])
def test_thesis_law_on_the_thesis_arm(rng, thesis, space, kind):
    _, model, _, _, rm = thesis
    gains = ControlGains.pid() if kind == "pid" else ControlGains.pd()
    law = FreeFloatingLaw(model, space, gains.kp, gains.kd, gains.ki)
    assert law.m == 3 and law.has_integral == (kind == "pid")
    worst = 0.0
    for *_, y14, y in _thesis_states(rng, thesis, 12):
        desired = rng.normal(size=9)
        integral = rng.normal(size=3) if kind == "pid" else None
        u_mpc = rng.normal(size=3) if kind == "pd+mpc" else None
        ref = np.array(model_based_torque(rm, gains, space, desired, y14, integral, u_mpc))
        got = law.torque(desired, y, integral, u_mpc)
        worst = max(worst, np.abs(got - ref).max() / np.abs(ref).max())
        # the error the law tracks is the thesis's [x_d - x, x_d' - x']
        pos, vel = (slice(0, 3), slice(3, 6)) if space == "joint" else (slice(8, 11), slice(11, 14))
        assert np.allclose(law.error(desired, y),
                           np.concatenate([desired[:3] - y14[pos], desired[3:6] - y14[vel]]),
                           rtol=0, atol=1e-13)
    assert worst <= 1e-10


def _ee_acceleration(sysd, ctx, tau, mode):
    """The end-effector acceleration [a; alpha] (planar (a_x, a_y, alpha_z)) of the full
    plant under tau: M v' = B tau - C v from the diagram's time derivatives, then J v' + J' v."""
    plant, pc = sysd.plant, sysd.plant_context(ctx)
    sysd.get_input_port(0).FixValue(ctx, tau)
    vdot = sysd.EvalTimeDerivatives(ctx).CopyToVector()[-plant.num_velocities():]
    frame, W = plant.GetFrameByName(END_EFFECTOR_FRAME), plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(pc, JacobianWrtVariable.kV, frame, np.zeros(3), W, W)
    A = J @ vdot + plant.CalcBiasSpatialAcceleration(
        pc, JacobianWrtVariable.kV, frame, np.zeros(3), W, W).get_coeffs()  # [alpha; a]
    return A[[3, 4, 2]] if mode == "planar" else np.concatenate([A[3:], A[:3]])


def _rotation(wxyz):
    return RotationMatrix(Quaternion(np.asarray(wxyz) / np.linalg.norm(wxyz))).matrix()


@pytest.fixture(scope="module", params=[("planar4", "planar"), ("spatial7", "spatial")],
                ids=["planar4", "spatial7"])
def robot(request):
    name, mode = request.param
    f = ROBOTS / f"{name}.urdf"
    model = FreeFloatingModel.from_file(f, end_effector=EE, mode=mode)  # the law's own model
    sysd = FreeFloatingPlant(f, end_effector=EE, mode=mode)
    return model, sysd, sysd.CreateDefaultContext(), mode


@pytest.mark.parametrize("with_momentum", [False, True], ids=["zero-momentum", "momentum"])
def test_cartesian_law_tracks_the_task_acceleration(rng, robot, with_momentum):
    """At zero tracking error the full plant's end-effector acceleration is x_d'' (the posture
    term of a redundant arm, here far from its reference, does not disturb it); with an error it
    is x_d'' + K_D e' + K_P e. Forward dynamics of the full multibody plant, not the model's
    reduced terms; with the system's momentum non-zero as well."""
    model, sysd, ctx, mode = robot
    n, m = model.n, 3 if mode == "planar" else 6
    assert n > m  # both arms are redundant for their task
    kp, kd = rng.uniform(20, 60, m), rng.uniform(5, 15, m)
    worst, done = 0.0, 0
    while done < 4:
        q, qdot = rng.uniform(-1.5, 1.5, n), 0.5 * rng.normal(size=n)
        if model.singularity_measure(q) < 1e-2:
            continue
        done += 1
        if mode == "planar":
            attitude, L = rng.uniform(-3, 3), rng.normal(size=3)
        else:
            attitude, L = RotationMatrix(RollPitchYaw(rng.uniform(-3, 3, 3))), rng.normal(size=6)
        L = L if with_momentum else None
        sysd.set_initial_state(ctx, q, qdot, attitude, momentum=L)
        y = sysd.GetOutputPort("measured").Eval(ctx).copy()
        lay = MeasuredLayout(n, mode)
        a_d = rng.normal(size=m)
        if mode == "planar":
            x, xdot, R_ref = y[lay.ee_pose], y[lay.ee_rate], None
            desired = np.concatenate([x, xdot, a_d])
        else:
            tw = y[lay.ee_twist]
            x, xdot, R_ref = y[lay.ee_position], np.concatenate([tw[3:], tw[:3]]), _rotation(y[lay.ee_quaternion])
            desired = np.concatenate([x, np.zeros(3), xdot, a_d])
        law = FreeFloatingLaw(model, "cartesian", kp, kd, momentum=L, R_ref=R_ref,
                              q_ref=rng.uniform(-2, 2, n), kp_null=30.0, kd_null=9.0)
        assert np.abs(law.error(desired, y)).max() <= 1e-12
        tau = law.torque(desired, y)
        acc = _ee_acceleration(sysd, ctx, tau, mode)
        worst = max(worst, np.abs(acc - a_d).max())
        # the posture term is active (it changes the torque), yet the task is unchanged
        no_posture = FreeFloatingLaw(model, "cartesian", kp, kd, momentum=L, R_ref=R_ref)
        assert np.abs(no_posture.torque(desired, y) - tau).max() > 1e-2
        # with a tracking error: a random offset of the desired pose and rates
        dx, dv = 0.1 * rng.normal(size=m), 0.1 * rng.normal(size=m)
        desired2 = desired.copy()
        desired2[:m] += dx
        desired2[m:2 * m] += dv
        # the error is the offset: planar directly; spatial also for the attitude, since
        # R = R_ref and R_d = exp(r_d) R_ref, so log(R_d R^T) = r_d for |r_d| < pi
        e = dx
        a_cmd = a_d + kd * dv + kp * e
        acc = _ee_acceleration(sysd, ctx, law.torque(desired2, y), mode)
        worst = max(worst, np.abs(acc - a_cmd).max() / max(1.0, np.abs(a_cmd).max()))
    assert worst <= 1e-9


_TWO_JOINTS = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"><inertial><mass value="100"/><inertia ixx="10" iyy="10" izz="10" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="5"/><inertia ixx="0.1" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="5"/><inertia ixx="0.1" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="end_effector"/>
  <joint name="q1" type="continuous"><parent link="base"/><child link="l1"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="q2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="ee" type="fixed"><parent link="l2"/><child link="end_effector"/><origin xyz="1 0 0"/></joint>
</robot>
"""


def test_refusals(thesis):
    _, model, *_ = thesis
    pd = ControlGains.pd()
    with pytest.raises(TypeError, match="must be an ArmModel"):
        FreeFloatingLaw(reduced_model(FFSMSParameters.nominal()), "joint", pd.kp, pd.kd)
    with pytest.raises(ValueError):  # 2 gains for 3 axes
        FreeFloatingLaw(model, "joint", (1.0, 2.0), pd.kd)
    with pytest.raises(ValueError):
        FreeFloatingLaw(model, "cartesian", pd.kp, (1.0, 2.0, 3.0, 4.0))
    with pytest.raises(ValueError, match="kd must be 3 finite numbers >= 0"):
        FreeFloatingLaw(model, "joint", pd.kp, (1.0, -2.0, 3.0))
    with pytest.raises(ValueError, match="ki must be 3"):
        FreeFloatingLaw(model, "joint", pd.kp, pd.kd, (1.0, float("nan"), 1.0))
    with pytest.raises(ValueError, match="q_ref must have 3 entries"):
        FreeFloatingLaw(model, "joint", pd.kp, pd.kd, q_ref=np.zeros(4))
    with pytest.raises(ValueError, match="space must be one of"):
        FreeFloatingLaw(model, "task", pd.kp, pd.kd)
    two = FreeFloatingModel.from_string(_TWO_JOINTS, end_effector=EE, mode="planar")
    assert two.n == 2
    FreeFloatingLaw(two, "joint", 1.0, 1.0)  # joint space is fine
    with pytest.raises(ValueError, match="2 joints cannot track the 3 Cartesian axes of planar mode"):
        FreeFloatingLaw(two, "cartesian", 1.0, 1.0)


def test_redundancy_gains_resolution(thesis):
    _, model, *_ = thesis
    law = FreeFloatingLaw(model, "joint", 1.0, 1.0, redundancy=RedundancyRule(kp_null=4.0),
                          kp_null=1.0, kd_null=2.0)
    assert law.kp_null == 4.0 and law.kd_null == 2.0



@pytest.mark.parametrize("kind", ["pd", "pid", "pd_mpc"])
def test_a_compiled_joint_torque_is_the_laws_to_rounding(kind, tmp_path):
    """compile_joint_torque: Eq. (4-3) as compiled C, with the model's inertias and the law's
    momentum, equal to the numpy and MultibodyPlant torque to rounding; a Cartesian law keeps its own."""
    model = FreeFloatingModel.from_file(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")
    model.set_inertia_factors({model.body_names[2]: 1.2})
    ki = 2.0 if kind == "pid" else 0.0
    law = FreeFloatingLaw(model, "joint", [4.0, 5.0, 6.0, 7.0], 3.0, ki, momentum=(0.1, 0.0, 0.5))
    rng = np.random.default_rng(5)
    cases = []
    for _ in range(4):
        y = np.zeros(law.layout.size)
        y[law.layout.q], y[law.layout.qdot] = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
        z = rng.uniform(-1, 1, 4) if kind == "pid" else None
        u = rng.uniform(-1, 1, 4) if kind == "pd_mpc" else None
        cases.append((rng.uniform(-1, 1, 12), y, z, u))
    ref = [law.torque(*c) for c in cases]
    assert law.compile_joint_torque(cache_dir=tmp_path)
    for c, tau_ref in zip(cases, ref):
        tau = law.torque(*c)
        assert np.abs(tau - tau_ref).max() <= 1e-13 * np.abs(tau_ref).max() and not np.array_equal(tau, tau_ref)
    assert not FreeFloatingLaw(model, "cartesian", 4.0, 3.0).compile_joint_torque(cache_dir=tmp_path)


def test_a_compiled_joint_torque_takes_the_models_factors_as_inputs(tmp_path):
    """compile_joint_torque(factors=True): the file's inertias times the factors given at each call
    (a sweep's --perturb model sample, one library for all), the torque of the model with those
    factors applied to rounding; without them, the model's own at compile time. A law that holds its
    model's inertias refuses factors, and inertias that are no factors of the file's compile none."""
    model = FreeFloatingModel.from_file(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")
    names = model.body_names
    model.set_inertia_factors({names[1]: 0.9})
    law = FreeFloatingLaw(model, "joint", [4.0, 5.0, 6.0, 7.0], 3.0, 2.0)
    rng = np.random.default_rng(7)
    y = np.zeros(law.layout.size)
    y[law.layout.q], y[law.layout.qdot] = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    d, z = rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 4)
    own = law.torque(d, y, z)
    with pytest.raises(ValueError, match="factors: this law's torque does not take"):
        law.torque(d, y, z, factors=np.ones(len(names)))
    assert law.compile_joint_torque(cache_dir=tmp_path, factors=True) and law.factor_names == names
    assert np.abs(law.torque(d, y, z) - own).max() <= 1e-13 * np.abs(own).max()
    for _ in range(3):
        f = rng.uniform(0.5, 1.5, len(names))
        model.set_inertia_factors(dict(zip(names, f)))
        ref = FreeFloatingLaw(model, "joint", [4.0, 5.0, 6.0, 7.0], 3.0, 2.0).torque(d, y, z)
        tau = law.torque(d, y, z, factors=f)
        assert np.abs(tau - ref).max() <= 1e-13 * np.abs(ref).max()
        assert np.abs(tau - own).max() > 1e-3 * np.abs(own).max()  # the factors matter
    model.set_inertial_parameters([names[0]], np.r_[50.0, np.zeros(3), 5.0, 5.0, 5.0, 0.0, 0.0, 0.0])
    assert not FreeFloatingLaw(model, "joint", 4.0, 3.0).compile_joint_torque(cache_dir=tmp_path, factors=True)
