"""Robot scenarios from model files: the results folder, the path check, the report section and the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.scenarios import chapter5, robot
from ffsms_drake.scenarios.report import write_report

CLI = [sys.executable, "-m", "ffsms_drake.cli"]


def test_run_writes_metrics_figures_and_logs(tmp_path):
    m = chapter5.run("planar4_cartesian", tmp_path / "p4", t_final=0.5)
    files = sorted(p.name for p in (tmp_path / "p4").iterdir())
    assert files == ["fig_errors.png", "fig_torques.png", "metrics.json", "timeseries.npz"]
    assert m == json.loads((tmp_path / "p4" / "metrics.json").read_text())
    assert m["robot"]["joints"] == ["q1", "q2", "q3", "q4"] and m["space"] == "cartesian"
    assert len(m["controllers"]["pid"]["max_abs_error"]) == 3 and len(m["controllers"]["pid"]["max_abs_torque"]) == 4
    # the path check followed the whole 6 s plan, not just the 0.5 s run
    pc = m["path_check"]
    assert pc["min_singularity_measure"] > pc["threshold"] > 0
    z = np.load(tmp_path / "p4" / "timeseries.npz")
    assert z["pd_mpc/measured"].shape[1] == 2 * 4 + 8 and z["pd_mpc/tau"].shape[1] == 4
    with pytest.raises(Exception, match="exists"):  # not overwritten without force
        chapter5.run("planar4_cartesian", tmp_path / "p4", t_final=0.5)


def test_a_flexible_file_robot_scenario_runs_from_its_file(tmp_path):
    """A scenario file of a robot with flexible joints (no contact guard on a flexible plant): the joint
    path's check runs without the guard and the run writes its folder (it once ended in an AttributeError)."""
    from pathlib import Path

    urdf = Path(robot.__file__).resolve().parent / "robots" / "planar4.urdf"
    f = tmp_path / "flex4.yaml"
    f.write_text(f"""name: flex4
base:
  robot:
    file: {urdf}
    end_effector: {{link: end_effector, offset: [0.0, 0.0, 0.0]}}
    mode: planar
    flexibility: {{joints: {{stiffness: [1.0e5], damping: [10.0]}}}}
  trajectory: {{space: joint, t_f: 0.1, start: [30.0, 60.0, -30.0, 20.0], end: [31.0, 61.0, -31.0, 21.0]}}
  t_final: 0.1
controllers:
  pd: {{kind: pd}}
  f: {{kind: flexible_mpc, flexible_mpc: {{horizon: 8}}}}
""")
    m = chapter5.run(str(f), tmp_path / "out")
    assert set(m["controllers"]) == {"pd", "f"} and (tmp_path / "out" / "metrics.json").is_file()
    assert all(np.all(np.isfinite(m["controllers"][r]["max_abs_error"])) for r in ("pd", "f"))


def test_a_singular_path_is_refused_before_anything_is_written(tmp_path):
    text = (robot.SCENARIO_DIR / "planar4_cartesian.yaml").read_text().replace(
        "end: [1.3, 1.7, 100.0]", "end: [1.2, 2.3, 110.0]")
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar4.urdf").write_text((robot.SCENARIO_DIR / "robots" / "planar4.urdf").read_text())
    f = tmp_path / "singular.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=r"trajectory: the planned path meets a dynamic singularity at t = "):
        chapter5.run(str(f), tmp_path / "out", t_final=0.1)
    assert not (tmp_path / "out").exists()
    r = subprocess.run([*CLI, "run", str(f), "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "dynamic singularity" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_cli_runs_a_robot_scenario_file_on_either_plant(tmp_path):
    f = robot.SCENARIO_DIR / "spatial7_joint.yaml"
    r = subprocess.run([*CLI, "run", str(f), "--out", str(tmp_path / "s7"), "--t-final", "0.1"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "spatial7_joint.yaml: wrote" in r.stdout
    r = subprocess.run([*CLI, "run", "spatial7_joint", "--plant", "analytic", "--out", str(tmp_path / "x"),
                        "--t-final", "0.1", "--controllers", "pd"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "x" / "metrics.json").read_text())
    assert m["plant"] == "analytic (model file)"


def test_report_has_a_robot_section(tmp_path):
    chapter5.run("planar4_joint", tmp_path / "planar4_joint", t_final=0.2)
    text = write_report(tmp_path).read_text()
    assert "## Robots from model files (beyond the thesis)" in text
    assert "### planar4_joint" in text and "| pd_mpc |" in text
    assert "_not run: spatial7_cartesian/metrics.json missing" in text
