"""Laguerre MPC design, Sections 3.2.1-3.2.5, against the thesis's numbers."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from pydrake.systems.controllers import LinearQuadraticRegulator
from scipy.integrate import quad_vec
from scipy.special import eval_laguerre

from ffsms_drake.control.gains import pd_gains, pid_gains
from ffsms_drake.mpc.design import (
    augment,
    design_laguerre_mpc,
    dominant_lqr_pole,
    error_model,
)


def msd_model(R=1e-6):
    """Eq. (3-53), Eq. (3-54): m = 10 kg, b = 5 N s/m, k = 5 N/m; Q = C^T C."""
    A_m = np.array([[0.0, 1.0], [-0.5, -0.5]])
    B_m = np.array([[0.0], [0.1]])
    A, B, C = augment(A_m, B_m, [[1.0, 0.0]])
    return A, B, C.T @ C, R


def ffsms_model(kp=None, kd=None):
    """Eq. (4-10), Eq. (4-11) with the PD gains of Eq. (4-29)."""
    if kp is None:
        kp, kd = pd_gains(7.532, 0.7)
    A, B, C = augment(*error_model(kp, kd))
    return A, B, C.T @ C, 1e-6


# -- gains and models ------------------------------------------------------


def test_pd_and_pid_gains_are_those_of_reading_notes_section_2():
    kp, kd = pd_gains(7.532, 0.7)
    assert kp == pytest.approx(56.7310, abs=5e-5)
    assert kd == pytest.approx(10.5448, abs=5e-5)
    KP, KI, KD = pid_gains(7.532, 0.7)
    assert KP == pytest.approx(136.1545, abs=5e-5)
    assert KI == pytest.approx(427.2981, abs=5e-5)
    assert KD == pytest.approx(18.0768, abs=5e-5)
    # Eq. (4-33) places the poles at -omega_n and at the PD pair.
    roots = np.roots([1.0, KD, KP, KI])
    ref = np.roots(np.polymul([1.0, 7.532], [1.0, 2 * 0.7 * 7.532, 7.532**2]))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(ref), rtol=1e-9)


def test_error_model_and_augmentation_match_eq_4_11():
    A, B, C = augment(*error_model(3.0, 2.0))
    np.testing.assert_array_equal(A, [[0, 1, 0], [-3, -2, 0], [1, 0, 0]])
    np.testing.assert_array_equal(B, [[0], [-1], [0]])
    np.testing.assert_array_equal(C, [[0, 0, 1]])


def test_augment_multi_output():
    A_m = np.diag([-1.0, -2.0])
    A, B, C = augment(A_m, np.eye(2), np.eye(2))
    assert A.shape == (4, 4) and B.shape == (4, 2) and C.shape == (2, 4)
    np.testing.assert_array_equal(A[2:, :2], np.eye(2))
    np.testing.assert_array_equal(C, np.hstack([np.zeros((2, 2)), np.eye(2)]))


# -- dominant LQR pole -----------------------------------------------------


def test_dominant_lqr_pole_msd_is_2_3075():
    A, B, Q, R = msd_model()
    assert dominant_lqr_pole(A, B, Q, R) == pytest.approx(2.3075, abs=5e-5)
    # independently, from scipy's Riccati solver: poles -2.3075 +- 4.0431i, -4.6145
    P = scipy.linalg.solve_continuous_are(A, B, Q, np.array([[R]]))
    poles = np.linalg.eigvals(A - B @ (B.T @ P) / R)
    poles = poles[np.lexsort((poles.imag, poles.real))]
    np.testing.assert_allclose(poles, [-4.6145, -2.3075 - 4.0431j, -2.3075 + 4.0431j], atol=5e-5)
    assert dominant_lqr_pole(A, B, Q, R) == pytest.approx(-poles.real.max(), rel=1e-10)


def test_dominant_lqr_pole_ffsms_is_5_5110():
    assert dominant_lqr_pole(*ffsms_model()) == pytest.approx(5.5110, abs=5e-5)
    # with the rounded gains the thesis prints, p would be 5.5102 (docs/thesis-notes.md Section 3)
    assert dominant_lqr_pole(*ffsms_model(56.73, 10.54)) == pytest.approx(5.5102, abs=5e-5)


# -- the thesis's designs --------------------------------------------------


def test_msd_design_reproduces_section_3_4():
    A, B, Q, R = msd_model()
    d = design_laguerre_mpc(A, B, Q, R, dominant_lqr_pole(A, B, Q, R), 10, 10.0)
    np.testing.assert_allclose(d.K[0], [410.07, 86.00, 960.12], rtol=5e-4)
    np.testing.assert_allclose(
        d.closed_loop_poles(), [-4.61, -2.24 - 3.97j, -2.24 + 3.97j], atol=0.005
    )


def test_msd_with_the_printed_R_1e_5_does_not_give_the_printed_gains():
    # docs/thesis-notes.md Section 3 says R = 1e-5 gives p = 1.562 and K = [195.13, 57.47, 320.26];
    # that K is the one for R = 1e-5 with p = 2.3075 (the R = 1e-6 pole). With its
    # own p = 1.562 it is [191.33, 57.43, 308.75]. Neither is the printed gain.
    A, B, Q, _ = msd_model()
    p = dominant_lqr_pole(A, B, Q, 1e-5)
    assert p == pytest.approx(1.562, abs=5e-4)
    K_own = design_laguerre_mpc(A, B, Q, 1e-5, p, 10, 10.0).K[0]
    K_notes = design_laguerre_mpc(A, B, Q, 1e-5, 2.3075, 10, 10.0).K[0]
    np.testing.assert_allclose(K_own, [191.33, 57.43, 308.75], rtol=5e-4)
    np.testing.assert_allclose(K_notes, [195.13, 57.47, 320.26], rtol=5e-4)
    for K in (K_own, K_notes):
        assert np.abs(K / [410.07, 86.00, 960.12] - 1).max() > 0.3


def test_ffsms_design_reproduces_eq_4_32():
    A, B, Q, R = ffsms_model()
    d = design_laguerre_mpc(A, B, Q, R, dominant_lqr_pole(A, B, Q, R), 10, 6.0)
    np.testing.assert_allclose(d.K[0], [-153.99, -9.97, -1000.1], rtol=5e-4)
    np.testing.assert_allclose(d.K[0], [-153.99, -9.970, -1000.06], rtol=5e-5)


def test_p_none_means_dominant_lqr_pole():
    A, B, Q, R = ffsms_model()
    d = design_laguerre_mpc(A, B, Q, R, None, 10, 6.0)
    assert d.p == (dominant_lqr_pole(A, B, Q, R),)


# -- exactness of Phi, Omega, Psi ------------------------------------------


def _L_closed(tau, p, N):
    return np.sqrt(2 * p) * np.exp(-p * tau) * eval_laguerre(np.arange(N), 2 * p * tau)


@pytest.mark.parametrize("tau", [0.0, 0.01, 0.7, 3.0, 10.0])
def test_phi_is_the_convolution_of_eq_3_20(tau):
    A, B, Q, R = msd_model()
    p, N = 2.3075, 10
    d = design_laguerre_mpc(A, B, Q, R, p, N, 10.0)
    if tau == 0.0:
        np.testing.assert_array_equal(d.Phi(0.0), np.zeros((N, 3)))
        return

    def integrand(g):  # exp(A (tau - g)) B L(g)^T, from the closed-form L
        return scipy.linalg.expm(A * (tau - g)) @ B @ _L_closed(g, p, N)[None, :]

    ref, _ = quad_vec(integrand, 0.0, tau, epsabs=1e-14, epsrel=1e-13)
    np.testing.assert_allclose(d.Phi(tau).T, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("tau", [0.2, 1.5, 6.0])
def test_phi_satisfies_wangs_algebraic_relation_3_22(tau):
    A, B, Q, R = ffsms_model()
    p, N = 5.511, 10
    d = design_laguerre_mpc(A, B, Q, R, p, N, 6.0)
    from ffsms_drake.mpc import laguerre

    PhiT = d.Phi(tau).T
    Ap = laguerre.A_p(p, N)
    lhs = A @ PhiT - PhiT @ Ap.T
    rhs = -B @ _L_closed(tau, p, N)[None, :] + scipy.linalg.expm(A * tau) @ B @ laguerre.L0(p, N)[None, :]
    np.testing.assert_allclose(lhs, rhs, atol=1e-10 * np.abs(rhs).max())


@pytest.mark.parametrize("model, Tp", [(msd_model, 10.0), (ffsms_model, 6.0)])
def test_omega_psi_match_adaptive_quadrature_to_1e_9(model, Tp):
    A, B, Q, R = model()
    d = design_laguerre_mpc(A, B, Q, R, None, 10, Tp)

    def integrand(tau):
        P = d.Phi(tau)
        eA = scipy.linalg.expm(A * tau)
        return np.concatenate([(P @ Q @ P.T).ravel(), (P @ Q @ eA).ravel(), (eA.T @ Q @ eA).ravel()])

    val, err = quad_vec(integrand, 0.0, Tp, epsabs=0.0, epsrel=1e-13, limit=4000)
    Om = val[:100].reshape(10, 10) + R * np.eye(10)  # Eq. (3-27)
    Ps = val[100:130].reshape(10, 3)
    Gx = val[130:].reshape(3, 3)
    assert err < 1e-11 * np.abs(val).max()
    for got, ref in ((d.Omega, Om), (d.Psi, Ps), (d.Gx, Gx)):
        assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()


def test_j_min_is_the_cost_of_eq_3_26_at_the_optimum():
    A, B, Q, R = ffsms_model()
    d = design_laguerre_mpc(A, B, Q, R, None, 10, 6.0)
    x = np.array([0.3, -2.0, 0.01])

    def J(eta):  # Eq. (3-26) by quadrature of the predicted trajectory
        def integrand(tau):
            xt = scipy.linalg.expm(A * tau) @ x + d.Phi(tau).T @ eta
            return xt @ Q @ xt

        val, _ = quad_vec(integrand, 0.0, d.Tp, epsabs=0.0, epsrel=1e-12, limit=2000)
        return float(val) + eta @ d.R_L @ eta

    eta = d.eta(x)
    assert d.J_min(x) == pytest.approx(J(eta), rel=1e-8)
    rng = np.random.default_rng(3)
    delta = 1e-3 * rng.standard_normal(10) * np.abs(eta).max()
    assert J(eta + delta) > J(eta)
    np.testing.assert_allclose(d.Omega @ eta, -d.Psi @ x, rtol=1e-10, atol=1e-12)  # Eq. (3-28)


def test_udot_is_L0_eta_and_minus_K_x():
    A, B, Q, R = msd_model()
    d = design_laguerre_mpc(A, B, Q, R, None, 10, 10.0)
    x = np.array([0.1, -0.2, 0.5])
    np.testing.assert_allclose(d.udot(x), d.L0 @ d.eta(x), rtol=1e-12)
    np.testing.assert_allclose(d.udot(x), -d.K @ x, rtol=1e-12)
    np.testing.assert_array_equal(d.R_L, R * np.eye(10))  # Eq. (3-25)


# -- multi-input -----------------------------------------------------------


def test_decoupled_two_input_design_equals_the_two_siso_designs():
    A1, B1, Q1, _ = msd_model()
    A2, B2, Q2, _ = ffsms_model()
    A = scipy.linalg.block_diag(A1, A2)
    B = scipy.linalg.block_diag(B1, B2)
    Q = scipy.linalg.block_diag(Q1, Q2)
    d = design_laguerre_mpc(A, B, Q, [1e-6, 2e-6], (2.3, 5.5), (10, 7), 6.0)
    d1 = design_laguerre_mpc(A1, B1, Q1, 1e-6, 2.3, 10, 6.0)
    d2 = design_laguerre_mpc(A2, B2, Q2, 2e-6, 5.5, 7, 6.0)
    assert d.L0.shape == (2, 17) and d.K.shape == (2, 6)
    np.testing.assert_array_equal(d.L0[0, 10:], 0.0)
    np.testing.assert_array_equal(d.L0[1, :10], 0.0)
    np.testing.assert_allclose(d.K[0, :3], d1.K[0], rtol=1e-9)
    np.testing.assert_allclose(d.K[1, 3:], d2.K[0], rtol=1e-9)
    assert np.abs(d.K[0, 3:]).max() < 1e-9 * np.abs(d.K).max()
    np.testing.assert_allclose(np.diag(d.R_L), [1e-6] * 10 + [2e-6] * 7)


def test_coupled_two_input_omega_matches_quadrature():
    rng = np.random.default_rng(7)
    A_m = np.array([[0.0, 1.0, 0.0, 0.0], [-4.0, -1.0, 0.5, 0.0],
                    [0.0, 0.0, 0.0, 1.0], [0.3, 0.0, -2.0, -0.8]])
    B_m = rng.standard_normal((4, 2))
    C_m = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    A, B, C = augment(A_m, B_m, C_m)
    Q = C.T @ C
    d = design_laguerre_mpc(A, B, Q, [1e-3, 1e-2], (1.5, 3.0), (4, 6), 4.0)

    def integrand(tau):
        P = d.Phi(tau)
        return np.concatenate([(P @ Q @ P.T).ravel(), (P @ Q @ scipy.linalg.expm(A * tau)).ravel()])

    val, _ = quad_vec(integrand, 0.0, 4.0, epsabs=0.0, epsrel=1e-13, limit=4000)
    Om = val[:100].reshape(10, 10) + d.R_L
    Ps = val[100:].reshape(10, 6)
    assert np.abs(d.Omega - Om).max() <= 1e-9 * np.abs(Om).max()
    assert np.abs(d.Psi - Ps).max() <= 1e-9 * np.abs(Ps).max()


# -- Wang's limit: K_mpc -> K_lqr ------------------------------------------


@pytest.mark.parametrize("model, final", [(msd_model, 1e-4), (ffsms_model, 1e-5)])
def test_gain_converges_to_lqr_as_N_and_Tp_grow(model, final):
    A, B, Q, R = model()
    K_lqr, _ = LinearQuadraticRegulator(A, B, Q, np.array([[R]]))
    p = dominant_lqr_pole(A, B, Q, R)
    errs = [
        np.linalg.norm(design_laguerre_mpc(A, B, Q, R, p, N, Tp).K - K_lqr) / np.linalg.norm(K_lqr)
        for N, Tp in ((2, 2.0), (4, 5.0), (8, 10.0), (12, 20.0), (16, 40.0), (24, 40.0))
    ]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[0] > 0.3 and errs[-1] < final, errs


# -- the design object and its errors ---------------------------------------


def test_design_is_frozen_and_read_only():
    d = design_laguerre_mpc(*msd_model(), 2.3, 4, 5.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.K = np.zeros((1, 3))
    with pytest.raises(ValueError, match="read-only"):
        d.Omega[0, 0] = 1.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(A=np.eye(3)[:2]), "A must be square"),
    (dict(B=np.ones((2, 1))), "B must have 3 rows"),
    (dict(Q=np.ones((2, 2))), r"Q must have shape \(3, 3\)"),
    (dict(Q=np.array([[0, 1, 0], [0, 0, 0], [0, 0, 1.0]])), "Q must be symmetric"),
    (dict(Q=-np.eye(3)), "Q must be positive semi-definite"),
    (dict(R=0.0), "R must be positive definite"),
    (dict(R=-1e-6), "R must be positive definite"),
    (dict(R=[1e-6, 1e-6]), "R must have 1 diagonal entries"),
    (dict(p=0.0), "p must be positive"),
    (dict(p=-2.0), "p must be positive"),
    (dict(p=(1.0, 2.0)), r"p must have one entry per input \(1\)"),
    (dict(N=0), "N must be >= 1"),
    (dict(N=2.5), "N must be an integer"),
    (dict(Tp=0.0), "Tp must be positive"),
    (dict(Tp=float("inf")), "Tp must be positive"),
])
def test_bad_input_names_the_argument(kwargs, match):
    A, B, Q, R = msd_model()
    args = dict(A=A, B=B, Q=Q, R=R, p=2.3, N=10, Tp=10.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        design_laguerre_mpc(**args)


def test_non_diagonal_R_rejected():
    A = np.zeros((2, 2))
    with pytest.raises(ValueError, match="R must be diagonal"):
        design_laguerre_mpc(A, np.eye(2), np.eye(2), [[1.0, 0.1], [0.1, 1.0]], 1.0, 2, 1.0)


def test_pd_gains_reject_bad_input():
    with pytest.raises(ValueError, match="omega_n must be positive"):
        pd_gains(0.0, 0.7)
    with pytest.raises(ValueError, match="zeta must be positive"):
        pid_gains(7.0, -0.1)
    with pytest.raises(ValueError, match="kp must be a finite scalar"):
        error_model(float("nan"), 1.0)
