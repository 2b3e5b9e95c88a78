"""A robot file's joint position limits, and how far a joint path leaves them (math only).

URDF ``<limit lower upper>`` of a revolute or prismatic joint (SDFormat ``<limit>``) is read by
Drake's parser into the MultibodyPlant's position limits; a continuous joint has none (+-inf).
A continuous MultibodyPlant does not enforce them (only a discrete plant's SAP solver would),
so the loop checks them itself (``diagrams.run_guard``) and the path pre-check refuses a
planned path that leaves them (``planning.path_check.quintic_limit_exit``).

A joint counts as out of its limits when it is beyond them by more than ``LIMIT_SLACK``
(1e-9 rad or m): a path that ends exactly on a limit and is tracked to rounding stays in.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: rad (m for a prismatic joint): how far past a limit rounding may carry a joint that is on it
LIMIT_SLACK = 1e-9


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Position limits of the arm joints: ``names``, ``lower``, ``upper`` (rad, m; +-inf: none)
    and ``prismatic`` (per joint, for the units of a message)."""

    names: tuple
    lower: np.ndarray
    upper: np.ndarray
    prismatic: tuple

    @property
    def any(self) -> bool:
        """Whether any joint has a finite limit."""
        return bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())

    def excursion(self, q) -> np.ndarray:
        """How far each joint is beyond its limits at q (rad, m; 0 inside), signed: > 0 above
        the upper limit, < 0 below the lower one."""
        q = np.asarray(q, float)
        above = np.maximum(q - self.upper, 0.0)
        below = np.maximum(self.lower - q, 0.0)
        return np.where(above > 0, above, -below)

    def in_file_units(self, i: int, value: float) -> float:
        """A value of joint i in the file's units: deg, or m for a prismatic joint."""
        return float(value) if self.prismatic[i] else float(np.degrees(value))

    def describe(self, i: int, value: float) -> str:
        """A joint value in the file's units, with its unit."""
        return f"{self.in_file_units(i, value):.6g} {'m' if self.prismatic[i] else 'deg'}"

    def limit_text(self, i: int, side: int) -> str:
        """"upper limit 90 deg" / "lower limit -0.2 m" of joint i (side > 0: upper)."""
        limit = self.upper[i] if side > 0 else self.lower[i]
        return f"{'upper' if side > 0 else 'lower'} limit {self.describe(i, limit)}"

    def finite(self) -> dict:
        """{joint: [lower, upper]} of the joints with a limit, in the file's units (deg, m)."""
        return {name: [self.in_file_units(i, x) if np.isfinite(x) else None for x in (self.lower[i], self.upper[i])]
                for i, name in enumerate(self.names) if np.isfinite(self.lower[i]) or np.isfinite(self.upper[i])}


def joint_limits(model) -> JointLimits:
    """The arm joints' position limits of a FreeFloatingModel, from its MultibodyPlant."""
    plant = model.plant
    joints = [plant.GetJointByName(n) for n in model.joint_names]
    lower = np.array([j.position_lower_limits()[0] for j in joints], float)
    upper = np.array([j.position_upper_limits()[0] for j in joints], float)
    prismatic = tuple(j.type_name() == "prismatic" for j in joints)
    return JointLimits(tuple(model.joint_names), lower, upper, prismatic)


__all__ = ["JointLimits", "LIMIT_SLACK", "joint_limits"]
