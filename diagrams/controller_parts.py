"""The controllers' parts of a loop, built from its configuration: the MPC designs, the constraint
schedule, the estimator, the nonlinear MPC, the tube MPC's designs and disturbance set, and the
model-based laws on a FreeFloatingModel (a file's robot, or the thesis's arm with momentum in
Cartesian space). ``closed_loop.build_loop`` wires them.
"""

from __future__ import annotations

import math

import numpy as np

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.control.gains import ControlGains, pd_gains
from ffsms_drake.control.task_space import RedundancyRule
from ffsms_drake.diagrams.loop_config import LoopConfig
from ffsms_drake.diagrams.loop_start import LoopStart, control_space, prismatic_flags, trajectory_of
from ffsms_drake.estimation.ekf import ExtendedKalmanFilter, default_covariances
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.mpc.constraints import ConstraintSchedule, Limits, TimeWindow
from ffsms_drake.mpc.design import error_model_design
from ffsms_drake.mpc.discrete_laguerre import error_model_discrete_design
from ffsms_drake.systems.estimators import KalmanEstimator


def mpc_designs(gains: ControlGains, mpc_cfg, m: int = 3) -> list:
    """One error-model design per axis (Eq. (4-10), Eq. (4-11)), computed once per distinct (K_P, K_D):
    the axes usually share one. ``m``: the number of axes (a file robot's m tracked axes share the
    gains' one value)."""
    pairs = list(zip(gains.kp, gains.kd))
    if m != len(pairs):
        if len(set(pairs)) != 1:
            raise ValueError(f"{len(pairs)} distinct per-axis gains cannot serve {m} axes")
        pairs = pairs[:1] * m
    by_gains = {}
    for kp_kd in pairs:
        if kp_kd not in by_gains:
            by_gains[kp_kd] = error_model_design(*kp_kd, N=mpc_cfg.N, Tp=mpc_cfg.Tp, R=mpc_cfg.R, p=mpc_cfg.p)
    return [by_gains[kp_kd] for kp_kd in pairs]


def discrete_mpc_designs(gains: ControlGains, mpc_cfg) -> list:
    """One discrete Laguerre design per axis (Wang Chapter 3) on the exact ZOH error model at
    ``mpc.dt``, with the continuous design's N, Tp and R (``error_model_discrete_design``); the
    Laguerre pole a = exp(-p dt) when ``mpc.p`` is set, else the discrete LQR's dominant pole."""
    by_gains = {}
    for kp, kd in zip(gains.kp, gains.kd):
        if (kp, kd) not in by_gains:
            a = None if mpc_cfg.p is None else math.exp(-mpc_cfg.p * mpc_cfg.dt)
            by_gains[(kp, kd)] = error_model_discrete_design(kp, kd, mpc_cfg.dt, a=a, N=mpc_cfg.N, Tp=mpc_cfg.Tp,
                                                            R=mpc_cfg.R)
    return [by_gains[k] for k in zip(gains.kp, gains.kd)]


def schedule_of(cfg: LoopConfig):
    """The MPC ConstraintSchedule in SI units, or None when unconstrained."""
    cons = cfg.controller.mpc.constraints
    if cons is None or (cons.output_max is None and cons.input_max is None):
        return None
    out = inp = None
    if cons.output_max is not None:
        out = Limits.symmetric(cfg.trajectory.si(cons.output_max), (TimeWindow(*cons.output_window),))
    if cons.input_max is not None:
        inp = Limits.symmetric(np.asarray(cons.input_max, float), (TimeWindow(*cons.input_window),))
    return ConstraintSchedule(input_limits=inp, output_limits=out, barrier_time=cons.barrier_time)



