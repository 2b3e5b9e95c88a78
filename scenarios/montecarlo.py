"""Monte-Carlo over parametric uncertainty (Section 5.3.1): sweep, storage, re-runs.

Each sample draws the Eq. (5-15) factors from its own seeded generator
(``ffsms_drake.analysis.sampling``), applies them to the plant (as in 5.3.1) or to the
controller's model (as in 5.3.2), and runs PID and PD + MPC on the Table 5-2
trajectory (Scenario 1 without its disturbance), on the analytic plant by
default. With ``h_range`` (``--h-range LO HI``) the plant's angular momentum about its CM,
h_CM in kg m^2/s, is a parametric uncertainty too: sample ``i`` draws it uniform in
[LO, HI] from a generator of its own (``sampling.sample_h_cm``, seeded [seed, i, 1]), so
its factors are those of the sweep without it; every controller assumes ``model_h``
(``--model-h``, default the scenario's own: 0 for S1, a controller that ignores the
momentum). Its h_CM is stored in the row's ``params`` as ``h_cm``; a sample whose plant or
model h_CM is not 0 runs alone (ensembles run h_CM = 0 only). Results go to ``DIR/montecarlo.sqlite``, one row per sample committed
as soon as its chunk finishes, so a killed sweep loses only the chunks in
flight and ``resume`` runs only the missing samples. Chunks run in separate
processes; on the analytic plant each chunk runs as one ensemble per controller
(``diagrams.ensemble``), whose members' numbers are bit for bit those of the
samples run alone, so neither the chunking nor the number of workers changes a
result. Any failure inside a chunk (an exception, a ``SystemExit`` from inside
Drake) makes it run again one sample at a time, so each failure is stored as
that sample's failure with its message and the sweep goes on; a crashed worker
costs the chunks then in flight a retry one sample at a time.

At the edges:

- every option is checked before anything is written (``SweepConfigError``, named after
  the command-line flag), and a Dask scheduler is reached (with a time-out) before the store
  is created;
- one process at a time works on a sweep folder: ``sweep`` holds the folder's lock
  (``common.io.exclusive_lock``) from before it looks at the store to its return, through
  ``force``'s deletion and ``resume``; a second process is refused, never runs the same samples,
  and ``force`` never deletes a live sweep;
- a store is read read-only and checked whole (SQLite's ``quick_check``, the tables, the
  columns, every row's JSON) before anything is written to it; a damaged one raises
  ``StoreError`` naming the file and the row, and is left byte for byte as it was;
- SIGINT/SIGTERM in the main process stop the workers at once; every row already stored stays
  (``resume`` runs the rest); the workers ignore SIGINT, so a Ctrl-C on the terminal's process
  group never lands in a sample as its "failure";
- no JSON written here holds NaN or Infinity (Python's ``json`` would write them, which is not JSON).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import json
import math
import multiprocessing
import os
import signal
import socket
import sqlite3
import sys
import threading
import time
import traceback
import urllib.parse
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
# The shortest horizon accepted: one step of the coarsest fixed integrator step of the two runs
# (PID: RK5 at 1/128 s; PD + MPC: RK3 at the MPC's 1/1024 s, ``diagrams.loop_config.auto_simulator``).
# Below it no run completes a step: the metrics are finite down to ~1e-300 s (at 5e-324 s the
# torque rate overflows to inf) but describe the initial state only (e.g. a theta error that is
# exactly 0 in every sample, whose sensitivities are 0/0).
MIN_T_FINAL = 1.0 / 128.0
SEED_MAX = 2**63 - 1  # SQLite's INTEGER
# Seconds to wait for a Dask scheduler before refusing --scheduler (Dask's own default is 30 s).
SCHEDULER_TIMEOUT_S = 5.0
_SAMPLE_COLUMNS = ("id", "seed", "status", "error", "factors", "params", "metrics", "wall_time_s")
_META_KEYS = ("schema", "samples", "seed", "plant", "perturb", "t_final", "method", "n_base", "h_range", "model_h")
# The command-line flag of each meta key that names an h_CM option (a resume mismatch names it).
_H_FLAGS = {"h_range": "--h-range", "model_h": "--model-h"}
# The metrics the report and the CSV read: an "ok" row without them (finite, one per axis) is damaged.
_REPORTED_METRICS = ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque")
# What ``montecarlo-report`` writes into the sweep folder; ``force`` removes these with the store, so
# no report of an older sweep is left next to a new one.
REPORT_FILES = ("REPORT.md", "analysis.json", "samples.csv", "fig_5_11_errors.png",
                *(f"fig_5_12_sensitivity_{run}.png" for run in RUNS), *(f"fig_sobol_{run}.png" for run in RUNS),
                "fig_h_cm_errors.png")


class SweepConfigError(ValueError):
    """The sweep's options are invalid or do not match an existing database."""


