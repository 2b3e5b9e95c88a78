"""Closed-loop run configuration: dataclasses loadable from YAML.

Degrees appear only here, at the edge: joint angles and theta_E in configs are
in degrees and converted to radians once, by the ``*_si`` helpers. A YAML
file may set any subset of fields; everything else keeps the defaults below,
which are the Section 4.5 example. Note: no ``from __future__ import
annotations`` here, pydrake's typed loader needs the real field types.
"""

import dataclasses
import math
import typing

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from ffsms_drake.common.yaml_config import ConfigError, load_config
from ffsms_drake.control.gains import OMEGA_N
from ffsms_drake.model.parameters import FFSMSParameters, FFSMSParametersConfig
from ffsms_drake.model.signals import SPACES
from ffsms_drake.mpc.constrained_step import SOLVERS
from ffsms_drake.systems.laguerre_mpc import ACCELERATION_ERRORS

Optional = typing.Optional
INF = math.inf

# pd_dmpc: PD + discrete Laguerre MPC (Wang Ch. 3); nmpc: nonlinear MPC on Eq. (2-56); tube_mpc: PD + a
# tube MPC on the per-axis error model (issue #21)
CONTROLLER_KINDS = ("pd", "pid", "pd_mpc", "pd_dmpc", "nmpc", "tube_mpc")
#: Kinds built on the thesis's arm alone (its analytic model), not on robots from files.
THESIS_ONLY_KINDS = ("pd_dmpc", "nmpc", "tube_mpc")
NMPC_SOLVERS = ("snopt", "ipopt")
TUBE_COSTS = ("lqr", "effort")

#: Values of ``controller.mpc.acceleration_error``: how e'' enters the MPC state x = [e', e'', e].

#: Values of ``controller.sampling``: the torque law in continuous time, or sampled and held.
CONTROLLER_SAMPLINGS = ("continuous", "zoh")

# A loop sampled more slowly than this still integrates its plant at this step (s, exact in binary).
MAX_SAMPLED_STEP = 1.0 / 1024.0


def _f3(default):
    return dataclasses.field(default_factory=lambda: list(default))


@dataclasses.dataclass
class CapturedObjectConfig:
    """A captured object merged into link 3, Eq. (5-18) to Eq. (5-20): kg, kg m^2, m."""

    m_s: float = 200.0
    I_s: float = 100.0
    r_s: float = 0.8


@dataclasses.dataclass
class ParametersSpec:
    """Body parameters (Table 5-1 by default), optionally with a captured object.

    With ``scale_inertias_with_mass`` the moments of inertia are not read from
    ``params.I`` but scaled from the nominal ones by m_i / m_i,nominal, the
    sampling rule of Section 5.3.1 (used for the Table 5-3 worst case).
    """

    params: FFSMSParametersConfig = dataclasses.field(default_factory=FFSMSParametersConfig)
    captured_object: Optional[CapturedObjectConfig] = None
    scale_inertias_with_mass: bool = False

    def build(self, name: str) -> FFSMSParameters:
        try:
            p = self.params.to_parameters()
            if self.scale_inertias_with_mass:
                nominal = FFSMSParameters.nominal()
                p = FFSMSParameters(m=p.m, I=nominal.scaled_inertias_to(p.m).I, l=p.l, r=p.r)
            if self.captured_object is not None:
                c = self.captured_object
                p = p.with_captured_object(c.m_s, c.I_s, c.r_s)
        except ValueError as e:
            raise ConfigError(f"{name}: {e}") from e
        return p


PLANNERS = ("quintic", "optimized")
PLAN_COSTS = ("smooth", "base", "base-return")


@dataclasses.dataclass
class PlanConfig:
    """The optimized plan (``ffsms_drake.planning.pdw_planner``): its cost and limits.

    ``cost``: smooth (integral of |q''|^2), base (the base attitude's excursion) or base-return
    (arrive with the base at ``theta0_target`` deg, null: where it started). Limits: joint rate
    ``qdot_max`` (rad/s), acceleration ``qddot_max`` (rad/s^2), |det J*| >= ``margin_factor``
    times the controllers' ``singularity_threshold`` along the path. ``segments``: the spline's pieces.
    """

    cost: str = "smooth"
    qdot_max: float = 1.0
    qddot_max: float = 2.0
    margin_factor: float = 2.0
    segments: int = 16
    theta0_target: Optional[float] = None


