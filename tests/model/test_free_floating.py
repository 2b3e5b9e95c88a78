"""The general free-floating model: the thesis's arm through it, a spatial arm, refused models."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from ffsms_drake.model import dynamics, kinematics
from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf
from tests.helpers import random_parameters

EE = ("end_effector", [0.0, 0.0, 0.0])
ROBOTS = Path(__file__).parents[2] / "scenarios" / "robots"


def _rel(a, b):
    return np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1e-300)


@pytest.fixture(scope="module")
def thesis_cases():
    """20 states over 5 random parameter sets: (params, model, q, q', theta0, h_CM)."""
    rng = np.random.default_rng(17)
    cases = []
    for _ in range(5):
        p = random_parameters(rng)
        m = FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=EE, mode="planar")
        for _ in range(4):
            cases.append((p, m, rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 0.5, 3),
                          rng.uniform(-np.pi, np.pi), rng.uniform(-50, 50)))
    return cases


def test_thesis_model_properties(thesis_cases):
    m = thesis_cases[0][1]
    assert (m.n, m.mode, m.joint_names, m.base_body) == (3, "planar", ("q1", "q2", "q3"), "base")
    assert m.end_effector == ("end_effector", (0.0, 0.0, 0.0))


def test_H_star_is_the_thesis_H(thesis_cases):
    worst = max(_rel(m.H_star(q, (0.3, -0.2, th)), dynamics.mass_matrix(p, q))
                for p, m, q, _, th, _ in thesis_cases)
    assert worst < 1e-12


def test_J_star_is_the_thesis_jacobian_in_both_frames(thesis_cases):
    worst_w = max(_rel(m.J_star(q, (1.0, 2.0, th)), kinematics.jacobian(p, q, th))
                  for p, m, q, _, th, _ in thesis_cases)
    worst_b = max(_rel(m.J_star(q, (0, 0, th), expressed_in="base"), kinematics.generalized_jacobian(p, q))
                  for p, m, q, _, th, _ in thesis_cases)
    assert worst_w < 1e-12 and worst_b < 1e-12


@pytest.mark.parametrize("with_h", [False, True])
def test_reduced_bias_and_base_rate_are_the_thesis_ones(thesis_cases, with_h):
    worst_b = worst_v = 0.0
    for p, m, q, qd, th, h in thesis_cases:
        h = h if with_h else 0.0
        ref = dynamics.coriolis_matrix(p, q, qd, h) @ qd + dynamics.momentum_gradient_term(p, q, h)
        worst_b = max(worst_b, _rel(m.reduced_bias(q, qd, h, (0, 0, th)), ref))
        th0d = kinematics.base_rate(p, q, qd, h)
        worst_v = max(worst_v, abs(m.base_velocity(q, qd, h, (0, 0, th))[2] - th0d) / abs(th0d))
    assert worst_b < 1e-12 and worst_v < 1e-12


def test_J_star_dot_is_the_thesis_one(thesis_cases):
    worst = 0.0
    for p, m, q, qd, th, h in thesis_cases:
        th0d = kinematics.base_rate(p, q, qd, h)
        ref = kinematics.jacobian_dot(p, q, qd, th, th0d)
        worst = max(worst, _rel(m.J_star_dot(q, qd, h, (0, 0, th)), ref))
        assert _rel(m.J_star_dot(q, qd, h, expressed_in="base"),
                    kinematics.generalized_jacobian_dot(p, q, qd)) < 1e-12
    assert worst < 1e-12


def test_singularity_measure_is_abs_det_J_star(thesis_cases):
    worst = max(_rel(m.singularity_measure(q), abs(kinematics.det_generalized_jacobian(p, q)))
                for p, m, q, *_ in thesis_cases)
    assert worst < 1e-12


