"""The Monte-Carlo sweep's store: one SQLite file per sweep folder, its schema, reading and checking.

``DIR/montecarlo.sqlite`` holds a table ``meta`` (the sweep's description, JSON values) and a table
``samples`` (one row per sample: id, seed, status, error, factors, params, metrics as JSON, wall
time). Rows are written as chunks finish (``store_row``, one commit each), so a killed sweep keeps
every row it stored. A store is read read-only and checked whole (SQLite's ``quick_check``, the
tables, the columns, every row's JSON, as the report will read it) in one snapshot; a damaged one
raises :class:`StoreError` naming the file and the row, and is left byte for byte as it was.

The sweep's layout (its runs, factor names, error axes and joints) comes from the meta: the thesis
arm's (``scenario`` null: its ``runs``, PID and PD + MPC unless ``--runs`` named others of S1's, the
Eq. (5-15) factors, x, y, theta; a store from before ``--runs`` on the thesis arm has no ``runs`` and
reads as PID and PD + MPC) or a robot's, which a robot sweep writes into the meta (``scenario``,
``runs``, ``factor_names``, ``axes``, ``joints``), so reading a store needs no model file. No JSON written here holds NaN or Infinity.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sqlite3
import urllib.parse
from pathlib import Path

SCHEMA_VERSION = 1
DB_NAME = "montecarlo.sqlite"
#: The thesis arm's default runs (Section 5.3.1 compares PID with PD + MPC); ``--runs`` names others of S1's.
THESIS_RUNS = ("pid", "pd_mpc")
THESIS_AXES = ("x", "y", "theta")
PERTURB_SIDES = ("plant", "model")
SAMPLE_COLUMNS = ("id", "seed", "status", "error", "factors", "params", "metrics", "wall_time_s")
_META_KEYS = ("schema", "samples", "seed", "plant", "perturb", "t_final", "method", "n_base", "h_range", "model_h",
              "p_range")
#: What a robot sweep adds to the meta besides its ``scenario`` and ``mode`` (planar or spatial); the
#: thesis's sweep writes ``scenario`` null only.
ROBOT_META_KEYS = ("runs", "factor_names", "axes", "joints")
# The metrics the report and the CSV read: an "ok" row without them (finite, one per axis) is damaged.
REPORTED_METRICS = ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque")
# How long a reader waits for a writer's lock (a sweep holds it for a commit, milliseconds).
_BUSY_TIMEOUT_S = 30.0
_REPAIR = "the store was left untouched: move it away, or start the sweep over with --force"


class SweepConfigError(ValueError):
    """The sweep's options are invalid or do not match an existing database."""


class StoreError(SweepConfigError):
    """A sweep's database cannot be read, is damaged or is not a Monte-Carlo store; it was not
    written to. The message names the file (and the row) and what to do."""


class SweepRunError(RuntimeError):
    """The sweep could not go on (e.g. its database cannot be written); the rows stored so far stay."""


@dataclasses.dataclass(frozen=True)
class SweepLayout:
    """What each row of a sweep holds: its runs, its factors, its error axes and torque joints."""

    runs: tuple
    factor_names: tuple
    axes: tuple
    joints: tuple
    robot: bool


def layout(meta: dict) -> SweepLayout:
    """The layout of the sweep ``meta`` describes (the thesis arm's when ``scenario`` is null)."""
    if meta.get("scenario") is None:
        from ffsms_drake.analysis.sampling import FACTOR_NAMES

        # the thesis CSV has always named the torque columns after the axes; the arm has 3 joints
        return SweepLayout(tuple(meta.get("runs") or THESIS_RUNS), tuple(FACTOR_NAMES), THESIS_AXES, THESIS_AXES, False)
    return SweepLayout(*(tuple(meta[k]) for k in ROBOT_META_KEYS), True)


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def connect(path: Path) -> sqlite3.Connection:
    """A read-write connection to the store at ``path``, creating its tables (WAL, full sync)."""
    con = sqlite3.connect(str(path), timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA synchronous=FULL")
    con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    con.execute("""CREATE TABLE IF NOT EXISTS samples (
        id INTEGER PRIMARY KEY, seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT,
        factors TEXT, params TEXT, metrics TEXT, wall_time_s REAL)""")
    return con


def to_json(value) -> str:
    """JSON text of ``value``; ValueError on NaN or Infinity, which Python would write and no JSON
    reader accepts."""
    return json.dumps(value, allow_nan=False)


def write_meta(con, meta: dict) -> None:
    """Store the sweep description ``meta`` (one commit)."""
    for k, v in meta.items():
        con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, to_json(v)))
    con.commit()


def store_row(con, row) -> None:
    """Store (or replace) one sample's row and commit, so a kill loses no stored row."""
    con.execute(f"INSERT OR REPLACE INTO samples ({', '.join(SAMPLE_COLUMNS)}) VALUES (?, ?, ?, ?, ?, ?, ?, ?)", (
        row["id"], row["seed"], row["status"], row["error"],
        to_json(row["factors"]), to_json(row["params"]), to_json(row["metrics"]), row["wall_time_s"]))
    con.commit()


# ---------------------------------------------------------------------------
# Reading and checking
# ---------------------------------------------------------------------------


def _damaged(db, what, hint=_REPAIR) -> StoreError:
    return StoreError(f"{db}: {what}; {hint}")