def make_estimator(cfg: LoopConfig, model_params, zoh: bool = False):
    """The KalmanEstimator of ``cfg.estimator`` on the controller's model (see ``EstimatorConfig``)."""
    e = cfg.estimator
    Ts = cfg.estimator_period()
    model = DiscreteFFSMSModel(model_params, Ts, h_cm=cfg.controller_h_cm(), with_disturbance=e.disturbance)
    r = e.measurement_variance if e.measurement_variance is not None else cfg.noise_variance
    Q, R = default_covariances(r, model.n_x, e.disturbance, Ts, acceleration_std=e.acceleration_std,
                               disturbance_rate_std=e.disturbance_rate_std)
    filt = (ExtendedKalmanFilter if e.kind == "ekf" else UnscentedKalmanFilter)(model, Q, R)
    p0 = np.full(model.n_x, e.initial_variance if e.initial_variance is not None else r)
    if e.disturbance:
        p0[-3:] = e.initial_disturbance_std**2
    # with a sampled torque law the estimate must be ready when the hold samples at t_k
    est = KalmanEstimator(filt, np.diag(p0), None, update_event="unrestricted" if zoh else "discrete")
    est.P0 = np.diag(p0)  # run_loop restarts the filter from its first measurement with it
    return est


def make_nmpc(cfg: LoopConfig, model_params, gains: ControlGains):
    """The NonlinearMPCController of ``cfg.controller.nmpc`` on the controller's model, tracking the
    configured quintic (SI units); the PD law of ``gains`` is its fallback."""
    # imported here: SNOPT / IPOPT programs only when a run asks for the NMPC
    from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
    from ffsms_drake.systems.nmpc import NonlinearMPCController

    n = cfg.controller.nmpc
    ocp = NonlinearMPC(model_params, control_space(cfg), NMPCSettings(**n.settings_kwargs()),
                       h_cm=cfg.controller_h_cm())
    kw = {} if n.disturbance_gain is None else {"disturbance_gain": float(n.disturbance_gain)}
    return NonlinearMPCController(ocp, trajectory_of(cfg).evaluate, period=n.period, fallback_gains=gains, **kw)


def make_file_nmpc(cfg: LoopConfig, model: FreeFloatingModel, law: FreeFloatingLaw, start: LoopStart):
    """The NonlinearMPCController of ``cfg.controller.nmpc`` on a file robot's own ``model`` (zero
    momentum), tracking the start's quintic (spatial Cartesian: its rotation vectors from R_ref);
    the general ``law`` (PD) is its fallback."""
    from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
    from ffsms_drake.systems.nmpc import NonlinearMPCController

    n = cfg.controller.nmpc
    if cfg.controller_momentum() is not None and np.any(np.asarray(cfg.controller_momentum(), float)):
        raise ConfigError("controller.kind: nmpc predicts at zero momentum on a robot from a file "
                          "(the controller's momentum is not zero)")
    try:
        settings = NMPCSettings(axes=law.m, joints=model.n, **n.settings_kwargs())
        ocp = NonlinearMPC(model, cfg.trajectory.space, settings, R_ref=start.R_ref)
    except ValueError as e:
        raise ConfigError(f"controller.nmpc: {e}") from e
    kw = {} if n.disturbance_gain is None else {"disturbance_gain": float(n.disturbance_gain)}
    return NonlinearMPCController(ocp, start.trajectory.evaluate, period=n.period, fallback_gains=cfg.gains(),
                                  fallback_law=law.torque, **kw)


def tube_designs(cfg: LoopConfig, model_params, gains: ControlGains) -> list:
    """One tube-MPC design per axis (``ffsms_drake.mpc.tube``) for ``cfg``: the error model at
    ``mpc.dt`` with the PD gains and ``mpc.R``, the disturbance set from ``controller.tube``'s
    declared uncertainty (``disturbance_set.disturbance_bounds`` on the controller's model along the
    planned path; cached) unless ``w_bar`` / ``delta_bar`` are given."""
    from ffsms_drake.mpc.tube import design_tube_mpc

    t, m, tr = cfg.controller.tube, cfg.controller.mpc, cfg.trajectory
    if t.w_bar is not None:
        w_bar, delta_bar = np.asarray(t.w_bar, float), np.asarray(t.delta_bar, float)
    else:
        b = tube_disturbance_bounds(cfg, model_params, gains)
        w_bar, delta_bar = b.w_bar, b.delta_bar
    u_max = None if t.u_max is None else np.asarray(t.u_max, float)
    kw = {"cost": t.cost} if t.horizon is None else {"cost": t.cost, "horizon": int(t.horizon)}
    designs = []
    for j in range(3):
        args = (gains.kp[j], gains.kd[j], m.dt)
        common = dict(R=m.R, w_bar=float(w_bar[j]), delta_bar=float(delta_bar[j]),
                      u_max=None if u_max is None else float(u_max[j]), **kw)
        if t.e_max_factor is not None:
            # the tube's largest tightening (the nominal MPC gets the same constraint, untightened)
            e_j = t.e_max_factor * design_tube_mpc(*args, e_max=None, tighten=True, **common).t_first_max
        else:
            e_j = None if t.e_max is None else float(tr.si(t.e_max)[j])
        designs.append(design_tube_mpc(*args, e_max=e_j, tighten=t.tighten, **common))
    return designs


