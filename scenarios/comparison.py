"""The controllers side by side (issue #21): PID, PD + Laguerre MPC, nonlinear MPC and tube MPC.

    ffsms-drake run comparison --out DIR [--plant analytic] [--t-final T] [--force]

Runs Scenarios 1 to 4 with each controller (``COMPARISON_RUNS``: the runs of each scenario's
YAML, the constrained variants included; ``DERIVED_RUNS``: S4's NMPC behind an EKF), the robots
from files under their S1-like disturbances with every kind they take (planar4_cartesian,
spatial7_constrained; on their MultibodyPlant whatever ``--plant`` says) and a Monte-Carlo of Scenario 2 (the controller's
model drawn from the Eq. (5-15) ranges, the plant nominal, the analytic plant, as Section 5.3.1)
with ``MC_RUNS``. Per run: max and RMS errors, max torque and torque rate, constraint
violations, compute time per control step (median, max; ``diagrams.step_timing``) against the
sample period, and the run's real-time factor (simulated time / wall time, > 1 is faster than
real time). The thesis has no numbers for NMPC or tube MPC.
"""

from __future__ import annotations

import math

import numpy as np

from ffsms_drake.common.io import atomic_output_dir
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.step_timing import controller_step_times, step_time_summary
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.output import metrics_of, write_json, write_timeseries
from ffsms_drake.scenarios.scenario import load_scenario

NAME = "comparison"

#: The runs of the robot scenarios compared (with the NMPC, every controller kind; see COMPARISON_RUNS).
ROBOT_RUNS = ("pd", "pid", "pd_mpc", "pd_mpc_constrained", "pd_dmpc", "tube_mpc")
#: The runs compared per scenario (names of each scenario's ``controllers``).
COMPARISON_RUNS = {
    "s1": ("pid", "pd_mpc", "pd_mpc_constrained", "nmpc", "nmpc_constrained", "tube_mpc"),
    "s2": ("pid", "pd_mpc", "pd_mpc_constrained", "nmpc", "tube_mpc", "tube_mpc_effort", "tube_mpc_nominal"),
    "s3": ("pid", "pd_mpc", "nmpc", "tube_mpc"),
    "s4": ("pid", "pd_mpc", "nmpc", "tube_mpc"),
    # robots from files (issue #27), S1-like constant disturbances: every kind, the NMPC as the CasADi
    # real-time iteration on the robot's graph (the Drake path takes 0.8 s a solve on the 7-joint arm in
    # Cartesian space, benchmarks/bench_nmpc_robots.py; the RTI 8 ms in its 15.6 ms period)
    "planar4_cartesian": ROBOT_RUNS + ("nmpc",),
    "spatial7_constrained": ROBOT_RUNS + ("nmpc",),
}
#: Runs derived from a scenario's own: {scenario: {name: (run, estimator kind)}}. Scenario 4's
#: NMPC also reads an EKF's estimate (``estimator:``, docs/estimation.md), as a deadbeat law on raw
#: noisy signals passes the noise on.
DERIVED_RUNS = {"s4": {"nmpc_ekf": ("nmpc", "ekf")}}
#: The Scenario 2 Monte-Carlo's runs and its default size (the NMPC costs most of it).
MC_RUNS = ("pid", "pd_mpc", "nmpc", "tube_mpc", "tube_mpc_effort", "tube_mpc_nominal")
MC_SAMPLES = 10
MC_SEED = 0


