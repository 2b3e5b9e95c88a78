"""The PDW planner: joint paths that meet the target pose, keep clear of singularities and limits."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from scipy.integrate import quad

from ffsms_drake.model import kinematics as K
from ffsms_drake.model.barycentric import abcd
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.planning import pdw_planner as P
from ffsms_drake.planning import pdw_problem, pdw_spline
from ffsms_drake.planning.path_check import InfeasiblePathError, predict_cartesian_path
from ffsms_drake.planning.quintic import QuinticTrajectory
from tests.helpers import random_parameters

PARAMS = FFSMSParameters.nominal()


def s6_q0():
    return K.inverse_kinematics(PARAMS, np.array(P.S6_START_POSE), 0.0, 1)


@pytest.fixture(scope="module")
def plans():
    q0 = s6_q0()
    return {cost: P.plan_pdw_path(PARAMS, q0, 0.0, P.S6_TARGET, P.S6_T_FINAL, cost=cost) for cost in P.COSTS}


def independent_theta0(path, params=PARAMS, theta0=0.0, h_cm=0.0):
    """theta0(T) by adaptive Gauss-Kronrod quadrature of Eq. (2-28) along path.evaluate, per piece."""
    h = path.t_final / path.segments

    def rate(t):
        q, qd, _ = path.evaluate(t)
        return K.base_rate(params, q, qd, h_cm)

    return theta0 + sum(quad(rate, k * h, (k + 1) * h, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
                        for k in range(path.segments))


# ---------------------------------------------------------------------------
# The closed-form derivatives the constraints use
# ---------------------------------------------------------------------------


def test_closed_form_jacobians_equal_autodiff(rng):
    """theta0', det J* and the pose at many points at once, with their closed-form q-derivatives,
    against AutoDiffXd through the same closed forms at each point (``kinematics`` on AutoDiffXd)."""
    for params in (PARAMS, random_parameters(rng)):
        kin = pdw_problem._Kinematics(params)
        Q, V = rng.uniform(-np.pi, np.pi, (10, 3)), rng.normal(size=(10, 3))
        f, df_dq, df_dv = kin.base_rate(Q, V, 0.7)
        d, dd = kin.det(Q)
        for i in range(10):
            z = InitializeAutoDiff(np.concatenate([Q[i], V[i]]), np.eye(6)).ravel()
            D, Dq = K.momentum_terms(params, z[:3])
            rate = (0.7 - sum(Dq[k] * z[3 + k] for k in range(3))) / D
            assert abs(rate.value() - f[i]) < 1e-15 * max(1.0, abs(f[i]))
            assert np.allclose(rate.derivatives(), np.concatenate([df_dq[i], df_dv[i]]), rtol=0, atol=1e-14)
            det = K.det_generalized_jacobian(params, z[:3])
            assert abs(det.value() - d[i]) <= 1e-15 * abs(d[i])
            assert np.allclose(det.derivatives()[:3], dd[i], rtol=0, atol=1e-13)
            zp = InitializeAutoDiff(np.concatenate([Q[i], [0.4]]), np.eye(4)).ravel()
            pose_ad = K.end_effector_pose(params, zp[:3], zp[3])
            J = np.array([c.derivatives() for c in pose_ad])
            pose, dq, dth = kin.pose(Q[i], 0.4)
            assert np.allclose([c.value() for c in pose_ad], pose, rtol=0, atol=1e-15)
            assert np.allclose(J, np.column_stack([dq, dth]), rtol=0, atol=1e-14)


def test_spline_limits_bound_the_whole_curve(rng):
    """The control points of q' and q'' (the limit rows) bound the curve; the ends are at rest."""
    q0 = np.array([0.7, 1.9, 0.6])
    sp = pdw_spline._Spline(q0, 6.0, 16)
    x = rng.normal(size=sp.nx)
    t = np.linspace(0.0, 6.0, 3001)
    rows = pdw_spline._limit_rows(sp)
    for order, name in ((1, "joint rate"), (2, "joint acceleration")):
        A, b = sp.affine(t, order)
        curve = A @ x + b
        Ar, br = rows[name]
        assert np.abs(curve).max() <= np.abs(Ar @ x + br).max() + 1e-12
        assert np.allclose(curve[[0, -1]], 0.0, atol=1e-11)
    A, b = sp.affine(np.array([0.0, 6.0]))
    assert np.allclose((A @ x + b)[0], q0) and np.allclose((A @ x + b)[1], x[-3:])
    # the monomial pieces are the same curve
    pieces = pdw_spline._evaluate_pieces(sp.monomials(x), sp.h, 6.0, t)
    for order in range(3):
        A, b = sp.affine(t, order)
        assert np.allclose(pieces[order], A @ x + b, rtol=0, atol=1e-11)


