"""``robot.flexibility``: flexible joints and flexible links of the simulated robot (issue #33),
loadable from YAML, and the flexible plant of a loop (``systems.flexible_plant.FlexiblePlant``).

Note: no ``from __future__ import annotations`` here, pydrake's typed loader needs the real field types.
"""

import dataclasses
import math
import typing

from ffsms_drake.common.yaml_config import ConfigError

Optional = typing.Optional


@dataclasses.dataclass
class FlexibleJointsConfig:
    """Every arm joint a motor rotor and a torsional spring-damper (``model.flexible_joints``).

    One value per joint, or one for all: ``stiffness`` k (N m/rad; ``.inf``: the rotor rigid on its
    link), ``damping`` d (N m s/rad), ``rotor_inertia`` J_m (kg m^2, motor side), ``gear_ratio`` N
    (the rotor's reflected inertia is N^2 J_m).
    """

    stiffness: list[float] = dataclasses.field(default_factory=list)
    damping: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    rotor_inertia: list[float] = dataclasses.field(default_factory=lambda: [1.0e-4])
    gear_ratio: list[float] = dataclasses.field(default_factory=lambda: [100.0])


@dataclasses.dataclass
class FlexibleLinksConfig:
    """Links as chains of rigid pieces on spring-damper joints (``model.flexible_links``).

    ``links``: their names (the thesis's arm: link1, link2, link3); per link (or one for all) the
    bending stiffness ``EI`` (N m^2) and the ``damping`` of each passive joint (N m s/rad);
    ``segments`` per link; the tube's ``radius`` (m, its pieces' inertia).
    """

    links: list[str] = dataclasses.field(default_factory=list)
    EI: list[float] = dataclasses.field(default_factory=list)
    damping: list[float] = dataclasses.field(default_factory=lambda: [0.0])
    segments: int = 4
    radius: float = 0.05


@dataclasses.dataclass
class FlexibilityConfig:
    """Which parts of the simulated robot are compliant (the controller's model stays rigid)."""

    joints: Optional[FlexibleJointsConfig] = None
    links: Optional[FlexibleLinksConfig] = None


def _per(values, count: int, field: str) -> tuple:
    if len(values) == 1:
        return tuple(float(values[0]) for _ in range(count))
    if len(values) != count:
        raise ConfigError(f"{field}: one value, or one per entry ({count}), got {len(values)}")
    return tuple(float(v) for v in values)


def joint_flexibility(cfg: FlexibleJointsConfig, n: int):
    """The ``JointFlexibility`` of ``cfg`` for n joints (ConfigError naming the field)."""
    from ffsms_drake.model.arm_model import ModelError
    from ffsms_drake.model.flexible_joints import JointFlexibility

    base = "robot.flexibility.joints"
    if not cfg.stiffness:
        raise ConfigError(f"{base}.stiffness: give the joints' stiffness (N m/rad)")
    flex = JointFlexibility(*(_per(getattr(cfg, k), n, f"{base}.{k}")
                              for k in ("stiffness", "damping", "rotor_inertia", "gear_ratio")))
    try:
        flex.check(n)
    except ModelError as e:
        raise ConfigError(f"{base}.{e}") from None
    return flex


def link_flexibility(cfg: FlexibleLinksConfig):
    """The ``LinkFlexibility`` of ``cfg`` (ConfigError naming the field)."""
    from ffsms_drake.model.arm_model import ModelError
    from ffsms_drake.model.flexible_links import LinkFlexibility

    base = "robot.flexibility.links"
    if not cfg.links or not cfg.EI:
        raise ConfigError(f"{base}: name the flexible links and give their EI (N m^2)")
    k = len(cfg.links)
    flex = LinkFlexibility(tuple(cfg.links), _per(cfg.EI, k, f"{base}.EI"), _per(cfg.damping, k, f"{base}.damping"),
                           cfg.segments, cfg.radius)
    try:
        flex.check()
    except ModelError as e:
        raise ConfigError(f"{base}.{e}") from None
    return flex


