"""The Monte-Carlo sweep on robots from a URDF file, planar and spatial: the same store, resume after
SIGKILL, workers and Dask, Sobol, momentum, the model side, the report and the command line."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios.sweep_sampling import robot_factors
from tests.scenarios.sweep_faults import faults

T = 0.3  # s: these tests check the machinery; the physics of each loop is checked elsewhere
N = 20
ROBOTS = {"planar": "planar4_joint", "spatial": "spatial7_joint"}


def _content(out):
    """Every stored row but its wall time: what no two runs share."""
    return {r["id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in mc.load_rows(out / mc.DB_NAME)}


@pytest.fixture(scope="module", params=list(ROBOTS))
def reference(request, tmp_path_factory):
    """An uninterrupted 20-sample sweep of the robot with 2 workers: (kind, folder)."""
    out = tmp_path_factory.mktemp(f"robot_{request.param}") / "ref"
    s = mc.sweep(out, samples=N, seed=4, workers=2, t_final=T, robot_scenario=ROBOTS[request.param])
    assert s["ok"] == N and s["failed"] == 0
    return request.param, out


def test_rows_hold_the_robot_layout_and_its_own_factors(reference):
    kind, out = reference
    meta = mc.load_meta(out / mc.DB_NAME)
    n = 4 if kind == "planar" else 7
    assert meta["runs"] == ["pd", "pid", "pd_mpc"] and meta["plant"] == "multibody" and meta["mode"] == kind
    assert len(meta["joints"]) == n and meta["axes"] == meta["joints"]  # joint space: the error axes are the joints
    rows = mc.load_rows(out / mc.DB_NAME)
    for r in rows:
        expected = robot_factors(meta["factor_names"], 4, r["id"])
        assert r["params"] == {"inertia_factors": expected} and r["factors"] == list(expected.values())
        for run in meta["runs"]:
            m = r["metrics"][run]
            assert all(len(m[k]) == n for k in ("max_abs_error", "final_abs_error", "rms_error", "max_abs_torque"))
    for run in meta["runs"]:  # each sample's plant is another plant: its errors are other errors
        e = np.array([r["metrics"][run]["max_abs_error"] for r in rows])
        assert len({tuple(x) for x in e}) == N


def test_one_vs_two_workers_vs_dask_bit_for_bit(reference, tmp_path):
    kind, ref = reference
    a = mc.sweep(tmp_path / "w1", samples=N, seed=4, workers=1, t_final=T, robot_scenario=ROBOTS[kind])
    assert a["ok"] == N
    assert _content(tmp_path / "w1") == _content(ref)
    pytest.importorskip("dask.distributed")
    c = mc.sweep(tmp_path / "dask", samples=N, seed=4, scheduler="local:2", t_final=T, robot_scenario=ROBOTS[kind])
    assert c["ok"] == N
    assert _content(tmp_path / "dask") == _content(ref)
    row = mc.rerun_sample(ref, 5)  # alone, in a fresh process's first diagram: the same numbers
    assert {k: v for k, v in row.items() if k != "wall_time_s"} == _content(ref)[5]


def test_a_sweep_killed_with_sigkill_and_resumed_equals_the_uninterrupted_one(reference, tmp_path):
    kind, ref = reference
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "ffsms_drake.cli", "montecarlo", "--robot-scenario", ROBOTS[kind], "--samples",
           str(N), "--seed", "4", "--out", str(out), "--workers", "1", "--t-final", str(T), "--chunk", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    db = out / mc.DB_NAME
    deadline = time.time() + 180
    while time.time() < deadline and proc.poll() is None:
        if db.exists():
            try:
                if sqlite3.connect(str(db)).execute("SELECT COUNT(*) FROM samples").fetchone()[0] >= 4:
                    break
            except sqlite3.OperationalError:
                pass
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    stored = len(mc.load_rows(db))
    assert 4 <= stored < N
    with pytest.raises(mc.SweepConfigError, match="another sweep"):
        mc.sweep(out, samples=N, seed=4, t_final=T, resume=True, robot_scenario=ROBOTS[kind], runs=["pid"])
    s = mc.sweep(out, samples=N, seed=4, workers=2, t_final=T, resume=True, robot_scenario=ROBOTS[kind])
    assert s["ran"] == N - stored and s["ok"] == N
    assert _content(out) == _content(ref)


def test_montecarlo_report_draws_its_figures_for_a_robot_sweep(reference, tmp_path, capsys):
    import shutil

    kind, ref = reference
    out = tmp_path / "copy"
    shutil.copytree(ref, out)
    assert main(["montecarlo-report", str(out)]) == 0
    meta = mc.load_meta(out / mc.DB_NAME)
    for name in ("fig_5_11_errors.png", *(f"fig_5_12_sensitivity_{r}.png" for r in meta["runs"]),
                 "samples.csv", "analysis.json", "REPORT.md"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "REPORT.md").read_text()
    assert "PD + MPC vs PID (%)" in text and "Table 5-3" not in text  # the thesis's numbers are the thesis arm's
    for ax in meta["axes"]:
        assert f"| {ax} (rad) |" in text
    header = (out / "samples.csv").read_text().splitlines()[0].split(",")
    assert f"factor_{meta['factor_names'][0]}" in header and f"pd_mpc_max_abs_error_{meta['axes'][-1]}" in header
    analysis = json.loads((out / "analysis.json").read_text())
    assert set(analysis["sensitivity"]) == set(meta["runs"])
    assert len(analysis["sensitivity"]["pid"][meta["axes"][0]]["src"]) == len(meta["factor_names"])


def test_the_report_draws_its_figures_in_two_processes_as_in_one(reference, tmp_path, monkeypatch):
    """The figures are drawn half in a forked child (``montecarlo_report._save_all``): the same PNG
    bytes as drawn one after another here; a share the child fails on is drawn again here."""
    import shutil
    import threading

    from ffsms_drake.scenarios import figures
    from ffsms_drake.scenarios.montecarlo_report import write_report

    _, ref = reference
    pngs = {}
    for mode in ("one", "two", "child_fails"):
        out = tmp_path / mode
        out.mkdir()
        shutil.copy(ref / mc.DB_NAME, out)
        with monkeypatch.context() as m:
            if mode == "one":  # another thread running: no fork
                m.setattr(threading, "active_count", lambda: 2)
            if mode == "child_fails":
                parent, save = os.getpid(), figures.save

                def save_here_only(fig, path, parent=parent, save=save):
                    if os.getpid() != parent:
                        raise RuntimeError("the child's share fails")
                    save(fig, path)
                m.setattr(figures, "save", save_here_only)
            write_report(out)
        pngs[mode] = {p.name: p.read_bytes() for p in sorted(out.glob("*.png"))}
    assert len(pngs["one"]) >= 3 and pngs["one"] == pngs["two"] == pngs["child_fails"]

def test_a_cartesian_robot_reports_its_task_axes(tmp_path):
    out = tmp_path / "cart"
    s = mc.sweep(out, samples=9, seed=0, workers=2, t_final=0.2, robot_scenario="planar4_cartesian",
                 runs=["pid"], report=True)
    assert s["ok"] == 9
    assert mc.load_meta(out / mc.DB_NAME)["axes"] == ["x_E", "y_E", "theta_E"]
    text = (out / "REPORT.md").read_text()
    assert "| x_E (m) |" in text and "| theta_E (rad) |" in text and (out / "fig_5_11_errors.png").exists()


@pytest.mark.parametrize("kind", list(ROBOTS))
def test_sobol_gives_indices_over_the_robots_factors(tmp_path, kind):
    pytest.importorskip("SALib")
    out = tmp_path / "sobol"
    s = mc.sweep(out, samples=2, seed=1, workers=2, t_final=0.1, method="sobol", robot_scenario=ROBOTS[kind],
                 runs=["pid"], report=True)
    meta = mc.load_meta(out / mc.DB_NAME)
    k = len(meta["factor_names"])
    assert s["total"] == 2 * (2 * k + 2) and s["ok"] == s["total"]
    sob = json.loads((out / "analysis.json").read_text())["sobol"]["pid"]
    assert set(sob) == set(meta["axes"])
    for ax in meta["axes"]:
        assert len(sob[ax]["S1"]) == k and len(sob[ax]["ST"]) == k
    assert any(v is not None and v != 0 for ax in meta["axes"] for v in sob[ax]["ST"])
    assert (out / "fig_sobol_pid.png").stat().st_size > 0


@pytest.mark.parametrize("kind", list(ROBOTS))
def test_h_range_draws_the_momentum_and_changes_the_run(tmp_path, kind):
    out = tmp_path / "h"
    s = mc.sweep(out, samples=3, seed=2, workers=1, t_final=0.1, robot_scenario=ROBOTS[kind], runs=["pid"],
                 h_range=(0.5, 2.0), model_h=0.0, report=True)
    assert s["ok"] == 3
    plain = tmp_path / "plain"
    mc.sweep(plain, samples=3, seed=2, workers=1, t_final=0.1, robot_scenario=ROBOTS[kind], runs=["pid"])
    got, ref = _content(out), _content(plain)
    for i, r in got.items():
        m = r["params"]["momentum"]
        assert len(m) == (1 if kind == "planar" else 6) and all(0.5 <= h <= 2.0 for h in m[:3])
        assert kind == "planar" or m[3:] == [0.0, 0.0, 0.0]
        assert r["factors"] == ref[i]["factors"]  # the momentum has its own generator
        assert r["metrics"]["pid"]["max_abs_error"] != ref[i]["metrics"]["pid"]["max_abs_error"]
    assert (out / "fig_h_cm_errors.png").stat().st_size > 0
    assert "every controller's model assumes h = 0" in (out / "REPORT.md").read_text()


def test_perturbing_the_model_changes_the_controller_not_the_plant(tmp_path):
    out, plain = tmp_path / "model", tmp_path / "plant"
    for d, side in ((out, "model"), (plain, "plant")):
        assert mc.sweep(d, samples=2, seed=3, workers=1, t_final=0.1, robot_scenario="planar4_joint",
                        runs=["pd"], perturb=side)["ok"] == 2
    a, b = _content(out), _content(plain)
    for i in a:
        assert a[i]["factors"] == b[i]["factors"]
        assert a[i]["metrics"]["pd"]["max_abs_torque"] != b[i]["metrics"]["pd"]["max_abs_torque"]


def test_a_failed_run_is_recorded_with_its_message_and_the_sweep_goes_on(tmp_path):
    s = mc.sweep(tmp_path / "f", samples=3, seed=2, workers=1, t_final=0.1, robot_scenario="planar4_joint",
                 runs=["pid"], hooks=faults({0: "raise_singular", 2: "raise_fpe"}))
    assert s["ok"] == 1 and s["failed"] == 2
    rows = _content(tmp_path / "f")
    assert "DynamicSingularityError: dynamic singularity" in rows[0]["error"] and rows[0]["metrics"] is None
    assert rows[2]["error"].startswith("FloatingPointError: ") and rows[1]["status"] == "ok"


ROBOT = ["montecarlo", "--robot-scenario", "planar4_cartesian", "--out", "sweep"]
BAD = [
    (ROBOT + ["--samples", "0"], "--samples must be a positive integer"),
    (ROBOT + ["--samples", "2", "--workers", "0"], "--workers must be a positive integer"),
    (ROBOT + ["--samples", "2", "--seed", "-1"], "--seed must be an integer in [0, 2**63 - 1]"),
    (ROBOT + ["--samples", "2", "--t-final", "nan"], "--t-final must be a finite number > 0"),
    (ROBOT + ["--samples", "2", "--runs", "pid,nope"], "--runs: scenario planar4_cartesian has no run 'nope'"),
    (ROBOT + ["--samples", "2", "--runs", "pid,pid"], "--runs names a run twice"),
    (ROBOT + ["--samples", "2", "--runs", ","], "--runs must be run names separated by commas"),
    (ROBOT + ["--samples", "3", "--method", "sobol"], "--method sobol needs --samples a power of 2"),
    (ROBOT + ["--samples", "2", "--h-range", "1", "0"], "--h-range LO HI needs LO <= HI"),
    (ROBOT + ["--samples", "2", "--scheduler", "local:0"], "--scheduler local:N needs N a positive"),
    (["montecarlo", "--robot-scenario", "nope", "--samples", "2", "--out", "sweep"],
     "--robot-scenario nope: no such robot scenario or file"),
    (["montecarlo", "--robot-scenario", "s1", "--samples", "2", "--out", "sweep"], "is not a robot scenario"),
    # the thesis arm's sweep takes any of S1's runs (issue #32), and refuses others by name
    (["montecarlo", "--samples", "2", "--runs", "pid,nope", "--out", "sweep"], "--runs: scenario s1 has no run 'nope'"),
]


@pytest.mark.parametrize("args, fragment", BAD, ids=[" ".join(a[2:])[:60] for a, _ in BAD])
def test_cli_refuses_bad_arguments_in_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                                           args, fragment):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and lines[0].startswith("ffsms-drake montecarlo: error: "), lines
    assert captured.out == "" and os.listdir(tmp_path) == []


@pytest.mark.parametrize("edit, fragment", [
    (("omega_n: 7.532, zeta", "omega_nn: 7.532, zeta"), "unknown key 'controllers.pid.omega_nn'"),
    (("robots/planar4.urdf", "robots/nope.urdf"), "robot.file:"),
    (("q0: [30.0, 60.0, -30.0, 20.0]", "q0: [30.0, 60.0]"), "trajectory.q0: the robot has 4 joints, got 2"),
])
def test_cli_refuses_a_broken_robot_scenario_file_before_running(tmp_path, monkeypatch, capsys, edit, fragment):
    from ffsms_drake.scenarios.robot import SCENARIO_DIR

    text = (SCENARIO_DIR / "planar4_cartesian.yaml").read_text()
    assert edit[0] in text
    text = text.replace(edit[0], edit[1]).replace("file: robots/", f"file: {SCENARIO_DIR}/robots/")
    (tmp_path / "files").mkdir()
    (tmp_path / "files" / "broken.yaml").write_text(text)
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    assert main(["montecarlo", "--robot-scenario", str(tmp_path / "files" / "broken.yaml"), "--samples", "2",
                 "--out", "sweep"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--robot-scenario " in lines[0] and fragment in lines[0], lines
    assert os.listdir(tmp_path / "cwd") == []


def test_fifty_samples_of_planar4_cartesian_all_ok_and_pd_mpc_beats_pid_on_every_axis(tmp_path, capsys):
    """The physics of the sweep (the check the former robot sweep made): Eq. (5-15) on the plant's
    links, 0.4 s (the disturbance's peak error is near 0.3 s), through the command line on 2 workers."""
    out = tmp_path / "sweep"
    assert main(["montecarlo", "--robot-scenario", "planar4_cartesian", "--samples", "50", "--runs", "pid,pd_mpc",
                 "--t-final", "0.4", "--workers", "2", "--out", str(out)]) == 0
    assert "montecarlo: 50 ok, 0 failed of 50" in capsys.readouterr().out
    rows = mc.load_rows(out / mc.DB_NAME)
    pid, mpc = (np.array([r["metrics"][run]["max_abs_error"] for r in rows]) for run in ("pid", "pd_mpc"))
    assert np.all(mpc.max(axis=0) < pid.max(axis=0)), (pid.max(axis=0), mpc.max(axis=0))
    for e in (pid, mpc):
        assert np.all(e.std(axis=0) / e.mean(axis=0) > 0.01)  # each sample's plant is another plant
    analysis = json.loads((out / "analysis.json").read_text())
    worst = {run: [c["max_error"] for c in analysis["worst_case"][run]] for run in ("pid", "pd_mpc")}
    assert worst["pid"] == pid.max(axis=0).tolist() and worst["pd_mpc"] == mpc.max(axis=0).tolist()


def test_the_analytic_plant_serves_a_reused_sweep_like_the_multibody_plant(tmp_path):
    """--plant analytic on a plant-side joint-space sweep: one reduced-dynamics diagram per worker, each
    sample's inertia factors in its Context (``sweep_loop.ReusedRobotLoop``), the MultibodyPlant's
    errors to rounding (measured 2e-18 rad)."""
    from ffsms_drake.scenarios.sweep_loop import reusable
    from ffsms_drake.scenarios.sweep_sampling import robot_sample

    errs = {}
    for plant in ("multibody", "analytic"):
        mc.sweep(tmp_path / plant, samples=3, seed=1, workers=1, plant=plant, t_final=0.3,
                 robot_scenario="spatial7_joint", runs=["pd"])
        errs[plant] = np.array([r["metrics"]["pd"]["max_abs_error"] for r in mc.load_rows(tmp_path / plant / mc.DB_NAME)])
    task = {"id": 0, "seed": 1, "perturb": "plant", "plant": "analytic", "t_final": 0.3, "runs": ["pd"],
            "scenario": str(mc._robot_path("spatial7_joint"))}
    _, cfgs, _, _ = robot_sample(task)
    assert cfgs["pd"].plant == "analytic" and reusable(cfgs["pd"])
    assert np.abs(errs["multibody"] - errs["analytic"]).max() < 1e-12 < errs["multibody"].min()