@dataclasses.dataclass
class TrajectoryConfig:
    """Quintic trajectory per axis (Tables 4-1, 5-2, 5-5, 5-7).

    Joint space: deg, deg/s, deg/s^2. Cartesian space: (x_E, y_E) in m, m/s,
    m/s^2 and theta_E in deg, deg/s, deg/s^2, measured from the system CM.
    """

    space: str = "joint"
    t_f: float = 6.0
    start: list[float] = _f3([45.0, 110.0, 40.0])
    end: list[float] = _f3([20.0, 70.0, -60.0])
    v0: list[float] = _f3([0.0, 0.0, 0.0])
    vf: list[float] = _f3([0.0, 0.0, 0.0])
    a0: list[float] = _f3([0.0, 0.0, 0.0])
    af: list[float] = _f3([0.0, 0.0, 0.0])
    theta0: float = 0.0  # deg, initial base attitude
    elbow: int = 1  # inverse-kinematics branch for the initial configuration (Cartesian)
    # Cartesian space only: "quintic" (the thesis's straight path per axis) or "optimized": a joint
    # path to the end pose planned through the path-dependent workspace (``plan``, issue #20),
    # tracked by the joint-space controller of the run
    planner: str = "quintic"
    plan: PlanConfig = dataclasses.field(default_factory=PlanConfig)

    def angular_axes(self) -> np.ndarray:
        return np.array([True, True, True]) if self.space == "joint" else np.array([False, False, True])

    def si(self, values) -> np.ndarray:
        """Convert a 3-vector of this trajectory's edge units to SI (rad for angles)."""
        v = np.asarray(values, dtype=float)
        return np.where(self.angular_axes(), np.radians(v), v)


@dataclasses.dataclass
class ConstraintsConfig:
    """MPC constraints (Section 3.3) and the windows [t_on, t_off) in which they act.

    ``output_max``: symmetric limits on the error e of each axis (joint: deg;
    Cartesian: m, m, deg). ``input_max``: symmetric limits on u_MPC (SI:
    rad/s^2 or m/s^2), which take priority over the output limits.
    """

    output_max: Optional[list[float]] = None
    output_window: list[float] = dataclasses.field(default_factory=lambda: [0.0, INF])
    # How an output limit reaches u' (see ffsms_drake.mpc.constraints): null = the
    # thesis's backward-difference chain over dt; h > 0 = (1 + h d/dt)^3 e <= e_max.
    barrier_time: Optional[float] = None
    input_max: Optional[list[float]] = None
    input_window: list[float] = dataclasses.field(default_factory=lambda: [0.0, INF])


@dataclasses.dataclass
class MPCConfig:
    """Laguerre MPC design (Section 4.5.3): N, Tp (s), R, p (1/s; null = LQR dominant pole).

    The thesis states no sample interval (only an "adequately small" one, Eq. (3-45)) and
    not how e'' is obtained; these two are the implementation's choices:

    * ``dt``: the MPC's sample period (s), 1/1024 by default; with ``controller.sampling:
      zoh`` also the period of the torque law. Use periods exact in binary.
    * ``acceleration_error``: how e'' enters x = [e', e'', e] of Eq. (3-30) at a sample t_k.
      ``backward_difference`` (default): (e'(t_k) - e'(t_{k-1})) / dt of the measured rate.
      ``model``: the acceleration error the controller's own model predicts, e'' = x_d'' -
      x''_model = -K_D e' - K_P e - u_MPC(t_{k-1}), the error model of Eq. (4-9) without the
      unknown disturbance. With the model-based law (Eq. (4-8), Eq. (4-25)) the model's
      acceleration is the commanded one, x''_model = x_d'' + K_D e' + K_P e + u_MPC, so a real
      controller has it from e, e' and its own u_MPC, with no differentiation.
    """

    N: int = 10
    Tp: float = 6.0
    R: float = 1e-6
    p: Optional[float] = None
    dt: float = 1.0 / 1024.0
    acceleration_error: str = "backward_difference"
    solver: str = "hildreth"
    constraints: Optional[ConstraintsConfig] = None


