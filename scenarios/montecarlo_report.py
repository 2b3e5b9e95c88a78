"""Analysis of a Monte-Carlo sweep: Table 5-3, Figures 5-11 and 5-12, a REPORT.md section, the CSV.

The report reads the store read-only (``sweep_store.read_store``: checked whole, one snapshot)
and takes no lock, so it can run on a live sweep: it then covers the rows stored so far and
says the sweep is incomplete. A damaged store is refused with the file and row named, and
nothing is written. ``analysis.json`` holds no NaN or Infinity: what is undefined (a
correlation of a constant error, say) is written as null. A sweep with ``--h-range`` (or a
``--model-h`` other than 0) says so, and with an h range also shows each run's max error against
the sample's h_CM (``fig_h_cm_errors.png``) and their correlations (analysis.json "h_cm").

A thesis sweep with ``--runs`` beyond PID and PD + MPC adds every run's worst case and median per axis
(the thesis's Table 5-3 stays PID's and PD + MPC's); its figures have a row or a panel per run.

A robot sweep (``--robot-scenario``) gets the same figures and analyses over its own runs, factors
(one per link with mass) and error axes (its task axes or joints, ``sweep_store.layout``); its
table is the worst case per axis and run (with PD + MPC's reduction against PID when both ran),
since the thesis's Table 5-3 numbers are the thesis arm's. A spatial robot's h figure plots |h|,
the norm of the angular momentum drawn.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ffsms_drake.analysis.sensitivity import partial_correlation, pearson, standardized_regression
from ffsms_drake.common.io import write_text_atomic
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.sweep_store import DB_NAME, THESIS_AXES, layout, read_store
from ffsms_drake.scenarios.thesis import thesis_numbers

AXES = THESIS_AXES
_THESIS = layout({})  # the thesis arm's: what a caller without a sweep's meta gets


def _finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN or Infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _last_line(text) -> str:
    lines = (text or "").strip().splitlines()
    return lines[-1] if lines else "(no message)"


def _ok(rows):
    return [r for r in rows if r["status"] == "ok"]


def _unit(ax) -> str:
    """The unit of an error axis: rad for the angles and revolute joints, m for positions."""
    return "m" if ax in ("x", "y", "x_E", "y_E", "z_E") else "rad"


def table_5_3(rows, lay=_THESIS) -> dict:
    """Largest max-abs error per run and axis over the samples, and the sample that produced it."""
    ok = _ok(rows)
    out = {}
    for run in lay.runs:
        E = np.array([r["metrics"][run]["max_abs_error"] for r in ok])
        out[run] = []
        for k, ax in enumerate(lay.axes):
            i = int(np.argmax(E[:, k]))
            out[run].append({"axis": ax, "max_error": float(E[i, k]), "sample": ok[i]["id"],
                             "params": ok[i]["params"]})
    return out


def sensitivities(rows, lay=_THESIS) -> dict:
    """{run: {axis: {measure: [one per factor]}}} of the sampled factors against each max error."""
    ok = _ok(rows)
    X = np.array([r["factors"] for r in ok])
    out = {}
    for run in lay.runs:
        E = np.array([r["metrics"][run]["max_abs_error"] for r in ok])
        out[run] = {ax: {"pearson": pearson(X, E[:, k]).tolist(),
                         "partial": partial_correlation(X, E[:, k]).tolist(),
                         "src": standardized_regression(X, E[:, k]).tolist()}
                    for k, ax in enumerate(lay.axes)}
    return out


def sobol_indices(rows, meta) -> dict:
    """First-order and total Sobol indices (SALib) of each factor for each run and axis."""
    from SALib.analyze import sobol as sobol_analyze

    from ffsms_drake.analysis.sampling import sobol_problem
    from ffsms_drake.scenarios.sweep_sampling import robot_problem

    lay = layout(meta)
    problem = robot_problem(lay.factor_names) if lay.robot else sobol_problem()
    by_id = {r["id"]: r for r in rows}
    if any(by_id.get(i, {}).get("status") != "ok" for i in range(meta["samples"])):
        raise ValueError("Sobol indices need every sample of the Saltelli design to have succeeded")
    out = {}
    for run in lay.runs:
        E = np.array([by_id[i]["metrics"][run]["max_abs_error"] for i in range(meta["samples"])])
        out[run] = {}
        for k, ax in enumerate(lay.axes):
            S = sobol_analyze.analyze(problem, E[:, k], calc_second_order=True, seed=int(meta["seed"]))
            out[run][ax] = {key: np.asarray(S[key]).tolist() for key in ("S1", "S1_conf", "ST", "ST_conf")}
    return out


def _letter(i: int) -> str:
    return chr(ord("a") + i) if i < 26 else str(i + 1)


def _grid(plt, n, **kw):
    """A row of ``n`` panels (at most 3 per row) and the list of its axes."""
    ncols = min(3, n)
    nrows = -(-n // ncols)
    fig, grid = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 4.2 * nrows), squeeze=False, **kw)
    axes = list(grid.flat)
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def _fig_sobol(sob, run, lay=_THESIS):
    import matplotlib.pyplot as plt

    fig, axes = _grid(plt, len(lay.axes))
    y = np.arange(len(lay.factor_names))
    for k, ax in enumerate(lay.axes):
        s = sob[run][ax]
        axes[k].barh(y - 0.2, s["S1"], 0.4, xerr=s["S1_conf"], label="first order S1")
        axes[k].barh(y + 0.2, s["ST"], 0.4, xerr=s["ST_conf"], label="total ST")
        axes[k].set_yticks(y)
        axes[k].set_yticklabels(lay.factor_names)
        axes[k].set_title(f"({_letter(k)}) max |e_{ax}|", fontsize=9, loc="left")
        axes[k].grid(alpha=0.3, axis="x")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Sobol indices of the errors, {run} (SALib, Saltelli design)")
    fig.tight_layout()
    return fig


def _fig_5_11(rows, lay=_THESIS):
    import matplotlib.pyplot as plt

    ok = _ok(rows)
    ids = [r["id"] for r in ok]
    n_ax = len(lay.axes)
    fig, axes = plt.subplots(len(lay.runs), n_ax, figsize=(4 * n_ax, 3.25 * len(lay.runs)), sharex=True,
                             squeeze=False)
    for a, run in enumerate(lay.runs):
        E = np.array([r["metrics"][run]["max_abs_error"] for r in ok])
        for k, ax in enumerate(lay.axes):
            axx = axes[a, k]
            axx.plot(ids, E[:, k], ".", ms=4)
            axx.set_title(f"({_letter(n_ax * a + k)}) {run}: max |e_{ax}|", fontsize=9, loc="left")
            axx.set_ylabel(_unit(ax))
            axx.grid(alpha=0.3)
    for axx in axes[-1]:
        axx.set_xlabel("sample")
    fig.suptitle(f"Figure 5-11: errors of all {len(ok)} samples")
    fig.tight_layout()
    return fig


def _fig_5_12(sens, run, lay=_THESIS):
    import matplotlib.pyplot as plt

    fig, axes = _grid(plt, len(lay.axes), sharey=True)
    order = np.argsort(np.abs(sens[run][lay.axes[0]]["src"]))
    y = np.arange(len(lay.factor_names))
    for k, ax in enumerate(lay.axes):
        s = sens[run][ax]
        axx = axes[k]
        for j, (meas, lab) in enumerate((("pearson", "correlation"), ("partial", "partial correlation"),
                                         ("src", "standardized regression"))):
            axx.barh(y + (j - 1) * 0.27, np.asarray(s[meas])[order], height=0.26, label=lab)
        axx.set_yticks(y)
        axx.set_yticklabels([lay.factor_names[i] for i in order])
        axx.axvline(0, color="k", lw=0.8)
        axx.set_title(f"({_letter(k)}) max |e_{ax}|", fontsize=9, loc="left")
        axx.set_xlim(-1.05, 1.05)
        axx.grid(alpha=0.3, axis="x")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Figure 5-12: parameter influence on the errors, {run}")
    fig.tight_layout()
    return fig


def _h_values(rows) -> np.ndarray:
    """The plant's h_CM of each ok row (kg m^2/s), as stored in its params: the thesis's h_cm, a
    planar robot's h_z, a spatial robot's |h| (the norm of the angular part of its momentum)."""
    def h(p):
        if "h_cm" in p:
            return p["h_cm"]
        m = p["momentum"]
        return m[0] if len(m) == 1 else float(np.linalg.norm(m[:3]))
    return np.array([h(r["params"]) for r in _ok(rows)], float)


def h_correlations(rows, lay=_THESIS) -> dict:
    """{run: [Pearson correlation of h_CM with max |e| per axis]} (NaN where undefined)."""
    h = _h_values(rows)
    out = {}
    for run in lay.runs:
        E = np.array([r["metrics"][run]["max_abs_error"] for r in _ok(rows)])
        out[run] = [float(pearson(h[:, None], E[:, k])[0]) if len(h) > 2 else math.nan for k in range(len(lay.axes))]
    return out


def _fig_h_cm(rows, meta, lay=_THESIS):
    import matplotlib.pyplot as plt

    ok = _ok(rows)
    h = _h_values(rows)
    fig, axes = _grid(plt, len(lay.axes))
    for run, marker in zip(lay.runs, "os^Dvx" * 4):
        E = np.array([r["metrics"][run]["max_abs_error"] for r in ok])
        for k in range(len(lay.axes)):
            axes[k].plot(h, E[:, k], marker, ms=4, ls="none", alpha=0.7, label=run)
    spatial = bool(ok) and len(ok[0]["params"].get("momentum", [0])) > 1
    for k, ax in enumerate(lay.axes):
        axes[k].set_title(f"({_letter(k)}) max |e_{ax}|", fontsize=9, loc="left")
        axes[k].set_xlabel("plant |h_CM| (kg m^2/s)" if spatial else "plant h_CM (kg m^2/s)")
        axes[k].set_ylabel(_unit(ax))
        axes[k].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    assumed = ("their scenario's momentum" if meta.get("model_h") is None
               else f"h = {meta['model_h']:g} kg m^2/s")
    fig.suptitle(f"Max errors against the plant's angular momentum (the controllers assume {assumed})")
    fig.tight_layout()
    return fig


def _h_lines(meta) -> list:
    """The report's sentence on the angular momentum, or none for a sweep at h_CM = 0 throughout."""
    h_range, model_h = meta.get("h_range"), meta.get("model_h")
    robot = meta.get("scenario") is not None
    p_range = meta.get("p_range")
    linear = ("" if p_range is None else f"; its linear momentum, each component uniform in [{p_range[0]:g}, "
              f"{p_range[1]:g}] kg m/s (a generator of its own)")
    if h_range is None and p_range is None and (model_h is None or (not robot and model_h == 0.0)):
        return []
    spatial = meta.get("mode") == "spatial"
    plant = ("the plant's angular momentum about its CM is the scenario's" if h_range is None and robot else
             "the plant's angular momentum about its CM is 0" if h_range is None else
             f"the plant's angular momentum about its CM, h_CM, of each sample is uniform in "
             f"[{h_range[0]:g}, {h_range[1]:g}] kg m^2/s{' per world axis' if spatial else ''} (its own "
             "generator, so the factors are those of the sweep without it)")
    if model_h is None:
        model = "every controller's model assumes its scenario's momentum"
    elif model_h == 0.0:
        model = "every controller's model assumes h = 0 (it ignores the momentum)"
    else:
        model = f"every controller's model assumes h = {model_h:g} kg m^2/s"
    return [f"Beyond Section 5.3.1: {plant}{linear}; {model}.", ""]


