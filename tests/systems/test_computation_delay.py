"""ComputationDelay: the command applied one sample, or one measured solve time, late."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Sine, VectorLogSink, ZeroOrderHold

from ffsms_drake.systems.computation_delay import ComputationDelay

PERIOD = 1.0 / 64.0


def _run(mode, solve_time):
    """A sine sampled at PERIOD (the controller's held command) through the delay; logs at 1/1024 s."""
    b = DiagramBuilder()
    sine = b.AddSystem(Sine(np.array([1.0, 2.0]), np.array([7.0, 3.0]), np.zeros(2)))
    hold = b.AddSystem(ZeroOrderHold(PERIOD, 2))
    b.Connect(sine.get_output_port(0), hold.get_input_port())
    st = b.AddSystem(ConstantVectorSource(np.array([1.0, solve_time, 1.0])))
    d = b.AddSystem(ComputationDelay(2, PERIOD, mode))
    b.Connect(hold.get_output_port(), d.GetInputPort("command"))
    b.Connect(st.get_output_port(), d.GetInputPort("solve_time"))
    logs = [b.AddSystem(VectorLogSink(2, 1.0 / 1024.0)) for _ in range(2)]
    b.Connect(hold.get_output_port(), logs[0].get_input_port())
    b.Connect(d.GetOutputPort("applied"), logs[1].get_input_port())
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.25)
    ctx = sim.get_context()
    cmd, app = (lg.FindLog(ctx) for lg in logs)
    return cmd.sample_times(), cmd.data().T, app.data().T


def test_sample_lags_by_one_period_exactly():
    t, cmd, app = _run("sample", 0.0)
    lag = int(round(PERIOD * 1024))
    assert np.any(cmd[lag:] != 0)  # the command moves, so the comparison can fail
    np.testing.assert_array_equal(app[lag:], cmd[:-lag])
    np.testing.assert_array_equal(app[:lag], 0.0)  # u_initial before the first command arrives
    assert not np.array_equal(app, cmd)


def test_solve_time_switches_at_the_measured_time():
    s = 5.0 / 1024.0
    t, cmd, app = _run("solve_time", s)
    # a periodic log at t records the state before the updates of t: the latest sample is t_k < t
    k = np.ceil(t / PERIOD - 1e-9) - 1
    before = (t - k * PERIOD) < s - 1e-12
    prev = np.vstack([np.zeros((int(round(PERIOD * 1024)), 2)), cmd])[:len(cmd)]
    assert before.any() and (~before).any()
    np.testing.assert_array_equal(app[~before], cmd[~before])
    np.testing.assert_array_equal(app[before], prev[before])


def test_solve_time_longer_than_the_period_is_a_sample():
    _, cmd, app = _run("solve_time", 3 * PERIOD)
    _, _, app_sample = _run("sample", 0.0)
    np.testing.assert_array_equal(app, app_sample)


def test_bad_mode_refused():
    with pytest.raises(ValueError, match="mode"):
        ComputationDelay(2, PERIOD, "none")