def test_planar_momentum_is_carried(thesis_cases):
    """v_b gives the plant's own total momentum (P_x, P_y, h_z) about the system CM."""
    p, m, q, qd, th, h = thesis_cases[3]
    plant = m.plant
    ctx = plant.CreateDefaultContext()
    P = (1.5, -2.0, h)
    _set_state(m, ctx, q, qd, m.base_velocity(q, qd, P, (0.4, 0.1, th)), base_xyt=(0.4, 0.1, th))
    L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, plant.CalcCenterOfMassPositionInWorld(ctx))
    assert np.allclose([L.translational()[0], L.translational()[1], L.rotational()[2]], P, atol=1e-9)


# ---- a spatial example: a 7-joint arm on a 1000 kg box -------------------------------------

def _link(name, mass, size, com):
    a, b, c = size
    ixx, iyy, izz = mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _spatial_urdf():
    axes = ["0 0 1", "0 1 0", "1 0 0", "0 1 0", "0 0 1", "0 1 0", "1 0 0"]
    masses = [20, 18, 15, 12, 10, 7, 5]
    parts = ['<robot name="arm7">', _link("box", 1000.0, (2.0, 1.5, 1.8), "0.05 -0.02 0.01")]
    parent = "box"
    for i, (axis, mass) in enumerate(zip(axes, masses), start=1):
        parts.append(_link(f"l{i}", mass, (0.6, 0.15, 0.12), "0.3 0.01 -0.02"))
        kind = "continuous" if i == 4 else "revolute"
        limit = "" if kind == "continuous" else '<limit lower="-3" upper="3" effort="100" velocity="5"/>'
        origin = '0.9 0.2 0.4" rpy="0.1 -0.2 0.3' if i == 1 else "0.6 0 0"
        parts.append(f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
                     f'<origin xyz="{origin}"/><axis xyz="{axis}"/>{limit}</joint>')
        parent = f"l{i}"
    parts.append("</robot>")
    return "\n".join(parts)


@pytest.fixture(scope="module")
def spatial():
    return FreeFloatingModel.from_string(_spatial_urdf(), end_effector=("l7", [0.6, 0.0, 0.05]))


def _set_state(m, ctx, q, qd, v_b, X=None, base_xyt=None):
    """Load a state into a context of the model's plant through its public joints."""
    plant = m.plant
    for name, qi in zip(m.joint_names, q):
        plant.GetJointByName(name).set_angle(ctx, qi)
    base = plant.GetJointByName("free_floating_base")
    if X is not None:
        base.SetPose(ctx, X)
    if base_xyt is not None:
        base.set_pose(ctx, base_xyt[:2], base_xyt[2])
    v = np.zeros(plant.num_velocities())
    v[base.velocity_start():base.velocity_start() + base.num_velocities()] = v_b
    for name, u in zip(m.joint_names, qd):
        v[plant.GetJointByName(name).velocity_start()] = u
    plant.SetVelocities(ctx, v)


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        X = RigidTransform(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)), rng.normal(0, 3, 3))
        yield rng.uniform(-2.5, 2.5, 7), rng.normal(0, 1.0, 7), X


def test_spatial_model_properties(spatial):
    assert (spatial.n, spatial.mode, spatial.base_body) == (7, "spatial", "box")
    assert spatial.joint_names == tuple(f"j{i}" for i in range(1, 8))


def test_spatial_J_star_times_qdot_is_the_plant_twist(spatial):
    plant, ctx = spatial.plant, spatial.plant.CreateDefaultContext()
    ee = plant.GetFrameByName("free_floating_end_effector")
    worst = 0.0
    for q, qd, X in _random_states(20, 1):
        _set_state(spatial, ctx, q, qd, spatial.base_velocity(q, qd, base_pose=X), X)
        V = ee.CalcSpatialVelocityInWorld(ctx).get_coeffs()  # [w; v]
        worst = max(worst, _rel(spatial.J_star(q, X) @ qd, V))
    assert worst < 1e-10