class StoreError(SweepConfigError):
    """A sweep's database cannot be read, is damaged or is not a Monte-Carlo store; it was not
    written to. The message names the file (and the row) and what to do."""


class SweepRunError(RuntimeError):
    """The sweep could not go on (e.g. its database cannot be written); the rows stored so far stay."""


# ---------------------------------------------------------------------------
# One sample (runs in a worker process)
# ---------------------------------------------------------------------------


def put_parameters(spec, params) -> None:
    """Make the thesis arm of ``spec`` (a loop's ``robot`` or ``model``) hold ``params``: a sample's
    own inertias, none scaled; a captured object stays."""
    spec.thesis_arm = dataclasses.replace(spec.arm(), m=list(params.m), I=list(params.I), l=list(params.l),
                                          r=list(params.r), scale_inertias_with_mass=False)


def sample_config(task: dict):
    """The two ClosedLoopConfigs (pid, pd_mpc) and the sampled parameters of ``task``; with the
    task's "h_range" or "model_h" the configs' h_cm (plant) and model_h_cm too (:func:`task_h_cm`)."""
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
    put_parameters(sc.base.robot if task["perturb"] == "plant" else sc.base.model, params)
    if task.get("h_range") is not None or task.get("model_h") is not None:
        sc.base.set_h_cm(*task_h_cm(task))
    if task.get("fault") == "singular":  # testing aid: a path through a dynamic singularity
        sc.base.trajectory.end = [-3.5, 2.5, 150.0]
    cfgs = {run: sc.run_config(run, plant=task["plant"], t_final=task.get("t_final")) for run in RUNS}
    return sc, cfgs, factors, params


@functools.lru_cache(maxsize=1)
def scenario_model_h() -> float:
    """The angular momentum S1's controllers assume, kg m^2/s (``--model-h``'s default): 0."""
    from ffsms_drake.scenarios.scenario import load_scenario

    return load_scenario("s1").base.controller_h_cm()


def task_h_cm(task: dict) -> tuple[float, float]:
    """(plant h_CM, model h_CM) of ``task``, kg m^2/s: the plant's drawn from the task's "h_range"
    (``sampling.sample_h_cm``, seeded by (seed, id) alone), else 0 (S1's); the model's the task's
    "model_h", else S1's own (0)."""
    from ffsms_drake.analysis.sampling import sample_h_cm

    h_range, model_h = task.get("h_range"), task.get("model_h")
    h = 0.0 if h_range is None else sample_h_cm(task["seed"], task["id"], h_range)
    return h, float(scenario_model_h() if model_h is None else model_h)


def _runs_alone(task) -> bool:
    """A sample an ensemble cannot run: the MultibodyPlant, a testing fault, h_CM != 0 (plant or model)."""
    if task.get("fault") or task["plant"] != "analytic":
        return True
    if task.get("h_range") is None and not task.get("model_h"):
        return False
    return any(h != 0.0 for h in task_h_cm(task))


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
    if kind == "sigkill":  # the worker is killed from outside (the OOM killer, a user's kill -9)
        return _after(0.05, lambda ctx: os.kill(os.getpid(), signal.SIGKILL))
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
    except KeyboardInterrupt:  # the user's, not the sample's (rerun_sample runs in the main process)
        raise
    except BaseException as e:  # noqa: BLE001 - SystemExit from pydrake must not end the sweep
        row["error"] = _error_text(e)
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _prepare(task, row) -> dict:
    """The sample's configs {run: LoopConfig}; fills the row's factors and parameters and
    refuses an unreachable start or a singular path (raises)."""
    from ffsms_drake.scenarios.chapter5 import check_scenario

    sc, cfgs, factors, params = sample_config(task)
    row["factors"] = [float(x) for x in factors]
    row["params"] = params.as_dict()
    if task.get("h_range") is not None:  # the sample's drawn h_CM (a sweep without it: rows as before)
        row["params"]["h_cm"] = float(cfgs["pid"].plant_h_cm())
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
    # every other metric too: a stored NaN or inf would make the row's JSON invalid
    bad = [k for k, v in m.items() if isinstance(v, list) and not all(math.isfinite(x) for x in v)]
    if bad:
        raise FloatingPointError(f"{run}: non-finite metrics {', '.join(bad)}")
    return m


