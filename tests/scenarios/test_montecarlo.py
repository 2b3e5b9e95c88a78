"""Monte-Carlo sweep: sampling, determinism across workers, resume after SIGKILL, failure isolation."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from ffsms_drake.analysis.sampling import FACTORS, apply_factors, sample_factors
from ffsms_drake.analysis.sensitivity import partial_correlation, pearson, standardized_regression
from ffsms_drake.cli import main
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios import sweep_executor
from ffsms_drake.scenarios.montecarlo_report import export_csv, write_report
from tests.scenarios.sweep_faults import faults

T = 0.3  # short horizon: these tests check the machinery, the physics is checked elsewhere


def _content(db):
    """Parameters and metrics of every row (wall times excluded)."""
    return {r["id"]: (r["status"], r["factors"], r["params"], r["metrics"]) for r in mc.load_rows(db)}


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for i in a:
        sa, fa, pa, ma = a[i]
        sb, fb, pb, mb = b[i]
        assert sa == sb and np.allclose(fa, fb, rtol=0, atol=1e-12)
        for k in pa:
            assert np.allclose(pa[k], pb[k], rtol=1e-12, atol=0)
        for run in ma:
            for key in ("max_abs_error", "rms_error", "max_abs_torque", "final_abs_error"):
                assert np.allclose(ma[run][key], mb[run][key], rtol=1e-12, atol=0), (i, run, key)


def test_sampling_is_seeded_uniform_and_scales_inertia():
    f = sample_factors(7, 3)
    assert np.array_equal(f, sample_factors(7, 3)) and not np.array_equal(f, sample_factors(7, 4))
    F = np.array([sample_factors(0, i) for i in range(400)])
    for k, (_, _, _, lo, hi) in enumerate(FACTORS):
        assert F[:, k].min() >= lo and F[:, k].max() <= hi
        assert F[:, k].mean() == pytest.approx((lo + hi) / 2, abs=0.02 * (hi - lo) + 0.01)
    p = apply_factors(FFSMSParameters.nominal(), f)
    nom = FFSMSParameters.nominal()
    assert np.allclose(np.array(p.I) / np.array(nom.I), np.array(p.m) / np.array(nom.m))


def test_sensitivity_recovers_a_known_linear_model():
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(2000, 3))
    y = 2 * X[:, 0] - X[:, 1] + 0.01 * rng.normal(size=2000)
    ideal = np.array([2, -1, 0]) / np.sqrt(5)  # equal input variances: SRC = b_j / sqrt(sum b^2)
    assert np.allclose(standardized_regression(X, y), ideal, atol=0.03)
    assert np.allclose(pearson(X, y), ideal, atol=0.05)
    pc = partial_correlation(X, y)
    assert pc[0] > 0.99 and pc[1] < -0.99 and abs(pc[2]) < 0.1


def test_one_vs_two_workers_vs_dask_identical_and_rerun_exact(tmp_path):
    a = mc.sweep(tmp_path / "w1", samples=4, seed=5, workers=1, t_final=T)
    b = mc.sweep(tmp_path / "w2", samples=4, seed=5, workers=2, t_final=T)
    pytest.importorskip("dask.distributed")
    c = mc.sweep(tmp_path / "dask", samples=4, seed=5, scheduler="local:2", t_final=T)  # LocalCluster, loopback
    assert a["ok"] == b["ok"] == c["ok"] == 4
    ca, cb = _content(tmp_path / "w1" / mc.DB_NAME), _content(tmp_path / "w2" / mc.DB_NAME)
    _assert_same(ca, cb)
    _assert_same(ca, _content(tmp_path / "dask" / mc.DB_NAME))
    row = mc.rerun_sample(tmp_path / "w2", 2)
    assert row["metrics"] == cb[2][3]  # re-run alone from its id and seed: the very same numbers
    csv = export_csv(tmp_path / "w2").read_text().splitlines()
    assert len(csv) == 5 and csv[0].startswith("id,seed,status")


def test_resume_after_sigkill(tmp_path):
    full = tmp_path / "full"
    mc.sweep(full, samples=8, seed=3, workers=2, t_final=T)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "ffsms_drake.cli", "montecarlo", "--samples", "8", "--seed", "3",
           "--out", str(out), "--workers", "1", "--t-final", str(T), "--chunk", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    db = out / mc.DB_NAME
    deadline = time.time() + 120
    n = 0
    while time.time() < deadline and proc.poll() is None:
        if db.exists():
            try:
                n = sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM samples").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 2:
                break
        time.sleep(0.1)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    stored = len(mc.load_rows(db))
    assert 2 <= stored < 8
    with pytest.raises(mc.SweepConfigError, match="--resume"):
        mc.sweep(out, samples=8, seed=3, t_final=T)
    with pytest.raises(mc.SweepConfigError, match="another sweep"):
        mc.sweep(out, samples=8, seed=4, t_final=T, resume=True)
    s = mc.sweep(out, samples=8, seed=3, workers=2, t_final=T, resume=True)
    assert s["ran"] == 8 - stored and s["ok"] == 8
    rows = mc.load_rows(db)
    assert [r["id"] for r in rows] == list(range(8))
    _assert_same(_content(db), _content(full / mc.DB_NAME))


def test_failures_are_isolated_and_recorded(tmp_path):
    kinds = {3: "integrator", 7: "system_exit", 11: "nan", 15: "singular"}
    s = mc.sweep(tmp_path / "f", samples=20, seed=0, workers=2, t_final=T, hooks=faults(kinds))
    assert s["failed"] == 4 and s["ok"] == 16
    rows = {r["id"]: r for r in mc.load_rows(tmp_path / "f" / mc.DB_NAME)}
    assert "minimum" in rows[3]["error"].lower() or "step" in rows[3]["error"].lower()
    assert "SystemExit" in rows[7]["error"]
    assert "non-finite" in rows[11]["error"]
    assert "dynamic singularity" in rows[15]["error"]
    assert all(rows[i]["status"] == "ok" for i in rows if i not in kinds)
    report = write_report(tmp_path / "f").read_text()
    assert "| max PID |" in report and "Failed samples:" in report
    for name in ("fig_5_11_errors.png", "fig_5_12_sensitivity_pid.png", "samples.csv", "analysis.json"):
        assert (tmp_path / "f" / name).stat().st_size > 0


def test_cli_exit_status(tmp_path, monkeypatch, capsys):
    assert main(["montecarlo", "--samples", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--samples must be a positive integer" in capsys.readouterr().err
    assert main(["montecarlo-report", str(tmp_path / "nothing")]) == 2
    assert main(["montecarlo", "--samples", "4", "--chunk", "0", "--out", str(tmp_path / "z")]) == 2
    assert "--chunk must be a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "z").exists()  # refused before anything is written
    monkeypatch.setattr(mc, "sweep", lambda *a, **k: {"ok": 0, "failed": 3, "total": 3, "ran": 3, "wall_time_s": 0.1})
    monkeypatch.setattr("ffsms_drake.scenarios.montecarlo_report.write_report", lambda out: out)
    assert main(["montecarlo", "--samples", "3", "--out", str(tmp_path / "y")]) == 1  # every sample failed


def test_sobol_sweep_and_report(tmp_path):
    pytest.importorskip("SALib")
    s = mc.sweep(tmp_path / "s", samples=2, seed=1, workers=2, t_final=0.2, method="sobol")
    assert s["total"] == 2 * (2 * len(FACTORS) + 2) and s["ok"] == s["total"]
    text = write_report(tmp_path / "s").read_text()
    assert "Sobol" in text and (tmp_path / "s" / "fig_sobol_pid.png").stat().st_size > 0
    with pytest.raises(mc.SweepConfigError, match="power of 2"):
        mc.sweep(tmp_path / "bad", samples=3, method="sobol")


def test_sobol_indices_of_a_known_additive_model():
    """Our Saltelli design (``saltelli_factors``) and ``sobol_indices`` on rows whose max error is a
    known additive function of two factors, y = 2 f_m0 - 10 f_l1: with f_m0 ~ U(0.80, 1.05) and
    f_l1 ~ U(0.95, 1.05) the variances are 4 0.25^2 / 12 and 100 0.1^2 / 12, so S1 = ST = 0.2 for m0,
    0.8 for l1 and 0 for the other nine factors, on every run and axis."""
    pytest.importorskip("SALib")
    from ffsms_drake.analysis.sampling import FACTOR_NAMES, saltelli_factors
    from ffsms_drake.scenarios.montecarlo_report import sobol_indices

    X = saltelli_factors(0, 256)
    k_m0, k_l1 = FACTOR_NAMES.index("m0"), FACTOR_NAMES.index("l1")
    y = 2.0 * X[:, k_m0] - 10.0 * X[:, k_l1]
    # the axes differ by a scale and an offset, which leave the indices unchanged
    rows = [{"id": i, "status": "ok", "metrics": {run: {"max_abs_error": [y[i], 3.0 * y[i], y[i] + 1.0]}
                                                  for run in mc.RUNS}} for i in range(len(X))]
    expected = np.zeros(len(FACTOR_NAMES))
    expected[[k_m0, k_l1]] = 0.2, 0.8
    S = sobol_indices(rows, {"samples": len(X), "seed": 0})
    for run in mc.RUNS:
        for axis in ("x", "y", "theta"):
            assert np.allclose(S[run][axis]["S1"], expected, atol=0.02), (run, axis)
            assert np.allclose(S[run][axis]["ST"], expected, atol=0.02), (run, axis)
    with pytest.raises(ValueError, match="every sample of the Saltelli design"):
        sobol_indices(rows[:-1], {"samples": len(X), "seed": 0})


def test_a_crashed_worker_costs_only_its_sample(tmp_path):
    """A sample whose process dies (no exception to catch) is failed alone; its chunk-mates complete."""
    s = mc.sweep(tmp_path / "c", samples=6, seed=2, workers=2, t_final=T, hooks=faults({4: "crash"}))
    assert s["ok"] == 5 and s["failed"] == 1
    rows = {r["id"]: r for r in mc.load_rows(tmp_path / "c" / mc.DB_NAME)}
    assert "worker process died" in rows[4]["error"]
    full = tmp_path / "ref"
    mc.sweep(full, samples=6, seed=2, workers=1, t_final=T)
    ref = _content(full / mc.DB_NAME)
    got = _content(tmp_path / "c" / mc.DB_NAME)
    _assert_same({i: v for i, v in got.items() if i != 4}, {i: v for i, v in ref.items() if i != 4})


def test_after_a_worker_death_only_the_chunks_in_flight_run_singly(monkeypatch):
    """A dead worker breaks the pool: the first `workers` unfinished chunks may have been running and
    are retried one sample at a time; the chunks not yet started still run whole, as ensembles."""
    chunks = [[{"id": 3 * k + i} for i in range(3)] for k in range(5)]
    calls = []

    def fake_round(cs, workers, on_row):
        calls.append(([[t["id"] for t in c] for c in cs], workers))
        return cs[1:] if len(calls) == 1 else []  # the first round loses every chunk but the first

    monkeypatch.setattr(sweep_executor, "pool_round", fake_round)
    sweep_executor.run_local(chunks, 2, on_row=lambda row: None)
    assert calls == [
        ([[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [12, 13, 14]], 2),
        ([[3], [4], [5], [6], [7], [8]], 1),  # the two chunks that were in flight, one sample each
        ([[9, 10, 11], [12, 13, 14]], 2),  # the others whole, in a fresh pool of the same size
    ]
