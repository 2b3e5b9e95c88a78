"""Layouts of the signal vectors the plants exchange (Section 4.4).

``MEASURED_NAMES`` are the 14 sensor signals in the thesis's order;
``STATE_NAMES`` the common plant state output. Use the namedview classes for
readable access (``Measured(vector).theta0``); ``np.array(view)`` copies.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.containers import namedview

from ffsms_drake.barycentric import end_effector_lengths
from ffsms_drake.inertia import generalized_inertia_row0

MEASURED_NAMES = (
    "q1", "q2", "q3",
    "q1dot", "q2dot", "q3dot",
    "theta0", "theta0dot",
    "x_E", "y_E", "theta_E",
    "x_Edot", "y_Edot", "theta_Edot",
)  # fmt: skip
STATE_NAMES = ("theta0", "q1", "q2", "q3", "theta0dot", "q1dot", "q2dot", "q3dot")

Measured = namedview("Measured", MEASURED_NAMES)
PlantState = namedview("PlantState", STATE_NAMES)

# Slices into the measured vector.
Q = slice(0, 3)
QDOT = slice(3, 6)
THETA0 = 6
THETA0DOT = 7
X = slice(8, 11)
XDOT = slice(11, 14)


def measured_from_state(params, theta0, q, qdot, h_cm=0.0) -> np.ndarray:
    """The 14 measured signals computed from the model (used by the analytic plant).

    The same formulas as ``kinematics.end_effector_state`` (Eqs. (2-9), (2-20),
    (2-21), (2-28)), written in scalars because this runs at every integrator stage.
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    e0, e1, e2, e3 = end_effector_lengths(params).tolist()
    q1, q2, q3 = q.tolist()
    u1, u2, u3 = qdot.tolist()
    p2 = q1 + q2
    p3 = p2 + q3
    c1, c2, c3 = e1 * math.cos(q1), e2 * math.cos(p2), e3 * math.cos(p3)
    s1, s2, s3 = e1 * math.sin(q1), e2 * math.sin(p2), e3 * math.sin(p3)
    cs3, ss3 = c3, s3  # suffix sums: the columns of [0j11, 0J12] (Eq. (2-20))
    cs2, ss2 = c2 + cs3, s2 + ss3
    cs1, ss1 = c1 + cs2, s1 + ss2
    cs0, ss0 = e0 + cs1, ss1
    D, Dq = generalized_inertia_row0(params, q)
    th0d = (h_cm - float(Dq @ qdot)) / float(D)  # Eq. (2-28)
    vx = -(ss0 * th0d + ss1 * u1 + ss2 * u2 + ss3 * u3)  # base-frame velocity, Eq. (2-20)
    vy = cs0 * th0d + cs1 * u1 + cs2 * u2 + cs3 * u3
    c, s = math.cos(theta0), math.sin(theta0)
    return np.array([
        q1, q2, q3, u1, u2, u3, theta0, th0d,
        c * cs0 - s * ss0, s * cs0 + c * ss0, theta0 + p3,  # Eq. (2-9)
        c * vx - s * vy, s * vx + c * vy, th0d + u1 + u2 + u3,  # Eq. (2-21)
    ])
