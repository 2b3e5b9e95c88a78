"""Monte-Carlo over parametric uncertainty (Section 5.3.1): the sweep's entry point and its options.

``sweep(out_dir, ...)`` runs (or resumes) one sweep into ``DIR/montecarlo.sqlite``. What a sample
is comes from the scenario (``sweep_sampling``): by default the thesis arm, Eq. (5-15) factors on
m, l, r, PID and PD + MPC on the Table 5-2 trajectory (Scenario 1 without its disturbance), on the
analytic plant (``runs``: any other of S1's controllers too, e.g. the robust comparison's); with
``robot_scenario`` (``--robot-scenario NAME_OR_YAML``) a robot from a URDF/SDFormat file, one
inertia factor per link with mass, every run of its scenario file (or ``runs``). Either way the same machinery: the factors on the plant or on the controllers' model
(``perturb``), ``method`` "random" or "sobol" (a Saltelli design over the sample model's factors),
``h_range`` / ``model_h`` (the momentum about the CM), one row per sample in the store
(``sweep_store``) committed as soon as its chunk finishes, ``resume``, chunks on a local pool or a
Dask cluster (``sweep_executor``, ``sweep_dask``), ``montecarlo_report`` for the figures and table.

With ``h_range`` (``--h-range LO HI``) the plant's angular momentum about its CM, kg m^2/s, is a
parametric uncertainty too, drawn from a generator of its own (``[seed, i, 1]``), so the factors
are those of the sweep without it; every controller assumes ``model_h`` (``--model-h``; default
the scenario's own: 0 for S1, a controller that ignores the momentum; a robot's scenario
``model.momentum``). The thesis's h_CM is stored in the row's ``params`` as ``h_cm``, a robot's
momentum vector as ``momentum`` (planar [h_z]; spatial [h_x, h_y, h_z, 0, 0, 0], its angular part
sampled). A thesis sample whose plant or model h_CM is not 0 runs alone (ensembles run h_CM = 0
only).

At the edges:

- every option is checked before anything is written (``SweepConfigError``, named after
  the command-line flag), and a Dask scheduler is reached (with a time-out) before the store
  is created;
- one process at a time works on a sweep folder: ``sweep`` holds the folder's lock
  (``common.io.exclusive_lock``) from before it looks at the store to its return, through
  ``force``'s deletion and ``resume``; a second process is refused, never runs the same samples,
  and ``force`` never deletes a live sweep;
- a store is read read-only and checked whole before anything is written to it; a damaged one
  raises ``StoreError`` naming the file and the row, and is left byte for byte as it was;
- SIGINT/SIGTERM in the main process stop the workers at once; every row already stored stays
  (``resume`` runs the rest).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import sqlite3
import time
from pathlib import Path

import numpy as np

from ffsms_drake.scenarios.sweep_dask import MC_EXTRA, dask_client, parse_scheduler, quiet_workers
from ffsms_drake.scenarios.sweep_executor import (
    Progress,
    chunks_of,
    failed_row,
    run_dask,
    run_local,
    run_sample,
)
from ffsms_drake.scenarios.sweep_sampling import put_parameters, scenario_model_h
from ffsms_drake.scenarios.sweep_store import (
    DB_NAME,
    PERTURB_SIDES,
    SCHEMA_VERSION,
    StoreError,
    SweepConfigError,
    SweepRunError,
    connect,
    load_meta,
    load_rows,
    read_store,
    store_row,
    stored_count,
    write_meta,
)
from ffsms_drake.scenarios.sweep_store import THESIS_RUNS as RUNS

# Samples per chunk at most: the cost per member of an ensemble falls with its size (PD + MPC,
# 6 s: 0.9 s alone, 0.10 s per member in an ensemble of 100), and its logs take ~1 MB per sample.
DEFAULT_CHUNK = 100
# The shortest horizon accepted: one step of the coarsest fixed integrator step of the two runs
# (PID: RK5 at 1/128 s; PD + MPC: RK3 at the MPC's 1/1024 s, ``diagrams.loop_config.auto_simulator``).
# Below it no run completes a step: the metrics are finite down to ~1e-300 s (at 5e-324 s the
# torque rate overflows to inf) but describe the initial state only (e.g. a theta error that is
# exactly 0 in every sample, whose sensitivities are 0/0).
# A robot's samples run one after another through the worker's reused diagram whatever the chunk, so
# a big chunk buys nothing; chunks of one sample let the pool balance the load (a worker on a busy
# core takes fewer samples) and a kill loses at most one sample per worker.
DEFAULT_ROBOT_CHUNK = 1
# A thesis sweep with runs no ensemble takes (``--runs``: an NMPC costs seconds a sample): small chunks, so
# rows are stored as they come and a kill loses a few samples; PID's and PD + MPC's ensembles of 8 still
# cost little beside those runs.
DEFAULT_MIXED_CHUNK = 8
MIN_T_FINAL = 1.0 / 128.0
SEED_MAX = 2**63 - 1  # SQLite's INTEGER
# The command-line flag of each meta key that names an h_CM option (a resume mismatch names it).
_H_FLAGS = {"h_range": "--h-range", "model_h": "--model-h", "p_range": "--p-range"}
# What ``montecarlo-report`` writes into the sweep folder; ``force`` removes these with the store
# (and the per-run figures, ``_REPORT_GLOBS``), so no report of an older sweep is left next to a new one.
REPORT_FILES = ("REPORT.md", "analysis.json", "samples.csv", "fig_5_11_errors.png",
                *(f"fig_5_12_sensitivity_{run}.png" for run in RUNS), *(f"fig_sobol_{run}.png" for run in RUNS),
                "fig_h_cm_errors.png")
_REPORT_GLOBS = ("fig_5_12_sensitivity_*.png", "fig_sobol_*.png")

__all__ = ["DB_NAME", "MIN_T_FINAL", "PERTURB_SIDES", "RUNS", "StoreError", "SweepConfigError", "SweepRunError",
           "load_meta", "load_rows", "put_parameters", "read_store", "rerun_sample", "run_sample",
           "stored_count", "sweep"]


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_))


def _check_range(flag, unit, v, method) -> None:
    """Refuse a bad LO HI range option (``--h-range``, ``--p-range``), named after its flag."""
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != 2:
        raise SweepConfigError(f"{flag} must be two numbers LO HI ({unit}), got {v!r}")
    if not all(_is_number(x) and math.isfinite(x) for x in v):
        raise SweepConfigError(f"{flag} LO HI must be finite numbers ({unit}), got {' '.join(repr(x) for x in v)}")
    if v[0] > v[1]:
        raise SweepConfigError(f"{flag} LO HI needs LO <= HI, got {v[0]:g} {v[1]:g}")
    if method == "sobol":
        raise SweepConfigError(f"{flag} is not an option of --method sobol (its Saltelli design covers "
                               "the Eq. (5-15) factors only); use --method random")


def _check_h(h_range, model_h, method, p_range=None) -> None:
    """Refuse a bad --h-range or --model-h (kg m^2/s) or --p-range (kg m/s), each named after its flag."""
    if h_range is not None:
        _check_range("--h-range", "kg m^2/s", h_range, method)
    if p_range is not None:
        _check_range("--p-range", "kg m/s", p_range, method)
    if model_h is not None and not (_is_number(model_h) and math.isfinite(model_h)):
        raise SweepConfigError(f"--model-h must be a finite number (kg m^2/s), got {model_h!r}")


#: Samples of one sweep at most (``--samples``; with sobol the base points).
MAX_SAMPLES = 10**6


def _check_options(*, samples, seed, workers, scheduler, resume, force, plant, perturb, t_final, method,
                   chunk, out_dir, h_range=None, model_h=None, p_range=None) -> None:
    """Refuse bad options before anything runs, each named after its command-line flag."""
    def is_int(v):
        return isinstance(v, int) and not isinstance(v, bool)

    if not (is_int(samples) and samples >= 1):
        raise SweepConfigError(f"--samples must be a positive integer, got {samples!r}")
    if samples > MAX_SAMPLES:  # the task list and the store's rows grow with it (#29)
        raise SweepConfigError(f"--samples must be at most {MAX_SAMPLES} (about a day of runs at 0.1 s each), "
                               f"got {samples}")
    if not (is_int(seed) and 0 <= seed <= SEED_MAX):
        raise SweepConfigError(f"--seed must be an integer in [0, 2**63 - 1], got {seed!r}")
    if workers is not None and not (is_int(workers) and workers >= 1):
        raise SweepConfigError(f"--workers must be a positive integer, got {workers!r}")
    if chunk is not None and not (is_int(chunk) and chunk >= 1):
        raise SweepConfigError(f"--chunk must be a positive integer, got {chunk!r}")
    if resume and force:
        raise SweepConfigError("--resume and --force exclude each other: --resume continues the stored "
                               "sweep, --force deletes it and starts over")
    if method not in ("random", "sobol"):
        raise SweepConfigError(f"--method must be random or sobol, got {method!r}")
    _check_h(h_range, model_h, method, p_range)
    if method == "sobol":
        if samples < 2 or samples & (samples - 1):
            raise SweepConfigError(f"--method sobol needs --samples a power of 2 (base points), got {samples}")
        try:
            import SALib  # noqa: F401 - the Saltelli design comes from it
        except ImportError:
            raise SweepConfigError(f"--method sobol needs SALib: {MC_EXTRA}") from None
    if perturb not in PERTURB_SIDES:
        raise SweepConfigError(f"--perturb must be one of {', '.join(PERTURB_SIDES)}, got {perturb!r}")
    if plant not in ("analytic", "multibody"):
        raise SweepConfigError(f"--plant must be analytic or multibody, got {plant!r}")
    if t_final is not None:
        if isinstance(t_final, bool) or not isinstance(t_final, (int, float)) or not (math.isfinite(t_final) and t_final > 0):
            raise SweepConfigError(f"--t-final must be a finite number > 0, got {t_final!r}")
        if t_final < MIN_T_FINAL:
            raise SweepConfigError(f"--t-final must be at least {MIN_T_FINAL:g} s (one step of the PID loop's "
                                   f"integrator; shorter horizons give no metrics), got {t_final:g}")
    if scheduler is not None:
        if workers is not None:
            raise SweepConfigError("--workers and --scheduler exclude each other: with --scheduler the Dask "
                                   "cluster's workers run the sweep")
        parse_scheduler(scheduler)
    if str(out_dir).strip() == "":
        raise SweepConfigError("--out must name a folder, got ''")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SweepConfigError(f"--out {out} is a file, not a folder; choose another --out")



def _one_line(e: BaseException) -> str:
    lines = [s.strip() for s in str(e).splitlines() if s.strip()]
    return f"{type(e).__name__}: {lines[0]}" if lines else type(e).__name__


def _robot_path(scenario) -> Path:
    """The file of ``--robot-scenario`` (a shipped name or a YAML path), checked to be a robot scenario."""
    from ffsms_drake.scenarios.robot import ROBOT_SCENARIOS, is_robot_scenario, scenario_path

    if not isinstance(scenario, (str, Path)) or not str(scenario).strip():
        raise SweepConfigError(f"--robot-scenario must name a robot scenario or a YAML file, got {scenario!r}")
    p = scenario_path(scenario)
    if not p.is_file():
        raise SweepConfigError(f"--robot-scenario {scenario}: no such robot scenario or file (shipped: "
                               f"{', '.join(ROBOT_SCENARIOS)})")
    if not is_robot_scenario(p):
        from pydrake.common.yaml import yaml_load

        try:
            yaml_load(filename=str(p))
        except Exception as e:  # noqa: BLE001 - whatever the YAML reader raises on a broken file
            raise SweepConfigError(f"--robot-scenario {scenario}: {p} does not parse as YAML "
                                   f"({_one_line(e)[:200]})") from None
        raise SweepConfigError(f"--robot-scenario {scenario}: {p} is not a robot scenario (its base has no "
                               "robot: entry; the thesis arm's sweep is ffsms-drake montecarlo without it)")
    return p.resolve()


def _check_runs(sc, runs) -> list:
    have = list(sc.controllers)
    if runs is None:
        return sc.runs()  # as ``run`` does: the scenario's default_runs, else all
    runs = [runs] if isinstance(runs, str) else list(runs)
    if not runs or not all(isinstance(r, str) and r for r in runs):
        raise SweepConfigError(f"--runs must name at least one run of {sc.name} ({', '.join(have)}), got {runs!r}")
    unknown = [r for r in runs if r not in have]
    if unknown:
        raise SweepConfigError(f"--runs: scenario {sc.name} has no run {', '.join(map(repr, unknown))}; "
                               f"its runs: {', '.join(have)}")
    if len(set(runs)) != len(runs):
        raise SweepConfigError(f"--runs names a run twice: {','.join(runs)}")
    return runs


def _thesis_runs(runs, t_final) -> list:
    """The thesis sweep's runs (``--runs``: any of S1's controllers; default PID and PD + MPC), each
    checked on S1's path before anything is written (an unknown name, a config S1 refuses)."""
    from ffsms_drake.common.yaml_config import ConfigError
    from ffsms_drake.scenarios.scenario import load_scenario

    if runs is None:
        return list(RUNS)
    sc = load_scenario("s1")
    runs = _check_runs(sc, runs)
    try:
        for run in runs:
            sc.run_config(run, plant="analytic", t_final=t_final).validate()
    except ConfigError as e:
        raise SweepConfigError(f"--runs: {e}") from e
    return runs


