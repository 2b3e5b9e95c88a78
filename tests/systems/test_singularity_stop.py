"""The singularity stop's parts: sigma_0 from the start, the shortfall rate, and a sampled law's stop."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_config import ControllerConfig
from ffsms_drake.diagrams.loop_config import LoopConfig, TrajectoryConfig
from ffsms_drake.systems.controllers import DynamicSingularityError
from ffsms_drake.systems.singularity_stop import SingularitySign, shortfall_rate, shortfall_rate_one


def test_sign_is_set_at_initialization_and_has_no_feedthrough():
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource([-0.3, 0.0, 2.0]))
    sign = b.AddSystem(SingularitySign(3))
    b.Connect(src.get_output_port(), sign.GetInputPort("measure"))
    d = b.Build()
    ctx = d.CreateDefaultContext()
    sctx = sign.GetMyContextFromRoot(ctx)
    assert np.array_equal(sign.GetOutputPort("sigma_0").Eval(sctx), [0.0, 0.0, 0.0])  # not known yet
    d.ExecuteInitializationEvents(ctx)
    assert np.array_equal(sign.GetOutputPort("sigma_0").Eval(sctx), [-1.0, 1.0, 1.0])  # zero counts as +1
    assert not sign.HasAnyDirectFeedthrough()  # it closes the loop law -> sign -> law


def test_shortfall_rate():
    assert shortfall_rate_one(0.1, 1.0, 0.3) == 0.0
    assert shortfall_rate_one(0.1, 1.0, 0.04) == pytest.approx(0.06)
    assert shortfall_rate_one(0.1, 1.0, -0.3) == pytest.approx(0.4)  # det J* changed sign: below
    assert shortfall_rate_one(0.1, 0.0, -0.3) == 0.0  # sigma_0 not known: |measure|
    assert np.allclose(shortfall_rate(0.1, [1.0, -1.0, 0.0], [0.3, 0.3, -0.05]), [0.0, 0.4, 0.05])


def _stop_time(sampling: str) -> float:
    tr = TrajectoryConfig(space="cartesian", start=[0.2675, 1.9220, 195.0], end=[-3.5, 2.5, 150.0])
    cfg = LoopConfig(plant="analytic", trajectory=tr, t_final=3.5,
                     controller=ControllerConfig(kind="pd_mpc", sampling=sampling))
    with pytest.raises(DynamicSingularityError, match=r"dynamic singularity at t = 3\.\d+ s") as err:
        simulate(cfg)
    return float(str(err.value).split("t = ")[1].split(" s")[0])


def test_a_sampled_law_stops_at_the_step_after_its_sample():
    """With ``controller.sampling: zoh`` the law, and its shortfall (a forward-Euler sum), are evaluated at
    the samples only: the run stops at the end of the step after the first sample below the threshold, a
    sample instant itself, a few periods after the continuous law's stop (at its 1/1024 s steps: 3.17285 s;
    the held torque's path crosses a little later, between the samples at 3.1729 and 3.1738 s)."""
    dt = ControllerConfig().mpc.dt
    t_continuous, t_sampled = _stop_time("continuous"), _stop_time("zoh")
    assert abs(t_sampled / dt - round(t_sampled / dt)) < 1e-3  # a sample instant (printed to 1e-6 s)
    assert t_continuous < t_sampled <= t_continuous + 4 * dt
