"""Constraint builders of Section 3.3, the schedule and the input-priority rule."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ffsms_drake.control.gains import pd_gains
from ffsms_drake.mpc import constraints as cons
from ffsms_drake.mpc.constraints import (
    ActiveFamilies,
    ConstraintSchedule,
    Limits,
    TimeWindow,
    derivative_bounds,
    error_output_constraints,
    input_amplitude_constraints,
    solve_with_input_priority,
    stack,
    state_rate_constraints,
)
from ffsms_drake.mpc.design import augment, design_laguerre_mpc, error_model
from ffsms_drake.mpc.qp import hildreth

DT = 1.0 / 1024.0


@pytest.fixture(scope="module")
def msd():
    A, B, C = augment([[0.0, 1.0], [-0.5, -0.5]], [[0.0], [0.1]], [[1.0, 0.0]])
    return design_laguerre_mpc(A, B, C.T @ C, 1e-6, 2.3075, 10, 10.0)


@pytest.fixture(scope="module")
def ffsms():
    A, B, C = augment(*error_model(*pd_gains(7.532, 0.7)))
    return design_laguerre_mpc(A, B, C.T @ C, 1e-6, 5.511, 10, 6.0)


# -- input amplitude, Eq. (3-44) to Eq. (3-46) ------------------------------


def test_input_rows_are_eq_3_46_and_exact_for_the_integrated_u(msd):
    A_cons, b = input_amplitude_constraints(msd.L0, DT, 2.0, -5.0, 5.0)
    np.testing.assert_array_equal(A_cons, np.vstack([DT * msd.L0, -DT * msd.L0]))
    np.testing.assert_array_equal(b, [3.0, 7.0])
    # an eta on the upper row gives u(t_i) = u(t_i - dt) + dt L0 eta = u_max exactly
    l = msd.L0[0]
    eta = l * (3.0 / DT) / (l @ l)
    assert 2.0 + DT * (l @ eta) == pytest.approx(5.0, abs=1e-12)


def test_one_sided_and_multi_input_limits():
    L0 = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    A_cons, b = input_amplitude_constraints(L0, 0.5, [0.0, 1.0], [-math.inf, -1.0], [1.0, math.inf])
    # axis 0: upper only; axis 1: lower only
    np.testing.assert_array_equal(A_cons, [[0.5, 0.5, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_array_equal(b, [1.0, 2.0])


def test_input_limit_errors(msd):
    with pytest.raises(ValueError, match="u_min must be <= u_max"):
        input_amplitude_constraints(msd.L0, DT, 0.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="u_max must have 1 entries"):
        input_amplitude_constraints(msd.L0, DT, 0.0, -1.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="dt must be positive"):
        input_amplitude_constraints(msd.L0, 0.0, 0.0, -1.0, 1.0)


# -- output / state, Eq. (3-47) to Eq. (3-51) -------------------------------


def test_derivative_chain_of_eqs_3_48_3_49_by_hand():
    lo, hi = derivative_bounds(-1.0, 2.0, [0.5, 0.1], 0.1)
    np.testing.assert_allclose(hi, [15.0, 149.0])
    np.testing.assert_allclose(lo, [-15.0, -151.0])
    lo, hi = derivative_bounds(-math.inf, 2.0, [0.5, 0.1], [0.1, 0.2])
    np.testing.assert_allclose(hi, [15.0, 74.5])
    assert np.all(np.isneginf(lo))
    with pytest.raises(ValueError, match="lower must be <= upper"):
        derivative_bounds(1.0, 0.0, [0.0], 0.1)


def test_the_bound_functions_by_hand():
    assert cons.amplitude_bounds(2.0, -5.0, 5.0) == (3.0, 7.0)  # Eq. (3-46): (u_max - u_prev, u_prev - u_min)
    np.testing.assert_array_equal(cons.amplitude_bounds(np.array([1.0, -1.0]), -2.0, 4.0)[1], [3.0, 1.0])
    assert cons.chain(-1.0, 2.0, (0.5, 0.1), (0.1, 0.1)) == pytest.approx((-151.0, 149.0), rel=1e-15)
    assert cons.chain(-1.0, 2.0, (), ()) == (-1.0, 2.0)
    assert cons.rate_bounds(-3.0, 5.0, 1.5) == (3.5, 4.5)  # Eq. (3-50): (upper - a x, -(lower - a x))
    assert cons.error_chain(DT) == ((DT, DT, DT), False)
    steps, from_current = cons.error_chain(DT, 0.03)
    assert steps == pytest.approx((0.09, 0.03, 0.01), rel=1e-15) and from_current
    with pytest.raises(ValueError, match="barrier_time must be positive"):
        cons.error_chain(DT, 0.0)
    with pytest.raises(ValueError, match="dt must be positive"):
        cons.error_chain(-DT)


def test_an_infinite_bound_stays_infinite_whatever_the_samples():
    lo, hi = derivative_bounds(-math.inf, 1.0, [math.nan, 0.0], 0.1)
    assert np.all(np.isneginf(lo)) and np.all(np.isnan(hi))
    lo, hi = derivative_bounds(-1.0, math.inf, [0.0, math.inf], 0.1)
    np.testing.assert_array_equal(lo, [-10.0, -math.inf])
    assert np.all(np.isposinf(hi))


def test_literal_output_row_is_the_chain_to_e_triple_prime(msd):
    x = np.array([0.15, -1.2, 0.0805])  # [e', e'', e] at t_i
    x_prev = np.array([0.151, -1.19, 0.08035])  # at t_i - dt
    e_max = 0.081
    A_cons, b = error_output_constraints(msd, x, x_prev, DT, -math.inf, e_max)
    e3_max = (((e_max - x_prev[2]) / DT - x_prev[0]) / DT - x_prev[1]) / DT
    assert A_cons.shape == (1, 10)
    np.testing.assert_allclose(A_cons[0], msd.B[1, 0] * msd.L0[0], rtol=1e-15)
    assert b[0] == pytest.approx(e3_max - msd.A[1] @ x, rel=1e-12)


def test_barrier_output_row_is_one_plus_h_d_dt_cubed(msd):
    h = 0.01
    x = np.array([0.15, -1.2, 0.0805])
    A_cons, b = error_output_constraints(msd, x, x, DT, -0.5, 0.081, barrier_time=h)
    assert A_cons.shape == (2, 10)
    e1, e2, e = x
    upper = (0.081 - e) / h**3 - 3 * e1 / h**2 - 3 * e2 / h  # e''' bound
    lower = (-0.5 - e) / h**3 - 3 * e1 / h**2 - 3 * e2 / h
    ax = msd.A[1] @ x
    np.testing.assert_allclose(b, [upper - ax, -(lower - ax)], rtol=1e-12)


def _continuous_peak(design, rule, h, e_max=0.081):
    """max e of x' = A x + B u', u' = min(-K x, barrier bound), from rest at e = -1."""
    A, B, K = design.A, design.B[:, 0], design.K[0]

    def e3_bound(x):
        e1, e2, e = x
        if rule == "binomial":  # (1 + h s)^3
            return (e_max - e) / h**3 - 3 * e1 / h**2 - 3 * e2 / h
        return (e_max - e) / h**3 - e1 / h**2 - e2 / h  # equal steps: (1 + h s)(1 + h^2 s^2)

    def rhs(t, x):
        u = -K @ x
        if rule is not None:
            u = min(u, (e3_bound(x) - A[1] @ x) / B[1])  # B[1] > 0 for the MSD
        return A @ x + B * u

    sol = solve_ivp(rhs, (0.0, 4.0), [0.0, 0.0, -1.0], rtol=1e-10, atol=1e-12, max_step=1e-3)
    return sol.y[2].max()