def _robot_meta(scenario, runs, t_final) -> dict:
    """The meta entries of a robot sweep (``sweep_store.ROBOT_META_KEYS``), after checking its scenario
    file whole: what the loop builder would refuse in every sample (a length that does not fit)."""
    from ffsms_drake.common.yaml_config import ConfigError
    from ffsms_drake.diagrams.controller_parts import file_law
    from ffsms_drake.diagrams.loop_start import loop_start
    from ffsms_drake.scenarios.sweep_sampling import robot_axes, robot_scenario

    path = _robot_path(scenario)
    try:
        sc, model = robot_scenario(str(path))
    except (ConfigError, ValueError, OSError) as e:
        raise SweepConfigError(f"--robot-scenario {scenario}: {_one_line(e).split(': ', 1)[-1]}") from e
    runs = _check_runs(sc, runs)
    try:
        sc.validate(t_final=t_final)
        for run in runs:
            cfg = sc.run_config(run, t_final=t_final)
            file_law(cfg, model, loop_start(cfg, model))
    except ConfigError as e:
        raise SweepConfigError(f"--robot-scenario {scenario}: {e}") from e
    return {"scenario": str(path), "runs": runs, "factor_names": list(model.body_names),
            "axes": robot_axes(sc, model), "joints": list(model.joint_names), "mode": sc.base.robot.resolved_mode}