# ---------------------------------------------------------------------------
# S6
# ---------------------------------------------------------------------------


def test_straight_quintic_to_s6_meets_a_singularity():
    q0 = s6_q0()
    assert P.straight_path_is_singular(PARAMS, q0, 0.0, P.S6_TARGET, P.S6_T_FINAL, 0.1)
    tr = QuinticTrajectory.from_boundary(P.S6_T_FINAL, np.array(P.S6_START_POSE), np.array(P.S6_TARGET))
    with pytest.raises(InfeasiblePathError, match="dynamic singularity"):
        predict_cartesian_path(PARAMS, tr, q0, 0.0, P.S6_T_FINAL, threshold=0.1)
    # S1's own target is fine along the straight path
    assert not P.straight_path_is_singular(PARAMS, q0, 0.0, (-2.0, 1.8, math.radians(170.0)), 6.0, 0.1)
    # the target is in the PDW and reachable
    from ffsms_drake.model.workspace import workspace

    assert workspace(PARAMS).in_pdw(P.target_radius(PARAMS, P.S6_TARGET))


@pytest.mark.parametrize("cost", P.COSTS)
def test_s6_path_meets_the_target_and_keeps_the_margin_and_limits(plans, cost):
    path = plans[cost]
    lim = path.limits
    assert path.cost == cost and path.t_final == P.S6_T_FINAL
    # the end pose against an integration independent of the planner's (and of path.theta0)
    q_T, qd_T, qdd_T = path.evaluate(P.S6_T_FINAL)
    pose = K.end_effector_pose(PARAMS, q_T, independent_theta0(path))
    assert np.abs(pose - np.array(P.S6_TARGET)).max() < 1e-8
    assert np.abs(path.final_pose_error).max() < 1e-8
    assert abs(path.quadrature_error) < 1e-10
    # at rest at both ends, starting at q0
    assert np.allclose(path.evaluate(0.0)[0], s6_q0(), atol=1e-12)
    assert np.allclose(qd_T, 0.0) and np.allclose(qdd_T, 0.0)
    # a resampling 4x finer than the path's own
    t = np.linspace(0.0, P.S6_T_FINAL, 4 * len(path.t) - 3)
    samples = [path.evaluate(ti) for ti in t]
    q = np.array([s[0] for s in samples])
    dets = np.array([K.det_generalized_jacobian(PARAMS, qi) for qi in q])
    assert np.all(dets >= lim.margin_factor * lim.singularity_threshold)  # the start's sign is +
    assert path.min_abs_det_J_star >= lim.margin_factor * lim.singularity_threshold
    assert max(np.abs(s[1]).max() for s in samples) <= lim.qdot_max * (1 + 1e-9)
    assert max(np.abs(s[2]).max() for s in samples) <= lim.qddot_max * (1 + 1e-9)
    # the stored resampling is the spline and theta0 the integration of Eq. (2-28)
    assert np.allclose(path.q, [path.evaluate(ti)[0] for ti in path.t], atol=1e-12)
    assert np.diff(path.t).max() <= P.RESAMPLE_DT + 1e-12
    assert abs(path.theta0[-1] - independent_theta0(path)) < 1e-10
    assert path.base_excursion == pytest.approx(np.abs(path.theta0 - path.theta0[0]).max())


def test_costs_do_what_they_say(plans):
    smooth, base, ret = plans["smooth"], plans["base"], plans["base-return"]
    assert base.base_excursion <= smooth.base_excursion
    assert base.base_excursion < 0.2 * smooth.base_excursion  # S6: 0.056 rad against 0.445 rad
    assert smooth.smoothness <= base.smoothness and smooth.smoothness <= ret.smoothness
    assert abs(ret.theta0[-1] - 0.0) < 1e-8 and abs(independent_theta0(ret)) < 1e-8
    assert abs(smooth.theta0[-1]) > 0.1  # without it the base does not come back