def _thesis_table(tab, meta) -> list:
    """Table 5-3: the thesis's worst cases next to ours, and the parameters at the PID maxima."""
    lines = ["| Table 5-3 | thesis x (m) | ours x (m) | thesis y (m) | ours y (m) | thesis theta (unit not given) "
             "| ours theta (rad) | ours theta (deg) |",
             "|---|---|---|---|---|---|---|---|"]
    for run, lab in (("pid", "max PID"), ("pd_mpc", "max PD + MPC")):
        th = thesis_numbers().montecarlo.max_error[run]
        cells = []
        for k in range(3):
            cells += [f"{th[k]:.4g}", f"{tab[run][k]['max_error']:.4g}"]
        cells.append(f"{np.degrees(tab[run][2]['max_error']):.4g}")
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    for key, unit in (("m", "kg"), ("r", "m"), ("l", "m")):
        cells = []
        for k, ax in enumerate(AXES):
            ours = tab["pid"][k]["params"][key]
            cells += [str(thesis_numbers().montecarlo.params_at_max[ax][key]), "[" + ", ".join(f"{v:.4g}" for v in ours) + "]"]
        lines.append(f"| {key} at the PID maximum ({unit}) | " + " | ".join(cells) + " | |")
    if meta.get("h_range") is not None:
        cells = [f"- | {tab['pid'][k]['params']['h_cm']:.4g}" for k in range(3)]  # the thesis has none
        lines.append("| h_CM at the PID maximum (kg m^2/s) | " + " | ".join(cells) + " | |")
    red = [100 * (1 - tab["pd_mpc"][k]["max_error"] / tab["pid"][k]["max_error"]) if tab["pid"][k]["max_error"]
           else math.nan for k in range(3)]
    thred = [100 * (1 - a / b) for a, b in zip(thesis_numbers().montecarlo.max_error["pd_mpc"],
                                                thesis_numbers().montecarlo.max_error["pid"])]
    return lines + ["", f"Worst-case reduction PD + MPC vs PID: thesis {', '.join(f'{x:.0f} %' for x in thred)}; "
                    f"ours {', '.join(f'{x:.0f} %' for x in red)}. The thesis's theta column matches ours "
                    "read in degrees (its unit is not printed); the parameter sets at the maxima are those "
                    "of other random samples, so they are not expected to coincide.", ""]


