"""The controller's part of a loop's configuration: which controller, its MPC, NMPC, tube MPC,
estimator and redundancy rule, loadable from YAML, with the checks that need no robot.

One schema for every robot (``loop_config.LoopConfig`` holds a ``ControllerConfig``); the sizes
that depend on the robot (n joints, task axes) are checked by ``LoopConfig.validate``. Note: no
``from __future__ import annotations`` here, pydrake's typed loader needs the real field types.
"""

import dataclasses
import math
import typing

from ffsms_drake.diagrams.flexible_mpc_config import FlexibleMPCConfig
from ffsms_drake.diagrams.robust_config import (  # noqa: F401
    MinMaxConfig,
    MultistageConfig,
    check_minmax,
    check_multistage,
)
from ffsms_drake.mpc.constrained_step import SOLVERS
from ffsms_drake.systems.laguerre_mpc import ACCELERATION_ERRORS

Optional = typing.Optional
INF = math.inf

# pd_dmpc: PD + discrete Laguerre MPC (Wang Ch. 3); nmpc: nonlinear MPC on Eq. (2-56); tube_mpc: PD + a
# tube MPC on the per-axis error model (issue #21)
CONTROLLER_KINDS = ("pd", "pid", "pd_mpc", "pd_dmpc", "nmpc", "tube_mpc", "multistage_nmpc", "minmax_mpc", "pd_hinf",
                    "pd_adaptive", "flexible_mpc")  # flexible_mpc: issue #33, diagrams.flexible_mpc_config
# issue #32: the kinds whose controller is a NonlinearMPCController, and PD + an MPC on the error model
NMPC_KINDS = ("nmpc", "multistage_nmpc")
ERROR_MPC_KINDS = ("pd_mpc", "pd_dmpc", "tube_mpc", "minmax_mpc")
#: The kinds whose outer loop adds a task acceleration u (u_MPC's port) to the model-based PD law: the
#: MPCs on the error model and the H-infinity feedback (continuous, no MPC).
OUTER_LOOP_KINDS = ERROR_MPC_KINDS + ("pd_hinf",)
NMPC_SOLVERS = ("snopt", "ipopt", "sqp_rti")
NMPC_BACKENDS = ("drake", "casadi")
NMPC_DELAYS = ("none", "solve_time", "sample")  # systems.computation_delay.DELAY_MODES
TUBE_COSTS = ("lqr", "effort")

