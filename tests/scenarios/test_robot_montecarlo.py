"""Monte-Carlo on a robot from a URDF file (Eq. (5-15) on its plant): factors, sweep, workers, CLI."""

import json
import os

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import robot_montecarlo as rmc

T = 0.4  # s: the disturbance's peak error is near 0.3 s, so the worst case is inside the horizon
N = 50
RUNS = ["pid", "pd_mpc"]
SCENARIO = "planar4_cartesian"


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    """The 50-sample sweep of planar4_cartesian (pid, pd_mpc), through the command line, 2 workers:
    (folder, summary.json, samples.json, standard output)."""
    out = tmp_path_factory.mktemp("rmc") / "sweep"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["montecarlo", "--robot-scenario", SCENARIO, "--samples", str(N), "--runs", ",".join(RUNS),
                     "--t-final", str(T), "--workers", "2", "--out", str(out)])
    assert code == 0, buf.getvalue()
    return (out, json.loads((out / "summary.json").read_text()), json.loads((out / "samples.json").read_text()),
            buf.getvalue())


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The same sweep's first 4 samples, run again with 1 and with 2 workers: {workers: folder}."""
    base = tmp_path_factory.mktemp("rmc_small")
    out = {}
    for w in (1, 2):
        out[w] = base / f"w{w}"
        rmc.robot_sweep(SCENARIO, out[w], samples=4, seed=0, workers=w, runs=RUNS, t_final=T)
    return out


def _body_names(name):
    from ffsms_drake.diagrams.loop_start import file_model
    from ffsms_drake.scenarios.robot import load_robot_scenario

    return file_model(load_robot_scenario(name).base).body_names


# ---------------------------------------------------------------------------
# Factors
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["planar4_cartesian", "spatial7_joint"])
def test_factors_are_inside_the_eq_5_15_bands_base_first(name):
    bodies = _body_names(name)
    F = np.array([list(rmc.robot_factors(bodies, 11, i).values()) for i in range(2000)])
    assert list(rmc.robot_factors(bodies, 11, 0)) == list(bodies)  # {link: factor}, base first
    lo, hi = F.min(axis=0), F.max(axis=0)
    assert lo[0] >= 0.80 and hi[0] <= 1.05 and lo[0] < 0.81 and hi[0] > 1.04  # uniform over the base's band
    assert np.all(lo[1:] >= 0.95) and np.all(hi[1:] <= 1.05)
    assert np.all(lo[1:] < 0.955) and np.all(hi[1:] > 1.045)
    assert F[:, 0].mean() == pytest.approx(0.925, abs=0.01) and np.allclose(F[:, 1:].mean(axis=0), 1.0, atol=0.005)


def test_factors_depend_only_on_seed_and_index():
    bodies = _body_names(SCENARIO)
    a = rmc.robot_factors(bodies, 5, 7)
    for i in range(20):  # drawing others first changes nothing
        rmc.robot_factors(bodies, 5, i)
    assert rmc.robot_factors(bodies, 5, 7) == a
    assert rmc.robot_factors(tuple(bodies), np.int64(5), 7) == a
    assert rmc.robot_factors(bodies, 5, 8) != a and rmc.robot_factors(bodies, 6, 7) != a
    # the generator of analysis.sampling's rule: numpy.random.default_rng([seed, index])
    u = np.random.default_rng([5, 7]).random(len(bodies))
    assert a[bodies[0]] == pytest.approx(0.80 + 0.25 * u[0], rel=0, abs=1e-15)
    assert [a[b] for b in bodies[1:]] == pytest.approx(list(0.95 + 0.10 * u[1:]), rel=0, abs=1e-15)
    with pytest.raises(ValueError, match="index must be >= 0"):
        rmc.robot_factors(bodies, 5, -1)


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------


