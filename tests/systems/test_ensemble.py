"""The ensemble systems of systems/ensemble.py one by one: ports, state, feedthrough, and every member
equal to its single-member system (AnalyticFFSMSPlant, TrackingError, the torque laws,
LaguerreMPCController). The closed loops they make are checked in tests/diagrams/test_ensemble.py.

Layout: every vector holds N members per signal, signal-major (entry k * N + i is signal k of
member i)."""

import numpy as np
import pytest

from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.model.signals import measured_from_state
from ffsms_drake.mpc.design import error_model_design
from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant
from ffsms_drake.systems.ensemble import (
    EnsembleAnalyticPlant,
    EnsembleLaguerreMPC,
    EnsembleTorqueLaw,
    EnsembleTrackingError,
)
from ffsms_drake.systems.laguerre_mpc import LaguerreMPCController
from ffsms_drake.systems.torque_laws import CartesianTorqueLaw, JointSpaceTorqueLaw
from ffsms_drake.systems.tracking_error import TrackingError
from tests.helpers import fix_stop_inputs, random_parameters

DT = 1.0 / 1024.0
Q0 = np.radians([45.0, 110.0, 40.0])


def _members(rng, n):
    return [random_parameters(rng, spread=0.05) for _ in range(n)]


def _stack(rows):
    """Per-member vectors (n rows of k signals) as one signal-major vector (k * n)."""
    return np.asarray(rows, dtype=float).T.ravel()


def _member(v, i, n):
    """Member i's signals out of a signal-major vector."""
    return np.asarray(v).reshape(-1, n)[:, i]


def _states(rng, n):
    """(q, q', theta0) of n members near the Section 4.5 start, away from dynamic singularities."""
    return Q0 + rng.normal(scale=0.3, size=(n, 3)), rng.normal(size=(n, 3)), rng.uniform(-1, 1, n)


def _feedthrough(system, inp, out):
    return system.HasDirectFeedthrough(system.GetInputPort(inp).get_index(), system.GetOutputPort(out).get_index())


# -- EnsembleAnalyticPlant ----------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 4])
def test_plant_ports_and_state(rng, n):
    plant = EnsembleAnalyticPlant(_members(rng, n))
    assert plant.n == n and plant.num_input_ports() == 1 and plant.num_output_ports() == 1
    assert plant.GetInputPort("tau").size() == 3 * n
    assert plant.GetOutputPort("measured").size() == 14 * n
    ctx = plant.CreateDefaultContext()
    assert ctx.num_continuous_states() == 7 * n  # theta0, q, q' per member: theta0' follows from h_CM
    assert ctx.num_discrete_state_groups() == 0 and ctx.num_abstract_states() == 0
    assert not plant.HasAnyDirectFeedthrough()  # measured is state only: no algebraic loop with a law
    with pytest.raises(ValueError, match="ensemble size must be an integer >= 1, got 0"):
        EnsembleAnalyticPlant([])


@pytest.mark.parametrize("n, h_cm", [(1, 0.0), (3, 0.0), (3, 2.5)])
def test_plant_members_are_the_single_plant_bit_for_bit(rng, n, h_cm):
    """Outputs and time derivatives of each member equal AnalyticFFSMSPlant's for its own parameters."""
    ps = _members(rng, n)
    plant = EnsembleAnalyticPlant(ps, h_cm)
    ctx = plant.CreateDefaultContext()
    q, qd, th0 = _states(rng, n)
    tau = rng.normal(scale=20.0, size=(n, 3))
    plant.set_initial_state(ctx, q, qd, th0)
    plant.GetInputPort("tau").FixValue(ctx, _stack(tau))
    y = plant.GetOutputPort("measured").Eval(ctx)
    xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
    for i, p in enumerate(ps):
        single = AnalyticFFSMSPlant(p, h_cm)
        sc = single.CreateDefaultContext()
        single.set_initial_state(sc, q[i], qd[i], th0[i])
        single.GetInputPort("tau").FixValue(sc, tau[i])
        assert np.array_equal(_member(y, i, n), single.GetOutputPort("measured").Eval(sc))
        assert np.array_equal(_member(xdot, i, n), single.EvalTimeDerivatives(sc).CopyToVector())
    # the members are not all the same system: their parameters show in the rates
    if n > 1:
        assert not np.array_equal(_member(xdot, 0, n), _member(xdot, 1, n))