@dataclasses.dataclass
class NMPCConfig:
    """The nonlinear MPC of ``controller.kind: nmpc`` (``ffsms_drake.mpc.nmpc``, issue #21).

    It predicts with the controller's model (``model_params``, ``model_h_cm``) over ``horizon``
    seconds in ``intervals`` shooting intervals of ``substeps`` RK4 steps, and is re-solved every
    ``period`` seconds (its torque held in between). Weights: ``q_position``, ``q_rate`` on the
    tracked coordinates' error and rate error, ``r_rate`` on torque changes, the last node's
    weighted ``terminal_factor`` times. ``tau_max``: joint-torque limits, N m (null: none).
    ``disturbance_gain``: the gain of its offset-free joint-torque estimate. Every field left
    null takes the default of ``NMPCSettings`` / ``NonlinearMPCController``, where the defaults
    are justified (``benchmarks/bench_nmpc.py``).
    """

    period: float = 1.0 / 64.0
    horizon: Optional[float] = None
    intervals: Optional[int] = None
    substeps: Optional[int] = None
    q_position: Optional[list[float]] = None
    q_rate: Optional[list[float]] = None
    r_rate: Optional[list[float]] = None
    terminal_factor: Optional[float] = None
    tau_max: Optional[list[float]] = None
    solver: Optional[str] = None
    max_iterations: Optional[int] = None
    tolerance: Optional[float] = None
    time_budget: Optional[float] = None
    disturbance_gain: Optional[float] = None

    def settings_kwargs(self) -> dict:
        """The fields set here that ``NMPCSettings`` takes (tuples for its vectors)."""
        keys = ("horizon", "intervals", "substeps", "q_position", "q_rate", "r_rate", "terminal_factor",
                "tau_max", "solver", "max_iterations", "tolerance", "time_budget")
        out = {}
        for k in keys:
            v = getattr(self, k)
            if v is not None:
                out[k] = tuple(float(x) for x in v) if isinstance(v, list) else v
        return out


@dataclasses.dataclass
class TubeConfig:
    """The tube MPC of ``controller.kind: tube_mpc`` (``ffsms_drake.mpc.tube``, docs/tube-mpc.md).

    PD + an MPC on the per-axis error model at ``controller.mpc.dt`` with the weight
    ``controller.mpc.R``: a nominal MPC with tightened constraints and an ancillary feedback.
    ``e_max``: the error constraint per axis (joint: deg; Cartesian: m, m, deg; null: none, the
    ancillary law alone), or ``e_max_factor``: that many times the tube's own largest tightening
    per axis (> 1; the smallest constraint the set admits, scaled); ``u_max``: limits on u_MPC (SI,
    null: none); ``horizon``: prediction samples (null: the design's default). ``cost``: ``lqr``
    (the LQR cost increase: the ancillary law unless a constraint binds) or ``effort`` (the
    increments of u_MPC: the PD law alone unless the error constraint needs the MPC). The disturbance set comes from the declared
    uncertainty, never from the run's true plant: ``torque_bound`` (N m per joint, |d_i| <= it),
    ``parameter_spread`` (+- that fraction on every mass, length and radius, each inertia with
    its mass) or ``parameter_ranges: eq_5_15`` (Scenario 2's ranges, Eq. (5-15)), evaluated on
    ``samples`` parameter sets (seed ``seed``) and scaled by ``safety_factor``
    (``ffsms_drake.mpc.disturbance_set``); or given directly as ``w_bar`` / ``delta_bar`` (SI
    accelerations per axis). ``tighten: false`` gives the nominal MPC (no margins), for comparison.
    """

    e_max: Optional[list[float]] = None
    e_max_factor: Optional[float] = None
    u_max: Optional[list[float]] = None
    horizon: Optional[int] = None
    cost: str = "lqr"
    torque_bound: list[float] = _f3([0.0, 0.0, 0.0])
    parameter_spread: float = 0.0
    parameter_ranges: Optional[str] = None
    samples: Optional[int] = None
    seed: int = 0
    safety_factor: Optional[float] = None
    w_bar: Optional[list[float]] = None
    delta_bar: Optional[list[float]] = None
    tighten: bool = True


ESTIMATOR_KINDS = ("none", "ekf", "ukf")


