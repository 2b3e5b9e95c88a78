"""The sampled Laguerre MPC LeafSystem (systems/laguerre_mpc.py)."""

import math

import numpy as np
import pytest

from ffsms_drake.control.gains import pd_gains
from ffsms_drake.mpc.constraints import ConstraintSchedule, Limits, TimeWindow
from ffsms_drake.mpc.design import augment, design_laguerre_mpc, error_model
from ffsms_drake.scenarios import msd
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, LaguerreMPCController

DT = 1.0 / 1024.0


@pytest.fixture(scope="module")
def ffsms():
    A, B, C = augment(*error_model(*pd_gains(7.532, 0.7)))
    return design_laguerre_mpc(A, B, C.T @ C, 1e-6, None, 10, 6.0)


@pytest.fixture(scope="module")
def msd_design():
    return msd.mpc_design(msd.load_config())


def step(system, context, t, x_m):
    """One periodic update at time t with the input x_m; returns u after it."""
    context.SetTime(t)
    system.GetInputPort("x_m").FixValue(context, np.asarray(x_m, dtype=float))
    values = system.EvalUniquePeriodicDiscreteUpdate(context)
    context.get_mutable_discrete_state().SetFrom(values)
    return system.GetOutputPort("u").Eval(context).copy()


def stats(system, context):
    return dict(zip(QP_STATS_FIELDS, system.GetOutputPort("qp_stats").Eval(context)))


def test_ports_state_and_sampling(ffsms):
    c = LaguerreMPCController([ffsms] * 3)
    assert c.num_input_ports() == 1 and c.num_output_ports() == 2
    assert c.GetInputPort("x_m").size() == 6
    assert c.GetOutputPort("u").size() == 3
    assert c.GetOutputPort("qp_stats").size() == len(QP_STATS_FIELDS) == 5
    assert not c.HasAnyDirectFeedthrough()  # u is state: no algebraic loop
    ctx = c.CreateDefaultContext()
    assert ctx.num_discrete_state_groups() == 3
    assert ctx.num_continuous_states() == 0 and ctx.num_abstract_states() == 0
    attr = c.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attr.period_sec() == DT and attr.offset_sec() == 0.0


def test_update_is_eq_3_30_and_3_32_with_a_sampled_e_second_derivative(ffsms):
    c = LaguerreMPCController(ffsms, u_initial=[0.25])
    ctx = c.CreateDefaultContext()
    K = ffsms.K[0]
    e0, ed0 = 1e-3, -2e-3
    u1 = step(c, ctx, 0.0, [e0, ed0])
    assert u1[0] == 0.25 + DT * -(K @ [ed0, 0.0, e0])  # first sample: e'' = 0
    e1, ed1 = 1.1e-3, -1.5e-3
    u2 = step(c, ctx, DT, [e1, ed1])
    edd1 = (ed1 - ed0) / DT
    assert u2[0] == pytest.approx(u1[0] + DT * -(K @ [ed1, edd1, e1]), rel=1e-14)
    mem = ctx.get_discrete_state(1).value()
    np.testing.assert_array_equal(mem, [e1, ed1, edd1, 1.0])
    assert stats(c, ctx)["solves"] == 0


def test_axes_are_independent_siso_controllers(ffsms, msd_design):
    c3 = LaguerreMPCController([ffsms, msd_design, ffsms])
    ctx3 = c3.CreateDefaultContext()
    singles = [LaguerreMPCController(d) for d in (ffsms, msd_design, ffsms)]
    ctxs = [s.CreateDefaultContext() for s in singles]
    rng = np.random.default_rng(2)
    for k in range(5):
        xm = rng.normal(size=6) * 1e-3
        u3 = step(c3, ctx3, k * DT, xm)
        for j, (s, cx) in enumerate(zip(singles, ctxs)):
            assert step(s, cx, k * DT, [xm[j], xm[3 + j]])[0] == u3[j]


def test_contexts_are_independent_and_runs_reproducible(ffsms):
    c = LaguerreMPCController(ffsms)
    a, b = c.CreateDefaultContext(), c.CreateDefaultContext()
    ua = [step(c, a, k * DT, [1e-3 * k, 1e-4])[0] for k in range(4)]
    step(c, b, 0.0, [5.0, 5.0])  # disturb b only
    b2 = c.CreateDefaultContext()
    ub = [step(c, b2, k * DT, [1e-3 * k, 1e-4])[0] for k in range(4)]
    assert ua == ub


# -- no active constraint = the unconstrained controller, exactly ------------


def _msd_cfg(**kw):
    cfg = msd.load_config()
    cfg.t_final = 2.0
    for k, v in kw.items():
        setattr(cfg, k, v)
    return cfg


def test_inactive_or_non_binding_constraints_give_exactly_the_unconstrained_run():
    ref = msd.simulate(constrained=False, config=_msd_cfg())
    for cfg in (_msd_cfg(x_max=10.0, u_max=1e6), _msd_cfg(x_max=10.0, barrier_time=None)):
        r = msd.simulate(constrained=True, config=cfg)
        np.testing.assert_array_equal(r.x, ref.x)
        np.testing.assert_array_equal(r.u, ref.u)
        assert r.qp_stats["solves"] == 0


