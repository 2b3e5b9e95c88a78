"""Monte-Carlo over the inertias of a robot from a URDF/SDFormat file (Section 5.3.1, Eq. (5-15)).

    ffsms-drake montecarlo --robot-scenario planar4_cartesian --samples 50 --out DIR

Every sample scales the simulated plant's links by uniform factors drawn as in Eq. (5-15): the
base's mass in [0.80, 1.05] x its file value, every other link with mass in [0.95, 1.05], each
rotational inertia with its link's mass (``robot.inertia_factors`` of the loop's configuration). The
controller keeps the file's nominal model, so each run meets a plant it was not designed on.
Every run (controller) of the scenario is simulated on every sample, as the scenario file
writes it (its trajectory, disturbance and noise included), to its ``t_final`` or a shorter one.

Sample ``i`` of seed ``s`` draws from its own ``numpy.random.default_rng([s, i])`` (the rule of
``ffsms_drake.analysis.sampling``), and each run is simulated alone in a fresh diagram, so a
result depends on neither the other samples nor the number of worker processes. A run that
fails (a ``DynamicSingularityError``, a ``FloatingPointError``, a non-finite error) is recorded
as failed with its one-line message; the sweep goes on.

The folder (written whole, or not at all, through ``common.io.atomic_output_dir``; an existing
one is replaced only with ``force``):

- ``samples.json``: every sample's factors and, per run, its status, max |e| and final |e| per
  axis and max |tau| per joint (no timings, so it is the same for any number of workers);
- ``summary.json``: per run the ok/failed counts, the worst (over the samples) max |e| per axis,
  its mean and the sample where it occurs; PD + MPC's reduction of the worst case against PID's
  per axis, when both runs are there; the sweep's wall time;
- ``fig_montecarlo.png``: per axis, each sample's max |e|, one marker series per run;
- ``REPORT.md``: the table of the worst cases and the reduction (as Table 5-3 compares them).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import signal
import sys
import time
from pathlib import Path

import numpy as np

#: Eq. (5-15): the base's mass factor, and every other massive link's.
BASE_BAND = (0.80, 1.05)
LINK_BAND = (0.95, 1.05)
SEED_MAX = 2**63 - 1
FILES = ("samples.json", "summary.json", "fig_montecarlo.png", "REPORT.md")


class RobotSweepError(ValueError):
    """An option of a robot sweep is invalid; the message names its command-line flag."""


# ---------------------------------------------------------------------------
# The factors
# ---------------------------------------------------------------------------


def robot_factors(body_names, seed: int, index: int) -> dict:
    """The plant's inertia factors of sample ``index`` of seed ``seed``: {link: factor}.

    Eq. (5-15) for a robot from a file: uniform factors, the first link of ``body_names`` (the
    base, as ``FreeFloatingModel.body_names`` lists it) in [0.80, 1.05], every other link in
    [0.95, 1.05]; a link's factor scales its mass and its rotational inertia together. Lengths
    and centre-of-mass offsets are NOT perturbed (the thesis also draws l_i and r_i): the
    file's geometry is fixed, only the inertias vary. The draws come from
    ``numpy.random.default_rng([seed, index])``, so they depend on (seed, index) only.
    """
    names = list(body_names)
    if not names:
        raise ValueError("body_names is empty: the robot has no link with mass")
    if len(set(names)) != len(names):
        raise ValueError(f"body_names has duplicates: {names}")
    if int(index) < 0:
        raise ValueError(f"index must be >= 0, got {index}")
    u = np.random.default_rng([int(seed), int(index)]).random(len(names))
    lo = np.array([BASE_BAND[0]] + [LINK_BAND[0]] * (len(names) - 1))
    hi = np.array([BASE_BAND[1]] + [LINK_BAND[1]] * (len(names) - 1))
    return {n: float(f) for n, f in zip(names, lo + (hi - lo) * u)}


# ---------------------------------------------------------------------------
# One run of one sample (in a worker process, or in this one with workers=1)
# ---------------------------------------------------------------------------


def _one_line(e: BaseException) -> str:
    lines = [s.strip() for s in str(e).splitlines() if s.strip()]
    return f"{type(e).__name__}: {lines[0]}" if lines else type(e).__name__


def _raise_after(t_fault, exc):
    """A simulator hook whose monitor raises ``exc`` once t > t_fault (testing aid)."""
    from pydrake.systems.framework import EventStatus

    def hook(sim):
        def monitor(ctx):
            if ctx.get_time() > t_fault:
                raise exc
            return EventStatus.Succeeded()
        sim.set_monitor(monitor)
    return hook


def _fault_hook(kind):
    if kind is None:
        return None
    from ffsms_drake.systems.controllers import DynamicSingularityError

    if kind == "singular":
        return _raise_after(0.05, DynamicSingularityError("dynamic singularity (fault injected)"))
    if kind == "fpe":
        return _raise_after(0.05, FloatingPointError("overflow encountered (fault injected)"))
    raise ValueError(f"unknown fault {kind!r}")


def _finite(values) -> list:
    values = np.asarray(values, float)
    if not np.all(np.isfinite(values)):
        raise FloatingPointError("non-finite result (NaN or inf) in the logged error or torque")
    return values.tolist()


def run_one(scenario, run: str, factors: dict, t_final=None, fault=None) -> dict:
    """Simulate run ``run`` of ``scenario`` on a plant scaled by ``factors``; never raises for a
    failed simulation: {status, error, max_abs_error, final_abs_error, max_abs_torque}."""
    from ffsms_drake.diagrams.closed_loop import simulate

    out = {"status": "failed", "error": None, "max_abs_error": None, "final_abs_error": None,
           "max_abs_torque": None}
    try:
        cfg = scenario.run_config(run, t_final=t_final)
        cfg.robot.inertia_factors = dict(factors)
        r = simulate(cfg, on_simulator=_fault_hook(fault))
        m = r.error.shape[1] // 2
        e = np.abs(r.error[:, :m])
        out.update(max_abs_error=_finite(e.max(axis=0)), final_abs_error=_finite(e[-1]),
                   max_abs_torque=_finite(np.abs(r.tau).max(axis=0)), status="ok")
    except (Exception, SystemExit) as e:  # SystemExit from inside Drake must not end the sweep; a
        # KeyboardInterrupt or the command line's SIGTERM (BaseExceptions) does
        out = {"status": "failed", "error": _one_line(e), "max_abs_error": None, "final_abs_error": None,
               "max_abs_torque": None}
    return out


_WORKER_SCENARIO = None


def _init_worker(path: str) -> None:
    global _WORKER_SCENARIO
    # a Ctrl-C reaches the terminal's whole process group: the main process stops the sweep
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from ffsms_drake.scenarios.robot import load_robot_scenario

    _WORKER_SCENARIO = load_robot_scenario(path)


def _pool_task(task) -> tuple:
    index, run, factors, t_final, fault = task
    return index, run, run_one(_WORKER_SCENARIO, run, factors, t_final, fault)


def _kill_workers(pool) -> None:
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass


def _run_tasks(path, scenario, tasks, workers, on_done) -> None:
    """Run ``tasks`` [(index, run, factors, t_final, fault)], calling ``on_done(index, run, row)``."""
    if workers == 1:  # in this process: the same code on the same inputs as a worker's
        for index, run, factors, t_final, fault in tasks:
            on_done(index, run, run_one(scenario, run, factors, t_final, fault))
        return
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_init_worker, initargs=(str(path),))
    futures = {pool.submit(_pool_task, t): t for t in tasks}
    broken = False
    try:
        for fut in cf.as_completed(futures):
            try:
                on_done(*fut.result())
            except cf.process.BrokenProcessPool as e:
                broken = True
                index, run = futures[fut][:2]
                on_done(index, run, {"status": "failed", "error": f"worker process died ({_one_line(e)})",
                                     "max_abs_error": None, "final_abs_error": None, "max_abs_torque": None})
    except BaseException:  # SIGINT/SIGTERM: stop the workers now; the caller removes the folder
        broken = True
        _kill_workers(pool)
        raise
    finally:
        pool.shutdown(wait=not broken, cancel_futures=True)


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _load(scenario):
    """(the scenario file's path, its ScenarioConfig); RobotSweepError naming --robot-scenario."""
    from ffsms_drake.common.yaml_config import ConfigError
    from ffsms_drake.scenarios.robot import (
        ROBOT_SCENARIOS,
        is_robot_scenario,
        load_robot_scenario,
        scenario_path,
    )

    if not isinstance(scenario, (str, Path)) or not str(scenario).strip():
        raise RobotSweepError(f"--robot-scenario must name a robot scenario or a YAML file, got {scenario!r}")
    p = scenario_path(scenario)
    if not p.is_file():
        raise RobotSweepError(f"--robot-scenario {scenario}: no such robot scenario or file (shipped: "
                              f"{', '.join(ROBOT_SCENARIOS)})")
    if not is_robot_scenario(p):
        from pydrake.common.yaml import yaml_load

        try:
            yaml_load(filename=str(p))
        except Exception as e:  # noqa: BLE001 - whatever the YAML reader raises on a broken file
            raise RobotSweepError(f"--robot-scenario {scenario}: {p} does not parse as YAML "
                                  f"({_one_line(e)[:200]})") from None
        raise RobotSweepError(f"--robot-scenario {scenario}: {p} is not a robot scenario (its base has no "
                              "robot: entry; the thesis arm's sweep is ffsms-drake montecarlo without it)")
    try:
        return p.resolve(), load_robot_scenario(p)
    except (ConfigError, ValueError, OSError) as e:
        raise RobotSweepError(f"--robot-scenario {scenario}: {_one_line(e).split(': ', 1)[-1]}") from e


def _check(sc, *, samples, seed, workers, runs, t_final, out_dir) -> list:
    """Refuse bad options before anything runs; returns the runs to simulate."""
    if not (_is_int(samples) and samples >= 1):
        raise RobotSweepError(f"--samples must be a positive integer, got {samples!r}")
    if not (_is_int(seed) and 0 <= seed <= SEED_MAX):
        raise RobotSweepError(f"--seed must be an integer in [0, 2**63 - 1], got {seed!r}")
    if not (_is_int(workers) and workers >= 1):
        raise RobotSweepError(f"--workers must be a positive integer, got {workers!r}")
    if t_final is not None and (isinstance(t_final, bool) or not isinstance(t_final, (int, float))
                                or not (math.isfinite(t_final) and t_final > 0)):
        raise RobotSweepError(f"--t-final must be a finite number > 0, got {t_final!r}")
    have = list(sc.controllers)
    if runs is None:
        runs = have
    else:
        runs = [runs] if isinstance(runs, str) else list(runs)
        if not runs or not all(isinstance(r, str) and r for r in runs):
            raise RobotSweepError(f"--runs must name at least one run of {sc.name} ({', '.join(have)}), got {runs!r}")
        unknown = [r for r in runs if r not in have]
        if unknown:
            raise RobotSweepError(f"--runs: scenario {sc.name} has no run {', '.join(map(repr, unknown))}; "
                                  f"its runs: {', '.join(have)}")
        if len(set(runs)) != len(runs):
            raise RobotSweepError(f"--runs names a run twice: {','.join(runs)}")
    if str(out_dir).strip() == "":
        raise RobotSweepError("--out must name a folder, got ''")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RobotSweepError(f"--out {out} is a file, not a folder; choose another --out")
    return runs


# ---------------------------------------------------------------------------
# Summary, figure, report
# ---------------------------------------------------------------------------


def axis_labels(sc, model) -> list:
    """The error axes of ``sc``: the joints, or the planar/spatial end-effector axes."""
    if sc.base.trajectory.space == "joint":
        return list(model.joint_names)
    if sc.base.robot.resolved_mode == "planar":
        return ["x_E", "y_E", "theta_E"]
    return ["x_E", "y_E", "z_E", "attitude x", "attitude y", "attitude z"]


def summarize(samples: list, runs: list) -> dict:
    """Per run: ok/failed counts and, over the ok samples, the worst max |e| per axis, its mean and
    the sample index of the worst; PD + MPC's reduction of the worst case against PID's."""
    from ffsms_drake.analysis.metrics import reduction_percent

    per_run = {}
    for run in runs:
        ok = [(s["index"], s["runs"][run]["max_abs_error"]) for s in samples if s["runs"][run]["status"] == "ok"]
        entry = {"ok": len(ok), "failed": len(samples) - len(ok), "worst_max_abs_error": None,
                 "mean_max_abs_error": None, "worst_sample": None}
        if ok:
            ids = np.array([i for i, _ in ok])
            e = np.array([v for _, v in ok])
            entry.update(worst_max_abs_error=e.max(axis=0).tolist(), mean_max_abs_error=e.mean(axis=0).tolist(),
                         worst_sample=ids[e.argmax(axis=0)].tolist())
        per_run[run] = entry
    out = {"runs": per_run}
    if {"pid", "pd_mpc"} <= set(runs) and per_run["pid"]["ok"] and per_run["pd_mpc"]["ok"]:
        out["reduction_vs_pid"] = {"pd_mpc": reduction_percent(per_run["pd_mpc"]["worst_max_abs_error"],
                                                               per_run["pid"]["worst_max_abs_error"])}
    return out


def write_figure(path, samples: list, runs: list, axes: list, title: str) -> None:
    """Per axis: each sample's max |e|, one marker series per run (failed runs left out)."""
    from matplotlib.ticker import MaxNLocator

    from ffsms_drake.scenarios import figures

    plt = figures.plt
    m = len(axes)
    ncols = min(3, m)
    nrows = -(-m // ncols)
    fig, grid = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows), squeeze=False)
    markers = ("o", "s", "^", "D", "v", "x")
    for k, ax in enumerate(grid.flat):
        if k >= m:
            ax.set_visible(False)
            continue
        for j, run in enumerate(runs):
            pts = [(s["index"], s["runs"][run]["max_abs_error"][k]) for s in samples
                   if s["runs"][run]["status"] == "ok"]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, linestyle="none", marker=markers[j % len(markers)], markersize=4,
                        fillstyle="none", label=run)
        ax.set_title(axes[k])
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("sample")
        ax.set_ylabel("max |e|")
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        if k == 0 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    figures.save(fig, path)


