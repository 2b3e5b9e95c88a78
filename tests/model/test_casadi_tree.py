"""The CasADi expression graph of a robot file against the same file's MultibodyPlant model:
H*, b*, the end-effector pose and twist at random states, and derivatives against AutoDiffXd."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from ffsms_drake.model.arm_model import ModelError
from ffsms_drake.model.casadi_tree import tree_base_velocity, tree_functions
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.free_floating_autodiff import Dual, FreeFloatingAutoDiff
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"
STATES = 20
TOL = 1e-12  # relative, to the largest entry of the plant's value


# a branching spatial tree with a prismatic joint, tilted joint frames, offset CMs, products of
# inertia and a fixed joint before an offset end-effector point: what the shipped robots do not have
_BRANCHED = """<?xml version="1.0"?>
<robot name="branched">
  <link name="base"><inertial><origin xyz="0.05 -0.02 0.01"/><mass value="40"/>
    <inertia ixx="4" ixy="0.2" ixz="-0.1" iyy="3.5" iyz="0.15" izz="5"/></inertial></link>
  <link name="a"><inertial><origin xyz="0.2 0.01 -0.03" rpy="0.1 0.2 0.3"/><mass value="5"/>
    <inertia ixx="0.1" ixy="0.01" ixz="0" iyy="0.3" iyz="-0.02" izz="0.25"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.1 0 0.02"/><mass value="3"/>
    <inertia ixx="0.05" ixy="0" ixz="0.005" iyy="0.08" iyz="0" izz="0.07"/></inertial></link>
  <link name="tip"><inertial><origin xyz="0 0.02 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="side"><inertial><origin xyz="0 0.3 0"/><mass value="4"/>
    <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.2"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.5 0.1 0.2" rpy="0.3 -0.2 0.4"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.4 0 0" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="b"/><child link="tip"/>
    <origin xyz="0.2 0.05 0" rpy="0.2 0 -0.3"/></joint>
  <joint name="j3" type="continuous"><parent link="base"/><child link="side"/>
    <origin xyz="-0.3 0.4 0" rpy="-0.4 0 0"/><axis xyz="1 0 0"/></joint>
