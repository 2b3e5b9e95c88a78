"""The Monte-Carlo sweep at its edges (issue #15): bad invocations, damaged or shared stores, signals.

Every bad invocation runs the real entry point in a subprocess and must end in one line on
standard error naming the argument or file, with exit status 2 and nothing written; a damaged
store is refused by ``montecarlo --resume`` and ``montecarlo-report`` with the file and the row
named, and is left byte for byte as it was; a second process on a sweep folder is refused while
the first runs; SIGINT/SIGTERM end a sweep with one line (130/143) and ``--resume`` completes it
to the very rows of an uninterrupted sweep. Sweeps here are tiny (analytic plant, 0.5 s).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time

import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios import sweep_dask, sweep_store
from tests.scenarios.sweep_faults import faults

CLI = [sys.executable, "-m", "ffsms_drake.cli"]
T = 0.5  # s: 64 steps of the PID loop, 512 of the MPC; the physics is checked elsewhere
SWEEP = ["--samples", "6", "--seed", "7", "--t-final", str(T)]  # the options of the reference sweep


def _content(rows):
    """Everything stored per row but the wall time, which no two runs share."""
    return {r["id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in rows}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted sweep with ``SWEEP``'s options: its folder (the rows and the store to damage)."""
    out = tmp_path_factory.mktemp("mc_edges") / "ref"
    s = mc.sweep(out, samples=6, seed=7, t_final=T, workers=2)
    assert s["ok"] == 6
    return out


def _cli(*args, cwd, timeout=120):
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _message_lines(stderr):
    """The lines of standard error other than the per-sample progress lines."""
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith("sample ")]


