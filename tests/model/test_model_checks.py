"""Reading and refusing robot files: ffsms_drake.model.model_file (parsing, inertia checks) and
ffsms_drake.model.model_tree (the tree, its base, its joints, its end effector), through
FreeFloatingModel."""

import pytest

from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.model.urdf import ffsms_urdf

EE = ("end_effector", [0.0, 0.0, 0.0])


def test_from_file_resolves_and_parses(tmp_path, nominal):
    path = tmp_path / "ffsms.urdf"
    path.write_text(ffsms_urdf(nominal))
    m = FreeFloatingModel.from_file(path, end_effector=EE, mode="planar")
    assert m.n == 3 and m.base_body == "base"


# ---- refused models (item 6) ---------------------------------------------------------------

_OK_LINK = '<link name="{}"><inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
_JOINT = ('<joint name="{}" type="{}"><parent link="{}"/><child link="{}"/><axis xyz="{}"/>'
          '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')


def _two_links(kind="revolute", axis="0 0 1", child=None):
    child = child or _OK_LINK.format("b")
    return f'<robot name="r">{_OK_LINK.format("a")}{child}{_JOINT.format("j", kind, "a", "b", axis)}</robot>'


def _refused(match, text=None, file_type="urdf", **kw):
    kw.setdefault("end_effector", ("b", [0, 0, 0]))
    with pytest.raises(ModelError, match=match) as e:
        FreeFloatingModel.from_string(text if text is not None else _two_links(), file_type, **kw)
    assert "\n" not in str(e.value)
    return str(e.value)


_SDF_LOOP = """<?xml version="1.0"?><sdf version="1.9"><model name="m">
<link name="a"><inertial><mass>1</mass></inertial></link>
<link name="b"><inertial><mass>1</mass></inertial></link>
<link name="c"><inertial><mass>1</mass></inertial></link>
<joint name="ab" type="revolute"><parent>a</parent><child>b</child><axis><xyz>0 0 1</xyz></axis></joint>
<joint name="bc" type="revolute"><parent>b</parent><child>c</child><axis><xyz>0 0 1</xyz></axis></joint>
<joint name="ca" type="revolute"><parent>c</parent><child>a</child><axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>"""


@pytest.mark.parametrize("match, kw", [
    (r"does not parse: .*line 1", dict(text="<robot name='x'><link")),
    (r"does not parse: .*'zz'", dict(text='<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                                     '<parent link="a"/><child link="zz"/></joint></robot>')),
    (r"base link 'b' is not the root of the tree: joint 'j' makes it a child of 'a'", dict(base="b")),
    (r"base link 'nope' does not exist", dict(base="nope")),
    (r"end-effector link 'nope' does not exist", dict(end_effector=("nope", [0, 0, 0]))),
    (r"link 'b' has an inertia that is not positive definite", dict(text=_two_links(child=_OK_LINK.format("b").replace('izz="1"', 'izz="-5"')))),
    (r"link 'b' has mass -5 kg", dict(text=_two_links(child=_OK_LINK.format("b").replace('value="5"', 'value="-5"')))),
    (r"link 'b' has principal moments .* triangle", dict(text=_two_links(child=_OK_LINK.format("b").replace('izz="1"', 'izz="3"')))),
    (r"joint 'j' moves only massless links \(link 'b'", dict(text=_two_links(child='<link name="b"/>'))),
    (r"joint 'j' is prismatic: planar mode", dict(text=_two_links("prismatic", "1 0 0"), mode="planar")),
    (r"joint 'j' turns about \[1.0, 0.0, 0.0\] in the world: planar mode", dict(text=_two_links(axis="1 0 0"), mode="planar")),
    (r"joint 'j' is of type planar", dict(text=_two_links("planar"))),
    (r"joint 'w' attaches link 'a' to the world", dict(text=_two_links().replace(
        "</robot>", '<joint name="w" type="fixed"><parent link="world"/><child link="a"/></joint></robot>'))),
    (r"link 'c' is not connected to the base 'a'", dict(text=_two_links().replace("</robot>", _OK_LINK.format("c") + "</robot>"))),
    (r"joint 'ca' closes a kinematic loop", dict(text=_SDF_LOOP, file_type="sdf")),
    (r"file_type must be one of", dict(file_type="mjcf")),
    (r"mode must be one of", dict(mode="3d")),
])
def test_bad_models_are_refused_naming_the_element(match, kw):
    _refused(match, **kw)


def test_missing_and_unknown_files_are_refused(tmp_path):
    with pytest.raises(ModelError, match="model file not found: .*nope.urdf"):
        FreeFloatingModel.from_file(tmp_path / "nope.urdf", end_effector=EE)
    bad = tmp_path / "arm.xml"
    bad.write_text("<robot/>")
    with pytest.raises(ModelError, match=r"unknown model format '.xml'"):
        FreeFloatingModel.from_file(bad, end_effector=EE)


def test_planar_accepts_minus_z_and_continuous_and_spatial_accepts_prismatic():
    assert FreeFloatingModel.from_string(_two_links(axis="0 0 -1"), end_effector=("b", [1, 0, 0]),
                                         mode="planar").n == 1
    assert FreeFloatingModel.from_string(_two_links("continuous"), end_effector=("b", [1, 0, 0]),
                                         mode="planar").n == 1
    m = FreeFloatingModel.from_string(_two_links("prismatic", "1 0 0"), end_effector=("b", [0, 0, 0]))
    assert m.n == 1 and m.J_star([0.2]).shape == (6, 1)


def test_a_branching_tree_must_name_its_end_effector():
    urdf = """<robot name="y">
      <link name="base"><inertial><mass value="100"/><inertia ixx="10" iyy="10" izz="10" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="a"><inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="b"><inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="ja" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
      <joint name="jb" type="continuous"><parent link="base"/><child link="b"/><axis xyz="0 0 1"/></joint>
    </robot>"""
    with pytest.raises(ModelError, match=r"end_effector: the tree has 2 tips \(a, b\); name the end-effector link"):
        FreeFloatingModel.from_string(urdf, mode="planar")
    assert FreeFloatingModel.from_string(urdf, mode="planar", end_effector=("b", [0, 0, 0])).n == 2