def _robot_table(tab, lay) -> list:
    """The worst max |e| per axis and run (the sample in brackets), and PD + MPC's reduction vs PID."""
    red = {"pid", "pd_mpc"} <= set(lay.runs)
    lines = ["| axis | " + " | ".join(f"worst {r}" for r in lay.runs) + (" | PD + MPC vs PID (%)" if red else "") + " |",
             "|---" * (1 + len(lay.runs) + red) + "|"]
    for k, ax in enumerate(lay.axes):
        cells = [f"{tab[r][k]['max_error']:.4e} (sample {tab[r][k]['sample']})" for r in lay.runs]
        if red:
            p = tab["pid"][k]["max_error"]
            cells.append(f"{100 * (1 - tab['pd_mpc'][k]['max_error'] / p):.1f}" if p else "n/a")
        lines.append(f"| {ax} ({_unit(ax)}) | " + " | ".join(cells) + " |")
    return lines + [""]


def _runs_table(rows, tab, lay) -> list:
    """Every run's worst case (its sample) and median of max |e| per axis: the thesis sweep's table for
    runs beyond PID and PD + MPC (``--runs``), whose numbers the thesis has none of."""
    ok = _ok(rows)
    lines = ["Every run of the sweep: the worst case of max |e| over the samples (its sample) and the median:", "",
             "| run | " + " | ".join(f"worst {ax} ({_unit(ax)})" for ax in lay.axes) + " | "
             + " | ".join(f"median {ax}" for ax in lay.axes) + " |", "|---" * (1 + 2 * len(lay.axes)) + "|"]
    for run in lay.runs:
        med = np.median(np.array([r["metrics"][run]["max_abs_error"] for r in ok]), axis=0)
        lines.append(f"| {run} | " + " | ".join(f"{c['max_error']:.3e} ({c['sample']})" for c in tab[run]) + " | "
                     + " | ".join(f"{v:.3e}" for v in med) + " |")
    return lines + [""]


