"""The thesis arm's sweep with ``--runs`` (issue #32, item 5): any of S1's controllers stored per run,
PID and PD + MPC still in ensembles and bit for bit as without the others, resumed, refused by name."""

import shutil
import sqlite3

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc

T = 0.05  # s: these tests check the machinery; the controllers' physics is checked elsewhere
N = 3
RUNS = ["pid", "pd_mpc", "nmpc", "minmax_mpc"]
OPTIONS = {"samples": N, "seed": 0, "perturb": "model", "t_final": T, "workers": 1}


def _deterministic(m):
    """A run's metrics without the NMPC's solve times (wall clock)."""
    out = dict(m)
    if "nmpc" in out:
        out["nmpc"] = {k: v for k, v in out["nmpc"].items() if k != "solve_time_s"}
    return out


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """A 3-sample S2 sweep (the model perturbed) with PID, PD + MPC, the NMPC and the min-max MPC."""
    out = tmp_path_factory.mktemp("runs") / "mixed"
    s = mc.sweep(out, runs=RUNS, **OPTIONS)
    assert s["ok"] == N and s["failed"] == 0
    return out


def test_the_runs_are_stored_per_run_with_the_nmpc_account(mixed):
    meta = mc.load_meta(mixed / mc.DB_NAME)
    assert meta["runs"] == RUNS and meta["scenario"] is None
    rows = mc.load_rows(mixed / mc.DB_NAME)
    for r in rows:
        assert list(r["metrics"]) == RUNS
        n = r["metrics"]["nmpc"]["nmpc"]
        assert n["solves"] >= 3 and n["failures"] == 0 and n["solve_time_s"]["count"] == n["solves"]
        assert "nmpc" not in r["metrics"]["pid"]
    # each sample's model is another model: the min-max MPC's errors differ from sample to sample
    assert len({tuple(r["metrics"]["minmax_mpc"]["max_abs_error"]) for r in rows}) == N


def test_pid_and_pd_mpc_rows_are_bit_for_bit_those_of_the_default_sweep(mixed, tmp_path):
    plain = tmp_path / "plain"
    mc.sweep(plain, **OPTIONS)
    assert mc.load_meta(plain / mc.DB_NAME)["runs"] == ["pid", "pd_mpc"]
    for a, b in zip(mc.load_rows(mixed / mc.DB_NAME), mc.load_rows(plain / mc.DB_NAME)):
        assert a["factors"] == b["factors"] and a["params"] == b["params"]
        assert {k: a["metrics"][k] for k in ("pid", "pd_mpc")} == b["metrics"]


def test_resume_runs_the_missing_sample_to_the_same_numbers(mixed, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(mixed, out)
    with sqlite3.connect(out / mc.DB_NAME) as con:
        con.execute("DELETE FROM samples WHERE id = 1")
    s = mc.sweep(out, runs=RUNS, resume=True, **OPTIONS)
    assert s["ran"] == 1 and s["ok"] == N
    again = mc.load_rows(out / mc.DB_NAME)[1]["metrics"]
    first = mc.load_rows(mixed / mc.DB_NAME)[1]["metrics"]
    assert {k: _deterministic(v) for k, v in again.items()} == {k: _deterministic(v) for k, v in first.items()}


def test_resume_with_other_runs_is_refused_in_one_line(mixed, tmp_path, capsys):
    out = tmp_path / "other"
    shutil.copytree(mixed, out)
    before = (out / mc.DB_NAME).read_bytes()
    args = ["montecarlo", "--out", str(out), "--samples", str(N), "--perturb", "model", "--t-final", str(T),
            "--workers", "1", "--resume", "--runs", "pid,pd_mpc"]
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--runs pid,pd_mpc,nmpc,minmax_mpc there, pid,pd_mpc requested" in lines[0], lines
    assert (out / mc.DB_NAME).read_bytes() == before


@pytest.mark.parametrize("runs, fragment", [
    ("pid,nope", "--runs: scenario s1 has no run 'nope'"),
    ("nmpc,nmpc", "--runs names a run twice"),
])
def test_bad_run_names_are_refused_in_one_line_and_write_nothing(tmp_path, monkeypatch, capsys, runs, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(["montecarlo", "--out", "sweep", "--samples", "2", "--runs", runs]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], lines
    assert list(tmp_path.iterdir()) == []


def test_an_old_store_without_runs_reads_as_pid_and_pd_mpc(mixed, tmp_path):
    out = tmp_path / "old"
    mc.sweep(out, **{**OPTIONS, "samples": 1})
    with sqlite3.connect(out / mc.DB_NAME) as con:  # a store written before --runs on the thesis arm
        con.execute("DELETE FROM meta WHERE key = 'runs'")
    assert mc.load_meta(out / mc.DB_NAME)["runs"] == ["pid", "pd_mpc"]
    assert mc.sweep(out, resume=True, **{**OPTIONS, "samples": 1})["ran"] == 0


def test_the_report_has_every_runs_worst_case_and_median(tmp_path):
    """montecarlo-report on a store with extra runs (rows made up: the table's machinery, not physics)."""
    from ffsms_drake.scenarios.montecarlo_report import write_report
    from ffsms_drake.scenarios.sweep_store import SCHEMA_VERSION, connect, store_row, write_meta

    runs, n = ["pid", "pd_mpc", "minmax_mpc"], 14
    meta = {"schema": SCHEMA_VERSION, "samples": n, "seed": 0, "plant": "analytic", "perturb": "model",
            "t_final": None, "method": "random", "n_base": None, "h_range": None, "model_h": 0.0, "scenario": None,
            "p_range": None, "runs": runs}
    rng = np.random.default_rng(3)
    con = connect(tmp_path / mc.DB_NAME)
    write_meta(con, meta)
    E = {}
    for i in range(n):
        metrics = {}
        for run in runs:
            E[run, i] = (rng.random(3) * (1e-8 if run == "minmax_mpc" else 1e-5)).tolist()
            metrics[run] = {"max_abs_error": E[run, i], "final_abs_error": [0.0] * 3, "rms_error": [0.0] * 3,
                            "max_abs_torque": [1.0] * 3}
        store_row(con, {"id": i, "seed": 0, "status": "ok", "error": None, "factors": rng.random(11).tolist(),
                        "params": {"m": [1.0] * 4, "I": [1.0] * 4, "l": [1.0] * 3, "r": [1.0] * 4},
                        "metrics": metrics, "wall_time_s": 1.0})
    con.close()
    text = write_report(tmp_path).read_text()
    assert "| Table 5-3 |" in text
    worst = np.array([E["minmax_mpc", i] for i in range(n)]).max(axis=0)
    line = next(x for x in text.splitlines() if x.startswith("| minmax_mpc | "))
    assert f"{worst[0]:.3e} ({int(np.argmax([E['minmax_mpc', i][0] for i in range(n)]))})" in line
    assert (tmp_path / "fig_5_12_sensitivity_minmax_mpc.png").is_file()
