"""WatchedParameters: the analytic plant and the closed-form laws compute with the Context's numeric
parameters however they got there (their setters, or Drake's raw API before the Simulator's
initialization), bit for bit what a system built with those values computes."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant
from ffsms_drake.systems.torque_laws import CartesianTorqueLaw, JointSpaceTorqueLaw
from tests.helpers import random_parameters

TAU = [3.0, -1.0, 0.5]
Q0, QD0 = [0.3, 1.2, -0.4], [0.1, -0.2, 0.05]


def _run_plant(plant, set_context=None, t=0.05):
    """The plant's state and measured signals after ``t`` s under a constant torque."""
    b = DiagramBuilder()
    b.AddSystem(plant)
    src = b.AddSystem(ConstantVectorSource(TAU))
    b.Connect(src.get_output_port(), plant.get_input_port())
    d = b.Build()
    sim = Simulator(d)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    plant.set_initial_state(ctx, Q0, QD0, 0.2)
    if set_context is not None:
        set_context(ctx)
    sim.AdvanceTo(t)
    return np.concatenate([ctx.get_continuous_state_vector().CopyToVector(),
                           plant.GetOutputPort("measured").Eval(ctx)])


def test_the_plant_reads_parameters_set_through_drakes_own_api(rng):
    """A Context changed with get_mutable_numeric_parameter (no set_parameters) before the run: the
    initialization finds it and the run is bit for bit that of a plant built with the values."""
    p, h = random_parameters(rng), 0.7
    built = _run_plant(AnalyticFFSMSPlant(p, h))
    plant = AnalyticFFSMSPlant(FFSMSParameters.nominal())
    assert not plant.parameters_moved

    def raw(ctx):
        ctx.get_mutable_numeric_parameter(0).SetFromVector([*p.m, *p.I, *p.l, *p.r])
        ctx.get_mutable_numeric_parameter(1).SetFromVector([h])

    got = _run_plant(plant, raw)
    assert plant.parameters_moved
    assert np.array_equal(got, built)
    assert not np.array_equal(got, _run_plant(AnalyticFFSMSPlant(FFSMSParameters.nominal())))


def test_the_plant_at_its_defaults_never_reads_the_context_and_gives_the_same_numbers(rng):
    p = random_parameters(rng)
    fast = AnalyticFFSMSPlant(p, 0.3)
    a = _run_plant(fast)
    assert not fast.parameters_moved  # the defaults found at initialization: nothing to read
    slow = AnalyticFFSMSPlant(p, 0.3)
    b = _run_plant(slow, lambda ctx: slow.set_parameters(ctx, p, 0.3))
    assert slow.parameters_moved and np.array_equal(a, b)


@pytest.mark.parametrize("law_class", [JointSpaceTorqueLaw, CartesianTorqueLaw])
def test_a_laws_model_parameter_is_read_however_it_was_set(rng, law_class):
    """The law's ``model`` parameter written raw, then found at initialization: the same torque as a
    law built with the model; a wrong length is refused naming the parameter."""
    p = random_parameters(rng)
    extra = 0.4 if law_class is JointSpaceTorqueLaw else 0.05
    kw = {"h_cm": extra} if law_class is JointSpaceTorqueLaw else {"singularity_threshold": extra}
    built = law_class(p, ControlGains.pd(), **kw)
    law = law_class(FFSMSParameters.nominal(), ControlGains.pd())
    d = [0.5, 0.8, 0.2, 0.1, 0.0, -0.1, 0.0, 0.0, 0.0]
    y = [*Q0, *QD0, 0.2, 0.01, 0.7, 1.6, 0.3, 0.02, -0.03, 0.04]
    x = np.array(d + y + ([0.0] if law_class is CartesianTorqueLaw else []))
    outs = []
    for system, edit in ((built, None), (law, lambda c: c.get_mutable_numeric_parameter(0).SetFromVector(
            law.model_vector(p, extra)))):
        sim = Simulator(system)
        ctx = sim.get_mutable_context()
        system.GetInputPort("inputs").FixValue(ctx, x)
        if edit is not None:
            edit(ctx)
        sim.Initialize()
        outs.append(system.GetOutputPort("tau").Eval(ctx))
    assert law.parameters_moved
    assert np.array_equal(outs[0], outs[1])
    assert law.threshold(ctx) == extra if law_class is CartesianTorqueLaw else True
    with pytest.raises(ValueError, match="model: 16 finite values"):
        law.set_model_vector(ctx, [1.0, 2.0])