def violations(cfg, r) -> dict | None:
    """Constraint violations of run ``r`` of configuration ``cfg``: {family: samples over the limit,
    "checked": samples checked}; None when the run has no constraint.

    Families: ``error`` (|e| above PD + MPC's ``output_max`` in its window, or the tube MPC's
    ``e_max`` as its designs hold it, any axis), ``u_mpc`` (above PD + MPC's ``input_max`` in its window), ``torque``
    (|tau| above the NMPC's ``tau_max``, with 1e-9 relative slack for the solver's tolerance).
    """
    c, tr = cfg.controller, cfg.trajectory
    out = {}
    t, m = r.t, r.error.shape[1] // 2
    if c.kind == "pd_mpc" and c.mpc.constraints is not None:
        k = c.mpc.constraints
        if k.output_max is not None:
            on = (t >= k.output_window[0]) & (t < k.output_window[1])
            out["error"] = int(np.any(np.abs(r.error[on, :m]) > tr.si(k.output_max), axis=1).sum())
            out["checked"] = int(on.sum())
        if k.input_max is not None and r.u_mpc is not None:
            on = (t >= k.input_window[0]) & (t < k.input_window[1])
            out["u_mpc"] = int(np.any(np.abs(r.u_mpc[on]) > np.asarray(k.input_max) * (1 + 1e-9), axis=1).sum())
    if c.kind == "tube_mpc" and getattr(r, "tube_e_max", None) is not None:
        out["error"] = int(np.any(np.abs(r.error[:, :m]) > r.tube_e_max, axis=1).sum())
        out["checked"] = int(len(t))
        out["e_max"] = [float(x) for x in r.tube_e_max]
    if c.kind == "nmpc" and c.nmpc.tau_max is not None:
        out["torque"] = int(np.any(np.abs(r.tau) > np.asarray(c.nmpc.tau_max) * (1 + 1e-9), axis=1).sum())
        out.setdefault("checked", int(len(t)))
    return out or None


def compare_metrics(cfg, r) -> dict:
    """The comparison's metrics of one run (``metrics_of`` plus violations, step times, load, RTF)."""
    m = metrics_of({"run": r})["run"]
    steps = step_time_summary(controller_step_times(r))
    period = cfg.controller.sample_period()
    m["violations"] = violations(cfg, r)
    m["step_time_s"] = steps
    m["sample_period_s"] = period
    # the controller's share of its period: < 1 means a sample's work fits in the sample
    m["control_load"] = (None if period is None or steps["median"] is None
                         else {"median": steps["median"] / period, "max": steps["max"] / period})
    m["real_time_factor"] = float(r.t[-1] / r.wall_time_s) if r.wall_time_s > 0 else None
    return m


def _mc_configs(index: int, plant: str, t_final):
    """S2's runs with the controller's model drawn as the Section 5.3.1 Monte-Carlo's sample ``index``."""
    from ffsms_drake.analysis.sampling import apply_factors, sample_factors
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.scenarios.sweep_sampling import put_parameters

    sc = load_scenario("s2")
    factors = sample_factors(MC_SEED, index)
    params = apply_factors(FFSMSParameters.nominal(), factors)
    put_parameters(sc.base.model, params)  # the sampled inertias are the sample's own (Eq. (5-15))
    return {run: sc.run_config(run, plant=plant, t_final=t_final) for run in MC_RUNS}, factors


