"""The robust comparison (issue #32, item 5): every controller on S2's Monte-Carlo and on S3.

    ffsms-drake robust-comparison --out DIR [--samples 200] [--workers N] [--force] [--t-final T]

Two parts, each stored so that a rerun continues where the last one stopped:

- **S2's Monte-Carlo** (Section 5.3.2): the thesis sweep (``scenarios.montecarlo``) with the
  controller's model perturbed by the Eq. (5-15) factors, the plant nominal, S1's path without its
  disturbance, the analytic plant, seed 0: the very samples of ``run all``'s Monte-Carlo, with
  ``RUNS`` (S1's entries of S2's controllers) on each. Its store is ``DIR/sweep/montecarlo.sqlite``;
  a rerun resumes it (``--force`` starts over); ``ffsms-drake montecarlo-report DIR/sweep`` draws
  the sweep's own figures.
- **S3** (Section 5.4), one run each of ``S3_RUNS`` on S3's MultibodyPlant, stored in
  ``DIR/s3/metrics.json`` (kept by a rerun unless ``--force``).

Per controller: the worst case and the median over the samples of max |e| per axis, the torque
peaks and total variation (``analysis.metrics``), the compute time per controller step (the NMPCs'
recorded solve times; for the others one step replayed on S3's logged inputs, ``diagrams.step_timing``)
and how often a stated error bound is violated: ``BOUND``, the thesis's S2 output constraint
(Eq. (5-16): 5e-6 m, 5e-6 m, 5e-6 deg), counted on each sample's max |e| over the whole run (the
thesis asks it from 4.5 s on: ours is the stricter count), and the tube MPC's own stated bound
e_max on its own run. The issue's two checks (multi-stage NMPC against the nominal NMPC, min-max
MPC against PD + Laguerre MPC, worst case per axis) are in ``checks``. ``DIR/metrics.json`` holds
it all, ``DIR/REPORT.md`` its section of the main report (``report_robust``), with the box plots
and the worst-case bars.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ffsms_drake.common.io import atomic_output_dir, write_text_atomic
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.output import write_json

NAME = "robust_comparison"
#: The sweep's runs: S1's controllers (the thesis sweep's scenario), S2's entries (scenarios/s1.yaml).
RUNS = ("pid", "pd_mpc", "pd_dmpc_256", "tube_mpc_eq_5_15", "nmpc", "multistage_nmpc", "minmax_mpc", "pd_hinf",
        "pd_adaptive")
#: Each compared controller's run on S3 (its own uncertainty: the object 10 % off, scenarios/s3.yaml).
S3_RUNS = {"pid": "pid", "pd_mpc": "pd_mpc", "pd_dmpc_256": "pd_dmpc_256", "tube_mpc_eq_5_15": "tube_mpc",
           "nmpc": "nmpc", "multistage_nmpc": "multistage_nmpc", "minmax_mpc": "minmax_mpc", "pd_hinf": "pd_hinf",
           "pd_adaptive": "pd_adaptive"}
LABELS = {"pid": "PID", "pd_mpc": "PD + Laguerre MPC (the thesis's)", "pd_dmpc_256": "PD + discrete Laguerre MPC, 1/256 s",
          "tube_mpc_eq_5_15": "PD + tube MPC", "nmpc": "nominal NMPC (RTI)",
          "multistage_nmpc": "multi-stage NMPC (5 scenarios, IPOPT)", "minmax_mpc": "PD + min-max MPC, 1/256 s",
          "pd_hinf": "PD + H-infinity", "pd_adaptive": "PD, adaptive"}
#: The figures' axis labels.
SHORT = {"pid": "PID", "pd_mpc": "PD + MPC\n(Laguerre)", "pd_dmpc_256": "PD + DMPC\n1/256 s", "tube_mpc_eq_5_15": "tube MPC",
         "nmpc": "NMPC", "multistage_nmpc": "multi-stage\nNMPC", "minmax_mpc": "min-max\nMPC", "pd_hinf": "H-infinity",
         "pd_adaptive": "adaptive"}
#: The issue's checks: (run, reference): the run's worst case at or below the reference's, per axis.
CHECKS = (("multistage_nmpc", "nmpc"), ("minmax_mpc", "pd_mpc"), ("minmax_mpc", "pd_dmpc_256"))
#: The stated error bound counted: the thesis's S2 output constraint (Eq. (5-16)), SI (m, m, rad).
BOUND = (5.0e-6, 5.0e-6, math.radians(5.0e-6))
SAMPLES = 200
SEED = 0
AXES = ("x", "y", "theta")
S3_AXES = ("q1", "q2", "q3")


def sweep_options(samples=SAMPLES, t_final=None) -> dict:
    """The options of the comparison's sweep (``montecarlo.sweep``'s keywords): S2's Monte-Carlo."""
    return {"samples": samples, "seed": SEED, "perturb": "model", "plant": "analytic", "t_final": t_final,
            "runs": list(RUNS)}


