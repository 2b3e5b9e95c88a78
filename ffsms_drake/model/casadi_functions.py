"""The CasADi functions of an arm model that the fast NMPC's optimal control problem is built from
(math only): one small record shared by the thesis arm's closed forms (``casadi_arm``) and a
robot file's expression graph (``casadi_tree``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi


@dataclass(frozen=True)
class ArmFunctions:
    """An arm's reduced dynamics and tracked output as CasADi Functions (SX graphs: exact first and
    second derivatives by algorithmic differentiation).

    Fields:
        n: the number of arm joints (q, q' in R^n; rad and rad/s, m and m/s for prismatic joints).
        dynamics: Function (q, q') -> (H, b): the arm's H*(q) q'' + b*(q, q') = tau with the base
            eliminated by momentum conservation (Eq. (2-56), Eq. (2-57)); H n x n (kg m^2), b n (N m).
        output: Function (q, q', base) -> (x, x'), the tracked end-effector output in the world
            frame with the system CM at the origin (Eq. (2-8)). Planar: base = [theta0, theta0']
            (rad, rad/s), x = [x_E, y_E, theta_E] (m, m, rad), x' its rates. Spatial: base = the
            base's quaternion [w, x, y, z], x = [p_E; vec(R_E)] (12: m, then R_E's columns
            stacked), x' = [v_E; omega_E] (6: m/s, rad/s). The implementation documents how
            the base's velocity is found.
    """

    n: int
    dynamics: casadi.Function
    output: casadi.Function


__all__ = ["ArmFunctions"]