def montecarlo(samples: int = MC_SAMPLES, *, plant: str = "analytic", t_final=None) -> dict:
    """The S2 Monte-Carlo with every controller of ``MC_RUNS``: per run the worst and mean max |e|,
    the violations summed and the per-sample metrics."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    rows = []
    for i in range(samples):
        cfgs, factors = _mc_configs(i, plant, t_final)
        row = {"id": i, "factors": [float(x) for x in factors], "runs": {}}
        for run, cfg in cfgs.items():
            row["runs"][run] = compare_metrics(cfg, simulate(cfg))
        rows.append(row)
    summary = {}
    for run in MC_RUNS:
        e = np.array([row["runs"][run]["max_abs_error"] for row in rows])
        v = [row["runs"][run]["violations"] for row in rows]
        summary[run] = {
            "worst_max_abs_error": e.max(axis=0).tolist(),
            "mean_max_abs_error": e.mean(axis=0).tolist(),
            "samples_with_error_violations": (None if v[0] is None or "error" not in v[0]
                                              else int(sum(1 for x in v if x["error"] > 0))),
            "worst_max_abs_torque": np.array([row["runs"][run]["max_abs_torque"] for row in rows]).max(axis=0).tolist(),
            "median_step_time_s": float(np.median([row["runs"][run]["step_time_s"]["median"] for row in rows])),
            "max_step_time_s": float(max(row["runs"][run]["step_time_s"]["max"] for row in rows)),
        }
    return {"samples": samples, "seed": MC_SEED, "plant": plant, "runs": list(MC_RUNS), "summary": summary,
            "rows": rows}


# the tube MPC's LQR ancillary law is the Laguerre design's limit: dashed, so that PD + MPC shows beneath it
_STYLES = {"tube_mpc": {"ls": "--"}}


def _figures(results, put):
    s1 = results.get("s1", {})
    runs = [r for r in ("pid", "pd_mpc", "nmpc", "tube_mpc") if r in s1]
    if len(runs) >= 2:
        r0 = s1[runs[0]]
        put(figures.three_panel(r0.t, {r: (s1[r].t, s1[r].error[:, 0:3]) for r in runs}, figures.CART_LABELS,
                                ["e_x (m)", "e_y (m)", "e_theta (rad)"], "Scenario 1: errors of the four controllers",
                                _STYLES),
            "fig_s1_errors.png")
        put(figures.three_panel(r0.t, {r: (s1[r].t, s1[r].tau) for r in runs}, figures.JOINT_LABELS,
                                ["tau (N m)"] * 3, "Scenario 1: joint torques of the four controllers", _STYLES),
            "fig_s1_torques.png")


def run(out_dir, *, plant=None, force=False, t_final=None, animate=False, mc_samples: int = MC_SAMPLES) -> dict:
    """Run the comparison and write its results folder (metrics.json, figures, Scenario 1's logs in
    timeseries.npz); returns the metrics. ``mc_samples``: the S2 Monte-Carlo's size."""
    del animate  # no replay: the scenarios' own folders have them
    scenarios = {name: load_scenario(name) for name in COMPARISON_RUNS}
    # a robot from a file has one plant, its MultibodyPlant, whatever ``plant`` says
    plants = {name: (plant if sc.base.is_thesis_arm else None) for name, sc in scenarios.items()}
    for name, sc in scenarios.items():  # every configuration checked before anything runs
        sc.validate(plant=plants[name], t_final=t_final)
        sc.runs(COMPARISON_RUNS[name])
        for run, estimator in DERIVED_RUNS.get(name, {}).values():
            cfg = sc.run_config(run, plant=plant, t_final=t_final, noise_variance=(sc.noise_levels or [None])[0])
            cfg.estimator.kind = estimator
            cfg.validate()
    with atomic_output_dir(out_dir, force=force) as tmp:
        names, blocks, every = [], {}, {}

        def put(fig, fname):
            figures.save(fig, tmp / fname)
            names.append(fname)

        results = {}
        for name, sc in scenarios.items():
            levels = sc.noise_levels or [None]
            for var in levels:
                key = name if var is None else f"{name}@{var:g}"
                block, res = {}, {}
                runs = {run: (run, "none") for run in COMPARISON_RUNS[name]}
                runs.update(DERIVED_RUNS.get(name, {}))
                for label, (run, estimator) in runs.items():
                    cfg = sc.run_config(run, plant=plants[name], t_final=t_final, noise_variance=var)
                    cfg.estimator.kind = estimator
                    res[label] = simulate(cfg)
                    block[label] = compare_metrics(cfg, res[label])
                blocks[key] = block
                results[key] = res
                every.update({f"{key}/{r}": v for r, v in res.items()})
        _figures(results, put)
        mc = montecarlo(mc_samples, plant="analytic", t_final=t_final)
        metrics = {"scenario": NAME, "plant": plant or "multibody", "scenarios": blocks, "montecarlo": mc,
                   "t_final": float(next(iter(next(iter(results.values())).values())).t[-1]),
                   "figures": names,
                   "note": "real_time_factor = simulated time / wall time of the whole run; control_load = "
                           "compute time of one control step / sample period"}
        write_json(tmp / "metrics.json", _finite(metrics))
        # Scenario 1's logs only (the figures' data): every run's would be tens of MB
        write_timeseries(tmp / "timeseries.npz", {k: v for k, v in every.items() if k.startswith("s1/")})
    return metrics


def _finite(obj):
    """``obj`` with non-finite floats as None (metrics.json is strict JSON)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