def run(out_dir, *, samples=SAMPLES, workers=None, force=False, t_final=None, progress_stream=None) -> dict:
    """Run (or continue) both parts into ``out_dir`` and write its metrics, figures and REPORT.md;
    returns the metrics. The sweep resumes its store; S3's runs are kept once done (``force``: both anew)."""
    from ffsms_drake.scenarios.montecarlo import DB_NAME, sweep

    out = Path(out_dir)
    folder = out / "sweep"
    resume = (folder / DB_NAME).exists() and not force
    s = sweep(folder, workers=workers, resume=resume, force=force and folder.exists(),
              progress_stream=progress_stream, **sweep_options(samples, t_final))
    s3 = s3_runs(out / "s3", force=force, t_final=t_final)
    return write_results(out, sweep_summary=s, s3=s3)


def s3_runs(folder, *, force=False, t_final=None) -> dict:
    """S3, one run of each controller (``S3_RUNS``): its metrics and per-step compute times, stored in
    ``folder/metrics.json``; a stored one of the same horizon is read back instead (unless ``force``)."""
    path = Path(folder) / "metrics.json"
    if path.is_file() and not force:
        stored = json.loads(path.read_text())
        if stored.get("t_final") == t_final:
            return stored
    from ffsms_drake.diagrams.closed_loop import simulate
    from ffsms_drake.diagrams.controller_config import NMPC_KINDS
    from ffsms_drake.diagrams.step_timing import controller_step_times, step_time_summary
    from ffsms_drake.scenarios.output import metrics_of
    from ffsms_drake.scenarios.scenario import load_scenario

    sc = load_scenario("s3")
    sc.validate(t_final=t_final)
    runs = {}
    for label, name in S3_RUNS.items():
        cfg = sc.run_config(name, t_final=t_final)
        r = simulate(cfg)
        m = metrics_of({"run": r})["run"]
        m["step_time_s"] = step_time_summary(controller_step_times(r))
        m["step_time_source"] = "solve times" if cfg.controller.kind in NMPC_KINDS else "replayed"
        if "nmpc" in m:  # the solver's account; its solve times are the step times above
            m["nmpc"] = {k: m["nmpc"][k] for k in ("solves", "failures", "fallbacks")}
        if r.tube_e_max is not None:
            m["tube_e_max"] = [float(x) for x in r.tube_e_max]
        runs[label] = {k: m[k] for k in ("max_abs_error", "max_abs_torque", "torque_total_variation", "step_time_s",
                                          "step_time_source", "wall_time_s", "nmpc", "tube_e_max") if k in m}
    with atomic_output_dir(folder, force=True) as tmp:
        write_json(tmp / "metrics.json", {"scenario": "s3", "plant": sc.base.plant, "t_final": t_final, "runs": runs})
    return json.loads(path.read_text())


def _stats(values) -> dict:
    a = np.asarray(values, float)
    return {"worst": a.max(axis=0).tolist(), "median": np.median(a, axis=0).tolist()}


def summarize(rows, meta) -> dict:
    """The sweep's numbers per run (``rows``, ``meta`` as ``sweep_store.read_store`` gives them)."""
    ok = [r for r in rows if r["status"] == "ok"]
    out = {"samples": len(rows), "total": meta["samples"], "ok": len(ok), "failed": len(rows) - len(ok),
           "seed": meta["seed"], "perturb": meta["perturb"], "plant": meta["plant"], "t_final": meta["t_final"],
           "bound": list(BOUND), "runs": {}}
    if not ok:
        return out
    walls = [r["wall_time_s"] for r in ok if r["wall_time_s"] is not None]
    out["sample_wall_time_s"] = {"median": float(np.median(walls)), "total": float(np.sum(walls))} if walls else None
    for run in meta["runs"]:
        ms = [r["metrics"][run] for r in ok]
        E = np.array([m["max_abs_error"] for m in ms])
        worst_at = [ok[int(i)]["id"] for i in E.argmax(axis=0)]
        over = E > np.asarray(BOUND)
        s = {"max_abs_error": _stats(E), "worst_sample": worst_at,
             "max_abs_torque": _stats([m["max_abs_torque"] for m in ms]),
             "torque_total_variation": _stats([m["torque_total_variation"] for m in ms]),
             "bound_exceeded": {"any_axis": int(over.any(axis=1).sum()), "per_axis": over.sum(axis=0).tolist()}}
        if all("tube_e_max" in m for m in ms):  # the tube MPC's own stated bound, each sample's design
            own = np.array([m["tube_e_max"] for m in ms])
            s["own_bound_exceeded"] = int((E > own).any(axis=1).sum())
            s["own_bound"] = _stats(own)
        if all(m.get("qp") for m in ms):  # the QP MPCs' solver account over the samples
            s["qp"] = {k: int(sum(m["qp"][k] for m in ms)) for k in ("solves", "nonconverged", "fallbacks")}
        if all(m.get("nmpc") for m in ms):
            st = [m["nmpc"]["solve_time_s"] for m in ms if m["nmpc"].get("solve_time_s")]
            s["nmpc"] = {k: int(sum(m["nmpc"].get(k, 0) for m in ms)) for k in ("solves", "failures", "fallbacks")}
            if st:  # per sample its solves' median and p95, then the median over the samples
                s["solve_time_s"] = {"median": float(np.median([x["median"] for x in st])),
                                     "p95": float(np.median([x["p95"] for x in st]))}
        out["runs"][run] = s
    return out


