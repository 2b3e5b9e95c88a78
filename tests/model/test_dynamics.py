import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from ffsms_drake.model.dynamics import (
    coriolis_matrix,
    forward_dynamics,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    mass_matrix_dot,
    momentum_gradient_term,
    reduced_terms,
    state_rates,
)
from ffsms_drake.model.kinematics import generalized_inertia, momentum_terms
from tests.helpers import multibody_forward_dynamics, random_parameters, thesis_multibody


def _body_positions(p, z):
    """CM positions of the four bodies relative to the system CM at z = [theta0, q],
    from the chain itself (Figure 2-1: joint i sits r_(i-1) beyond the CM of body i-1 and l_i
    before the CM of link i), not from the barycentric lengths of ``ffsms_drake.model``."""
    phi = np.cumsum(z)  # absolute body angles theta0, theta0 + q1, ...
    e = [np.array([np.cos(f), np.sin(f)]) for f in phi]
    P = [np.zeros(2)]
    for i in range(1, 4):
        P.append(P[-1] + p.r[i - 1] * e[i - 1] + p.l[i - 1] * e[i])
    cm = sum(m * x for m, x in zip(p.m, P)) / sum(p.m)
    return [x - cm for x in P]


def _reference_H_star(p, q, theta0=0.3):
    """H* of Eq. (2-48) from T = sum_k (m_k |rho_k'|^2 + I_k phi_k'^2) / 2 with the CM at rest (zero
    linear momentum): the body CM Jacobians by AutoDiff of the chain, in [theta0, q1, q2, q3]."""
    z = InitializeAutoDiff(np.concatenate([[theta0], q])).ravel()
    rho = _body_positions(p, z)
    S = np.tril(np.ones((4, 4)))  # phi_k' = theta0' + q1' + ... + qk'
    H = np.zeros((4, 4))
    for k in range(4):
        J = ExtractGradient(rho[k])
        H += p.m[k] * J.T @ J + p.I[k] * np.outer(S[k], S[k])
    return H


def _cases(rng, n=30):
    for _ in range(n):
        yield (random_parameters(rng), rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3),
               rng.normal(scale=20.0, size=3), rng.normal(scale=5.0))


def test_mass_matrix_symmetric_positive_definite(rng):
    for p, q, *_ in _cases(rng):
        H = mass_matrix(p, q)
        assert np.allclose(H, H.T, atol=1e-12)
        assert np.linalg.eigvalsh(H).min() > 0


def _H_star_and_derivatives(p, q):
    """(H*, dH*[k] = dH*/dq_k) by AutoDiffXd through the closed forms (no closed-form derivative)."""
    Hs_ad = generalized_inertia(p, InitializeAutoDiff(q).ravel())
    return ExtractValue(Hs_ad), np.moveaxis(ExtractGradient(Hs_ad.ravel()).reshape(4, 4, 3), 2, 0)


def test_H_derivatives_match_autodiff(rng):
    """The analytic dH/dq_k, d0D/dq_k and d0Dq/dq_k (directional derivatives of H*'s entries)
    against AutoDiffXd of H and of H*'s first row."""
    for p, q, *_ in _cases(rng, 10):
        _, dH, _, _, dD, dDq = reduced_terms(p, q)
        H_ad = mass_matrix(p, InitializeAutoDiff(q).ravel())
        GH = ExtractGradient(H_ad.ravel()).reshape(3, 3, 3)
        assert np.allclose(np.moveaxis(GH, 2, 0), dH, atol=1e-10)
        _, dHs = _H_star_and_derivatives(p, q)
        assert np.allclose(dD, dHs[:, 0, 0], atol=1e-10) and np.allclose(dDq, dHs[:, 0, 1:], atol=1e-10)


def test_generalized_inertia_is_the_kinetic_energy_of_the_bodies(rng):
    """H* (Eq. (2-48)) and H (Eq. (2-57)) against the mass matrix built body by body from the chain."""
    worst = 0.0
    for p, q, *_ in _cases(rng, 20):
        ref = _reference_H_star(p, q, theta0=rng.uniform(-np.pi, np.pi))  # H* does not depend on theta0
        worst = max(worst, np.abs(generalized_inertia(p, q) - ref).max() / np.abs(ref).max())
        Hq = ref[1:, 1:] - np.outer(ref[0, 1:], ref[0, 1:]) / ref[0, 0]  # theta0 eliminated, h_CM = 0
        assert np.allclose(mass_matrix(p, q), Hq, rtol=1e-10, atol=1e-10 * np.abs(Hq).max())
        D, Dq = momentum_terms(p, q)  # Eq. (2-29): the first row of H*
        assert D == pytest.approx(ref[0, 0], rel=1e-11) and np.allclose(Dq, ref[0, 1:], rtol=1e-10, atol=1e-9)
    assert worst < 1e-12