def tube_disturbance_bounds(cfg: LoopConfig, model_params, gains: ControlGains):
    """The disturbance set of ``cfg.controller.tube`` (``disturbance_set.disturbance_bounds``), cached by
    its inputs: every sample of a sweep with the same declared uncertainty reuses it."""
    from ffsms_drake.mpc.disturbance_set import EQ_5_15_RANGES, disturbance_bounds

    t, tr = cfg.controller.tube, cfg.trajectory
    start, end = tr.boundary(True)
    key = (model_params, control_space(cfg), tuple(tr.si(start)), tuple(tr.si(end)), tuple(tr.rates_si("vf", 3)),
           float(tr.t_f), tuple(gains.kp), tuple(gains.kd), float(cfg.controller.mpc.dt), tuple(t.torque_bound),
           float(t.parameter_spread), t.parameter_ranges, t.samples, int(t.seed), t.safety_factor, float(tr.theta0), int(tr.elbow),
           float(cfg.controller_h_cm()))
    if key not in _BOUNDS:
        kw = {k: v for k, v in (("samples", t.samples), ("safety_factor", t.safety_factor)) if v is not None}
        if t.parameter_ranges == "eq_5_15":
            kw["parameter_ranges"] = EQ_5_15_RANGES
        _BOUNDS[key] = disturbance_bounds(model_params, control_space(cfg), trajectory_of(cfg), gains,
                                          cfg.controller.mpc.dt, torque_bound=tuple(t.torque_bound),
                                          parameter_spread=float(t.parameter_spread), seed=int(t.seed),
                                          theta0=float(np.radians(tr.theta0)), elbow=int(tr.elbow),
                                          h_cm=cfg.controller_h_cm(), **kw)
    return _BOUNDS[key]


_BOUNDS: dict = {}  # disturbance sets by their inputs (each takes seconds)


def momentum_law(model_params, gains: ControlGains, h_cm: float) -> FreeFloatingLaw:
    """The general Cartesian law on the thesis's arm (its URDF from ``model_params``) at momentum h_CM."""
    model = FreeFloatingModel.from_string(ffsms_urdf(model_params), mode="planar")
    return FreeFloatingLaw(model, "cartesian", gains.kp, gains.kd, gains.ki, momentum=float(h_cm))



def file_law(cfg: LoopConfig, model: FreeFloatingModel, start: LoopStart) -> FreeFloatingLaw:
    """The controller's law on its own ``model`` of a file's robot: gains of Eq. (4-29) / Eq. (4-33)
    per axis, the model's momentum, the spatial path's R_ref and the redundancy rule."""
    c, rd = cfg.controller, cfg.redundancy
    g = cfg.gains()
    kp_pd, kd_pd = pd_gains(c.omega_n, c.zeta)
    q_ref = cfg.joint_si(rd.q_ref, prismatic_flags(model)) if rd.q_ref else start.q0
    try:
        return FreeFloatingLaw(model, cfg.trajectory.space, g.kp[0], g.kd[0], g.ki[0],
                               momentum=cfg.controller_momentum(), R_ref=start.R_ref, q_ref=q_ref,
                               kp_null=kp_pd, kd_null=kd_pd,
                               redundancy=RedundancyRule(rd.w_0, rd.lambda_max, rd.kp_null, rd.kd_null))
    except ValueError as e:
        raise ConfigError(f"controller: {e}") from e
