"""The FFSMS as a Drake MultibodyPlant: the independent plant (MSC Adams's role, Section 4.4)."""

from __future__ import annotations

import operator

import numpy as np
from pydrake.geometry import Box, Cylinder, SceneGraph, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PlanarJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from ffsms_drake.model.parameters import FFSMSParameters

# Visual layout (Section 5.2.2): the arm moves on a plane parallel to the base's.
ARM_PLANE_Z = 0.3  # m above the base plane
_BASE_COLOR = np.array([0.93, 0.78, 0.20, 1.0])
_LINK_COLOR = np.array([0.92, 0.92, 0.92, 1.0])
_JOINT_COLOR = np.array([0.25, 0.25, 0.30, 1.0])
_EE_COLOR = np.array([0.85, 0.20, 0.15, 1.0])


def _planar_inertia(mass: float, Izz: float) -> SpatialInertia:
    """Spatial inertia about the CM of a thin planar body (Ixx + Iyy = Izz)."""
    return SpatialInertia.MakeFromCentralInertia(
        mass, np.zeros(3), RotationalInertia(Izz / 2, Izz / 2, Izz)
    )


def add_ffsms_to_plant(plant: MultibodyPlant, params: FFSMSParameters, *, captured_object: bool = False):
    """Add the base, three links, joints, actuators and visuals to ``plant``.

    Body frames sit at each body's CM with x along the body (Figure 2-1):
    joint i is at x = -l_i in link i and at x = +r_{i-1} in body i-1; the
    end-effector frame ``E`` is at x = +r_3 in link 3. The base is attached to
    the world by a PlanarJoint (x, y, theta0); links by revolute joints about z.

    Returns:
        dict with the bodies, joints and the end-effector frame.
    """
    bodies = [plant.AddRigidBody("base", _planar_inertia(params.m[0], params.I[0]))]
    for i in range(1, 4):
        bodies.append(plant.AddRigidBody(f"link{i}", _planar_inertia(params.m[i], params.I[i])))
    base_joint = plant.AddJoint(
        PlanarJoint("base_planar", plant.world_frame(), bodies[0].body_frame())
    )
    joints = []
    for i in range(1, 4):
        parent = plant.AddFrame(FixedOffsetFrame(
            f"joint{i}_on_parent", bodies[i - 1].body_frame(), RigidTransform([params.r[i - 1], 0, 0])
        ))
        child = plant.AddFrame(FixedOffsetFrame(
            f"joint{i}_on_child", bodies[i].body_frame(), RigidTransform([-params.l[i - 1], 0, 0])
        ))
        joint = plant.AddJoint(RevoluteJoint(f"q{i}", parent, child, [0.0, 0.0, 1.0]))
        plant.AddJointActuator(f"tau{i}", joint)
        joints.append(joint)
    ee = plant.AddFrame(FixedOffsetFrame("E", bodies[3].body_frame(), RigidTransform([params.r[3], 0, 0])))
    _register_visuals(plant, params, bodies, captured_object)
    return {"bodies": bodies, "base_joint": base_joint, "joints": joints, "ee_frame": ee}


_OBJECT_COLOR = np.array([0.30, 0.55, 0.85, 0.9])


def _register_visuals(plant, params, bodies, captured_object=False):
    """Boxes for the base and links, discs at the joints, a sphere at the end-effector and,
    for a captured object merged into link 3 (Eq. (5-18) to Eq. (5-20)), a cube at its CM (which
    ``with_captured_object`` makes the end-effector point, r3 = r3')."""
    if not plant.geometry_source_is_registered():
        return
    side = 2.0 * params.r[0] / 1.25  # a square base whose joint-1 mount sits near its edge
    plant.RegisterVisualGeometry(bodies[0], RigidTransform(), Box(side, side, 0.2), "base", _BASE_COLOR)
    for i in range(1, 4):
        length = params.l[i - 1] + params.r[i]
        center = (params.r[i] - params.l[i - 1]) / 2.0
        plant.RegisterVisualGeometry(
            bodies[i], RigidTransform([center, 0, ARM_PLANE_Z]), Box(length, 0.12, 0.06),
            f"link{i}", _LINK_COLOR,
        )
        plant.RegisterVisualGeometry(
            bodies[i], RigidTransform([-params.l[i - 1], 0, ARM_PLANE_Z]), Cylinder(0.09, 0.1),
            f"joint{i}", _JOINT_COLOR,
        )
    plant.RegisterVisualGeometry(
        bodies[3], RigidTransform([params.r[3], 0, ARM_PLANE_Z]), Sphere(0.07), "end_effector", _EE_COLOR
    )
    if captured_object:
        plant.RegisterVisualGeometry(
            bodies[3], RigidTransform([params.r[3], 0, ARM_PLANE_Z]), Box(0.5, 0.5, 0.3), "captured_object",
            _OBJECT_COLOR)