def _open_read_only(db: Path) -> sqlite3.Connection:
    """A read-only connection (``mode=ro``: SQLite itself refuses to write, so checking or reporting
    never changes the store, damaged or live)."""
    uri = f"file:{urllib.parse.quote(str(db.absolute()))}?mode=ro"
    return sqlite3.connect(uri, uri=True, timeout=_BUSY_TIMEOUT_S, isolation_level=None)


def finite_list(v, n=None) -> bool:
    """Whether ``v`` is a list of finite numbers (of length ``n`` if given)."""
    return (isinstance(v, list) and (n is None or len(v) == n)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))


def _check_params(r, meta, lay, bad) -> None:
    if lay.robot:
        f = r["params"].get("inertia_factors") if isinstance(r["params"], dict) else None
        if not (isinstance(f, dict) and list(f) == list(lay.factor_names) and finite_list(list(f.values()))):
            raise bad("params lack the inertia_factors of the sweep's links")
        if (meta["h_range"] is not None or meta["p_range"] is not None) and not finite_list(r["params"].get("momentum")):
            raise bad("params lack the sample's finite momentum (the sweep has --h-range or --p-range)")
        return
    if not (isinstance(r["params"], dict) and all(finite_list(r["params"].get(k)) for k in ("m", "I", "l", "r"))):
        raise bad("params lack the lists m, I, l, r")
    if meta["h_range"] is not None and not finite_list([r["params"].get("h_cm")]):
        raise bad("params lack the sample's finite h_cm (the sweep has --h-range)")


def _decode_row(rec, meta, db) -> dict:
    """One stored row as a dict with its JSON decoded, checked as the report will read it."""
    lay = layout(meta)
    rowid, *values = rec
    r = dict(zip(SAMPLE_COLUMNS, values))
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
    if r["wall_time_s"] is not None and not finite_list([r["wall_time_s"]]):
        raise bad(f"wall_time_s {r['wall_time_s']!r} is not a number")
    if r["status"] == "failed":
        if not (isinstance(r["error"], str) and r["error"].strip()):
            raise bad("a failed sample without its error message")
        return r
    if not finite_list(r["factors"], len(lay.factor_names)):
        raise bad(f"factors are not {len(lay.factor_names)} finite numbers")
    _check_params(r, meta, lay, bad)
    for run in lay.runs:
        m = r["metrics"].get(run) if isinstance(r["metrics"], dict) else None
        missing = [k for k in REPORTED_METRICS
                   if not (isinstance(m, dict) and finite_list(m.get(k), len(lay.joints if k == "max_abs_torque"
                                                                              else lay.axes)))]
        if missing:
            raise bad(f"metrics of {run} lack finite {', '.join(missing)}")
    return r


def _names(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, str) and x for x in v)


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
    meta.setdefault("scenario", None)  # stores from before robot sweeps: the thesis arm's
    meta.setdefault("p_range", None)  # stores from before --p-range: the scenario's linear momentum
    robot = meta["scenario"] is not None
    if not robot:
        meta.setdefault("runs", list(THESIS_RUNS))  # stores from before --runs on the thesis arm
    missing = [k for k in (*_META_KEYS, *((*ROBOT_META_KEYS, "mode") if robot else ())) if k not in meta]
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
              "h_range": lambda v: v is None or (finite_list(v, 2) and v[0] <= v[1]),
              "p_range": lambda v: v is None or (robot and finite_list(v, 2) and v[0] <= v[1]),
              # a robot's controllers assume their scenario's model momentum unless --model-h is given
              "model_h": lambda v: (robot and v is None) or finite_list([v]),
              "scenario": lambda v: v is None or (isinstance(v, str) and v != "")}
    if robot:
        checks.update({k: _names for k in ROBOT_META_KEYS}, mode=lambda v: v in ("planar", "spatial"))
    else:
        checks["runs"] = _names
    for k, ok in checks.items():
        if not ok(meta[k]):
            raise _damaged(db, f"table meta, key {k!r}: {meta[k]!r} is not a valid value")
    return meta


def _check_tables(con, db) -> bool:
    """Whether the store has its tables (False: none, a store killed as it was created)."""
    tables = {name for (name,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not tables:
        return False
    if not tables & {"meta", "samples"}:
        raise StoreError(f"{db} is not a Monte-Carlo store (its tables: {', '.join(sorted(tables))}); "
                         "choose another --out folder")
    for table, columns in (("meta", ("key", "value")), ("samples", SAMPLE_COLUMNS)):
        if table not in tables:
            raise _damaged(db, f"it has no table {table}")
        have = tuple(row[1] for row in con.execute(f"PRAGMA table_info({table})"))
        if sorted(have) != sorted(columns):
            missing, extra = set(columns) - set(have), set(have) - set(columns)
            raise _damaged(db, f"table {table} has the wrong columns ("
                           + "; ".join(x for x in (f"missing {', '.join(sorted(missing))}" if missing else "",
                                                   f"unexpected {', '.join(sorted(extra))}" if extra else "") if x)
                           + ")")
    return True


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
        if not _check_tables(con, db):
            return {}, []
        meta = _decode_meta(con.execute("SELECT key, value FROM meta").fetchall(), db)
        if not meta:
            n = con.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
            if n:
                raise _damaged(db, f"it holds {n} samples but no sweep description (table meta is empty)")
            return {}, []
        con.text_factory = bytes  # decoded per row below, so text that is not UTF-8 names its row
        where = "table samples"
        rows = []
        for rec in con.execute(f"SELECT rowid, {', '.join(SAMPLE_COLUMNS)} FROM samples ORDER BY id"):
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