def _sobol_lines(rows, meta, lay, out, analysis, jobs) -> list:
    try:
        with np.errstate(divide="ignore", invalid="ignore"):
            sob = sobol_indices(rows, meta)
    except ImportError:
        return ["_Sobol indices not computed: SALib is missing (pip install 'ffsms-drake[mc]')_", ""]
    except ValueError as e:
        return [f"_Sobol indices not computed: {e}_", ""]
    analysis["sobol"] = sob
    lines = ["Variance-based sensitivity (Sobol, beyond the thesis), total index ST of the three "
             "most influential factors per error:", ""]
    for run in lay.runs:
        jobs.append((len(lay.axes), lambda run=run: _fig_sobol(sob, run, lay), out / f"fig_sobol_{run}.png"))
        for ax in lay.axes:
            st = np.asarray(sob[run][ax]["ST"])
            top = np.argsort(st)[::-1][:3]
            lines.append(f"- {run}, {ax}: " + ", ".join(f"{lay.factor_names[i]} {st[i]:.2f}" for i in top))
        lines += ["", f"![Sobol indices, {run}](fig_sobol_{run}.png)", ""]
    return lines


def _title(meta, lay) -> list:
    if not lay.robot:
        return ["## Monte-Carlo over parametric uncertainty (Section 5.3.1)", ""], (
            f"{meta.get('plant')} plant, horizon {meta.get('t_final') or 6.0} s")
    name = Path(meta["scenario"]).stem
    plant = "MultibodyPlant" if meta.get("plant", "multibody") == "multibody" else "reduced-dynamics (analytic)"
    return [f"## Monte-Carlo over parametric uncertainty on {name} (Section 5.3.1, Eq. (5-15) per link)", "",
            f"Robot scenario {meta['scenario']}; runs {', '.join(lay.runs)}; factors (base first: "
            "[0.80, 1.05], the other links [0.95, 1.05], each link's rotational inertia with its mass; the "
            f"file's lengths and centre-of-mass offsets are not perturbed): {', '.join(lay.factor_names)}.",
            ""], f"{plant} plant, horizon " + (f"{meta['t_final']:g} s" if meta.get("t_final") else "the scenario's t_final")


