"""The arm-model interface: what every controller, estimator, planner and plant asks of a
free-floating arm, whatever computes it.

Two back-ends implement it with the same conventions (so a law never asks which):

* ``FreeFloatingModel`` (``free_floating``): any URDF / SDFormat tree on Drake's
  MultibodyPlant, planar or spatial;
* ``ThesisArmModel`` (``thesis_arm_model``): the thesis's planar 3-link arm by the closed forms
  of Chapter 2 (``thesis_arm``), kept because they are fast; the tests check it against the
  first on the thesis arm's URDF (``urdf.ffsms_urdf``).

The base is eliminated by momentum conservation; the arm's equation of motion is
H*(q) q'' + b*(q, q') = tau (Eq. (2-56)), with J*(q) the end-effector Jacobian at zero momentum
(Eq. (2-37)). Conventions (see ``free_floating`` for the full statement):

* planar mode: rows (x_E', y_E', theta_E'), m/s and rad/s; ``momentum`` is (P_x, P_y, h_z) or a
  float h_z (the thesis's h_CM) with zero linear momentum; a base pose is (x, y, theta) or theta;
* spatial mode: rows [w; v]; ``momentum`` is [h; P]; a base pose is a RigidTransform;
* J* in the world frame by default (the thesis's J = R0 J*, Eq. (4-13)), ``expressed_in="base"``
  for the base frame (J*, Eq. (2-37)); momentum about the system CM in the world frame;
  end-effector poses with the system CM at the world origin (Eq. (2-8));
* parameter factors for sweeps: ``set_parameter_factors({name: factor})``; names are the
  links with mass (``body_names``): each one's mass and, with it, its rotational inertia
  (Eq. (5-15)); the thesis arm also takes its lengths ``l1``..``l3``, ``r0``..``r3``.
"""

from __future__ import annotations

import abc
import math

import numpy as np


_FLOAT = np.dtype(float)
_add = np.add.reduce  # what ndarray.sum calls, without its wrapper (the torque laws' hot path)


class ModelError(ValueError):
    """A model or an argument the arm model refuses; the one-line message names the element."""


def check_vector(x, n: int, name: str) -> np.ndarray:
    """``x`` as n finite floats, or ModelError naming ``name``."""
    if type(x) is np.ndarray and x.dtype is _FLOAT and x.shape == (n,):
        v = x  # already n floats (the torque laws' q and q' at every stage): asarray would return it
    else:
        try:
            v = np.asarray(x, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ModelError(f"{name} must be {n} numbers, got {x!r}") from None
    # a finite sum proves every entry finite (one pass; the hot path of the torque laws)
    if v.shape != (n,) or not (math.isfinite(float(_add(v))) or np.all(np.isfinite(v))):
        raise ModelError(f"{name} must be {n} finite numbers, got {x!r}")
    return v


class ArmModel(abc.ABC):
    """A free-floating arm with its base eliminated by momentum conservation (see the module).

    q in rad (m for prismatic joints), q' in rad/s; H* in kg m^2, b* and torques in N m.
    """

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of arm joints."""

    @property
    @abc.abstractmethod
    def mode(self) -> str:
        """"planar" or "spatial"."""

    @property
    @abc.abstractmethod
    def joint_names(self) -> tuple:
        """Arm joint names, in the order of q."""

    @property
    @abc.abstractmethod
    def body_names(self) -> tuple:
        """The links with mass (base first), the names ``set_parameter_factors`` takes."""

    @abc.abstractmethod
    def H_star(self, q, base_pose=None) -> np.ndarray:
        """H*(q), n x n, kg m^2 (the thesis's H, Eq. (2-57))."""

    @abc.abstractmethod
    def reduced_bias(self, q, qdot, momentum=None, base_pose=None) -> np.ndarray:
        """b*(q, q'), N m: the thesis's C* q' + g_h of Eq. (2-56) for its arm."""

    @abc.abstractmethod
    def arm_dynamics(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*) at (q, q'): the same values as ``H_star`` and ``reduced_bias``, in one pass."""

    def reduced_dynamics(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*, v_b) at (q, q'): ``arm_dynamics`` and ``base_velocity`` together, what a plant
        integrating the reduced dynamics needs at every stage (a back-end may share one pass)."""
        H, b = self.arm_dynamics(q, qdot, momentum, base_pose)
        return H, b, self.base_velocity(q, qdot, momentum, base_pose)

    @abc.abstractmethod
    def J_star(self, q, base_pose=None, expressed_in: str = "world") -> np.ndarray:
        """J*(q): the end-effector twist at zero momentum is J* q' (rows per mode)."""

    @abc.abstractmethod
    def J_star_dot(self, q, qdot, momentum=None, base_pose=None, expressed_in="world") -> np.ndarray:
        """dJ*/dt along (q', v_b) with the base moving at ``base_velocity``, per second."""

    def J_star_dot_times_qdot(self, q, qdot, momentum=None, base_pose=None,
                              expressed_in="world") -> np.ndarray:
        """J*' q', m/s^2 and rad/s^2."""
        return self.J_star_dot(q, qdot, momentum, base_pose, expressed_in) @ check_vector(qdot, self.n, "qdot")

    @abc.abstractmethod
    def task_terms(self, q, qdot, momentum=None, base_pose=None):
        """(H*, b*, J*, a_0), world frame: the end-effector acceleration is x'' = J* q'' + a_0, a_0
        the acceleration at q'' = 0 with the base reacting and the momentum kept (J*' q' at zero
        momentum, Eq. (4-14))."""

    @abc.abstractmethod
    def base_velocity(self, q, qdot, momentum=None, base_pose=None) -> np.ndarray:
        """The base velocity that carries ``momentum``: planar (x', y' m/s, theta' rad/s), theta'
        the thesis's (h_CM - 0Dq q') / 0D of Eq. (2-28); spatial [w; v]."""

    @abc.abstractmethod
    def end_effector_pose(self, q, base_attitude=None):
        """The end-effector pose with the system CM at the world origin: planar
        [x_E, y_E, theta_E] (m, rad; Eq. (2-9)), spatial a RigidTransform."""

    @abc.abstractmethod
    def singularity_measure(self, q) -> float:
        """|det J*| for a square J* (m^2 for the thesis's arm, Eq. (2-38)), else the product of
        J*'s singular values."""

    @abc.abstractmethod
    def set_parameter_factors(self, factors=None) -> None:
        """Scale parameters for a sweep: {name: factor > 0} (see the module), None to restore the
        nominal values. Every later evaluation uses them."""


__all__ = ["ArmModel", "ModelError", "check_vector"]
