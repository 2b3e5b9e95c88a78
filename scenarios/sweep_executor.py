"""Running a sweep's samples: one sample, a chunk, a local process pool, a Dask cluster, retries.

A task is a plain dict (picklable, so a spawned worker or a Dask worker rebuilds the sample from
it alone): {"id", "seed", "perturb", "plant", "t_final", "method", "n_base", "h_range", "model_h",
"scenario" (None: the thesis arm; else the robot scenario's path), "runs"}. ``run_sample`` never
raises: a failure is the row's status, with its message.

Samples run in chunks, each in a worker process. On the thesis arm's analytic plant a chunk runs as
one ensemble per controller that ensembles take (``diagrams.ensemble``: PID and PD + MPC), whose
members' numbers are bit for bit those of the samples run alone; the task's other runs (``--runs``:
an NMPC, a min-max MPC, ...) run sample by sample through ``sweep_loop``, and one of them failing
fails its sample only. A robot's samples run one after another through the worker's reused
diagram (``sweep_loop``), bit for bit those of a fresh one. So neither the chunking nor the number
of workers changes a result (but for an NMPC run's recorded solve times, ``metrics[run]["nmpc"]``,
which are wall clock). Any failure inside a chunk (an exception, a ``SystemExit`` from inside
Drake) makes it run again one sample at a time, so each failure lands on its own sample. A worker
that dies costs the chunks then in flight a retry one sample at a time in a single worker; a sample
whose worker dies twice is stored as failed. SIGINT/SIGTERM in the main process stop the workers at
once; the workers ignore SIGINT, so a Ctrl-C on the terminal's process group never lands in a sample
as its "failure".

Tests reach inside a sample through a task's "hook": "module:function", imported in the worker and
called with the task; it returns (edit, on_simulator): ``edit(scenario)`` changes the scenario before
the sample's configs are made, ``on_simulator(simulator)`` is given each run's Simulator. A sample
with a hook runs alone. The production code defines no hook.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import math
import multiprocessing
import os
import signal
import sys
import time
import traceback

import numpy as np
from tqdm import tqdm

from ffsms_drake.common.signals import die_with_parent

# ---------------------------------------------------------------------------
# One sample, one chunk (in a worker process)
# ---------------------------------------------------------------------------


def task_hook(task):
    """(edit, on_simulator) of ``task``'s test hook (see the module's docstring), or (None, None)."""
    path = task.get("hook")
    if not path:
        return None, None
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)(task)


def runs_alone(task) -> bool:
    """A sample an ensemble cannot run: a robot's, the MultibodyPlant, a test hook, h_CM != 0 (plant
    or model)."""
    from ffsms_drake.scenarios.sweep_sampling import task_h_cm

    if task.get("scenario") is not None or task.get("hook") or task["plant"] != "analytic":
        return True
    if task.get("h_range") is None and not task.get("model_h"):
        return False
    return any(h != 0.0 for h in task_h_cm(task))


def run_sample(task: dict) -> dict:
    """Simulate one sample; never raises: failures are returned as the row's status.

    Returns:
        a row dict: id, seed, factors, params, status ("ok"/"failed"), error,
        wall_time_s and metrics {run: metrics as in metrics.json}.
    """
    t0 = time.perf_counter()
    row = base_row(task)
    try:
        edit, on_simulator = task_hook(task)
        simulate_alone(row, prepare(task, row, edit), on_simulator)
    except KeyboardInterrupt:  # the user's, not the sample's (rerun_sample runs in the main process)
        raise
    except BaseException as e:  # noqa: BLE001 - SystemExit from pydrake must not end the sweep
        row["error"] = error_text(e)
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def prepare(task, row, edit=None) -> dict:
    """The sample's configs {run: config}; fills the row's factors and parameters. A thesis sample
    refuses an unreachable start or a singular path (raises); a robot's scenario was checked whole
    before the sweep started."""
    from ffsms_drake.scenarios.sweep_sampling import robot_sample, thesis_sample

    if task.get("scenario") is not None:
        _, cfgs, factors, params = robot_sample(task, edit)
        row["factors"], row["params"] = [float(x) for x in factors], params
        return cfgs
    from ffsms_drake.scenarios.chapter5 import check_scenario
    from ffsms_drake.scenarios.sweep_store import THESIS_RUNS

    sc, cfgs, factors, params = thesis_sample(task, edit)
    row["factors"] = [float(x) for x in factors]
    row["params"] = params.as_dict()
    if task.get("h_range") is not None:  # the sample's drawn h_CM (a sweep without it: rows as before)
        row["params"]["h_cm"] = float(cfgs["pid"].plant_h_cm())
    check_scenario(sc, task["plant"], task.get("t_final"), runs=THESIS_RUNS)  # reachability, singular paths
    return cfgs


def simulate_alone(row, cfgs, hook=None) -> None:
    """Run each controller of one sample in its own closed loop (a robot's through the worker's
    reused diagram where that changes nothing); the row becomes "ok" (or this raises)."""
    from ffsms_drake.scenarios.sweep_loop import simulate_sample

    row["metrics"] = {run: checked_metrics(run, simulate_sample(cfg, on_simulator=hook, reuse=hook is None))
                      for run, cfg in cfgs.items()}
    row["status"] = "ok"


def error_text(e: BaseException) -> str:
    """The exception's type and message, as stored in a failed row."""
    return "".join(traceback.format_exception_only(type(e), e)).strip()


