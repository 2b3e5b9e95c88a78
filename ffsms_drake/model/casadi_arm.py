"""The arm-model interface as CasADi functions: the expression graph the fast NMPC is built on.

An ``ArmFunctions`` (``model.casadi_functions``, the record shared with ``model.casadi_tree``)
holds, for one model, ``casadi.Function`` objects of its reduced dynamics and of its tracked output; an OCP built on them (``ffsms_drake.mpc.nmpc_casadi``) gets
exact first and second derivatives from CasADi's graph instead of AutoDiffXd passes. Any back-end
of the arm-model interface can provide one; this module builds it for the thesis arm
(``ThesisArmModel``) from the very closed forms of ``model.thesis_arm`` (scalar-generic through
``thesis_arm.trig``), so the graph is not a second copy of the model. A robot from a file gets
the same fields from ``model.casadi_tree``.

Planar, n joints, all in SI units (rad, rad/s, N m, m):

* ``dynamics(q, qd) -> (H, b)``: the reduced inertia H (n x n) and bias b (n) of
  H q'' + b = tau, Eq. (2-57) and Eq. (2-56), at the model's momentum h_CM;
* ``output(q, qd, base) -> (x, xd)``: the end-effector pose (x_E, y_E, theta_E), Eq. (2-9), and
  its rate, Eq. (2-21), from the system CM, at base = [theta0, theta0'];

and ``base_rate_function`` gives theta0' = f(q, qd) from conservation of momentum, Eq. (2-28),
which the planar OCP integrates theta0 with (the shared record does not carry it).
"""

from __future__ import annotations

import casadi

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.casadi_functions import ArmFunctions
from ffsms_drake.model.thesis_arm_model import ThesisArmModel

__all__ = ["arm_functions", "base_rate_function"]


def arm_functions(model, h_cm: float = 0.0) -> ArmFunctions:
    """The ``ArmFunctions`` of ``model`` (a ThesisArmModel, its parameters in use) at the angular
    momentum ``h_cm`` about the system CM (kg m^2/s), built once as SX graphs.

    Raises:
        ValueError: ``model`` is not a ThesisArmModel (a file robot's come from ``model.casadi_tree``).
    """
    q, qd, c, coef = _core(model, h_cm)
    base = casadi.SX.sym("base", 2)
    H11, H12, H13, H22, H23, H33 = c.H  # Eq. (2-57)
    H = casadi.vertcat(casadi.horzcat(H11, H12, H13), casadi.horzcat(H12, H22, H23),
                       casadi.horzcat(H13, H23, H33))
    b = casadi.vertcat(*c.b)  # Eq. (2-56): C* q' + g_h
    dynamics = casadi.Function("dynamics", [q, qd], [H, b], ["q", "qd"], ["H", "b"])
    # ``measured`` reads the base rate from the core: the given theta0' stands for it, so the output
    # is the closed forms' at any base rate (the OCP passes Eq. (2-28)'s)
    c.th0d = base[1]
    y = arm.measured(coef, c, base[0], [q[0], q[1], q[2]], [qd[0], qd[1], qd[2]])
    output = casadi.Function("output", [q, qd, base],
                             [casadi.vertcat(*y[8:11]), casadi.vertcat(*y[11:14])],  # Eq. (2-9), Eq. (2-21)
                             ["q", "qd", "base"], ["x", "xd"])
    return ArmFunctions(n=3, dynamics=dynamics, output=output)


def base_rate_function(model, h_cm: float = 0.0) -> casadi.Function:
    """casadi.Function (q, qd) -> theta0' (rad/s) of ``model`` (a ThesisArmModel) at h_CM = ``h_cm``:
    conservation of momentum, Eq. (2-28).

    Raises:
        ValueError: ``model`` is not a ThesisArmModel.
    """
    q, qd, c, _ = _core(model, h_cm)
    return casadi.Function("base_rate", [q, qd], [c.th0d], ["q", "qd"], ["theta0d"])  # Eq. (2-28)


def _core(model, h_cm):
    """(q, qd, the closed forms' Core on them, the Coefficients) for SX symbols q, qd."""
    if not isinstance(model, ThesisArmModel):
        raise ValueError(f"model.casadi_arm takes a ThesisArmModel, got {type(model).__name__} "
                         "(a robot from a file: model.casadi_tree)")
    coef = arm.coefficients(model.params)
    q, qd = casadi.SX.sym("q", 3), casadi.SX.sym("qd", 3)
    return q, qd, arm.evaluate(coef, q[0], q[1], q[2], qd[0], qd[1], qd[2], float(h_cm)), coef
