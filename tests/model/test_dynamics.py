import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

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
from ffsms_drake.model.inertia import generalized_inertia_and_derivatives
from ffsms_drake.model.kinematics import generalized_inertia
from tests.helpers import random_parameters


def _cases(rng, n=30):
    for _ in range(n):
        yield (random_parameters(rng), rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3),
               rng.normal(scale=20.0, size=3), rng.normal(scale=5.0))


def test_mass_matrix_symmetric_positive_definite(rng):
    for p, q, *_ in _cases(rng):
        H = mass_matrix(p, q)
        assert np.allclose(H, H.T, atol=1e-12)
        assert np.linalg.eigvalsh(H).min() > 0


def test_H_star_derivatives_match_autodiff(rng):
    for p, q, *_ in _cases(rng, 10):
        Hs, dHs = generalized_inertia_and_derivatives(p, q)
        Hs_ad = generalized_inertia(p, InitializeAutoDiff(q).ravel())
        G = ExtractGradient(Hs_ad.ravel()).reshape(4, 4, 3)
        assert np.allclose(np.moveaxis(G, 2, 0), dHs, atol=1e-10)
        assert np.allclose(Hs, generalized_inertia(p, q), atol=1e-12)
        _, dH, *_ = reduced_terms(p, q)
        H_ad = mass_matrix(p, InitializeAutoDiff(q).ravel())
        GH = ExtractGradient(H_ad.ravel()).reshape(3, 3, 3)
        assert np.allclose(np.moveaxis(GH, 2, 0), dH, atol=1e-10)


def test_Hdot_minus_2C_is_skew(rng):
    for p, q, qd, _, h in _cases(rng):
        for hcm in (0.0, h):
            N = mass_matrix_dot(p, q, qd) - 2 * coriolis_matrix(p, q, qd, hcm)
            assert np.allclose(N, -N.T, atol=1e-9)
            assert qd @ N @ qd == pytest.approx(0.0, abs=1e-9)


def test_state_rates_equals_reference_forward_dynamics(rng):
    for p, q, qd, tau, h in _cases(rng):
        for hcm in (0.0, h):
            th0d, qdd = state_rates(p, q, qd, tau, hcm)
            assert np.allclose(qdd, forward_dynamics(p, q, qd, tau, hcm), rtol=1e-10, atol=1e-12)
            assert np.allclose(inverse_dynamics(p, q, qd, qdd, hcm), tau, rtol=1e-9, atol=1e-9)


def test_reduced_dynamics_equal_full_lagrangian_with_momentum(rng):
    """Routh reduction check: solve the 4-dof Euler-Lagrange equations of T = 1/2 v^T H* v,
    v = [theta0', q'], with theta0' fixed by the momentum, and compare q''."""
    for p, q, qd, tau, h in _cases(rng):
        Hs, dHs = generalized_inertia_and_derivatives(p, q)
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


def test_kinetic_energy_matches_generalized_inertia(rng):
    for p, q, qd, _, h in _cases(rng, 10):
        Hs = generalized_inertia(p, q)
        th0d = (h - Hs[0, 1:] @ qd) / Hs[0, 0]
        v = np.concatenate([[th0d], qd])
        assert kinetic_energy(p, q, qd, h) == pytest.approx(0.5 * v @ Hs @ v, rel=1e-12)
