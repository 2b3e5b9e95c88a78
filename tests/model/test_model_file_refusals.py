"""Model files Drake cannot load are refused in one line naming the file and the element
(ffsms_drake.model.model_file), by the model and the simulated plant alike, and by the CLI
(exit 2): zero-size or negative shapes (Drake's constructors abort, which pydrake raises as
SystemExit), a missing mesh, bad XML, a binary or non-UTF-8 file."""

import pytest

from ffsms_drake.cli import main
from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant

_INERTIAL = '<inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'


def _urdf(b_geometry="", a_geometry=""):
    return (f'<robot name="r"><link name="a">{_INERTIAL}{a_geometry}</link>'
            f'<link name="b">{_INERTIAL}{b_geometry}</link>'
            '<joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>')


_SDF_ZERO_BOX = """<?xml version="1.0"?><sdf version="1.9"><model name="m">
<link name="a"><inertial><mass>1</mass></inertial></link>
<link name="b"><inertial><mass>1</mass></inertial>
  <collision name="shell"><geometry><box><size>0.1 0.1 0</size></box></geometry></collision></link>
<joint name="ab" type="revolute"><parent>a</parent><child>b</child><axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>"""


@pytest.mark.parametrize("text, file_type, match", [
    (_urdf('<visual><geometry><box size="0.1 0 0.1"/></geometry></visual>'), "urdf",
     r"link 'b' <visual> <box>: size '0.1 0 0.1' \(every dimension must be finite and > 0\)"),
    (_urdf(a_geometry='<collision name="c"><geometry><cylinder radius="0.1" length="0"/></geometry></collision>'),
     "urdf", r"link 'a' <collision> 'c' <cylinder>: length '0'"),
    (_urdf('<collision><geometry><sphere radius="-0.5"/></geometry></collision>'), "urdf",
     r"link 'b' <collision> <sphere>: radius '-0.5' \(.* >= 0\)"),
    (_urdf('<visual><geometry><box size="0.1 nan 0.1"/></geometry></visual>'), "urdf", r"link 'b' <visual> <box>"),
    (_SDF_ZERO_BOX, "sdf", r"link 'b' <collision> 'shell' <box>: size '0.1 0.1 0'"),
])
@pytest.mark.parametrize("reader", ["model", "plant"])
def test_zero_or_negative_shapes_are_refused_naming_the_link(text, file_type, match, reader):
    with pytest.raises(ModelError, match=f"^<{file_type} string>: {match}") as e:
        if reader == "model":
            FreeFloatingModel.from_string(text, file_type, end_effector=("b", [0, 0, 0]), mode="planar")
        else:
            FreeFloatingPlant(text, file_type=file_type, end_effector=("b", [0, 0, 0]), mode="planar")
    assert "\n" not in str(e.value)


def test_valid_shapes_pass_and_their_geometry_is_parsed_by_the_model():
    text = _urdf('<collision><geometry><box size="0.1 0.2 0.3"/></geometry></collision>'
                 '<visual><geometry><sphere radius="0"/></geometry></visual>')
    model = FreeFloatingModel.from_string(text, end_effector=("b", [0, 0, 0]), mode="planar")
    assert model.plant.num_collision_geometries() == 1  # read as the simulated plant reads it


def test_a_missing_mesh_is_refused_by_model_and_plant_naming_the_file_and_line(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_text(_urdf('<visual><geometry><mesh filename="gone.obj"/></geometry></visual>'))
    for read in (lambda: FreeFloatingModel.from_file(path, end_effector=("b", [0, 0, 0])),
                 lambda: FreeFloatingPlant(path, end_effector=("b", [0, 0, 0]))):
        with pytest.raises(ModelError, match=rf"{path} does not parse: {path}:1: .*'gone.obj'.* does not exist"):
            read()


@pytest.mark.parametrize("data, match", [
    (b"\x7fELF\x02\x01\x01\x00\x00\x00", r"is a binary file, not URDF or SDFormat text \(a NUL byte at offset 7\)"),
    ('<robot name="r\u00e9"/>'.encode("latin-1"), r"is not UTF-8 text \(byte 0xe9 at offset 14\)"),
])
def test_binary_and_non_utf8_files_are_refused(tmp_path, data, match):
    path = tmp_path / "r.urdf"
    path.write_bytes(data)
    for read in (lambda: FreeFloatingModel.from_file(path), lambda: FreeFloatingPlant(path)):
        with pytest.raises(ModelError, match=f"^{path}: {match}"):
            read()


def _zero_box_robot(tmp_path):
    path = tmp_path / "zero.urdf"
    path.write_text(_urdf('<visual><geometry><box size="0.1 0 0.1"/></geometry></visual>'))
    return path


def test_model_robot_refuses_a_zero_box_with_exit_2(tmp_path, capsys):
    path = _zero_box_robot(tmp_path)
    assert main(["model", "--robot", str(path), "--mode", "planar", "--q", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(path) in err and "link 'b' <visual> <box>: size '0.1 0 0.1'" in err


@pytest.mark.parametrize("command", [["run", "{scenario}"], ["montecarlo", "--robot-scenario", "{scenario}", "--samples", "2"]])
def test_run_and_montecarlo_refuse_a_zero_box_robot_scenario_with_exit_2(tmp_path, capsys, command):
    path = _zero_box_robot(tmp_path)
    scenario = tmp_path / "zero.yaml"
    scenario.write_text(f"name: zero\nbase:\n  robot: {{file: {path}, mode: planar}}\n"
                        "  trajectory: {space: joint, start: [0], end: [10], t_f: 1.0}\n  t_final: 1.0\n"
                        "controllers:\n  pd: {kind: pd}\n")
    argv = [a.format(scenario=scenario) for a in command] + ["--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{path}: link 'b' <visual> <box>" in err
    assert not (tmp_path / "out").exists()


def test_model_robot_reports_the_collision_geometry_and_the_limits_a_run_acts_on(tmp_path, capsys):
    import json

    path = tmp_path / "r.urdf"
    path.write_text(_urdf('<collision><geometry><sphere radius="0.1"/></geometry></collision>')
                    .replace('type="continuous">', 'type="revolute"><limit lower="-0.5" upper="1.0" effort="1" velocity="1"/>'))
    assert main(["model", "--robot", str(path), "--mode", "planar", "--q", "10", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["collision_geometries"] == 1
    assert r["joint_limits"]["j"] == pytest.approx([-28.64788975654116, 57.29577951308232])
    assert main(["model", "--robot", str(path), "--mode", "planar", "--q", "10"]) == 0
    assert "collision geometries: 1 (robot.self_collision acts on them); joint limits (deg, m): j [-28.6479, 57.2958]" \
        in capsys.readouterr().out