#: Values of ``controller.sampling``: the torque law in continuous time, or sampled and held.
CONTROLLER_SAMPLINGS = ("continuous", "zoh")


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
      ``plant_true``: the plant's true error acceleration x_d'' - x'' at t_k^-, with
      u_MPC(t_{k-1}) still applied (the t = 0 sample included), from the plant's state derivative
      (``systems.error_acceleration``; the thesis arm, Cartesian space at h_CM = 0): the e'' a
      perfect sensor would give.
      ``model``: a negative control, not a reading of e''. It is the commanded error
      acceleration -K_D e' - K_P e - u_MPC(t_{k-1}), Eq. (4-9) without the disturbance w, so it
      carries nothing of w; in u' = -K x it makes u' = k_1 u + ..., a leaky integrator with its
      pole at k_1 = -9.97 1/s, and a constant w leaves a steady error -(k_1 / k_2) w
      (docs/thesis-notes.md Section 7).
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

    It predicts with the controller's model (``model.thesis_arm``, ``model.momentum``) over ``horizon``
    seconds in ``intervals`` shooting intervals of ``substeps`` RK4 steps, and is re-solved every
    ``period`` seconds (its torque held in between). Weights: ``q_position``, ``q_rate`` on the
    tracked coordinates' error and rate error, ``r_rate`` on torque changes, the last node's
    weighted ``terminal_factor`` times. ``tau_max``: joint-torque limits, N m (null: none).
    ``disturbance_gain``: the gain of its offset-free joint-torque estimate. ``backend``: ``drake``
    (MathematicalProgram; ``solver`` snopt | ipopt) or ``casadi`` (the same problem as a CasADi
    graph, the thesis arm or a robot from a file; ``solver`` ipopt with the exact Hessian |
    sqp_rti, one QP per sample). ``codegen`` (casadi): ``off`` | ``on`` | ``auto``, the RTI's and IPOPT's
    functions as C compiled once and cached by the problem's hash in ``codegen_dir`` (default the
    user's cache folder). ``delay``: the computation delay modelled (``systems.computation_delay``): ``none``
    (the torque applied at the sample it was computed for), ``solve_time`` (applied the solve's
    measured wall time later) or ``sample`` (one period later); ``compensate_delay`` (with ``sample``):
    the NMPC plans from the state predicted one period ahead with the torque already sent
    (``NonlinearMPCController.compensate_sample_delay``). Every field left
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
    backend: Optional[str] = None
    delay: str = "none"
    compensate_delay: bool = True
    codegen: Optional[str] = None
    codegen_dir: Optional[str] = None

    def settings_kwargs(self) -> dict:
        """The fields set here that ``NMPCSettings`` takes (tuples for its vectors)."""
        keys = ("horizon", "intervals", "substeps", "q_position", "q_rate", "r_rate", "terminal_factor",
                "tau_max", "solver", "max_iterations", "tolerance", "time_budget", "backend", "codegen",
                "codegen_dir")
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
    uncertainty, never from the run's true plant: ``torque_bound`` (N m per joint, |d_i| <= it; empty: none),
    ``parameter_spread`` (+- that fraction on every mass, length and radius, each inertia with
    its mass) or ``parameter_ranges: eq_5_15`` (Scenario 2's ranges, Eq. (5-15)), evaluated on
    ``samples`` parameter sets (seed ``seed``) and scaled by ``safety_factor``
    (``ffsms_drake.mpc.disturbance_set``); or given directly as ``w_bar`` / ``delta_bar`` (SI
    accelerations per axis). ``tighten: false`` gives the nominal MPC (no margins), for comparison.
    A robot from a file (m axes, n joints): the spread is on its links' inertia factors (no lengths;
    ``parameter_ranges`` is the thesis arm's), ``samples`` null means 20, and the set is evaluated
    on its model's own loop along the path (``ffsms_drake.control.arm_disturbance_set``).
    """

    e_max: Optional[list[float]] = None
    e_max_factor: Optional[float] = None
    u_max: Optional[list[float]] = None
    horizon: Optional[int] = None
    cost: str = "lqr"
    torque_bound: list[float] = dataclasses.field(default_factory=list)
    parameter_spread: float = 0.0
    parameter_ranges: Optional[str] = None
    samples: Optional[int] = None
    seed: int = 0
    safety_factor: Optional[float] = None
    w_bar: Optional[list[float]] = None
    delta_bar: Optional[list[float]] = None
    tighten: bool = True


@dataclasses.dataclass
class HinfConfig:
    """The H-infinity state feedback of ``controller.kind: pd_hinf`` (``ffsms_drake.control.hinf``,
    docs/robust-control.md): PD + u = -K [int e, e, e'] per axis, K from the H-infinity Riccati
    equation of the error model of Eq. (4-9) with w, the disturbance's task acceleration, as the
    disturbance channel. ``weights``: the performance output's weights on int e, e, e' (every axis);
    ``r``: the weight on u; ``gamma_factor``: the design level over the smallest achievable one (> 1).
    """

    weights: list[float] = dataclasses.field(default_factory=lambda: [1.0e6, 1.0e4, 1.0])
    r: float = 1.0
    gamma_factor: float = 1.2


@dataclasses.dataclass
class AdaptiveConfig:
    """The adaptive controller of ``controller.kind: pd_adaptive`` (docs/robust-control.md): the
    model-based PD law of Eq. (4-8) / Eq. (4-25) on the general model, whose links' inertial
    parameters (10 each: mass, first moment, inertia about the link frame) are estimated online from
    the whole system's momentum and kinetic energy (``model.inertial_parameters``,
    ``control.adaptive_update``), the controller's model as the prior. ``rate`` (1/s): the
    estimate's speed; ``period`` (s): its sample period (rate * period <= 1).
    """

    rate: float = 20.0
    period: float = 1.0 / 256.0


ESTIMATOR_KINDS = ("none", "ekf", "ukf")


@dataclasses.dataclass
class EstimatorConfig:
    """A state estimator between the (noisy) sensors and the controller (issue #19).

    ``kind``: none (the controller reads the measured signals), ``ekf`` or ``ukf``
    (``ffsms_drake.estimation``): the controller reads the measured signals rebuilt from the
    estimate (the thesis arm's 14; a file robot's whole layout, its joint part for a joint-space law).
    An estimator needs a sampled controller (``controller.sampling: zoh``) at its own period: the
    estimate x_{k|k} is held over [t_k, t_{k+1}), and a continuous-time law comparing it with the
    continuous x_d(t) would track up to one sample late (measured on S4: an end-effector error of
    2.8e-4 m, the path's speed times 1/1024 s, against 1.1e-5 m sampled).
    The filter's model is the controller's (``model.thesis_arm``, ``model.momentum``; a file robot's
    ``model.inertia_factors`` and angular ``model.momentum``, a spatial base's attitude as a
    multiplicative quaternion error, ``model.discrete_arm_model``), discretized by RK4
    at ``sample_period`` (null: ``noise_sampling_interval``, the sensors' period).
    ``disturbance``: augment the state with a constant joint torque d (a random walk): a
    disturbance observer. ``feedforward``: subtract the estimated d from the commanded torque
    (needs ``disturbance``; off by default). Covariances (``estimation.ekf.default_covariances``):
    R = ``measurement_variance`` I (null: ``noise_variance``, the noise the loop injects; it must
    then be > 0), Q from an unmodelled acceleration of ``acceleration_std`` (rad/s^2; null:
    0.1 sigma / Ts) and a random walk of d of ``disturbance_rate_std`` N m / sqrt(s).
    P0: ``initial_variance`` on every state (rad^2, (rad/s)^2; null: R's variance, 4 times it on a
    spatial attitude, what a normalized noisy quaternion gives) and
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
    ``tube_mpc`` (PD + a tube MPC on the error model at ``mpc.dt``, ``tube``), ``multistage_nmpc``
    (the NMPC of ``nmpc`` over a scenario tree, ``multistage``), ``minmax_mpc`` (PD + a min-max
    MPC on the error model at ``mpc.dt``, ``minmax``; docs/robust-control.md), ``pd_hinf`` (PD + an
    H-infinity state feedback on the same error model, continuous in time, ``hinf``) or
    ``pd_adaptive`` (the PD law on a model whose inertial parameters are estimated online, ``adaptive``)
    or ``flexible_mpc`` (a robot with ``robot.flexibility``: a linear MPC on its flexible model with the
    deflections in its state, commanding the torque, sampled at ``flexible_mpc.dt``; docs/flexibility.md).
    ``deflection_damping`` / ``deflection_manifold``: the composite law's fast term on a flexible-joint
    robot (docs/flexibility.md).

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
    multistage: MultistageConfig = dataclasses.field(default_factory=MultistageConfig)
    minmax: MinMaxConfig = dataclasses.field(default_factory=MinMaxConfig)
    hinf: HinfConfig = dataclasses.field(default_factory=HinfConfig)
    adaptive: AdaptiveConfig = dataclasses.field(default_factory=AdaptiveConfig)
    sampling: str = "continuous"
    # Cartesian space: the run stops when the singularity measure (|det J*|, m^2 for the thesis's
    # arm, or a redundant arm's manipulability) falls below it; null: 0.1 m^2 on the thesis's arm,
    # 5 % of the measure at the start on a file's robot (``LoopConfig.singularity_threshold``)
    singularity_threshold: Optional[float] = None
    # a flexible-joint robot's composite law: tau - k_v (theta' - q') per joint, N m s/rad (one value
    # for all; empty: the rigid law alone); systems.deflection_damping
    deflection_damping: list[float] = dataclasses.field(default_factory=list)
    # true: the fast term damps theta' - q' about the slow manifold's tau_rigid' / k (Spong's; the
    # joints' stiffness known to the controller) instead of about zero
    deflection_manifold: bool = False
    flexible_mpc: FlexibleMPCConfig = dataclasses.field(default_factory=FlexibleMPCConfig)

    def sample_period(self) -> Optional[float]:
        """The period of the controller's sampled parts (s): ``nmpc.period`` for the NMPC, ``mpc.dt``
        for the other MPCs and sampled laws, else None."""
        if self.kind in NMPC_KINDS:
            return self.nmpc.period
        if self.kind == "flexible_mpc":
            return self.flexible_mpc.dt
        return self.mpc.dt if self.kind in ERROR_MPC_KINDS or self.sampling == "zoh" else None


@dataclasses.dataclass
class RedundancyConfig:
    """The redundancy rule for more joints than task axes (``ffsms_drake.control.task_space``).

    ``w_0``, ``lambda_max``: the variable damping of the pseudo-inverse (0: none).
    ``kp_null``, ``kd_null``: posture gains (null: the task's PD gains of Eq. (4-29)).
    ``q_ref``: the posture (deg / m; empty: the start configuration).
    """

    w_0: float = 0.0
    lambda_max: float = 0.0
    kp_null: Optional[float] = None
    kd_null: Optional[float] = None
    q_ref: list[float] = dataclasses.field(default_factory=list)


def _check_nmpc(n: NMPCConfig, m, joints, bad) -> None:
    """The NMPC's keys; the per-axis weights have 1 or m entries, the per-joint ones 1 or n (None:
    not known yet, a file robot's before its model is parsed: the numbers alone are checked)."""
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
    for k, size, what in (("q_position", m, "tracked axes"), ("q_rate", m, "tracked axes"),
                          ("r_rate", joints, "joints"), ("tau_max", joints, "joints")):
        v = getattr(n, k)
        if v is not None and ((size is not None and len(v) not in (1, size)) or not v
                              or not all(math.isfinite(x) and x >= 0 for x in v)
                              or (k == "tau_max" and not all(x > 0 for x in v))):
            bad(f"controller.nmpc.{k}", f"must be one number or {size or 'one per ' + what[:-1]} "
                f"({what}), finite and {'> 0' if k == 'tau_max' else '>= 0'}, or null, got {v}")
    if n.solver is not None and n.solver not in NMPC_SOLVERS:
        bad("controller.nmpc.solver", f"must be one of {', '.join(NMPC_SOLVERS)} or null, got {n.solver!r}")
    if n.backend is not None and n.backend not in NMPC_BACKENDS:
        bad("controller.nmpc.backend", f"must be one of {', '.join(NMPC_BACKENDS)} or null, got {n.backend!r}")
    if n.delay not in NMPC_DELAYS:
        bad("controller.nmpc.delay", f"must be one of {', '.join(NMPC_DELAYS)}, got {n.delay!r}")
    if not isinstance(n.compensate_delay, bool):
        bad("controller.nmpc.compensate_delay", f"must be true or false, got {n.compensate_delay!r}")
    try:  # the OCP's own checks (e.g. a horizon shorter than one interval's steps)
        from ffsms_drake.mpc.nmpc import NMPCSettings

        kw = n.settings_kwargs()
        if m is None or joints is None:  # the lengths are the robot's (LoopConfig.validate_for)
            kw = {k: (v[0] if isinstance(v, tuple) else v) for k, v in kw.items()}
        else:
            kw.update(axes=m, joints=joints)
        NMPCSettings(**kw)
    except (TypeError, ValueError) as e:
        bad("controller.nmpc", str(e))


def _check_tube(t: TubeConfig, m, n, bad) -> None:
    for k in ("e_max", "u_max", "w_bar", "delta_bar"):
        v = getattr(t, k)
        if v is not None and ((m is not None and len(v) != m) or not all(math.isfinite(x) and x > 0 for x in v)):
            bad(f"controller.tube.{k}", f"must be {m} finite numbers > 0 or null, got {v}")
    if t.e_max is not None and t.e_max_factor is not None:
        bad("controller.tube", "give e_max or e_max_factor, not both")
    if t.e_max_factor is not None and not (math.isfinite(t.e_max_factor) and t.e_max_factor > 1):
        bad("controller.tube.e_max_factor", f"must be a finite number > 1 or null, got {t.e_max_factor}")
    if t.cost not in TUBE_COSTS:
        bad("controller.tube.cost", f"must be one of {', '.join(TUBE_COSTS)}, got {t.cost!r}")
    if (t.w_bar is None) != (t.delta_bar is None):
        bad("controller.tube", "w_bar and delta_bar go together (or both null: derived from the uncertainty)")
    if (n is not None and len(t.torque_bound) not in (0, n)) or not all(math.isfinite(x) and x >= 0
                                                                          for x in t.torque_bound):
        bad("controller.tube.torque_bound", f"must be {n if n is not None else 'n'} finite numbers >= 0 (N m, one "
            f"per joint) or none, got {t.torque_bound}")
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


def _check_hinf(h: HinfConfig, bad) -> None:
    if len(h.weights) != 3 or not all(math.isfinite(x) and x > 0 for x in h.weights):
        bad("controller.hinf.weights", f"must be 3 finite numbers > 0 (int e, e, e'), got {h.weights}")
    if not (math.isfinite(h.r) and h.r > 0):
        bad("controller.hinf.r", f"must be a finite number > 0, got {h.r}")
    if not (math.isfinite(h.gamma_factor) and h.gamma_factor > 1):
        bad("controller.hinf.gamma_factor", f"must be a finite number > 1, got {h.gamma_factor}")


def _check_adaptive(a: AdaptiveConfig, bad) -> None:
    for k in ("rate", "period"):
        if not (math.isfinite(getattr(a, k)) and getattr(a, k) > 0):
            bad(f"controller.adaptive.{k}", f"must be a finite number > 0, got {getattr(a, k)}")
    if a.rate * a.period > 1.0:
        bad("controller.adaptive.rate", f"times controller.adaptive.period must be <= 1 (a step past the "
            f"regression's solution), got {a.rate:g} x {a.period:g}")


def check_controller(c: ControllerConfig, m, bad, n=None) -> None:
    """Check ``controller`` for a loop of m tracked axes and n joints; ``bad(field, message)`` raises.
    ``m`` or ``n`` None (a file robot's, before its model is parsed) skips those lengths, which
    ``LoopConfig.validate_for`` checks again with the robot's m and n."""
    if c.kind not in CONTROLLER_KINDS:
        bad("controller.kind", f"must be one of {', '.join(CONTROLLER_KINDS)}, got {c.kind!r}")
    for k in ("omega_n", "zeta"):
        if not (math.isfinite(getattr(c, k)) and getattr(c, k) > 0):
            bad(f"controller.{k}", f"must be > 0, got {getattr(c, k)}")
    if c.sampling not in CONTROLLER_SAMPLINGS:
        bad("controller.sampling", f"must be one of {', '.join(CONTROLLER_SAMPLINGS)}, got {c.sampling!r}")
    if c.singularity_threshold is not None and not (math.isfinite(c.singularity_threshold)
                                                    and c.singularity_threshold > 0):
        bad("controller.singularity_threshold", f"must be a finite number > 0 or null, got {c.singularity_threshold}")
    mp = c.mpc
    if mp.N < 1:
        bad("controller.mpc.N", f"must be >= 1, got {mp.N}")
    if not (mp.Tp > 0 and math.isfinite(mp.Tp)):
        bad("controller.mpc.Tp", f"must be a finite number > 0, got {mp.Tp}")
    if not (mp.R > 0 and math.isfinite(mp.R)):
        bad("controller.mpc.R", f"must be a finite number > 0, got {mp.R}")
    if mp.p is not None and not (mp.p > 0 and math.isfinite(mp.p)):
        bad("controller.mpc.p", f"must be a finite number > 0 or null, got {mp.p}")
    if not (mp.dt > 0 and math.isfinite(mp.dt)):
        bad("controller.mpc.dt", f"must be a finite number > 0, got {mp.dt}")
    if mp.acceleration_error not in ACCELERATION_ERRORS:
        bad("controller.mpc.acceleration_error",
            f"must be one of {', '.join(ACCELERATION_ERRORS)}, got {mp.acceleration_error!r}")
    if mp.solver not in SOLVERS:
        bad("controller.mpc.solver", f"must be {', '.join(SOLVERS)}, got {mp.solver!r}")
    if mp.constraints is not None and c.kind == "pd_dmpc":
        bad("controller.mpc.constraints", "are not wired for pd_dmpc yet (the thesis's constraint rules are "
            "for the continuous-time MPC)")
    if mp.constraints is not None:
        for fam in ("output", "input"):
            lim = getattr(mp.constraints, f"{fam}_max")
            win = getattr(mp.constraints, f"{fam}_window")
            if lim is not None and ((m is not None and len(lim) != m) or any(not x > 0 for x in lim)):
                bad(f"controller.mpc.constraints.{fam}_max", f"must be {m} numbers > 0, got {lim}")
            if fam == "output" and mp.constraints.barrier_time is not None and not mp.constraints.barrier_time > 0:
                bad("controller.mpc.constraints.barrier_time", f"must be > 0 or null, got {mp.constraints.barrier_time}")
            if len(win) != 2 or not win[0] < win[1]:
                bad(f"controller.mpc.constraints.{fam}_window", f"must be [t_on, t_off] with t_on < t_off, got {win}")
    if c.kind in NMPC_KINDS:  # the multi-stage tree is on the casadi backend (null means it there)
        nm = c.nmpc if c.kind == "nmpc" or c.nmpc.backend else dataclasses.replace(c.nmpc, backend="casadi")
        _check_nmpc(nm, m, n, bad)
    if c.kind == "multistage_nmpc":
        check_multistage(c.multistage, bad)
        if c.nmpc.backend not in (None, "casadi"):
            bad("controller.nmpc.backend", f"must be casadi (or null) for multistage_nmpc, got {c.nmpc.backend!r}")
    if c.kind == "minmax_mpc":
        check_minmax(c.minmax, m, bad)
    if c.kind == "tube_mpc":
        _check_tube(c.tube, m, n, bad)
    if c.kind == "pd_hinf":
        _check_hinf(c.hinf, bad)
    if c.kind == "pd_adaptive":
        _check_adaptive(c.adaptive, bad)
    if c.kind in NMPC_KINDS + ("tube_mpc", "minmax_mpc") and mp.constraints is not None:
        own = {"tube_mpc": "tube.e_max, tube.u_max", "minmax_mpc": "none"}.get(c.kind, "nmpc.tau_max")
        bad("controller.mpc.constraints", f"belong to pd_mpc; {c.kind} has its own limits ({own})")
    if c.kind in ("pd_hinf", "pd_adaptive") and mp.constraints is not None:
        bad("controller.mpc.constraints", f"belong to pd_mpc; {c.kind} has no constraints")


def check_redundancy(rd: RedundancyConfig, bad) -> None:
    """Check the redundancy rule's numbers (its posture's length is checked against the robot)."""
    for k in ("w_0", "lambda_max"):
        if not (math.isfinite(getattr(rd, k)) and getattr(rd, k) >= 0):
            bad(f"redundancy.{k}", f"must be a finite number >= 0, got {getattr(rd, k)}")
    for k in ("kp_null", "kd_null"):
        v = getattr(rd, k)
        if v is not None and not (math.isfinite(v) and v >= 0):
            bad(f"redundancy.{k}", f"must be a finite number >= 0 or null, got {v}")
    if not all(math.isfinite(x) for x in rd.q_ref):
        bad("redundancy.q_ref", "must be finite numbers")


def check_estimator(e: EstimatorConfig, bad) -> None:
    """Check the estimator's own numbers (its period against the controller's: ``LoopConfig.validate``)."""
    if e.kind not in ESTIMATOR_KINDS:
        bad("estimator.kind", f"must be one of {', '.join(ESTIMATOR_KINDS)}, got {e.kind!r}")
    if e.kind == "none":
        return
    if e.sample_period is not None and not (math.isfinite(e.sample_period) and e.sample_period > 0):
        bad("estimator.sample_period", f"must be a finite number > 0 or null, got {e.sample_period}")
    for k in ("acceleration_std", "initial_variance"):
        v = getattr(e, k)
        if v is not None and not (math.isfinite(v) and v > 0):
            bad(f"estimator.{k}", f"must be a finite number > 0 or null, got {v}")
    for k in ("disturbance_rate_std", "initial_disturbance_std"):
        if not (math.isfinite(getattr(e, k)) and getattr(e, k) > 0):
            bad(f"estimator.{k}", f"must be a finite number > 0, got {getattr(e, k)}")