def _one_line(code, stderr, returncode, fragments):
    assert returncode == code, stderr
    assert "Traceback" not in stderr
    lines = _message_lines(stderr)
    assert len(lines) == 1, stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def closed_port():
    """A loopback port nothing listens on (bound, then closed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BAD = [
    (["--samples", "0"], "--samples must be a positive integer"),
    (["--samples", "-3"], "--samples must be a positive integer"),
    (["--samples", "2", "--seed", "-1"], "--seed must be an integer in [0, 2**63 - 1]"),
    (["--samples", "2", "--seed", str(2**63)], "--seed must be an integer in [0, 2**63 - 1]"),
    (["--samples", "2", "--workers", "0"], "--workers must be a positive integer"),
    (["--samples", "2", "--workers", "-2"], "--workers must be a positive integer"),
    (["--samples", "2", "--chunk", "0"], "--chunk must be a positive integer"),
    (["--samples", "2", "--chunk", "-1"], "--chunk must be a positive integer"),
    (["--samples", "2", "--resume", "--force"], "--resume and --force exclude each other"),
    (["--samples", "2", "--t-final", "0"], "--t-final must be a finite number > 0"),
    (["--samples", "2", "--t-final", "-1"], "--t-final must be a finite number > 0"),
    (["--samples", "2", "--t-final", "nan"], "--t-final must be a finite number > 0"),
    (["--samples", "2", "--t-final", "inf"], "--t-final must be a finite number > 0"),
    (["--samples", "2", "--t-final", "0.005"], "--t-final must be at least 0.0078125 s"),
    (["--samples", "3", "--method", "sobol"], "--method sobol needs --samples a power of 2"),
    (["--samples", "2", "--workers", "2", "--scheduler", "local:2"], "--workers and --scheduler exclude each other"),
    (["--samples", "2", "--scheduler", "local:0"], "--scheduler local:N needs N a positive number"),
    (["--samples", "2", "--scheduler", "local:x"], "--scheduler local:N needs N a positive number"),
    (["--samples", "2", "--scheduler", ""], "--scheduler must be a Dask scheduler address"),
    (["--samples", "2", "--scheduler", "::not an address::"], "is not a Dask scheduler address"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:99999"], "is not a Dask scheduler address"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:{port}"], "cannot connect to 127.0.0.1:{port}"),
]


def _fill(text, port):
    return text.replace("{port}", str(port))


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory, closed_port):
    """Every ``BAD`` invocation, each in an empty folder of its own, started all at once (they are
    independent, and the interpreter's start-up is most of their time) and waited for:
    [(folder, exit status, standard error)]."""
    started = []
    for i, (args, _) in enumerate(BAD):
        cwd = tmp_path_factory.mktemp(f"bad{i}")
        started.append((cwd, subprocess.Popen([*CLI, "montecarlo", "--out", "sweep", *(_fill(a, closed_port) for a in args)],
                                              cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    runs = []
    for cwd, proc in started:
        _, err = proc.communicate(timeout=120)
        runs.append((cwd, proc.returncode, err))
    return runs


@pytest.mark.parametrize("index", range(len(BAD)), ids=[" ".join(a)[:50] for a, _ in BAD])
def test_edges_bad_invocation_is_one_line_exit_2_and_writes_nothing(bad_runs, closed_port, index):
    cwd, returncode, stderr = bad_runs[index]
    _one_line(2, stderr, returncode, [_fill(BAD[index][1], closed_port)])
    assert os.listdir(cwd) == []  # no sweep folder, no store, no lock file


def test_edges_out_that_is_a_file_and_report_of_nothing(tmp_path):
    (tmp_path / "afile").write_text("x")
    r = _cli("montecarlo", "--samples", "2", "--out", "afile", cwd=tmp_path)
    _one_line(2, r.stderr, r.returncode, ["--out afile is a file, not a folder"])
    r = _cli("montecarlo-report", "nothing", cwd=tmp_path)
    _one_line(2, r.stderr, r.returncode, ["nothing/montecarlo.sqlite does not exist"])
    assert sorted(os.listdir(tmp_path)) == ["afile"]


def test_edges_a_listener_that_is_no_scheduler_times_out(tmp_path):
    """A port that accepts but never speaks Dask: refused after the time-out, before any store."""
    pytest.importorskip("dask.distributed")
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(mc.SweepConfigError, match="no Dask scheduler answered within 0.5 s"):
            sweep_dask.dask_client(address, timeout=0.5)
        assert time.monotonic() - t0 < 10


def test_edges_min_t_final_is_one_step_of_the_coarsest_loop_and_gives_finite_metrics(tmp_path):
    from ffsms_drake.scenarios.scenario import load_scenario

    sc = load_scenario("s1")
    steps = [sc.run_config(run, plant="analytic").simulator_config().max_step_size for run in mc.RUNS]
    assert mc.MIN_T_FINAL == max(steps)
    row = mc.run_sample({"id": 0, "seed": 0, "perturb": "plant", "plant": "analytic", "t_final": mc.MIN_T_FINAL})
    assert row["status"] == "ok", row["error"]
    json.dumps(row["metrics"], allow_nan=False)  # every metric finite
    with pytest.raises(mc.SweepConfigError, match="at least"):
        mc.sweep(tmp_path / "sweep", samples=1, t_final=mc.MIN_T_FINAL / 2)
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------
# Damaged stores: refused with the file (and the row) named, left byte for byte
# ---------------------------------------------------------------------------


def _sql(db, *statements):
    con = sqlite3.connect(str(db))
    for s in statements:
        con.execute(s)
    con.commit()
    con.close()


def _overwrite(db, offset, data):
    with open(db, "r+b") as f:
        f.seek(offset)
        f.write(data)


def _samples_root_page_offset(db):
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    root = con.execute("SELECT rootpage FROM sqlite_master WHERE name = 'samples'").fetchone()[0]
    size = con.execute("PRAGMA page_size").fetchone()[0]
    con.close()
    return (root - 1) * size


DAMAGES = {
    "truncated": (lambda db: os.truncate(db, os.path.getsize(db) // 3), "SQLite cannot read"),
    "not_a_database": (lambda db: db.write_bytes(b"these are not the rows you are looking for\n" * 50),
                       "file is not a database"),
    "garbage_page": (lambda db: _overwrite(db, _samples_root_page_offset(db), b"\xff" * 16), "SQLite cannot read"),
    "garbage_in_a_row": (lambda db: _overwrite(db, db.read_bytes().index(b'"max_abs_error"', 10000) + 4, b"\xff" * 8),
                         "holds bytes that are not UTF-8 text"),
    "bad_row_json": (lambda db: _sql(db, "UPDATE samples SET metrics = '{\"pid\": [1, ' WHERE id = 4"),
                     "row id=4: column metrics is not valid JSON"),
    "bad_meta_json": (lambda db: _sql(db, "UPDATE meta SET value = '{bad' WHERE key = 'seed'"),
                      "table meta, key 'seed': not valid JSON"),
    "row_outside_the_sweep": (lambda db: _sql(db, "UPDATE samples SET id = 99 WHERE id = 5"),
                              "row id=99: id 99 is not one of the sweep's 6 samples"),
    "ok_row_without_metrics": (lambda db: _sql(db, "UPDATE samples SET metrics = 'null' WHERE id = 2"),
                               "row id=2: metrics of pid lack finite"),
    "missing_table": (lambda db: _sql(db, "DROP TABLE samples"), "it has no table samples"),
    "missing_column": (lambda db: _sql(db, "ALTER TABLE samples DROP COLUMN metrics"),
                       "table samples has the wrong columns (missing metrics)"),
    "other_schema": (lambda db: _sql(db, "UPDATE meta SET value = '99' WHERE key = 'schema'"),
                     "written with store schema 99"),
}


@pytest.mark.parametrize("kind", list(DAMAGES))
def test_edges_damaged_store_is_refused_named_and_left_unchanged(tmp_path, reference, capsys, kind):
    damage, fragment = DAMAGES[kind]
    out = tmp_path / "sweep"
    shutil.copytree(reference, out)
    db = out / mc.DB_NAME
    damage(db)
    data = db.read_bytes()

    def files():  # SQLite may add its empty side files (-shm, -wal) for a read-only reader: not ours
        return {f for f in os.listdir(out) if not f.startswith(mc.DB_NAME + "-")}

    before = files()
    for argv in (["montecarlo-report", str(out)],
                 ["montecarlo", *SWEEP, "--out", str(out), "--workers", "1", "--resume"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        line = _one_line(2, err, 2, [str(db), fragment])
        assert "--force" in line or "try again" in line  # says what to do
        assert db.read_bytes() == data, f"{argv[0]} changed the store"
    assert files() == before  # nothing written: no report, no CSV
    assert all(os.path.getsize(out / f) == 0 for f in os.listdir(out) if f.endswith("-wal"))


def test_edges_damaged_store_through_the_entry_point_has_no_traceback_and_force_replaces_it(tmp_path, reference):
    out = tmp_path / "sweep"
    shutil.copytree(reference, out)
    _sql(out / mc.DB_NAME, "UPDATE samples SET factors = 'not json' WHERE id = 1")
    data = (out / mc.DB_NAME).read_bytes()
    for args in (["montecarlo-report", "sweep"], ["montecarlo", *SWEEP, "--out", "sweep", "--resume"]):
        r = _cli(*args, cwd=tmp_path)
        _one_line(2, r.stderr, r.returncode, ["sweep/montecarlo.sqlite: table samples, row id=1: column factors "
                                              "is not valid JSON"])
    assert (out / mc.DB_NAME).read_bytes() == data
    # --force is the way out: it replaces the damaged store (and the old report) with a new sweep
    r = _cli("montecarlo", "--samples", "1", "--seed", "7", "--t-final", str(T), "--out", "sweep", "--workers", "1",
             "--force", cwd=tmp_path)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    rows = mc.load_rows(out / mc.DB_NAME)
    assert _content(rows) == {0: _content(mc.load_rows(reference / mc.DB_NAME))[0]}
    assert "1 samples" in (out / "REPORT.md").read_text()


def test_edges_a_store_killed_as_it_was_created_is_resumed(tmp_path):
    """A sweep killed between creating the file and its tables leaves an empty store: the report
    says so, --resume starts it."""
    out = tmp_path / "sweep"
    out.mkdir()
    (out / mc.DB_NAME).write_bytes(b"")
    with pytest.raises(FileNotFoundError, match="holds no sweep yet"):
        from ffsms_drake.scenarios.montecarlo_report import write_report

        write_report(out)
    with pytest.raises(mc.SweepConfigError, match="--resume"):
        mc.sweep(out, samples=1, seed=7, t_final=T, workers=1)
    assert mc.sweep(out, samples=1, seed=7, t_final=T, workers=1, resume=True)["ok"] == 1


def test_edges_analysis_json_has_no_nan_even_for_a_constant_error(tmp_path, reference):
    """Rows whose theta error is the same in every sample: its correlations are 0/0, written as null."""
    from ffsms_drake.scenarios.montecarlo_report import write_report

    rows = mc.load_rows(reference / mc.DB_NAME)
    out = tmp_path / "const"
    out.mkdir()
    con = sweep_store.connect(out / mc.DB_NAME)
    meta = mc.load_meta(reference / mc.DB_NAME) | {"samples": 14}
    for k, v in meta.items():
        con.execute("INSERT INTO meta VALUES (?, ?)", (k, json.dumps(v)))
    for i in range(14):
        r = json.loads(json.dumps(rows[i % len(rows)]))
        r["id"] = i
        r["factors"] = [f * (1 + 0.001 * i * (j + 1)) for j, f in enumerate(r["factors"])]
        for run in mc.RUNS:
            r["metrics"][run]["max_abs_error"][2] = 0.0
        sweep_store.store_row(con, r)
    con.close()
    write_report(out)

    def no_constants(name):
        raise AssertionError(f"analysis.json holds {name}")

    analysis = json.loads((out / "analysis.json").read_text(), parse_constant=no_constants)
    assert analysis["sensitivity"]["pid"]["theta"]["pearson"][0] is None
    assert "nan" not in (out / "REPORT.md").read_text().replace("nan %", "")  # only the undefined reduction


# ---------------------------------------------------------------------------
# Shared folders and signals
# ---------------------------------------------------------------------------


def _start(out, *extra, cwd):
    return subprocess.Popen([*CLI, "montecarlo", *SWEEP, "--out", str(out), "--workers", "1", "--chunk", "1", *extra],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_rows(proc, db, n, timeout=120):
    """Wait until ``db`` holds ``n`` rows (read-only, as a report would)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()[1]
        try:
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)
            try:
                if con.execute("SELECT COUNT(*) FROM samples").fetchone()[0] >= n:
                    return
            finally:
                con.close()
        except sqlite3.Error:
            pass
        time.sleep(0.02)
    raise AssertionError("the sweep stored nothing in time")