def check_flexibility(loop) -> None:
    """The refusals of a flexible loop that need no parsed model (ConfigError naming the field)."""
    f = loop.robot.flexibility
    kv = loop.controller.deflection_damping
    if loop.controller.kind == "flexible_mpc":
        from ffsms_drake.diagrams.flexible_mpc_config import check_flexible_mpc

        def bad(field, message):
            raise ConfigError(f"{field}: {message}")

        check_flexible_mpc(loop, bad)
    if f is None:
        if kv:
            raise ConfigError("controller.deflection_damping: damps the spring deflection of flexible joints: "
                              "needs robot.flexibility.joints")
        return
    if loop.plant != "multibody":
        raise ConfigError("plant: a flexible robot is simulated on its MultibodyPlant (plant: multibody)")
    if f.joints is None and f.links is None:
        raise ConfigError("robot.flexibility: give joints, links or both")
    if f.joints is not None:
        joint_flexibility(f.joints, 1 if len(f.joints.stiffness) <= 1 else len(f.joints.stiffness))
    if f.links is not None:
        link_flexibility(f.links)
        if loop.robot.inertia_factors:
            raise ConfigError("robot.inertia_factors: not with flexible links (a link is cut into pieces)")
    if loop.controller.deflection_manifold and not kv:
        raise ConfigError("controller.deflection_manifold: corrects the fast term of controller.deflection_damping: "
                          "give its gains")
    if kv and f.joints is None:
        raise ConfigError("controller.deflection_damping: needs robot.flexibility.joints (motor angles)")
    if not all(math.isfinite(k) and k >= 0 for k in kv):
        raise ConfigError(f"controller.deflection_damping: must be finite and >= 0 (N m s/rad), got {kv}")
    if loop.estimator.kind != "none":
        raise ConfigError("estimator: the estimators' models are rigid; not with robot.flexibility")


def make_flexible_plant(loop, model: bool = False):
    """The ``FlexiblePlant`` of a loop with ``robot.flexibility``: the thesis's arm from its URDF
    (``model.urdf``, planar), a file robot from its URDF. ``model``: the controller's (the thesis
    arm's model parameters and h_CM; a file robot's file is its own model)."""
    from ffsms_drake.model.arm_model import ModelError
    from ffsms_drake.systems.flexible_plant import FlexiblePlant

    r, f = loop.robot, loop.robot.flexibility
    try:
        if loop.is_thesis_arm:
            from ffsms_drake.model.urdf import ffsms_urdf

            params = loop.model_parameters() if model else loop.plant_parameters()
            text, mode, ee, base = ffsms_urdf(params), "planar", ("end_effector", [0.0, 0.0, 0.0]), None
        else:
            from ffsms_drake.model.model_file import read_model_text

            path = loop.robot_path()
            if path.suffix.lower() != ".urdf":
                raise ConfigError(f"robot.file: a flexible robot is read from URDF, got {path.name}")
            text, mode, ee, base = read_model_text(path), r.resolved_mode, (r.end_effector.link, r.end_effector.offset), r.base
        from ffsms_drake.model.free_floating import FreeFloatingModel

        n = FreeFloatingModel.from_string(text, "urdf", base=base, end_effector=ee, mode=mode).n
        joints = joint_flexibility(f.joints, n) if f.joints is not None else None
        links = link_flexibility(f.links) if f.links is not None else None
        if loop.controller.deflection_damping:
            _per(loop.controller.deflection_damping, n, "controller.deflection_damping")
        return FlexiblePlant(text, mode=mode, base=base, end_effector=ee, joints=joints, links=links,
                             h_cm=(loop.controller_h_cm() if model else loop.plant_h_cm()) if loop.is_thesis_arm else 0.0)
    except ModelError as e:
        raise ConfigError(f"robot.flexibility: {e}") from e


def deflection_gains(loop, n: int) -> tuple:
    """``controller.deflection_damping`` per joint (N m s/rad)."""
    return _per(loop.controller.deflection_damping, n, "controller.deflection_damping")


def deflection_stiffness(loop, n: int):
    """The joints' stiffness (N m/rad) the composite law's fast term needs with
    ``controller.deflection_manifold`` (the slow manifold's deflection tau / k), else None."""
    if not loop.controller.deflection_manifold:
        return None
    return joint_flexibility(loop.robot.flexibility.joints, n).stiffness


def simulate_flexible(loop):
    """Run a flexible loop (``closed_loop.simulate``, the torque logged); returns (LoopResult, its
    plant's ``flexible_measured`` log, rows x ``MeasuredLayout(n, mode, motors=True).size``)."""
    from ffsms_drake.diagrams.closed_loop import build_loop, simulate_built
    from ffsms_drake.diagrams.loop_result import logged

    diagram, h = build_loop(loop, log_torque=True)
    held = []
    result = simulate_built(diagram, h, loop, on_simulator=held.append)
    return result, logged(h, held[0].get_context(), "log_flexible")


__all__ = ["FlexibilityConfig", "FlexibleJointsConfig", "FlexibleLinksConfig", "check_flexibility",
           "deflection_gains", "deflection_stiffness", "joint_flexibility", "link_flexibility", "make_flexible_plant", "simulate_flexible"]
