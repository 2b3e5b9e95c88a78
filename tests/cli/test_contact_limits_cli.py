"""``ffsms-drake run`` on a robot whose links collide or whose joints leave their limits: one line
naming what happened (a refused path exits 2, a stopped run 1), the report mode's line and metrics."""

import json

from ffsms_drake.cli import main
from tests.diagrams.test_run_guard import FOLD, LIMITED


def _scenario(tmp_path, text, end, disturbance=None, **robot):
    (tmp_path / "fold.urdf").write_text(text)
    extra = "".join(f", {k}: {v}" for k, v in robot.items())
    path = tmp_path / "fold.yaml"
    path.write_text("name: fold\nbase:\n"
                    f"  robot: {{file: fold.urdf, mode: planar, end_effector: {{link: link2, offset: [1.0, 0, 0]}}{extra}}}\n"
                    f"  trajectory: {{space: joint, start: [0, 0], end: [0, {end}], t_f: 2.0}}\n  t_final: 2.0\n"
                    + (f"  disturbance: {disturbance}\n" if disturbance else "")
                    + "controllers:\n  pd: {kind: pd}\n")
    return str(path)


def test_a_joint_path_into_a_collision_is_refused_before_the_run_with_exit_2(tmp_path, capsys):
    assert main(["run", _scenario(tmp_path, FOLD, 170), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "trajectory: the planned path brings bodies 'base' and 'link2' to signed " \
        "distance -" in err and " t = 1." in err
    assert not (tmp_path / "out").exists()


def test_a_run_pushed_past_a_limit_ends_in_one_line_with_exit_1(tmp_path, capsys):
    scenario = _scenario(tmp_path, LIMITED, 99, disturbance=[0.0, 10.0], self_collision="ignore")
    assert main(["run", scenario, "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "JointLimitError: joint limit: joint 'q2' at 100." in err
    assert not (tmp_path / "out").exists()


def test_a_path_beyond_a_limit_is_refused_with_exit_2(tmp_path, capsys):
    assert main(["run", _scenario(tmp_path, LIMITED, 120, self_collision="ignore"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "joint 'q2' beyond its upper limit 100 deg at t = 1." in err


def test_report_and_ignore_say_what_they_did(tmp_path, capsys):
    out = tmp_path / "out"
    scenario = _scenario(tmp_path, LIMITED, 120, self_collision="ignore", joint_limits="report")
    assert main(["run", scenario, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "self_collision: ignore: 2 collision geometries filtered out of contact" in printed
    assert "joint q2 went 20 deg beyond its upper limit" in printed
    m = json.loads((out / "metrics.json").read_text())
    assert [round(x, 9) for x in m["robot"]["contact_and_limits"]["limits"]["q2"]] == [-30.0, 100.0]
    assert m["controllers"]["pd"]["joint_limit_excursion"]["q2"]["side"] == "upper"
