"""The NMPC's prediction model of a file robot: the spatial attitude error is the general law's
rotation error on SO(3) (not an Euler-angle difference), with exact gradients; and one OCP solve
on the spatial arm is feasible and tracks."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.control.task_space import exp_rotation
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.signals import MeasuredLayout
from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
from ffsms_drake.mpc.nmpc_model import FreeFloatingPrediction

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"


@pytest.fixture(scope="module")
def spatial7():
    return FreeFloatingModel.from_file(ROBOTS / "spatial7.urdf", mode="spatial")


def _measured(model, q, qd, R_base):
    """The spatial measured vector of the end-effector at (q, q') at zero momentum (what the plant outputs)."""
    L = MeasuredLayout(model.n, "spatial")
    y = np.zeros(L.size)
    y[L.q], y[L.qdot] = q, qd
    X = model.end_effector_pose(q, R_base)
    y[L.ee_position], y[L.ee_quaternion] = X.translation(), X.rotation().ToQuaternion().wxyz()
    y[L.ee_twist] = model.J_star(q, RigidTransform(R_base, np.zeros(3))) @ qd
    y[L.base_quaternion] = R_base.ToQuaternion().wxyz()
    return y


def test_the_attitude_error_is_the_laws_rotation_error(spatial7, rng):
    q, qd = np.radians([0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0]) + 0.1 * rng.normal(size=7), rng.normal(size=7)
    R_base = RotationMatrix(RollPitchYaw([0.2, -0.3, 0.5]))
    R_ref = RotationMatrix(RollPitchYaw([0.4, 0.1, -0.2])).matrix()
    pred = FreeFloatingPrediction(spatial7, "cartesian", 1 / 64, R_ref=R_ref)
    y = _measured(spatial7, q, qd, R_base)
    x = pred.state_from_measured(y)
    ref = np.concatenate([[1.5, 0.3, 1.1], [0.6, -0.5, 0.9], rng.normal(size=3), rng.normal(size=3)])
    e, E = pred.cartesian_error(x, ref, True)
    law = FreeFloatingLaw(spatial7, "cartesian", 1.0, 1.0, R_ref=R_ref)
    e_law = law.error(np.concatenate([ref, np.zeros(6)]), y)
    assert np.abs(e - e_law).max() < 1e-9
    assert np.linalg.norm(e[3:6]) > 0.5  # a large rotation, where a chart's difference would differ
    R_d = exp_rotation(ref[3:6]) @ R_ref
    R = spatial7.end_effector_pose(q, R_base).rotation()
    euler = RollPitchYaw(RotationMatrix(R_d)).vector() - RollPitchYaw(R).vector()
    assert np.abs(e[3:6] - euler).max() > 1e-2
    h = 1e-6
    fd = np.column_stack([(pred.cartesian_error(x + h * d, ref, False)[0] - pred.cartesian_error(x - h * d, ref, False)[0])
                          / (2 * h) for d in np.eye(x.size)])
    assert np.abs(E - fd).max() < 1e-6


def test_one_spatial_cartesian_solve_holds_a_pose(spatial7):
    q0 = np.radians([0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0])
    X0 = spatial7.end_effector_pose(q0)
    settings = NMPCSettings(axes=6, joints=7)
    ocp = NonlinearMPC(spatial7, "cartesian", settings, R_ref=X0.rotation().matrix())
    x0 = np.concatenate([[1.0, 0, 0, 0], q0, np.zeros(7)])
    y_ref = np.tile(np.concatenate([X0.translation(), np.zeros(9)]), (ocp.N + 1, 1))
    y_ref[:, 0] += 1e-4  # a step of 0.1 mm in x
    sol = ocp.solve(x0, y_ref, np.zeros(7))
    assert sol.success and sol.max_defect < 1e-8
    assert sol.u.shape == (ocp.N, 7) and sol.x.shape == (ocp.N + 1, 18)
    e, _ = ocp.prediction.cartesian_error(sol.x[-1], y_ref[-1], False)
    assert np.abs(e[:6]).max() < 1e-5 < np.abs(y_ref[0, 0] - X0.translation()[0])  # most of the step is made
    assert abs(np.linalg.norm(sol.x[-1, :4]) - 1.0) < 1e-12  # the base quaternion stays unit


def test_settings_lengths_are_the_problems(spatial7):
    with pytest.raises(ValueError, match="q_position"):
        NonlinearMPC(spatial7, "cartesian", NMPCSettings())  # 3 axes given, 6 tracked
    with pytest.raises(ValueError, match="zero momentum"):
        NonlinearMPC(spatial7, "joint", NMPCSettings(axes=7, joints=7), h_cm=1.0)