def base_row(task):
    """A failed row of ``task`` with nothing filled in yet."""
    return {"id": int(task["id"]), "seed": int(task["seed"]), "status": "failed", "error": None,
            "factors": None, "params": None, "metrics": None}


def failed_row(task, message):
    """The row of a sample that failed outside its simulation (a dead worker, a value not storable)."""
    return {**base_row(task), "error": message, "wall_time_s": 0.0}


def checked_metrics(run, r):
    """``run_metrics`` of one run's result; FloatingPointError if any is not finite (a stored NaN or
    inf would make the row's JSON invalid)."""
    from ffsms_drake.analysis.metrics import run_metrics

    m = run_metrics(r.t, r.error, r.tau, qp_stats=r.qp_stats)
    if r.nmpc_stats:  # the NMPC's solver account; its solve times are wall clock (the run's compute time)
        st = np.asarray(r.solve_times if r.solve_times is not None else [], float)
        m["nmpc"] = {**{k: int(r.nmpc_stats[k]) for k in ("solves", "failures", "fallbacks") if k in r.nmpc_stats},
                     "solve_time_s": {"median": float(np.median(st)), "p95": float(np.percentile(st, 95)),
                                      "count": int(st.size)} if st.size else None}
    if r.tube_e_max is not None:  # the tube MPC's stated error bound, per axis
        m["tube_e_max"] = [float(x) for x in r.tube_e_max]
    if not all(math.isfinite(v) for k in ("max_abs_error", "max_abs_torque") for v in m[k]):
        raise FloatingPointError(f"{run}: non-finite metrics {m['max_abs_error']}")
    bad = [k for k, v in m.items() if isinstance(v, list) and not all(math.isfinite(x) for x in v)]
    if bad:
        raise FloatingPointError(f"{run}: non-finite metrics {', '.join(bad)}")
    return m


def run_chunk(tasks: list) -> list:
    """Simulate a chunk of samples; never raises. Returns their rows (as :func:`run_sample`).

    The thesis arm's samples on the analytic plant without a hook run as one ensemble per
    controller, which gives each the very numbers it gets alone; if anything in the ensemble
    fails, those samples run again one at a time so the failure lands on its own sample. The
    others (a robot's, the MultibodyPlant, a hook, a plant or model h_CM other than 0) run alone.
    ``wall_time_s`` of an ensemble's row is its share of the chunk's time.
    """
    group, alone = [], []
    for t in tasks:
        (alone if runs_alone(t) else group).append(t)
    rows = [run_sample(t) for t in alone]
    if len(group) == 1:
        rows.append(run_sample(group[0]))
    elif group:
        rows += _run_ensemble(group)
    return sorted(rows, key=lambda r: r["id"])


def _ensembles(members) -> dict:
    """{run: whether the members' configs of ``run`` run as one ensemble} (PID and PD + MPC do; an NMPC,
    a tube or min-max MPC, ... do not: ``diagrams.ensemble.check_ensemble`` says which)."""
    from ffsms_drake.diagrams.ensemble import EnsembleError, check_ensemble

    out = {}
    for run in members[0][1]:
        try:
            check_ensemble([cfgs[run] for _, cfgs in members])
            out[run] = True
        except EnsembleError:
            out[run] = False
    return out


def _run_ensemble(tasks):
    from ffsms_drake.diagrams.ensemble import simulate_ensemble
    from ffsms_drake.scenarios.sweep_loop import simulate_sample

    t0 = time.perf_counter()
    rows, members = [], []
    for task in tasks:
        row = base_row(task)
        try:
            members.append((row, prepare(task, row)))
        except Exception as e:  # noqa: BLE001 - stored as this sample's failure
            row["error"], row["wall_time_s"] = error_text(e), 0.0
            rows.append(row)
    if not members:
        return rows
    ensemble = _ensembles(members)
    try:
        metrics = [{} for _ in members]
        for run, together in ensemble.items():
            if together:
                results = simulate_ensemble([cfgs[run] for _, cfgs in members])
                for i, r in enumerate(results):
                    metrics[i][run] = checked_metrics(run, r)
    except (Exception, SystemExit):  # isolate the failure: one sample at a time, already prepared
        for row, cfgs in members:
            t1 = time.perf_counter()
            try:
                simulate_alone(row, cfgs)
            except KeyboardInterrupt:
                raise
            except BaseException as e:  # noqa: BLE001 - as in run_sample
                row["metrics"], row["error"] = None, error_text(e)
            row["wall_time_s"] = time.perf_counter() - t1
            rows.append(row)
        return rows
    share = (time.perf_counter() - t0) / len(members)
    for (row, cfgs), m in zip(members, metrics):
        t1 = time.perf_counter()
        try:  # the runs no ensemble takes, sample by sample; a failure is this sample's
            for run, together in ensemble.items():
                if not together:
                    m[run] = checked_metrics(run, simulate_sample(cfgs[run]))
            row.update(metrics={run: m[run] for run in cfgs}, status="ok")
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # noqa: BLE001 - as in run_sample
            row["metrics"], row["error"] = None, error_text(e)
        row["wall_time_s"] = share + time.perf_counter() - t1
        rows.append(row)
    return rows