def test_Hdot_minus_2C_is_skew(rng):
    for p, q, qd, _, h in _cases(rng):
        for hcm in (0.0, h):
            N = mass_matrix_dot(p, q, qd) - 2 * coriolis_matrix(p, q, qd, hcm)
            assert np.allclose(N, -N.T, atol=1e-9)
            assert qd @ N @ qd == pytest.approx(0.0, abs=1e-9)


def test_state_rates_equal_the_multibody_plant(rng):
    """q'' of Eq. (2-56) against MultibodyPlant on the thesis arm's URDF; the inverse dynamics undo it."""
    for p, q, qd, tau, h in _cases(rng, 10):
        mbp = thesis_multibody(p)
        for hcm in (0.0, h):
            th0d, qdd = state_rates(p, q, qd, tau, hcm)
            assert np.allclose(qdd, multibody_forward_dynamics(mbp, q, qd, tau, hcm), rtol=1e-10, atol=1e-12)
            assert np.array_equal(forward_dynamics(p, q, qd, tau, hcm), qdd)  # one implementation, two views
            assert np.allclose(inverse_dynamics(p, q, qd, qdd, hcm), tau, rtol=1e-9, atol=1e-9)


def test_reduced_dynamics_equal_full_lagrangian_with_momentum(rng):
    """Routh reduction check: solve the 4-dof Euler-Lagrange equations of T = 1/2 v^T H* v,
    v = [theta0', q'], with theta0' fixed by the momentum, and compare q''."""
    for p, q, qd, tau, h in _cases(rng):
        Hs, dHs = _H_star_and_derivatives(p, q)
        th0d = (h - Hs[0, 1:] @ qd) / Hs[0, 0]
        v = np.concatenate([[th0d], qd])
        Hs_dot = np.tensordot(qd, dHs, 1)
        grad = np.concatenate([[0.0], [v @ dHs[k] @ v for k in range(3)]])
        vdot = np.linalg.solve(Hs, np.concatenate([[0.0], tau]) - Hs_dot @ v + 0.5 * grad)
        qdd = forward_dynamics(p, q, qd, tau, h)
        assert np.allclose(qdd, vdot[1:], rtol=1e-9, atol=1e-11)
        assert state_rates(p, q, qd, tau, h)[0] == pytest.approx(th0d)


def test_momentum_terms_vanish_without_momentum(rng):
    for p, q, qd, *_ in _cases(rng, 5):
        assert np.all(momentum_gradient_term(p, q, 0.0) == 0.0)
        C0 = coriolis_matrix(p, q, qd, 0.0)
        assert not np.allclose(coriolis_matrix(p, q, qd, 3.0), C0)


def test_momentum_gradient_term_is_the_gradient_of_the_momentum_energy(rng):
    """g_h = d/dq (h_CM^2 / (2 0D)) of Eq. (2-56), by AutoDiff of 0D (Eq. (2-29)) instead of dH*."""
    for p, q, _, _, h in _cases(rng, 10):
        D = momentum_terms(p, InitializeAutoDiff(q).ravel())[0]
        grad = ExtractGradient(np.array([0.5 * h**2 / D]))[0]
        assert np.allclose(momentum_gradient_term(p, q, h), grad, rtol=1e-10, atol=1e-12)
        assert ExtractValue(np.array([D]))[0, 0] == pytest.approx(momentum_terms(p, q)[0], rel=1e-15)


def test_kinetic_energy_is_that_of_the_bodies(rng):
    """T (Eq. (2-47) with theta0' eliminated) against the bodies' own kinetic energy, theta0' set by h_CM."""
    for p, q, qd, _, h in _cases(rng, 10):
        th0 = rng.uniform(-np.pi, np.pi)
        z = InitializeAutoDiff(np.concatenate([[th0], q])).ravel()
        rho = _body_positions(p, z)
        Js = [ExtractGradient(r) for r in rho]
        S = np.tril(np.ones((4, 4)))
        # theta0' from the angular momentum about the CM, h_CM = sum_k m_k rho_k x rho_k' + I_k phi_k'
        # (rho x rho')_z = (x J[1] - y J[0]) v for rho = (x, y), rho' = J v
        hrow = sum(m * (x[0] * J[1] - x[1] * J[0]) + inertia * s
                   for m, x, J, inertia, s in zip(p.m, (ExtractValue(r).ravel() for r in rho), Js, p.I, S))
        th0d = (h - hrow[1:] @ qd) / hrow[0]
        v = np.concatenate([[th0d], qd])
        T = sum(0.5 * m * np.sum((J @ v) ** 2) + 0.5 * inertia * (s @ v) ** 2 for m, J, inertia, s in zip(p.m, Js, p.I, S))
        assert kinetic_energy(p, q, qd, h) == pytest.approx(T, rel=1e-11)
