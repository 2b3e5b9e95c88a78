"""The tube MPC's design and online step (ffsms_drake.mpc.tube) on the linear error model."""

from __future__ import annotations

import numpy as np
import pytest

from ffsms_drake.control.gains import pd_gains
from ffsms_drake.mpc.discrete_laguerre import augment_discrete, discrete_lqr, error_model_discrete
from ffsms_drake.mpc.tube import design_tube_mpc, solve_tube_step

KP, KD = pd_gains(7.532, 0.7)
DT = 0.01  # coarser than the loop's 1/1024 s: bigger effects per sample, fewer samples to simulate
W_BAR, DELTA = 0.05, 2e-3


def _free(**kw):
    args = dict(R=1e-6, e_max=None, w_bar=W_BAR, delta_bar=DELTA)
    args.update(kw)
    return design_tube_mpc(KP, KD, DT, **args)


def _t_sup(d):
    return max(d.t_inf, d.t_first_max)


def test_model_and_gain_are_the_discrete_laguerre_designs():
    d = _free()
    A, B, C = augment_discrete(*error_model_discrete(KP, KD, DT))
    np.testing.assert_array_equal(d.A, A)
    np.testing.assert_array_equal(d.B, B)
    K, _ = discrete_lqr(A, B, C.T @ C, 1e-6 / DT**2)
    np.testing.assert_allclose(d.K, K[0], rtol=1e-12)
    np.testing.assert_array_equal(d.E, -B[:, 0])
    assert np.max(np.abs(np.linalg.eigvals(d.A_K))) < 1


def test_margins_nondecreasing_to_t_inf():
    d0 = _free()
    d = _free(e_max=1.5 * _t_sup(d0))
    assert np.all(np.diff(d.margins) >= 0)
    assert d.margins[0] > 0
    assert d.margins[-1] <= d.t_inf * (1 + 1e-12)
    assert d.margins[-1] == pytest.approx(d.t_inf, rel=1e-2)  # the rows stop where the tail is implied
    # the first sample's: the w_bar increment first, then the delta ones
    np.testing.assert_allclose(d.margins_first[1:], d.h_first[1:] + d.margins[:-1], rtol=1e-12)
    assert d.t_first_max == pytest.approx(d.margins_first.max(), rel=1e-9) or d.t_first_max == d.t_inf


def test_bang_bang_disturbance_attains_the_tightening():
    # on the linear model under the ancillary law (c = 0), Delta w_j = delta sign(C A_K^(i-1-j) E)
    # reaches e_i = sum_j |C A_K^j E| delta = t_i (the support is attained by a held w)
    d = _free(e_max=1.5 * _t_sup(_free()))
    n = 400
    g = np.array([np.array([0.0, 0.0, 1.0]) @ np.linalg.matrix_power(d.A_K, j) @ d.E for j in range(n)])
    for i in (1, 10, 100, d.n_rows):
        X = np.zeros(3)
        for k in range(i):
            X = d.A_K @ X + d.E * DELTA * np.sign(g[i - 1 - k])
        # attained to 1e-4: the support is that of a w varying within the sample, a little more
        # than a held w reaches where the integrand changes sign inside a sample
        assert d.margins[i - 1] * (1 - 1e-4) <= X[2] <= d.margins[i - 1] * (1 + 1e-12)


def test_nominal_design_has_no_margins():
    d = _free(e_max=1e-3, tighten=False)
    assert d.t_inf == 0 and np.all(d.margins == 0) and np.all(d.margins_first == 0)


def _simulate(d, dw, cost_check=True):
    """The linear incremental model under the MPC, Delta w given; returns e (len(dw),)."""
    X = np.zeros(3)
    u = 0.0
    es = []
    for k, w in enumerate(dw):
        step = solve_tube_step(d, X, u, first=(k == 0))
        assert np.isfinite(step.du)
        if cost_check:
            assert step.status != "fallback"  # a fallback would void the guarantee
        u += step.du
        X = d.A @ X + d.B[:, 0] * step.du + d.E * w
        es.append(X[2])
    return np.array(es)


