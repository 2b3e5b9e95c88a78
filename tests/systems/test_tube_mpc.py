"""TubeMPCController: ports, the ancillary law, and the closed-loop guarantee on a Scenario 2 sweep.

The sweep (issue #21): 50 model-parameter sets drawn as the Section 5.3.1 Monte-Carlo draws them
(``sample_factors(0, i)`` applied to the nominal, the controller's model perturbed, the plant
nominal, no torque disturbance) on Scenario 1's Cartesian path, analytic plant. The disturbance set
is the declared one (``disturbance_bounds`` around the nominal with Eq. (5-15)'s ranges, its own
seed), the cost "effort" (the PD law alone until the error constraint asks for more), and
e_max = 1.2 x the tube's largest tightening per axis: above t_inf, below the PD law's error on
several samples. The sweep runs to 1.75 s: the x and theta errors peak near 1.5 s, and 6 s would
take over three times as long for the same verdict.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from ffsms_drake.analysis.sampling import apply_factors, sample_factors
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.model.kinematics import inverse_kinematics
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.mpc.disturbance_set import EQ_5_15_RANGES, disturbance_bounds
from ffsms_drake.mpc.tube import design_tube_mpc
from ffsms_drake.planning.quintic import QuinticTrajectory
from ffsms_drake.systems.controllers import CartesianController
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS
from ffsms_drake.systems.planner import QuinticPlanner
from ffsms_drake.systems.tube_mpc import TubeMPCController

DT = 1.0 / 1024.0
GAINS = ControlGains.pd()
NOMINAL = FFSMSParameters.nominal()
TRAJ = QuinticTrajectory.from_boundary(6.0, np.array([0.2675, 1.9220, np.radians(195.0)]),
                                       np.array([-2.0, 1.8, np.radians(170.0)]))
SAMPLES = 50
T_SWEEP = 1.75
E_MAX_FACTOR = 1.2


def _designs(bounds, e_max=None, tighten=True, cost="effort"):
    return [design_tube_mpc(GAINS.kp[j], GAINS.kd[j], DT, R=1e-6,
                            e_max=None if e_max is None else float(e_max[j]),
                            w_bar=float(bounds.w_bar[j]), delta_bar=float(bounds.delta_bar[j]),
                            tighten=tighten, cost=cost)
            for j in range(3)]


def _run(model_params, designs, t_final):
    """The closed loop as diagrams/closed_loop.py wires it (analytic plant, RK3 at dt); returns
    (errors at the samples (n, 3), qp_stats)."""
    b = DiagramBuilder()
    plant = b.AddSystem(make_plant("analytic", NOMINAL))
    planner = b.AddSystem(QuinticPlanner(TRAJ))
    ctrl = b.AddSystem(CartesianController(model_params, GAINS, use_mpc=True))
    mpc = b.AddSystem(TubeMPCController(designs, dt=DT))
    b.Connect(planner.GetOutputPort("desired"), ctrl.GetInputPort("desired"))
    b.Connect(plant.GetOutputPort("measured"), ctrl.GetInputPort("measured"))
    b.Connect(ctrl.GetOutputPort("tau"), plant.GetInputPort("tau"))
    b.Connect(ctrl.GetOutputPort("error"), mpc.GetInputPort("x_m"))
    b.Connect(mpc.GetOutputPort("u"), ctrl.GetInputPort("u_mpc"))
    log = LogVectorOutput(ctrl.GetOutputPort("error"), b, DT)
    diagram = b.Build()
    sim = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=DT,
                                         use_error_control=False), sim)
    ctx = sim.get_mutable_context()
    q0 = inverse_kinematics(NOMINAL, TRAJ.evaluate(0.0)[0], 0.0, 1)  # initial_configuration's
    plant.set_initial_state(plant.GetMyMutableContextFromRoot(ctx), q0, np.zeros(3), 0.0)
    sim.Initialize()
    sim.AdvanceTo(t_final)
    e = log.FindLog(ctx).data()[:3].T.copy()
    stats = mpc.GetOutputPort("qp_stats").Eval(mpc.GetMyContextFromRoot(ctx)).copy()
    return e, stats


@pytest.fixture(scope="module")
def s2_bounds():
    # declared: the model within Eq. (5-15) of the truth (both directions), seed 1 (not the sweep's)
    return disturbance_bounds(NOMINAL, "cartesian", TRAJ, GAINS, DT, parameter_ranges=EQ_5_15_RANGES,
                              samples=100, seed=1)


def _step(system, x_values, u_state=None):
    """Run one update of ``system`` at x_m = x_values; returns (u, qp_stats)."""
    ctx = system.CreateDefaultContext()
    system.GetInputPort("x_m").FixValue(ctx, np.asarray(x_values, float))
    if u_state is not None:
        ctx.SetDiscreteState(0, np.asarray(u_state, float))
    state = system.EvalUniquePeriodicDiscreteUpdate(ctx)
    return state.get_vector(0).CopyToVector(), state.get_vector(2).CopyToVector(), state


def test_ports_and_state():
    d = design_tube_mpc(GAINS.kp[0], GAINS.kd[0], DT, R=1e-6, e_max=None, w_bar=0.0, delta_bar=0.0)
    s = TubeMPCController([d, d, d])
    assert s.GetInputPort("x_m").size() == 6
    assert s.GetOutputPort("u").size() == 3
    assert s.GetOutputPort("qp_stats").size() == len(QP_STATS_FIELDS) == 5
    assert s.num_discrete_state_groups() == 3
    assert s.dt == DT


def test_first_sample_is_the_ancillary_law_on_the_error():
    # first sample: differences 0, so Delta u = -K [0, 0, e]; unconstrained: no QP, u = u_prev + du
    d = design_tube_mpc(GAINS.kp[0], GAINS.kd[0], DT, R=1e-6, e_max=None, w_bar=0.0, delta_bar=0.0)
    s = TubeMPCController([d, d])
    u, stats, _ = _step(s, [1e-3, -2e-3, 0.5, 0.7], u_state=[0.1, -0.2])
    np.testing.assert_allclose(u, [0.1 - d.K[2] * 1e-3, -0.2 + d.K[2] * 2e-3], rtol=0, atol=1e-15)
    assert np.all(stats == 0)


def test_second_sample_uses_the_differences():
    d = design_tube_mpc(GAINS.kp[0], GAINS.kd[0], DT, R=1e-6, e_max=None, w_bar=0.0, delta_bar=0.0)
    s = TubeMPCController(d)
    ctx = s.CreateDefaultContext()
    port = s.GetInputPort("x_m")
    port.FixValue(ctx, np.array([1e-4, 2e-3]))
    state = s.EvalUniquePeriodicDiscreteUpdate(ctx)
    u1 = state.get_vector(0).CopyToVector()[0]
    ctx.SetDiscreteState(state)
    port.FixValue(ctx, np.array([1.5e-4, 1e-3]))
    u2 = s.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector(0).CopyToVector()[0]
    X = np.array([0.5e-4, -1e-3, 1.5e-4])
    assert u2 == pytest.approx(u1 - d.K @ X, abs=1e-15)


def test_nan_input_holds_u_and_counts_a_fallback():
    d = design_tube_mpc(GAINS.kp[0], GAINS.kd[0], DT, R=1e-6, e_max=1e-3, w_bar=1e-6, delta_bar=1e-7)
    s = TubeMPCController(d)
    u, stats, _ = _step(s, [np.nan, 0.0], u_state=[0.3])
    assert u[0] == 0.3 and stats[4] == 1 and np.all(np.isfinite(u))


def test_bad_arguments():
    d = design_tube_mpc(GAINS.kp[0], GAINS.kd[0], DT, R=1e-6, e_max=None, w_bar=0.0, delta_bar=0.0)
    with pytest.raises(ValueError, match="designs"):
        TubeMPCController([])
    with pytest.raises(ValueError, match="designs"):
        TubeMPCController([object()])
    with pytest.raises(ValueError, match="dt"):
        TubeMPCController(d, dt=0.01)
    with pytest.raises(ValueError, match="u_initial"):
        TubeMPCController([d, d], u_initial=[0.0])


def test_ancillary_law_drops_into_the_loop_and_tracks(s2_bounds):
    # the default cost ("lqr") from rest never binds: the loop is the ancillary LQR's
    e, stats = _run(apply_factors(NOMINAL, sample_factors(0, 0)), _designs(s2_bounds, cost="lqr"), 0.5)
    assert np.all(np.isfinite(e)) and np.abs(e).max() < 1e-4
    assert stats[0] == 0 and stats[4] == 0


def test_s2_sweep_tube_keeps_the_constraint_nominal_does_not(s2_bounds):
    free = _designs(s2_bounds)  # no constraint, for the tightening
    t_sup = np.array([max(d.t_inf, d.t_first_max) for d in free])
    e_max = E_MAX_FACTOR * t_sup
    tube = _designs(s2_bounds, e_max)
    nominal = _designs(s2_bounds, e_max, tighten=False)
    assert all(d.t_inf < em for d, em in zip(tube, e_max))
    t0 = time.perf_counter()
    tube_viol = nominal_viol = 0
    tube_max = np.zeros(3)
    nominal_max = np.zeros(3)
    tube_fallbacks = 0
    for i in range(SAMPLES):
        model = apply_factors(NOMINAL, sample_factors(0, i))  # Scenario 2: the model perturbed
        e_t, st_t = _run(model, tube, T_SWEEP)
        e_n, _ = _run(model, nominal, T_SWEEP)
        peak_t, peak_n = np.abs(e_t).max(axis=0), np.abs(e_n).max(axis=0)
        tube_max, nominal_max = np.maximum(tube_max, peak_t / e_max), np.maximum(nominal_max, peak_n / e_max)
        tube_viol += int(np.any(peak_t > e_max))
        nominal_viol += int(np.any(peak_n > e_max))
        tube_fallbacks += int(st_t[4])
    wall = time.perf_counter() - t0
    print(f"\ntube MPC sweep: {SAMPLES} samples x 2 runs to {T_SWEEP} s in {wall:.1f} s; e_max = {e_max}; "
          f"max |e| / e_max tube {tube_max}, nominal {nominal_max}; samples violating: tube {tube_viol}, "
          f"nominal {nominal_viol}; tube fallbacks {tube_fallbacks}")
    assert tube_viol == 0
    assert nominal_viol >= 1
    assert tube_fallbacks == 0
