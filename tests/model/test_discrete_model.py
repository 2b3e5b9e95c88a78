"""The discrete-time FFSMS model of the estimators: one RK4 sample, its AutoDiffXd Jacobians, h(x).

References independent of the model's own scalar code: ``ReducedModel.rates`` integrated by
scipy's DOP853 at tight tolerances, the analytic plant's derivatives and its Drake simulation,
``signals.measured_from_state``, central finite differences and complex steps.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.integrate import solve_ivp

from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.kinematics import momentum_terms
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.model.signals import MEASURED_NAMES, measured_from_state
from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant
from tests.helpers import multibody_measured, random_parameters, thesis_multibody

TS = 1.0 / 1024
X0 = np.array([0.1, 0.4, -0.8, 0.6, 0.3, -0.2, 0.5])  # theta0, q, q'
U0 = np.array([5.0, -3.0, 2.0])  # N m: about 0.56 rad of motion in 1 s


def _reference(params, x0, u, T, h_cm=0.0):
    """x(T) from ReducedModel.rates, Eq. (2-28) and Eq. (2-56), by DOP853 at rtol 1e-13."""
    model = ReducedModel(params)

    def rhs(_, x):
        th0d, *qdd = model.rates(x[1:4].tolist(), x[4:7].tolist(), list(u), h_cm)
        return [th0d, x[4], x[5], x[6], *qdd]

    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-13, atol=1e-15)
    assert sol.success
    return sol.y[:, -1]


def _run(model, x0, u, n):
    x = np.array(x0, dtype=float)
    for _ in range(n):
        x = model.f(x, u)
    return x


def _random_state(rng, with_disturbance=False):
    x = np.concatenate([rng.uniform(-np.pi, np.pi, 4), rng.normal(scale=0.5, size=3)])
    return np.concatenate([x, rng.normal(size=3)]) if with_disturbance else x


# -- (1) f against the continuous plant -----------------------------------------------------


@pytest.mark.parametrize("h_cm", [0.0, 2.0])
def test_one_step_and_one_second_agree_with_the_integrated_reduced_dynamics(nominal, h_cm):
    """At Ts = 1/1024 the RK4 error is at rounding: measured 0 for one step and 3e-15 over 1 s."""
    model = DiscreteFFSMSModel(nominal, TS, h_cm=h_cm)
    assert np.abs(model.f(X0, U0) - _reference(nominal, X0, U0, TS, h_cm)).max() < 1e-14
    ref = _reference(nominal, X0, U0, 1.0, h_cm)
    assert np.abs(ref - X0).max() > 0.3  # the arm moves: the check is not vacuous
    assert np.abs(_run(model, X0, U0, 1024) - ref).max() < 1e-13


def test_rk4_has_order_four_when_ts_is_halved(nominal):
    """Over 1 s the error falls 16-fold per halving of Ts (global order 4), over one sample
    32-fold (local order 5): measured 16.05, 16.02 and 31.6, 31.8."""
    ref = _reference(nominal, X0, U0, 1.0)
    glob = [np.abs(_run(DiscreteFFSMSModel(nominal, 1.0 / n), X0, U0, n) - ref).max()
            for n in (16, 32, 64)]
    local = [np.abs(DiscreteFFSMSModel(nominal, 1.0 / n).f(X0, U0)
                    - _reference(nominal, X0, U0, 1.0 / n)).max() for n in (16, 32, 64)]
    for errs, ratio in ((glob, 16.0), (local, 32.0)):
        got = np.array(errs[:-1]) / np.array(errs[1:])
        assert np.all(np.abs(got / ratio - 1.0) < 0.06), (errs, got)


def test_substeps_are_rk4_steps_of_ts_over_substeps(nominal):
    fine = DiscreteFFSMSModel(nominal, TS / 4)
    assert np.array_equal(DiscreteFFSMSModel(nominal, TS, substeps=4).f(X0, U0), _run(fine, X0, U0, 4))


def test_state_layout_is_the_analytic_plants(rng):
    """rates(x, u) equals the plant's derivatives of its continuous state (theta0, q, q')."""
    for _ in range(5):
        p, x, u, h_cm = random_parameters(rng), _random_state(rng), rng.normal(size=3), rng.normal()
        plant = AnalyticFFSMSPlant(p, h_cm)
        ctx = plant.CreateDefaultContext()
        ctx.SetContinuousState(x)
        plant.get_input_port(0).FixValue(ctx, u)
        xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
        assert np.allclose(DiscreteFFSMSModel(p, TS, h_cm=h_cm).rates(x, u), xdot, rtol=0, atol=1e-14)


def test_samples_follow_a_drake_simulation_of_the_analytic_plant(nominal):
    """64 samples (1/16 s) against the plant under Drake's error-controlled RK5 at 1e-13."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(AnalyticFFSMSPlant(nominal))
    src = builder.AddSystem(ConstantVectorSource(U0))
    builder.Connect(src.get_output_port(), plant.GetInputPort("tau"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ResetIntegratorFromFlags(sim, "runge_kutta5", 1e-3)
    sim.get_mutable_integrator().set_target_accuracy(1e-13)
    ctx = sim.get_mutable_context()
    plant.GetMyMutableContextFromRoot(ctx).SetContinuousState(X0)
    sim.AdvanceTo(64 * TS)
    x_sim = plant.GetMyContextFromRoot(ctx).get_continuous_state_vector().CopyToVector()
    assert np.abs(_run(DiscreteFFSMSModel(nominal, TS), X0, U0, 64) - x_sim).max() < 1e-11


# -- (2) h against the plant's measured output ------------------------------------------------


def test_h_is_the_plants_measured_output(rng):
    for _ in range(20):
        p, x, h_cm = random_parameters(rng), _random_state(rng), rng.normal(scale=2.0)
        model = DiscreteFFSMSModel(p, TS, h_cm=h_cm)
        y = model.h(x)
        assert y.shape == (model.n_y,) == (len(MEASURED_NAMES),)
        # one implementation with the analytic plant (bit for bit), checked against MultibodyPlant
        assert np.array_equal(y, measured_from_state(p, x[0], x[1:4], x[4:7], h_cm))
        np.testing.assert_allclose(y, multibody_measured(thesis_multibody(p), x[0], x[1:4], x[4:7], h_cm),
                                   rtol=0, atol=1e-12)
        # with a disturbance state h ignores d
        xd = np.concatenate([x, rng.normal(size=3)])
        assert np.array_equal(DiscreteFFSMSModel(p, TS, h_cm=h_cm, with_disturbance=True).h(xd), y)


# -- (3) the Jacobians --------------------------------------------------------------------


def _central(fun, z, eps):
    cols = []
    for j in range(z.size):
        dz = np.zeros_like(z)
        dz[j] = eps * max(1.0, abs(z[j]))
        cols.append((fun(z + dz) - fun(z - dz)) / (2 * dz[j]))
    return np.array(cols).T


def _complex_step(fun, z, eps=1e-30):
    """d fun / dz by complex steps through the model's scalar code (the same lines take complex)."""
    cols = []
    for j in range(z.size):
        zc = z.astype(complex)
        zc[j] += 1j * eps
        cols.append(np.imag(np.array(fun(zc.tolist()))) / eps)
    return np.array(cols).T


def _check_jacobians(model, x, u):
    nx = model.n_x
    F, G, H = model.F(x, u), model.G(x, u), model.H(x)
    assert F.shape == (nx, nx) and G.shape == (nx, 3) and H.shape == (14, nx)
    # central differences: f is nearly linear in u (G ~ Ts H^-1), so u takes a larger step to
    # keep rounding (eps |f| / step) well below G
    F_fd = _central(lambda z: model.f(z, u), x, 1e-6)
    G_fd = _central(lambda v: model.f(x, v), u, 1e-3)
    H_fd = _central(model.h, x, 1e-6)
    for J, J_fd in ((F, F_fd), (G, G_fd), (H, H_fd)):
        assert np.abs(J - J_fd).max() < 1e-7 * np.abs(J).max()
    # complex steps are exact to rounding: an independent check of the AutoDiffXd seeds
    FG_cs = _complex_step(lambda z: model._step(z[:nx], z[nx:]), np.concatenate([x, u]))
    H_cs = _complex_step(model._output, x)
    np.testing.assert_allclose(F, FG_cs[:, :nx], rtol=0, atol=1e-14 * np.abs(F).max())
    np.testing.assert_allclose(G, FG_cs[:, nx:], rtol=0, atol=1e-14 * np.abs(G).max())
    np.testing.assert_allclose(H, H_cs, rtol=0, atol=1e-14 * np.abs(H).max())


@pytest.mark.parametrize("with_disturbance", [False, True])
def test_jacobians_equal_finite_differences_and_complex_steps(rng, with_disturbance):
    for _ in range(3):
        p, h_cm = random_parameters(rng), rng.normal()
        model = DiscreteFFSMSModel(p, 1.0 / 64, h_cm=h_cm, with_disturbance=with_disturbance,
                                   substeps=2)
        _check_jacobians(model, _random_state(rng, with_disturbance), rng.normal(scale=5.0, size=3))


def test_jacobian_cache_follows_the_point_and_hands_out_copies(nominal, rng):
    model = DiscreteFFSMSModel(nominal, TS)
    x1, x2, u = _random_state(rng), _random_state(rng), rng.normal(size=3)
    F1, G1 = model.F(x1, u), model.G(x1, u)
    F1[:] = 0.0  # a caller's edit must not reach the cache
    assert np.array_equal(model.F(x1, u), DiscreteFFSMSModel(nominal, TS).F(x1, u))
    G2 = model.G(x2, u)  # a new point: a new pass
    assert np.array_equal(G2, DiscreteFFSMSModel(nominal, TS).G(x2, u))
    assert not np.array_equal(G1, G2)
    assert np.array_equal(model.G(x1, u + 1.0), DiscreteFFSMSModel(nominal, TS).G(x1, u + 1.0))


# -- (4) the disturbance state ----------------------------------------------------------------


def test_disturbance_state_is_a_constant_added_to_the_torque(nominal, rng):
    plain = DiscreteFFSMSModel(nominal, TS)
    aug = DiscreteFFSMSModel(nominal, TS, with_disturbance=True)
    assert (plain.n_x, aug.n_x, aug.n_u, aug.n_y) == (7, 10, 3, 14)
    for _ in range(5):
        x, d, u = _random_state(rng), rng.normal(scale=3.0, size=3), rng.normal(size=3)
        xd = np.concatenate([x, d])
        nxt = aug.f(xd, u)
        assert np.array_equal(nxt[:7], plain.f(x, u + d)) and np.array_equal(nxt[7:], d)
        F = aug.F(xd, u)
        assert np.array_equal(F[7:, 7:], np.eye(3)) and np.array_equal(F[7:, :7], np.zeros((3, 7)))
        # d enters as u does: df/dd = df/du
        np.testing.assert_allclose(F[:7, 7:], aug.G(xd, u)[:7], rtol=0, atol=1e-18)
        np.testing.assert_allclose(F[:7, :7], plain.F(x, u + d), rtol=0, atol=1e-15)
        assert np.array_equal(aug.G(xd, u)[7:], np.zeros((3, 3)))
        assert np.array_equal(aug.H(xd)[:, 7:], np.zeros((14, 3)))


# -- (5) angular momentum ---------------------------------------------------------------------


def test_with_momentum_theta0_drifts_at_h_over_D(nominal):
    h_cm, q = 1.5, np.array([0.0, 0.0, 0.0])
    D = momentum_terms(nominal, q)[0]
    model = DiscreteFFSMSModel(nominal, TS, h_cm=h_cm)
    # straight arm: dD/dq = 0, so g_h = 0 and the arm stays at rest while the base turns at h/D
    x = _run(model, [0.2, *q, 0.0, 0.0, 0.0], np.zeros(3), 1024)
    assert np.array_equal(x[1:], np.zeros(6))
    assert x[0] == pytest.approx(0.2 + h_cm / D, rel=1e-13)
    assert model.h(x)[7] == pytest.approx(h_cm / D, rel=1e-14)  # theta0', Eq. (2-28)
    # a bent arm at rest: the first sample turns the base by Ts h/D (g_h starts the arm only
    # at second order), and without momentum it does not turn at all
    qb = np.array([0.7, -1.1, 0.4])
    Db = momentum_terms(nominal, qb)[0]
    x1 = model.f([0.2, *qb, 0.0, 0.0, 0.0], np.zeros(3))
    assert (x1[0] - 0.2) / (TS * h_cm / Db) == pytest.approx(1.0, abs=1e-6)  # measured 9.4e-8
    assert np.all(x1[4:] != 0.0)  # g_h = (h_CM^2 / 2) d(1/0D)/dq starts the arm, Eq. (2-56)
    x0 = DiscreteFFSMSModel(nominal, TS).f([0.2, *qb, 0.0, 0.0, 0.0], np.zeros(3))
    assert np.array_equal(x0, [0.2, *qb, 0.0, 0.0, 0.0])


# -- (6) initialising a filter ----------------------------------------------------------------


@pytest.mark.parametrize("with_disturbance", [False, True])
def test_state_from_measured_inverts_h(rng, with_disturbance):
    model = DiscreteFFSMSModel(random_parameters(rng), TS, h_cm=0.7, with_disturbance=with_disturbance)
    x = _random_state(rng, with_disturbance)
    x_back = model.state_from_measured(model.h(x))
    if with_disturbance:
        x = np.concatenate([x[:7], np.zeros(3)])  # d is not measured: it starts at 0
    assert np.array_equal(x_back, x)


# -- (7) bad arguments ------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, name", [
    ({"Ts": 0.0}, "Ts"), ({"Ts": -1e-3}, "Ts"), ({"Ts": float("nan")}, "Ts"),
    ({"Ts": float("inf")}, "Ts"), ({"Ts": "fast"}, "Ts"),
    ({"substeps": 0}, "substeps"), ({"substeps": 1.5}, "substeps"), ({"substeps": True}, "substeps"),
    ({"h_cm": float("nan")}, "h_cm"), ({"h_cm": "x"}, "h_cm"),
])
def test_bad_construction_arguments_are_named(nominal, kwargs, name):
    args = {"Ts": TS, **kwargs}
    with pytest.raises(ValueError, match=name):
        DiscreteFFSMSModel(nominal, args.pop("Ts"), **args)


def test_rejects_non_parameters():
    with pytest.raises(TypeError, match="params must be FFSMSParameters"):
        DiscreteFFSMSModel({"m": 1}, TS)


def test_bad_vectors_are_named(nominal):
    model = DiscreteFFSMSModel(nominal, TS, with_disturbance=True)
    x, u = np.zeros(10), np.zeros(3)
    for call in (model.f, model.F, model.G):
        with pytest.raises(ValueError, match=r"x must have shape \(10,\)"):
            call(np.zeros(7), u)
        with pytest.raises(ValueError, match=r"u must have shape \(3,\)"):
            call(x, np.zeros(4))
        with pytest.raises(ValueError, match="x must be finite"):
            call(np.full(10, np.nan), u)
    for call in (model.h, model.H):
        with pytest.raises(ValueError, match=r"x must have shape \(10,\)"):
            call(np.zeros((10, 1)))
    with pytest.raises(ValueError, match=r"y must have shape \(14,\)"):
        model.state_from_measured(np.zeros(13))
    with pytest.raises(ValueError, match="u must be a vector"):
        model.f(x, ["a", "b", "c"])
