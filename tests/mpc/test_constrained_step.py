"""The two paths of one constrained sample (ffsms_drake/mpc/constrained_step.py): dual and general.

Both build their rows with the builders of ffsms_drake/mpc/constraints.py (the dual path once,
the general path at every sample) and apply the same input-priority rule; they are two
implementations of Hildreth's procedure on the same QP, so they agree to rounding, not bit for
bit (the module docstring lists where the sums are associated differently).
"""

import math

import numpy as np
import pytest

from ffsms_drake.control.gains import pd_gains
from ffsms_drake.mpc.constrained_step import DualStep, GeneralStep
from ffsms_drake.mpc.constraints import (
    ConstraintSchedule,
    Limits,
    TimeWindow,
    error_output_constraints,
    input_amplitude_constraints,
)
from ffsms_drake.mpc.design import error_model_design
from ffsms_drake.scenarios import msd
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, LaguerreMPCController

DT = 1.0 / 1024.0
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def design():
    return error_model_design(*pd_gains(7.532, 0.7))  # Q = C^T C, N = 10, Tp = 6 s, R = 1e-6


@pytest.fixture(scope="module")
def designs(design):
    """{name: (design, a typical error limit)}: the FFSMS error model and the mass-damper-spring model."""
    return {"ffsms": (design, 1e-4), "msd": (msd.mpc_design(msd.load_config()), 1e-2)}


def _gamma(n):
    """Higham's gamma_n: the relative error bound of an n-term dot product, in any order."""
    return n * EPS / (1.0 - n * EPS)


@pytest.mark.parametrize("barrier_time", [None, 0.01])
@pytest.mark.parametrize("which", ["ffsms", "msd"])
def test_dual_rows_are_the_general_builders_rows(designs, which, barrier_time):
    d, e_lim = designs[which]
    u_lims, e_lims = (-0.02, 0.03), (-e_lim, 1.5 * e_lim)
    step = DualStep(d, DT, u_lims, e_lims, barrier_time=barrier_time)
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = rng.normal(size=3) * e_lim * np.array([5.0, 50.0, 1.0])
        x_prev = x + rng.normal(size=3) * e_lim * 0.05
        u_prev = rng.uniform(*u_lims)
        A_in, b_in = input_amplitude_constraints(d.L0, DT, u_prev, *u_lims)
        A_out, b_out = error_output_constraints(d, x, x_prev, DT, *e_lims, barrier_time=barrier_time)
        np.testing.assert_array_equal(step._in.A, A_in)
        np.testing.assert_array_equal(step._out.A, A_out)
        bd_in, bd_out = step.bounds(tuple(x), tuple(x_prev), u_prev)
        np.testing.assert_array_equal(bd_in, b_in)
        # the same chain and rate_bounds; only a_1 x is a 3-term sum here and a BLAS dot there
        ax_abs = np.abs(d.A[1]) @ np.abs(x)
        tol = 2.0 * _gamma(3) * ax_abs + 2.0 * EPS * np.abs(b_out)
        assert np.all(np.abs(np.array(bd_out) - b_out) <= tol)
        # A_cons eta_unc: the precomputed C x against A_cons (Omega^-1 Psi x)
        for fam, A in ((step._in, A_in), (step._out, A_out)):
            cx = np.array(fam.C) @ x
            gen = A @ -(d.Omega_inv_Psi @ x)
            scale = np.abs(A) @ (np.abs(d.Omega_inv_Psi) @ np.abs(x))
            assert np.all(np.abs(cx - gen) <= 2.0 * _gamma(13) * scale)


