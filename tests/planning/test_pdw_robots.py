"""The PDW planner on robots from files: the kinematics back-end's exact gradients, the spatial
attitude, and plans for planar4 and spatial7 that keep the margin, reach the pose and are tracked."""

import copy

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from scipy.integrate import solve_ivp

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.planning import pdw_attitude as att
from ffsms_drake.planning.pdw_model import ModelKinematics, skew
from ffsms_drake.planning.pdw_planner import PlanLimits, PlanningInfeasible, plan_pdw_path
from ffsms_drake.planning.pdw_spline import _evaluate_pieces, _Spline
from ffsms_drake.scenarios.robot import (
    SCENARIO_DIR,
    check_robot_scenario,
    final_pose_errors,
    load_robot_scenario,
    plan_costs,
    planned_path_of,
)

EE = ("end_effector", [0.0, 0.0, 0.0])
Q0_P4 = np.radians([30.0, 60.0, -30.0, 20.0])
Q0_S7 = np.radians([0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0])
# spatial7_cartesian's end pose
S7_TARGET = RigidTransform(RotationMatrix(RollPitchYaw(np.radians([180.0, 30.0, 160.0]))), [1.6, 0.4, 1.2])


@pytest.fixture(scope="module")
def planar4():
    return FreeFloatingModel.from_file(SCENARIO_DIR / "robots/planar4.urdf", mode="planar", end_effector=EE)


@pytest.fixture(scope="module")
def spatial7():
    return FreeFloatingModel.from_file(SCENARIO_DIR / "robots/spatial7.urdf", mode="spatial", end_effector=EE)


def _central(f, x, j, eps=1e-6):
    e = np.zeros_like(x)
    e[j] = eps
    return (f(x + e) - f(x - e)) / (2 * eps)


@pytest.mark.parametrize("which", ["planar4", "spatial7"])
def test_kinematics_values_are_the_models_and_gradients_match_differences(which, request):
    """The AutoDiffXd values equal the FreeFloatingModel's float routines; their q- and q'-gradients
    agree with central differences of those routines (an independent check, to 1e-7)."""
    model = request.getfixturevalue(which)
    k = ModelKinematics(model, 0.7 if model.mode == "planar" else None)
    rng = np.random.default_rng(3)
    q, v = rng.uniform(-2, 2, model.n), rng.uniform(-1, 1, model.n)
    f, dq, dv = k.base_rate(q[None], v[None])
    assert np.allclose(f[0], k.check_base_rate(q, v), atol=1e-14)
    m, dm = k.det(q[None])
    assert abs(m[0] - model.singularity_measure(q)) < 1e-12
    for j in range(model.n):
        assert np.allclose(_central(lambda z: np.asarray(k.check_base_rate(z, v)), q, j), dq[0][..., j], atol=1e-7)
        assert np.allclose(_central(lambda z: np.asarray(k.check_base_rate(q, z)), v, j), dv[0][..., j], atol=1e-7)
        assert abs(_central(lambda z: np.array(model.singularity_measure(z)), q, j) - dm[0, j]) < 1e-7
    if model.mode == "planar":
        p, dp, dth = k.pose(q, 0.4)
        assert np.allclose(p, model.end_effector_pose(q, 0.4), atol=1e-13)
        for j in range(model.n):
            assert np.allclose(_central(lambda z: model.end_effector_pose(z, 0.4), q, j), dp[:, j], atol=1e-7)


def test_spatial_attitude_matches_the_integrated_ode_and_its_gradient(spatial7):
    """R0(T) of the Magnus expansion against solve_ivp of R0' = R0 [w_b]x (1e-9 rad on a quintic that
    turns the base by 13 deg), and its right-perturbation Jacobian against central differences."""
    k = ModelKinematics(spatial7, None)
    sp = _Spline(Q0_S7, 6.0, 8)
    R0 = RotationMatrix(RollPitchYaw([0.1, 0.2, 0.3])).matrix()
    pr = att._SpatialProblem(k, sp, R0)
    x = sp.x_quintic(Q0_S7 + np.radians([60, -40, 70, -50, 80, 30, 90]))
    RT, dT = pr.final_rotation(x)
    coef = sp.monomials(x)

    def rhs(t, y):
        q, v, _ = _evaluate_pieces(coef, sp.h, 6.0, [t])
        return (y.reshape(3, 3) @ skew(k.check_base_rate(q[0], v[0]))).ravel()

    R = R0
    for i in range(sp.S):
        R = solve_ivp(rhs, (i * sp.h, (i + 1) * sp.h), R.ravel(), method="DOP853", rtol=1e-13,
                      atol=1e-15).y[:, -1].reshape(3, 3)
    assert np.linalg.norm(att.so3_log(R0.T @ RT)) > 0.2  # the base really turns
    assert np.linalg.norm(att.so3_log(R.T @ RT)) < 1e-9
    for j in (0, 17, 40, sp.nx - 1):
        fd = _central(lambda z: att.so3_log(RT.T @ pr.final_rotation(z)[0]), x, j)
        assert np.allclose(fd, dT[:, j], atol=1e-8)


