"""The CasADi NMPC on robots from files (ffsms_drake.mpc.nmpc_casadi on model.casadi_tree) against
the Drake file-robot OCP (ffsms_drake.mpc.nmpc): the same problem, the same first torque, planar
and spatial, joint and Cartesian space (the spatial attitude error on SO(3))."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
from ffsms_drake.mpc.nmpc_casadi import CasadiNMPC, nonlinear_mpc
from ffsms_drake.mpc.nmpc_casadi_model import rotation_vector

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"
Q0 = {"planar4": np.radians([20.0, 30.0, 40.0, 50.0]), "spatial7": np.radians([0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0])}


def _model(name):
    return FreeFloatingModel.from_file(ROBOTS / f"{name}.urdf", mode="planar" if name == "planar4" else "spatial")


def _problem(name, space):
    """(model, x0, y_ref, R_ref): the arm at rest at Q0, the reference moving away from it."""
    model, q0 = _model(name), Q0[name]
    n = q0.size
    steps = np.arange(5)[:, None]
    if space == "joint":
        x0 = np.concatenate([q0, np.zeros(n)])
        return model, x0, np.hstack([q0 + 1e-3 * steps, np.full((5, n), 0.064)]), None
    if name == "planar4":
        x0 = np.concatenate([[0.1], q0, np.zeros(n)])
        y0, _ = NonlinearMPC(model, "cartesian", NMPCSettings(axes=3, joints=n)).prediction.cartesian_error(
            x0, np.zeros(6), False)
        return model, x0, y0 + 1e-4 * steps * np.array([1.0, 0, 0, 0, 0, 0]), None
    X0 = model.end_effector_pose(q0)
    x0 = np.concatenate([[1.0, 0, 0, 0], q0, np.zeros(n)])
    y = np.tile(np.concatenate([X0.translation(), np.zeros(9)]), (5, 1))
    y[1:, 0] += 1e-4  # 0.1 mm in x
    y[1:, 4] += 1e-4  # 0.1 mrad about y
    return model, x0, y, X0.rotation().matrix()


@pytest.mark.parametrize("name, space", [("planar4", "joint"), ("planar4", "cartesian"),
                                         ("spatial7", "joint"), ("spatial7", "cartesian")])
def test_casadi_and_drake_file_robot_ocps_give_the_same_first_torque(name, space):
    model, x0, y_ref, R_ref = _problem(name, space)
    n = model.n
    m = n if space == "joint" else (3 if name == "planar4" else 6)
    kw = dict(axes=m, joints=n, tolerance=1e-10)
    drake = NonlinearMPC(model, space, NMPCSettings(**kw), R_ref=R_ref)
    fast = nonlinear_mpc(model, space, NMPCSettings(backend="casadi", **kw), R_ref=R_ref)
    assert type(fast) is CasadiNMPC and fast.n_x == drake.n_x
    a = drake.solve(x0, y_ref, np.zeros(n))
    b = fast.solve(x0, y_ref, np.zeros(n))
    assert a.success and b.success, (a.status, b.status)
    assert np.abs(a.u[0]).max() > 1.0  # torques of N m: the bound below is tight
    assert np.abs(b.u[0] - a.u[0]).max() < 1e-6, (a.u[0], b.u[0])
    assert b.max_defect < 1e-8
    assert b.cost == pytest.approx(a.cost, rel=1e-7)
    if model.mode == "spatial" and space == "cartesian":
        assert np.abs(np.linalg.norm(b.x[:, :4], axis=1) - 1.0).max() < 1e-12  # the quaternion stays unit


def test_the_graphs_rotation_vector_is_the_drake_paths():
    import casadi
    from ffsms_drake.mpc.nmpc_model import _exp_rotation

    M = casadi.SX.sym("M", 3, 3)
    f = casadi.Function("log", [M], [rotation_vector(M)])
    for r in ([0.3, -1.2, 0.5], [1e-8, 0.0, -2e-8], [0.0, 0.0, 0.0], [2.0, 1.0, -1.5]):
        assert np.abs(np.asarray(f(_exp_rotation(r))).ravel() - r).max() < 1e-12
    J = casadi.Function("dlog", [M], [casadi.jacobian(rotation_vector(M), M)])
    assert np.all(np.isfinite(np.asarray(J(np.eye(3)))))  # the derivative at the identity is finite