def test_spatial_dynamics_match_the_full_plant(spatial):
    """Forward dynamics of the whole plant with arm torques: q'' = H*^-1 (tau - b*), and the
    end-effector acceleration J* q'' + J*' q', with momentum conserved (zero and nonzero)."""
    plant, ctx = spatial.plant, spatial.plant.CreateDefaultContext()
    ee = plant.GetFrameByName("free_floating_end_effector")
    rng = np.random.default_rng(2)
    av = [plant.GetJointByName(n).velocity_start() for n in spatial.joint_names]
    worst_q = worst_a = worst_L = 0.0
    for k, (q, qd, X) in enumerate(_random_states(10, 3)):
        momentum = None if k % 2 == 0 else rng.normal(0, 20, 6)
        tau = rng.normal(0, 30, 7)
        _set_state(spatial, ctx, q, qd, spatial.base_velocity(q, qd, momentum, X), X)
        L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, plant.CalcCenterOfMassPositionInWorld(ctx))
        worst_L = max(worst_L, np.abs(L.get_coeffs() - (0 if momentum is None else momentum)).max())
        u = np.zeros(plant.num_velocities())
        u[av] = tau
        vdot = np.linalg.solve(plant.CalcMassMatrix(ctx), u - plant.CalcBiasTerm(ctx))
        qdd = np.linalg.solve(spatial.H_star(q, X), tau - spatial.reduced_bias(q, qd, momentum, X))
        worst_q = max(worst_q, _rel(qdd, vdot[av]))
        if momentum is None:
            J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, ee, np.zeros(3),
                                                  plant.world_frame(), plant.world_frame())
            A_bias = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, ee, np.zeros(3),
                                                       plant.world_frame(), plant.world_frame())
            a_E = J @ vdot + A_bias.get_coeffs()
            mine = spatial.J_star(q, X) @ qdd + spatial.J_star_dot_times_qdot(q, qd, base_pose=X)
            worst_a = max(worst_a, _rel(mine, a_E))
    assert worst_q < 1e-10 and worst_a < 1e-10 and worst_L < 1e-9


def test_spatial_H_star_is_free_of_the_base_pose(spatial):
    q, _, X = next(_random_states(1, 4))
    H = spatial.H_star(q, X)
    assert _rel(H, spatial.H_star(q)) < 1e-12
    assert np.all(np.linalg.eigvalsh(H) > 0)


def test_spatial_singularity_measure_is_the_manipulability(spatial):
    q = next(_random_states(1, 5))[0]
    J = spatial.J_star(q)
    assert spatial.singularity_measure(q) == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)


def test_bad_arguments_are_refused(thesis_cases):
    m = thesis_cases[0][1]
    with pytest.raises(ModelError, match="q must be 3 finite numbers"):
        m.H_star([0.0, 1.0])
    with pytest.raises(ModelError, match="expressed_in must be"):
        m.J_star([0, 0, 0], expressed_in="link3")


# ---- arm_dynamics, task_terms: the thesis arm and the shipped robots ------------------------

# (model, mode): the thesis arm (nominal), the planar 4-joint arm in both modes, the 7-joint arm
MODELS = [("thesis", "planar"), ("thesis", "spatial"), ("planar4", "planar"),
          ("planar4", "spatial"), ("spatial7", "spatial")]
_MODELS: dict = {}


def _model(name, mode):
    """A shared model (tests that change its inertias build their own)."""
    if (name, mode) not in _MODELS:
        if name == "thesis":
            _MODELS[name, mode] = FreeFloatingModel.from_string(
                ffsms_urdf(FFSMSParameters.nominal()), end_effector=EE, mode=mode)
        else:
            _MODELS[name, mode] = FreeFloatingModel.from_file(ROBOTS / f"{name}.urdf",
                                                              end_effector=EE, mode=mode)
    return _MODELS[name, mode]