class _MultibodyMeasurement:
    """The 14 measured signals (Section 4.4) and the common 8-entry state, as two output ports
    declared on the MultibodyPlant itself, from its own kinematics (no analytic formulas).

    Each calc is handed the plant's context of the diagram being evaluated and reads the
    end-effector frame's pose and spatial velocity there (``Frame.CalcPoseInWorld`` and
    ``CalcSpatialVelocityInWorld``, the products ``X_WB X_BE`` and ``V_WB`` shifted to E), so
    they come from the plant's cached kinematics of that very context: any number of contexts
    stays correct (the reason of 65f12b2, which replaced a private plant context written in a
    calc method), the kinematics are computed once per integrator stage (the plant's dynamics
    reuse them) and the port's own cache entry serves the controller and the logger alike.

    Why not a separate LeafSystem reading the plant's ``body_poses`` and
    ``body_spatial_velocities`` ports (65f12b2 to 96cf904): in pydrake each Eval of those
    abstract ports converts the whole vector into a new Python list of one wrapper object per
    body, five poses and five spatial velocities at every integrator stage, plus a
    ``RotationMatrix.multiply`` whose overload resolution first fails on the ndarray argument.
    On the Section 4.5 PID run that cost 70,700 more instructions per integrator stage than the
    private context of fd0e3a9, 1.28 times its whole run (callgrind, issue #26); here the Python
    side makes one call per frame quantity and builds no list (0.88 times fd0e3a9's run).

    ``measured`` (14, the order of ``ffsms_drake.model.signals``) and ``state`` (8: theta0,
    q1..q3, theta0', q1'..q3') depend on the plant's state and parameters only (not on its
    actuation input, which would close an algebraic loop through the controller). No state of
    its own; ``measured_port`` and ``state_port`` are the plant's new ports.

    Drake's ``Frame.CalcSpatialVelocityInWorld`` shifts the body's velocity by the frame's *default*
    offset, not its Context's. Once ``MultibodyFFSMSPlant.set_parameters`` may have moved E (r3 is a
    parameter) ``offsets_in_context`` is set, and the calc shifts link 3's velocity by the Context's
    offset with the same arithmetic (:meth:`_end_effector_motion`, bit for bit Drake's at the
    default; ~1 us more a call, so a plant whose parameters never move keeps Drake's call).
    """

    def __init__(self, plant: MultibodyPlant, handles):
        self._plant = plant
        link3, ee = handles["bodies"][3], handles["ee_frame"]
        self._X_WE, self._V_WE = ee.CalcPoseInWorld, ee.CalcSpatialVelocityInWorld
        # E's offset from the Context (a parameter: r3) once a plant's parameters may be set there:
        # Drake's Frame.CalcSpatialVelocityInWorld shifts by the frame's default offset
        self._V_WB, self._X_BE, self.offsets_in_context = link3.EvalSpatialVelocityInWorld, ee.GetPoseInParentFrame, False
        base = handles["base_joint"]
        nq = plant.num_positions()
        # q1..q3, q1'..q3', theta0, theta0' out of the multibody state
        self._pick = operator.itemgetter(
            *[j.position_start() for j in handles["joints"]],
            *[nq + j.velocity_start() for j in handles["joints"]],
            base.position_start() + 2, nq + base.velocity_start() + 2,
        )
        # declared before any context exists (a context allocates one cache entry per port)
        depends_on = {plant.all_state_ticket(), plant.all_parameters_ticket()}
        self.measured_port = plant.DeclareVectorOutputPort(
            "ffsms_measured", BasicVector(14), self._calc_measured, prerequisites_of_calc=depends_on)
        self.state_port = plant.DeclareVectorOutputPort(
            "ffsms_state", BasicVector(8), self._calc_state, prerequisites_of_calc=depends_on)

    def _calc_measured(self, context, output):
        # ``context`` is the plant's: the frame quantities below are its cached kinematics
        if self.offsets_in_context:
            p, V_WE = self._end_effector_motion(context)
        else:
            p = self._X_WE(context).translation().tolist()
            V_WE = self._V_WE(context).get_coeffs().tolist()  # [w; v]
        q1, q2, q3, u1, u2, u3, th0, th0d = self._pick(self._plant.GetPositionsAndVelocities(context).tolist())
        output.SetFromVector([q1, q2, q3, u1, u2, u3, th0, th0d,
                              p[0], p[1], th0 + q1 + q2 + q3,  # theta_E from the joint angles: keeps its winding
                              V_WE[3], V_WE[4], V_WE[2]])

    def _end_effector_motion(self, context):
        """(p_WE, V_WE [w; v]) with E's offset on link 3 read from ``context``: Drake's arithmetic
        (V_WB shifted by R_WB p_BE), so bit for bit Drake's frame velocity at the default offset.
        X_WE = X_WB X_BE with R_BE = I, so R_WE is R_WB; p_BE = (r3, 0, 0), so R_WB p_BE is r3 times
        its first column exactly (the other products are zeros)."""
        X = self._X_WE(context)
        c0, c1, c2 = X.rotation().col(0).tolist()
        r3 = self._X_BE(context).translation().item(0)
        rx, ry, rz = c0 * r3, c1 * r3, c2 * r3
        w0, w1, w2, v0, v1, v2 = self._V_WB(context).get_coeffs().tolist()
        return (X.translation().tolist(),
                (w0, w1, w2, v0 + (w1 * rz - w2 * ry), v1 + (w2 * rx - w0 * rz), v2 + (w0 * ry - w1 * rx)))

    def _calc_state(self, context, output):
        q1, q2, q3, u1, u2, u3, th0, th0d = self._pick(self._plant.GetPositionsAndVelocities(context).tolist())
        output.SetFromVector(np.array([th0, q1, q2, q3, th0d, u1, u2, u3]))