def run_chunk(tasks: list) -> list:
    """Simulate a chunk of samples; never raises. Returns their rows (as :func:`run_sample`).

    Samples on the analytic plant without a fault run as one ensemble per
    controller, which gives each the very numbers it gets alone; if anything
    in the ensemble fails, those samples run again one at a time so the
    failure lands on its own sample. The others (the MultibodyPlant, the
    testing faults, a plant or model h_CM other than 0) run alone.
    ``wall_time_s`` of an ensemble's row is its share of the chunk's time.
    """
    group, alone = [], []
    for t in tasks:
        (alone if _runs_alone(t) else group).append(t)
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
            except KeyboardInterrupt:
                raise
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


def _json(value) -> str:
    # allow_nan=False: Python would write NaN/Infinity, which no JSON reader accepts
    return json.dumps(value, allow_nan=False)


def _store(con, row) -> None:
    con.execute(f"INSERT OR REPLACE INTO samples ({', '.join(_SAMPLE_COLUMNS)}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)", (
        row["id"], row["seed"], row["status"], row["error"],
        _json(row["factors"]), _json(row["params"]), _json(row["metrics"]), row["wall_time_s"]))
    con.commit()


# How long a reader waits for a writer's lock (a sweep holds it for a commit, milliseconds).
_BUSY_TIMEOUT_S = 30.0
_REPAIR = "the store was left untouched: move it away, or start the sweep over with --force"


def _damaged(db, what, hint=_REPAIR) -> StoreError:
    return StoreError(f"{db}: {what}; {hint}")


def _open_read_only(db: Path) -> sqlite3.Connection:
    """A read-only connection (``mode=ro``: SQLite itself refuses to write, so checking or reporting
    never changes the store, damaged or live)."""
    uri = f"file:{urllib.parse.quote(str(db.absolute()))}?mode=ro"
    return sqlite3.connect(uri, uri=True, timeout=_BUSY_TIMEOUT_S, isolation_level=None)


def _finite_list(v, n=None) -> bool:
    return (isinstance(v, list) and (n is None or len(v) == n)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))


def _decode_row(rec, meta, db) -> dict:
    """One stored row as a dict with its JSON decoded, checked as the report will read it."""
    from ffsms_drake.analysis.sampling import FACTOR_NAMES

    rowid, *values = rec
    r = dict(zip(_SAMPLE_COLUMNS, values))
    ok_id = isinstance(r["id"], int)
    where = f"table samples, row id={r['id']}" if ok_id else f"table samples, row rowid={rowid}"
    hint = (f"delete that row (sqlite3 {db} 'DELETE FROM samples WHERE id = {r['id']}') and --resume "
            "runs it again, or start the sweep over with --force") if ok_id else _REPAIR

    def bad(msg):
        return _damaged(db, f"{where}: {msg}", hint)

    for k, v in r.items():  # the connection returns text as bytes (see read_store)
        if isinstance(v, bytes):
            try:
                r[k] = v.decode("utf-8")
            except UnicodeDecodeError:
                raise bad(f"column {k} holds bytes that are not UTF-8 text") from None

    if not ok_id or not 0 <= r["id"] < meta["samples"]:
        raise bad(f"id {r['id']!r} is not one of the sweep's {meta['samples']} samples")
    if r["seed"] != meta["seed"]:
        raise bad(f"seed {r['seed']!r} is not the sweep's seed {meta['seed']}")
    if r["status"] not in ("ok", "failed"):
        raise bad(f"status {r['status']!r} is neither ok nor failed")
    for k in ("factors", "params", "metrics"):
        if r[k] is None:
            continue
        if not isinstance(r[k], str):
            raise bad(f"column {k} holds {type(r[k]).__name__} data, not JSON text")
        try:
            r[k] = json.loads(r[k])
        except ValueError as e:
            raise bad(f"column {k} is not valid JSON ({e})") from None
    if r["wall_time_s"] is not None and not _finite_list([r["wall_time_s"]]):
        raise bad(f"wall_time_s {r['wall_time_s']!r} is not a number")
    if r["status"] == "failed":
        if not (isinstance(r["error"], str) and r["error"].strip()):
            raise bad("a failed sample without its error message")
        return r
    if not _finite_list(r["factors"], len(FACTOR_NAMES)):
        raise bad(f"factors are not {len(FACTOR_NAMES)} finite numbers")
    if not (isinstance(r["params"], dict) and all(_finite_list(r["params"].get(k)) for k in ("m", "I", "l", "r"))):
        raise bad("params lack the lists m, I, l, r")
    if meta["h_range"] is not None and not _finite_list([r["params"].get("h_cm")]):
        raise bad("params lack the sample's finite h_cm (the sweep has --h-range)")
    for run in RUNS:
        m = r["metrics"].get(run) if isinstance(r["metrics"], dict) else None
        missing = [k for k in _REPORTED_METRICS if not (isinstance(m, dict) and _finite_list(m.get(k), 3))]
        if missing:
            raise bad(f"metrics of {run} lack finite {', '.join(missing)}")
    return r


