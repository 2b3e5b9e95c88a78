import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from ffsms_drake.model.barycentric import a_coefficients, abcd
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    base_rate,
    det_generalized_jacobian,
    end_effector_pose,
    end_effector_velocity,
    generalized_jacobian,
    generalized_jacobian_dot,
    inverse_kinematics,
    j_star,
    jacobian,
    jacobian_dot,
    momentum_terms,
)
from tests.helpers import multibody_measured, random_parameters, thesis_multibody

Q_TABLE_4_1 = np.radians([45.0, 110.0, 40.0])


def test_forward_kinematics_table_5_2_start(nominal):
    x = end_effector_pose(nominal, Q_TABLE_4_1, 0.0)
    assert x[0] == pytest.approx(0.2675, abs=1e-4)
    assert x[1] == pytest.approx(1.9220, abs=1e-4)
    assert np.degrees(x[2]) == pytest.approx(195.0, abs=1e-4)


def test_inverse_kinematics_undoes_forward_on_1000_random_poses(nominal, rng):
    worst = 0.0
    for _ in range(1000):
        q = rng.uniform(-np.pi, np.pi, 3)
        q[1] = rng.uniform(0.05, np.pi - 0.05) * rng.choice([-1, 1])
        th0 = rng.uniform(-np.pi, np.pi)
        pose = end_effector_pose(nominal, q, th0)
        q_ik = inverse_kinematics(nominal, pose, th0, elbow=int(np.sign(q[1])))
        worst = max(worst, np.abs(end_effector_pose(nominal, q_ik, th0) - pose).max())
        assert np.allclose(np.angle(np.exp(1j * (q_ik - q))), 0.0, atol=1e-9)
    assert worst < 1e-10


def test_inverse_kinematics_elbow_branches(nominal):
    pose = end_effector_pose(nominal, Q_TABLE_4_1)
    up = inverse_kinematics(nominal, pose, 0.0, elbow=1)
    down = inverse_kinematics(nominal, pose, 0.0, elbow=-1)
    assert up[1] > 0 > down[1]
    assert np.allclose(end_effector_pose(nominal, down), pose, atol=1e-12)