def test_binomial_chain_keeps_the_bound_and_equal_steps_do_not(msd):
    # The claim of the module docstring, in continuous time.
    assert _continuous_peak(msd, None, 0.0) == pytest.approx(0.0871, abs=2e-4)
    for h in (0.01, 0.05, 0.2):
        assert _continuous_peak(msd, "binomial", h) <= 0.081 + 1e-9
    assert _continuous_peak(msd, "equal", 0.05) > 0.081 + 1e-3


def test_output_rows_need_the_input_in_the_row(msd):
    with pytest.raises(ValueError, match="row 0 of the model does not contain the input"):
        state_rate_constraints(msd.A, msd.B, msd.L0, np.zeros(3), 0, -1.0, 1.0)


def test_output_rows_need_the_error_model_structure():
    A, B, C = augment(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2))
    d = design_laguerre_mpc(A, B, C.T @ C, 1.0, 1.0, 2, 1.0)
    with pytest.raises(ValueError, match="single-input model on x"):
        error_output_constraints(d, np.zeros(3), np.zeros(3), DT, -1.0, 1.0)


def test_stack():
    A, b = stack((np.ones((1, 2)), np.ones(1)), None, (np.zeros((2, 2)), np.zeros(2)))
    assert A.shape == (3, 2) and b.shape == (3,)
    with pytest.raises(ValueError, match="nothing to stack"):
        stack(None)


# -- schedule ----------------------------------------------------------------


def test_windows_are_half_open():
    w = TimeWindow(0.0, 0.01)
    assert w.contains(0.0) and w.contains(0.0099) and not w.contains(0.01)
    lim = Limits.symmetric([1e-6, 1e-6, 1e-4 * math.pi / 180], windows=(w, TimeWindow(4.5)))
    assert lim.lower == (-1e-6, -1e-6, -1e-4 * math.pi / 180)
    assert lim.active(0.005) and not lim.active(1.0) and lim.active(4.5) and lim.active(1e9)