def _states(m, count, seed, with_momentum):
    """Random (q, q', momentum, base pose): planar (P_x, P_y, h_z) and (x, y, theta), spatial
    [h; P] and a RigidTransform; momentum None unless ``with_momentum``."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q, qd = rng.uniform(-np.pi, np.pi, m.n), rng.normal(0.0, 0.5, m.n)
        if m.mode == "planar":
            pose = (*rng.normal(0.0, 3.0, 2), rng.uniform(-np.pi, np.pi))
            momentum = (*rng.normal(0.0, 20.0, 2), rng.normal(0.0, 50.0))
        else:
            pose = RigidTransform(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)), rng.normal(0, 3, 3))
            momentum = np.concatenate([rng.normal(0.0, 50.0, 3), rng.normal(0.0, 20.0, 3)])
        yield q, qd, (momentum if with_momentum else None), pose


def _requested(mode, momentum):
    """[h; P] of a momentum in the model's form."""
    if momentum is None:
        return np.zeros(6)
    if mode == "spatial":
        return np.asarray(momentum, float)
    px, py, hz = (0.0, 0.0, momentum) if np.ndim(momentum) == 0 else momentum
    return np.array([0.0, 0.0, hz, px, py, 0.0])


@pytest.mark.parametrize("with_momentum", [False, True])
def test_arm_dynamics_is_H_star_and_reduced_bias_on_the_thesis_arm(thesis_cases, with_momentum):
    worst_H = worst_b = 0.0
    for _, m, q, qd, th, h in thesis_cases:
        h = h if with_momentum else None
        H, b = m.arm_dynamics(q, qd, h, (0.3, -0.2, th))
        worst_H = max(worst_H, _rel(H, m.H_star(q)))
        worst_b = max(worst_b, _rel(b, m.reduced_bias(q, qd, h, (0.3, -0.2, th))))
    print(f"thesis arm, momentum {with_momentum}: H {worst_H:.1e}, b {worst_b:.1e}")
    assert worst_H < 1e-12 and worst_b < 1e-12


@pytest.mark.parametrize("name,mode", MODELS)
@pytest.mark.parametrize("with_momentum", [False, True])
def test_arm_dynamics_is_H_star_and_reduced_bias(name, mode, with_momentum):
    m = _model(name, mode)
    worst_H = worst_b = 0.0
    for q, qd, momentum, pose in _states(m, 10, 21, with_momentum):
        H, b = m.arm_dynamics(q, qd, momentum, pose)
        worst_H = max(worst_H, _rel(H, m.H_star(q, pose)))
        worst_b = max(worst_b, _rel(b, m.reduced_bias(q, qd, momentum, pose)))
    print(f"{name} {mode}, momentum {with_momentum}: H {worst_H:.1e}, b {worst_b:.1e}")
    assert worst_H < 1e-12 and worst_b < 1e-12