def chunks_of(tasks: list, workers: int, max_size: int) -> list:
    """Consecutive chunks of ``tasks``: an equal share per worker, at most ``max_size`` each."""
    size = max(1, min(max_size, math.ceil(len(tasks) / max(1, workers))))
    return [tasks[k:k + size] for k in range(0, len(tasks), size)]


# ---------------------------------------------------------------------------
# Progress
# ---------------------------------------------------------------------------


class Progress:
    """Sweep progress: a tqdm bar (rate, ETA, failures) on a terminal; one plain line per
    sample otherwise, so a log file shows which sample failed and why."""

    def __init__(self, total, stream=None):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.perf_counter()
        # no bar off a terminal: even a disabled tqdm starts its monitor thread, which then outlives
        # the sweep (and keeps the report from drawing its figures in a forked child)
        self.bar = tqdm(total=total, file=self.stream, unit="sample", dynamic_ncols=True) if self.tty else None

    def update(self, row):
        """Count one finished sample (and a failure) and move the bar."""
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

    def close(self):
        """End the bar (a no-op once complete), so a message after an interrupted sweep starts a line."""
        if self.tty:
            self.bar.close()


# ---------------------------------------------------------------------------
# A local process pool
# ---------------------------------------------------------------------------


def _init_worker(parent_pid):
    # A Ctrl-C reaches the terminal's whole process group: the main process stops the sweep and
    # the workers; in a worker it would only be caught by run_sample and stored as a "failure".
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)  # a sweep killed with SIGKILL takes its workers with it (#29)


def _fresh_workers(chunks) -> bool:
    """Whether each chunk gets a fresh worker: a thesis sweep with runs no ensemble takes (``--runs``).
    Its worker's memory grows with every sample those runs build (measured: 1.4 GB to 2.9 GB over 16
    samples of the robust comparison's nine runs, so ~8 GB a worker by sample 100); a worker per chunk
    bounds it at the cost of one start (seconds) per chunk of minutes. A robot's sweep keeps its workers,
    whose reused diagrams are their speed; the default thesis sweep has two chunks anyway."""
    from ffsms_drake.scenarios.sweep_store import THESIS_RUNS

    return any(t.get("scenario") is None and not set(t.get("runs") or THESIS_RUNS) <= set(THESIS_RUNS)
               for c in chunks for t in c)


def _local_pool(workers, fresh=False):
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_init_worker, initargs=(os.getpid(),),
                                  max_tasks_per_child=1 if fresh else None)


def _kill_workers(pool) -> None:
    """End a pool's workers now (an interrupted sweep must not wait for their chunks to finish;
    the executor offers no public way before Python 3.14)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass


def pool_round(chunks, workers, on_row):
    """Run ``chunks`` in one process pool and report their rows; returns the chunks left
    unfinished (in submission order) when a worker died, else []."""
    pool = _local_pool(workers, _fresh_workers(chunks))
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
    except BaseException:  # SIGINT/SIGTERM (or the store failing): stop the workers, keep what is stored
        broken = True
        _kill_workers(pool)
        raise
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


def run_local(chunks, workers, on_row):
    """Run chunks in a process pool. If a worker dies, the pool loses every chunk in flight:
    those (at most ``workers``, the first unfinished ones, since a pool starts chunks in
    order) run again one sample at a time in a single worker, so the next death points at
    its sample, and the chunks not yet started go whole to a fresh pool."""
    left = pool_round(chunks, workers, on_row)
    while left:
        in_flight, not_started = left[:workers], left[workers:]
        _run_singly([t for c in in_flight for t in c], on_row)
        left = pool_round(not_started, workers, on_row) if not_started else []


def _run_singly(tasks, on_row):
    """Run ``tasks`` one per chunk in one worker; a sample whose worker dies twice is
    stored as failed and the others complete."""
    queue = [[t] for t in tasks]
    deaths = {}
    while queue:
        left = pool_round(queue, 1, on_row)
        if not left:
            break
        culprit = left[0][0]  # one worker runs its tasks in order: the first unfinished was running
        deaths[culprit["id"]] = deaths.get(culprit["id"], 0) + 1
        if deaths[culprit["id"]] >= 2:
            on_row(failed_row(culprit, "worker process died while running this sample"))
            left = left[1:]
        queue = left


# ---------------------------------------------------------------------------
# A Dask cluster (its connection: sweep_dask)
# ---------------------------------------------------------------------------


def run_dask(tasks, client, on_row, chunk):
    """Run ``tasks`` in chunks on a connected Dask ``client``; a chunk whose worker died is retried
    one sample per task, so only the sample that kills workers fails."""
    from dask.distributed import as_completed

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
            rows = [failed_row(t, f"Dask: {type(e).__name__}: {e}") for t in c]
        for row in rows:
            on_row(row)