# -- EnsembleTrackingError ----------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_tracking_error_ports_and_members(rng, space, n):
    s = EnsembleTrackingError(space, n)
    assert s.GetInputPort("desired").size() == 9 and s.GetInputPort("measured").size() == 14 * n
    assert s.GetOutputPort("error").size() == 6 * n and s.GetOutputPort("position_error").size() == 3 * n
    ctx = s.CreateDefaultContext()
    assert ctx.num_total_states() == 0
    for inp in ("desired", "measured"):
        assert _feedthrough(s, inp, "error") and _feedthrough(s, inp, "position_error")
    d, y = rng.normal(size=9), rng.normal(size=(n, 14))
    s.GetInputPort("desired").FixValue(ctx, d)
    s.GetInputPort("measured").FixValue(ctx, _stack(y))
    e, ep = s.GetOutputPort("error").Eval(ctx), s.GetOutputPort("position_error").Eval(ctx)
    single = TrackingError(space)
    sc = single.CreateDefaultContext()
    single.GetInputPort("desired").FixValue(sc, d)
    for i in range(n):
        single.GetInputPort("measured").FixValue(sc, y[i])
        assert np.array_equal(_member(e, i, n), single.GetOutputPort("error").Eval(sc))
        assert np.array_equal(_member(ep, i, n), single.GetOutputPort("position_error").Eval(sc))
    with pytest.raises(ValueError, match="space must be one of"):
        EnsembleTrackingError("polar", n)
    with pytest.raises(ValueError, match="ensemble size must be an integer >= 1"):
        EnsembleTrackingError(space, 0)


# -- EnsembleTorqueLaw --------------------------------------------------------------------------

LAWS = [("joint", ControlGains.pd(), False), ("joint", ControlGains.pid(), False), ("joint", ControlGains.pd(), True),
        ("cartesian", ControlGains.pd(), False), ("cartesian", ControlGains.pid(), False),
        ("cartesian", ControlGains.pd(), True)]
LAW_IDS = ["joint-pd", "joint-pid", "joint-pd_mpc", "cartesian-pd", "cartesian-pid", "cartesian-pd_mpc"]


@pytest.mark.parametrize("space, gains, use_mpc", LAWS, ids=LAW_IDS)
def test_torque_law_ports_and_feedthrough(nominal, space, gains, use_mpc):
    n = 4
    law = EnsembleTorqueLaw(ReducedModel(nominal), n, gains, use_mpc, space)
    sizes = {"desired": 9, "measured": 14 * n}
    if gains.has_integral:
        sizes["integral"] = 3 * n
    if use_mpc:
        sizes["u_mpc"] = 3 * n
    if space == "cartesian":  # the singularity stop's sigma_0 and integrated shortfall, one per member
        sizes["sigma_0"] = n
        sizes["shortfall"] = n
    assert law.num_input_ports() == len(sizes)
    assert {law.get_input_port(k).get_name(): law.get_input_port(k).size() for k in range(len(sizes))} == sizes
    # a Cartesian law adds tau_and_shortfall and singularity_measure (systems.singularity_stop)
    assert law.num_output_ports() == 1 + 2 * (space == "cartesian") and law.GetOutputPort("tau").size() == 3 * n
    assert law.CreateDefaultContext().num_total_states() == 0  # the PID integral is a Drake Integrator outside
    for name in sizes:  # evaluated in continuous time from every input
        assert _feedthrough(law, name, "tau")


@pytest.mark.parametrize("space, gains, use_mpc", LAWS, ids=LAW_IDS)
@pytest.mark.parametrize("n, shared_model", [(1, True), (3, True), (3, False)], ids=["one", "shared-model", "own-models"])
def test_torque_law_members_are_the_single_law_bit_for_bit(rng, space, gains, use_mpc, n, shared_model):
    """Each member's torque equals the single-member law's (Eq. (4-3), Eq. (4-6), Eq. (4-8) in joint space,
    Eq. (4-20), Eq. (4-23), Eq. (4-25) in Cartesian space) on that member's inputs and model."""
    ps = _members(rng, n)
    models = [ps[0]] * n if shared_model else ps
    model = ReducedModel(ps[0]) if shared_model else ReducedModel.stack(ps)
    law = EnsembleTorqueLaw(model, n, gains, use_mpc, space)
    ctx = law.CreateDefaultContext()
    fix_stop_inputs(law, ctx)
    q, qd, th0 = _states(rng, n)
    y = np.array([measured_from_state(p, th0[i], q[i], qd[i]) for i, p in enumerate(ps)])
    y[:, 11:14] += rng.normal(scale=0.05, size=(n, 3))  # camera rates off J q', as in the noisy runs
    d, z, u = rng.normal(size=9), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    law.GetInputPort("desired").FixValue(ctx, d)
    law.GetInputPort("measured").FixValue(ctx, _stack(y))
    if gains.has_integral:
        law.GetInputPort("integral").FixValue(ctx, _stack(z))
    if use_mpc:
        law.GetInputPort("u_mpc").FixValue(ctx, _stack(u))
    tau = law.GetOutputPort("tau").Eval(ctx)
    Single = JointSpaceTorqueLaw if space == "joint" else CartesianTorqueLaw
    for i in range(n):
        single = Single(models[i], gains, use_mpc)
        sc = single.CreateDefaultContext()
        parts = ([d, y[i]] + ([z[i]] if gains.has_integral else []) + ([u[i]] if use_mpc else [])
                 + ([[0.0]] if space == "cartesian" else []))  # sigma_0 not known, as the ensemble's
        single.GetInputPort("inputs").FixValue(sc, np.concatenate(parts))
        assert np.array_equal(_member(tau, i, n), single.GetOutputPort("tau").Eval(sc))
    assert np.abs(tau).max() > 1.0
    # the post-hoc series of the loop's logs gives what the port gives
    series = law.torque_series(d[None], _stack(y)[None], _stack(z)[None] if gains.has_integral else None,
                               _stack(u)[None] if use_mpc else None)
    assert np.array_equal(series[0], tau)