</robot>
"""


def _load(name):
    if name == "branched":
        return FreeFloatingModel.from_string(_BRANCHED, end_effector=("tip", [0.1, 0.0, 0.05]), mode="spatial")
    if name == "thesis":
        return FreeFloatingModel.from_string(ffsms_urdf(FFSMSParameters.nominal()), mode="planar")
    return FreeFloatingModel.from_file(ROBOTS / f"{name}.urdf", mode="planar" if name == "planar4" else "spatial")


@pytest.fixture(scope="module", params=["planar4", "spatial7", "thesis", "branched"])
def model(request):
    return _load(request.param)


@pytest.fixture(scope="module")
def functions(model):
    return tree_functions(model)


def _rel(a, ref):
    a, ref = np.asarray(a, float).reshape(np.shape(ref)), np.asarray(ref, float)
    return np.abs(a - ref).max() / np.abs(ref).max()


def _attitude(model, rng):
    """(the model's base pose argument, the Function's base attitude entries)."""
    if model.mode == "planar":
        th = float(rng.uniform(-np.pi, np.pi))
        return th, th
    R = RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)))
    return R, R.ToQuaternion().wxyz()


def _output_reference(model, q, qd, att, momentum=None):
    """The plant's (x, x') as the Function defines them, and the base argument it takes."""
    vb = model.base_velocity(q, qd, momentum, att)
    _, _, X_WE, V_WE = model.frame_states(q, qd, att, vb)
    if model.mode == "planar":
        x = model.end_effector_pose(q, att)
        return x, np.array([V_WE[3], V_WE[4], V_WE[2]]), np.array([att, vb[2]])
    X = model.end_effector_pose(q, att)  # the CM at the origin
    x = np.concatenate([X.translation(), X.rotation().matrix().ravel(order="F")])
    return x, np.concatenate([V_WE[3:], V_WE[:3]]), att.ToQuaternion().wxyz()


def test_dynamics_match_the_plant(model, functions, rng):
    assert functions.n == model.n
    for _ in range(STATES):
        q, qd = rng.uniform(-np.pi, np.pi, model.n), rng.normal(size=model.n)
        H, b = model.arm_dynamics(q, qd)
        Hc, bc = functions.dynamics(q, qd)
        assert _rel(Hc, H) < TOL  # Eq. (2-57)
        assert _rel(bc, b) < TOL  # Eq. (2-56)


def test_output_matches_the_plant(model, functions, rng):
    for _ in range(STATES):
        q, qd = rng.uniform(-np.pi, np.pi, model.n), rng.normal(size=model.n)
        att, _ = _attitude(model, rng)
        x_ref, xd_ref, base = _output_reference(model, q, qd, att)
        x, xd = functions.output(q, qd, base)
        assert _rel(x, x_ref) < TOL
        assert _rel(xd, xd_ref) < TOL


@pytest.mark.parametrize("name, momentum", [("planar4", (0.3, -0.2, 0.5)),
                                            ("spatial7", [0.2, -0.1, 0.3, 0.5, -0.4, 0.2])])
def test_a_nonzero_momentum_matches_the_plant(name, momentum, rng):
    model = _load(name)
    fn = tree_functions(model, momentum=momentum)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, model.n), rng.normal(size=model.n)
        H, b = model.arm_dynamics(q, qd, momentum)
        Hc, bc = fn.dynamics(q, qd)
        assert _rel(Hc, H) < TOL and _rel(bc, b) < TOL
        att, _ = _attitude(model, rng)
        x_ref, xd_ref, base = _output_reference(model, q, qd, att, momentum)
        x, xd = fn.output(q, qd, base)
        assert _rel(x, x_ref) < TOL and _rel(xd, xd_ref) < TOL


@pytest.mark.parametrize("name, momentum", [("planar4", None), ("planar4", (0.3, -0.2, 0.5)),
                                            ("spatial7", None), ("spatial7", [0.2, -0.1, 0.3, 0.5, -0.4, 0.2]),
                                            ("branched", None)])
def test_base_velocity_matches_the_plant(name, momentum, rng):
    model = _load(name)
    fn = tree_base_velocity(model, momentum=momentum)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, model.n), rng.normal(size=model.n)
        att, a = _attitude(model, rng)
        assert _rel(fn(q, qd, a), model.base_velocity(q, qd, momentum, att)) < TOL  # Eq. (2-28)


def test_the_quaternion_is_normalized_inside(rng):
    model = _load("spatial7")
    fn = tree_functions(model)
    q, qd = rng.normal(size=model.n), rng.normal(size=model.n)
    quat = RotationMatrix(RollPitchYaw([0.3, -0.5, 1.1])).ToQuaternion().wxyz()
    x, xd = fn.output(q, qd, quat)
    x2, xd2 = fn.output(q, qd, 2.5 * quat)
    assert _rel(x2, np.array(x)) < 1e-15 and _rel(xd2, np.array(xd)) < 1e-15


def test_planar_output_turns_at_the_given_base_rate(rng):
    model = _load("planar4")
    fn = tree_functions(model)
    q, qd = rng.normal(size=model.n), rng.normal(size=model.n)
    _, xd = fn.output(q, qd, [0.4, 0.9])
    # theta_E' = theta0' + sum s_i q_i' (every axis along +-z)
    assert abs(float(xd[2]) - (0.9 + model._axis_signs @ qd)) < 1e-14


def test_dynamics_gradient_matches_autodiff(model, functions, rng):
    """d q''_0 / d(q, q') of q'' = H*^-1 (tau - b*): the graph's against the AutoDiffXd plant's."""
    n = model.n
    q, qd, tau = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    ad = FreeFloatingAutoDiff(model, with_attitude=False)
    ref = ad.rates(Dual.seed(np.concatenate([q, qd])), Dual.constant(tau, 2 * n)).g[n]
    x = ca.SX.sym("x", 2 * n)
    H, b = functions.dynamics(x[:n], x[n:])
    qdd0 = ca.solve(H, ca.DM(tau) - b)[0]
    grad = np.array(ca.Function("g", [x], [ca.gradient(qdd0, x)])(np.concatenate([q, qd]))).ravel()
    assert _rel(grad, ref) < 1e-9


def test_output_gradient_matches_autodiff(model, functions, rng):
    """d x_E / d(q, q') (planar) and d v_E,x / d(q, q') (spatial) against the AutoDiffXd plant's."""
    n = model.n
    q, qd = rng.normal(size=n), rng.normal(size=n)
    att, base = _attitude(model, rng)
    ad = FreeFloatingAutoDiff(model, with_attitude=True)
    na = ad.n_att
    seed = Dual(np.concatenate([np.atleast_1d(base), q, qd]), np.eye(na + 2 * n)[:, na:])
    p, _, _, v = ad.end_effector(seed)
    x = ca.SX.sym("x", 2 * n)
    if model.mode == "planar":  # x_E depends on the base angle alone, not its rate
        ref, entry = p.g[0], functions.output(x[:n], x[n:], ca.vertcat(base, 0.0))[0][0]
    else:
        ref, entry = v.g[0], functions.output(x[:n], x[n:], ca.DM(base))[1][0]
    grad = np.array(ca.Function("g", [x], [ca.gradient(entry, x)])(np.concatenate([q, qd]))).ravel()
    assert _rel(grad, ref) < 1e-9


def test_a_bad_momentum_is_refused_by_name():
    with pytest.raises(ModelError, match="momentum"):
        tree_functions(_load("spatial7"), momentum=[1.0, 2.0])


def test_the_models_inertia_factors_are_used(rng):
    """The graph reads the model's own context: scaled link inertias (Eq. (5-15)) change H*, b* as
    the plant's do, and a fresh graph after a reset gives the file's values again."""
    model = _load("spatial7")
    q, qd = rng.normal(size=model.n), rng.normal(size=model.n)
    nominal = np.array(tree_functions(model).dynamics(q, qd)[0])
    model.set_inertia_factors({"base": 1.3, "link3": 0.7})
    try:
        H, b = model.arm_dynamics(q, qd)
        Hc, bc = tree_functions(model).dynamics(q, qd)
        assert _rel(Hc, H) < TOL and _rel(bc, b) < TOL
        assert _rel(Hc, nominal) > 1e-3  # the factors did change H*
    finally:
        model.set_inertia_factors(None)
    assert _rel(tree_functions(model).dynamics(q, qd)[0], nominal) < 1e-15


@pytest.mark.parametrize("name", ["planar4", "spatial7", "branched"])
def test_factors_as_inputs_match_the_plant_with_those_factors(name, rng):
    """``factors``: the file's inertias times symbolic factors (a sweep's controller model, one graph
    for every sample) against the MultibodyPlant with the same factors applied (Eq. (5-15)): H*,
    b* and the output at random factors and states; a link left out keeps the file's inertia."""
    model = _load(name)
    names = model.body_names
    f = tree_functions(model, factors=names[:-1])  # the last link keeps the file's inertia
    for _ in range(5):
        factors = dict(zip(names[:-1], rng.uniform(0.5, 1.5, len(names) - 1)))
        model.set_inertia_factors(factors)
        fv = [factors[x] for x in names[:-1]]
        for _ in range(4):
            q, qd = rng.uniform(-np.pi, np.pi, model.n), rng.normal(size=model.n)
            H, b = model.arm_dynamics(q, qd)
            Hc, bc = f.dynamics(q, qd, fv)
            assert _rel(Hc, H) < TOL and _rel(bc, b) < TOL
            att, _ = _attitude(model, rng)
            x_ref, xd_ref, base = _output_reference(model, q, qd, att)
            x, xd = f.output(q, qd, base, fv)
            assert _rel(x, x_ref) < TOL and _rel(xd, xd_ref) < TOL
        model.set_inertia_factors(None)
        assert _rel(f.dynamics(q, qd, fv)[0], model.arm_dynamics(q, qd)[0]) > 1e-6  # the factors matter
