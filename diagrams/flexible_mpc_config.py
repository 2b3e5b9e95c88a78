"""``controller.kind: flexible_mpc``: the linear MPC on the flexible robot's own model
(``systems.flexible_mpc``, docs/flexibility.md), its YAML keys, their checks and its controller.

Note: no ``from __future__ import annotations`` here, pydrake's typed loader needs the real field types.
"""

import dataclasses
import math
import typing

Optional = typing.Optional


@dataclasses.dataclass
class FlexibleMPCConfig:
    """The MPC of ``controller.kind: flexible_mpc`` on a robot with ``robot.flexibility``.

    Re-linearised (AutoDiffXd) at every sample of ``dt`` seconds about the measured state of its
    model (the controller's parameters, the robot's flexibility), it predicts ``horizon`` samples and
    weighs per sample: ``q_position`` and ``q_rate`` (one per tracked axis, or one for all) on the
    tracking error (1/m^2, 1/rad^2) and its rate, ``q_deflection_rate`` on each spring's
    theta' - q' and each flexible link piece's phi' (s^2/rad^2), ``q_joint_rate`` on each arm joint's
    rate q' (s^2/rad^2: it damps a redundant arm's null space), ``r_rate`` (per joint or one) on
    the torque's change per sample (1/(N m)^2). ``tau_max``: joint-torque limits (N m, per joint or
    one; null: none), a QP (Clarabel through MathematicalProgram) when the unconstrained optimum breaks
    one. ``disturbance_gain``: per sample, of the joint-torque disturbance estimate in [0, 1].
    """

    dt: float = 1.0 / 128.0
    horizon: int = 32
    q_position: list[float] = dataclasses.field(default_factory=lambda: [1.0e6])
    q_rate: list[float] = dataclasses.field(default_factory=lambda: [1.0e3])
    q_deflection_rate: float = 1.0e2
    q_joint_rate: float = 1.0
    r_rate: list[float] = dataclasses.field(default_factory=lambda: [1.0e-4])
    tau_max: Optional[list[float]] = None
    disturbance_gain: float = 0.5


def check_flexible_mpc(loop, bad) -> None:
    """The refusals of ``controller.kind: flexible_mpc`` that need no parsed model."""
    c, f = loop.controller, loop.controller.flexible_mpc
    field = "controller.flexible_mpc"
    if loop.robot.flexibility is None:
        bad("controller.kind", "flexible_mpc predicts with the flexible robot's model: needs robot.flexibility")
    dt = f.dt
    if not (math.isfinite(dt) and dt > 0 and math.log2(dt) == round(math.log2(dt))):
        bad(f"{field}.dt", f"must be a power of two in seconds (1/128: the integrator's steps divide it), got {dt}")
    if not (isinstance(f.horizon, int) and 1 <= f.horizon <= 400):
        bad(f"{field}.horizon", f"must be an integer in [1, 400] (samples), got {f.horizon}")
    for k in ("q_position", "q_rate", "r_rate", "tau_max"):
        v = getattr(f, k)
        if v is None:
            continue
        if not v or not all(math.isfinite(x) and (x > 0 if k in ("r_rate", "tau_max") else x >= 0) for x in v):
            bad(f"{field}.{k}", f"must be finite numbers {'> 0' if k in ('r_rate', 'tau_max') else '>= 0'}, got {v}")
    for k in ("q_deflection_rate", "q_joint_rate"):
        if not (math.isfinite(getattr(f, k)) and getattr(f, k) >= 0):
            bad(f"{field}.{k}", f"must be a finite number >= 0, got {getattr(f, k)}")
    if not (math.isfinite(f.disturbance_gain) and 0.0 <= f.disturbance_gain <= 1.0):
        bad(f"{field}.disturbance_gain", f"must be in [0, 1], got {f.disturbance_gain}")
    if c.deflection_damping:
        bad("controller.deflection_damping", "not with flexible_mpc (its cost damps the deflection rates)")
    if c.sampling != "continuous":
        bad("controller.sampling", "flexible_mpc samples itself (controller.flexible_mpc.dt)")
    if loop.trajectory.planner == "optimized":
        bad("trajectory.planner", "flexible_mpc tracks the quintic reference (an optimized plan is not wired for it)")
    if loop.thrusters is not None:
        bad("thrusters", "flexible_mpc's model has a free-floating base")
    if not loop.is_thesis_arm and loop.model.inertia_factors:
        bad("model.inertia_factors", "flexible_mpc's model is the robot's file (its flexible MultibodyPlant)")


def _per(values, n: int, field: str) -> tuple:
    from ffsms_drake.common.yaml_config import ConfigError

    if len(values) == 1:
        return tuple(float(values[0]) for _ in range(n))
    if len(values) != n:
        raise ConfigError(f"{field}: one value, or one per entry ({n}), got {len(values)}")
    return tuple(float(v) for v in values)


def make_flexible_mpc(loop, law, start):
    """The ``FlexibleMPCController`` of ``loop``: its model the flexible robot with the controller's
    parameters (``flexibility_config.make_flexible_plant(loop, model=True)``), the rigid ``law``'s
    error, the start's quintic."""
    from ffsms_drake.diagrams.flexibility_config import make_flexible_plant
    from ffsms_drake.mpc.flexible_mpc import FlexibleMPCSettings
    from ffsms_drake.systems.flexible_mpc import FlexibleMPCController

    f, field = loop.controller.flexible_mpc, "controller.flexible_mpc"
    model = make_flexible_plant(loop, model=True)
    n, m = model.n, law.m
    settings = FlexibleMPCSettings(
        dt=f.dt, N=f.horizon, q_position=_per(f.q_position, m, f"{field}.q_position"),
        q_rate=_per(f.q_rate, m, f"{field}.q_rate"), q_deflection_rate=f.q_deflection_rate,
        q_joint_rate=f.q_joint_rate,
        r_rate=_per(f.r_rate, n, f"{field}.r_rate"),
        tau_max=None if f.tau_max is None else _per(f.tau_max, n, f"{field}.tau_max"))
    h = None if loop.is_thesis_arm else loop.controller_momentum()  # the thesis arm's h_CM: angular only
    P = None if h is None or len(h) < 3 else (h[3:6] if len(h) == 6 else h[0:2])
    return FlexibleMPCController(model, law, start.trajectory.evaluate, settings, disturbance_gain=f.disturbance_gain,
                                 linear_momentum=P)


__all__ = ["FlexibleMPCConfig", "check_flexible_mpc", "make_flexible_mpc"]