def write_report(out_dir) -> Path:
    """Analyse ``out_dir/montecarlo.sqlite``: figures, table, CSV, analysis.json, REPORT.md section."""
    out = Path(out_dir)
    db = out / DB_NAME
    if not db.exists():
        raise FileNotFoundError(f"{db} does not exist; run 'ffsms-drake montecarlo --out {out}' first")
    meta, rows = read_store(db)  # read-only, checked whole, one snapshot; raises StoreError if damaged
    if not meta:
        raise FileNotFoundError(f"{db} holds no sweep yet (a sweep killed as it started); run "
                                f"'ffsms-drake montecarlo --out {out} --resume' with the sweep's options")
    lay = layout(meta)
    ok = _ok(rows)
    export_csv(out, rows=rows, meta=meta)
    complete = len(rows) == meta["samples"]
    analysis = {"meta": meta, "samples": len(rows), "total": meta["samples"], "complete": complete,
                "ok": len(ok), "failed": len(rows) - len(ok),
                "failures": [{"id": r["id"], "error": r["error"]} for r in rows if r["status"] != "ok"]}
    lines, where = _title(meta, lay)
    jobs = []  # the figures (panels, draw, path), drawn together at the end (_save_all)
    lines += [f"{len(rows)} samples (seed {meta.get('seed')}, {meta.get('perturb')} perturbed per Eq. (5-15), "
              f"{where}): {len(ok)} ok, {len(rows) - len(ok)} failed. Error measure: the largest |error| of "
              "each run.", ""]
    lines += _h_lines(meta)
    if not complete:
        lines += [f"_Incomplete: {len(rows)} of the sweep's {meta['samples']} samples are stored (the sweep "
                  "was interrupted or is still running; `ffsms-drake montecarlo ... --resume` with its "
                  "options completes it)._", ""]
    if len(ok) >= len(lay.factor_names) + 2:
        tab = table_5_3(rows, lay)
        with np.errstate(divide="ignore", invalid="ignore"):  # a constant error: its correlations are NaN -> null
            sens = sensitivities(rows, lay)
        analysis["table_5_3" if not lay.robot else "worst_case"], analysis["sensitivity"] = tab, sens
        jobs.append((len(lay.runs) * len(lay.axes), lambda: _fig_5_11(rows, lay), out / "fig_5_11_errors.png"))
        for run in lay.runs:
            jobs.append((len(lay.axes), lambda run=run: _fig_5_12(sens, run, lay),
                         out / f"fig_5_12_sensitivity_{run}.png"))
        thesis_runs = not lay.robot and set(_THESIS.runs) <= set(lay.runs)  # Table 5-3 is PID's and PD + MPC's
        lines += _robot_table(tab, lay) if lay.robot else _thesis_table(tab, meta) if thesis_runs else []
        if not lay.robot and set(lay.runs) != set(_THESIS.runs):
            lines += _runs_table(rows, tab, lay)
        if (thesis_runs and meta.get("perturb", "plant") == "plant" and meta.get("h_range") is None
                and meta.get("method") != "sobol" and meta.get("t_final") in (None, 6.0)):
            from ffsms_drake.scenarios.montecarlo_status import table_5_3_status

            lines += table_5_3_status(rows)  # the statuses of the thesis's numbers (issue #30)
        lines += ["![Figure 5-11](fig_5_11_errors.png)", ""]
        lines += [x for run in lay.runs for x in (f"![Figure 5-12, {'PD + MPC' if run == 'pd_mpc' else run.upper()}]"
                                                   f"(fig_5_12_sensitivity_{run}.png)", "")]
        if meta.get("method") == "sobol":
            lines += _sobol_lines(rows, meta, lay, out, analysis, jobs)
    else:
        lines += [f"_too few successful samples ({len(ok)}) for the table and the sensitivity analysis_", ""]
    if meta.get("h_range") is not None and ok:
        with np.errstate(divide="ignore", invalid="ignore"):
            corr = h_correlations(rows, lay)
        analysis["h_cm"] = {"range": meta["h_range"], "model_h": meta["model_h"], "pearson_max_error": corr}
        jobs.append((len(lay.axes), lambda: _fig_h_cm(rows, meta, lay), out / "fig_h_cm_errors.png"))
        lines += [f"Correlation of the plant's h_CM with the max errors ({', '.join(lay.axes)}): "
                  + "; ".join(f"{run} " + ", ".join("n/a" if not math.isfinite(c) else f"{c:.2f}" for c in corr[run])
                              for run in lay.runs) + ".", "",
                  "![Max errors against h_CM](fig_h_cm_errors.png)", ""]
    if analysis["failures"]:
        lines += ["Failed samples:", ""] + [f"- {f['id']}: {_last_line(f['error'])}" for f in analysis["failures"]] + [""]
    _save_all(jobs)
    write_text_atomic(out / "analysis.json", json.dumps(_finite(analysis), indent=2, allow_nan=False) + "\n")
    return write_text_atomic(out / "REPORT.md", "\n".join(lines) + "\n")


