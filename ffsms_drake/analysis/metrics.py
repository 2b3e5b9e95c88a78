"""Scalar summaries of a closed-loop run, as reported in ``metrics.json``.

All per-axis quantities are lists of floats, one per axis (x, y, theta or joints 1-3 for
the thesis's arm; the task axes or joints of a robot from a model file), in SI units (m, rad, N m, s). ``error`` is the true tracking error, desired
minus actual, from the plant's own output.
"""

from __future__ import annotations

import numpy as np

QP_FIELDS = ("solves", "total_iterations", "max_iterations", "nonconverged", "fallbacks")


def run_metrics(t, error, tau, *, wall_time_s=None, qp_stats=None) -> dict:
    """Metrics of one run.

    Args:
        t: sample times (n,), s (uniform, or the integrator's steps).
        error: (n, 2m) [e, e'] (position and rate errors of m axes; m = 3 for the thesis).
        tau: (n, k) commanded joint torques, N m.
        wall_time_s: wall time of the simulation.
        qp_stats: cumulative MPC counters (``QP_FIELDS``), or None.

    The torque rate is the first difference over the sample period (a
    measure of how sudden the torque changes are, Section 5.5.2).
    """
    t = np.asarray(t, float)
    error, tau = np.asarray(error), np.asarray(tau)
    m_axes = error.shape[1] // 2
    e, ed = error[:, :m_axes], error[:, m_axes:2 * m_axes]
    dtau = np.diff(tau, axis=0)
    dt = np.diff(t)
    m = {
        "max_abs_error": np.abs(e).max(axis=0).tolist(),
        "final_abs_error": np.abs(e[-1]).tolist(),
        "rms_error": _rms(t, e),
        "max_abs_velocity_error": np.abs(ed).max(axis=0).tolist(),
        "max_abs_torque": np.abs(tau).max(axis=0).tolist(),
        "torque_total_variation": np.abs(dtau).sum(axis=0).tolist(),
        "max_abs_torque_rate": (np.abs(dtau) / dt[:, None]).max(axis=0).tolist() if len(dt) else [0.0] * tau.shape[1],
    }
    if wall_time_s is not None:
        m["wall_time_s"] = float(wall_time_s)
    if qp_stats is not None:
        m["qp"] = {k: int(v) for k, v in zip(QP_FIELDS, qp_stats)}
    return m


def _rms(t, e) -> list:
    """Time-weighted RMS (trapezoidal), valid for non-uniform samples (error-controlled steps)."""
    if len(t) < 2 or t[-1] <= t[0]:
        return np.sqrt(np.mean(e**2, axis=0)).tolist()
    sq = e**2
    integral = np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t)[:, None], axis=0)
    return np.sqrt(integral / (t[-1] - t[0])).tolist()


#: Errors below this (rad or m) are numerical: a perfect model tracks to 1e-12 - 1e-10 (the two
#: exact plants agree to 1e-12; the fixed-step integrators deviate by 5e-12 - 9e-11 on the thesis's
#: loops, ``diagrams.loop_config.auto_simulator``). A ratio of two such errors says nothing about
#: the controllers (a perfect-model run once reported PD + MPC "-1775 %" against PID).
ROUNDING_LEVEL = 1e-9


def reduction_percent(ours, reference, floor: float = ROUNDING_LEVEL) -> list:
    """100 (1 - ours / reference) per axis: how much lower ``ours`` is, in percent; NaN where both
    errors are below ``floor`` (rounding level: no meaningful reduction) or the reference is zero."""
    ours, reference = np.asarray(ours, float), np.asarray(reference, float)
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero reference gives inf / nan, for callers to mark
        r = 100.0 * (1.0 - ours / reference)
    return np.where((np.abs(ours) < floor) & (np.abs(reference) < floor), np.nan, r).tolist()


def at_rounding(ours, reference, floor: float = ROUNDING_LEVEL) -> bool:
    """Whether every axis of both errors is below ``floor``: a reduction between them is not meaningful."""
    return bool(np.all(np.abs(ours) < floor) and np.all(np.abs(reference) < floor))
