"""Compute time of one control step, replayed on a run's logged inputs (issue #21's comparison).

A closed-loop run's wall time mixes the plant's integration, the loggers and the controller; a
mission engineer choosing a controller wants the controller's own cost per sample. For the
laws with an MPC that is the MPC's periodic update (its QP, when constraints bind) plus one
evaluation of the torque law; for PID and PD the torque law alone; for the adaptive law the
estimator's update (its regressor rows and gradient step) plus the torque law with the logged estimate. ``controller_step_times``
rebuilds the run's controller systems, fixes their input ports to the values the run logged at
evenly spaced samples, and times those evaluations one by one. The NMPC times its own solves
during the run (``LoopResult.solve_times``): a replay could not reproduce its warm starts.
"""

from __future__ import annotations

import time

import numpy as np

from ffsms_drake.diagrams.closed_loop import build_loop
from ffsms_drake.diagrams.controller_config import NMPC_KINDS
from ffsms_drake.diagrams.loop_result import LoopResult


def controller_step_times(result: LoopResult, *, samples: int = 200) -> np.ndarray:
    """Wall time (s) of one control step of ``result``'s controller at ``samples`` logged instants.

    NMPC runs return their recorded solve times instead. The inputs at sample k are the logged
    desired signal, what the controller saw (``measured_used``), the MPC's logged output (the
    law's u_MPC input) and the logged error (the MPC's input). Each step's context is freshly
    fixed, so Drake's caches do not hide the work.

    Raises:
        ValueError: ``samples`` is not an integer >= 1.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    cfg = result.config
    if cfg.controller.kind in NMPC_KINDS:
        return np.asarray(result.solve_times, float)
    _, h = build_loop(cfg)
    ctrl, mpc = h["controller"], h["mpc"]
    cctx = ctrl.CreateDefaultContext()
    mctx = None if mpc is None else mpc.CreateDefaultContext()
    rows = np.unique(np.linspace(0, len(result.t) - 1, min(samples, len(result.t))).astype(int))
    tau_port = ctrl.GetOutputPort("tau")
    est = h.get("adaptive_estimator")  # an adaptive law: its estimator's update is part of the step
    ectx = None if est is None else est.CreateDefaultContext()
    times = np.empty(len(rows))
    for i, k in enumerate(rows):
        ctrl.GetInputPort("desired").FixValue(cctx, result.desired[k])
        ctrl.GetInputPort("measured").FixValue(cctx, result.measured_used[k])
        if mpc is not None:
            mpc.GetInputPort("x_m").FixValue(mctx, result.error_seen[k])
            ctrl.GetInputPort("u_mpc").FixValue(cctx, result.u_mpc[k])
        if est is not None:  # the logged estimate (a new one loads into the law's model, as at each update)
            ctrl.GetInputPort("theta_hat").FixValue(cctx, result.parameter_estimates[k])
            est.GetInputPort("measured").FixValue(ectx, result.measured[k])
            est.GetInputPort("tau").FixValue(ectx, result.tau[k])
        t0 = time.perf_counter()
        if est is not None:
            ectx.SetTime(float(result.t[k]))
            est.EvalUniquePeriodicDiscreteUpdate(ectx)
        if mpc is not None and mpc.num_continuous_states():  # a continuous outer loop (pd_hinf): its output
            mpc.GetOutputPort("u").Eval(mctx)
        elif mpc is not None:
            mctx.SetTime(float(result.t[k]))
            mpc.EvalUniquePeriodicDiscreteUpdate(mctx)
        tau_port.Eval(cctx)
        times[i] = time.perf_counter() - t0
    return times


def step_time_summary(times) -> dict:
    """{median, p95, max, count} of per-step times (s); None entries when there are none."""
    t = np.asarray(times, float)
    if t.size == 0:
        return {"median": None, "p95": None, "max": None, "count": 0}
    return {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "max": float(t.max()),
            "count": int(t.size)}