def test_evaluate_and_piecewise_polynomial(plans, rng):
    path = plans["smooth"]
    pp = path.to_piecewise_polynomial()
    assert pp.start_time() == 0.0 and pp.end_time() == pytest.approx(P.S6_T_FINAL)
    d1, d2 = pp.derivative(1), pp.derivative(2)
    for t in np.concatenate([rng.uniform(0, P.S6_T_FINAL, 20), [0.0, P.S6_T_FINAL]]):
        q, qd, qdd = path.evaluate(t)
        assert np.allclose(pp.value(t).ravel(), q, atol=1e-12)
        assert np.allclose(d1.value(t).ravel(), qd, atol=1e-11)
        assert np.allclose(d2.value(t).ravel(), qdd, atol=1e-10)
    q_end = path.evaluate(P.S6_T_FINAL)[0]
    q, qd, qdd = path.evaluate(P.S6_T_FINAL + 3.0)
    assert np.array_equal(q, q_end) and not qd.any() and not qdd.any()


def test_with_momentum_and_a_requested_final_attitude():
    q0 = s6_q0()
    path = P.plan_pdw_path(PARAMS, q0, 0.0, P.S6_TARGET, P.S6_T_FINAL, cost="base-return", h_cm=2.0,
                           theta0_target=0.1)
    pose = K.end_effector_pose(PARAMS, path.evaluate(P.S6_T_FINAL)[0], independent_theta0(path, h_cm=2.0))
    assert np.abs(pose - np.array(P.S6_TARGET)).max() < 1e-8
    assert abs(path.theta0[-1] - 0.1) < 1e-8 and path.min_abs_det_J_star >= 0.2


# ---------------------------------------------------------------------------
# Refusals
# ---------------------------------------------------------------------------


def test_target_beyond_reach_is_refused():
    with pytest.raises(P.PlanningInfeasible, match="outside the reach"):
        P.plan_pdw_path(PARAMS, s6_q0(), 0.0, (-4.0, 3.5, math.radians(170.0)), 6.0)


def test_too_short_a_time_is_refused():
    # a joint moves 0.125 rad at most in 0.5 s: the target's radius is out of range
    with pytest.raises(P.PlanningInfeasible, match="too short for the limits"):
        P.plan_pdw_path(PARAMS, s6_q0(), 0.0, P.S6_TARGET, 0.5)
    # in 2 s the radius is in range, but no path within the limits exists: the solver says so
    with pytest.raises(P.PlanningInfeasible, match=r"no path found within the limits \(t_final = 2 s.*final pose"):
        P.plan_pdw_path(PARAMS, s6_q0(), 0.0, P.S6_TARGET, 2.0, solver="snopt")


def test_singular_start_and_singular_band_are_refused():
    from ffsms_drake.model.workspace import singular_q2

    q_sing = np.array([0.5, singular_q2(PARAMS, 0.5)[0], 0.3])  # on a branch of Eq. (2-42)
    assert abs(K.det_generalized_jacobian(PARAMS, q_sing)) < 1e-12
    with pytest.raises(P.PlanningInfeasible, match="start configuration"):
        P.plan_pdw_path(PARAMS, q_sing, 0.0, P.S6_TARGET, 6.0)
    # near the outer reach (R = 4.85 m of 4.857 m) every configuration has |det J*| < 0.15 m^2
    d, th_E, a = abcd(PARAMS)[3], math.radians(170.0), math.radians(135.0)
    target = (4.85 * math.cos(a) + d * math.cos(th_E), 4.85 * math.sin(a) + d * math.sin(th_E), th_E)
    assert P.target_radius(PARAMS, target) == pytest.approx(4.85)
    with pytest.raises(P.PlanningInfeasible, match="no configuration at the target's"):
        P.plan_pdw_path(PARAMS, s6_q0(), 0.0, target, 6.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(cost="fast"), "cost must be one of"),
    (dict(segments=1), "segments must be"),
    (dict(solver="cplex"), "solver must be one of"),
    (dict(t_final=-1.0), "t_final must be > 0"),
    (dict(target=(1.0, 2.0)), "target must be 3 finite numbers"),
    (dict(q0=(0.0, np.nan, 0.0)), "q0 must be 3 finite numbers"),
    (dict(theta0_target=0.1), "theta0_target applies to cost='base-return' only"),
    (dict(h_cm="x"), "h_cm must be a finite number"),
])
def test_bad_arguments_are_named(kwargs, match):
    args = dict(q0=s6_q0(), theta0=0.0, target=P.S6_TARGET, t_final=6.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        P.plan_pdw_path(PARAMS, args.pop("q0"), args.pop("theta0"), args.pop("target"), args.pop("t_final"),
                        **args)
    with pytest.raises(ValueError, match="PlanLimits.qdot_max"):
        P.PlanLimits(qdot_max=0.0)