def _decode_meta(pairs, db) -> dict:
    meta = {}
    for key, value in pairs:
        try:
            meta[key] = json.loads(value) if isinstance(value, str) else None
        except ValueError as e:
            raise _damaged(db, f"table meta, key {key!r}: not valid JSON ({e})") from None
        if not isinstance(value, str):
            raise _damaged(db, f"table meta, key {key!r}: holds {type(value).__name__} data, not JSON text")
    if not meta:
        return meta
    meta.setdefault("method", "random")  # stores from before --method sobol lack these two
    meta.setdefault("n_base", None)
    meta.setdefault("h_range", None)  # stores from before --h-range: h_CM 0, S1's controllers assume 0
    meta.setdefault("model_h", 0.0)
    missing = [k for k in _META_KEYS if k not in meta]
    if missing:
        raise _damaged(db, f"table meta lacks {', '.join(missing)}")
    if meta["schema"] != SCHEMA_VERSION:
        raise StoreError(f"{db} was written with store schema {meta['schema']!r}, this version reads "
                         f"{SCHEMA_VERSION}; start the sweep over with --force, or use the version that wrote it")
    checks = {"samples": lambda v: isinstance(v, int) and v >= 1,
              "seed": lambda v: isinstance(v, int),  # any: a store of an older version may hold a negative one
              "plant": lambda v: v in ("analytic", "multibody"),
              "perturb": lambda v: v in PERTURB_SIDES,
              "t_final": lambda v: v is None or (isinstance(v, (int, float)) and math.isfinite(v) and v > 0),
              "method": lambda v: v in ("random", "sobol"),
              "n_base": lambda v: v is None or (isinstance(v, int) and v >= 1),
              "h_range": lambda v: v is None or (_finite_list(v, 2) and v[0] <= v[1]),
              "model_h": lambda v: _finite_list([v])}
    for k, ok in checks.items():
        if not ok(meta[k]):
            raise _damaged(db, f"table meta, key {k!r}: {meta[k]!r} is not a valid value")
    return meta


def read_store(db_path) -> tuple[dict, list]:
    """The sweep description (meta) and every row of a store, read-only and in one snapshot, after
    checking it whole: SQLite's ``quick_check``, the tables and columns, every row's JSON. A store
    with no tables (made by a sweep killed at its start) reads as ({}, []).

    Raises:
        FileNotFoundError: there is no store at ``db_path``.
        StoreError: it cannot be read or is damaged (the message names the file and the row).
    """
    db = Path(db_path)
    if not db.exists():
        raise FileNotFoundError(f"{db} does not exist")
    if not db.is_file():
        raise StoreError(f"{db} is not a file; move it away, or start the sweep over with --force")
    try:
        con = _open_read_only(db)
    except sqlite3.Error as e:
        raise StoreError(f"{db} cannot be opened ({e}); check its permissions") from None
    where = "it"  # what was being read, for the message of a page SQLite cannot read
    try:
        con.execute("BEGIN")  # one read transaction: one snapshot of a store a live sweep may be writing
        check = [line for (line,) in con.execute("PRAGMA quick_check")]
        if check != ["ok"]:
            raise _damaged(db, f"SQLite's integrity check fails ({check[0]}"
                           f"{f'; {len(check) - 1} more problems' if len(check) > 1 else ''})")
        tables = {name for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables:
            return {}, []
        if not tables & {"meta", "samples"}:
            raise StoreError(f"{db} is not a Monte-Carlo store (its tables: {', '.join(sorted(tables))}); "
                             "choose another --out folder")
        for table, columns in (("meta", ("key", "value")), ("samples", _SAMPLE_COLUMNS)):
            if table not in tables:
                raise _damaged(db, f"it has no table {table}")
            have = tuple(row[1] for row in con.execute(f"PRAGMA table_info({table})"))
            if sorted(have) != sorted(columns):
                missing, extra = set(columns) - set(have), set(have) - set(columns)
                raise _damaged(db, f"table {table} has the wrong columns ("
                               + "; ".join(x for x in (f"missing {', '.join(sorted(missing))}" if missing else "",
                                                       f"unexpected {', '.join(sorted(extra))}" if extra else "") if x)
                               + ")")
        meta = _decode_meta(con.execute("SELECT key, value FROM meta").fetchall(), db)
        if not meta:
            n = con.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
            if n:
                raise _damaged(db, f"it holds {n} samples but no sweep description (table meta is empty)")
            return {}, []
        con.text_factory = bytes  # decoded per row below, so text that is not UTF-8 names its row
        where = "table samples"
        rows = []
        for rec in con.execute(f"SELECT rowid, {', '.join(_SAMPLE_COLUMNS)} FROM samples ORDER BY id"):
            rows.append(_decode_row(rec, meta, db))
            where = f"table samples after row id={rows[-1]['id']}"
        return meta, rows
    except sqlite3.DatabaseError as e:  # not a database, truncated, unreadable pages
        if (getattr(e, "sqlite_errorname", None) or "").startswith("SQLITE_BUSY"):  # not damage: a writer holds it
            raise StoreError(f"{db} stayed locked by another process for {_BUSY_TIMEOUT_S:g} s "
                             "(a sweep creating it?); try again") from None
        raise _damaged(db, f"SQLite cannot read {where} ({e})") from None
    finally:
        con.close()


def load_rows(db_path) -> list:
    """All stored sample rows (dicts with decoded JSON), ordered by id; read-only, checked as
    :func:`read_store`."""
    return read_store(db_path)[1]


def load_meta(db_path) -> dict:
    """The sweep description stored with the rows; read-only, checked as :func:`read_store`."""
    return read_store(db_path)[0]


def stored_count(out_dir) -> tuple[int, int] | None:
    """(rows stored, samples of the sweep) of ``out_dir``'s store, or None if it cannot be read."""
    try:
        meta, rows = read_store(Path(out_dir) / DB_NAME)
    except (OSError, StoreError):
        return None
    return len(rows), meta.get("samples", 0)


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

    def close(self):
        """End the bar (a no-op once complete), so a message after an interrupted sweep starts a line."""
        if self.tty:
            self.bar.close()


def _ignore_sigint():
    # A Ctrl-C reaches the terminal's whole process group: the main process stops the sweep and
    # the workers; in a worker it would only be caught by run_sample and stored as a "failure".
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_pool(workers):
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_ignore_sigint)


