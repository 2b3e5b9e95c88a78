"""Laguerre network of Eq. (3-14)."""

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.special import eval_laguerre

from ffsms_drake.mpc import laguerre


def test_generator_and_initial_condition_are_those_of_eq_3_14():
    Ap = laguerre.A_p(2.0, 4)
    expected = np.array([
        [-2.0, 0.0, 0.0, 0.0],
        [-4.0, -2.0, 0.0, 0.0],
        [-4.0, -4.0, -2.0, 0.0],
        [-4.0, -4.0, -4.0, -2.0],
    ])
    np.testing.assert_array_equal(Ap, expected)
    np.testing.assert_allclose(laguerre.L0(2.0, 4), np.full(4, 2.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("p, N", [(0.5, 6), (2.3075, 10), (5.511, 12)])
def test_network_equals_the_closed_form_laguerre_functions(p, N):
    # l_k(t) = sqrt(2p) exp(-p t) Lag_{k-1}(2 p t): an independent formula.
    t = np.array([0.0, 0.03, 0.4, 1.7, 6.0])
    got = laguerre.L(t, p, N)
    k = np.arange(N)
    ref = np.sqrt(2 * p) * np.exp(-p * t)[:, None] * eval_laguerre(k[None, :], 2 * p * t[:, None])
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("p, N", [(0.7, 5), (2.3075, 10), (5.511, 10)])
def test_orthonormal_on_zero_to_infinity(p, N):
    # Eq. (3-8) from the Lyapunov equation ...
    np.testing.assert_allclose(laguerre.gram(p, N), np.eye(N), atol=1e-12)

    # ... and by adaptive quadrature of the closed form (independent of expm).
    def outer(t):
        l = np.sqrt(2 * p) * np.exp(-p * t) * eval_laguerre(np.arange(N), 2 * p * t)
        return np.outer(l, l)

    G, _ = quad_vec(outer, 0.0, np.inf, epsabs=1e-13, epsrel=1e-13)
    np.testing.assert_allclose(G, np.eye(N), atol=1e-9)


def test_scalar_and_vector_time():
    assert laguerre.L(0.3, 1.0, 3).shape == (3,)
    assert laguerre.L([0.1, 0.2], 1.0, 3).shape == (2, 3)
    np.testing.assert_allclose(laguerre.L(0.0, 1.0, 3), laguerre.L0(1.0, 3))


@pytest.mark.parametrize("p, N, match", [
    (0.0, 3, "p must be positive"),
    (-1.0, 3, "p must be positive"),
    (float("nan"), 3, "p must be positive"),
    (1.0, 0, "N must be an integer >= 1"),
    (1.0, 2.5, "N must be an integer >= 1"),
    (1.0, True, "N must be an integer >= 1"),
    ("a", 3, "p must be a positive number"),
])
def test_bad_arguments_are_named(p, N, match):
    with pytest.raises(ValueError, match=match):
        laguerre.A_p(p, N)


def test_negative_time_rejected():
    with pytest.raises(ValueError, match="t must be finite and >= 0"):
        laguerre.L(-0.1, 1.0, 3)
