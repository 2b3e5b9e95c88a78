"""The flexible MPC's math: the exact hold discretisation, the condensed prediction, its QP against
known solutions, and the AutoDiffXd linearisation against Drake's own."""

from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from pydrake.systems.framework import OutputPortSelection
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from ffsms_drake.model.flexible_joints import JointFlexibility
from ffsms_drake.model.flexible_links import LinkFlexibility
from ffsms_drake.model.model_file import read_model_text
from ffsms_drake.mpc.flexible_mpc import (
    FlexibleMPC,
    FlexibleMPCSettings,
    discretise_affine,
    linearise_dynamics,
    prediction_matrices,
)
from ffsms_drake.systems.flexible_plant import FlexiblePlant

ROOT = Path(__file__).resolve().parents[2]


def test_the_hold_discretisation_of_a_double_integrator_is_the_textbook_one():
    dt, c = 0.25, 3.0
    A_d, B_d, c_d = discretise_affine(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                      np.array([0.0, c]), dt)
    np.testing.assert_allclose(A_d, [[1.0, dt], [0.0, 1.0]], atol=1e-14)
    np.testing.assert_allclose(B_d[:, 0], [dt**2 / 2, dt], atol=1e-14)
    np.testing.assert_allclose(c_d, [c * dt**2 / 2, c * dt], atol=1e-14)


def test_the_condensed_prediction_is_the_rollout():
    rng = np.random.default_rng(3)
    A_d, B_d, c_d, C = rng.normal(size=(4, 4)) * 0.5, rng.normal(size=(4, 2)), rng.normal(size=4), rng.normal(size=(3, 4))
    N = 5
    W = rng.normal(size=(N, 2))
    G, s = prediction_matrices(A_d, B_d, c_d, C, N)
    z, ys = np.zeros(4), []
    for k in range(N):
        z = A_d @ z + B_d @ W[k] + c_d
        ys.append(C @ z)
    np.testing.assert_allclose(G @ W.reshape(-1) + s, np.concatenate(ys), rtol=1e-12, atol=1e-12)


def _settings(N, n, r=1e-2, tau_max=None):
    return FlexibleMPCSettings(dt=1.0, N=N, q_position=(1.0,), q_rate=(1.0,), q_deflection_rate=1.0,
                               r_rate=(r,) * n, tau_max=tau_max)


def test_one_sample_one_input_has_the_scalar_optimum_and_its_clip():
    # min q (g w + s - r)^2 + R w^2: w = q g (r - s) / (q g^2 + R); a bound clips a 1-D convex optimum
    g, s, r, q, R = 2.0, 0.5, 3.0, 4.0, 0.1
    w_y = np.sqrt([q, 0.0, 0.0])  # the one output weighted (position); rate and deflection rows unused
    G = np.array([[g], [0.0], [0.0]])
    mpc = FlexibleMPC(_settings(1, 1, R), 1)
    W, constrained = mpc.solve(G, np.array([s, 0, 0]), np.array([r, 0, 0]), w_y, np.zeros(1))
    assert not constrained and W[0, 0] == pytest.approx(q * g * (r - s) / (q * g**2 + R), rel=1e-12)
    mpc = FlexibleMPC(_settings(1, 1, R, tau_max=(1.0,)), 1)
    W, constrained = mpc.solve(G, np.array([s, 0, 0]), np.array([r, 0, 0]), w_y, np.array([0.4]))
    assert constrained and W[0, 0] == pytest.approx(0.6, abs=1e-7)  # u_0 + w = the limit 1


def test_the_bounded_qp_matches_scipys_bounded_least_squares():
    rng = np.random.default_rng(7)
    N, n, ny = 4, 2, 3
    G, s, r = rng.normal(size=(N * ny, N * n)), rng.normal(size=N * ny), 5.0 * rng.normal(size=N * ny)
    w_y, u_0, lim = np.array([1.0, 0.5, 0.2]), np.array([0.3, -0.2]), (0.8, 0.5)
    mpc = FlexibleMPC(_settings(N, n, 0.05, tau_max=lim), n)
    W, constrained = mpc.solve(G, s, r, w_y, u_0)
    assert constrained
    # the same problem as bounded least squares, solved by scipy (trust-region reflective)
    Wy = np.tile(w_y, N)
    Dm = np.eye(N) - np.eye(N, k=-1)
    A = np.vstack([Wy[:, None] * G, np.kron(Dm, np.sqrt(0.05) * np.eye(n))])
    b = np.concatenate([Wy * (r - s), np.zeros(N * n)])
    hi = np.tile(lim, N) - np.tile(u_0, N)
    ref = scipy.optimize.lsq_linear(A, b, bounds=(-np.tile(lim, N) - np.tile(u_0, N), hi), tol=1e-14).x
    np.testing.assert_allclose(W.reshape(-1), ref, atol=1e-6)
    assert np.any(np.isclose(W.reshape(-1), hi, atol=1e-9))  # a limit is active


@pytest.mark.parametrize("mode", ["planar", "spatial"])
def test_the_autodiff_linearisation_is_drakes_first_order_taylor_approximation(mode):
    name, n = ("planar4", 4) if mode == "planar" else ("spatial7", 7)
    text = read_model_text(ROOT / "scenarios" / "robots" / f"{name}.urdf")
    links = LinkFlexibility(("link2",), (2e3,), (1.0,), 2)
    fp = FlexiblePlant(text, mode=mode, end_effector=("end_effector", [0, 0, 0]),
                       joints=JointFlexibility((1e4,) * n, (5.0,) * n, (1e-4,) * n, (100.0,) * n), links=links)
    plant = fp.plant
    rng = np.random.default_rng(1)
    ctx = plant.CreateDefaultContext()
    x = plant.GetPositionsAndVelocities(ctx) + 0.3 * rng.normal(size=plant.num_multibody_states())
    plant.SetPositionsAndVelocities(ctx, x)
    x = plant.GetPositionsAndVelocities(ctx)
    u = rng.normal(size=plant.num_velocities())
    plant_ad = plant.ToAutoDiffXd()
    A, B, f = linearise_dynamics(plant_ad, plant_ad.CreateDefaultContext(), x, u)
    port = plant.get_applied_generalized_force_input_port()
    port.FixValue(ctx, u)
    taylor = FirstOrderTaylorApproximation(plant, ctx, input_port_index=port.get_index(),
                                           output_port_index=OutputPortSelection.kNoOutput)
    np.testing.assert_allclose(A, taylor.A(), rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(B, taylor.B(), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(f, taylor.A() @ x + taylor.B() @ u + taylor.f0(), rtol=1e-10, atol=1e-8)
    assert np.abs(A).max() > 1e3  # the springs are in it
