"""The robust comparison (issue #32, item 5): its numbers drawn from a tiny sweep store and S3's runs,
its section in run all's report, and its command line."""

import json
import shutil

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios import robust_comparison as rc
from ffsms_drake.scenarios.report_robust import section_robust

T = 0.05  # s: the machinery, not the controllers' physics
RUNS = ["pid", "pd_mpc", "nmpc", "minmax_mpc"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A comparison folder: a 2-sample sweep of four runs (S2's sampling), S3 with PID, the NMPC and the
    adaptive law."""
    out = tmp_path_factory.mktemp("robust") / "robust_comparison"
    mc.sweep(out / "sweep", workers=1, **{**rc.sweep_options(2, T), "runs": RUNS})
    saved = dict(rc.S3_RUNS)
    rc.S3_RUNS.clear()
    rc.S3_RUNS.update({k: saved[k] for k in ("pid", "nmpc", "pd_adaptive")})
    try:
        rc.s3_runs(out / "s3", t_final=T)
    finally:
        rc.S3_RUNS.clear()
        rc.S3_RUNS.update(saved)
    rc.write_results(out)
    return out


def test_the_numbers_are_the_stores(folder):
    m = json.loads((folder / "metrics.json").read_text())
    rows = mc.load_rows(folder / "sweep" / mc.DB_NAME)
    for run in RUNS:
        E = np.array([r["metrics"][run]["max_abs_error"] for r in rows])
        s = m["s2"]["runs"][run]
        assert s["max_abs_error"]["worst"] == E.max(axis=0).tolist()
        assert s["max_abs_error"]["median"] == np.median(E, axis=0).tolist()
        assert s["bound_exceeded"]["per_axis"] == (E > np.asarray(rc.BOUND)).sum(axis=0).tolist()
        TV = np.array([r["metrics"][run]["torque_total_variation"] for r in rows])
        assert s["torque_total_variation"]["median"] == np.median(TV, axis=0).tolist()
    st = [r["metrics"]["nmpc"]["nmpc"]["solve_time_s"]["median"] for r in rows]
    assert m["s2"]["runs"]["nmpc"]["solve_time_s"]["median"] == float(np.median(st))
    a = np.array(m["s2"]["runs"]["minmax_mpc"]["max_abs_error"]["worst"])
    b = np.array(m["s2"]["runs"]["pd_mpc"]["max_abs_error"]["worst"])
    check = next(c for c in m["checks"] if c["run"] == "minmax_mpc" and c["reference"] == "pd_mpc")
    assert check["holds"] == (a <= b).tolist() and check["ratio"] == (a / b).tolist()
    A = np.array([r["metrics"]["minmax_mpc"]["max_abs_error"] for r in rows])
    B = np.array([r["metrics"]["pd_mpc"]["max_abs_error"] for r in rows])
    assert check["samples_at_or_below"] == (A <= B).sum(axis=0).tolist()
    assert not any(c["run"] == "multistage_nmpc" for c in m["checks"])  # not swept here: no verdict


def test_s3_times_the_nmpc_by_its_solves_and_the_others_by_a_replay(folder):
    s3 = json.loads((folder / "s3" / "metrics.json").read_text())["runs"]
    assert s3["nmpc"]["step_time_source"] == "solve times" and s3["nmpc"]["nmpc"]["failures"] == 0
    assert s3["nmpc"]["step_time_s"]["count"] == s3["nmpc"]["nmpc"]["solves"]
    for run in ("pid", "pd_adaptive"):
        assert s3[run]["step_time_source"] == "replayed" and s3[run]["step_time_s"]["count"] > 5


def test_the_section_of_run_all_s_report(folder, tmp_path):
    text = (folder / "REPORT.md").read_text()
    assert "| PD + min-max MPC, 1/256 s |" in text and "(solves, S2)" in text and "(replayed, S3)" in text
    assert "![worst cases](fig_worst_case.png)" in text and (folder / "fig_max_errors_box.png").is_file()
    assert "PD + min-max MPC, 1/256 s against PD + Laguerre MPC (the thesis's): worst-case ratio" in text
    assert "| PD, adaptive |" in text  # S3's table
    d = tmp_path / "all"
    shutil.copytree(folder, d / "robust_comparison")
    lines = section_robust(d)
    assert "![worst cases](robust_comparison/fig_worst_case.png)" in lines
    missing = "\n".join(section_robust(tmp_path / "none"))
    assert "_not run:" in missing and f"ffsms-drake robust-comparison --out {tmp_path / 'none'}/robust_comparison" in missing


def test_a_rerun_resumes_the_store_and_keeps_s3(folder, tmp_path, monkeypatch, capsys):
    out = tmp_path / "again"
    shutil.copytree(folder, out)
    s3_before = (out / "s3" / "metrics.json").read_text()
    args = ["robust-comparison", "--out", str(out), "--samples", "2", "--t-final", str(T), "--workers", "1"]
    # the command's own runs are other runs than this folder's: another sweep, refused in one line
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "resume with the same --runs" in err[0]
    monkeypatch.setattr(rc, "RUNS", tuple(RUNS))  # now the folder's: nothing left to run, S3 kept
    assert main(args) == 0
    assert "S2 2 ok, 0 failed of 2" in capsys.readouterr().out
    assert (out / "s3" / "metrics.json").read_text() == s3_before


def test_bad_options_are_refused_in_one_line(tmp_path, capsys):
    assert main(["robust-comparison", "--out", str(tmp_path / "x"), "--samples", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--samples must be a positive integer" in err[0]
    assert not (tmp_path / "x").exists()
