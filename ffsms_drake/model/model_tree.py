"""The checks on a free-floating tree in its plant: one tree, rooted at the base, free of the world.

Refused (``ModelError``, one line naming the element): a closed kinematic loop, a joint
attaching a link to the world, a base that is not the root, a second tree, an unknown base or
end-effector link, a branching tree with no end-effector named, a joint other than revolute,
continuous, prismatic or fixed, a massless link on a moving joint and, in planar mode, a
prismatic joint or a revolute joint whose axis is not the world z.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.model.arm_model import ModelError
from ffsms_drake.model.arm_model import check_vector as _vector

_ARM_JOINTS = ("revolute", "prismatic")  # URDF "continuous" is a revolute joint without limits
_AXIS_TOL = 1e-9


def _find_base(plant, bodies, joints, base):
    """The base body: the named one, or the first with no inboard joint; it must be the root."""
    inboard = {j.child_body().index(): j for j in joints}
    world = plant.world_body().index()
    for j in joints:
        if j.parent_body().index() == world:
            raise ModelError(f"joint '{j.name()}' attaches link '{j.child_body().name()}' to the "
                             "world: a free-floating model must not be jointed to the world")
    roots = [b for b in bodies if b.index() not in inboard]
    if base is None:
        base_body = roots[0]
    else:
        if not plant.HasBodyNamed(base):
            raise ModelError(f"base link '{base}' does not exist (links: "
                             f"{', '.join(b.name() for b in bodies)})")
        base_body = plant.GetBodyByName(base)
        if base_body.index() in inboard:
            j = inboard[base_body.index()]
            raise ModelError(f"base link '{base}' is not the root of the tree: joint '{j.name()}' "
                             f"makes it a child of '{j.parent_body().name()}'")
    for b in roots:
        if b.index() != base_body.index():
            raise ModelError(f"link '{b.name()}' is not connected to the base "
                             f"'{base_body.name()}' (a second tree)")
    return base_body


def _check_masses(plant, arm, mode, ctx):
    """Refuse massless moving subtrees and non-planar axes; check M is positive definite."""
    for j in arm:
        moved = plant.GetBodiesKinematicallyAffectedBy([j.index()])
        if sum(plant.get_body(b).default_mass() for b in moved) == 0.0:
            raise ModelError(f"joint '{j.name()}' moves only massless links (link "
                             f"'{j.child_body().name()}' and outboard): give them an inertia")
        if mode == "planar":
            R_WF = j.frame_on_parent().CalcPoseInWorld(ctx).rotation().matrix()
            axis = R_WF @ j.revolute_axis()
            if abs(abs(axis[2]) - 1.0) > _AXIS_TOL:
                raise ModelError(f"joint '{j.name()}' turns about {np.round(axis, 6).tolist()} "
                                 "in the world: planar mode needs every arm joint revolute about z")
    try:
        np.linalg.cholesky(plant.CalcMassMatrix(ctx))
    except np.linalg.LinAlgError:
        raise ModelError("the mass matrix is singular at q = 0: check the links' inertias") from None


def _arm_joints(joints, mode) -> list:
    """The arm joints: the 1-dof joints in the plant's order (fixed joints merge their links),
    each revolute, continuous or prismatic (planar mode: revolute)."""
    arm = []
    for j in joints:
        if j.num_velocities() == 0:
            continue  # fixed (weld) joints merge their links
        kind = j.type_name()
        if kind not in _ARM_JOINTS:
            raise ModelError(f"joint '{j.name()}' is of type {kind}: only revolute, continuous, "
                             "prismatic and fixed arm joints are supported")
        if mode == "planar" and kind != "revolute":
            raise ModelError(f"joint '{j.name()}' is {kind}: planar mode needs every arm "
                             "joint revolute about z")
        arm.append(j)
    return arm


def _check_tree(plant, joints) -> None:
    """Refuse a closed kinematic loop: a joint whose two links are already connected."""
    root = list(range(plant.num_bodies()))

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for j in joints:
        a, b = find(int(j.parent_body().index())), find(int(j.child_body().index()))
        if a == b:
            raise ModelError(f"joint '{j.name()}' closes a kinematic loop ('{j.parent_body().name()}'"
                             f" to '{j.child_body().name()}'): only trees are supported")
        root[b] = a


def _leaf_link(joints, base_body) -> str:
    """The default end-effector link: the tree's one leaf (a link no joint has as parent)."""
    parents = {int(j.parent_body().index()) for j in joints}
    leaves = [j.child_body().name() for j in joints if int(j.child_body().index()) not in parents]
    if not leaves:
        return base_body.name()
    if len(leaves) > 1:
        raise ModelError(f"end_effector: the tree has {len(leaves)} tips ({', '.join(leaves)}); name the "
                         "end-effector link")
    return leaves[0]


def _end_effector_spec(end_effector):
    """(link name, offset (3,) m) from ("link", [x, y, z])."""
    try:
        name, offset = end_effector
    except (TypeError, ValueError):
        raise ModelError(f'end_effector must be ("link_name", [x, y, z]), got {end_effector!r}') from None
    return str(name), _vector(offset, 3, "end-effector offset")
