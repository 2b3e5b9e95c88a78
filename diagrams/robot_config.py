"""Configuration of a closed loop on a robot from a URDF/SDFormat file, loadable from YAML.

A scenario's ``base`` with a ``robot:`` entry is one of these instead of the thesis's
``ClosedLoopConfig``; the controllers (``ControllerConfig``: kind, omega_n, zeta, mpc,
sampling) are the same. Degrees appear only here: joint angles (revolute joints) and
attitudes in a file are in degrees, prismatic joints in m, positions in m, torques in N m.
Note: no ``from __future__ import annotations`` here, pydrake's typed loader needs the real
field types.
"""

import dataclasses
import math
import typing
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.control.gains import pd_gains, pid_gains
from ffsms_drake.diagrams.loop_config import (
    CONTROLLER_KINDS,
    CONTROLLER_SAMPLINGS,
    THESIS_ONLY_KINDS,
    ControllerConfig,
    auto_simulator,
)
from ffsms_drake.mpc.constrained_step import SOLVERS
from ffsms_drake.systems.laguerre_mpc import ACCELERATION_ERRORS

Optional = typing.Optional

ROBOT_MODES = ("planar", "spatial")
ROBOT_SPACES = ("joint", "cartesian")

#: The refusal threshold of the singularity measure when a run leaves it unset: this fraction
#: of the measure at the start. 5 % is the thesis's own margin (0.1 m^2 against 1.79 m^2 at
#: the start of the Table 5-2 path, ``systems.controllers.DEFAULT_SINGULARITY_THRESHOLD``).
DEFAULT_SINGULARITY_FRACTION = 0.05


@dataclasses.dataclass
class EndEffectorConfig:
    """The end-effector point: a link (empty: the tree's one tip link) and an offset in its frame (m)."""

    link: str = ""
    offset: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class RobotConfig:
    """Which robot: a model file, its base link, end-effector and mode.

    ``file``: a .urdf or .sdf path, relative to the scenario file's folder (or absolute).
    ``base``: the base link (null: the root of the tree). ``mode``: planar or spatial
    (``ffsms_drake.model.free_floating``).
    """

    file: str = ""
    base: Optional[str] = None
    end_effector: EndEffectorConfig = dataclasses.field(default_factory=EndEffectorConfig)
    mode: str = "spatial"


