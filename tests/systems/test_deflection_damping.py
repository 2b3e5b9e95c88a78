"""The composite law's fast term: about zero (the plain term), or about the slow manifold, where it
vanishes while the rigid law's torque ramps (Spong's)."""

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from ffsms_drake.model.signals import MeasuredLayout
from ffsms_drake.systems.deflection_damping import DeflectionDamping

LAYOUT = MeasuredLayout(2, "planar", motors=True)
K, KV, RATE = np.array([1e4, np.inf]), np.array([30.0, 20.0]), np.array([50.0, -20.0])  # N m/rad, N m s/rad, N m/s


def _tau_on_the_slow_manifold(stiffness, t=0.2):
    """The fast term's output at t while tau_rigid = 5 + RATE t and theta' - q' = RATE / k (joint 1; joint 2
    rigid, its motor's rate its link's)."""
    b = DiagramBuilder()
    fast = b.AddSystem(DeflectionDamping(LAYOUT, KV, stiffness))
    ramp = b.AddSystem(Integrator(2))
    rate = b.AddSystem(ConstantVectorSource(RATE))
    b.Connect(rate.get_output_port(), ramp.get_input_port())
    b.Connect(ramp.get_output_port(), fast.GetInputPort("tau_rigid"))
    y = np.zeros(LAYOUT.size)
    y[LAYOUT.qdot] = [0.3, -0.1]
    y[LAYOUT.theta_mdot] = y[LAYOUT.qdot] + np.where(np.isfinite(K), RATE / K, 0.0)
    measured = b.AddSystem(ConstantVectorSource(y))
    b.Connect(measured.get_output_port(), fast.GetInputPort("flexible_measured"))
    sim = Simulator(b.Build())
    sim.get_mutable_integrator().set_target_accuracy(1e-12)
    ramp.set_integral_value(ramp.GetMyMutableContextFromRoot(sim.get_mutable_context()), [5.0, 5.0])
    sim.Initialize()
    sim.AdvanceTo(t)
    ctx = sim.get_context()
    tau_rigid = ramp.get_output_port().Eval(ramp.GetMyContextFromRoot(ctx))
    return fast.GetOutputPort("tau").Eval(fast.GetMyContextFromRoot(ctx)), tau_rigid


def test_about_the_slow_manifold_the_fast_term_vanishes_while_the_torque_ramps():
    tau, tau_rigid = _tau_on_the_slow_manifold(K)
    # a first-order derivative filter follows a ramp's slope exactly once its start has decayed (50 T)
    np.testing.assert_allclose(tau, tau_rigid, rtol=0, atol=1e-9)


def test_the_plain_term_damps_the_slow_manifolds_deflection_rate_too():
    tau, tau_rigid = _tau_on_the_slow_manifold(None)
    np.testing.assert_allclose(tau - tau_rigid, [-KV[0] * RATE[0] / K[0], 0.0], rtol=1e-12)
