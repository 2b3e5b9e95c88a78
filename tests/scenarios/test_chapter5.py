"""Scenarios of Chapter 5 end to end (short horizons where the check allows)."""

import json

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.control.linear_analysis import step_disturbance_peaks
from ffsms_drake.scenarios import chapter5
from ffsms_drake.scenarios.output import metrics_of
from ffsms_drake.scenarios.report import write_report
from ffsms_drake.scenarios.scenario import load_scenario, run_scenario

KEYS = {"max_abs_error", "final_abs_error", "rms_error", "max_abs_torque", "torque_total_variation",
        "max_abs_torque_rate", "max_abs_velocity_error", "wall_time_s"}


# s1_full (Scenario 1, full 6 s, analytic plant) is in conftest.py, shared with test_golden.py


def test_s1_settles_and_torques_are_comparable(s1_full):
    m = metrics_of(s1_full)
    for run in ("pid", "pd_mpc", "pd_mpc_constrained"):
        assert max(m[run]["final_abs_error"]) < 1e-5
    tp, tm = np.array(m["pid"]["max_abs_torque"]), np.array(m["pd_mpc"]["max_abs_torque"])
    assert np.all(np.abs(tm / tp - 1) < 0.05)  # the thesis's fair-comparison condition


def test_s1_reduction_is_what_the_linear_design_predicts(s1_full):
    m = metrics_of(s1_full)
    red = 100 * (1 - np.array(m["pd_mpc"]["max_abs_error"]) / np.array(m["pid"]["max_abs_error"]))
    lin = step_disturbance_peaks()["reduction_percent"]
    assert np.allclose(red, lin, atol=1.0)


def test_s1_constraints_act_only_in_their_window(s1_full):
    qp = s1_full["pd_mpc_constrained"].qp_stats
    samples_in_window = int(np.ceil(0.01 * 1024))  # t = 0, 1/1024, ..., < 0.01 s
    assert 0 < qp[0] <= 3 * samples_in_window
    assert qp[3] == 0 and qp[4] == 0  # no non-converged solve, no fallback
    a, b = s1_full["pd_mpc"], s1_full["pd_mpc_constrained"]
    # the runs part at the first sample and the constrained one is better afterwards
    assert np.abs(b.error[:, :3]).max(axis=0).max() < np.abs(a.error[:, :3]).max(axis=0).max()


def test_s1_plants_agree_within_one_percent():
    sc = load_scenario("s1")
    res = {p: metrics_of(run_scenario(sc, plant=p, t_final=1.0, runs=["pid", "pd_mpc"]))
           for p in ("analytic", "multibody")}
    for run in ("pid", "pd_mpc"):
        for key in ("max_abs_error", "rms_error", "max_abs_torque"):
            a, b = np.array(res["analytic"][run][key]), np.array(res["multibody"][run][key])
            assert np.all(np.abs(a / b - 1) < 0.01), (run, key, a, b)


@pytest.mark.parametrize("name, runs", [("s1", {"pid", "pd_mpc", "pd_mpc_constrained"}),
                                        ("s2", {"pid", "pd_mpc", "pd_mpc_constrained"}),
                                        ("s3", {"pid", "pd_mpc"})])
def test_scenarios_write_metrics_and_figures(tmp_path, name, runs):
    out = tmp_path / name
    m = chapter5.run(name, out, plant="analytic", t_final=0.5)
    disk = json.loads((out / "metrics.json").read_text())
    assert disk["scenario"] == name and disk["plant"] == "analytic"
    assert disk["t_final"] == pytest.approx(0.5)
    assert set(disk["controllers"]) == runs
    for run, c in disk["controllers"].items():
        assert KEYS <= set(c)
        assert all(len(c[k]) == 3 for k in KEYS - {"wall_time_s"})
        if run.startswith("pd_mpc"):
            assert set(c["qp"]) >= {"solves", "max_iterations", "nonconverged"}
    assert set(disk["reduction_vs_pid"]) == runs - {"pid"}
    assert disk["thesis"]["reduction_vs_pid"]
    pngs = list(out.glob("*.png"))
    assert len(pngs) == len(m["figures"]) >= 3 and all(p.stat().st_size > 10_000 for p in pngs)
    assert (out / "timeseries.npz").stat().st_size > 0


def test_s4_one_block_per_noise_level(tmp_path):
    m = chapter5.run("s4", tmp_path / "s4", plant="analytic", t_final=0.3)
    assert set(m["noise_levels"]) == {"1e-10", "1e-08"}
    lo, hi = (m["noise_levels"][k]["controllers"]["pid"] for k in ("1e-10", "1e-08"))
    assert max(hi["max_abs_velocity_error"]) > 3 * max(lo["max_abs_velocity_error"])
    assert any(p.name.startswith("fig_5_25") for p in (tmp_path / "s4").iterdir())


BAD = {
    "unknown key": ("name: bad\nbase: {trajectori: {}}\ncontrollers: {pid: {kind: pid}}\n",
                    "unknown key 'base.trajectori'"),
    "negative mass": ("name: bad\nbase: {model: {thesis_arm: {m: [600, -40, 40, 20]}}}\n"
                      "controllers: {pid: {kind: pid}}\n", r"model.thesis_arm: m\[1\] must be > 0"),
    "unreachable": ("name: bad\nbase: {trajectory: {space: cartesian, start: [9.0, 0.0, 0.0], end: [-2, 1.8, 170]}}\n"
                    "controllers: {pid: {kind: pid}}\n", "trajectory.start: .*unreachable"),
    "singular path": ("name: bad\nbase: {trajectory: {space: cartesian, start: [0.2675, 1.9220, 195.0], "
                      "end: [-3.5, 2.5, 150.0]}}\ncontrollers: {pid: {kind: pid}}\n",
                      r"trajectory: the planned path meets a dynamic singularity.*t = 3\.1"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenarios_are_rejected_and_leave_nothing(tmp_path, capsys, case):
    text, message = BAD[case]
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    out = tmp_path / "results"
    with pytest.raises(ConfigError, match=message):
        chapter5.run(str(f), out, plant="analytic")
    assert main(["run", str(f), "--out", str(out), "--plant", "analytic"]) == 2
    assert "error" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_user_scenario_file_runs(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text("name: mine\nbase: {plant: analytic, disturbance: [1.0, 0.0, 0.0], t_final: 0.3}\n"
                 "controllers: {pd: {kind: pd}, pid: {kind: pid}}\n")
    assert main(["run", str(f), "--out", str(tmp_path / "r")]) == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert set(m["controllers"]) == {"pd", "pid"} and "pd" in m["reduction_vs_pid"]


def test_report_sets_thesis_beside_ours(tmp_path):
    chapter5.run("s3", tmp_path / "s3", plant="analytic", t_final=0.3)
    path = write_report(tmp_path)
    text = path.read_text()
    assert "| error reduction PD + MPC vs PID, joint 1 | 52 % |" in text
    assert "s3/fig_5_18_errors.png" in text and "_not run: s1/metrics.json missing_" in text
    with pytest.raises(FileNotFoundError, match="run 'ffsms-drake run all"):
        write_report(tmp_path / "empty_nonexistent")