@pytest.mark.parametrize("barrier_time", [0.01, 0.02])
@pytest.mark.parametrize("which", ["ffsms", "msd"])
def test_dual_and_general_steps_give_the_same_udot(designs, which, barrier_time):
    """Both paths on the same samples: the same QPs (sweeps, convergence) and u' to rounding.

    The bound is 10 eps (|L0| |Omega^-1| |Psi| |x| + |L0| |eta - eta_unc|), the forward error
    of the general path's u' = L0 (-Omega^-1 (Psi x) - M lam) with its 10 terms (the dual
    path's -K x - (L0 M) lam is more accurate); the largest ratio observed is 0.87 of the
    bound without the factor 10 (msd, both barrier times), 0.43 on the FFSMS design.
    """
    d, e_lim = designs[which]
    kw = dict(u_limits=(-0.02, 0.03), e_limits=(-e_lim, 1.5 * e_lim), barrier_time=barrier_time)
    dual, general = DualStep(d, DT, **kw), GeneralStep(d, DT, **kw)
    rng = np.random.default_rng(2)
    absL = np.abs(d.L0[0])
    n_qp = n_switched = 0
    for _ in range(800):
        x = tuple(rng.normal(size=3) * e_lim * np.array([5.0, 50.0, 1.0]))
        u_prev = rng.uniform(-0.02, 0.03)
        udot_unc = -float(d.K[0] @ x)
        families = (rng.random() < 0.8, rng.random() < 0.8)
        a = dual.step(x, x, u_prev, udot_unc, *families)
        b = general.step(x, x, u_prev, udot_unc, *families)
        assert (a is None) == (b is None)
        if a is None:
            continue
        assert [s[:2] for s in a.solves] == [s[:2] for s in b.solves]
        assert not a.fell_back and not b.fell_back
        n_qp += 1
        n_switched += len(a.solves) == 2
        eta = b.solves[-1][2].eta
        scale = absL @ (np.abs(d.Omega_inv) @ (np.abs(d.Psi) @ np.abs(x))) + absL @ np.abs(eta - d.eta(x))
        assert abs(a.udot - b.udot) <= 10.0 * EPS * scale
    assert n_qp > 100 and n_switched > 10  # both the output answer and the switch to the inputs


def _run(controller, xs):
    ctx = controller.CreateDefaultContext()
    us = []
    for k, x_m in enumerate(xs):
        ctx.SetTime(k * DT)
        controller.GetInputPort("x_m").FixValue(ctx, x_m)
        ctx.get_mutable_discrete_state().SetFrom(controller.EvalUniquePeriodicDiscreteUpdate(ctx))
        us.append(controller.GetOutputPort("u").Eval(ctx).copy())
    return np.array(us), dict(zip(QP_STATS_FIELDS, controller.GetOutputPort("qp_stats").Eval(ctx)))


def _errors(seed, n=400, scale=2e-4):
    """A smooth random error history e, e' on 3 axes (random-walk rates), as the MPC samples it."""
    rng = np.random.default_rng(seed)
    ed = np.cumsum(rng.normal(0.0, scale * 20, (n, 3)) * DT, axis=0) + rng.normal(0.0, scale * 5, 3)
    e = np.cumsum(ed * DT, axis=0) + rng.normal(0.0, scale, 3)
    return np.hstack([e, ed])


SCHEDULES = {
    "output": dict(output_limits=Limits.symmetric([1e-4, 2e-4, 1e-4])),
    "input": dict(input_limits=Limits.symmetric([0.02, 0.01, 0.05])),
    "both": dict(output_limits=Limits.symmetric([1e-4, 1e-4, 1e-4]), input_limits=Limits.symmetric([0.01] * 3)),
    "both-barrier": dict(output_limits=Limits.symmetric([1e-4, 1e-4, 1e-4]),
                         input_limits=Limits.symmetric([0.01] * 3), barrier_time=0.02),
    "windows": dict(output_limits=Limits.symmetric([1e-4] * 3, (TimeWindow(0.05, 0.2),)),
                    input_limits=Limits.symmetric([0.02] * 3, (TimeWindow(0.1, 0.3),))),
}