def _remove_sweep(out: Path) -> None:
    """Delete the store (with SQLite's side files) and the report of the sweep in ``out`` (for --force;
    called under the folder's lock)."""
    names = {*(DB_NAME + s for s in ("", "-wal", "-shm", "-journal")), *REPORT_FILES}
    names |= {p.name for g in _REPORT_GLOBS for p in out.glob(g)}
    for name in sorted(names):
        if (out / name).is_dir():
            raise SweepConfigError(f"{out / name} is a folder, not part of a sweep; move it away")
        (out / name).unlink(missing_ok=True)


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------


def sweep(out_dir, *, samples=200, seed=0, workers=None, scheduler=None, resume=False, force=False,
          plant=None, perturb="plant", t_final=None, method="random", hooks=None,
          chunk=None, progress_stream=None, report=False, h_range=None, model_h=None,
          robot_scenario=None, runs=None, p_range=None) -> dict:
    """Run (or resume) a sweep into ``out_dir``; returns a summary {ok, failed, total, ran, wall_time_s}
    (and "report", the REPORT.md path, with ``report``).

    Args:
        samples: number of samples (ids 0 .. samples-1).
        seed: sweep seed (0 .. 2**63 - 1); sample i uses the generator seeded with [seed, i].
        workers: local processes (default: one per core); not with ``scheduler``.
        scheduler: a Dask scheduler address, or "local:N" for a LocalCluster of N workers.
        resume: run only the samples missing from an existing database of the same sweep.
        force: start over, deleting an existing database and its report (not with ``resume``).
        plant: "analytic" (the thesis's default) or "multibody" (a robot's default).
        perturb: "plant" (Section 5.3.1) or "model" (the controller's parameters, as in 5.3.2).
        t_final: shorter horizon for quick checks (default the scenario's; at least ``MIN_T_FINAL``).
        method: "random" (uniform samples, Section 5.3.1) or "sobol": Saltelli's design with
            ``samples`` base points (a power of 2), i.e. samples (2 k + 2) simulations for k
            factors, for variance-based Sobol indices.
        hooks: {sample id: "module:function"}, for tests: reach inside those samples
            (``sweep_executor.task_hook``); they run alone.
        chunk: samples per chunk at most (default ``DEFAULT_CHUNK``, a robot's ``DEFAULT_ROBOT_CHUNK``, a thesis
            sweep with runs no ensemble takes ``DEFAULT_MIXED_CHUNK``); chunks are an
            equal share per worker below that. It changes no result, only the speed
            and how much a kill loses.
        report: also write the report (``montecarlo_report.write_report``) before the folder's
            lock is released, so it shows this sweep's rows and no other process's.
        h_range: (lo, hi), kg m^2/s: the plant's angular momentum about its CM of sample i uniform
            in [lo, hi] (a spatial robot's: each of its 3 components), from its own generator
            [seed, i, 1]; None (default): the scenario's (0 for S1). Not with method "sobol".
        model_h: the angular momentum every controller's model assumes, kg m^2/s (default: the
            scenario's own). A thesis sample with a plant or model h_CM other than 0 runs alone,
            not in an ensemble (slower).
        p_range: (lo, hi), kg m/s, with ``robot_scenario``: each component of the plant's linear
            momentum of sample i uniform in [lo, hi] (planar 2, spatial 3), generator [seed, i, 2];
            the angular part is ``h_range``'s draw, else the scenario's. None: the scenario's.
        robot_scenario: a shipped robot scenario's name or a robot scenario YAML file: sweep that
            robot instead of the thesis arm (``sweep_sampling``).
        runs: the runs to simulate: with ``robot_scenario`` its scenario's (default: all of them), else any of
            S1's controllers (default: pid, pd_mpc; ``--perturb model`` with the robust kinds is the robust
            comparison's sweep, ``scenarios.robust_comparison``). Stored in the meta: a resume with other
            runs is refused.

    Raises:
        SweepConfigError: bad options, or a database of another sweep without --force.
        StoreError: the existing database is damaged (it is left as it was).
        OutputLockedError: another process is working on ``out_dir`` (an OSError).
        SweepRunError: the database cannot be written any more (the rows stored so far stay).
        KeyboardInterrupt: SIGINT (the workers are stopped, the rows stored so far stay).
    """
    from ffsms_drake.common.io import exclusive_lock

    if robot_scenario is None and p_range is not None:
        raise SweepConfigError("--p-range needs --robot-scenario (the thesis arm's plants carry angular momentum "
                               "alone, Eq. (2-27))")
    plant = ("analytic" if robot_scenario is None else "multibody") if plant is None else plant
    _check_options(samples=samples, seed=seed, workers=workers, scheduler=scheduler, resume=resume,
                   force=force, plant=plant, perturb=perturb, t_final=t_final, method=method, chunk=chunk,
                   out_dir=out_dir, h_range=h_range, model_h=model_h, p_range=p_range)
    robot = None if robot_scenario is None else _robot_meta(robot_scenario, runs, t_final)
    thesis_runs = _thesis_runs(runs, t_final) if robot_scenario is None else None
    n_base = None
    if method == "sobol":
        from ffsms_drake.analysis.sampling import FACTORS

        k = len(FACTORS) if robot is None else len(robot["factor_names"])
        n_base, samples = samples, samples * (2 * k + 2)
    if chunk is None:
        chunk = DEFAULT_ROBOT_CHUNK if robot is not None else (
            DEFAULT_CHUNK if set(thesis_runs) <= set(RUNS) else DEFAULT_MIXED_CHUNK)
    workers = multiprocessing.cpu_count() if workers is None else workers
    out = Path(out_dir)
    db = out / DB_NAME
    meta = {"schema": SCHEMA_VERSION, "samples": samples, "seed": int(seed), "plant": plant,
            "perturb": perturb, "t_final": t_final, "method": method, "n_base": n_base,
            "h_range": None if h_range is None else [float(v) for v in h_range],
            "model_h": float(scenario_model_h() if model_h is None else model_h) if robot is None else
            (None if model_h is None else float(model_h)), "scenario": None,
            "p_range": None if p_range is None else [float(v) for v in p_range]}
    if robot is not None:
        meta.update(robot)
    else:
        meta["runs"] = thesis_runs
    # the lock is named after the folder's real path, so two spellings of one folder share it
    with exclusive_lock(out.resolve(), what="sweep folder"):
        done = set()
        if db.exists() and not force:
            if not resume:
                raise SweepConfigError(f"{db} exists; pass --resume to continue it or --force to start over")
            stored, rows = read_store(db)  # read-only: a damaged store is refused untouched
            if stored and stored != meta:
                diff = {k: (stored.get(k), meta[k]) for k in meta if stored.get(k) != meta[k]}
                h_diff = [k for k in _H_FLAGS if k in diff]
                if "runs" in diff:  # a store holds its runs' rows only: other runs are another sweep
                    raise SweepConfigError(f"{db} holds another sweep: --runs {','.join(stored['runs'])} there, "
                                           f"{','.join(meta['runs'])} requested; resume with the same --runs, or "
                                           "start over with --force")
                if h_diff:
                    k = h_diff[0]
                    raise SweepConfigError(f"{db} holds another sweep: {_H_FLAGS[k]} {_h_text(stored.get(k))} "
                                           f"there, {_h_text(meta[k])} requested; resume with the same "
                                           f"{_H_FLAGS[k]}, or start over with --force")
                raise SweepConfigError(f"{db} holds another sweep (stored vs requested: {diff}); use --force")
            done = {r["id"] for r in rows}
        client = cluster = None
        if scheduler is not None:
            client, cluster = dask_client(scheduler)  # before the store is touched: a bad address changes nothing
        try:
            if force:
                _remove_sweep(out)
            out.mkdir(parents=True, exist_ok=True)
            summary = _run_sweep(db, meta, done, hooks, client, workers, chunk, progress_stream)
            if report:
                from ffsms_drake.scenarios.montecarlo_report import write_report

                summary["report"] = write_report(out)
        except KeyboardInterrupt:
            if cluster is not None:  # its workers are still running chunks: their cancellation is expected
                quiet_workers(client)
            raise
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    return summary