def test_sweep_of_50_samples_all_ok_and_pd_mpc_beats_pid_on_every_axis(big):
    out, s, samples, stdout = big
    assert sorted(os.listdir(out)) == sorted(rmc.FILES)
    assert s["samples"] == N and s["t_final"] == T and s["axes"] == ["x_E", "y_E", "theta_E"]
    for run in RUNS:
        assert s["runs"][run]["ok"] == N and s["runs"][run]["failed"] == 0, s["failures"]
    pid, mpc = (np.array(s["runs"][r]["worst_max_abs_error"]) for r in RUNS)
    assert np.all(mpc < pid), (pid, mpc)
    assert np.allclose(s["reduction_vs_pid"]["pd_mpc"], 100 * (1 - mpc / pid), rtol=1e-12)
    # the summary is the samples' own numbers
    for run in RUNS:
        e = np.array([r["runs"][run]["max_abs_error"] for r in samples["samples"]])
        assert np.array_equal(e.max(axis=0), s["runs"][run]["worst_max_abs_error"])
        assert np.allclose(e.mean(axis=0), s["runs"][run]["mean_max_abs_error"], rtol=1e-12)
        assert list(e.argmax(axis=0)) == s["runs"][run]["worst_sample"]
    assert "PD + MPC vs PID (%)" in (out / "REPORT.md").read_text()
    assert "pd_mpc vs pid: worst-case reduction" in stdout
    print(f"\nworst max|e| pid {pid}, pd_mpc {mpc}, reduction {s['reduction_vs_pid']['pd_mpc']} %, "
          f"wall {s['wall_time_s']:.1f} s on {s['workers']} workers")


def test_sweep_records_the_drawn_factors_and_the_plant_really_differs(big):
    _, s, samples, _ = big
    rows = samples["samples"]
    assert [r["index"] for r in rows] == list(range(N))
    for r in rows:
        assert r["factors"] == rmc.robot_factors(s["bodies"], 0, r["index"])
        for run in RUNS:
            m = r["runs"][run]
            assert m["status"] == "ok" and m["error"] is None
            assert len(m["max_abs_error"]) == 3 and len(m["final_abs_error"]) == 3 and len(m["max_abs_torque"]) == 4
            assert np.all(np.array(m["final_abs_error"]) <= np.array(m["max_abs_error"]))
    for run in RUNS:  # each sample's plant is another plant: its error is another error
        e = np.array([r["runs"][run]["max_abs_error"] for r in rows])
        assert len({tuple(x) for x in e}) == N
        assert np.all(e.std(axis=0) / e.mean(axis=0) > 0.01), (run, e.std(axis=0) / e.mean(axis=0))
        tau = np.array([r["runs"][run]["max_abs_torque"] for r in rows])
        assert np.all(tau.std(axis=0) > 0)


def test_samples_json_does_not_depend_on_the_workers_nor_on_the_other_samples(small, big):
    a = (small[1] / "samples.json").read_text()
    assert a == (small[2] / "samples.json").read_text()
    assert json.loads(a)["samples"] == big[2]["samples"][:4]  # a sample is the same in a longer sweep
    s1, s2 = (json.loads((small[w] / "summary.json").read_text()) for w in (1, 2))
    assert s1["workers"] == 1 and s2["workers"] == 2 and s1["runs"] == s2["runs"]


def test_a_failed_run_is_recorded_with_its_one_line_message(tmp_path):
    s = rmc.robot_sweep(SCENARIO, tmp_path / "f", samples=3, seed=2, workers=1, runs=["pid"], t_final=0.1,
                        faults={0: "singular", 2: "fpe"})
    assert s["runs"]["pid"]["ok"] == 1 and s["runs"]["pid"]["failed"] == 2
    rows = json.loads((tmp_path / "f" / "samples.json").read_text())["samples"]
    assert rows[0]["runs"]["pid"]["status"] == "failed"
    assert rows[0]["runs"]["pid"]["error"].startswith("DynamicSingularityError: ")
    assert rows[2]["runs"]["pid"]["error"].startswith("FloatingPointError: ")
    assert rows[0]["runs"]["pid"]["max_abs_error"] is None and rows[1]["runs"]["pid"]["status"] == "ok"
    assert s["runs"]["pid"]["worst_sample"] == [1, 1, 1]
    assert [(f["index"], f["run"]) for f in s["failures"]] == [(0, "pid"), (2, "pid")]
    report = (tmp_path / "f" / "REPORT.md").read_text()
    assert "sample 0, pid: DynamicSingularityError" in report and "reduction" not in s


# ---------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------

