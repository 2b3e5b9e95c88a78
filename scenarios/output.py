"""Writing a scenario's results: metrics.json and timeseries.npz (figures are per scenario)."""

from __future__ import annotations

import json

import numpy as np

from ffsms_drake.analysis.metrics import reduction_percent, run_metrics


def metrics_of(results: dict) -> dict:
    """{run: metrics} for a dict of LoopResult; an NMPC run adds its counts and solve times."""
    out = {}
    for name, r in results.items():
        m = run_metrics(r.t, r.error, r.tau, wall_time_s=r.wall_time_s, qp_stats=r.qp_stats)
        if getattr(r, "nmpc_stats", None) is not None:
            m["nmpc"] = dict(r.nmpc_stats)
            st = np.asarray(r.solve_times, float)
            m["nmpc"]["solve_time_s"] = ({"median": float(np.median(st)), "p95": float(np.percentile(st, 95)),
                                          "max": float(st.max()), "count": int(st.size)} if st.size else None)
        worst = (getattr(r, "contact_and_limits", None) or {}).get("worst_excursion")
        if worst:  # ``robot.joint_limits: report``: how far past the file's limits each joint went
            m["joint_limit_excursion"] = worst
        out[name] = m
    return out


def reductions_vs(metrics: dict, reference: str = "pid") -> dict:
    """Percent reduction of max_abs_error of every other run against ``reference``."""
    if reference not in metrics:
        return {}
    ref = metrics[reference]["max_abs_error"]
    # null on an axis whose reference error is exactly zero (a run too short to err) or where both errors
    # are at rounding level (``analysis.metrics.ROUNDING_LEVEL``): no meaningful reduction
    return {k: [x if np.isfinite(x) else None for x in reduction_percent(m["max_abs_error"], ref)]
            for k, m in metrics.items() if k != reference}


def write_json(path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, allow_nan=False) + "\n")


def write_timeseries(path, results: dict) -> None:
    """One npz with ``<run>/<signal>`` arrays: t, desired, measured, measured_used, tau,
    tau_applied, error, u_mpc, and with an estimator estimate, nis (SI units, rows are samples)."""
    arrays = {}
    for name, r in results.items():
        for key in ("t", "desired", "measured", "measured_used", "tau", "tau_applied", "error", "u_mpc",
                    "estimate", "nis"):
            v = getattr(r, key, None)
            if v is not None:
                arrays[f"{name}/{key}"] = np.asarray(v)
    np.savez_compressed(path, **arrays)