@pytest.fixture(scope="module")
def planar4_s6():
    return load_robot_scenario("planar4_s6")


def test_planar4_s6_straight_path_is_refused_and_its_plan_keeps_the_margin(planar4_s6, planar4):
    """The straight quintic path to planar4_s6's target meets a dynamic singularity; the optimized
    plan keeps the measure above twice the threshold on its resampling (checked here with the
    model's own SVD measure), meets the end pose and the limits."""
    check = check_robot_scenario(planar4_s6)
    assert "meets a dynamic singularity" in check["straight_path_refused"]
    p = check["plan"]
    m0 = planar4.singularity_measure(Q0_P4)
    assert p["threshold"] == pytest.approx(0.05 * m0) and p["margin"] == pytest.approx(0.1 * m0)
    assert p["min_singularity_measure"] >= p["margin"]
    assert np.abs(p["final_pose_error"]).max() < 1e-8
    path = planned_path_of(planar4_s6)
    measures = [planar4.singularity_measure(q) for q in path.q[::16]]
    assert min(measures) >= p["margin"]
    pose = planar4.end_effector_pose(path.q[-1], path.theta0[-1])
    tr = planar4_s6.base.trajectory
    assert np.abs(pose - [tr.end[0], tr.end[1], np.radians(tr.end[2])]).max() < 1e-8
    assert np.abs(path.qdot).max() <= 1.0 + 1e-9 and np.abs(path.qddot).max() <= 2.0 + 1e-9


@pytest.mark.slow
def test_planar4_s6_every_cost_finds_a_path_and_the_base_costs_spare_the_base(planar4_s6):
    """About 25 s: the base and base-return plans at 16 intervals."""
    c = plan_costs(planar4_s6)
    assert list(c) == ["smooth", "base", "base-return"]
    assert all(p["min_singularity_measure"] >= p["margin"] for p in c.values())
    assert c["base"]["base_excursion_deg"] < 0.2 * c["smooth"]["base_excursion_deg"]
    assert abs(c["base-return"]["final_theta0_deg"]) < 1e-6
    assert c["base"]["base_excursion_deg"] < c["smooth"]["base_excursion_deg"]
    assert abs(c["base-return"]["final_theta0_deg"]) < 1e-6


def test_a_perfect_model_run_follows_the_planar4_plan_to_its_pose(planar4_s6):
    cfg = planar4_s6.run_config("pid")
    cfg.disturbance = []
    r = simulate(cfg)
    assert np.abs(r.error[-1, :4]).max() < 1e-6
    tr = planar4_s6.base.trajectory
    target = np.array([tr.end[0], tr.end[1], np.radians(tr.end[2])])
    assert np.abs(r.measured[-1, r.layout.ee_pose] - target).max() < 1e-6


def _spatial7_plan_scenario():
    s = load_robot_scenario("spatial7_cartesian")
    s.base.trajectory.planner = "optimized"
    s.base.trajectory.plan.segments = 6
    s.base.disturbance = []
    return s


def test_spatial7_plan_keeps_the_margin_reaches_the_pose_and_a_perfect_run_follows_it(spatial7):
    s = _spatial7_plan_scenario()
    cfg = s.run_config("pid")
    r = simulate(cfg)
    path = planned_path_of(s)
    m0 = spatial7.singularity_measure(Q0_S7)
    assert path.limits.margin == pytest.approx(0.1 * m0)
    assert min(spatial7.singularity_measure(q) for q in path.q[::16]) >= path.limits.margin
    X = spatial7.end_effector_pose(path.q[-1], RotationMatrix(path.base_rotation[-1]))
    assert np.abs(X.translation() - S7_TARGET.translation()).max() < 1e-8
    assert np.linalg.norm(att.so3_log(S7_TARGET.rotation().matrix().T @ X.rotation().matrix())) < 1e-8
    # the joint run with a perfect model: below 1e-6 at the end, and the end-effector at the pose
    assert np.abs(r.error[-1, :7]).max() < 1e-6
    assert np.abs(final_pose_errors(s, {"pid": r})["pid"]).max() < 1e-6


def test_spatial7_base_cost_spares_the_base(spatial7):
    limits = PlanLimits(singularity_threshold=0.05 * spatial7.singularity_measure(Q0_S7))
    smooth, base = (plan_pdw_path(spatial7, Q0_S7, RotationMatrix(), S7_TARGET, 6.0, cost=c, limits=limits,
                                  segments=4) for c in ("smooth", "base"))
    assert base.base_excursion < 0.5 * smooth.base_excursion
    assert np.abs(base.final_pose_error).max() < 1e-8


