"""A free-floating manipulator with flexible joints and flexible links, as one continuous
MultibodyPlant (``ffsms_drake.model.flexible_joints``, ``flexible_links``), for any robot: the
thesis's arm (its URDF, ``model.urdf``) and robots from files, planar or spatial.

It has the ports of the rigid plants (``tau``, ``measured``, ``joint_measured``), so every rigid
controller runs on it unchanged and sees what a rigid arm's sensors would: the link-side joint
encoders q (the angle of each link on its joint, after the spring) and the end-effector's real
pose, at the tip of a bent link; ``flexible_measured`` adds the motor angles.
"""

from __future__ import annotations

import operator

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PlanarJoint, QuaternionFloatingJoint
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from ffsms_drake.model.flexible_joints import add_flexible_joints
from ffsms_drake.model.flexible_links import add_link_springs, segment_links
from ffsms_drake.model.free_floating import (
    BASE_JOINT,
    END_EFFECTOR_FRAME,
    FreeFloatingModel,
    ModelError,
)
from ffsms_drake.model.inertia_factors import apply_inertia_factors
from ffsms_drake.model.model_file import parse_into
from ffsms_drake.model.signals import MeasuredLayout


def _wxyz(R: RotationMatrix) -> list:
    wxyz = R.ToQuaternion().wxyz()
    return (-wxyz if wxyz[0] < 0.0 else wxyz).tolist()