def report_text(summary: dict) -> str:
    """REPORT.md: the worst-case table (Table 5-3's comparison) and the counts."""
    runs, axes = list(summary["runs"]), summary["axes"]
    red = summary.get("reduction_vs_pid", {}).get("pd_mpc")
    lines = [f"# Monte-Carlo on {summary['scenario']}", "",
             f"{summary['samples']} samples (seed {summary['seed']}), Eq. (5-15) on the plant: base mass "
             f"in [{BASE_BAND[0]:.2f}, {BASE_BAND[1]:.2f}] x nominal, every other link in "
             f"[{LINK_BAND[0]:.2f}, {LINK_BAND[1]:.2f}], each rotational inertia with its mass; the file's "
             f"lengths and centre-of-mass offsets are not perturbed. Horizon {summary['t_final']:g} s; the "
             "controllers keep the nominal model.", "",
             "## Worst-case max |e| over the samples", "",
             "| axis | " + " | ".join(f"worst {r}" for r in runs) + (" | PD + MPC vs PID (%)" if red else "")
             + " | " + " | ".join(f"mean {r}" for r in runs) + " |",
             "|---" * (1 + 2 * len(runs) + (1 if red else 0)) + "|"]

    def num(v):
        return "-" if v is None else f"{v:.4e}"

    for k, ax in enumerate(axes):
        worst = [num(None if summary["runs"][r]["worst_max_abs_error"] is None
                     else summary["runs"][r]["worst_max_abs_error"][k]) for r in runs]
        mean = [num(None if summary["runs"][r]["mean_max_abs_error"] is None
                    else summary["runs"][r]["mean_max_abs_error"][k]) for r in runs]
        lines.append(f"| {ax} | " + " | ".join(worst) + (f" | {red[k]:.1f}" if red else "") + " | "
                     + " | ".join(mean) + " |")
    lines += ["", "| run | ok | failed | worst sample per axis |", "|---|---|---|---|"]
    for r in runs:
        e = summary["runs"][r]
        ws = "-" if e["worst_sample"] is None else ", ".join(map(str, e["worst_sample"]))
        lines.append(f"| {r} | {e['ok']} | {e['failed']} | {ws} |")
    failed = summary.get("failures", [])
    if failed:
        lines += ["", "Failed runs:", ""] + [f"- sample {f['index']}, {f['run']}: {f['error']}" for f in failed[:20]]
        if len(failed) > 20:
            lines.append(f"- ... and {len(failed) - 20} more (samples.json)")
    lines += ["", "Files: samples.json (every sample), summary.json, fig_montecarlo.png.", ""]
    return "\n".join(lines)