@pytest.mark.parametrize("name", sorted(SCHEDULES))
@pytest.mark.parametrize("max_iter", [1000, 1])
def test_dual_and_general_paths_give_the_same_run(design, name, max_iter):
    """The MPC system on either path; u agrees to 1e-12 relative (a few hundred roundings of
    1e-16 over the run) and, on these histories, where no unconstrained answer falls within
    rounding of a bound, the QP counts agree exactly."""
    kw = dict(dt=DT, schedule=ConstraintSchedule(**SCHEDULES[name]), hildreth_max_iter=max_iter)
    dual = LaguerreMPCController([design] * 3, qp_path="dual", **kw)
    general = LaguerreMPCController([design] * 3, qp_path="general", **kw)
    assert dual.axis_paths == ("dual",) * 3 and general.axis_paths == ("general",) * 3
    xs = _errors(seed=len(name) + max_iter)
    u_dual, s_dual = _run(dual, xs)
    u_gen, s_gen = _run(general, xs)
    assert s_gen["solves"] > 20  # the constraints bind: QPs are being solved
    if max_iter == 1:
        assert s_gen["nonconverged"] > 0 and s_gen["fallbacks"] > 0  # the fallback path is exercised
    assert s_dual == s_gen
    assert np.abs(u_dual - u_gen).max() <= 1e-12 * np.abs(u_gen).max()


def test_on_qp_sees_every_qp_of_the_general_path(design):
    seen = []
    schedule = ConstraintSchedule(**SCHEDULES["both-barrier"])
    c = LaguerreMPCController([design] * 3, dt=DT, schedule=schedule, on_qp=lambda *a: seen.append(a))
    assert c.axis_paths == ("general",) * 3  # "auto" with on_qp, as documented
    _, s = _run(c, _errors(seed=3))
    assert s["solves"] > 20 and len(seen) == s["solves"]
    for t, axis, E, f, A, b, r in seen:  # each a solved QP of Eq. (3-35) with its KKT point, Eq. (3-39)
        assert axis in (0, 1, 2) and 0.0 <= t < 400 * DT and E is design.Omega
        assert r.converged and np.all(A @ r.eta <= b + 1e-9 * (1.0 + np.abs(b)))
        assert np.abs(E @ r.eta + f + A.T @ r.lam).max() <= 1e-9 * (np.abs(f).max() + np.abs(E @ r.eta).max())


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # inf - inf in the general path's bounds
@pytest.mark.parametrize("x_m", [[0.0, np.inf], [np.inf, 0.0], [0.0, -np.inf], [np.nan, 0.0]])
def test_non_finite_samples_take_the_general_path(design, x_m):
    """On a dual axis a non-finite error holds u and counts a fallback, without a QP: the
    general path drops the rows whose bounds are not finite (the dual path would sweep on NaN)."""
    schedule = ConstraintSchedule(output_limits=Limits.symmetric([1e-4]),
                                  input_limits=Limits.symmetric([0.01], (TimeWindow(1.0, 2.0),)))
    c = LaguerreMPCController(design, dt=DT, schedule=schedule, qp_path="dual")
    u, s = _run(c, [np.array(x_m)])
    assert u[0, 0] == 0.0
    assert s["solves"] == 0 and s["fallbacks"] == 1


def test_dual_step_refuses_one_sided_limits(design):
    with pytest.raises(ValueError, match="e_limits must be finite"):
        DualStep(design, DT, e_limits=(-np.inf, 1e-4))
    schedule = ConstraintSchedule(output_limits=Limits([-np.inf, -1e-4, -1e-4], [1e-4, 1e-4, 1e-4]))
    assert LaguerreMPCController([design] * 3, schedule=schedule).axis_paths == ("general", "dual", "dual")


def test_no_qp_when_no_active_row_binds(design):
    x = (1e-6, 0.0, 1e-7)
    for step in (DualStep(design, DT, u_limits=(-1.0, 1.0), e_limits=(-1.0, 1.0)),
                 GeneralStep(design, DT, u_limits=(-1.0, 1.0), e_limits=(-1.0, math.inf))):
        assert step.step(x, x, 0.0, -float(design.K[0] @ x), True, True) is None
        assert step.step(x, x, 0.0, 0.0, False, False) is None