@dataclasses.dataclass
class EstimatorConfig:
    """A state estimator between the (noisy) sensors and the controller (issue #19).

    ``kind``: none (the controller reads the measured signals), ``ekf`` or ``ukf``
    (``ffsms_drake.estimation``): the controller reads the 14 signals rebuilt from the estimate.
    An estimator needs a sampled controller (``controller.sampling: zoh``) at its own period: the
    estimate x_{k|k} is held over [t_k, t_{k+1}), and a continuous-time law comparing it with the
    continuous x_d(t) would track up to one sample late (measured on S4: an end-effector error of
    2.8e-4 m, the path's speed times 1/1024 s, against 1.1e-5 m sampled).
    The filter's model is the controller's (``model_params``, ``model_h_cm``), discretized by RK4
    at ``sample_period`` (null: ``noise_sampling_interval``, the sensors' period).
    ``disturbance``: augment the state with a constant joint torque d (a random walk): a
    disturbance observer. ``feedforward``: subtract the estimated d from the commanded torque
    (needs ``disturbance``; off by default). Covariances (``estimation.ekf.default_covariances``):
    R = ``measurement_variance`` I (null: ``noise_variance``, the noise the loop injects; it must
    then be > 0), Q from an unmodelled acceleration of ``acceleration_std`` (rad/s^2; null:
    0.1 sigma / Ts) and a random walk of d of ``disturbance_rate_std`` N m / sqrt(s).
    P0: ``initial_variance`` on every state (rad^2, (rad/s)^2; null: R's variance) and
    ``initial_disturbance_std``^2 on d; the first estimate comes from the first measurement.
    """

    kind: str = "none"
    sample_period: Optional[float] = None
    disturbance: bool = False
    feedforward: bool = False
    measurement_variance: Optional[float] = None
    acceleration_std: Optional[float] = None
    disturbance_rate_std: float = 1.0
    initial_variance: Optional[float] = None
    initial_disturbance_std: float = 20.0


@dataclasses.dataclass
class ControllerConfig:
    """Which model-based controller, with gains from (omega_n, zeta) (Eq. (4-29), Eq. (4-33)).

    ``kind``: ``pd``, ``pid``, ``pd_mpc`` (the thesis's continuous-time Laguerre MPC, sampled at
    ``mpc.dt``), ``pd_dmpc`` (the discrete-time Laguerre MPC of Wang Chapter 3 on the exact ZOH
    error model at ``mpc.dt``, the same N, Tp, R; unconstrained), ``nmpc`` (a nonlinear MPC on the
    full reduced dynamics, ``nmpc``: it commands the torque itself, sampled at ``nmpc.period``) or
    ``tube_mpc`` (PD + a tube MPC on the error model at ``mpc.dt``, ``tube``).

    ``sampling``: ``continuous`` (default) evaluates the torque law at every integrator
    stage, the PID integral is exact and only the MPC is sampled; ``zoh`` runs the whole
    controller at the period ``mpc.dt`` (also for PID and PD, which have no MPC): the torque
    is computed at each sample t_k from the measurements at t_k and u_MPC(t_k), held until
    t_{k+1} (a zero-order hold), and the PID integral is the forward-Euler sum
    z_k = z_{k-1} + dt e(t_{k-1}) (Simulink's discrete integrator default).
    """

    kind: str = "pid"
    omega_n: float = 7.532
    zeta: float = 0.7
    mpc: MPCConfig = dataclasses.field(default_factory=MPCConfig)
    nmpc: NMPCConfig = dataclasses.field(default_factory=NMPCConfig)
    tube: TubeConfig = dataclasses.field(default_factory=TubeConfig)
    sampling: str = "continuous"
    singularity_threshold: float = 0.1  # m^2, Cartesian only (see systems.controllers)

    def sample_period(self) -> Optional[float]:
        """The period of the controller's sampled parts (s): ``nmpc.period`` for the NMPC, ``mpc.dt``
        for the other MPCs and sampled laws, else None."""
        if self.kind == "nmpc":
            return self.nmpc.period
        return self.mpc.dt if self.kind in ("pd_mpc", "pd_dmpc", "tube_mpc") or self.sampling == "zoh" else None