def test_torque_law_rejects_bad_arguments(nominal):
    model, pd = ReducedModel(nominal), ControlGains.pd()
    with pytest.raises(TypeError, match="model must be a ReducedModel, got FFSMSParameters"):
        EnsembleTorqueLaw(nominal, 2, pd)
    with pytest.raises(TypeError, match="gains must be ControlGains, got tuple"):
        EnsembleTorqueLaw(model, 2, (1.0, 2.0))
    with pytest.raises(ValueError, match="space must be one of"):
        EnsembleTorqueLaw(model, 2, pd, space="polar")
    with pytest.raises(ValueError, match="singularity_threshold must be positive"):
        EnsembleTorqueLaw(model, 2, pd, space="cartesian", singularity_threshold=0.0)
    with pytest.raises(ValueError, match="ensemble size must be an integer >= 1"):
        EnsembleTorqueLaw(model, 0, pd)
    law = EnsembleTorqueLaw(model, 2, ControlGains.pid())
    with pytest.raises(ValueError, match="needs integral exactly for PID"):
        law.torque_series(np.zeros((1, 9)), np.zeros((1, 28)))


# -- EnsembleLaguerreMPC ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def designs():
    """Three different per-axis designs, so that an axis mix-up would show."""
    g = ControlGains.pd()
    return [error_model_design(g.kp[0], g.kd[0]), error_model_design(40.0, 9.0), error_model_design(80.0, 12.0)]


def _step(system, context, t, x_m):
    """One periodic update at time t with input x_m; returns u after it (as tests/systems/test_laguerre_mpc.py)."""
    context.SetTime(t)
    system.GetInputPort("x_m").FixValue(context, np.asarray(x_m, dtype=float))
    context.get_mutable_discrete_state().SetFrom(system.EvalUniquePeriodicDiscreteUpdate(context))
    return system.GetOutputPort("u").Eval(context).copy()


@pytest.mark.parametrize("n", [1, 4])
def test_mpc_ports_state_and_sampling(designs, n):
    mpc = EnsembleLaguerreMPC(designs, n)
    assert mpc.num_input_ports() == 1 and mpc.GetInputPort("x_m").size() == 6 * n
    assert mpc.num_output_ports() == 2
    assert mpc.GetOutputPort("u").size() == 3 * n and mpc.GetOutputPort("qp_stats").size() == 5
    assert not mpc.HasAnyDirectFeedthrough()  # u is state: no algebraic loop through the law
    ctx = mpc.CreateDefaultContext()
    assert ctx.num_continuous_states() == 0 and ctx.num_abstract_states() == 0
    assert ctx.num_discrete_state_groups() == 2  # u; e' at the previous sample and the started flag
    assert ctx.get_discrete_state(0).size() == 3 * n and ctx.get_discrete_state(1).size() == 3 * n + 1
    attr = mpc.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attr.period_sec() == DT and attr.offset_sec() == 0.0


@pytest.mark.parametrize("n", [1, 3])
def test_mpc_members_are_the_single_controller_bit_for_bit(rng, designs, n):
    """Eq. (3-30) and Eq. (3-32) per member and axis: u of every member equals LaguerreMPCController's
    fed with that member's errors, sample after sample."""
    mpc = EnsembleLaguerreMPC(designs, n)
    ctx = mpc.CreateDefaultContext()
    singles = [LaguerreMPCController(designs) for _ in range(n)]
    sctx = [s.CreateDefaultContext() for s in singles]
    for k in range(6):
        xm = rng.normal(scale=1e-3, size=(n, 6))  # per member [e (3), e' (3)]
        u = _step(mpc, ctx, k * DT, _stack(xm))
        for i, (s, c) in enumerate(zip(singles, sctx)):
            assert np.array_equal(_member(u, i, n), _step(s, c, k * DT, xm[i]))
        assert np.all(mpc.GetOutputPort("qp_stats").Eval(ctx) == 0.0)
    assert np.abs(u).max() > 0.0


def test_mpc_rejects_bad_arguments_and_names_a_diverged_member(designs):
    with pytest.raises(ValueError, match="designs must be three LaguerreMPCDesign"):
        EnsembleLaguerreMPC(designs[:2], 2)
    with pytest.raises(ValueError, match="dt must be positive"):
        EnsembleLaguerreMPC(designs, 2, dt=0.0)
    with pytest.raises(ValueError, match="ensemble size must be an integer >= 1"):
        EnsembleLaguerreMPC(designs, 0)
    mpc = EnsembleLaguerreMPC(designs, 3)
    ctx = mpc.CreateDefaultContext()
    xm = np.zeros((3, 6))
    xm[1, 4] = np.nan
    with pytest.raises(FloatingPointError, match="ensemble member 1 of 3: non-finite u_MPC at t = 0.000000 s"):
        _step(mpc, ctx, 0.0, _stack(xm))