def _h_text(v) -> str:
    """An --h-range or --model-h value as typed on the command line ("none" for no --h-range)."""
    if v is None:
        return "none"
    return " ".join(f"{x:g}" for x in v) if isinstance(v, list) else f"{v:g}"


def tasks_of(meta, ids, hooks=None) -> list:
    """The tasks (``sweep_executor``) of samples ``ids`` of the sweep ``meta`` describes."""
    keys = ("seed", "perturb", "plant", "t_final", "method", "n_base", "h_range", "model_h", "scenario", "p_range")
    return [{"id": i, **{k: meta.get(k) for k in keys}, "runs": meta.get("runs") or list(RUNS),
             **({"hook": hooks[i]} if hooks and i in hooks else {})} for i in ids]


def _run_sweep(db, meta, done, hooks, client, workers, chunk, progress_stream) -> dict:
    """Write ``meta`` and run the samples not in ``done`` into ``db`` (under the folder's lock)."""
    con = None
    try:
        con = connect(db)
        write_meta(con, meta)
    except sqlite3.Error as e:
        if con is not None:
            con.close()
        raise SweepRunError(f"{db}: cannot write the store ({e})") from None
    tasks = tasks_of(meta, [i for i in range(meta["samples"]) if i not in done], hooks)
    prog = Progress(len(tasks), progress_stream)
    t0 = time.perf_counter()

    def on_row(row):
        try:
            store_row(con, row)
        except ValueError as e:  # a non-finite number the checks missed: store the sample as failed
            store_row(con, failed_row(row, f"non-finite result, not stored: {e}"))
        except sqlite3.Error as e:  # a full disk, a store removed under us
            n = "?"
            with contextlib.suppress(sqlite3.Error):
                n = con.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
            raise SweepRunError(f"{db}: cannot store sample {row['id']} ({e}); {n} samples stored, "
                                "fix the cause and continue with --resume") from None
        prog.update(row)

    try:
        if tasks:
            if client is not None:
                run_dask(tasks, client, on_row, chunk)
            else:
                run_local(chunks_of(tasks, workers, chunk), workers, on_row)
        counts = dict(con.execute("SELECT status, COUNT(*) FROM samples GROUP BY status").fetchall())
    finally:
        prog.close()
        con.close()
    return {"ok": counts.get("ok", 0), "failed": counts.get("failed", 0), "total": meta["samples"],
            "ran": len(tasks), "wall_time_s": time.perf_counter() - t0}


def rerun_sample(out_dir, sample_id: int) -> dict:
    """Re-run one stored sample alone from its id and seed; returns the fresh row."""
    return run_sample(tasks_of(load_meta(Path(out_dir) / DB_NAME), [int(sample_id)])[0])