def auto_simulator(cfg) -> SimulatorConfig:
    """The integrator used when a configuration leaves ``simulator`` unset.

    * A loop with sampled parts (the MPC, a sampled torque law, or measurement noise)
      steps at their period anyway: RK3 with that fixed step (1/1024 s by default),
      at most ``MAX_SAMPLED_STEP`` = 1/1024 s, so that a loop sampled at 1/16 s is
      integrated as accurately as the default one (the study of the sample period,
      ``scenarios/sampling_study.py``, compares controllers, not integrators). On the
      Scenario 1 loop this deviates from RK5 at accuracy 1e-13 by 9e-11 m at
      most (errors there are ~1e-4 m); error-controlled RK3 at 1e-8 costs 50 %
      more and RK2 deviates by 8e-8 m.
    * A purely continuous loop (PD, PID): RK5 with a fixed step of 1/128 s. On
      the Section 4.5 and Scenario 1 PID runs it deviates from RK5 at accuracy
      1e-13 by 5e-12 and 6e-12 (tracked coordinates, 1/64 s grid) with 5376
      evaluations; Drake's error-controlled RK5 at accuracy 1e-10 spends more
      (5900-6200) for 3e-10 to 8e-10, and needs accuracy 1e-12 (14500
      evaluations) to reach 1e-11 (``benchmarks/race.py --work-precision``).
      A faster loop gets a proportionally shorter step: 1/128 s up to the
      thesis's omega_n = 7.532 rad/s, halved for each doubling of omega_n
      beyond it. Set ``simulator`` for error control (an unusual, fast-changing loop).
    """
    periods = []
    if cfg.controller.sample_period() is not None:
        periods.append(cfg.controller.sample_period())
    if cfg.noise_variance > 0:
        periods.append(cfg.noise_sampling_interval)
    estimator = getattr(cfg, "estimator", None)
    if estimator is not None and estimator.kind != "none":
        periods.append(cfg.estimator_period())
    if periods:
        return SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-10,
                               max_step_size=min(*periods, MAX_SAMPLED_STEP), use_error_control=False)
    # the step scales with the loop's bandwidth (binary fractions keep the step times exact)
    faster = max(1.0, cfg.controller.omega_n / OMEGA_N)  # the thesis's bandwidth, Sections 4.5.3-4.5.4
    h = 1.0 / (128.0 * 2.0 ** math.ceil(math.log2(faster) - 1e-12))
    return SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-10, max_step_size=h,
                           use_error_control=False)


