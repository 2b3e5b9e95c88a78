"""Monte-Carlo over parametric uncertainty (Section 5.3.1): sweep, storage, re-runs.

Each sample draws the Eq. (5-15) factors from its own seeded generator
(``ffsms_drake.analysis.sampling``), applies them to the plant (as in 5.3.1) or to the
controller's model (as in 5.3.2), and runs PID and PD + MPC on the Table 5-2
trajectory (Scenario 1 without its disturbance), on the analytic plant by
default. Results go to ``DIR/montecarlo.sqlite``, one row per sample committed
as soon as its chunk finishes, so a killed sweep loses only the chunks in
flight and ``resume`` runs only the missing samples. Chunks run in separate
processes; on the analytic plant each chunk runs as one ensemble per controller
(``diagrams.ensemble``), whose members' numbers are bit for bit those of the
samples run alone, so neither the chunking nor the number of workers changes a
result. Any failure inside a chunk (an exception, a ``SystemExit`` from inside
Drake) makes it run again one sample at a time, so each failure is stored as
that sample's failure with its message and the sweep goes on; a crashed worker
costs the chunks then in flight a retry one sample at a time.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import sqlite3
import sys
import time
import traceback
from pathlib import Path

import numpy as np
from tqdm import tqdm

SCHEMA_VERSION = 1
RUNS = ("pid", "pd_mpc")
PERTURB_SIDES = ("plant", "model")
DB_NAME = "montecarlo.sqlite"
# Samples per ensemble at most: the cost per member falls with the ensemble's size (PD + MPC,
# 6 s: 0.9 s alone, 0.10 s per member in an ensemble of 100), and its logs take ~1 MB per sample.
DEFAULT_CHUNK = 100


class SweepConfigError(ValueError):
    """The sweep's options are invalid or do not match an existing database."""


# ---------------------------------------------------------------------------
# One sample (runs in a worker process)
# ---------------------------------------------------------------------------


def sample_config(task: dict):
    """The two ClosedLoopConfigs (pid, pd_mpc) and the sampled parameters of ``task``."""
    from ffsms_drake.analysis.sampling import apply_factors, saltelli_factors, sample_factors
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.scenarios.scenario import load_scenario

    if task.get("method", "random") == "sobol":
        factors = saltelli_factors(task["seed"], task["n_base"])[task["id"]]
    else:
        factors = sample_factors(task["seed"], task["id"])
    params = apply_factors(FFSMSParameters.nominal(), factors)
    sc = load_scenario("s1")
    sc.base.disturbance = [0.0, 0.0, 0.0]  # Section 5.3: parametric uncertainty only
    spec = sc.base.plant_params if task["perturb"] == "plant" else sc.base.model_params
    spec.params.m, spec.params.I, spec.params.l, spec.params.r = (list(params.m), list(params.I),
                                                                  list(params.l), list(params.r))
    if task.get("fault") == "singular":  # testing aid: a path through a dynamic singularity
        sc.base.trajectory.end = [-3.5, 2.5, 150.0]
    cfgs = {run: sc.run_config(run, plant=task["plant"], t_final=task.get("t_final")) for run in RUNS}
    return sc, cfgs, factors, params


def _after(t_fault, action):
    """A simulator hook installing a monitor that calls ``action(context)`` once t > t_fault."""
    from pydrake.systems.framework import EventStatus

    def hook(sim):
        def monitor(ctx):
            if ctx.get_time() > t_fault:
                action(ctx)
            return EventStatus.Succeeded()
        sim.set_monitor(monitor)
    return hook


def _raise_system_exit(ctx):
    raise SystemExit("fault injected: SystemExit from a Drake monitor")


def _poison_state(ctx):
    x = ctx.get_continuous_state_vector().CopyToVector()
    x[:] = np.nan
    ctx.SetContinuousState(x)


def _fault_hook(kind):
    """Testing aids that make a sample fail from inside the simulation in a given way."""
    if kind == "integrator":
        def hook(sim):
            integ = sim.get_mutable_integrator()
            integ.set_fixed_step_mode(False)
            integ.set_target_accuracy(1e-14)
            integ.set_requested_minimum_step_size(1e-3)
            integ.set_throw_on_minimum_step_size_violation(True)
        return hook
    if kind == "system_exit":
        return _after(0.05, _raise_system_exit)
    if kind == "nan":
        return _after(0.05, _poison_state)
    if kind == "crash":  # the worker process dies (as on a segfault), no exception to catch
        return _after(0.05, lambda ctx: os._exit(70))
    return None


