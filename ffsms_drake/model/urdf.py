"""The thesis's planar FFSMS (Figure 2-1, Table 5-1) as URDF text, for ``FreeFloatingModel``.

Each URDF link frame sits at its inboard joint (URDF puts a child link's frame on its joint),
with x along the body: the CM of link i at x = l_i, joint i+1 at x = l_i + r_i. The base's
frame is at its CM, joint 1 at x = r0. Each body's inertia about its CM is that of
``systems/multibody_plant.py`` (a thin planar body: Ixx = Iyy = Izz / 2). The end-effector is
a massless link ``end_effector`` fixed at x = l3 + r3 on link 3, so the thesis's system is
``FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=("end_effector", [0, 0, 0]),
mode="planar")``. No world joint: the model adds the base's PlanarJoint.
"""

from __future__ import annotations

from ffsms_drake.model.parameters import FFSMSParameters


def _inertial(mass: float, izz: float, x: float) -> str:
    """An <inertial> block: mass (kg) with its CM at (x, 0, 0) m, thin planar inertia (kg m^2)."""
    half = izz / 2.0
    return (f'<inertial><origin xyz="{x!r} 0 0"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{half!r}" iyy="{half!r}" izz="{izz!r}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial>")


def ffsms_urdf(params: FFSMSParameters, name: str = "ffsms") -> str:
    """URDF of the base, links 1-3 (revolute about z: joints q1, q2, q3) and the end-effector.

    Args:
        params: masses (kg), inertias about each CM (kg m^2) and lengths (m).
        name: the robot name.

    Floats are written with ``repr``, so they parse back bit for bit.
    """
    if not isinstance(params, FFSMSParameters):
        raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
    m, I, l, r = params.m, params.I, params.l, params.r
    links = [f'<link name="base">{_inertial(m[0], I[0], 0.0)}</link>']
    links += [f'<link name="link{i}">{_inertial(m[i], I[i], l[i - 1])}</link>' for i in range(1, 4)]
    links.append('<link name="end_effector"/>')
    # joint i on body i-1: at r0 on the base (frame at its CM), at l + r on a link (frame at its joint)
    offsets = [r[0], l[0] + r[1], l[1] + r[2]]
    parents = ["base", "link1", "link2"]
    joints = [
        f'<joint name="q{i}" type="continuous"><parent link="{parents[i - 1]}"/>'
        f'<child link="link{i}"/><origin xyz="{offsets[i - 1]!r} 0 0"/><axis xyz="0 0 1"/></joint>'
        for i in range(1, 4)
    ]
    joints.append('<joint name="end_effector_mount" type="fixed"><parent link="link3"/>'
                  f'<child link="end_effector"/><origin xyz="{l[2] + r[3]!r} 0 0"/></joint>')
    return "\n".join([f'<?xml version="1.0"?>\n<robot name="{name}">', *links, *joints, "</robot>\n"])