def test_arm_dynamics_again_at_a_state_is_its_values_and_follows_momentum_and_inertias():
    """arm_dynamics keeps its last state's (H*, b*) for a loop that evaluates its law twice there: a
    second call returns them bit for bit (a fresh model's), unchanged by what the caller did to the
    first call's arrays; another momentum or new inertias are computed anew."""
    def planar4():
        return FreeFloatingModel.from_file(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")

    m, fresh = planar4(), planar4()
    q, qd = np.array([0.5, 1.0, -0.5, 0.3]), np.array([0.2, -0.1, 0.4, 0.05])
    H1, b1 = m.arm_dynamics(q, qd)
    H_ref, b_ref = fresh.arm_dynamics(q, qd)
    H1[:], b1[:] = 0.0, 0.0  # the caller's arrays are its own
    H2, b2 = m.arm_dynamics(q.copy(), qd.copy())
    assert np.array_equal(H2, H_ref) and np.array_equal(b2, b_ref)
    _, b_h = m.arm_dynamics(q, qd, (0.0, 0.0, 5.0))
    assert np.array_equal(b_h, fresh.arm_dynamics(q, qd, (0.0, 0.0, 5.0))[1]) and not np.array_equal(b_h, b_ref)
    with pytest.raises(ModelError, match="momentum"):  # not numbers: refused as before, by name
        m.arm_dynamics(q, qd, "abc")
    m.arm_dynamics(q, qd)
    factors = {m.body_names[1]: 1.3}
    m.set_inertia_factors(factors)
    fresh.set_inertia_factors(factors)
    H3, b3 = m.arm_dynamics(q, qd)
    H_new, b_new = fresh.arm_dynamics(q, qd)
    assert np.array_equal(H3, H_new) and np.array_equal(b3, b_new) and np.abs(H3 - H_ref).max() > 1e-3


@pytest.mark.parametrize("name,mode", MODELS)
def test_task_terms_at_zero_momentum_are_H_b_J_star_and_J_star_dot_qdot(name, mode):
    m = _model(name, mode)
    worst = np.zeros(4)
    for q, qd, _, pose in _states(m, 10, 22, False):
        H, b, J, a0 = m.task_terms(q, qd, None, pose)
        worst = np.maximum(worst, [_rel(H, m.H_star(q)), _rel(b, m.reduced_bias(q, qd, None, pose)),
                                   _rel(J, m.J_star(q, pose)),
                                   _rel(a0, m.J_star_dot_times_qdot(q, qd, None, pose))])
    print(f"{name} {mode}: H, b, J*, a_0 vs J*' q': {worst}")
    assert np.all(worst < 1e-12)


def test_task_terms_a0_is_the_thesis_J_dot_qdot(thesis_cases):
    """At h_CM = 0, a_0 is the thesis's J' q' (Eq. (4-14)) with J' from the analytic model."""
    worst = 0.0
    for p, m, q, qd, th, _ in thesis_cases:
        ref = kinematics.jacobian_dot(p, q, qd, th, kinematics.base_rate(p, q, qd, 0.0)) @ qd
        worst = max(worst, _rel(m.task_terms(q, qd, None, (0.0, 0.0, th))[3], ref))
    assert worst < 1e-12


def _full_plant(m, ctx, q, qd, momentum, pose, tau):
    """The whole plant at (q, [v_b; q']) under arm torques tau, from its own M, C v and
    Jacobians: (q'', end-effector acceleration in J*'s rows, total [h; P] about the CM)."""
    plant = m.plant
    v_b = m.base_velocity(q, qd, momentum, pose)
    if m.mode == "planar":
        _set_state(m, ctx, q, qd, v_b, base_xyt=pose)
    else:
        _set_state(m, ctx, q, qd, v_b, X=pose)
    av = [plant.GetJointByName(name).velocity_start() for name in m.joint_names]
    u = np.zeros(plant.num_velocities())
    u[av] = tau
    vdot = np.linalg.solve(plant.CalcMassMatrix(ctx), u - plant.CalcBiasTerm(ctx))  # M v' = B tau - C v
    ee, W = plant.GetFrameByName("free_floating_end_effector"), plant.world_frame()
    J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, ee, np.zeros(3), W, W)
    bias = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, ee, np.zeros(3), W, W)
    a_E = J @ vdot + bias.get_coeffs()  # [alpha; a], world
    L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, plant.CalcCenterOfMassPositionInWorld(ctx))
    return vdot[av], (a_E[[3, 4, 2]] if m.mode == "planar" else a_E), L.get_coeffs()


@pytest.mark.parametrize("name,mode", MODELS)
def test_task_terms_acceleration_is_the_full_plant_one_with_momentum(name, mode):
    """With momentum the base drifts: x'' = J* q'' + a_0 is still the whole plant's end-effector
    acceleration under tau = H* q'' + b*, at q'' = 0 and at a random q''."""
    m = _model(name, mode)
    ctx = m.plant.CreateDefaultContext()
    rng = np.random.default_rng(23)
    worst_L = worst_q0 = worst_a0 = worst_q = worst_a = 0.0
    naive = np.inf
    for q, qd, momentum, pose in _states(m, 10, 24, True):
        H, b, J, a0 = m.task_terms(q, qd, momentum, pose)
        qdd0, a_E, L = _full_plant(m, ctx, q, qd, momentum, pose, b)
        L0 = _requested(mode, momentum)
        worst_L = max(worst_L, _rel(L, L0))
        worst_q0 = max(worst_q0, np.abs(qdd0).max() / np.abs(a_E).max())
        worst_a0 = max(worst_a0, _rel(a0, a_E))
        # the zero-momentum term J*' q' alone misses the drifting base's share
        naive = min(naive, _rel(m.J_star_dot_times_qdot(q, qd, momentum, pose), a_E))
        qdd = rng.normal(0.0, 1.0, m.n)
        got_qdd, a_E, _ = _full_plant(m, ctx, q, qd, momentum, pose, H @ qdd + b)
        worst_q = max(worst_q, _rel(got_qdd, qdd))
        worst_a = max(worst_a, _rel(J @ qdd + a0, a_E))
    print(f"{name} {mode}: momentum {worst_L:.1e}, |q''| at tau = b* {worst_q0:.1e}, "
          f"a_0 {worst_a0:.1e}, q'' {worst_q:.1e}, J* q'' + a_0 {worst_a:.1e}; "
          f"J*' q' off by >= {naive:.2g}")
    assert worst_L < 1e-12 and worst_q0 < 1e-12 and worst_a0 < 1e-12
    assert worst_q < 1e-12 and worst_a < 1e-12
    assert naive > 1e-3