def test_unreachable_pose_raises_clear_error(nominal):
    with pytest.raises(UnreachablePoseError, match="unreachable.*cos\\(q2\\)"):
        inverse_kinematics(nominal, [10.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="elbow must be"):
        inverse_kinematics(nominal, [0.5, 0.5, 0.0], 0.0, elbow=0)
    with pytest.raises(ValueError, match="pose must be 3 finite"):
        inverse_kinematics(nominal, [np.nan, 0.5, 0.0], 0.0)


def test_momentum_terms_match_eq_2_29(rng):
    for _ in range(20):
        p = random_parameters(rng)
        q1, q2, q3 = q = rng.uniform(-np.pi, np.pi, 3)
        A = a_coefficients(p)
        a, b, c, _ = abcd(p)
        m3l3 = p.m[3] * p.l[2]
        D0 = A["a00"] + A["a01"] * np.cos(q1) + A["a02"] * np.cos(q1 + q2) + a * m3l3 * np.cos(q1 + q2 + q3)
        D1 = A["a01"] * np.cos(q1) + A["a11"] + A["a12"] * np.cos(q2) + b * m3l3 * np.cos(q2 + q3)
        D2 = A["a02"] * np.cos(q1 + q2) + A["a12"] * np.cos(q2) + A["a22"] + c * m3l3 * np.cos(q3)
        D3 = A["a33"] + c * m3l3 * np.cos(q3) + b * m3l3 * np.cos(q2 + q3) + a * m3l3 * np.cos(q1 + q2 + q3)
        D, Dq = momentum_terms(p, q)
        assert D == pytest.approx(D0 + D1 + D2 + D3, rel=1e-12)
        assert Dq == pytest.approx([D1 + D2 + D3, D2 + D3, D3], rel=1e-12)


def test_base_rate_gives_zero_momentum(nominal, rng):
    q, qd = rng.normal(size=3), rng.normal(size=3)
    D, Dq = momentum_terms(nominal, q)
    assert D * base_rate(nominal, q, qd) + Dq @ qd == pytest.approx(0.0, abs=1e-12)
    assert D * base_rate(nominal, q, qd, 2.5) + Dq @ qd == pytest.approx(2.5, abs=1e-12)


def test_generalized_jacobian_is_the_derivative_of_the_pose_under_zero_momentum(nominal, rng):
    # d(pose)/dt along q' with theta0' from Eq. (2-28), by AutoDiff of the forward kinematics.
    for _ in range(20):
        q, qd, th0 = rng.uniform(-3, 3, 3), rng.normal(size=3), rng.uniform(-3, 3)
        th0d = base_rate(nominal, q, qd)
        z = InitializeAutoDiff(np.concatenate([q, [th0]])).ravel()
        x = end_effector_pose(nominal, z[:3], z[3])
        G = ExtractGradient(x)
        xdot = G @ np.concatenate([qd, [th0d]])
        assert np.allclose(jacobian(nominal, q, th0) @ qd, xdot, atol=1e-12)
        assert np.allclose(end_effector_velocity(nominal, q, qd, th0), xdot, atol=1e-12)


def test_jacobian_dot_matches_autodiff(rng):
    for _ in range(20):
        p = random_parameters(rng)
        q, qd, th0, th0d = rng.uniform(-3, 3, 3), rng.normal(size=3), rng.uniform(-3, 3), rng.normal()
        # Seed the AutoDiff derivative with the velocities: the gradient is d/dt.
        z = InitializeAutoDiff(np.concatenate([q, [th0]]), np.concatenate([qd, [th0d]])[:, None]).ravel()
        Jad = jacobian(p, z[:3], z[3])
        Jdot_ad = np.array([[e.derivatives()[0] for e in row] for row in Jad])
        assert np.allclose(jacobian_dot(p, q, qd, th0, th0d), Jdot_ad, atol=1e-11)
        Jsad = generalized_jacobian(p, z[:3])
        Jsdot_ad = np.array([[e.derivatives()[0] for e in row] for row in Jsad])
        assert np.allclose(generalized_jacobian_dot(p, q, qd), Jsdot_ad, atol=1e-11)


def test_det_closed_form_eq_2_38(rng):
    for _ in range(50):
        p = random_parameters(rng)
        q = rng.uniform(-np.pi, np.pi, 3)
        assert det_generalized_jacobian(p, q) == pytest.approx(
            np.linalg.det(generalized_jacobian(p, q)), rel=1e-10, abs=1e-12
        )


def test_j_star_does_not_depend_on_q3(nominal, rng):
    q = rng.uniform(-np.pi, np.pi, 3)
    vals = [j_star(nominal, [q[0], q[1], q3]) for q3 in np.linspace(-3, 3, 7)]
    assert np.ptp(vals) < 1e-10 * max(1.0, abs(vals[0]))


def test_bad_q_shape(nominal):
    with pytest.raises(ValueError, match="q must have 3 entries"):
        generalized_jacobian(nominal, [0.1, 0.2])


def test_measured_signals_equal_the_multibody_plant(rng):
    """The 14 signals of ``measured_from_state`` (the closed forms) against MultibodyPlant on the
    thesis arm's URDF, with momentum: the pose, theta0' and the end-effector rates."""
    from ffsms_drake.model.signals import measured_from_state

    for _ in range(15):
        p = random_parameters(rng)
        q, qd, th0, h = rng.uniform(-3, 3, 3), rng.normal(size=3), rng.uniform(-3, 3), rng.normal()
        y = measured_from_state(p, th0, q, qd, h)
        assert np.array_equal(y[:7], np.concatenate([q, qd, [th0]]))
        assert np.allclose(y, multibody_measured(thesis_multibody(p), th0, q, qd, h), rtol=0, atol=1e-12)
