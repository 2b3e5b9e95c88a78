"""Zero-mean Gaussian measurement noise on the measured signals (Section 5.5)."""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Gain, RandomSource


class MeasurementNoise(Diagram):
    """measured_noisy = measured + sigma * w, w independent standard normal per signal.

    .. pydrake_system::

        name: MeasurementNoise
        input_ports:
        - measured
        output_ports:
        - noisy
        - noise

    w comes from Drake's RandomSource, a new independent sample every
    ``sampling_interval`` seconds held in between (a zero-order-held white
    sequence, as a sampled noise block in Simulink). It is seeded through the
    context: ``diagram.SetRandomContext(context, RandomGenerator(seed))`` gives
    the same run for the same seed (call it before setting initial states).

    Args:
        variance: sigma^2 per signal (scalar or one per signal), in the
            signals' squared units (rad^2, m^2, ...).
        size: number of signals (14 for the thesis's measured vector).
        sampling_interval: s between samples (default 1/1024 s, the MPC period).
    """

    def __init__(self, variance, size: int = 14, sampling_interval: float = 1.0 / 1024.0):
        super().__init__()
        var = np.broadcast_to(np.asarray(variance, dtype=float), (size,)).copy()
        if not np.all(np.isfinite(var)) or np.any(var < 0):
            raise ValueError(f"noise variance must be finite and >= 0, got {variance!r}")
        if not sampling_interval > 0:
            raise ValueError(f"sampling_interval must be > 0, got {sampling_interval!r}")
        self.variance = var
        builder = DiagramBuilder()
        w = builder.AddNamedSystem("w", RandomSource(RandomDistribution.kGaussian, size, sampling_interval))
        sigma = builder.AddNamedSystem("sigma", Gain(np.sqrt(var)))
        add = builder.AddNamedSystem("add", Adder(2, size))
        builder.Connect(w.get_output_port(0), sigma.get_input_port())
        builder.Connect(sigma.get_output_port(), add.get_input_port(1))
        builder.ExportInput(add.get_input_port(0), "measured")
        builder.ExportOutput(add.get_output_port(), "noisy")
        builder.ExportOutput(sigma.get_output_port(), "noise")
        builder.BuildInto(self)