def test_planner_refusals_on_file_robots(planar4, spatial7):
    with pytest.raises(PlanningInfeasible, match="singularity measure .* below the margin"):
        plan_pdw_path(planar4, np.zeros(4), 0.0, [1.0, 1.0, 0.5], 6.0)  # stretched: singular start
    with pytest.raises(ValueError, match="RigidTransform"):
        plan_pdw_path(spatial7, Q0_S7, RotationMatrix(), [1.0, 1.0, 0.5], 6.0)
    with pytest.raises(ValueError, match="zero momentum"):
        plan_pdw_path(spatial7, Q0_S7, RotationMatrix(), S7_TARGET, 6.0, h_cm=1.0)
    with pytest.raises(ValueError, match="q0 must be 4 finite numbers"):
        plan_pdw_path(planar4, Q0_S7, 0.0, [1.0, 1.0, 0.5], 6.0)


@pytest.mark.parametrize("edit, fragment", [
    (lambda b: setattr(b, "momentum", [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), "momentum: an optimized plan on a spatial"),
    (lambda b: setattr(b.trajectory.plan, "theta0_target", 10.0), "trajectory.plan.theta0_target: is a planar"),
])
def test_spatial_plan_configs_refused_by_name(edit, fragment):
    s = _spatial7_plan_scenario()
    base = copy.deepcopy(s.base)
    edit(base)
    with pytest.raises(ConfigError, match=fragment):
        base.validate()


def test_the_thesis_arm_through_the_file_back_end_gives_its_closed_forms_and_s6_plans():
    """One planner, two back-ends: on the thesis arm's URDF, ModelKinematics gives the closed forms'
    base rate, |det J*| and pose with their gradients, and the S6 plans (smooth, base-return) come
    out as the closed forms' to the solvers' tolerances."""
    from ffsms_drake.model import kinematics as K
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.model.urdf import ffsms_urdf
    from ffsms_drake.planning import pdw_planner as P
    from ffsms_drake.planning.pdw_problem import _Kinematics

    params = FFSMSParameters.nominal()
    model = FreeFloatingModel.from_string(ffsms_urdf(params), mode="planar", end_effector=EE)
    general, closed = ModelKinematics(model, 1.5), _Kinematics(params)
    rng = np.random.default_rng(5)
    Q, V = rng.uniform(-2, 2, (4, 3)), rng.uniform(-1, 1, (4, 3))
    for a, b in zip(general.base_rate(Q, V), closed.base_rate(Q, V, 1.5)):
        assert np.allclose(a, b, atol=1e-12)
    (m, dm), (d, dd) = general.det(Q), closed.det(Q)
    assert np.allclose(m, np.abs(d), atol=1e-12) and np.allclose(dm, np.sign(d)[:, None] * dd, atol=1e-11)
    for a, b in zip(general.pose(Q[0], 0.3), closed.pose(Q[0], 0.3)):
        assert np.allclose(a, b, atol=1e-12)
    q0 = K.inverse_kinematics(params, np.array(P.S6_START_POSE), 0.0, 1)
    for cost in ("smooth", "base-return"):
        a = P.plan_pdw_path(params, q0, 0.0, P.S6_TARGET, P.S6_T_FINAL, cost=cost)
        b = P.plan_pdw_path(model, q0, 0.0, P.S6_TARGET, P.S6_T_FINAL, cost=cost)
        assert b.objective == pytest.approx(a.objective, rel=1e-9)
        assert np.abs(a.q - b.q).max() < 1e-6
        assert b.min_abs_det_J_star == pytest.approx(a.min_abs_det_J_star, abs=1e-6)


def test_planar4_plan_with_angular_momentum_reaches_the_pose(planar4):
    """With h_z the base drifts (Eq. (2-28)); the plan accounts for it and the model's own pose at
    the integrated theta0(T) is the target."""
    limits = PlanLimits(singularity_threshold=0.05 * planar4.singularity_measure(Q0_P4))
    target = np.array([1.3, 1.7, np.radians(100.0)])  # planar4_cartesian's end pose
    p = plan_pdw_path(planar4, Q0_P4, 0.0, target, 6.0, h_cm=5.0, limits=limits, segments=4)
    rest = plan_pdw_path(planar4, Q0_P4, 0.0, target, 6.0, limits=limits, segments=4)
    assert abs(p.theta0[-1] - rest.theta0[-1]) > 1e-3  # the momentum turned the base
    assert np.abs(planar4.end_effector_pose(p.q[-1], p.theta0[-1]) - target).max() < 1e-8
    assert p.min_abs_det_J_star >= limits.margin


def test_spatial7_base_return_from_a_turned_base_ends_at_its_start_attitude(spatial7):
    R0 = RotationMatrix(RollPitchYaw([0.2, -0.1, 0.3]))
    limits = PlanLimits(singularity_threshold=0.05 * spatial7.singularity_measure(Q0_S7))
    p = plan_pdw_path(spatial7, Q0_S7, R0, S7_TARGET, 6.0, cost="base-return", limits=limits, segments=4)
    assert p.base_excursion > 0.01  # the base turns on the way
    assert np.linalg.norm(att.so3_log(R0.matrix().T @ p.base_rotation[-1])) < 1e-8
    X = spatial7.end_effector_pose(p.q[-1], RotationMatrix(p.base_rotation[-1]))
    assert np.abs(X.translation() - S7_TARGET.translation()).max() < 1e-8