@dataclasses.dataclass
class RobotTrajectoryConfig:
    """A quintic path (zero rate and acceleration at both ends), Eq. (4-27) to Eq. (4-28).

    ``q0``: the arm's start configuration (deg for revolute, m for prismatic joints); the
    system CM is at the origin. ``end``: joint space: the final joint values (same units);
    Cartesian planar: [x_E m, y_E m, theta_E deg]; Cartesian spatial: [x, y, z m, roll,
    pitch, yaw deg] (Drake's RollPitchYaw, world frame). The Cartesian path starts at the
    end-effector pose of q0 and moves each position axis by a quintic; the spatial
    orientation turns about the one fixed axis from the start to the end attitude.
    ``base_attitude``: planar [theta0 deg]; spatial [roll, pitch, yaw deg]; empty: zero.
    """

    space: str = "joint"
    t_f: float = 6.0
    q0: list[float] = dataclasses.field(default_factory=list)
    end: list[float] = dataclasses.field(default_factory=list)
    base_attitude: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class RedundancyConfig:
    """The redundancy rule for more joints than task axes (``ffsms_drake.control.task_space``).

    ``w_0``, ``lambda_max``: the variable damping of the pseudo-inverse (0: none).
    ``kp_null``, ``kd_null``: posture gains (null: the task's PD gains of Eq. (4-29)).
    ``q_ref``: the posture (deg / m; empty: the start configuration q0).
    """

    w_0: float = 0.0
    lambda_max: float = 0.0
    kp_null: Optional[float] = None
    kd_null: Optional[float] = None
    q_ref: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class RobotLoopConfig:
    """Everything a closed-loop run on a robot from a file needs.

    ``plant_inertia_factors`` / ``model_inertia_factors``: {link: factor} scaling each named
    link's mass and rotational inertia (Eq. (5-15)) in the simulated plant and in the
    controller's model; empty: the file's values. ``momentum``: the system's momentum about
    its CM (planar [h_z] or [P_x, P_y, h_z]; spatial [h (3), P (3)]; kg m^2/s, kg m/s; empty:
    zero); ``model_momentum`` what the controller assumes (null: the plant's).
    ``singularity_threshold``: Cartesian runs stop below it (the measure of
    ``FreeFloatingModel.singularity_measure``); null: ``DEFAULT_SINGULARITY_FRACTION`` of its
    value at the start. (``controller.singularity_threshold`` is the thesis arm's, unused here.)
    ``disturbance``: a constant torque per joint, N m (empty: none), Eq. (5-5).
    """

    name: str = "run"
    robot: RobotConfig = dataclasses.field(default_factory=RobotConfig)
    trajectory: RobotTrajectoryConfig = dataclasses.field(default_factory=RobotTrajectoryConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    redundancy: RedundancyConfig = dataclasses.field(default_factory=RedundancyConfig)
    plant_inertia_factors: dict[str, float] = dataclasses.field(default_factory=dict)
    model_inertia_factors: dict[str, float] = dataclasses.field(default_factory=dict)
    momentum: list[float] = dataclasses.field(default_factory=list)
    model_momentum: Optional[list[float]] = None
    singularity_threshold: Optional[float] = None
    disturbance: list[float] = dataclasses.field(default_factory=list)
    noise_variance: float = 0.0
    noise_seed: int = 0
    noise_sampling_interval: float = 1.0 / 1024.0
    t_final: float = 6.0
    publish_period: Optional[float] = None
    simulator: Optional[SimulatorConfig] = None  # null: loop_config.auto_simulator
    #: where ``robot.file`` is looked up when relative (set by the scenario loader, not in YAML)
    source_dir: str = ""

    def simulator_config(self):
        """``simulator`` or, when unset, ``loop_config.auto_simulator`` (the thesis loops' rule)."""
        return self.simulator if self.simulator is not None else auto_simulator(self)

    def robot_path(self) -> Path:
        """The model file's path."""
        p = Path(self.robot.file)
        return p if p.is_absolute() or not self.source_dir else Path(self.source_dir) / p

    def gains(self):
        """(kp, kd, ki) of the controller (Eq. (4-29) for PD and PD + MPC, Eq. (4-33) for PID)."""
        c = self.controller
        if c.kind == "pid":
            kp, ki, kd = pid_gains(c.omega_n, c.zeta)
            return kp, kd, ki
        kp, kd = pd_gains(c.omega_n, c.zeta)
        return kp, kd, 0.0

    def validate(self) -> None:
        """Check the fields that need no model (the loop builder checks the rest against it)."""

        def bad(field, msg):
            raise ConfigError(f"{field}: {msg}")

        r = self.robot
        if not r.file:
            bad("robot.file", "is required (a .urdf or .sdf file)")
        if not self.robot_path().is_file():
            bad("robot.file", f"{self.robot_path()} does not exist")
        if r.mode not in ROBOT_MODES:
            bad("robot.mode", f"must be one of {', '.join(ROBOT_MODES)}, got {r.mode!r}")
        if len(r.end_effector.offset) != 3:
            bad("robot.end_effector.offset", f"must have 3 entries, got {len(r.end_effector.offset)}")
        tr = self.trajectory
        if tr.space not in ROBOT_SPACES:
            bad("trajectory.space", f"must be one of {', '.join(ROBOT_SPACES)}, got {tr.space!r}")
        if not (math.isfinite(tr.t_f) and tr.t_f > 0):
            bad("trajectory.t_f", f"must be > 0, got {tr.t_f}")
        nb = 1 if r.mode == "planar" else 3
        if len(tr.base_attitude) not in (0, nb):
            bad("trajectory.base_attitude", f"must have {nb} entries in {r.mode} mode, got {len(tr.base_attitude)}")
        if tr.space == "cartesian":
            ne = 3 if r.mode == "planar" else 6
            if len(tr.end) != ne:
                bad("trajectory.end", f"a {r.mode} Cartesian target has {ne} entries, got {len(tr.end)}")
        for k in ("q0", "end", "base_attitude"):
            if not all(math.isfinite(x) for x in getattr(tr, k)):
                bad(f"trajectory.{k}", "must be finite numbers")
        c = self.controller
        kinds = [k for k in CONTROLLER_KINDS if k not in THESIS_ONLY_KINDS]  # built on the thesis's model
        if c.kind not in kinds:
            bad("controller.kind", f"must be one of {', '.join(kinds)}, got {c.kind!r}")
        for k in ("omega_n", "zeta"):
            if not getattr(c, k) > 0:
                bad(f"controller.{k}", f"must be > 0, got {getattr(c, k)}")
        if c.sampling not in CONTROLLER_SAMPLINGS:
            bad("controller.sampling", f"must be one of {', '.join(CONTROLLER_SAMPLINGS)}, got {c.sampling!r}")
        m = c.mpc
        if m.N < 1 or not m.Tp > 0 or not m.R > 0 or (m.p is not None and not m.p > 0):
            bad("controller.mpc", f"needs N >= 1, Tp > 0, R > 0 and p > 0 or null, got N={m.N}, "
                f"Tp={m.Tp}, R={m.R}, p={m.p}")
        if not (m.dt > 0 and math.isfinite(m.dt)):
            bad("controller.mpc.dt", f"must be a finite number > 0, got {m.dt}")
        if m.acceleration_error not in ACCELERATION_ERRORS:
            bad("controller.mpc.acceleration_error", f"must be one of {', '.join(ACCELERATION_ERRORS)}")
        if m.solver not in SOLVERS:
            bad("controller.mpc.solver", f"must be one of {', '.join(SOLVERS)}, got {m.solver!r}")
        if m.constraints is not None:
            bad("controller.mpc.constraints", "are not supported on robots from a file yet")
        rd = self.redundancy
        for k in ("w_0", "lambda_max"):
            if not (math.isfinite(getattr(rd, k)) and getattr(rd, k) >= 0):
                bad(f"redundancy.{k}", f"must be a finite number >= 0, got {getattr(rd, k)}")
        for k in ("kp_null", "kd_null"):
            v = getattr(rd, k)
            if v is not None and not (math.isfinite(v) and v >= 0):
                bad(f"redundancy.{k}", f"must be a finite number >= 0 or null, got {v}")
        for k in ("plant_inertia_factors", "model_inertia_factors"):
            for link, f in getattr(self, k).items():
                if not (math.isfinite(f) and f > 0):
                    bad(f"{k}.{link}", f"must be a finite number > 0, got {f}")
        nm = 6 if r.mode == "spatial" else (1, 3)
        for k in ("momentum", "model_momentum"):
            v = getattr(self, k)
            if v is None or not v:
                continue
            ok = len(v) == nm if r.mode == "spatial" else len(v) in nm
            if not ok or not all(math.isfinite(x) for x in v):
                bad(k, f"must be {'6' if r.mode == 'spatial' else '1 or 3'} finite numbers in {r.mode} mode, got {v}")
        if self.singularity_threshold is not None and not self.singularity_threshold > 0:
            bad("singularity_threshold", f"must be > 0 or null, got {self.singularity_threshold}")
        if not all(math.isfinite(x) for x in self.disturbance):
            bad("disturbance", "must be finite numbers")
        if not (self.noise_variance >= 0 and math.isfinite(self.noise_variance)):
            bad("noise_variance", f"must be finite and >= 0, got {self.noise_variance}")
        if not self.noise_sampling_interval > 0:
            bad("noise_sampling_interval", f"must be > 0, got {self.noise_sampling_interval}")
        if not (self.t_final > 0 and math.isfinite(self.t_final)):
            bad("t_final", f"must be a finite number > 0, got {self.t_final}")
        if self.publish_period is not None and not self.publish_period > 0:
            bad("publish_period", f"must be > 0 or null, got {self.publish_period}")

    def validate_for(self, n: int, prismatic) -> None:
        """Check the lengths that depend on the model: n joints (``prismatic``: per joint)."""
        tr = self.trajectory
        if len(tr.q0) != n:
            raise ConfigError(f"trajectory.q0: the robot has {n} joints, got {len(tr.q0)} values")
        if tr.space == "joint" and len(tr.end) != n:
            raise ConfigError(f"trajectory.end: the robot has {n} joints, got {len(tr.end)} values")
        if self.disturbance and len(self.disturbance) != n:
            raise ConfigError(f"disturbance: the robot has {n} joints, got {len(self.disturbance)} values")
        if self.redundancy.q_ref and len(self.redundancy.q_ref) != n:
            raise ConfigError(f"redundancy.q_ref: the robot has {n} joints, got {len(self.redundancy.q_ref)}")

    @staticmethod
    def joint_si(values, prismatic) -> np.ndarray:
        """Joint values of a file (deg, m for prismatic joints) in SI (rad, m)."""
        v = np.asarray(values, float)
        return np.where(np.asarray(prismatic, bool), v, np.radians(v))


__all__ = ["DEFAULT_SINGULARITY_FRACTION", "EndEffectorConfig", "RedundancyConfig", "RobotConfig",
           "RobotLoopConfig", "RobotTrajectoryConfig"]
