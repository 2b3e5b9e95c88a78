"""The thesis arm's surfaces on a robot from a model file (issue #26 item 5): the replay with its top
view and snapshots, the report of a folder of robot runs (a user's own scenario too), the workspace's
refusal, and no percentage for a reduction between two errors at rounding level."""

import json
import subprocess
import sys

import pytest

from ffsms_drake.analysis.metrics import ROUNDING_LEVEL, at_rounding, reduction_percent
from ffsms_drake.scenarios import robot

CLI = [sys.executable, "-m", "ffsms_drake.cli"]


def _cli(*args, timeout=600):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A folder of robot runs: a shipped scenario with --animate --top-view, and a user's own scenario
    file (the shipped planar one under another name, in another folder)."""
    d = tmp_path_factory.mktemp("runs")
    r = _cli("run", "planar4_joint", "--out", str(d / "planar4_joint"), "--t-final", "0.5", "--animate", "--top-view")
    assert r.returncode == 0, r.stderr
    own = d / "mine"
    (own / "robots").mkdir(parents=True)
    (own / "robots" / "planar4.urdf").write_text((robot.SCENARIO_DIR / "robots" / "planar4.urdf").read_text())
    text = (robot.SCENARIO_DIR / "planar4_cartesian.yaml").read_text().replace("name: planar4_cartesian",
                                                                                "name: my_arm")
    (own / "my_arm.yaml").write_text(text)
    r = _cli("run", str(own / "my_arm.yaml"), "--out", str(d / "my_arm"), "--t-final", "0.5")
    assert r.returncode == 0, r.stderr
    return d


def test_top_view_replay_and_snapshots_for_a_file_robot(runs):
    folder = runs / "planar4_joint"
    m = json.loads((folder / "metrics.json").read_text())
    assert m["animation"] == ["animation.html", "snapshot_t0.png", "snapshots.json"]  # t_final 0.5: one time
    snaps = json.loads((folder / "snapshots.json").read_text())["snapshots"]
    assert [s["t"] for s in snaps] == [0.0] and len(snaps[0]["q"]) == 4
    page = (folder / "animation.html").read_text()
    assert len(page) > 100_000 and (folder / "snapshot_t0.png").stat().st_size > 10_000


def test_report_reads_a_folder_of_robot_runs_and_a_users_own(runs):
    r = _cli("report", "--out", str(runs))
    assert r.returncode == 0, r.stderr
    text = (runs / "REPORT.md").read_text()
    assert "### planar4_joint" in text and "### my_arm" in text
    assert "_not run: my_arm" not in text
    # the perfect-model joint run tracks to rounding: no percentage between two rounding errors
    assert "not meaningful (both errors < 1e-09: rounding)" in text
    m = json.loads((runs / "planar4_joint" / "metrics.json").read_text())
    assert all(v is None for v in m["reduction_vs_pid"]["pd_mpc"])
    # a run's own folder reports too
    r = _cli("report", "--out", str(runs / "my_arm"))
    assert r.returncode == 0, r.stderr
    assert "### my_arm" in (runs / "my_arm" / "REPORT.md").read_text()


def test_workspace_refuses_a_file_robots_run_by_name(runs, tmp_path):
    r = _cli("workspace", "--out", str(tmp_path / "ws"), "--run", str(runs / "my_arm"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "planar4.urdf" in r.stderr and "are not computed for another robot" in r.stderr
    assert not (tmp_path / "ws").exists()


def test_reduction_at_rounding_level_is_not_a_percentage():
    assert reduction_percent([1e-3, 2e-12], [2e-3, 1e-13]) == pytest.approx([50.0, float("nan")], nan_ok=True)
    assert at_rounding([2e-12, 0.0], [1e-13, 5e-10]) and not at_rounding([2e-12], [2 * ROUNDING_LEVEL])
