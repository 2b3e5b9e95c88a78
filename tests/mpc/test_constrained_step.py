"""The dual-space constrained step (ffsms_drake/constrained_step.py) against the general path.

The MPC system takes the general path (rows built at every sample, solve_with_input_priority,
qp.hildreth) when an ``on_qp`` hook is given, and the precomputed dual otherwise; both see the
same sequence of sampled errors here. The two differ only in the association of a few sums,
so u agrees to 1e-12 relative (a few hundred roundings of 1e-16 over the run), and on these
histories, where no unconstrained answer falls within rounding of a bound, the QP counts
agree exactly.
"""

import numpy as np
import pytest

from ffsms_drake.control.gains import pd_gains
from ffsms_drake.mpc.constrained_step import ConstrainedStep
from ffsms_drake.mpc.constraints import ConstraintSchedule, Limits, TimeWindow
from ffsms_drake.mpc.design import augment, design_laguerre_mpc, error_model
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, LaguerreMPCController

DT = 1.0 / 1024.0


@pytest.fixture(scope="module")
def design():
    A, B, C = augment(*error_model(*pd_gains(7.532, 0.7)))
    return design_laguerre_mpc(A, B, C.T @ C, 1e-6, None, 10, 6.0)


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
def test_fast_step_equals_general_path(design, name, max_iter):
    schedule = ConstraintSchedule(**SCHEDULES[name])
    seen = []
    kw = dict(dt=DT, schedule=schedule, hildreth_max_iter=max_iter)
    fast = LaguerreMPCController([design] * 3, **kw)
    general = LaguerreMPCController([design] * 3, on_qp=lambda *a: seen.append(a), **kw)
    assert all(f is not None for f in fast._fast) and all(f is None for f in general._fast)
    xs = _errors(seed=len(name) + max_iter)
    u_fast, s_fast = _run(fast, xs)
    u_gen, s_gen = _run(general, xs)
    assert s_gen["solves"] > 20  # the constraints bind: QPs are being solved
    if max_iter == 1:
        assert s_gen["nonconverged"] > 0 and s_gen["fallbacks"] > 0  # the fallback path is exercised
    assert s_fast == s_gen
    assert len(seen) == s_gen["solves"]
    scale = np.abs(u_gen).max()
    assert np.abs(u_fast - u_gen).max() <= 1e-12 * scale


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # inf - inf in the general path's bounds
@pytest.mark.parametrize("x_m", [[0.0, np.inf], [np.inf, 0.0], [0.0, -np.inf], [np.nan, 0.0]])
def test_non_finite_samples_take_the_general_path(design, x_m):
    """A non-finite error holds u (no QP, a fallback), whichever path the axis would take."""
    schedule = ConstraintSchedule(output_limits=Limits.symmetric([1e-4]),
                                  input_limits=Limits.symmetric([0.01], (TimeWindow(1.0, 2.0),)))
    runs = []
    for hook in (None, lambda *a: None):
        c = LaguerreMPCController(design, dt=DT, schedule=schedule, on_qp=hook)
        runs.append(_run(c, [np.array(x_m)]))
    (u_fast, s_fast), (u_gen, s_gen) = runs
    assert np.array_equal(u_fast, u_gen) and u_gen[0, 0] == 0.0
    assert s_fast == s_gen and s_gen["solves"] == 0 and s_gen["fallbacks"] == 1


def test_fast_step_refuses_one_sided_limits(design):
    with pytest.raises(ValueError, match="e_limits must be finite"):
        ConstrainedStep(design, DT, e_limits=(-np.inf, 1e-4))
    # the system keeps the general path for such an axis
    schedule = ConstraintSchedule(output_limits=Limits([-np.inf, -1e-4, -1e-4], [1e-4, 1e-4, 1e-4]))
    c = LaguerreMPCController([design] * 3, schedule=schedule)
    assert c._fast[0] is None and c._fast[1] is not None


def test_no_qp_when_no_active_row_binds(design):
    step = ConstrainedStep(design, DT, u_limits=(-1.0, 1.0), e_limits=(-1.0, 1.0))
    x = (1e-6, 0.0, 1e-7)
    assert step.step(x, x, 0.0, -float(design.K[0] @ x), True, True) is None
    assert step.step(x, x, 0.0, 0.0, False, False) is None