def checks(summary, rows=()) -> list:
    """The issue's comparisons of worst cases per axis (``CHECKS``): ratio and verdict each; with the
    sweep's ``rows``, per axis the samples where the run's max |e| is at or below the reference's and
    the median over the samples of their ratio."""
    ok = [r for r in rows if r["status"] == "ok"]
    out = []
    for run, ref in CHECKS:
        if run in summary["runs"] and ref in summary["runs"]:
            a = np.asarray(summary["runs"][run]["max_abs_error"]["worst"])
            b = np.asarray(summary["runs"][ref]["max_abs_error"]["worst"])
            c = {"run": run, "reference": ref, "ratio": (a / b).tolist(), "holds": (a <= b).tolist()}
            if ok:
                A = np.array([r["metrics"][run]["max_abs_error"] for r in ok])
                B = np.array([r["metrics"][ref]["max_abs_error"] for r in ok])
                c.update(samples_at_or_below=(A <= B).sum(axis=0).tolist(), median_ratio=np.median(A / B, axis=0).tolist())
            out.append(c)
    return out


def write_results(out_dir, *, sweep_summary=None, s3=None) -> dict:
    """Read the sweep's store and S3's runs in ``out_dir``; write metrics.json, the figures and
    REPORT.md (the section of the main report). Returns the metrics."""
    from ffsms_drake.scenarios.montecarlo import DB_NAME, read_store
    from ffsms_drake.scenarios.report_robust import section_lines

    out = Path(out_dir)
    meta, rows = read_store(out / "sweep" / DB_NAME)
    if s3 is None and (out / "s3" / "metrics.json").is_file():
        s3 = json.loads((out / "s3" / "metrics.json").read_text())
    summary = summarize(rows, meta)
    metrics = {"scenario": NAME, "s2": summary, "checks": checks(summary, rows), "s3": s3, "labels": LABELS,
               "figures": []}
    if summary["ok"]:
        ok = [r for r in rows if r["status"] == "ok"]
        for name, fig in (("fig_max_errors_box.png", _fig_box(ok, meta["runs"])),
                          ("fig_worst_case.png", _fig_worst(summary, meta["runs"]))):
            figures.save(fig, out / name)
            metrics["figures"].append(name)
    if sweep_summary is not None:
        metrics["sweep_run"] = {k: sweep_summary[k] for k in ("ran", "wall_time_s") if k in sweep_summary}
    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    write_text_atomic(out / "REPORT.md", "\n".join(section_lines(metrics, folder="")) + "\n")
    return metrics


def _fig_box(ok, runs):
    """Box plots of each sample's max |e| per controller, one panel per axis (log scale)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(AXES), 1, figsize=(11, 3.2 * len(AXES)), sharex=True)
    for k, (ax, unit) in enumerate(zip(AXES, ("m", "m", "rad"))):
        data = [[r["metrics"][run]["max_abs_error"][k] for r in ok] for run in runs]
        axes[k].boxplot(data, whis=(0, 100))
        axes[k].axhline(BOUND[k], color="C3", lw=0.8, ls="--", label="Eq. (5-16) bound" if k == 0 else None)
        axes[k].set_yscale("log")
        axes[k].set_ylabel(f"max |e_{ax}| ({unit})")
        axes[k].grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    axes[-1].set_xticks(range(1, len(runs) + 1))
    axes[-1].set_xticklabels([SHORT.get(r, r) for r in runs], fontsize=8)
    fig.suptitle(f"S2's Monte-Carlo, {len(ok)} samples: max |e| per sample (whiskers: min and max)")
    fig.tight_layout()
    return fig


def _fig_worst(summary, runs):
    """The worst case over the samples of max |e| per controller, one group of bars per axis (log scale)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(AXES), figsize=(14, 4.2))
    y = np.arange(len(runs))
    for k, (ax, unit) in enumerate(zip(AXES, ("m", "m", "rad"))):
        w = [summary["runs"][run]["max_abs_error"]["worst"][k] for run in runs]
        axes[k].barh(y, w, color=[f"C{i % 10}" for i in range(len(runs))])
        axes[k].axvline(BOUND[k], color="C3", lw=0.8, ls="--")
        axes[k].set_xscale("log")
        axes[k].set_yticks(y)
        axes[k].set_yticklabels([LABELS.get(r, r) for r in runs] if k == 0 else [], fontsize=7)
        axes[k].invert_yaxis()
        axes[k].set_xlabel(f"worst max |e_{ax}| ({unit})")
        axes[k].grid(alpha=0.3, axis="x")
    fig.suptitle(f"S2's Monte-Carlo: worst case over {summary['ok']} samples (dashed: the Eq. (5-16) bound)")
    fig.tight_layout()
    return fig