def test_schedule_outside_its_window_is_exactly_unconstrained(ffsms):
    sched = ConstraintSchedule(
        input_limits=Limits.symmetric([1e-9], windows=(TimeWindow(1.0, 2.0),)),
        output_limits=Limits.symmetric([1e-12], windows=(TimeWindow(1.0, 2.0),)),
    )
    free = LaguerreMPCController(ffsms)
    con = LaguerreMPCController(ffsms, schedule=sched)
    cf, cc = free.CreateDefaultContext(), con.CreateDefaultContext()
    rng = np.random.default_rng(4)
    for k in range(20):
        xm = rng.normal(size=2) * 1e-3
        assert step(free, cf, k * DT, xm)[0] == step(con, cc, k * DT, xm)[0]
    # inside the window the tiny limits bind
    xm = [1e-3, 0.0]
    u_free, u_con = step(free, cf, 1.0, xm)[0], step(con, cc, 1.0, xm)[0]
    assert u_free != u_con and abs(u_con) <= 1e-9
    assert stats(con, cc)["solves"] >= 1


# -- constrained behaviour ----------------------------------------------------


def test_input_limit_binds_and_u_stays_within_it(ffsms):
    sched = ConstraintSchedule(input_limits=Limits.symmetric([0.5]))
    c = LaguerreMPCController(ffsms, schedule=sched)
    ctx = c.CreateDefaultContext()
    us = [step(c, ctx, k * DT, [1e-2, 0.0])[0] for k in range(400)]
    assert max(abs(u) for u in us) == pytest.approx(0.5, abs=1e-12)
    s = stats(c, ctx)
    assert s["solves"] > 0 and s["nonconverged"] == 0 and s["fallbacks"] == 0


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_mathprog_solvers_give_the_same_constrained_run(solver):
    cfg = _msd_cfg(t_final=1.3)
    h = msd.simulate(constrained=True, config=cfg)
    r = msd.simulate(constrained=True, config=cfg, solver=solver)
    assert h.qp_stats["solves"] > 10
    assert np.abs(r.u - h.u).max() < 1e-6
    assert np.abs(r.x - h.x).max() < 1e-9


def test_fallback_is_finite_within_limits_and_counted(ffsms):
    sched = ConstraintSchedule(
        input_limits=Limits.symmetric([0.5]), output_limits=Limits.symmetric([1e-6])
    )
    # u at its limit and pushed further, e outside its limit: both the output
    # QP and the input QP are needed, and neither can converge in 0 sweeps
    c = LaguerreMPCController(ffsms, schedule=sched, hildreth_max_iter=0, u_initial=[0.5])
    ctx = c.CreateDefaultContext()
    x = [5e-6, 1e-4]
    assert -(ffsms.K[0] @ [x[1], 0.0, x[0]]) > 0
    u = step(c, ctx, 0.0, x)[0]
    s = stats(c, ctx)
    assert s["fallbacks"] == 1 and s["nonconverged"] == 2 and s["solves"] == 2
    assert u == 0.5  # unconstrained u', then saturated


def test_non_finite_measurement_holds_u_and_is_counted(ffsms):
    c = LaguerreMPCController(ffsms)
    ctx = c.CreateDefaultContext()
    u1 = step(c, ctx, 0.0, [1e-3, 0.0])[0]
    u2 = step(c, ctx, DT, [math.nan, 0.0])[0]
    assert u2 == u1 and stats(c, ctx)["fallbacks"] == 1


# -- which path solves the constrained samples (qp_path) ------------------------

TWO_SIDED = ConstraintSchedule(input_limits=Limits.symmetric([0.5, 0.5]),
                               output_limits=Limits.symmetric([1e-6, 1e-6]), barrier_time=0.01)
ONE_SIDED = ConstraintSchedule(input_limits=Limits.symmetric([0.5, 0.5]),
                               output_limits=Limits([-math.inf, -1e-6], [1e-6, 1e-6]))


@pytest.mark.parametrize("schedule, kwargs, paths", [
    (None, {}, (None, None)),
    (None, dict(qp_path="dual"), (None, None)),
    (TWO_SIDED, {}, ("dual", "dual")),
    (TWO_SIDED, dict(qp_path="auto"), ("dual", "dual")),
    (TWO_SIDED, dict(on_qp=lambda *a: None), ("general", "general")),
    (TWO_SIDED, dict(solver="osqp"), ("general", "general")),
    (TWO_SIDED, dict(qp_path="dual"), ("dual", "dual")),
    (TWO_SIDED, dict(qp_path="general"), ("general", "general")),
    (TWO_SIDED, dict(qp_path="general", solver="clarabel", on_qp=lambda *a: None), ("general", "general")),
    (ONE_SIDED, {}, ("general", "dual")),
    (ONE_SIDED, dict(qp_path="general"), ("general", "general")),
])
def test_qp_path_chooses_the_path_of_each_axis(ffsms, schedule, kwargs, paths):
    c = LaguerreMPCController([ffsms] * 2, schedule=schedule, **kwargs)
    assert c.axis_paths == paths


