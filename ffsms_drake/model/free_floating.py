"""A general free-floating space manipulator on Drake's MultibodyPlant (math only, no Simulator).

The model parses a URDF or SDFormat tree, switches gravity off, puts the root body (the base)
on a floating joint and evaluates, with the plant's own routines (``CalcMassMatrix``,
``CalcJacobianSpatialVelocity``, ``CalcBiasTerm``; AutoDiffXd for the one time derivative),
the arm's dynamics after the base is eliminated by momentum conservation:

    H*(q)     = M_qq - M_qb M_bb^-1 M_bq                       (the thesis's H, Eq. (2-57))
    J*(q)     = J_q - J_b M_bb^-1 M_bq                         (Eq. (2-37))
    v_b       = M_bb^-1 (p_b - M_bq q')                        (Eq. (2-28) in general)
    b*(q, q') = (C v)_q - M_qb M_bb^-1 (C v)_b,  v = [v_b; q'] (C* q' + g_h of Eq. (2-56))

with M the plant's mass matrix, b the base's and q the arm's generalized velocities, and p_b
the base's generalized momentum. The arm's equation of motion is H* q'' + b* = tau: the base
rows M_bb v_b' + M_bq q'' + (C v)_b = 0 (no force on the base) give v_b', and substituting
it in the arm rows gives H* and b*. With v_b as above, the system carries the requested total
momentum, so b* holds the gyroscopic and momentum-gradient terms of the thesis.

Conventions:

* ``mode="planar"``: the base rides a ``PlanarJoint`` (x, y, theta about world z; velocities
  (x', y', theta')); every arm joint must be revolute about z. J* has rows (x_E', y_E',
  theta_E'), m/s and rad/s, and momentum is (P_x, P_y, h_z), or a float h_z (the thesis's
  h_CM) with zero linear momentum.
* ``mode="spatial"``: the base rides a ``QuaternionFloatingJoint`` added explicitly (not the
  one Finalize would add on its own, so the joint, its name and its velocity order are fixed
  here): a quaternion has no attitude singularity, and its velocities are the base's angular
  velocity then the velocity of its origin, both in the world frame, so M_bb is the base's
  physical spatial inertia (an RPY joint's rates would make it depend on the attitude chart).
  J* has rows [w_E; v_E] (angular then linear, Drake's spatial-velocity order), momentum is
  [h; P], kg m^2/s then kg m/s.
* J* is in the world frame by default (the thesis's J = R0(theta0) J* of Eq. (4-13));
  ``expressed_in="base"`` gives it in the base frame (the thesis's J* of Eq. (2-37)).
  Momentum is about the system CM, in the world frame.
* H*, b* and the singularity measure depend only on q; J* also on the base attitude. The
  base position never matters. ``centered_positions`` and ``end_effector_pose`` put the
  system CM at the world origin, as ``FreeFloatingPlant.set_initial_state`` does.
* ``set_inertia_factors`` scales link inertias in the model's own context; a simulated plant
  takes the same factors in its context (``apply_inertia_factors``) and the model stays nominal.

Refused (``ModelError``, one line naming the element): a missing file or text that does not
parse, a link with a non-positive mass or a non-positive-definite inertia, a closed kinematic
loop (possible in SDFormat, not in URDF: a joint whose two links are already connected), a
base that is not the root of the tree, a second tree, a joint attaching a link to the world, a
massless link on a moving joint, an unknown base or end-effector link, a joint other than
revolute, continuous, prismatic or fixed, and, in planar mode, a prismatic joint or a revolute
joint whose axis is not the world z.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    JacobianWrtVariable,
    PlanarJoint,
    QuaternionFloatingJoint,
)

from ffsms_drake.model.arm_model import ArmModel, ModelError
from ffsms_drake.model.arm_model import check_vector as _vector
from ffsms_drake.model.free_floating_dynamics import FreeFloatingDynamics
from ffsms_drake.model.free_floating_inertias import UncertainInertias
from ffsms_drake.model.inertia_factors import apply_inertia_factors
from ffsms_drake.model.model_file import _FILE_TYPES, parse_into, read_model_text
from ffsms_drake.model.model_tree import (
    _arm_joints,
    _check_masses,
    _check_tree,
    _end_effector_spec,
    _find_base,
    _leaf_link,
)

_MODES = ("planar", "spatial")
_PLANAR_ROWS = [3, 4, 2]  # (x', y', theta') out of Drake's [w; v]

# Names of the joint and frame the model adds to a plant (a plant built around it looks them up).
BASE_JOINT = "free_floating_base"
END_EFFECTOR_FRAME = "free_floating_end_effector"


class FreeFloatingModel(FreeFloatingDynamics, UncertainInertias, ArmModel):
    """H*, J*, J*' q', b*, the base velocity, the end-effector pose and a singularity measure
    of a free-floating tree: the MultibodyPlant back-end of ``arm_model.ArmModel``. The hot path
    of the torque laws (``arm_dynamics``, ``reduced_dynamics``, ``frame_states``, ``task_terms``) is
    in ``model.free_floating_dynamics``, the uncertain inertias (``body_names``,
    ``set_inertia_factors``, ``set_inertial_parameters``, ``autodiff_plant``) in
    ``model.free_floating_inertias``.

    Args:
        plant: a continuous (time_step 0), not yet finalized MultibodyPlant holding the tree;
            the model takes it over (turns gravity off, adds the base joint, finalizes).
        base: the base link's name; default the root of the tree (the first link with no
            inboard joint).
        end_effector: (link name, [x, y, z]): the end-effector point in that link's frame, m;
            default (None, or a link name of None): the tree's one tip link, at its origin (a
            branching tree must name it).
        mode: "planar" or "spatial" (see the module docstring).

    Raises:
        ModelError: the model is refused (see the module docstring).

    Arm joints are the 1-dof joints in the plant's joint order (``joint_names``); q is in rad
    (m for prismatic joints), q' in rad/s (m/s).
    """

    def __init__(self, plant: MultibodyPlant, *, base: str | None = None,
                 end_effector=None, mode: str = "spatial"):
        if mode not in _MODES:
            raise ModelError(f"mode must be one of {_MODES}, got {mode!r}")
        if not isinstance(plant, MultibodyPlant) or plant.is_finalized():
            raise ModelError("plant must be a MultibodyPlant that is not finalized yet")
        if plant.time_step() != 0.0:
            raise ModelError(f"plant must be continuous (time_step 0), got {plant.time_step()}")
        self._mode, self._plant = mode, plant
        self._scene_graph = None  # from_file / from_string: the SceneGraph of the plant's geometry, kept alive
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        bodies = [plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies())]
        if not bodies:
            raise ModelError("the model has no links")
        joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
        _check_tree(plant, joints)
        base_body = _find_base(plant, bodies, joints, base)
        if end_effector is None or (not isinstance(end_effector, str) and end_effector
                                    and end_effector[0] in (None, "")):
            offset = [0.0, 0.0, 0.0] if end_effector is None else end_effector[1]
            end_effector = (_leaf_link(joints, base_body), offset)
        ee_link, ee_offset = _end_effector_spec(end_effector)
        if not plant.HasBodyNamed(ee_link):
            raise ModelError(f"end-effector link '{ee_link}' does not exist (links: "
                             f"{', '.join(b.name() for b in bodies)})")
        arm = _arm_joints(joints, mode)
        if mode == "planar":
            self._base_joint = plant.AddJoint(PlanarJoint(BASE_JOINT, plant.world_frame(),
                                                          base_body.body_frame()))
        else:
            self._base_joint = plant.AddJoint(QuaternionFloatingJoint(
                BASE_JOINT, plant.world_frame(), base_body.body_frame()))
        self._ee_frame = plant.AddFrame(FixedOffsetFrame(
            END_EFFECTOR_FRAME, plant.GetBodyByName(ee_link).body_frame(),
            RigidTransform(ee_offset)))
        plant.Finalize()
        self._base_body, self._arm, self._end_effector = base_body, arm, (ee_link, tuple(ee_offset.tolist()))
        bj = self._base_joint
        self._bq = np.arange(bj.position_start(), bj.position_start() + bj.num_positions())
        self._bv = np.arange(bj.velocity_start(), bj.velocity_start() + bj.num_velocities())
        self._aq = np.array([j.position_start() for j in arm], dtype=int)
        self._av = np.array([j.velocity_start() for j in arm], dtype=int)
        self._context = plant.CreateDefaultContext()
        self._x_default = plant.GetDefaultPositions().copy()
        # the hot path indexes with slices where the coordinates are contiguous (fancy indexing
        # costs 2.5 us per mass matrix); the values are the same
        self._bqs, self._bvs, self._aqs, self._avs = (_as_slice(i) for i in (self._bq, self._bv, self._aq, self._av))
        self._block_index = tuple(
            (r, c) if isinstance(r, slice) and isinstance(c, slice) else np.ix_(ri, ci)
            for (r, ri), (c, ci) in (((self._bvs, self._bv), (self._bvs, self._bv)),
                                     ((self._bvs, self._bv), (self._avs, self._av)),
                                     ((self._avs, self._av), (self._avs, self._av))))
        self._ad = None  # the AutoDiffXd plant and context, built on first use
        self._factors = {}  # set_inertia_factors' last factors (None: inertias set otherwise)
        self._last_dynamics = (None, None)  # arm_dynamics' last (key, (H*, b*)); cleared with the inertias
        self._x_at_origin = self._x_default.copy()  # with the base at the origin, unrotated
        self._x_at_origin[self._bq] = [0.0, 0.0, 0.0] if self._mode == "planar" else [1.0, 0, 0, 0, 0, 0, 0]
        _check_masses(plant, arm, self._mode, self._context)
        if mode == "planar":
            # theta_E = theta + sum s_i q_i + c: every axis is +-z in the world (s_i its sign,
            # checked above), c the end-effector frame's angle at theta = 0, q = 0 (a fixed
            # joint may turn it)
            ctx = self._set(np.zeros(self.n), None)
            self._axis_signs = np.array([
                np.sign((j.frame_on_parent().CalcPoseInWorld(ctx).rotation().matrix()
                         @ j.revolute_axis())[2]) for j in arm])
            R = self._ee_frame.CalcPoseInWorld(ctx).rotation().matrix()
            self._theta_offset = float(np.arctan2(R[1, 0], R[0, 0]))

    # ---- constructors --------------------------------------------------------------------
    @classmethod
    def from_file(cls, path, *, base=None, end_effector=None, mode="spatial",
                  package_folder=None) -> "FreeFloatingModel":
        """Parse a .urdf or .sdf file (``package://`` from the packages that enclose it, or from
        ``package_folder``)."""
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"model file not found: {path}")
        file_type = path.suffix.lower().lstrip(".")
        if file_type not in _FILE_TYPES:
            raise ModelError(f"{path}: unknown model format '{path.suffix}' (use .urdf or .sdf)")
        plant = MultibodyPlant(time_step=0.0)
        # its geometry parsed (a SceneGraph kept alive with the model) as the simulated plant's is
        scene_graph = parse_into(plant, read_model_text(path), file_type, str(path), path, package_folder)
        model = cls(plant, base=base, end_effector=end_effector, mode=mode)
        model._scene_graph = scene_graph
        return model

    @classmethod
    def from_string(cls, text: str, file_type: str = "urdf", *, base=None, end_effector=None,
                    mode="spatial", package_folder=None) -> "FreeFloatingModel":
        """Parse URDF (``file_type="urdf"``) or SDFormat (``"sdf"``) text."""
        plant = MultibodyPlant(time_step=0.0)
        scene_graph = parse_into(plant, text, file_type, f"<{file_type} string>", None, package_folder)
        model = cls(plant, base=base, end_effector=end_effector, mode=mode)
        model._scene_graph = scene_graph
        return model

    # ---- properties ----------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of arm joints."""
        return len(self._arm)

    @property
    def mode(self) -> str:
        """"planar" or "spatial"."""
        return self._mode

    @property
    def joint_names(self) -> tuple:
        """Arm joint names, in the order of q."""
        return tuple(j.name() for j in self._arm)

    @property
    def base_body(self) -> str:
        """The base link's name."""
        return self._base_body.name()

    @property
    def end_effector(self) -> tuple:
        """(link name, (x, y, z) m in that link's frame)."""
        return self._end_effector

    @property
    def plant(self) -> MultibodyPlant:
        """The finalized plant (read it; changing it invalidates the model)."""
        return self._plant

    # ---- state ---------------------------------------------------------------------------
    def _positions(self, q, base_pose) -> np.ndarray:
        """The plant's position vector for arm angles q and a base pose.

        base_pose: planar (x, y, theta) or theta alone (at x = y = 0); spatial a RigidTransform,
        or a RotationMatrix (at the origin). Default the identity at the origin.
        """
        q = _vector(q, self.n, "q")
        if base_pose is None:
            x = self._x_at_origin.copy()
            x[self._aqs] = q
            return x
        x = self._x_default.copy()
        x[self._aq] = q
        if self._mode == "planar":
            if np.ndim(base_pose) == 0:
                base_pose = (0.0, 0.0, base_pose)
            x[self._bq] = _vector(base_pose, 3, "base_pose (x m, y m, theta rad)")
        else:
            if isinstance(base_pose, RotationMatrix):
                base_pose = RigidTransform(base_pose, np.zeros(3))
            if not isinstance(base_pose, RigidTransform):
                raise ModelError("base_pose must be a RigidTransform or RotationMatrix in spatial mode")
            x[self._bq] = [*base_pose.rotation().ToQuaternion().wxyz(), *base_pose.translation()]
        return x

    def _set(self, q, base_pose, qdot=None, v_b=None, context=None):
        """Load the state into ``context`` (default the model's own) and return it."""
        ctx = self._context if context is None else context
        self._plant.SetPositions(ctx, self._positions(q, base_pose))
        v = np.zeros(self._plant.num_velocities())
        if qdot is not None:
            v[self._av] = qdot
            v[self._bv] = v_b
        self._plant.SetVelocities(ctx, v)
        return ctx

    def centered_positions(self, q, base_attitude=None, context=None) -> np.ndarray:
        """The plant's position vector at q and a base attitude with the system CM at the world
        origin (in planar mode: in the plane), the thesis's inertial origin (Eq. (2-8)).

        base_attitude: as ``base_pose`` of the other methods; its translation is ignored.
        ``context``: a context of :attr:`plant` whose inertias place the CM (e.g. a simulated
        plant's, perturbed); it is left at these positions and zero velocity. Default the
        model's own.
        """
        x = self._positions(q, base_attitude)
        if self._mode == "planar":
            x[self._bq[:2]] = 0.0
        else:
            x[self._bq[4:]] = 0.0
        ctx = self._context if context is None else context
        self._plant.SetPositions(ctx, x)
        self._plant.SetVelocities(ctx, np.zeros(self._plant.num_velocities()))
        # the whole tree moves with the base's translation, so shifting the base by -p_CM moves
        # the CM to the origin exactly
        p_cm = self._plant.CalcCenterOfMassPositionInWorld(ctx)
        if self._mode == "planar":
            x[self._bq[:2]] -= p_cm[:2]
        else:
            x[self._bq[4:]] -= p_cm
        self._plant.SetPositions(ctx, x)
        return x

    def end_effector_pose(self, q, base_attitude=None):
        """The end-effector pose with the system CM at the world origin.

        Planar: np.array([x_E, y_E, theta_E]), m and rad, theta_E = theta + sum s_i q_i + c
        (s_i = +-1 the joint axis's sign along z, c the end-effector frame's angle at zero),
        so it keeps the winding of theta and q; base_attitude a theta, rad. Spatial: a
        RigidTransform; base_attitude a RotationMatrix. Default attitude: the identity.
        """
        x = self.centered_positions(q, base_attitude)
        X = self._ee_frame.CalcPoseInWorld(self._context)
        if self._mode == "spatial":
            return X
        p = X.translation()
        return np.array([p[0], p[1], self.theta_E(x[self._bq[2]], x[self._aq])])

    def theta_E(self, theta, q):
        """Planar end-effector angle theta + sum s_i q_i + c, rad, winding kept (see
        :meth:`end_effector_pose`); q may be an array of any trailing shape (n, ...)."""
        if self._mode != "planar":
            raise ModelError("theta_E is defined in planar mode only")
        return theta + self._axis_signs @ np.asarray(q) + self._theta_offset

    def _blocks(self, M):
        """(M_bb, M_bq, M_qq) of a mass matrix (or its derivative)."""
        bb, bq, qq = self._block_index
        # contiguous copies, as fancy indexing makes: BLAS sums a strided view's products in
        # another order (results differ at rounding level)
        return M[bb].copy(), M[bq].copy(), M[qq].copy()

    def _frame(self, expressed_in, plant=None):
        plant = plant or self._plant
        if expressed_in == "world":
            return plant.world_frame()
        if expressed_in == "base":
            return plant.get_body(self._base_body.index()).body_frame()
        raise ModelError(f"expressed_in must be 'world' or 'base', got {expressed_in!r}")

    def _rows(self, J):
        return J[_PLANAR_ROWS] if self._mode == "planar" else J

    # ---- the reduced model ---------------------------------------------------------------
    def H_star(self, q, base_pose=None) -> np.ndarray:
        """H*(q) = M_qq - M_qb M_bb^-1 M_bq, n x n, kg m^2 (Eq. (2-57))."""
        ctx = self._set(q, base_pose)
        Mbb, Mbq, Mqq = self._blocks(self._plant.CalcMassMatrix(ctx))
        return Mqq - Mbq.T @ np.linalg.solve(Mbb, Mbq)

    def J_star(self, q, base_pose=None, expressed_in: str = "world") -> np.ndarray:
        """J*(q) = J_q - J_b M_bb^-1 M_bq: the end-effector twist at zero momentum is J* q'.

        3 x n (x', y' m/s, theta' rad/s) in planar mode, 6 x n ([w; v]) in spatial mode; in the
        world frame (the thesis's J of Eq. (4-13)) or the base frame (its J*, Eq. (2-37)).
        """
        ctx = self._set(q, base_pose)
        Mbb, Mbq, _ = self._blocks(self._plant.CalcMassMatrix(ctx))
        J = self._jacobian(self._plant, ctx, expressed_in)
        return self._rows(J[:, self._av] - J[:, self._bv] @ np.linalg.solve(Mbb, Mbq))

    def _jacobian(self, plant, ctx, expressed_in):
        frame = plant.get_frame(self._ee_frame.index())
        return plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                                 plant.world_frame(), self._frame(expressed_in, plant))

    def base_velocity(self, q, qdot, momentum=None, base_pose=None, context=None) -> np.ndarray:
        """v_b = M_bb^-1 (p_b - M_bq q'): the base velocity that carries the given momentum.

        Planar: (x', y' m/s, theta' rad/s), theta' the thesis's (h_CM - 0Dq q') / 0D of
        Eq. (2-28); spatial: [w; v] of the base frame in the world, rad/s and m/s. p_b is
        the base's generalized momentum, N_b^T [h_O; P] with N_b the base twist's Jacobian
        in v_b and h_O = h_CM + (p_CM - p_O) x P the angular momentum about the base origin O.
        ``context``: a context of :attr:`plant` whose inertias to use (e.g. a simulated plant's,
        perturbed); it is left at (q, base_pose) and zero velocity. Default the model's own.
        """
        qdot = _vector(qdot, self.n, "qdot")
        ctx = self._set(q, base_pose, context=context)
        Mbb, Mbq, _ = self._blocks(self._plant.CalcMassMatrix(ctx))
        return np.linalg.solve(Mbb, self._base_momentum(ctx, momentum) - Mbq @ qdot)

    def _base_momentum(self, ctx, momentum) -> np.ndarray:
        """p_b of a total momentum [h; P] about the system CM (world frame)."""
        L = self._momentum(momentum)
        if not np.any(L):
            return np.zeros(len(self._bv))
        plant, base_frame = self._plant, self._base_body.body_frame()
        p_O = base_frame.CalcPoseInWorld(ctx).translation()
        p_cm = plant.CalcCenterOfMassPositionInWorld(ctx)
        h_O = L[:3] + np.cross(p_cm - p_O, L[3:])
        N = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, base_frame, np.zeros(3),
                                              plant.world_frame(), plant.world_frame())[:, self._bv]
        return N.T @ np.concatenate([h_O, L[3:]])

    def _momentum(self, momentum) -> np.ndarray:
        """[h; P] (6) from the mode's form of the momentum (see the module docstring)."""
        if momentum is None:
            return np.zeros(6)
        if self._mode == "planar":
            if np.ndim(momentum) == 0:
                momentum = (0.0, 0.0, momentum)
            px, py, hz = _vector(momentum, 3, "momentum (P_x, P_y kg m/s, h_z kg m^2/s)")
            return np.array([0.0, 0.0, hz, px, py, 0.0])
        return _vector(momentum, 6, "momentum [h kg m^2/s; P kg m/s]")

    def reduced_bias(self, q, qdot, momentum=None, base_pose=None) -> np.ndarray:
        """b* = (C v)_q - M_qb M_bb^-1 (C v)_b at v = [v_b; q'], N m (N for prismatic joints).

        The arm's H* q'' + b* = tau; for the thesis's system b* = C* q' + g_h of Eq. (2-56).
        """
        qdot = _vector(qdot, self.n, "qdot")
        v_b = self.base_velocity(q, qdot, momentum, base_pose)
        ctx = self._set(q, base_pose, qdot, v_b)
        Mbb, Mbq, _ = self._blocks(self._plant.CalcMassMatrix(ctx))
        Cv = self._plant.CalcBiasTerm(ctx)
        return Cv[self._av] - Mbq.T @ np.linalg.solve(Mbb, Cv[self._bv])

    def J_star_dot(self, q, qdot, momentum=None, base_pose=None, expressed_in="world") -> np.ndarray:
        """dJ*/dt along (q', v_b), shape of J*, per second (forward-mode AutoDiffXd, exact).

        The base moves at ``base_velocity(q, qdot, momentum)``, which turns a world-frame J*
        with it (the thesis's R0' J* + R0 J*'); a base-frame J* depends on q alone.
        """
        qdot = _vector(qdot, self.n, "qdot")
        v_b = self.base_velocity(q, qdot, momentum, base_pose)
        ctx = self._set(q, base_pose, qdot, v_b)
        plant_ad, ctx_ad = self._autodiff()
        x = self._plant.GetPositions(ctx)
        xdot = self._plant.MapVelocityToQDot(ctx, self._plant.GetVelocities(ctx))
        plant_ad.SetPositions(ctx_ad, InitializeAutoDiff(x, xdot.reshape(-1, 1)))
        M, dM = _value_and_rate(plant_ad.CalcMassMatrix(ctx_ad))
        J, dJ = _value_and_rate(self._jacobian(plant_ad, ctx_ad, expressed_in))
        Mbb, Mbq, _ = self._blocks(M)
        dMbb, dMbq, _ = self._blocks(dM)
        X = np.linalg.solve(Mbb, Mbq)
        dX = np.linalg.solve(Mbb, dMbq - dMbb @ X)
        b, a = self._bv, self._av
        return self._rows(dJ[:, a] - dJ[:, b] @ X - J[:, b] @ dX)

    def singularity_measure(self, q) -> float:
        """Product of the singular values of J*: |det J*| if square (m^2 for the thesis's arm,
        Eq. (2-38)), else sqrt(det(J* J*^T)) (n >= rows) or sqrt(det(J*^T J*)) (n < rows)."""
        return float(np.prod(np.linalg.svd(self.J_star(q), compute_uv=False)))


def _as_slice(index):
    """``index`` (ascending integers) as the slice it spans if it is contiguous, else itself."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def _value_and_rate(A):
    """(values, first derivatives) of an AutoDiffXd matrix with one derivative (0 if none)."""
    val = np.vectorize(lambda x: x.value(), otypes=[float])(A)
    der = np.vectorize(lambda x: x.derivatives()[0] if x.derivatives().size else 0.0,
                       otypes=[float])(A)
    return val, der


__all__ = ["BASE_JOINT", "END_EFFECTOR_FRAME", "FreeFloatingModel", "ModelError", "apply_inertia_factors",
           "parse_into"]