def run_sample(task: dict) -> dict:
    """Simulate one sample; never raises: failures are returned as the row's status.

    Args:
        task: {"id", "seed", "perturb", "plant", "t_final", optional "fault"}.

    Returns:
        a row dict: id, seed, factors, params, status ("ok"/"failed"), error,
        wall_time_s and metrics {run: metrics as in metrics.json}.
    """
    t0 = time.perf_counter()
    row = _base_row(task)
    try:
        _simulate_alone(row, _prepare(task, row), _fault_hook(task.get("fault")))
    except BaseException as e:  # noqa: BLE001 - SystemExit from pydrake must not end the sweep
        row["error"] = _error_text(e)
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _prepare(task, row) -> dict:
    """The sample's configs {run: ClosedLoopConfig}; fills the row's factors and parameters and
    refuses an unreachable start or a singular path (raises)."""
    from ffsms_drake.scenarios.chapter5 import check_scenario

    sc, cfgs, factors, params = sample_config(task)
    row["factors"] = [float(x) for x in factors]
    row["params"] = params.as_dict()
    check_scenario(sc, task["plant"], task.get("t_final"), runs=RUNS)  # reachability, singular paths
    return cfgs


def _simulate_alone(row, cfgs, hook=None) -> None:
    """Run each controller of one sample in its own closed loop; the row becomes "ok" (or this raises)."""
    from ffsms_drake.diagrams.closed_loop import simulate

    row["metrics"] = {run: _checked_metrics(run, simulate(cfg, on_simulator=hook)) for run, cfg in cfgs.items()}
    row["status"] = "ok"


def _error_text(e: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(e), e)).strip()


def _base_row(task):
    return {"id": int(task["id"]), "seed": int(task["seed"]), "status": "failed", "error": None,
            "factors": None, "params": None, "metrics": None}


def _checked_metrics(run, r):
    from ffsms_drake.analysis.metrics import run_metrics

    m = run_metrics(r.t, r.error, r.tau, qp_stats=r.qp_stats)
    if not all(math.isfinite(v) for k in ("max_abs_error", "max_abs_torque") for v in m[k]):
        raise FloatingPointError(f"{run}: non-finite metrics {m['max_abs_error']}")
    return m


def run_chunk(tasks: list) -> list:
    """Simulate a chunk of samples; never raises. Returns their rows (as :func:`run_sample`).

    Samples on the analytic plant without a fault run as one ensemble per
    controller, which gives each the very numbers it gets alone; if anything
    in the ensemble fails, those samples run again one at a time so the
    failure lands on its own sample. The others (the MultibodyPlant, the
    testing faults) run alone. ``wall_time_s`` of an ensemble's row is its
    share of the chunk's time.
    """
    group, alone = [], []
    for t in tasks:
        (alone if t.get("fault") or t["plant"] != "analytic" else group).append(t)
    rows = [run_sample(t) for t in alone]
    if len(group) == 1:
        rows.append(run_sample(group[0]))
    elif group:
        rows += _run_ensemble(group)
    return sorted(rows, key=lambda r: r["id"])


def _run_ensemble(tasks):
    from ffsms_drake.diagrams.ensemble import simulate_ensemble

    t0 = time.perf_counter()
    rows, members = [], []
    for task in tasks:
        row = _base_row(task)
        try:
            members.append((row, _prepare(task, row)))
        except Exception as e:  # noqa: BLE001 - stored as this sample's failure
            row["error"], row["wall_time_s"] = _error_text(e), 0.0
            rows.append(row)
    if not members:
        return rows
    try:
        metrics = [{} for _ in members]
        for run in RUNS:
            results = simulate_ensemble([cfgs[run] for _, cfgs in members])
            for i, r in enumerate(results):
                metrics[i][run] = _checked_metrics(run, r)
    except (Exception, SystemExit):  # isolate the failure: one sample at a time, already prepared
        for row, cfgs in members:
            t1 = time.perf_counter()
            try:
                _simulate_alone(row, cfgs)
            except BaseException as e:  # noqa: BLE001 - as in run_sample
                row["metrics"], row["error"] = None, _error_text(e)
            row["wall_time_s"] = time.perf_counter() - t1
            rows.append(row)
        return rows
    share = (time.perf_counter() - t0) / len(members)
    for (row, _), m in zip(members, metrics):
        row.update(metrics=m, status="ok", wall_time_s=share)
        rows.append(row)
    return rows


