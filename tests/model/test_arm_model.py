"""The two back-ends of the arm-model interface on the thesis arm: the closed forms
(ThesisArmModel) against MultibodyPlant (FreeFloatingModel on the thesis arm's URDF) at random
states, AutoDiffXd through the closed forms against their analytic derivatives, and the general
law on either back-end (Drake's acrobot multibody_dynamics_test, for this arm)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.arm_model import ArmModel, ModelError
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.thesis_arm_model import ThesisArmModel
from ffsms_drake.model.urdf import ffsms_urdf
from tests.helpers import random_parameters

EE = ("end_effector", [0.0, 0.0, 0.0])
TOL = 1e-12  # relative, the back-ends' rounding (each about 1e-14 of the largest entry)


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


def _pair(p):
    return ThesisArmModel(p), FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=EE, mode="planar")


@pytest.fixture(scope="module")
def pairs():
    rng = np.random.default_rng(26)
    return [_pair(p) for p in (FFSMSParameters.nominal(), random_parameters(rng), random_parameters(rng))]


def _states(rng, n=12):
    for _ in range(n):
        yield (rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 0.7, 3),
               (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)),
               rng.uniform(-30, 30), rng.uniform(-20, 20, 2))


def test_both_back_ends_are_arm_models(pairs):
    closed, mbp = pairs[0]
    assert isinstance(closed, ArmModel) and isinstance(mbp, ArmModel)
    for name in ("n", "mode", "joint_names", "body_names"):
        assert getattr(closed, name) == getattr(mbp, name), name


def test_dynamics_agree_with_multibody_plant(pairs, rng):
    """H*, b* (with and without momentum) and arm_dynamics, Eq. (2-56), Eq. (2-57)."""
    worst = 0.0
    for closed, mbp in pairs:
        for q, qd, pose, h, _ in _states(rng):
            for mom in (None, h):
                worst = max(worst, _rel(closed.H_star(q, pose), mbp.H_star(q, pose)),
                            _rel(closed.reduced_bias(q, qd, mom, pose), mbp.reduced_bias(q, qd, mom, pose)))
                for a, b in zip(closed.arm_dynamics(q, qd, mom), mbp.arm_dynamics(q, qd, mom)):
                    worst = max(worst, _rel(a, b))
    assert worst < TOL


def test_kinematics_agree_with_multibody_plant(pairs, rng):
    """J* in both frames, J*' and J*' q' (with momentum: the turning base), the base velocity
    (with linear and angular momentum), the end-effector pose and the singularity measure."""
    worst = {}

    def put(name, a, b):
        worst[name] = max(worst.get(name, 0.0), _rel(a, b))

    for closed, mbp in pairs:
        for q, qd, pose, h, P in _states(rng):
            for frame in ("world", "base"):
                put("J*", closed.J_star(q, pose, frame), mbp.J_star(q, pose, frame))
                for mom in (None, h):
                    put("J*'", closed.J_star_dot(q, qd, mom, pose, frame), mbp.J_star_dot(q, qd, mom, pose, frame))
                    put("J*' q'", closed.J_star_dot_times_qdot(q, qd, mom, pose, frame),
                        mbp.J_star_dot_times_qdot(q, qd, mom, pose, frame))
            for mom in (None, h, (P[0], P[1], h)):
                put("v_b", closed.base_velocity(q, qd, mom, pose), mbp.base_velocity(q, qd, mom, pose))
            put("pose", closed.end_effector_pose(q, pose[2]), mbp.end_effector_pose(q, pose[2]))
            put("|det J*|", closed.singularity_measure(q), mbp.singularity_measure(q))
    assert max(worst.values()) < TOL, worst


def test_task_terms_agree_with_multibody_plant(pairs, rng):
    """(H*, b*, J*, a_0) with and without momentum: a_0 holds the drifting base's acceleration."""
    worst = 0.0
    for closed, mbp in pairs:
        for q, qd, pose, h, _ in _states(rng):
            for mom in (None, h):
                for a, b in zip(closed.task_terms(q, qd, mom, pose), mbp.task_terms(q, qd, mom, pose)):
                    worst = max(worst, _rel(a, b))
    assert worst < TOL