class MultibodyFFSMSPlant(Diagram):
    """The FFSMS as a continuous-time MultibodyPlant with a floating planar base.

    .. pydrake_system::

        name: MultibodyFFSMSPlant
        input_ports:
        - tau
        - spatial_forces (optional)
        output_ports:
        - measured
        - state
        - multibody_state
        - query_object
        - acceleration
        - body_poses

    Ports as :class:`AnalyticFFSMSPlant` (``tau`` 3, ``measured`` 14, ``state`` 8,
    ``acceleration`` 3: q'' from the MultibodyPlant's generalized accelerations),
    plus the MultibodyPlant's own state (12: x, y, theta0, q1..q3 and their
    rates) and the SceneGraph's query object for visualisation. Gravity is off.
    Use :meth:`set_initial_state` to place the system CM at the world origin
    with zero linear momentum and the requested angular momentum.

    Parameters (in the Context, so one diagram serves a sweep's samples, as the analytic plant's
    numeric parameters do): the Table 5-1 set lives in the MultibodyPlant's own parameters (each
    body's spatial inertia, the joint frames' offsets r_{i-1} and -l_i, the end-effector's r3) and
    h_CM in a numeric parameter (the value of the unconnected source "h_cm", read by
    :meth:`set_initial_state`); :meth:`set_parameters` sets both, ``params`` and ``h_cm`` are
    their defaults. The visual geometry keeps the sizes of ``params``.

    Args:
        params: the true plant parameters.
        h_cm: angular momentum set by :meth:`set_initial_state`, kg m^2/s.
        captured_object: draw a captured object at the end of link 3 (visual only).
    """

    def __init__(self, params: FFSMSParameters, h_cm: float = 0.0, *, captured_object: bool = False):
        super().__init__()
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self.params = params
        self.h_cm = float(h_cm)
        builder = DiagramBuilder()
        plant = builder.AddNamedSystem("plant", MultibodyPlant(time_step=0.0))
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        self.handles = add_ffsms_to_plant(plant, params, captured_object=captured_object)
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
        plant.Finalize()
        builder.Connect(plant.get_geometry_pose_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
        builder.Connect(scene_graph.get_query_output_port(), plant.get_geometry_query_input_port())
        meas = self.measurement = _MultibodyMeasurement(plant, self.handles)  # ports of the plant itself
        builder.ExportInput(plant.get_actuation_input_port(), "tau")
        builder.ExportOutput(meas.measured_port, "measured")
        builder.ExportOutput(meas.state_port, "state")
        builder.ExportOutput(plant.get_state_output_port(), "multibody_state")
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
        # q'' of the three arm joints out of v' (x, y, theta0 of the base first, whatever the order)
        pick = np.zeros((3, plant.num_velocities()))
        for i, j in enumerate(self.handles["joints"]):
            pick[i, j.velocity_start()] = 1.0
        joint_acc = builder.AddNamedSystem("joint_acceleration", MatrixGain(pick))
        builder.Connect(plant.get_generalized_acceleration_output_port(), joint_acc.get_input_port())
        builder.ExportOutput(joint_acc.get_output_port(), "acceleration")
        # the hook of external forces on the bodies (a free-flying base's thrusters, systems.thrusters);
        # left unconnected it applies none
        builder.ExportInput(plant.get_applied_spatial_force_input_port(), "spatial_forces")
        builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
        # h_CM as a numeric parameter of the Context: the value of a source nothing reads
        self._h_source = builder.AddNamedSystem("h_cm", ConstantVectorSource([self.h_cm]))
        builder.BuildInto(self)
        self.plant = plant
        self.scene_graph = scene_graph

    def plant_context(self, context):
        """The MultibodyPlant's sub-context of this diagram's ``context``."""
        return self.GetSubsystemContext(self.plant, context)

    def set_parameters(self, context, params: FFSMSParameters, h_cm: float = 0.0) -> None:
        """Put the plant's parameters and h_CM (kg m^2/s) in this system's ``context``: the same
        values, placed as ``add_ffsms_to_plant`` places them, as a plant built with ``params``."""
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        pc = self.plant_context(context)
        # from now on the measured signals read E's offset from each Context (equal bit for bit at the
        # default, so no Context's values change): a system-wide switch, not a per-run state
        self.measurement.offsets_in_context = True
        for body, m, I in zip(self.handles["bodies"], params.m, params.I):
            body.SetSpatialInertiaInBodyFrame(pc, _planar_inertia(m, I))
        for i, joint in enumerate(self.handles["joints"], start=1):
            joint.frame_on_parent().SetPoseInParentFrame(pc, RigidTransform([params.r[i - 1], 0, 0]))
            joint.frame_on_child().SetPoseInParentFrame(pc, RigidTransform([-params.l[i - 1], 0, 0]))
        self.handles["ee_frame"].SetPoseInParentFrame(pc, RigidTransform([params.r[3], 0, 0]))
        self._h_source.get_mutable_source_value(self.GetSubsystemContext(self._h_source, context)).SetFromVector(
            [float(h_cm)])

    def set_initial_state(self, context, q, qdot=(0.0, 0.0, 0.0), theta0: float = 0.0):
        """Place the system at (theta0, q, q') with its CM at the origin, zero linear
        momentum and the angular momentum h_CM of ``context`` (``h_cm``, or as
        :meth:`set_parameters` set it); uses only the plant's own model."""
        plant, pc = self.plant, self.plant_context(context)
        h_cm = self._h_source.get_source_value(self.GetSubsystemContext(self._h_source, context)).GetAtIndex(0)
        q = np.asarray(q, float)
        qdot = np.asarray(qdot, float)
        base, joints = self.handles["base_joint"], self.handles["joints"]
        base.set_translation(pc, [0.0, 0.0])
        base.set_rotation(pc, theta0)
        for j, qi in zip(joints, q):
            j.set_angle(pc, qi)
        p_cm = plant.CalcCenterOfMassPositionInWorld(pc)
        base.set_translation(pc, -p_cm[:2])
        # Generalized momentum of the planar dofs = (linear momentum, angular momentum
        # about the base origin); solve M_bb v_b = (0, 0, h) - M_bq q'.
        v = np.zeros(plant.num_velocities())
        iq = [j.velocity_start() for j in joints]
        ib = [base.velocity_start() + k for k in range(3)]
        v[iq] = qdot
        M = plant.CalcMassMatrix(pc)
        rhs = np.array([0.0, 0.0, h_cm]) - M[np.ix_(ib, iq)] @ qdot
        v[ib] = np.linalg.solve(M[np.ix_(ib, ib)], rhs)
        plant.SetVelocities(pc, v)