def chunks_of(tasks: list, workers: int, max_size: int) -> list:
    """Consecutive chunks of ``tasks``: an equal share per worker, at most ``max_size`` each."""
    size = max(1, min(max_size, math.ceil(len(tasks) / max(1, workers))))
    return [tasks[k:k + size] for k in range(0, len(tasks), size)]


# ---------------------------------------------------------------------------
# Storage
# ---------------------------------------------------------------------------


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(str(path), timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=FULL")
    con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    con.execute("""CREATE TABLE IF NOT EXISTS samples (
        id INTEGER PRIMARY KEY, seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT,
        factors TEXT, params TEXT, metrics TEXT, wall_time_s REAL)""")
    return con


def _store(con, row) -> None:
    con.execute("INSERT OR REPLACE INTO samples VALUES (?, ?, ?, ?, ?, ?, ?, ?)", (
        row["id"], row["seed"], row["status"], row["error"],
        json.dumps(row["factors"]), json.dumps(row["params"]), json.dumps(row["metrics"]), row["wall_time_s"]))
    con.commit()


def load_rows(db_path) -> list:
    """All stored sample rows (dicts with decoded JSON), ordered by id."""
    con = sqlite3.connect(str(db_path))
    try:
        cur = con.execute("SELECT id, seed, status, error, factors, params, metrics, wall_time_s FROM samples ORDER BY id")
        keys = ("id", "seed", "status", "error", "factors", "params", "metrics", "wall_time_s")
        rows = []
        for rec in cur.fetchall():
            r = dict(zip(keys, rec))
            for k in ("factors", "params", "metrics"):
                r[k] = json.loads(r[k]) if r[k] is not None else None
            rows.append(r)
        return rows
    finally:
        con.close()


def load_meta(db_path) -> dict:
    con = sqlite3.connect(str(db_path))
    try:
        return {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
    finally:
        con.close()


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------


class _Progress:
    """Sweep progress: a tqdm bar (rate, ETA, failures) on a terminal; one plain line per
    sample otherwise, so a log file shows which sample failed and why."""

    def __init__(self, total, stream=None):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.perf_counter()
        self.bar = tqdm(total=total, file=self.stream, unit="sample", disable=not self.tty,
                        dynamic_ncols=True)

    def update(self, row):
        self.done += 1
        self.failed += row["status"] != "ok"
        if self.tty:
            self.bar.set_postfix(failed=self.failed, refresh=False)
            self.bar.update(1)
            if self.done == self.total:
                self.bar.close()
            return
        eta = (time.perf_counter() - self.t0) / self.done * (self.total - self.done)
        state = "ok" if row["status"] == "ok" else f"FAILED: {row['error'].splitlines()[-1][:120]}"
        self.stream.write(f"sample {row['id']}: {state} ({row['wall_time_s']:.2f} s); "
                          f"{self.done}/{self.total} done, ETA {eta:.0f} s\n")
        self.stream.flush()


def _local_pool(workers):
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _failed_row(t, message):
    return {**_base_row(t), "error": message, "wall_time_s": 0.0}


def _pool_round(chunks, workers, on_row):
    """Run ``chunks`` in one process pool and report their rows; returns the chunks left
    unfinished (in submission order) when a worker died, else []."""
    pool = _local_pool(workers)
    futures = [pool.submit(run_chunk, c) for c in chunks]
    reported = set()
    broken = False
    try:
        for fut in cf.as_completed(futures):
            try:
                rows = fut.result()
            except cf.process.BrokenProcessPool:
                broken = True
                break
            reported.add(fut)
            for row in rows:
                on_row(row)
    finally:
        pool.shutdown(wait=not broken, cancel_futures=True)
    left = []
    for fut, chunk in zip(futures, chunks):  # chunks that finished before the break still count
        if fut in reported:
            continue
        if fut.done() and not fut.cancelled() and fut.exception() is None:
            for row in fut.result():
                on_row(row)
        else:
            left.append(chunk)
    return left


def _run_local(chunks, workers, on_row):
    """Run chunks in a process pool. If a worker dies, the pool loses every chunk in flight:
    those (at most ``workers``, the first unfinished ones, since a pool starts chunks in
    order) run again one sample at a time in a single worker, so the next death points at
    its sample, and the chunks not yet started go whole to a fresh pool."""
    left = _pool_round(chunks, workers, on_row)
    while left:
        in_flight, not_started = left[:workers], left[workers:]
        _run_singly([t for c in in_flight for t in c], on_row)
        left = _pool_round(not_started, workers, on_row) if not_started else []


def _run_singly(tasks, on_row):
    """Run ``tasks`` one per chunk in one worker; a sample whose worker dies twice is
    stored as failed and the others complete."""
    queue = [[t] for t in tasks]
    deaths = {}
    while queue:
        left = _pool_round(queue, 1, on_row)
        if not left:
            break
        culprit = left[0][0]  # one worker runs its tasks in order: the first unfinished was running
        deaths[culprit["id"]] = deaths.get(culprit["id"], 0) + 1
        if deaths[culprit["id"]] >= 2:
            on_row(_failed_row(culprit, "worker process died while running this sample"))
            left = left[1:]
        queue = left


def _run_dask(tasks, scheduler, on_row, chunk):
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise SweepConfigError("--scheduler needs Dask: pip install 'ffsms-drake[mc]'") from e
    cluster = None
    if scheduler.startswith("local:"):
        n = int(scheduler.split(":", 1)[1])
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        n_workers = max(1, len(client.nthreads()))
        futures = {client.submit(run_chunk, c, pure=False): c for c in chunks_of(tasks, n_workers, chunk)}
        pending = as_completed(list(futures))
        for fut in pending:
            c = futures.pop(fut)
            try:
                rows = fut.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: the chunk's worker died
                if len(c) > 1:  # again one sample per task: only the sample that kills workers fails
                    for t in c:
                        single = client.submit(run_chunk, [t], pure=False)
                        futures[single] = [t]
                        pending.add(single)
                    continue
                rows = [_failed_row(t, f"Dask: {type(e).__name__}: {e}") for t in c]
            for row in rows:
                on_row(row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def sweep(out_dir, *, samples=200, seed=0, workers=None, scheduler=None, resume=False, force=False,
          plant="analytic", perturb="plant", t_final=None, method="random", faults=None,
          chunk=None, progress_stream=None) -> dict:
    """Run (or resume) a sweep into ``out_dir``; returns a summary {ok, failed, total, wall_time_s}.

    Args:
        samples: number of samples (ids 0 .. samples-1).
        seed: sweep seed; sample i uses the generator seeded with [seed, i].
        workers: local processes (default: one per core); ignored with ``scheduler``.
        scheduler: a Dask scheduler address, or "local:N" for a LocalCluster of N workers.
        resume: run only the samples missing from an existing database of the same sweep.
        force: start over, deleting an existing database.
        plant: "analytic" (default) or "multibody".
        perturb: "plant" (Section 5.3.1) or "model" (the controller's parameters, as in 5.3.2).
        t_final: shorter horizon for quick checks (default the full 6 s).
        method: "random" (uniform samples, Section 5.3.1) or "sobol": Saltelli's design with
            ``samples`` base points (a power of 2), i.e. samples (2 k + 2) simulations, for
            variance-based Sobol indices.
        faults: {id: kind} testing aid ("integrator", "system_exit", "nan", "singular", "crash").
        chunk: samples per chunk at most (default ``DEFAULT_CHUNK``); chunks are an
            equal share per worker below that. It changes no result, only the speed
            and how much a kill loses.

    Raises:
        SweepConfigError: bad options, or a database of another sweep without --force.
    """
    if not (isinstance(samples, int) and samples >= 1):
        raise SweepConfigError(f"--samples must be a positive integer, got {samples!r}")
    if method not in ("random", "sobol"):
        raise SweepConfigError(f"--method must be random or sobol, got {method!r}")
    n_base = None
    if method == "sobol":
        if samples < 2 or samples & (samples - 1):
            raise SweepConfigError(f"--method sobol needs --samples a power of 2 (base points), got {samples}")
        from ffsms_drake.analysis.sampling import FACTORS

        n_base, samples = samples, samples * (2 * len(FACTORS) + 2)
    if perturb not in PERTURB_SIDES:
        raise SweepConfigError(f"perturb must be one of {', '.join(PERTURB_SIDES)}, got {perturb!r}")
    if plant not in ("analytic", "multibody"):
        raise SweepConfigError(f"--plant must be analytic or multibody, got {plant!r}")
    if t_final is not None and not t_final > 0:
        raise SweepConfigError(f"--t-final must be > 0, got {t_final}")
    if chunk is not None and not (isinstance(chunk, int) and chunk >= 1):
        raise SweepConfigError(f"--chunk must be a positive integer, got {chunk!r}")
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    workers = workers or multiprocessing.cpu_count()
    if workers < 1:
        raise SweepConfigError(f"--workers must be >= 1, got {workers}")
    out = Path(out_dir)
    db = out / DB_NAME
    meta = {"schema": SCHEMA_VERSION, "samples": samples, "seed": int(seed), "plant": plant,
            "perturb": perturb, "t_final": t_final, "method": method, "n_base": n_base}
    if db.exists() and not resume:
        if not force:
            raise SweepConfigError(f"{db} exists; pass --resume to continue it or --force to start over")
        for p in out.glob(DB_NAME + "*"):
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    con = _connect(db)
    try:
        stored = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
        if stored and stored != meta:
            diff = {k: (stored.get(k), meta[k]) for k in meta if stored.get(k) != meta[k]}
            raise SweepConfigError(f"{db} holds another sweep (stored vs requested: {diff}); use --force")
        for k, v in meta.items():
            con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, json.dumps(v)))
        con.commit()
        done = {i for (i,) in con.execute("SELECT id FROM samples")}
        tasks = [{"id": i, "seed": int(seed), "perturb": perturb, "plant": plant, "t_final": t_final,
                  "method": method, "n_base": n_base,
                  **({"fault": faults[i]} if faults and i in faults else {})}
                 for i in range(samples) if i not in done]
        prog = _Progress(len(tasks), progress_stream)
        t0 = time.perf_counter()

        def on_row(row):
            _store(con, row)
            prog.update(row)

        if tasks:
            if scheduler:
                _run_dask(tasks, scheduler, on_row, chunk)
            else:
                _run_local(chunks_of(tasks, workers, chunk), workers, on_row)
        counts = dict(con.execute("SELECT status, COUNT(*) FROM samples GROUP BY status").fetchall())
    finally:
        con.close()
    return {"ok": counts.get("ok", 0), "failed": counts.get("failed", 0), "total": samples,
            "ran": len(tasks), "wall_time_s": time.perf_counter() - t0}


def rerun_sample(out_dir, sample_id: int) -> dict:
    """Re-run one stored sample alone from its id and seed; returns the fresh row."""
    meta = load_meta(Path(out_dir) / DB_NAME)
    task = {"id": int(sample_id), "seed": meta["seed"], "perturb": meta["perturb"], "plant": meta["plant"],
            "t_final": meta["t_final"], "method": meta.get("method", "random"), "n_base": meta.get("n_base")}
    return run_sample(task)


def export_csv(out_dir, path=None) -> Path:
    """Write the sample table as CSV (one row per sample, factors and per-run metrics flattened)."""
    import csv
    import io

    from ffsms_drake.analysis.sampling import FACTOR_NAMES
    from ffsms_drake.common.io import write_text_atomic

    out = Path(out_dir)
    rows = load_rows(out / DB_NAME)
    path = Path(path) if path else out / "samples.csv"
    keys = ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque")
    header = ["id", "seed", "status", "error", "wall_time_s"] + [f"factor_{n}" for n in FACTOR_NAMES]
    header += [f"{run}_{k}_{ax}" for run in RUNS for k in keys for ax in ("x", "y", "theta")]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in rows:
        line = [r["id"], r["seed"], r["status"], (r["error"] or "").replace("\n", " "), r["wall_time_s"]]
        line += r["factors"] or [""] * len(FACTOR_NAMES)
        for run in RUNS:
            for k in keys:
                line += (r["metrics"][run][k] if r["metrics"] else ["", "", ""])
        w.writerow(line)
    return write_text_atomic(path, buf.getvalue())