def _kill_workers(pool) -> None:
    """End a pool's workers now (an interrupted sweep must not wait for their chunks to finish;
    the executor offers no public way before Python 3.14)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass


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


_MC_EXTRA = "pip install 'ffsms-drake[mc]'"


def parse_scheduler(scheduler: str):
    """("local", N) for "local:N", else ("address", the Dask address as given); checks the syntax
    only (no connection).

    Raises:
        SweepConfigError: naming --scheduler and the accepted forms.
    """
    forms = "a Dask scheduler address (tcp://HOST:PORT) or local:N (a LocalCluster of N workers)"
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise SweepConfigError(f"--scheduler must be {forms}, got {scheduler!r}")
    if scheduler.startswith("local:"):
        n = scheduler.split(":", 1)[1]
        if not (n.isdigit() and n.isascii() and int(n) >= 1):
            raise SweepConfigError(f"--scheduler local:N needs N a positive number of workers, got {scheduler!r}")
        return "local", int(n)
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        raise SweepConfigError(f"--scheduler needs Dask: {_MC_EXTRA}") from None
    try:
        scheme, loc = parse_address(scheduler)
        host, port = parse_host_port(loc, default_port=8786)
    except (ValueError, TypeError) as e:
        raise SweepConfigError(f"--scheduler {scheduler!r} is not {forms}: {e}") from None
    if scheme not in ("tcp", "tls") or not host or not 1 <= port <= 65535:
        raise SweepConfigError(f"--scheduler {scheduler!r} is not {forms} (scheme tcp or tls, "
                               "a host, a port 1-65535)")
    return "address", scheduler


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored for the block (main thread only). Processes started meanwhile inherit the
    ignored disposition and Python then installs no KeyboardInterrupt handler in them, so a
    Ctrl-C on the terminal's process group neither kills a Dask worker mid-sample nor prints
    its traceback; the main process stops the cluster instead."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _dask_client(scheduler: str, timeout: float = SCHEDULER_TIMEOUT_S):
    """Connect to ``scheduler`` (or start the LocalCluster of "local:N"): (client, cluster or None).

    Raises:
        SweepConfigError: Dask is missing, or no scheduler answers at the address within ``timeout``.
    """
    kind, value = parse_scheduler(scheduler)
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - depends on the installation
        raise SweepConfigError(f"--scheduler needs Dask: {_MC_EXTRA}") from None
    if kind == "local":
        try:
            with _sigint_ignored():  # inherited by the nannies and their workers: a Ctrl-C is the main process's
                cluster = LocalCluster(n_workers=value, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
        except Exception as e:  # noqa: BLE001 - e.g. no port free on the loopback interface
            raise SweepConfigError(f"--scheduler {scheduler}: cannot start a LocalCluster: "
                                   f"{type(e).__name__}: {e}") from None
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, loc = parse_address(value)
    host, port = parse_host_port(loc, default_port=8786)
    try:  # a plain TCP connection first: a refused port fails at once instead of after the time-out
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as e:
        raise SweepConfigError(f"--scheduler {scheduler}: cannot connect to {host}:{port} "
                               f"({e.strerror or e}); start a scheduler there (dask scheduler) or check the address") from None
    if scheme == "tcp":
        # Dask's Client waits forever on a port that accepts but never answers (another service),
        # whatever its timeout: ask the scheduler who it is, with a deadline of our own
        who = _identity(value, timeout)
        if who is None:
            raise SweepConfigError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s "
                                   "(something else listens there?); check the address")
        if who != "Scheduler":
            raise SweepConfigError(f"--scheduler {scheduler} is a Dask {who}, not a scheduler; give the "
                                   "scheduler's address")
    try:
        return Client(value, timeout=timeout), None
    except Exception as e:  # noqa: BLE001 - Dask raises OSError/TimeoutError/CommClosedError here
        raise SweepConfigError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s "
                               f"({type(e).__name__}); check the address") from None


def _identity(address: str, timeout: float):
    """The "type" a Dask server at ``address`` says it is ("Scheduler", "Worker", ...), or None if it
    does not answer within ``timeout``. Runs its own event loop in a helper thread, so it works
    whether or not the caller has one running."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    def run():
        try:
            answer = asyncio.run(asyncio.wait_for(ask(), timeout))
        except Exception:  # noqa: BLE001 - a time-out, a closed connection, a garbled answer
            return None
        return str(answer.get("type")) if isinstance(answer, dict) else None

    with cf.ThreadPoolExecutor(1) as pool:
        return pool.submit(run).result()