def _save_all(jobs) -> None:
    """Draw and save the report's figures, ``jobs`` [(weight, draw, path)] (``draw()`` returns the
    Figure, ``weight`` its number of panels). Each figure costs a few tenths of a second of
    matplotlib's layout and none depends on another, so where this process can fork safely (POSIX,
    no other thread running) a child draws about half of them (the panels balanced) while this
    process draws the rest; the figures are the same. A share the child did not finish is drawn here
    again, so its error surfaces in this process."""
    import os
    import sys
    import threading

    def draw(share):
        for _, make, path in share:
            figures.save(make(), path)

    if len(jobs) < 2 or not hasattr(os, "fork") or threading.active_count() > 1:
        draw(jobs)
        return
    mine, theirs, load = [], [], [0, 0]
    for job in sorted(jobs, key=lambda j: -j[0]):  # the heaviest first, each to the lighter share
        side = 0 if load[0] <= load[1] else 1
        (mine, theirs)[side].append(job)
        load[side] += job[0]
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: its share, then out without the parent's clean-up (atexit, buffers)
        code = 1
        try:
            draw(theirs)
            code = 0
        finally:
            os._exit(code)
    try:
        draw(mine)
    finally:
        _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        draw(theirs)


def export_csv(out_dir, path=None, rows=None, meta=None) -> Path:
    """Write the sample table as CSV (one row per sample, factors and per-run metrics flattened, and
    the plant's h_cm after the factors if the sweep has --h-range: a robot's momentum, one column per
    component); ``rows`` and ``meta`` as read by the caller (default: read now), so a report and its
    CSV show one snapshot. Error columns are named after the axes, torque columns after the joints
    (the thesis's after its axes, as they always were)."""
    import csv
    import io

    out = Path(out_dir)
    if rows is None:
        meta, rows = read_store(out / DB_NAME)
    lay = layout(meta or {})
    if meta is None:
        with_h = any(isinstance(r["params"], dict) and "h_cm" in r["params"] for r in rows)
    else:
        with_h = meta.get("h_range") is not None
    n_h = 1
    if with_h and lay.robot:
        n_h = max((len(r["params"]["momentum"]) for r in rows if r["params"]), default=1)
    path = Path(path) if path else out / "samples.csv"
    keys = ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque")
    header = ["id", "seed", "status", "error", "wall_time_s"] + [f"factor_{n}" for n in lay.factor_names]
    if with_h:
        header += ["h_cm"] if n_h == 1 else [f"momentum_{k}" for k in ("h_x", "h_y", "h_z", "P_x", "P_y", "P_z")]
    header += [f"{run}_{k}_{ax}" for run in lay.runs for k in keys
               for ax in (lay.joints if k == "max_abs_torque" else lay.axes)]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in rows:
        line = [r["id"], r["seed"], r["status"], (r["error"] or "").replace("\n", " "), r["wall_time_s"]]
        line += r["factors"] or [""] * len(lay.factor_names)
        if with_h:
            p = r["params"] or {}
            line += ([p.get("h_cm", "")] if not lay.robot else list(p.get("momentum", [""] * n_h)))
        for run in lay.runs:
            for k in keys:
                n = len(lay.joints if k == "max_abs_torque" else lay.axes)
                line += (r["metrics"][run][k] if r["metrics"] else [""] * n)
        w.writerow(line)
    return write_text_atomic(path, buf.getvalue())
