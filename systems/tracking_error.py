"""The tracking error e = x_d - x, e' = x_d' - x' of the thesis arm's measured signals, in C++.

A Drake Multiplexer and MatrixGain (Section 4.4): the thesis arm's closed-form controllers and the
nonlinear MPC's logged error use it.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, MatrixGain, Multiplexer

from ffsms_drake.model.signals import tracked_slices


def tracking_error_matrix(space: str) -> np.ndarray:
    """D (6 x 23) with [e; e'] = D [desired (9); measured (14)], e = x_d - x.

    Joint space tracks q, q' (measured 0:6); Cartesian space the end-effector
    pose and rates (measured 8:14), Section 4.4.
    """
    pos, vel = tracked_slices(space)
    D = np.zeros((6, 23))
    for i in range(3):
        D[i, i] = D[3 + i, 3 + i] = 1.0
        D[i, 9 + pos.start + i] = D[3 + i, 9 + vel.start + i] = -1.0
    return D


class TrackingError(Diagram):
    """e = x_d - x and e' = x_d' - x' from the desired and the measured signals, in C++.

    .. pydrake_system::

        name: TrackingError
        input_ports:
        - desired
        - measured
        output_ports:
        - error
        - position_error

    - ``desired`` (9): x_d, x_d', x_d'' (the planner's output).
    - ``measured`` (14): the sensor vector of Section 4.4.
    - ``error`` (6): [e, e'] (rad and rad/s in joint space; m, m, rad and rates in Cartesian space).
    - ``position_error`` (3): e alone (for the PID integral).

    A Multiplexer and a MatrixGain (:func:`tracking_error_matrix`); no state.

    Args:
        space: "joint" or "cartesian".
    """

    def __init__(self, space: str):
        super().__init__()
        builder = DiagramBuilder()
        mux = builder.AddNamedSystem("stack", Multiplexer([9, 14]))
        gain = builder.AddNamedSystem("difference", MatrixGain(tracking_error_matrix(space)))
        split = builder.AddNamedSystem("split", Demultiplexer([3, 3]))
        builder.Connect(mux.get_output_port(0), gain.get_input_port())
        builder.Connect(gain.get_output_port(), split.get_input_port(0))
        builder.ExportInput(mux.get_input_port(0), "desired")
        builder.ExportInput(mux.get_input_port(1), "measured")
        builder.ExportOutput(gain.get_output_port(), "error")
        builder.ExportOutput(split.get_output_port(0), "position_error")
        builder.BuildInto(self)
        self.set_name(f"tracking_error_{space}")



__all__ = ["TrackingError", "tracking_error_matrix"]