class FlexiblePlant(Diagram):
    """A flexible free-floating manipulator (URDF text), gravity off.

    .. pydrake_system::

        name: FlexiblePlant
        input_ports:
        - tau
        output_ports:
        - measured
        - joint_measured
        - flexible_measured
        - multibody_state
        - query_object

    ``tau`` (n, N m): the arm's joint torques, applied to the motor rotors (to the links' own joints
    where a joint is rigid). ``measured``: the rigid layout of ``MeasuredLayout(n, mode)`` (planar
    2n + 8, spatial 2n + 26; the thesis arm's 14 signals), q and q' the link angles and rates, the
    end-effector at the tip of the last piece of a flexible link; planar theta_E is the tip frame's
    angle, its winding kept next to theta0 + the sum of q. ``joint_measured`` (2n): [q, q'].
    ``flexible_measured``: ``measured`` followed by the motor angles theta (link side, rad) and
    rates, then the flexible links' passive joint angles phi (rad; on a real arm a strain gauge on
    each piece, its bending moment over k) and rates (``MeasuredLayout(n, mode, motors=True,
    segments=p)``). State: the MultibodyPlant's (base, arm,
    rotor and passive segment coordinates).

    Args:
        text: the robot's URDF text.
        mode, base, end_effector: as ``FreeFloatingModel``.
        joints: a ``JointFlexibility`` or None (rigid joints).
        links: a ``LinkFlexibility`` or None (rigid links).
        h_cm: the momentum ``set_initial_state`` sets when given none (the thesis arm's h_CM).

    Attributes: ``model`` (the rigid FreeFloatingModel of the same file: its names, its start),
    ``plant``, ``n``, ``mode``, ``layout``, ``flexible_layout``, ``rotor_joints``, ``passive_joints``.
    """

    def __init__(self, text: str, *, mode: str = "spatial", base=None, end_effector=None, joints=None,
                 links=None, h_cm: float = 0.0):
        super().__init__()
        self.model = FreeFloatingModel.from_string(text, "urdf", base=base, end_effector=end_effector, mode=mode)
        self.n, self.mode, self.h_cm = self.model.n, mode, h_cm
        springs = {}
        if links is not None:
            text, springs = segment_links(text, links)
        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", MultibodyPlant(time_step=0.0))
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        parse_into(plant, text, "urdf", "<flexible robot>")
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
        arm = [plant.GetJointByName(name) for name in self.model.joint_names]
        self.passive_joints = add_link_springs(plant, springs)
        driven = add_flexible_joints(plant, arm, joints) if joints is not None else list(arm)
        self.rotor_joints = [d for d, j in zip(driven, arm) if d is not j]
        root = plant.GetBodyByName(self.model.base_body).body_frame()
        self._base = plant.AddJoint(PlanarJoint(BASE_JOINT, plant.world_frame(), root) if mode == "planar"
                                    else QuaternionFloatingJoint(BASE_JOINT, plant.world_frame(), root))
        ee_link, ee_offset = self.model.end_effector
        self._ee = plant.AddFrame(FixedOffsetFrame(END_EFFECTOR_FRAME, plant.GetBodyByName(ee_link).body_frame(),
                                                   RigidTransform(list(ee_offset))))
        plant.Finalize()
        self.plant, self.scene_graph, self._arm, self._driven = plant, scene_graph, arm, driven
        builder.Connect(plant.get_geometry_pose_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
        builder.Connect(scene_graph.get_query_output_port(), plant.get_geometry_query_input_port())
        n, nq, nv = self.n, plant.num_positions(), plant.num_velocities()
        B = np.zeros((nv, n))
        for i, j in enumerate(driven):
            B[j.velocity_start(), i] = 1.0
        self._B_tau = B
        tau = builder.AddNamedSystem("tau_to_generalized_force", MatrixGain(B))
        builder.Connect(tau.get_output_port(), plant.get_applied_generalized_force_input_port())
        self.layout = MeasuredLayout(n, mode)
        self.flexible_layout = MeasuredLayout(n, mode, motors=True, segments=len(self.passive_joints))
        motors = driven  # a rigid joint's motor angle is its link's
        picks = [j.position_start() for j in arm] + [nq + j.velocity_start() for j in arm]
        if mode == "planar":
            picks += [self._base.position_start() + 2, nq + self._base.velocity_start() + 2]
        self._pick = operator.itemgetter(*picks)
        self._motor_pick = operator.itemgetter(*([j.position_start() for j in motors]
                                                 + [nq + j.velocity_start() for j in motors]
                                                 + [j.position_start() for j in self.passive_joints]
                                                 + [nq + j.velocity_start() for j in self.passive_joints]))
        depends = {plant.all_state_ticket(), plant.all_parameters_ticket()}
        measured = plant.DeclareVectorOutputPort("flexible_rigid_measured", BasicVector(self.layout.size),
                                                 self._calc_measured, prerequisites_of_calc=depends)
        full = plant.DeclareVectorOutputPort("flexible_measured", BasicVector(self.flexible_layout.size),
                                             self._calc_flexible, prerequisites_of_calc=depends)
        P = np.zeros((2 * n, plant.num_multibody_states()))
        for i, j in enumerate(arm):
            P[i, j.position_start()] = P[n + i, nq + j.velocity_start()] = 1.0
        encoders = builder.AddNamedSystem("joint_measurement", MatrixGain(P))
        builder.Connect(plant.get_state_output_port(), encoders.get_input_port())
        builder.ExportInput(tau.get_input_port(), "tau")
        builder.ExportOutput(measured, "measured")
        builder.ExportOutput(encoders.get_output_port(), "joint_measured")
        builder.ExportOutput(full, "flexible_measured")
        builder.ExportOutput(plant.get_state_output_port(), "multibody_state")
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
        builder.BuildInto(self)

    # ---- measurements ----------------------------------------------------------------------
    def _rigid(self, context) -> np.ndarray:
        picked = np.array(self._pick(self.plant.GetPositionsAndVelocities(context).tolist()))
        X_WE = self._ee.CalcPoseInWorld(context)
        V_WE = self._ee.CalcSpatialVelocityInWorld(context).get_coeffs()
        if self.mode == "planar":
            n = self.n
            nominal = self.model.theta_E(picked[2 * n], picked[:n])  # the rigid arm's angle, winding kept
            R = X_WE.rotation().matrix()
            bent = np.arctan2(R[1, 0], R[0, 0]) - nominal
            theta_E = nominal + (bent + np.pi) % (2.0 * np.pi) - np.pi
            p = X_WE.translation()
            return np.concatenate([picked, [p[0], p[1], theta_E], [V_WE[3], V_WE[4], V_WE[2]]])
        base = self.plant.GetBodyByName(self.model.base_body).body_frame()
        X_W0, V_W0 = base.CalcPoseInWorld(context), base.CalcSpatialVelocityInWorld(context).get_coeffs()
        return np.concatenate([picked, X_W0.translation(), _wxyz(X_W0.rotation()), V_W0,
                               X_WE.translation(), _wxyz(X_WE.rotation()), V_WE])

    def _calc_measured(self, context, output):
        output.SetFromVector(self._rigid(context))

    def _calc_flexible(self, context, output):
        motors = self._motor_pick(self.plant.GetPositionsAndVelocities(context).tolist())
        output.SetFromVector(np.concatenate([self._rigid(context), motors]))

    # ---- context ---------------------------------------------------------------------------
    def plant_context(self, context):
        """The MultibodyPlant's sub-context of this diagram's ``context``."""
        return self.GetSubsystemContext(self.plant, context)

    def set_inertia_factors(self, context, factors=None):
        """Scale link inertias in ``context`` (``apply_inertia_factors``; a flexible link's root piece)."""
        apply_inertia_factors(self.plant, self.plant_context(context), factors)

    def set_initial_state(self, context, q, qdot=None, base_pose=None, momentum=None):
        """Links at (q, q'), each motor at its link's angle and rate (springs at rest), every link
        straight, the base at attitude ``base_pose`` (planar: theta0 rad; spatial: a RotationMatrix
        or RigidTransform), the system CM at the world origin and total momentum ``momentum``
        about it (planar a float h_z or (P_x, P_y, h_z); spatial [h; P]; None: ``h_cm``), the
        base's velocity solved from the plant's own momentum map (rotors and pieces included)."""
        plant, pc, n = self.plant, self.plant_context(context), self.n
        q = np.asarray(q, float).reshape(-1)
        qdot = np.zeros(n) if qdot is None else np.asarray(qdot, float).reshape(-1)
        if q.shape != (n,) or qdot.shape != (n,):
            raise ModelError(f"q and qdot must have {n} entries, got {q.shape} and {qdot.shape}")
        x = plant.GetDefaultPositions()
        v = np.zeros(plant.num_velocities())
        for joints in (self._arm, self._driven):
            for j, qi, ui in zip(joints, q, qdot):
                x[j.position_start()], v[j.velocity_start()] = qi, ui
        plant.SetPositions(pc, x)
        b = self._base
        if self.mode == "planar":
            theta = 0.0 if base_pose is None else float(np.atleast_1d(base_pose)[-1])
            b.set_translation(pc, [0.0, 0.0])
            b.set_rotation(pc, theta)
            b.set_translation(pc, -plant.CalcCenterOfMassPositionInWorld(pc)[:2])
            h = self.h_cm if momentum is None else momentum
            target = np.array([0.0, 0.0, float(h)]) if np.ndim(h) == 0 else np.asarray(h, float)
            rows = [3, 4, 2]  # (P_x, P_y, h_z) of the spatial momentum [h; P]
        else:
            R = RotationMatrix() if base_pose is None else (
                base_pose.rotation() if isinstance(base_pose, RigidTransform) else base_pose)
            b.SetOrientation(pc, R)
            b.SetTranslation(pc, [0.0, 0.0, 0.0])
            b.SetTranslation(pc, -plant.CalcCenterOfMassPositionInWorld(pc))
            target = np.zeros(6) if momentum is None else np.asarray(momentum, float)
            rows = list(range(6))
        # the momentum about the CM (the origin) is linear in v: its map, one column per velocity
        A = np.zeros((6, v.size))
        for i in range(v.size):
            e = np.zeros(v.size)
            e[i] = 1.0
            plant.SetVelocities(pc, e)
            A[:, i] = plant.CalcSpatialMomentumInWorldAboutPoint(pc, np.zeros(3)).get_coeffs()
        ib = np.arange(b.velocity_start(), b.velocity_start() + b.num_velocities())
        A = A[rows]
        v[ib] = np.linalg.solve(A[:, ib], target - A @ v)
        plant.SetVelocities(pc, v)

    def state_from_measured(self, context, y, linear_momentum=None) -> None:
        """Set the plant's state in ``context`` from its ``flexible_measured`` signals ``y``: the
        links, motors and pieces as measured, the base's attitude and angular rate as measured, its
        translation left at the origin (no gravity: neither the dynamics nor the Jacobians depend on
        it) and its linear velocity solved from the linear momentum (default zero), rotors and
        pieces included. What a controller with a model of the flexible robot knows of it."""
        plant, pc, L = self.plant, self.plant_context(context), self.flexible_layout
        y = np.asarray(y, float)
        x = plant.GetPositions(pc).copy()
        v = np.zeros(plant.num_velocities())
        for joints, pos, vel in ((self._arm, L.q, L.qdot), (self._driven, L.theta_m, L.theta_mdot)):
            for j, qi, ui in zip(joints, y[pos], y[vel]):
                x[j.position_start()], v[j.velocity_start()] = qi, ui
        if self.passive_joints:
            for j, qi, ui in zip(self.passive_joints, y[L.phi], y[L.phidot]):
                x[j.position_start()], v[j.velocity_start()] = qi, ui
        b, i0 = self._base, self._base.position_start()
        if self.mode == "planar":  # PlanarJoint: (x, y, theta), velocities (x', y', theta')
            x[i0:i0 + 3] = [0.0, 0.0, y[L.theta0]]
            v[b.velocity_start() + 2] = y[L.theta0dot]
            linear = b.velocity_start() + np.arange(2)
        else:  # quaternion (w, x, y, z) then translation; velocities (w_WB, v_WB) in the world
            x[i0:i0 + 7] = np.concatenate([y[L.base_quaternion], np.zeros(3)])
            v[b.velocity_start():b.velocity_start() + 3] = y[L.base_twist][:3]
            linear = b.velocity_start() + 3 + np.arange(3)
        plant.SetPositions(pc, x)
        rows = [3, 4] if self.mode == "planar" else [3, 4, 5]
        P = np.zeros(len(rows)) if linear_momentum is None else np.asarray(linear_momentum, float)
        plant.SetVelocities(pc, v)
        P_now = plant.CalcSpatialMomentumInWorldAboutPoint(pc, np.zeros(3)).get_coeffs()[rows]
        # the linear momentum is the total mass times the CM's velocity: a base translation rate
        # moves every body alike
        v[linear] += (P - P_now) / plant.CalcTotalMass(pc)
        plant.SetVelocities(pc, v)

    @property
    def arm_joints(self) -> list:
        """The arm's n joints (the link-side angles q), in order."""
        return list(self._arm)

    def actuation_matrix(self) -> np.ndarray:
        """B (nv x n): the generalized force of the joint torques ``tau`` (on the rotors, or on a rigid
        joint's link)."""
        return self._B_tau.copy()

    def deflection_rate_rows(self) -> np.ndarray:
        """D (k x nv): the springs' deflection rates theta' - q' (one row per flexible joint) and the
        pieces' rates phi' (one per passive joint) of the velocities v."""
        rows = []
        for d, j in zip(self._driven, self._arm):
            if d is not j:
                r = np.zeros(self.plant.num_velocities())
                r[d.velocity_start()], r[j.velocity_start()] = 1.0, -1.0
                rows.append(r)
        for j in self.passive_joints:
            r = np.zeros(self.plant.num_velocities())
            r[j.velocity_start()] = 1.0
            rows.append(r)
        return np.array(rows).reshape(-1, self.plant.num_velocities())

    def fastest_rate(self) -> float:
        """The largest |eigenvalue| (1/s) of the arm's linearised motion (its joints, rotors and
        pieces; springs and dampers) with the base held, at the default configuration (0 when rigid):
        what a fixed-step explicit integrator must resolve (``beam_modes.fastest_rate``). A spring
        moves its rotor and its link: a light link raises the joint's frequency above sqrt(k / B)."""
        from ffsms_drake.model.beam_modes import fastest_rate

        if not (self.rotor_joints or self.passive_joints):
            return 0.0
        joints = list(self._arm) + list(self.rotor_joints) + list(self.passive_joints)
        return fastest_rate(self.plant, self.plant.CreateDefaultContext(), joints)

    def momentum(self, context) -> np.ndarray:
        """The system's spatial momentum about the world origin [h; P] (kg m^2/s, kg m/s)."""
        return self.plant.CalcSpatialMomentumInWorldAboutPoint(self.plant_context(context),
                                                               np.zeros(3)).get_coeffs()


__all__ = ["FlexiblePlant"]