ROBOT = ["montecarlo", "--robot-scenario", SCENARIO, "--out", "sweep"]
BAD = [
    (ROBOT + ["--samples", "0"], "--samples must be a positive integer"),
    (ROBOT + ["--samples", "-2"], "--samples must be a positive integer"),
    (ROBOT + ["--samples", "2", "--workers", "0"], "--workers must be a positive integer"),
    (ROBOT + ["--samples", "2", "--seed", "-1"], "--seed must be an integer in [0, 2**63 - 1]"),
    (ROBOT + ["--samples", "2", "--t-final", "0"], "--t-final must be a finite number > 0"),
    (ROBOT + ["--samples", "2", "--t-final", "nan"], "--t-final must be a finite number > 0"),
    (ROBOT + ["--samples", "2", "--runs", "pid,nope"], "--runs: scenario planar4_cartesian has no run 'nope'"),
    (ROBOT + ["--samples", "2", "--runs", "pid,pid"], "--runs names a run twice"),
    (ROBOT + ["--samples", "2", "--runs", ","], "--runs must be run names separated by commas"),
    (ROBOT + ["--samples", "2", "--plant", "analytic"], "--plant is an option of the thesis arm's sweep"),
    (ROBOT + ["--samples", "2", "--perturb", "model"], "--perturb is an option of the thesis arm's sweep"),
    (ROBOT + ["--samples", "2", "--method", "random"], "--method is an option of the thesis arm's sweep"),
    (ROBOT + ["--samples", "2", "--resume"], "--resume is an option of the thesis arm's sweep"),
    (ROBOT + ["--samples", "2", "--chunk", "3"], "--chunk is an option of the thesis arm's sweep"),
    (ROBOT + ["--samples", "2", "--scheduler", "local:2"], "--scheduler is an option of the thesis arm's sweep"),
    (["montecarlo", "--robot-scenario", "nope", "--samples", "2", "--out", "sweep"],
     "--robot-scenario nope: no such robot scenario or file"),
    (["montecarlo", "--robot-scenario", "s1", "--samples", "2", "--out", "sweep"],
     "--robot-scenario s1: /"),  # the thesis's s1.yaml, found by name, is refused below
    (["montecarlo", "--robot-scenario", "{thesis_yaml}", "--samples", "2", "--out", "sweep"],
     "is not a robot scenario"),
    (["montecarlo", "--samples", "2", "--runs", "pid", "--out", "sweep"], "--runs needs --robot-scenario"),
]


@pytest.mark.parametrize("args, fragment", BAD, ids=[" ".join(a[2:])[:60] for a, _ in BAD])
def test_cli_refuses_bad_arguments_in_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys,
                                                                           args, fragment):
    from ffsms_drake.scenarios.scenario import SCENARIO_DIR

    monkeypatch.chdir(tmp_path)
    args = [a.replace("{thesis_yaml}", str(SCENARIO_DIR / "s1.yaml")) for a in args]
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    if "s1" in args:
        assert "is not a robot scenario" in captured.err
    assert len(lines) == 1 and fragment in lines[0] and lines[0].startswith("ffsms-drake montecarlo: error: "), lines
    assert captured.out == ""
    assert os.listdir(tmp_path) == []


def test_cli_refuses_an_existing_folder_without_force_and_replaces_it_with_force(tmp_path, capsys, small):
    out = small[1]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["montecarlo", "--robot-scenario", SCENARIO, "--samples", "1", "--runs", "pid", "--t-final", "0.05",
            "--workers", "1", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; pass --force" in err[0], err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # left as it was
    assert sorted(os.listdir(out.parent)) == ["w1", "w2"]  # no temporary sibling, no lock file left
    # a folder of another kind: a file is refused even with --force
    (tmp_path / "afile").write_text("x")
    assert main([*args[:-1], str(tmp_path / "afile"), "--force"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    # --force replaces it (in a copy: the folder is shared with the other tests)
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert main([*args[:-1], str(copy), "--force"]) == 0
    assert json.loads((copy / "summary.json").read_text())["samples"] == 1
    assert sorted(os.listdir(copy)) == sorted(rmc.FILES)


@pytest.mark.parametrize("edit, fragment", [
    (("omega_n: 7.532, zeta", "omega_nn: 7.532, zeta"), "unknown key 'controllers.pid.omega_nn'"),
    (("robots/planar4.urdf", "robots/nope.urdf"), "robot.file:"),
    (("q0: [30.0, 60.0, -30.0, 20.0]", "q0: [30.0, 60.0]"), "trajectory.q0: the robot has 4 joints, got 2"),
])
def test_cli_refuses_a_broken_robot_scenario_file_before_running(tmp_path, monkeypatch, capsys, edit, fragment):
    from ffsms_drake.scenarios.robot import SCENARIO_DIR

    text = (SCENARIO_DIR / f"{SCENARIO}.yaml").read_text()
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
