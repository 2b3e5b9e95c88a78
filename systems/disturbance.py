"""A constant joint-torque disturbance added to the actuator torques (Eq. (5-5))."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource


class TorqueDisturbance(Diagram):
    """tau_total = tau + d, with d constant (e.g. joint friction, Section 5.2).

    .. pydrake_system::

        name: TorqueDisturbance
        input_ports:
        - tau
        output_ports:
        - tau_total
        - d

    Ports (N m, size 3 unless ``d`` is longer): ``tau`` the commanded torques,
    ``tau_total`` what reaches the plant, ``d`` the disturbance itself.
    Built from Drake's ConstantVectorSource and Adder (evaluated in C++).

    Args:
        d: the constant disturbance, N m.
    """

    def __init__(self, d):
        super().__init__()
        d = np.asarray(d, dtype=float)
        if d.ndim != 1 or not np.all(np.isfinite(d)):
            raise ValueError(f"disturbance d must be a finite vector, got {d!r}")
        self.d = d
        builder = DiagramBuilder()
        src = builder.AddNamedSystem("d", ConstantVectorSource(d))
        add = builder.AddNamedSystem("add", Adder(2, d.size))
        builder.Connect(src.get_output_port(), add.get_input_port(1))
        builder.ExportInput(add.get_input_port(0), "tau")
        builder.ExportOutput(add.get_output_port(), "tau_total")
        builder.ExportOutput(src.get_output_port(), "d")
        builder.BuildInto(self)