# ---- end_effector_pose ---------------------------------------------------------------------

def test_end_effector_pose_is_the_thesis_forward_kinematics(thesis_cases):
    """About the system CM (Eq. (2-9)), theta_E = theta0 + q1 + q2 + q3 with its winding."""
    rng = np.random.default_rng(41)
    worst_p = worst_t = 0.0
    for p, m, *_ in thesis_cases:
        q, th = rng.uniform(-4, 4, 3), rng.uniform(-7, 7)
        got, ref = m.end_effector_pose(q, th), kinematics.end_effector_pose(p, q, th)
        worst_p = max(worst_p, _rel(got[:2], ref[:2]))
        worst_t = max(worst_t, abs(got[2] - ref[2]))
    print(f"thesis arm end-effector pose: position {worst_p:.1e} rel, theta_E {worst_t:.1e} rad")
    assert worst_p < 1e-12 and worst_t < 1e-14
    m = thesis_cases[0][1]
    assert np.array_equal(m.end_effector_pose([0.1, 0.2, 0.3]), m.end_effector_pose([0.1, 0.2, 0.3], 0.0))


def test_end_effector_pose_keeps_the_cm_at_the_origin():
    """The pose about the CM: the plant's end-effector frame, the CM at the origin, both modes."""
    rng = np.random.default_rng(42)
    for name, mode in MODELS:
        m = _model(name, mode)
        q = rng.uniform(-np.pi, np.pi, m.n)
        att = rng.uniform(-np.pi, np.pi) if mode == "planar" else RotationMatrix(
            RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)))
        pose = m.end_effector_pose(q, att)
        x = m.centered_positions(q, att)
        ctx = m.plant.CreateDefaultContext()
        m.plant.SetPositions(ctx, x)
        np.testing.assert_allclose(m.plant.CalcCenterOfMassPositionInWorld(ctx)[:2 if mode == "planar" else 3],
                                   0.0, atol=1e-13)
        X = m.plant.GetFrameByName("free_floating_end_effector").CalcPoseInWorld(ctx)
        if mode == "planar":
            np.testing.assert_allclose(pose[:2], X.translation()[:2], atol=1e-14)
        else:
            assert isinstance(pose, RigidTransform)
            np.testing.assert_allclose(pose.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-14)
            np.testing.assert_allclose(pose.rotation().matrix(),
                                       m.end_effector_pose(q, RigidTransform(att, [5, 6, 7])).rotation().matrix(),
                                       atol=1e-15)
    with pytest.raises(ModelError, match="RotationMatrix"):
        _model("spatial7", "spatial").end_effector_pose(np.zeros(7), 0.3)
    with pytest.raises(ModelError, match="planar mode only"):
        _model("spatial7", "spatial").theta_E(0.0, np.zeros(7))


def test_the_end_effector_defaults_to_the_tip_link(thesis_cases):
    p, named, q, *_ = thesis_cases[0]
    m = FreeFloatingModel.from_string(ffsms_urdf(p), mode="planar")
    assert m.end_effector == ("end_effector", (0.0, 0.0, 0.0))
    assert np.array_equal(m.J_star(q), named.J_star(q))
