"""``run planar4_s6``: Scenario 6 on the planar 4-joint arm, its metrics, figures and report lines."""

import json

import pytest

from ffsms_drake.cli.run import SCENARIOS
from ffsms_drake.scenarios import chapter5
from ffsms_drake.scenarios.report import write_report
from ffsms_drake.scenarios.robot import ROBOT_SCENARIOS


def test_planar4_s6_is_a_shipped_robot_scenario_in_run_all():
    assert "planar4_s6" in ROBOT_SCENARIOS and SCENARIOS["planar4_s6"] == "ffsms_drake.scenarios.robot"


@pytest.mark.slow
def test_run_records_the_refusal_every_plan_and_the_final_poses(tmp_path):
    """About 20 s: the straight path's check over the whole 6 s path and the three plans."""
    m = chapter5.run("planar4_s6", tmp_path / "planar4_s6", t_final=0.2)
    pc = m["path_check"]
    assert pc["straight_path_refused"].startswith("trajectory: the planned path meets a dynamic singularity")
    assert pc["plan"]["cost"] == "smooth" and pc["plan"]["min_singularity_measure"] >= pc["plan"]["margin"]
    assert list(pc["costs"]) == ["smooth", "base", "base-return"]
    assert set(m["controllers"]) == {"pid", "pd_mpc"}
    assert all(len(c["final_pose_error"]) == 3 for c in m["controllers"].values())
    assert {"fig_plan.png", "fig_plan_measure.png"} <= set(m["figures"])
    assert json.loads((tmp_path / "planar4_s6" / "metrics.json").read_text())["path_check"] == pc
    text = write_report(tmp_path).read_text()
    assert "### planar4_s6" in text
    assert "its straight quintic Cartesian path is refused before it runs" in text
    assert "| base-return |" in text
