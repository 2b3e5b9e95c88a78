import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from ffsms_drake.systems.disturbance import TorqueDisturbance
from ffsms_drake.systems.noise import MeasurementNoise


def test_disturbance_adds_constant():
    sys = TorqueDisturbance([12.0, 6.0, 4.0])
    ctx = sys.CreateDefaultContext()
    sys.GetInputPort("tau").FixValue(ctx, [1.0, -2.0, 3.0])
    assert np.allclose(sys.GetOutputPort("tau_total").Eval(ctx), [13.0, 4.0, 7.0])
    assert np.allclose(sys.GetOutputPort("d").Eval(ctx), [12.0, 6.0, 4.0])
    assert ctx.num_total_states() == 0
    with pytest.raises(ValueError, match="disturbance d must be a finite vector"):
        TorqueDisturbance([1.0, np.nan, 0.0])


def _noise_samples(variance, seed, t_end, interval=1.0 / 1024.0):
    b = DiagramBuilder()
    n = b.AddSystem(MeasurementNoise(variance, 14, interval))
    c = b.AddSystem(ConstantVectorSource(np.arange(14.0)))
    b.Connect(c.get_output_port(), n.GetInputPort("measured"))
    log = LogVectorOutput(n.GetOutputPort("noisy"), b, interval)
    d = b.Build()
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    d.SetRandomContext(ctx, RandomGenerator(seed))
    sim.AdvanceTo(t_end)
    return log.FindLog(ctx).data() - np.arange(14.0)[:, None]


def test_noise_variance_independence_and_seed():
    w = _noise_samples(1e-8, 7, 1e5 / 14 / 1024)  # ~1e5 samples over all 14 signals
    assert w.size >= 1e5
    assert np.var(w) == pytest.approx(1e-8, rel=0.05)
    assert abs(np.mean(w)) < 5 * 1e-4 / np.sqrt(w.size)
    for i in range(14):  # each signal has the variance on its own
        assert np.var(w[i]) == pytest.approx(1e-8, rel=0.2)
    C = np.corrcoef(w)
    assert np.abs(C[np.triu_indices(14, 1)]).max() < 0.1
    assert np.array_equal(w, _noise_samples(1e-8, 7, 1e5 / 14 / 1024))
    assert not np.array_equal(w, _noise_samples(1e-8, 8, 1e5 / 14 / 1024))


def test_noise_bad_input():
    with pytest.raises(ValueError, match="variance must be finite and >= 0"):
        MeasurementNoise(-1.0)
    with pytest.raises(ValueError, match="sampling_interval must be > 0"):
        MeasurementNoise(1e-8, sampling_interval=0.0)