def _json(obj) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------


def robot_sweep(scenario, out_dir, *, samples, seed=0, workers=1, runs=None, t_final=None, force=False,
                faults=None, progress_stream=None) -> dict:
    """Run every run of robot scenario ``scenario`` on ``samples`` perturbed plants into ``out_dir``.

    Args:
        scenario: a shipped robot scenario's name or a robot scenario YAML file.
        samples: number of samples (indices 0 .. samples-1); sample i's factors are
            ``robot_factors(body_names, seed, i)``.
        seed: 0 .. 2**63 - 1.
        workers: processes (spawned); 1 runs in this process. The results do not depend on it.
        runs: the runs (controllers) to simulate (default: all of the scenario's).
        t_final: a shorter horizon, s (default: the scenario's).
        force: replace an existing ``out_dir``.
        faults: {sample index: "singular" | "fpe"}, testing aid: that sample's runs raise a
            DynamicSingularityError / FloatingPointError at t = 0.05 s.
        progress_stream: a stream for a progress bar (shown only on a terminal).

    Returns:
        the summary (as summary.json).

    Raises:
        RobotSweepError: a bad option (named after its command-line flag), before anything is written.
        OutputExistsError: ``out_dir`` exists and ``force`` is false (nothing is written).
        OutputLockedError: another process is writing ``out_dir``.
    """
    from ffsms_drake.common.io import atomic_output_dir, write_text_atomic
    from ffsms_drake.diagrams.controller_parts import file_law
    from ffsms_drake.diagrams.loop_start import file_model, loop_start

    path, sc = _load(scenario)
    runs = _check(sc, samples=samples, seed=seed, workers=workers, runs=runs, t_final=t_final, out_dir=out_dir)
    from ffsms_drake.common.yaml_config import ConfigError

    try:  # what the loop builder would refuse in every sample (a length that does not fit the model)
        sc.validate(t_final=t_final)
        model = file_model(sc.base)
        for run in runs:
            cfg = sc.run_config(run, t_final=t_final)
            file_law(cfg, model, loop_start(cfg, model))
    except ConfigError as e:
        raise RobotSweepError(f"--robot-scenario {scenario}: {e}") from e
    bodies, axes = list(model.body_names), axis_labels(sc, model)
    horizon = float(sc.base.t_final if t_final is None else t_final)
    faults = dict(faults or {})
    factors = [robot_factors(bodies, seed, i) for i in range(samples)]
    # PD + MPC first: its runs are the longest, so the pool's last tasks are short ones
    order = sorted(runs, key=lambda r: 0 if sc.controllers[r].kind == "pd_mpc" else 1)
    tasks = [(i, run, factors[i], t_final, faults.get(i)) for i in range(samples) for run in order]
    workers = min(int(workers), len(tasks))
    with atomic_output_dir(out_dir, force=force) as tmp:
        results = {}
        from tqdm import tqdm

        stream = progress_stream or sys.stderr
        bar = tqdm(total=len(tasks), file=stream, unit="run", disable=not (hasattr(stream, "isatty") and stream.isatty()))

        def on_done(index, run, row):
            results[(index, run)] = row
            bar.update(1)

        t0 = time.perf_counter()
        try:
            _run_tasks(path, sc, tasks, workers, on_done)
        finally:
            bar.close()
        wall = time.perf_counter() - t0
        rows = [{"index": i, "factors": factors[i], "runs": {run: results[(i, run)] for run in runs}}
                for i in range(samples)]
        bands = {"base": bodies[0], "base_mass": list(BASE_BAND), "other_links_mass": list(LINK_BAND),
                 "rotational_inertia": "scales with its link's mass",
                 "lengths_and_com_offsets": "not perturbed (the file's geometry is fixed)"}
        head = {"scenario": sc.name, "scenario_file": str(path), "seed": int(seed), "t_final": horizon, "runs_simulated": runs, "bodies": bodies, "axes": axes,
                "joints": list(model.joint_names), "factor_bands": bands}
        write_text_atomic(tmp / "samples.json", _json({**head, "n_samples": int(samples), "samples": rows}))
        summary = {**head, "samples": int(samples), **summarize(rows, runs)}
        summary["failures"] = [{"index": s["index"], "run": run, "error": s["runs"][run]["error"]}
                               for s in rows for run in runs if s["runs"][run]["status"] != "ok"]
        summary.update(workers=workers, wall_time_s=wall, error_measure=(
            "max over the run of |desired - actual| per axis (true plant output)"), files=list(FILES))
        summary["runs"] = {r: summary["runs"][r] for r in runs}
        write_figure(tmp / "fig_montecarlo.png", rows, runs, axes,
                     f"{sc.name}: max |e| per sample ({samples} samples, Eq. (5-15) on the plant)")
        write_text_atomic(tmp / "REPORT.md", report_text(summary))
        write_text_atomic(tmp / "summary.json", _json(summary))
    return summary


__all__ = ["BASE_BAND", "LINK_BAND", "RobotSweepError", "robot_factors", "robot_sweep", "run_one", "summarize"]
