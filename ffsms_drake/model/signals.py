"""Layouts of the signal vectors the plants exchange (Section 4.4).

``MEASURED_NAMES`` are the 14 sensor signals in the thesis's order. Code reads them by
name: the slices and indices below for arrays (rows of a log, the hot path), the
``Measured`` namedview for one vector where readability matters more than speed
(``Measured(y).theta0``; ``np.array(view)`` copies). The plants' ``state`` output is
(theta0, q1, q2, q3, theta0', q1', q2', q3').
"""

from __future__ import annotations

import numpy as np
from pydrake.common.containers import namedview

from ffsms_drake.model.reduced_model import reduced_model

MEASURED_NAMES = (
    "q1", "q2", "q3",
    "q1dot", "q2dot", "q3dot",
    "theta0", "theta0dot",
    "x_E", "y_E", "theta_E",
    "x_Edot", "y_Edot", "theta_Edot",
)  # fmt: skip

Measured = namedview("Measured", MEASURED_NAMES)

# Slices into the measured vector.
Q = slice(0, 3)
QDOT = slice(3, 6)
THETA0 = 6
THETA0DOT = 7
X = slice(8, 11)
X_E, Y_E, THETA_E = 8, 9, 10
XDOT = slice(11, 14)

SPACES = ("joint", "cartesian")


def tracked_slices(space: str):
    """(position, rate) slices of the measured vector that a controller in ``space`` tracks:
    q, q' in joint space, the end-effector pose and its rates in Cartesian space (Section 4.4)."""
    if space == "joint":
        return Q, QDOT
    if space == "cartesian":
        return X, XDOT
    raise ValueError(f"space must be one of {SPACES}, got {space!r}")


def tracking_error(desired, measured, space: str) -> np.ndarray:
    """[x_d - x, x_d' - x'] (n x 6) from logged desired (n x 9) and measured (n x 14) signals."""
    pos, vel = tracked_slices(space)
    return np.hstack([desired[:, 0:3] - measured[:, pos], desired[:, 3:6] - measured[:, vel]])


def measured_from_state(params, theta0, q, qdot, h_cm=0.0) -> np.ndarray:
    """The 14 measured signals computed from the model, as an array (what the analytic plant outputs)."""
    return np.array(reduced_model(params).measured(
        float(theta0), np.asarray(q, dtype=float).tolist(), np.asarray(qdot, dtype=float).tolist(), float(h_cm)))