def _run_dask(tasks, client, on_row, chunk):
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
            rows = [_failed_row(t, f"Dask: {type(e).__name__}: {e}") for t in c]
        for row in rows:
            on_row(row)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, (bool, np.bool_))


def _check_h(h_range, model_h, method) -> None:
    """Refuse a bad --h-range or --model-h (kg m^2/s), each named after its flag."""
    if h_range is not None:
        if isinstance(h_range, (str, bytes)) or not hasattr(h_range, "__len__") or len(h_range) != 2:
            raise SweepConfigError(f"--h-range must be two numbers LO HI (kg m^2/s), got {h_range!r}")
        if not all(_is_number(v) and math.isfinite(v) for v in h_range):
            raise SweepConfigError(f"--h-range LO HI must be finite numbers (kg m^2/s), got "
                                   f"{' '.join(repr(v) for v in h_range)}")
        if h_range[0] > h_range[1]:
            raise SweepConfigError(f"--h-range LO HI needs LO <= HI, got {h_range[0]:g} {h_range[1]:g}")
        if method == "sobol":
            raise SweepConfigError("--h-range is not an option of --method sobol (its Saltelli design covers "
                                   "the Eq. (5-15) factors only); use --method random")
    if model_h is not None and not (_is_number(model_h) and math.isfinite(model_h)):
        raise SweepConfigError(f"--model-h must be a finite number (kg m^2/s), got {model_h!r}")


def _check_options(*, samples, seed, workers, scheduler, resume, force, plant, perturb, t_final, method,
                   chunk, out_dir, h_range=None, model_h=None) -> None:
    """Refuse bad options before anything runs, each named after its command-line flag."""
    def is_int(v):
        return isinstance(v, int) and not isinstance(v, bool)

    if not (is_int(samples) and samples >= 1):
        raise SweepConfigError(f"--samples must be a positive integer, got {samples!r}")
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
    _check_h(h_range, model_h, method)
    if method == "sobol":
        if samples < 2 or samples & (samples - 1):
            raise SweepConfigError(f"--method sobol needs --samples a power of 2 (base points), got {samples}")
        try:
            import SALib  # noqa: F401 - the Saltelli design comes from it
        except ImportError:
            raise SweepConfigError(f"--method sobol needs SALib: {_MC_EXTRA}") from None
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


def _remove_sweep(out: Path) -> None:
    """Delete the store (with SQLite's side files) and the report of the sweep in ``out`` (for --force;
    called under the folder's lock)."""
    for name in (DB_NAME, DB_NAME + "-wal", DB_NAME + "-shm", DB_NAME + "-journal", *REPORT_FILES):
        if (out / name).is_dir():
            raise SweepConfigError(f"{out / name} is a folder, not part of a sweep; move it away")
        (out / name).unlink(missing_ok=True)