@pytest.mark.parametrize("kwargs, match", [
    (dict(qp_path="fast"), r"^qp_path must be one of \('auto', 'dual', 'general'\), got 'fast'$"),
    (dict(qp_path="dual", solver="osqp"), r"^qp_path='dual' needs solver='hildreth', got 'osqp'$"),
    (dict(qp_path="dual", on_qp=lambda *a: None), r"^qp_path='dual' does not call on_qp"),
    (dict(qp_path="dual", schedule=ONE_SIDED), r"^qp_path='dual' needs two-sided limits, axis 0 has"),
])
def test_bad_qp_path_is_named_in_one_line(ffsms, kwargs, match):
    with pytest.raises(ValueError, match=match) as err:
        LaguerreMPCController([ffsms] * 2, **kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kwargs, match", [
    (dict(designs=[]), "one or more LaguerreMPCDesign"),
    (dict(designs=["x"]), "one or more LaguerreMPCDesign"),
    (dict(dt=0.0), "dt must be positive"),
    (dict(solver="cvx"), "solver must be one of"),
    (dict(u_initial=[0.0, 1.0]), "u_initial must have 1 finite entries"),
    (dict(schedule=ConstraintSchedule(input_limits=Limits.symmetric([1.0, 1.0]))),
     "schedule has 2 axes, designs have 1"),
    (dict(schedule="on"), "schedule must be a ConstraintSchedule"),
])
def test_bad_constructor_arguments(ffsms, kwargs, match):
    args = dict(designs=ffsms)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        LaguerreMPCController(args.pop("designs"), **args)


def test_rejects_a_design_that_is_not_the_error_model(ffsms):
    A, B, C = augment(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2))
    d = design_laguerre_mpc(A, B, C.T @ C, 1.0, 1.0, 2, 1.0)
    with pytest.raises(ValueError, match="single-input model on x"):
        LaguerreMPCController(d)


def test_model_acceleration_error_is_the_error_models_e_second_derivative(ffsms):
    """acceleration_error="model": e'' = A[1, 0] e + A[1, 1] e' + B[1] u(t_{k-1}), which for the error
    model of Eq. (4-11) is -K_P e - K_D e' - u (Eq. (4-9) without the disturbance), at every sample."""
    kp, kd = pd_gains(7.532, 0.7)
    c = LaguerreMPCController(ffsms, u_initial=[0.25], acceleration_error="model")
    assert c.acceleration_error == "model"
    ctx = c.CreateDefaultContext()
    K = ffsms.K[0]
    u_prev = 0.25
    for k, (e, ed) in enumerate([(1e-3, -2e-3), (2e-3, 5e-4), (-1e-3, 3e-3)]):
        u = step(c, ctx, k * DT, [e, ed])[0]
        edd = -kp * e - kd * ed - u_prev
        mem = ctx.get_discrete_state(1).CopyToVector()
        assert mem[2] == pytest.approx(edd, rel=1e-14)  # the stored e'' is the model's
        assert u == pytest.approx(u_prev - DT * (K[0] * ed + K[1] * edd + K[2] * e), rel=1e-14)
        u_prev = u


def test_acceleration_offset_and_update_event(ffsms, msd_design):
    cfg = msd.load_config()
    A_m, _, _ = msd.plant_model(cfg)
    c = LaguerreMPCController(msd_design, acceleration_error="model", acceleration_offset=[A_m[1, 0] * cfg.x_d])
    ctx = c.CreateDefaultContext()
    step(c, ctx, 0.0, [-1.0, 0.0])  # at rest at x = 0: x'' = 0, e = -x_d
    assert ctx.get_discrete_state(1).CopyToVector()[2] == pytest.approx(0.0, abs=1e-15)
    # the unrestricted event applies the same update as the discrete one
    d = LaguerreMPCController([ffsms] * 3)
    r = LaguerreMPCController([ffsms] * 3, update_event="unrestricted")
    assert r.update_event == "unrestricted" and d.update_event == "discrete"
    from pydrake.systems.analysis import Simulator

    out = []
    for sys_ in (d, r):
        cx = sys_.CreateDefaultContext()
        sys_.GetInputPort("x_m").FixValue(cx, [1e-3, -2e-3, 5e-4, 2e-3, 1e-3, -1e-3])
        Simulator(sys_, cx).AdvanceTo(0.1)
        out.append(sys_.GetOutputPort("u").Eval(cx).copy())
    assert np.array_equal(out[0], out[1]) and np.all(out[0] != 0)


@pytest.mark.parametrize("kwargs, message", [
    ({"acceleration_error": "filtered"}, "acceleration_error must be one of"),
    ({"update_event": "forced"}, "update_event must be one of"),
    ({"acceleration_offset": [1.0]}, "acceleration_offset needs acceleration_error='model'"),
    ({"acceleration_error": "model", "acceleration_offset": [1.0, 2.0]}, "acceleration_offset must have 1"),
])
def test_sampling_options_are_checked(ffsms, kwargs, message):
    with pytest.raises(ValueError, match=message):
        LaguerreMPCController(ffsms, **kwargs)