@dataclasses.dataclass
class ClosedLoopConfig:
    """Everything a closed-loop run needs; the defaults are the Section 4.5 example with PID."""

    name: str = "run"
    plant: str = "multibody"
    plant_params: ParametersSpec = dataclasses.field(default_factory=ParametersSpec)
    model_params: ParametersSpec = dataclasses.field(default_factory=ParametersSpec)
    trajectory: TrajectoryConfig = dataclasses.field(default_factory=TrajectoryConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    disturbance: list[float] = _f3([0.0, 0.0, 0.0])  # N m on the joints, Eq. (5-5)
    # The system's angular momentum about its CM, kg m^2/s (Eq. (2-27)): the plant's, and the one
    # the controller's model assumes (null: the plant's; another value is a misestimate).
    h_cm: float = 0.0
    model_h_cm: Optional[float] = None
    noise_variance: float = 0.0  # sigma^2 on each of the 14 measured signals (SI units^2)
    noise_seed: int = 0
    noise_sampling_interval: float = 1.0 / 1024.0
    estimator: EstimatorConfig = dataclasses.field(default_factory=EstimatorConfig)
    t_final: float = 6.0
    # Logging: null logs every integrator step (by default uniform: 1/1024 s in sampled
    # loops, 1/128 s in continuous ones); a period > 0 logs periodically, which also
    # forces the integrator to stop at every logging time.
    publish_period: Optional[float] = None
    simulator: Optional[SimulatorConfig] = None  # null: see auto_simulator

    def estimator_period(self) -> float:
        """The estimator's sample period Ts: ``estimator.sample_period``, else ``noise_sampling_interval``."""
        e = self.estimator
        return float(e.sample_period if e.sample_period is not None else self.noise_sampling_interval)

    def controller_h_cm(self) -> float:
        """The angular momentum the controller's model assumes: ``model_h_cm``, else the plant's ``h_cm``."""
        return float(self.h_cm if self.model_h_cm is None else self.model_h_cm)

    def simulator_config(self) -> SimulatorConfig:
        """``simulator`` or, when unset, :func:`auto_simulator`."""
        return self.simulator if self.simulator is not None else auto_simulator(self)

    def _validate_nmpc(self, bad) -> None:
        n = self.controller.nmpc
        if not (math.isfinite(n.period) and n.period > 0):
            bad("controller.nmpc.period", f"must be a finite number > 0 (s), got {n.period}")
        for k in ("horizon", "terminal_factor", "tolerance", "time_budget", "disturbance_gain"):
            v = getattr(n, k)
            if v is not None and not (math.isfinite(v) and v >= 0 and (v > 0 or k == "disturbance_gain")):
                bad(f"controller.nmpc.{k}", f"must be a finite number {'>= 0' if k == 'disturbance_gain' else '> 0'} "
                    f"or null, got {v}")
        for k in ("intervals", "substeps", "max_iterations"):
            v = getattr(n, k)
            if v is not None and v < 1:
                bad(f"controller.nmpc.{k}", f"must be an integer >= 1 or null, got {v}")
        for k in ("q_position", "q_rate", "r_rate", "tau_max"):
            v = getattr(n, k)
            if v is not None and (len(v) != 3 or not all(math.isfinite(x) and x >= 0 for x in v)
                                  or (k == "tau_max" and not all(x > 0 for x in v))):
                bad(f"controller.nmpc.{k}", f"must be 3 finite numbers {'> 0' if k == 'tau_max' else '>= 0'} "
                    f"or null, got {v}")
        if n.solver is not None and n.solver not in NMPC_SOLVERS:
            bad("controller.nmpc.solver", f"must be one of {', '.join(NMPC_SOLVERS)} or null, got {n.solver!r}")
        try:  # the OCP's own checks (e.g. a horizon shorter than one interval's steps)
            from ffsms_drake.mpc.nmpc import NMPCSettings

            NMPCSettings(**n.settings_kwargs())
        except (TypeError, ValueError) as e:
            bad("controller.nmpc", str(e))

    def _validate_tube(self, bad) -> None:
        t = self.controller.tube
        for k in ("e_max", "u_max", "w_bar", "delta_bar"):
            v = getattr(t, k)
            if v is not None and (len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v)):
                bad(f"controller.tube.{k}", f"must be 3 finite numbers > 0 or null, got {v}")
        if t.e_max is not None and t.e_max_factor is not None:
            bad("controller.tube", "give e_max or e_max_factor, not both")
        if t.e_max_factor is not None and not (math.isfinite(t.e_max_factor) and t.e_max_factor > 1):
            bad("controller.tube.e_max_factor", f"must be a finite number > 1 or null, got {t.e_max_factor}")
        if t.cost not in TUBE_COSTS:
            bad("controller.tube.cost", f"must be one of {', '.join(TUBE_COSTS)}, got {t.cost!r}")
        if (t.w_bar is None) != (t.delta_bar is None):
            bad("controller.tube", "w_bar and delta_bar go together (or both null: derived from the uncertainty)")
        if len(t.torque_bound) != 3 or not all(math.isfinite(x) and x >= 0 for x in t.torque_bound):
            bad("controller.tube.torque_bound", f"must be 3 finite numbers >= 0 (N m), got {t.torque_bound}")
        if not (math.isfinite(t.parameter_spread) and 0 <= t.parameter_spread < 1):
            bad("controller.tube.parameter_spread", f"must be a fraction in [0, 1), got {t.parameter_spread}")
        if t.parameter_ranges not in (None, "eq_5_15"):
            bad("controller.tube.parameter_ranges", f"must be eq_5_15 or null, got {t.parameter_ranges!r}")
        if t.horizon is not None and t.horizon < 1:
            bad("controller.tube.horizon", f"must be an integer >= 1 or null, got {t.horizon}")
        if t.samples is not None and t.samples < 1:
            bad("controller.tube.samples", f"must be an integer >= 1 or null, got {t.samples}")
        if t.safety_factor is not None and not (math.isfinite(t.safety_factor) and t.safety_factor >= 1):
            bad("controller.tube.safety_factor", f"must be a finite number >= 1 or null, got {t.safety_factor}")

    def validate(self) -> None:
        """Raise ConfigError naming the first bad field (before anything runs)."""
        from ffsms_drake.diagrams.plants import PLANT_KINDS

        def bad(field, msg):
            raise ConfigError(f"{field}: {msg}")

        if self.plant not in PLANT_KINDS:
            bad("plant", f"must be one of {', '.join(PLANT_KINDS)}, got {self.plant!r}")
        tr = self.trajectory
        if tr.space not in SPACES:
            bad("trajectory.space", f"must be one of {', '.join(SPACES)}, got {tr.space!r}")
        if not (math.isfinite(tr.t_f) and tr.t_f > 0):
            bad("trajectory.t_f", f"must be > 0, got {tr.t_f}")
        for k in ("start", "end", "v0", "vf", "a0", "af"):
            v = getattr(tr, k)
            if len(v) != 3:
                bad(f"trajectory.{k}", f"must have 3 entries, got {len(v)}")
        if tr.elbow not in (1, -1):
            bad("trajectory.elbow", f"must be +1 or -1, got {tr.elbow}")
        if tr.planner not in PLANNERS:
            bad("trajectory.planner", f"must be one of {', '.join(PLANNERS)}, got {tr.planner!r}")
        if tr.planner == "optimized":
            pl = tr.plan
            if tr.space != "cartesian":
                bad("trajectory.planner", "optimized plans a path to a Cartesian end pose: needs space: cartesian")
            if pl.cost not in PLAN_COSTS:
                bad("trajectory.plan.cost", f"must be one of {', '.join(PLAN_COSTS)}, got {pl.cost!r}")
            for k in ("qdot_max", "qddot_max"):
                if not (math.isfinite(getattr(pl, k)) and getattr(pl, k) > 0):
                    bad(f"trajectory.plan.{k}", f"must be a finite number > 0, got {getattr(pl, k)}")
            if not (math.isfinite(pl.margin_factor) and pl.margin_factor >= 1):
                bad("trajectory.plan.margin_factor", f"must be a finite number >= 1, got {pl.margin_factor}")
            if pl.segments < 2:
                bad("trajectory.plan.segments", f"must be >= 2, got {pl.segments}")
            if any(v != 0 for k in ("v0", "vf", "a0", "af") for v in getattr(tr, k)):
                bad("trajectory.planner", "optimized plans start and end at rest: v0, vf, a0, af must be 0")
        c = self.controller
        if c.kind not in CONTROLLER_KINDS:
            bad("controller.kind", f"must be one of {', '.join(CONTROLLER_KINDS)}, got {c.kind!r}")
        for k in ("omega_n", "zeta"):
            if not getattr(c, k) > 0:
                bad(f"controller.{k}", f"must be > 0, got {getattr(c, k)}")
        if c.sampling not in CONTROLLER_SAMPLINGS:
            bad("controller.sampling", f"must be one of {', '.join(CONTROLLER_SAMPLINGS)}, got {c.sampling!r}")
        if not c.singularity_threshold > 0:
            bad("controller.singularity_threshold", f"must be > 0, got {c.singularity_threshold}")
        m = c.mpc
        if m.N < 1:
            bad("controller.mpc.N", f"must be >= 1, got {m.N}")
        if not m.Tp > 0:
            bad("controller.mpc.Tp", f"must be > 0, got {m.Tp}")
        if not m.R > 0:
            bad("controller.mpc.R", f"must be > 0, got {m.R}")
        if m.p is not None and not m.p > 0:
            bad("controller.mpc.p", f"must be > 0 or null, got {m.p}")
        if not (m.dt > 0 and math.isfinite(m.dt)):
            bad("controller.mpc.dt", f"must be a finite number > 0, got {m.dt}")
        if m.acceleration_error not in ACCELERATION_ERRORS:
            bad("controller.mpc.acceleration_error",
                f"must be one of {', '.join(ACCELERATION_ERRORS)}, got {m.acceleration_error!r}")
        if m.solver not in SOLVERS:
            bad("controller.mpc.solver", f"must be hildreth, osqp or clarabel, got {m.solver!r}")
        if m.constraints is not None and c.kind == "pd_dmpc":
            bad("controller.mpc.constraints", "are not wired for pd_dmpc yet (the thesis's constraint rules are "
                "for the continuous-time MPC)")
        if m.constraints is not None:
            for fam in ("output", "input"):
                lim = getattr(m.constraints, f"{fam}_max")
                win = getattr(m.constraints, f"{fam}_window")
                if lim is not None and (len(lim) != 3 or any(not x > 0 for x in lim)):
                    bad(f"controller.mpc.constraints.{fam}_max", f"must be 3 numbers > 0, got {lim}")
                if fam == "output" and m.constraints.barrier_time is not None and not m.constraints.barrier_time > 0:
                    bad("controller.mpc.constraints.barrier_time", f"must be > 0 or null, got {m.constraints.barrier_time}")
                if len(win) != 2 or not win[0] < win[1]:
                    bad(f"controller.mpc.constraints.{fam}_window", f"must be [t_on, t_off] with t_on < t_off, got {win}")
        if c.kind == "nmpc":
            self._validate_nmpc(bad)
        if c.kind == "tube_mpc":
            self._validate_tube(bad)
        if c.kind in ("nmpc", "tube_mpc") and m.constraints is not None:
            bad("controller.mpc.constraints", f"belong to pd_mpc; {c.kind} has its own limits "
                f"({'nmpc.tau_max' if c.kind == 'nmpc' else 'tube.e_max, tube.u_max'})")
        if c.kind == "nmpc" and self.trajectory.planner == "optimized":
            bad("trajectory.planner", "nmpc tracks the quintic reference (an optimized plan is not wired for it)")
        d = np.asarray(self.disturbance, float)
        if d.shape != (3,):
            bad("disturbance", f"must have 3 entries, got {d.size}")
        if not math.isfinite(self.h_cm):
            bad("h_cm", f"must be a finite number (kg m^2/s), got {self.h_cm}")
        if self.model_h_cm is not None and not math.isfinite(self.model_h_cm):
            bad("model_h_cm", f"must be a finite number (kg m^2/s) or null, got {self.model_h_cm}")
        if not (self.noise_variance >= 0 and math.isfinite(self.noise_variance)):
            bad("noise_variance", f"must be finite and >= 0, got {self.noise_variance}")
        if not self.noise_sampling_interval > 0:
            bad("noise_sampling_interval", f"must be > 0, got {self.noise_sampling_interval}")
        e = self.estimator
        if e.kind not in ESTIMATOR_KINDS:
            bad("estimator.kind", f"must be one of {', '.join(ESTIMATOR_KINDS)}, got {e.kind!r}")
        if e.kind != "none":
            if e.sample_period is not None and not (math.isfinite(e.sample_period) and e.sample_period > 0):
                bad("estimator.sample_period", f"must be a finite number > 0 or null, got {e.sample_period}")
            r = e.measurement_variance if e.measurement_variance is not None else self.noise_variance
            if not (math.isfinite(r) and r > 0):
                bad("estimator.measurement_variance", "must be > 0 (a Kalman filter needs R positive definite): "
                    f"set it, or a noise_variance > 0, got {r}")
            for k in ("acceleration_std", "initial_variance"):
                v = getattr(e, k)
                if v is not None and not (math.isfinite(v) and v > 0):
                    bad(f"estimator.{k}", f"must be a finite number > 0 or null, got {v}")
            for k in ("disturbance_rate_std", "initial_disturbance_std"):
                if not (math.isfinite(getattr(e, k)) and getattr(e, k) > 0):
                    bad(f"estimator.{k}", f"must be a finite number > 0, got {getattr(e, k)}")
        if e.kind != "none" and c.kind == "nmpc":
            # the NMPC samples itself: it reads the filter's x_{k|k} at every nmpc.period, which the
            # filter's period must divide (the filter updates first, an unrestricted event)
            Ts, P = self.estimator_period(), c.nmpc.period
            if not (Ts <= P * (1 + 1e-12) and abs(round(P / Ts) * Ts - P) <= 1e-12 * P):
                bad("estimator.sample_period", f"must divide controller.nmpc.period = {P:g} s, got {Ts:g} s")
            if e.feedforward:
                bad("estimator.feedforward", "is not for nmpc (it plans with its own disturbance estimate)")
        elif e.kind != "none":
            if self.controller.sampling != "zoh":
                bad("estimator", "needs controller.sampling: zoh: the estimate is sampled, and a continuous-time "
                    "law would read it up to one sample late (an error of the path's speed times the period)")
            if abs(self.controller.mpc.dt - self.estimator_period()) > 1e-15:
                bad("estimator.sample_period", f"must equal the controller's period controller.mpc.dt = "
                    f"{self.controller.mpc.dt:g} s, got {self.estimator_period():g} s")
        if e.feedforward and not (e.kind != "none" and e.disturbance):
            bad("estimator.feedforward", "needs an estimator with disturbance: true (it feeds the estimated d forward)")
        if not (self.t_final > 0 and math.isfinite(self.t_final)):
            bad("t_final", f"must be a finite number > 0, got {self.t_final}")
        if self.publish_period is not None and not self.publish_period > 0:
            bad("publish_period", f"must be > 0 or null, got {self.publish_period}")
        self.plant_params.build("plant_params")
        self.model_params.build("model_params")


def load_closed_loop_config(filename=None, *, data=None) -> ClosedLoopConfig:
    """Load and validate a :class:`ClosedLoopConfig` from YAML; errors name the key."""
    cfg = load_config(ClosedLoopConfig, filename=filename, data=data)
    cfg.validate()
    return cfg