def test_parameter_factors_agree_with_multibody_plant_and_the_perturbed_set(rng):
    """One method on both back-ends: the link factors of Eq. (5-15) (mass, and the inertia with it)."""
    p = FFSMSParameters.nominal()
    closed, mbp = _pair(p)
    f = {"base": 1.1, "link1": 0.9, "link2": 1.05, "link3": 0.8}
    closed.set_parameter_factors(f)
    mbp.set_parameter_factors(f)
    assert closed.params == p.perturbed(m_scale=(1.1, 0.9, 1.05, 0.8))
    for q, qd, pose, h, _ in _states(rng, 5):
        assert _rel(closed.H_star(q), mbp.H_star(q)) < TOL
        assert _rel(closed.reduced_bias(q, qd, h), mbp.reduced_bias(q, qd, h)) < TOL
        assert _rel(closed.base_velocity(q, qd, h, pose), mbp.base_velocity(q, qd, h, pose)) < TOL
    closed.set_parameter_factors({"l2": 1.2, "r0": 0.9})  # lengths: the closed forms only
    assert closed.params == p.perturbed(l_scale=(1, 1.2, 1), r_scale=(0.9, 1, 1, 1))
    closed.set_parameter_factors(None)
    assert closed.params == p
    with pytest.raises(ModelError, match="'link9': no such body"):
        closed.set_parameter_factors({"link9": 1.0})
    with pytest.raises(ModelError, match="'l1' must be a finite number > 0"):
        closed.set_parameter_factors({"l1": -1.0})
    with pytest.raises(ModelError, match="qdot must be 3 finite numbers"):
        closed.reduced_bias(np.zeros(3), [0.0, np.nan, 0.0])


def test_autodiff_through_the_closed_forms_equals_their_analytic_derivatives(rng):
    """J* is the q-derivative of the pose at a fixed base plus the base's turn (theta0' = -0Dq q' / 0D):
    AutoDiffXd of the closed-form pose and 0D, 0Dq against J*, and of H against dH/dt."""
    for p in (FFSMSParameters.nominal(), random_parameters(rng)):
        coef = arm.coefficients(p)
        for _ in range(10):
            q, qd, th = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.uniform(-np.pi, np.pi)
            z = [AutoDiffXd(v, d) for v, d in zip(q, np.eye(3))]
            c = arm.evaluate(coef, *z, 0.0, 0.0, 0.0, 0.0)
            pose = arm.end_effector_pose(coef, c, th, z)
            dpose_dq = ExtractGradient(np.array(pose, dtype=object))
            dpose_dth = np.array([-pose[1].value(), pose[0].value(), 1.0])  # the rigid turn about the CM
            g = np.array([d.value() for d in c.Dq]) / c.D.value()
            J_world = dpose_dq - np.outer(dpose_dth, g)  # Eq. (2-37) with theta0' = -g q'
            cf = arm.evaluate(coef, *q, *qd, 0.0)
            Js, Jd, det = arm.jacobian_star_and_dot(coef, cf, qd)
            R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
            assert _rel(J_world, R @ np.reshape(Js, (3, 3))) < 1e-13
            assert abs(det - arm.det_J_star(coef, cf)) <= 1e-12 * max(1.0, abs(det))
            # J*' and H' along q': AutoDiffXd seeded with q'
            zq = InitializeAutoDiff(q, qd[:, None]).ravel().tolist()
            ca = arm.evaluate(coef, *zq, 0.0, 0.0, 0.0, 0.0)
            Js_ad = arm.jacobian_star_and_dot(coef, ca, (0.0, 0.0, 0.0))[0]
            assert _rel([x.derivatives()[0] for x in Js_ad], Jd) < 1e-12
            r2 = qd[0] + qd[1]
            Hd = arm.mass_matrix_rate(cf, (0.0, qd[0], r2, r2 + qd[2]))
            assert _rel([x.derivatives()[0] for x in ca.H], Hd) < 1e-12


@pytest.mark.parametrize("space", ["joint", "cartesian"])
@pytest.mark.parametrize("with_momentum", [False, True])
def test_free_floating_law_gives_the_same_torque_on_either_back_end(pairs, rng, space, with_momentum):
    gains = dict(kp=[40.0, 30.0, 20.0], kd=[12.0, 10.0, 8.0], ki=[5.0, 4.0, 3.0])
    worst = 0.0
    for closed, mbp in pairs:
        for q, qd, pose, h, _ in _states(rng, 8):
            if closed.singularity_measure(q) < 0.2:
                continue
            mom = h if with_momentum else None
            laws = [FreeFloatingLaw(m, space, momentum=mom, **gains) for m in (closed, mbp)]
            y = np.concatenate([q, qd, pose, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)])
            if space == "joint":
                y = y[:6]
            desired = rng.normal(size=9)
            integral, u_mpc = rng.normal(size=3), rng.normal(size=3)
            tau = [law.torque(desired, y, integral, u_mpc) for law in laws]
            worst = max(worst, _rel(tau[0], tau[1]))
            if space == "cartesian":
                assert laws[0].singularity_measure(y) == pytest.approx(laws[1].singularity_measure(y), rel=TOL)
    assert worst < 1e-11