def test_edges_second_process_on_a_live_sweep_is_refused(tmp_path, reference, capsys):
    out = tmp_path / "sweep"
    first = _start(out, cwd=tmp_path)
    lock = tmp_path / ".sweep.lock"
    try:
        _wait_for_rows(first, out / mc.DB_NAME, 1)
        assert lock.read_text().strip() == str(first.pid)  # the first holds the folder's lock
        os.kill(first.pid, signal.SIGSTOP)  # hold it there while the others try
        for extra in ([], ["--resume"], ["--force"]):
            assert main(["montecarlo", *SWEEP, "--out", str(out), "--workers", "1", *extra]) == 2
            _one_line(2, capsys.readouterr().err, 2, [f"sweep folder {out} is being written by another process"])
        assert (out / mc.DB_NAME).exists()  # --force deleted nothing
        # a report reads the live store read-only, without the lock, and says it is incomplete
        assert main(["montecarlo-report", str(out)]) == 0
        assert "_Incomplete:" in (out / "REPORT.md").read_text()
    finally:
        os.kill(first.pid, signal.SIGCONT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert _content(mc.load_rows(out / mc.DB_NAME)) == _content(mc.load_rows(reference / mc.DB_NAME))
    assert "_Incomplete:" not in (out / "REPORT.md").read_text()  # the sweep's own report, written under its lock
    assert not lock.exists()


@pytest.mark.parametrize("sig, code, word, group", [(signal.SIGINT, 130, "interrupted", True),
                                                     (signal.SIGTERM, 143, "terminated", False)],
                         ids=["sigint_to_the_group", "sigterm"])
def test_edges_signal_ends_a_sweep_with_one_line_and_resume_completes_it(tmp_path, reference, sig, code, word, group):
    """SIGINT as a Ctrl-C sends it (to the whole process group, workers included), SIGTERM as a
    scheduler does (to the main process): one line, the rows stored so far kept, no sample stored
    as failed by the signal, and --resume gives the rows of the uninterrupted sweep."""
    out = tmp_path / "sweep"
    proc = _start(out, cwd=tmp_path)
    _wait_for_rows(proc, out / mc.DB_NAME, 1)
    (os.killpg if group else os.kill)(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    rows = mc.load_rows(out / mc.DB_NAME)
    line = _one_line(code, err, proc.returncode, [f"ffsms-drake montecarlo: {word}; {len(rows)} of 6 samples stored",
                                                  "resume with --resume"])
    assert 1 <= len(rows) < 6, line
    assert all(r["status"] == "ok" for r in rows)
    assert not (tmp_path / ".sweep.lock").exists()
    s = mc.sweep(out, samples=6, seed=7, t_final=T, workers=2, resume=True)
    assert s["ran"] == 6 - len(rows) and s["ok"] == 6
    assert _content(mc.load_rows(out / mc.DB_NAME)) == _content(mc.load_rows(reference / mc.DB_NAME))


def test_edges_a_worker_killed_mid_chunk_costs_only_its_sample(tmp_path, reference):
    """SIGKILL to a worker inside a chunk of three: its chunk-mates are run again and stored with
    the numbers of the uninterrupted sweep; the killed sample is stored as failed, with why."""
    out = tmp_path / "killed"
    s = mc.sweep(out, samples=3, seed=7, t_final=T, workers=1, chunk=3, hooks=faults({1: "sigkill"}))
    assert s["ok"] == 2 and s["failed"] == 1
    got = _content(mc.load_rows(out / mc.DB_NAME))
    ref = _content(mc.load_rows(reference / mc.DB_NAME))
    assert got[1]["status"] == "failed" and "worker process died" in got[1]["error"]
    assert got[0] == ref[0] and got[2] == ref[2]


def test_edges_a_store_that_cannot_be_written_ends_the_run_with_one_line(tmp_path, monkeypatch, capsys):
    """The disk fills up after the first row: exit 1, one line saying how many rows are stored and
    that --resume continues; the workers are stopped and the stored row stays."""
    real, stored = sweep_store.store_row, []

    def full_after_one(con, row):
        if stored:
            raise sqlite3.OperationalError("database or disk is full")
        real(con, row)
        stored.append(row["id"])

    monkeypatch.setattr(mc, "store_row", full_after_one)
    out = tmp_path / "sweep"
    code = main(["montecarlo", *SWEEP, "--out", str(out), "--workers", "1", "--chunk", "1"])
    _one_line(1, capsys.readouterr().err, code, ["cannot store sample", "database or disk is full",
                                                "1 samples stored", "--resume"])
    assert [r["id"] for r in mc.load_rows(out / mc.DB_NAME)] == stored