def sweep(out_dir, *, samples=200, seed=0, workers=None, scheduler=None, resume=False, force=False,
          plant="analytic", perturb="plant", t_final=None, method="random", faults=None,
          chunk=None, progress_stream=None, report=False, h_range=None, model_h=None) -> dict:
    """Run (or resume) a sweep into ``out_dir``; returns a summary {ok, failed, total, ran, wall_time_s}
    (and "report", the REPORT.md path, with ``report``).

    Args:
        samples: number of samples (ids 0 .. samples-1).
        seed: sweep seed (0 .. 2**63 - 1); sample i uses the generator seeded with [seed, i].
        workers: local processes (default: one per core); not with ``scheduler``.
        scheduler: a Dask scheduler address, or "local:N" for a LocalCluster of N workers.
        resume: run only the samples missing from an existing database of the same sweep.
        force: start over, deleting an existing database and its report (not with ``resume``).
        plant: "analytic" (default) or "multibody".
        perturb: "plant" (Section 5.3.1) or "model" (the controller's parameters, as in 5.3.2).
        t_final: shorter horizon for quick checks (default the full 6 s; at least ``MIN_T_FINAL``).
        method: "random" (uniform samples, Section 5.3.1) or "sobol": Saltelli's design with
            ``samples`` base points (a power of 2), i.e. samples (2 k + 2) simulations, for
            variance-based Sobol indices.
        faults: {id: kind} testing aid ("integrator", "system_exit", "nan", "singular", "crash",
            "sigkill").
        chunk: samples per chunk at most (default ``DEFAULT_CHUNK``); chunks are an
            equal share per worker below that. It changes no result, only the speed
            and how much a kill loses.
        report: also write the report (``montecarlo_report.write_report``) before the folder's
            lock is released, so it shows this sweep's rows and no other process's.
        h_range: (lo, hi), kg m^2/s: the plant's angular momentum about its CM of sample i uniform
            in [lo, hi], from its own generator [seed, i, 1] (the factors stay those of the sweep
            without it); None (default): 0, as in Section 5.3.1. Not with method "sobol".
        model_h: the angular momentum every controller's model assumes, kg m^2/s (default: the
            scenario's own, 0 for S1: a controller that ignores the momentum). A sample with a
            plant or model h_CM other than 0 runs alone, not in an ensemble (slower).

    Raises:
        SweepConfigError: bad options, or a database of another sweep without --force.
        StoreError: the existing database is damaged (it is left as it was).
        OutputLockedError: another process is working on ``out_dir`` (an OSError).
        SweepRunError: the database cannot be written any more (the rows stored so far stay).
        KeyboardInterrupt: SIGINT (the workers are stopped, the rows stored so far stay).
    """
    from ffsms_drake.common.io import exclusive_lock

    _check_options(samples=samples, seed=seed, workers=workers, scheduler=scheduler, resume=resume,
                   force=force, plant=plant, perturb=perturb, t_final=t_final, method=method, chunk=chunk,
                   out_dir=out_dir, h_range=h_range, model_h=model_h)
    n_base = None
    if method == "sobol":
        from ffsms_drake.analysis.sampling import FACTORS

        n_base, samples = samples, samples * (2 * len(FACTORS) + 2)
    chunk = DEFAULT_CHUNK if chunk is None else chunk
    workers = multiprocessing.cpu_count() if workers is None else workers
    out = Path(out_dir)
    db = out / DB_NAME
    meta = {"schema": SCHEMA_VERSION, "samples": samples, "seed": int(seed), "plant": plant,
            "perturb": perturb, "t_final": t_final, "method": method, "n_base": n_base,
            "h_range": None if h_range is None else [float(v) for v in h_range],
            "model_h": float(scenario_model_h() if model_h is None else model_h)}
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
                if h_diff:
                    k = h_diff[0]
                    raise SweepConfigError(f"{db} holds another sweep: {_H_FLAGS[k]} {_h_text(stored.get(k))} "
                                           f"there, {_h_text(meta[k])} requested; resume with the same "
                                           f"{_H_FLAGS[k]}, or start over with --force")
                raise SweepConfigError(f"{db} holds another sweep (stored vs requested: {diff}); use --force")
            done = {r["id"] for r in rows}
        client = cluster = None
        if scheduler is not None:
            client, cluster = _dask_client(scheduler)  # before the store is touched: a bad address changes nothing
        try:
            if force:
                _remove_sweep(out)
            out.mkdir(parents=True, exist_ok=True)
            summary = _run_sweep(db, meta, done, faults, client, workers, chunk, progress_stream)
            if report:
                from ffsms_drake.scenarios.montecarlo_report import write_report

                summary["report"] = write_report(out)
        except KeyboardInterrupt:
            if cluster is not None:  # its workers are still running chunks: their cancellation is expected
                _quiet_workers(client)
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


