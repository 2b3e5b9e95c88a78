"""The measured-signal layout of every robot, defined once (Section 4.4).

A plant's ``measured`` vector for n arm joints, in world coordinates:

* planar (2n + 8): q (n), q' (n), theta0, theta0', the end-effector pose (x_E, y_E, theta_E)
  and its rates. For the thesis's 3-link arm these are its 14 sensor signals, in its order;
  the base position is not measured (the laws need none: a world-frame J* does not depend on
  where the base is, and with the CM at the origin it follows from q and theta0);
* spatial (2n + 26): q (n), q' (n), the base position (3), attitude as a unit quaternion
  (w, x, y, z) (4), twist [w; v] (6), then the end-effector's position, quaternion and twist.

:class:`MeasuredLayout` gives the slices and the names for any (n, mode); code reads entries
by name: the slices for arrays (rows of a log, the hot path), a ``namedview`` for one vector
where readability matters more (``Measured(y).theta0``; ``np.array(view)`` copies). The
module-level constants are the thesis arm's layout (n = 3, planar), derived from the class.
The analytic plant's ``state`` output is (theta0, q1, q2, q3, theta0', q1', q2', q3').
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.common.containers import namedview

from ffsms_drake.model.reduced_model import reduced_model

MODES = ("planar", "spatial")
SPACES = ("joint", "cartesian")

_PLANAR_TAIL = ("theta0", "theta0dot", "x_E", "y_E", "theta_E", "x_Edot", "y_Edot", "theta_Edot")
_SPATIAL_TAIL = tuple(f"base_{k}" for k in ("x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz",
                                               "vx", "vy", "vz")) + \
    tuple(f"ee_{k}" for k in ("x", "y", "z", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "vx", "vy", "vz"))


class MeasuredLayout:
    """Where each signal sits in the measured vector of n joints in a mode.

    Attributes: ``q``, ``qdot`` (slices), and planar ``theta0``, ``theta0dot`` (indices),
    ``ee_pose``, ``ee_rate`` (slices); spatial ``base_position``, ``base_quaternion``,
    ``base_twist``, ``ee_position``, ``ee_quaternion``, ``ee_twist`` (slices); ``size``;
    ``names`` (one per entry). ``joint_only``: the [q, q'] vector alone (2n, the encoders),
    what a plant's ``joint_measured`` port gives a joint-space law. ``motors``: a flexible-joint
    plant's ``flexible_measured``, the layout followed by the motor angles theta (n, link side,
    rad; slice ``theta_m``) and their rates (``theta_mdot``), names ``theta_m1``.., ``theta_m1dot``...
    ``segments``: the number p of passive joints of flexible links, whose angles (slice ``phi``, rad:
    the bending a strain gauge on each piece reads) and rates (``phidot``) follow the motors', names
    ``phi1``.., ``phi1dot``.. (0: none, the layout of flexible joints alone).
    """

    def __init__(self, n: int, mode: str, joint_only: bool = False, motors: bool = False, segments: int = 0):
        if mode not in MODES:
            raise ValueError(f"mode must be 'planar' or 'spatial', got {mode!r}")
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        self.n, self.mode, self.joint_only = int(n), mode, bool(joint_only)
        self.q, self.qdot = slice(0, n), slice(n, 2 * n)
        b = 2 * n
        head = tuple(f"q{i + 1}" for i in range(n)) + tuple(f"q{i + 1}dot" for i in range(n))
        if joint_only:
            self.size, self.names = b, head
        elif mode == "planar":
            self.theta0, self.theta0dot = b, b + 1
            self.ee_pose, self.ee_rate = slice(b + 2, b + 5), slice(b + 5, b + 8)
            self.size, self.names = b + 8, head + _PLANAR_TAIL
        else:
            self.base_position, self.base_quaternion = slice(b, b + 3), slice(b + 3, b + 7)
            self.base_twist = slice(b + 7, b + 13)
            self.ee_position, self.ee_quaternion = slice(b + 13, b + 16), slice(b + 16, b + 20)
            self.ee_twist = slice(b + 20, b + 26)
            self.size, self.names = b + 26, head + _SPATIAL_TAIL
        self.motors = bool(motors)
        if motors:
            s = self.size
            self.theta_m, self.theta_mdot = slice(s, s + n), slice(s + n, s + 2 * n)
            self.size += 2 * n
            self.names += tuple(f"theta_m{i + 1}" for i in range(n)) + tuple(f"theta_m{i + 1}dot" for i in range(n))
        self.segments = int(segments)
        if segments:
            s, p = self.size, self.segments
            self.phi, self.phidot = slice(s, s + p), slice(s + p, s + 2 * p)
            self.size += 2 * p
            self.names += tuple(f"phi{i + 1}" for i in range(p)) + tuple(f"phi{i + 1}dot" for i in range(p))

    def tracked(self, space: str):
        """(position, rate) slices a controller in ``space`` tracks: q, q' in joint space, the
        end-effector pose and its rates in planar Cartesian space (Section 4.4). Spatial
        Cartesian space tracks a rotation (see ``control.free_floating_law``): no slice."""
        if space == "joint":
            return self.q, self.qdot
        if space == "cartesian" and self.mode == "planar" and not self.joint_only:
            return self.ee_pose, self.ee_rate
        raise ValueError(f"no tracked slices for space {space!r} in {self.mode} mode"
                         + (" (joint signals only)" if self.joint_only else ""))

    def index(self, name: str) -> int:
        """The position of the signal ``name`` (ValueError naming the signals when unknown)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"no measured signal {name!r}; signals: {', '.join(self.names)}") from None

    def view(self):
        """A ``namedview`` type over this layout's names."""
        return _view(self.names)


@functools.lru_cache(maxsize=None)
def _view(names):
    return namedview("Measured", names)


#: The thesis arm's layout: 3 joints, planar (the 14 signals of Section 4.4).
THESIS_LAYOUT = MeasuredLayout(3, "planar")
MEASURED_NAMES = THESIS_LAYOUT.names
Measured = THESIS_LAYOUT.view()

# Slices into the thesis arm's measured vector.
Q, QDOT = THESIS_LAYOUT.q, THESIS_LAYOUT.qdot
THETA0, THETA0DOT = THESIS_LAYOUT.theta0, THESIS_LAYOUT.theta0dot
X, XDOT = THESIS_LAYOUT.ee_pose, THESIS_LAYOUT.ee_rate
X_E, Y_E, THETA_E = range(X.start, X.stop)


def tracked_slices(space: str):
    """(position, rate) slices of the thesis arm's measured vector tracked in ``space``."""
    if space not in SPACES:
        raise ValueError(f"space must be one of {SPACES}, got {space!r}")
    return THESIS_LAYOUT.tracked(space)


def tracking_error(desired, measured, space: str, layout: MeasuredLayout = THESIS_LAYOUT) -> np.ndarray:
    """[x_d - x, x_d' - x'] (rows x 2m) from logged desired (rows x 3m) and measured signals
    (rows x ``layout.size``), for joint space or planar Cartesian space."""
    pos, vel = layout.tracked(space)
    m = pos.stop - pos.start
    return np.hstack([desired[:, 0:m] - measured[:, pos], desired[:, m:2 * m] - measured[:, vel]])


def measured_from_state(params, theta0, q, qdot, h_cm=0.0) -> np.ndarray:
    """The 14 measured signals computed from the model, as an array (what the analytic plant outputs)."""
    return np.array(reduced_model(params).measured(
        float(theta0), np.asarray(q, dtype=float).tolist(), np.asarray(qdot, dtype=float).tolist(), float(h_cm)))