def _disturbances(rng, n, kind):
    dw = np.empty(n)
    dw[0] = W_BAR * rng.uniform(-1, 1)
    if kind == "random":
        dw[1:] = DELTA * rng.uniform(-1, 1, n - 1)
    elif kind == "vertices":
        dw[1:] = DELTA * rng.choice([-1.0, 1.0], n - 1)
    else:  # persistent: a ramp in w, the worst case for an incremental model
        dw[0] = W_BAR
        dw[1:] = DELTA * np.where((np.arange(1, n) // 150) % 2 == 0, 1.0, -1.0)
    return dw


@pytest.mark.parametrize("kind", ["random", "vertices", "persistent"])
def test_constraint_holds_on_the_linear_model_for_disturbances_in_the_set(kind):
    e_max = 1.2 * _t_sup(_free())
    d = _free(e_max=e_max, cost="effort")  # the PD law alone until the constraint binds
    rng = np.random.default_rng(3)
    for _ in range(3):
        e = _simulate(d, _disturbances(rng, 600, kind))
        assert np.abs(e).max() <= e_max


def test_nominal_mpc_violates_where_the_tube_holds():
    e_max = 1.2 * _t_sup(_free())
    dw = _disturbances(np.random.default_rng(0), 600, "persistent")
    tube = _simulate(_free(e_max=e_max, cost="effort"), dw)
    nominal = _simulate(_free(e_max=e_max, cost="effort", tighten=False), dw, cost_check=False)
    pd_alone = _simulate(_free(cost="effort"), dw)
    assert np.abs(pd_alone).max() > e_max  # the constraint matters
    assert np.abs(tube).max() <= e_max
    assert np.abs(nominal).max() > e_max


def test_c_is_zero_and_the_law_ancillary_when_nothing_binds():
    d = _free(e_max=1.5 * _t_sup(_free()))
    X = np.array([1e-6, -2e-5, 3e-6])
    step = solve_tube_step(d, X, 0.0)
    assert step.status == "unconstrained" and step.qp is None and step.iterations == 0
    assert np.all(step.c == 0.0)
    assert step.du == float(-d.K @ X)


def test_qp_binds_and_its_answer_meets_every_row():
    e_max = 1.5 * _t_sup(_free())
    d = _free(e_max=e_max)
    X = np.array([0.0, 0.0, 0.9 * (e_max - d.margins[0])])
    X[1] = 0.02  # moving outward fast: the ancillary law's prediction leaves the tightened set
    assert np.any(np.abs(d.free @ X) > e_max - d.margins)
    step = solve_tube_step(d, X, 0.0)
    assert step.status == "solved"
    pred = d.predict_errors(X, step.c)
    assert np.all(np.abs(pred) <= e_max - d.margins)
    # the c = 0 continuation beyond the rows kept (the terminal set) stays inside e_max - t_inf
    Xn = X.copy()
    for i in range(4 * d.n_rows):
        Xn = d.A_K @ Xn + d.B[:, 0] * (step.c[i] if i < d.horizon else 0.0)
        bound = e_max - (d.margins[i] if i < d.n_rows else d.t_inf)
        assert abs(Xn[2]) <= bound * (1 + 1e-8)


def test_lqr_cost_weight_is_the_cost_increase():
    # J_LQR(-K X + c) - J_LQR(-K X) = (r + B^T P B) sum c^2: the QP's Hessian
    d = _free(e_max=1.5 * _t_sup(_free()))
    rng = np.random.default_rng(1)
    X0, c = rng.normal(size=3) * 1e-4, rng.normal(size=d.horizon) * 1e-3

    def J(cc):
        X, tot = X0.copy(), 0.0
        for k in range(6000):
            du = -d.K @ X + (cc[k] if k < len(cc) else 0.0)
            tot += X[2] ** 2 + d.r * du**2
            X = d.A @ X + d.B[:, 0] * du
        return tot

    assert J(c) - J(np.zeros_like(c)) == pytest.approx(c @ d.H @ c, rel=1e-6)


def test_input_rows_are_tightened_and_kept():
    e_max = 1.5 * _t_sup(_free())
    d = _free(e_max=e_max, u_max=0.5)
    assert np.all(d.u_margins >= 0) and d.u_margins[-1] > 0
    X = np.array([0.0, 0.0, 0.0])
    step = solve_tube_step(d, X, 0.49, first=False)
    u = 0.49 + d.u_free @ X + d.u_forced @ step.c
    assert np.all(np.abs(u) <= 0.5 - d.u_margins + 1e-9)


@pytest.mark.parametrize("kw, name", [
    (dict(e_max=1e-9), "e_max"),
    (dict(e_max=-1.0), "e_max"),
    (dict(w_bar=-1.0), "w_bar"),
    (dict(delta_bar=float("nan")), "delta_bar"),
    (dict(horizon=0), "horizon"),
    (dict(horizon=2.5), "horizon"),
    (dict(R=0.0), "R"),
    (dict(cost="fast"), "cost"),
    (dict(tighten="yes"), "tighten"),
    (dict(u_max=0.0), "u_max"),
])
def test_bad_arguments_name_the_argument(kw, name):
    args = dict(R=1e-6, e_max=None, w_bar=W_BAR, delta_bar=DELTA)
    args.update(kw)
    with pytest.raises(ValueError, match=name) as exc:
        design_tube_mpc(KP, KD, DT, **args)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("arg", ["kp", "kd", "dt"])
def test_bad_model_arguments(arg):
    vals = dict(kp=KP, kd=KD, dt=DT)
    vals[arg] = 0.0
    with pytest.raises(ValueError, match=arg):
        design_tube_mpc(vals["kp"], vals["kd"], vals["dt"], R=1e-6, e_max=None, w_bar=0.0, delta_bar=0.0)


def test_empty_tightened_set_message_names_e_max():
    t = _t_sup(_free())
    with pytest.raises(ValueError, match=r"e_max=.*tightening"):
        _free(e_max=0.99 * t)
    _free(e_max=1.01 * t)  # just above: a (large) terminal set, but a design