def _quiet_dask_logs():
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)


def _quiet_workers(client) -> None:
    """Silence the warnings a LocalCluster's workers log when the chunks they run are cancelled."""
    _quiet_dask_logs()
    with contextlib.suppress(Exception):
        client.run(_quiet_dask_logs, wait=True)


def _run_sweep(db, meta, done, faults, client, workers, chunk, progress_stream) -> dict:
    """Write ``meta`` and run the samples not in ``done`` into ``db`` (under the folder's lock)."""
    con = None
    try:
        con = _connect(db)
        for k, v in meta.items():
            con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, _json(v)))
        con.commit()
    except sqlite3.Error as e:
        if con is not None:
            con.close()
        raise SweepRunError(f"{db}: cannot write the store ({e})") from None
    tasks = [{"id": i, "seed": meta["seed"], "perturb": meta["perturb"], "plant": meta["plant"],
              "t_final": meta["t_final"], "method": meta["method"], "n_base": meta["n_base"],
              "h_range": meta["h_range"], "model_h": meta["model_h"],
              **({"fault": faults[i]} if faults and i in faults else {})}
             for i in range(meta["samples"]) if i not in done]
    prog = _Progress(len(tasks), progress_stream)
    t0 = time.perf_counter()

    def on_row(row):
        try:
            _store(con, row)
        except ValueError as e:  # a non-finite number the checks missed: store the sample as failed
            _store(con, _failed_row(row, f"non-finite result, not stored: {e}"))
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
                _run_dask(tasks, client, on_row, chunk)
            else:
                _run_local(chunks_of(tasks, workers, chunk), workers, on_row)
        counts = dict(con.execute("SELECT status, COUNT(*) FROM samples GROUP BY status").fetchall())
    finally:
        prog.close()
        con.close()
    return {"ok": counts.get("ok", 0), "failed": counts.get("failed", 0), "total": meta["samples"],
            "ran": len(tasks), "wall_time_s": time.perf_counter() - t0}


def rerun_sample(out_dir, sample_id: int) -> dict:
    """Re-run one stored sample alone from its id and seed; returns the fresh row."""
    meta = load_meta(Path(out_dir) / DB_NAME)
    task = {"id": int(sample_id), "seed": meta["seed"], "perturb": meta["perturb"], "plant": meta["plant"],
            "t_final": meta["t_final"], "method": meta.get("method", "random"), "n_base": meta.get("n_base"),
            "h_range": meta.get("h_range"), "model_h": meta.get("model_h")}
    return run_sample(task)


def export_csv(out_dir, path=None, rows=None, meta=None) -> Path:
    """Write the sample table as CSV (one row per sample, factors and per-run metrics flattened, and
    the plant's h_cm after the factors if the sweep has --h-range); ``rows`` and ``meta`` as read by
    the caller (default: read now), so a report and its CSV show one snapshot."""
    import csv
    import io

    from ffsms_drake.analysis.sampling import FACTOR_NAMES
    from ffsms_drake.common.io import write_text_atomic

    out = Path(out_dir)
    if rows is None:
        meta, rows = read_store(out / DB_NAME)
    if meta is None:
        with_h = any(isinstance(r["params"], dict) and "h_cm" in r["params"] for r in rows)
    else:
        with_h = meta.get("h_range") is not None
    path = Path(path) if path else out / "samples.csv"
    keys = ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque")
    header = ["id", "seed", "status", "error", "wall_time_s"] + [f"factor_{n}" for n in FACTOR_NAMES]
    header += ["h_cm"] if with_h else []
    header += [f"{run}_{k}_{ax}" for run in RUNS for k in keys for ax in ("x", "y", "theta")]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    for r in rows:
        line = [r["id"], r["seed"], r["status"], (r["error"] or "").replace("\n", " "), r["wall_time_s"]]
        line += r["factors"] or [""] * len(FACTOR_NAMES)
        if with_h:
            line.append((r["params"] or {}).get("h_cm", ""))
        for run in RUNS:
            for k in keys:
                line += (r["metrics"][run][k] if r["metrics"] else ["", "", ""])
        w.writerow(line)
    return write_text_atomic(path, buf.getvalue())