def test_schedule_reports_each_family():
    s = ConstraintSchedule(
        input_limits=Limits.symmetric([0.5] * 3),
        output_limits=Limits.symmetric([1e-6] * 3, windows=(TimeWindow(0.0, 0.01),)),
    )
    assert s.active(0.0) == ActiveFamilies(input=True, output=True)
    assert s.active(0.02) == ActiveFamilies(input=True, output=False)
    assert ConstraintSchedule().active(0.0) == ActiveFamilies(False, False)
    assert s.size == 3 and ConstraintSchedule().size is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.input_limits = None


@pytest.mark.parametrize("make, match", [
    (lambda: TimeWindow(1.0, 1.0), "t_on < t_off"),
    (lambda: Limits((0.0,), (-1.0,)), "lower <= upper"),
    (lambda: Limits((0.0, 1.0), (1.0,)), "same length"),
    (lambda: Limits((0.0,), (1.0,), windows=((0, 1),)), "TimeWindow instances"),
    (lambda: ConstraintSchedule(input_limits=(0, 1)), "input_limits must be a Limits"),
    (lambda: ConstraintSchedule(Limits.symmetric([1.0]), Limits.symmetric([1.0, 1.0])),
     "same number of axes"),
    (lambda: ConstraintSchedule(barrier_time=0.0), "barrier_time must be positive"),
])
def test_schedule_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# -- input priority ------------------------------------------------------------


def _solve(E, f, A, b):
    return hildreth(E, f, A, b, max_iter=5000)


def test_output_answer_within_the_input_limits_is_kept(ffsms):
    x = np.array([0.0, 0.0, 2e-6])  # e above an output limit of 1e-6
    f = ffsms.Psi @ x
    out = error_output_constraints(ffsms, x, x, DT, -1e-6, 1e-6, barrier_time=0.01)
    inp = input_amplitude_constraints(ffsms.L0, DT, 0.0, -100.0, 100.0)
    r = solve_with_input_priority(ffsms.Omega, f, inp, out, _solve)
    assert (r.family, r.switched, len(r.solves)) == ("output", False, 1)
    assert np.all(out[0] @ r.result.eta <= out[1] + 1e-9)


def test_input_limits_take_priority_over_the_output_limits(ffsms):
    x = np.array([0.0, 0.0, 2e-6])
    f = ffsms.Psi @ x
    out = error_output_constraints(ffsms, x, x, DT, -1e-6, 1e-6)  # literal: a huge kick
    inp = input_amplitude_constraints(ffsms.L0, DT, 0.0, -0.5, 0.5)
    first = _solve(ffsms.Omega, f, *out)
    assert abs(DT * ffsms.L0[0] @ first.eta) > 0.5  # the output rows alone break the limit
    r = solve_with_input_priority(ffsms.Omega, f, inp, out, _solve)
    assert (r.family, r.switched, len(r.solves)) == ("input", True, 2)
    # the output rows are dropped; the unconstrained answer is inside +-0.5
    assert r.result.status == "unconstrained"
    np.testing.assert_allclose(ffsms.L0[0] @ r.result.eta, -ffsms.K[0] @ x, rtol=1e-10)


def test_siso_priority_rule_equals_solving_both_and_dropping_outputs_on_conflict(msd):
    rng = np.random.default_rng(11)
    l = msd.L0[0]
    n_switched = 0
    for _ in range(200):
        x = rng.normal(size=3) * [0.2, 2.0, 0.05]
        u_prev = rng.uniform(-40, 40)
        u_lim = rng.uniform(45, 80)
        e_max = rng.uniform(-0.05, 0.1)
        f = msd.Psi @ x
        out = error_output_constraints(msd, x, x, DT, -math.inf, e_max, barrier_time=0.01)
        inp = input_amplitude_constraints(msd.L0, DT, u_prev, -u_lim, u_lim)
        r = solve_with_input_priority(msd.Omega, f, inp, out, _solve)
        n_switched += r.switched
        both = _solve(msd.Omega, f, *stack(inp, out))
        ref = both if both.converged else _solve(msd.Omega, f, *inp)
        assert l @ r.result.eta == pytest.approx(l @ ref.eta, rel=1e-8, abs=1e-6)
    assert 10 < n_switched < 190  # both branches exercised


@pytest.mark.parametrize("families, kept, order, switched", [
    (("in", None), True, ["in"], False),
    ((None, "out"), False, ["out"], False),
    (("in", "out"), True, ["out"], False),
    (("in", "out"), False, ["out", "in"], True),
])
def test_prioritize_solves_the_output_rows_first_and_the_inputs_on_conflict(families, kept, order, switched):
    calls = []

    def solve(family):
        calls.append(family)
        return family + "-answer"

    def keep(answer, inp):
        assert (answer, inp) == ("out-answer", "in")
        return kept

    answer, sw, answers = cons.prioritize(*families, solve, keep)
    assert calls == order and sw == switched
    assert answers == tuple(f + "-answer" for f in order) and answer == answers[-1]


def test_priority_needs_rows(msd):
    with pytest.raises(ValueError, match="no constraint rows"):
        solve_with_input_priority(msd.Omega, np.zeros(10), None, None, _solve)
