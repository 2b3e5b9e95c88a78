"""A robot file's floating-base dynamics as a CasADi expression graph (math only: numpy + casadi).

The tree is read from a ``FreeFloatingModel``'s finalized plant (the same parse: its bodies,
inertias, joint frames and axes, base and end-effector frame) and written in spatial algebra
(Featherstone's Plucker vectors [angular; linear]), each body's quantities in its own frame at
its origin, where its inertia (m, h = m c, J) and its joint's motion subspace S_i ([a; p x a]
revolute about the unit axis a through p, [0; a] prismatic) are constants; the joint transforms
(E, r) (the child's rotation from its parent and its origin in the parent) carry the rest:

* the base frame at the origin O, unrotated; its velocities v_b enter by S_b (spatial: the
  identity on [w; v_B]; planar: the columns of (x', y', theta')),
* the mass matrix by the composite rigid bodies: M_ij = S_j^T I^c_i S_i, I^c_i the inertia of
  body i's subtree, the force I^c_i S_i carried inwards to each joint j of its path (zero off it),
* the bias C(q, v) v by recursive Newton-Euler at zero acceleration (no gravity in orbit):
  A_i = X_i A_parent + V_i x S_i q_i', f_i = I_i A_i + V_i x* I_i V_i, tau_i = S_i^T (f_i + its
  children's), with the base's A_b = [0; -w x v_B] (its origin's acceleration zero, v' = 0),

and the base eliminated as ``FreeFloatingModel.arm_dynamics`` does (Eq. (2-57), Eq. (2-56)):

    v_b = M_bb^-1 (p_b - M_bq q'),  H* = M_qq - M_qb M_bb^-1 M_bq,  b* = (C v)_q - M_qb M_bb^-1 (C v)_b

M_bb, the system's locked inertia at the base, is inverted through its Schur complement on the
translational block (m 1): the system's rotational inertia about its CM, 1 x 1 (planar) or 3 x 3
(spatial, a closed-form inverse), so the graph holds no general linear solve.

Because H* and b* at zero momentum do not depend on the base pose, they are built with the base at
O; the outputs rotate the same base-frame quantities by the base attitude.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from pydrake.multibody.tree import BodyIndex

from ffsms_drake.model.arm_model import ModelError
from ffsms_drake.model.casadi_functions import ArmFunctions
from ffsms_drake.model.free_floating import BASE_JOINT, END_EFFECTOR_FRAME, FreeFloatingModel


def _skew(a):
    """[a]x, the cross-product matrix of a 3-vector (SX or numpy)."""
    return ca.vertcat(ca.horzcat(0, -a[2], a[1]), ca.horzcat(a[2], 0, -a[0]), ca.horzcat(-a[1], a[0], 0))


def _cross_motion(V, U):
    """V x U, the motion cross product of spatial velocities [w; v] (6)."""
    w, v = V[:3], V[3:]
    return ca.vertcat(ca.cross(w, U[:3]), ca.cross(w, U[3:]) + ca.cross(v, U[:3]))


def _cross_force(V, F):
    """V x* F, the force cross product of a spatial velocity [w; v] and a force [n; f] (6)."""
    w, v = V[:3], V[3:]
    return ca.vertcat(ca.cross(w, F[:3]) + ca.cross(v, F[3:]), ca.cross(w, F[3:]))


class _Inertia:
    """A spatial inertia at O by its parameters: mass m (kg), first moment h = m r_CM (kg m) and
    rotational inertia J about O (3 x 3, kg m^2); the 6 x 6 [[J, [h]x], [-[h]x, m 1]] never formed
    but for the base, so a composite costs 10 sums and I V a dozen products."""

    __slots__ = ("m", "h", "J")

    def __init__(self, m, h, J):
        self.m, self.h, self.J = m, h, J

    def __add__(self, o):
        return _Inertia(self.m + o.m, self.h + o.h, self.J + o.J)

    def times(self, V):
        """I V: the momentum [J w + h x v; m v - h x w] of the spatial velocity V = [w; v]."""
        w, v = V[:3], V[3:]
        return ca.vertcat(self.J @ w + ca.cross(self.h, v), self.m * v - ca.cross(self.h, w))

    def matrix(self):
        Sh = _skew(self.h)
        return ca.vertcat(ca.horzcat(self.J, Sh), ca.horzcat(-Sh, self.m * ca.SX.eye(3)))


def _rotation_about(axis, angle):
    """Rodrigues' rotation by ``angle`` about the unit ``axis`` (numpy 3)."""
    K = ca.DM(_skew_np(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _skew_np(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _quaternion_rotation(quat):
    """R(quat) of [w, x, y, z], normalized inside (any nonzero quaternion)."""
    w, x, y, z = (quat[i] for i in range(4))
    s = 2 / (w * w + x * x + y * y + z * z)
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
        ca.horzcat(s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)),
        ca.horzcat(s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)))


class _Tree:
    """The plant's tree as constants: bodies (mass, CM and rotational inertia about the origin, in
    the body frame) and joints from the base outwards (parent, child, X_PF, X_MC, kind, axis)."""

    def __init__(self, model: FreeFloatingModel, context, factors=None):
        plant = model.plant
        base_joint = plant.GetJointByName(BASE_JOINT)
        self.base = int(base_joint.child_body().index())
        joints = [plant.get_joint(j) for j in plant.GetJointIndices() if j != base_joint.index()]
        arm_index = {name: i for i, name in enumerate(model.joint_names)}
        self.bodies = {}  # body index -> (m kg, CM in the body frame m, inertia about its origin kg m^2)
        self.joints = []  # from the base outwards: every parent before its children
        placed, pending = {self.base}, list(joints)
        while pending:
            ready = [j for j in pending if int(j.parent_body().index()) in placed]
            if not ready:  # FreeFloatingModel already refused such a tree
                raise ModelError(f"joint '{pending[0].name()}' is not connected to the base")
            for j in ready:
                self.joints.append(self._joint(j, arm_index))
                placed.add(int(j.child_body().index()))
                pending.remove(j)
        for b in placed:
            body = plant.get_body(BodyIndex(b))
            if factors is None:
                M = body.CalcSpatialInertiaInBodyFrame(context)
                self.bodies[b] = (M.get_mass(), ca.DM(M.get_com()),
                                  ca.DM(M.CalcRotationalInertia().CopyToFullMatrix3()))
            else:  # the file's inertia times a symbolic factor, the products ``apply_inertia_factors`` forms
                M = body.default_spatial_inertia()
                m = M.get_mass() * factors[body.name()] if body.name() in factors else M.get_mass()
                self.bodies[b] = (m, ca.DM(M.get_com()), m * ca.DM(M.get_unit_inertia().CopyToFullMatrix3()))
        self.mass = sum(m for m, _, _ in self.bodies.values())
        ee = plant.GetFrameByName(END_EFFECTOR_FRAME)
        X = ee.GetFixedPoseInBodyFrame()
        self.ee_body, self.ee_pose = int(ee.body().index()), (ca.DM(X.rotation().matrix()), ca.DM(X.translation()))
        self.n = model.n

    @staticmethod
    def _joint(j, arm_index):
        X_PF = j.frame_on_parent().GetFixedPoseInBodyFrame()
        X_MC = j.frame_on_child().GetFixedPoseInBodyFrame().inverse()
        kind = j.type_name()
        if kind == "weld":
            X_FM = j.X_FM()
            fixed, axis = (ca.DM(X_FM.rotation().matrix()), ca.DM(X_FM.translation())), None
        else:
            fixed = None
            axis = np.array(j.revolute_axis() if kind == "revolute" else j.translation_axis())
        return dict(parent=int(j.parent_body().index()), child=int(j.child_body().index()),
                    R_PF=ca.DM(X_PF.rotation().matrix()), p_PF=ca.DM(X_PF.translation()),
                    R_MC=ca.DM(X_MC.rotation().matrix()), p_MC=ca.DM(X_MC.translation()), kind=kind, axis=axis,
                    fixed=fixed, arm=arm_index.get(j.name()))


def _joint_transform(j, q):
    """(E, r, S) of a joint at q: E turns the parent's coordinates into the child's, r is the
    child's origin in the parent's coordinates, S the motion subspace in the child's (None if fixed)."""
    R_MC, p_MC = j["R_MC"], j["p_MC"]
    S = None
    if j["kind"] == "weld":
        R_FM, p_FM = j["fixed"]
    elif j["kind"] == "revolute":
        R_FM, p_FM = _rotation_about(j["axis"], q[j["arm"]]), ca.DM.zeros(3)
    else:
        R_FM, p_FM = ca.DM.eye(3), ca.DM(j["axis"]) * q[j["arm"]]
    R_PC = j["R_PF"] @ R_FM @ R_MC
    r = j["p_PF"] + j["R_PF"] @ (p_FM + R_FM @ p_MC)
    if j["kind"] != "weld":  # constant in the child's frame: the axis through the joint origin
        a_C = R_MC.T @ ca.DM(j["axis"])  # Drake's axis is the same in F and M
        if j["kind"] == "revolute":
            S = ca.DM(ca.vertcat(a_C, ca.cross(-R_MC.T @ p_MC, a_C)))
        else:
            S = ca.DM(ca.vertcat(ca.DM.zeros(3), a_C))
    return R_PC.T, r, S


def _to_child(E, r, V):
    """A spatial velocity from the parent's Plucker coordinates to the child's: [E w; E (v - r x w)]."""
    w = V[:3]
    return ca.vertcat(E @ w, E @ (V[3:] - ca.cross(r, w)))


def _to_parent(E, r, F):
    """A spatial force from the child's Plucker coordinates to the parent's: [E^T n + r x f'; f'], f' = E^T f."""
    f = E.T @ F[3:]
    return ca.vertcat(E.T @ F[:3] + ca.cross(r, f), f)


def _inertia_to_parent(I, E, r):
    """A spatial inertia (m, h, J) from the child's coordinates to the parent's, the parallel-axis
    shift by r: h' = E^T h + m r, J' = E^T J E - ([E^T h]x [r]x + [r]x [E^T h]x) - m [r]x^2."""
    h_rot = E.T @ I.h
    J_rot = E.T @ I.J @ E
    Sh, Sr = _skew(h_rot), _skew(r)
    J = ca.SX.zeros(3, 3)
    for i in range(3):
        for k in range(i, 3):  # symmetric: the upper triangle, mirrored
            J[i, k] = J_rot[i, k] - (ca.dot(Sh[i, :].T, Sr[:, k]) + ca.dot(Sr[i, :].T, Sh[:, k])
                                     + I.m * ca.dot(Sr[i, :].T, Sr[:, k]))
            J[k, i] = J[i, k]
    return _Inertia(I.m, h_rot + I.m * r, J)


def _base_subspace(mode):
    """S_b: the base's velocities (planar (x', y', theta'), spatial [w; v_B]) to its twist at O."""
    if mode == "planar":
        S = np.zeros((6, 3))
        S[3, 0] = S[4, 1] = S[2, 2] = 1.0
        return ca.DM(S), [0, 1], [2]
    return ca.DM.eye(6), [3, 4, 5], [0, 1, 2]


class _Graph:
    """The tree's mass-matrix blocks, CM and per-body quantities at symbolic q, each body's in its
    own frame (Featherstone's body coordinates: inertias and motion subspaces constant), the base
    frame at O, unrotated."""

    def __init__(self, tree: _Tree, mode: str, q):
        self.tree, self.mode, self.n = tree, mode, tree.n
        self.X = {j["child"]: _joint_transform(j, q) for j in tree.joints}  # (E, r, S)
        self.parent = {j["child"]: j["parent"] for j in tree.joints}
        self.arm = {j["child"]: j["arm"] for j in tree.joints}
        self.I = {b: _Inertia(m, m * c, I_Bo) for b, (m, c, I_Bo) in tree.bodies.items()}
        self.arm_child = {j["arm"]: j["child"] for j in tree.joints if j["arm"] is not None}
        self.Sb, self.t_rows, self.r_rows = _base_subspace(mode)
        Ic = dict(self.I)  # composite inertias: every child before its parent
        for j in reversed(tree.joints):
            E, r, _ = self.X[j["child"]]
            Ic[j["parent"]] = Ic[j["parent"]] + _inertia_to_parent(Ic[j["child"]], E, r)
        n = self.n
        Mqq = ca.SX.zeros(n, n)
        Mbq = ca.SX.zeros(self.Sb.shape[1], n)
        for i in range(n):  # M_ik = S_k^T I^c_i S_i, the force I^c_i S_i carried inwards
            body = self.arm_child[i]
            F = Ic[body].times(self.X[body][2])
            Mqq[i, i] = ca.dot(self.X[body][2], F)
            while body != tree.base:
                E, r, _ = self.X[body]
                F, body = _to_parent(E, r, F), self.parent[body]
                if body != tree.base and self.arm[body] is not None:
                    k = self.arm[body]
                    Mqq[i, k] = Mqq[k, i] = ca.dot(self.X[body][2], F)
            Mbq[:, i] = self.Sb.T @ F
        self.Mbb, self.Mbq, self.Mqq = self.Sb.T @ Ic[tree.base].matrix() @ self.Sb, Mbq, Mqq
        self.p_cm = Ic[tree.base].h / tree.mass

    def pose(self, body):
        """(R, p) of a body in the base's coordinates (the chain of joint transforms)."""
        if body == self.tree.base:
            return ca.SX.eye(3), ca.SX.zeros(3)
        R_P, p_P = self.pose(self.parent[body])
        E, r, _ = self.X[body]
        return R_P @ E.T, p_P + R_P @ r

    def solve_bb(self, B):
        """M_bb^-1 B through the Schur complement of M_bb's translational block (m 1)."""
        t, r, m = self.t_rows, self.r_rows, self.tree.mass
        Mbb = self.Mbb
        T = Mbb[r, t]  # rotational-translational coupling
        Sc = Mbb[r, r] - (T @ T.T) / m  # the rotational inertia about the system CM
        Br, Bt = B[r, :], B[t, :]
        ur = _inverse(Sc) @ (Br - T @ Bt / m)
        ut = (Bt - T.T @ ur) / m
        X = ca.SX.zeros(B.shape[0], B.shape[1])
        X[r, :], X[t, :] = ur, ut
        return X

    def base_momentum(self, L):
        """p_b = S_b^T [h_O; P] of a momentum [h; P] about the system CM (6, base coordinates)."""
        h_O = L[:3] + ca.cross(self.p_cm, L[3:])
        return self.Sb.T @ ca.vertcat(h_O, L[3:])

    def twists(self, v_b, qd):
        """Each body's spatial velocity V and bias acceleration A (q'' = 0, v_b' = 0), its frame."""
        V0 = self.Sb @ v_b
        V = {self.tree.base: V0}
        A = {self.tree.base: ca.vertcat(ca.SX.zeros(3), -ca.cross(V0[:3], V0[3:]))}
        for j in self.tree.joints:
            p, c = j["parent"], j["child"]
            E, r, S = self.X[c]
            V[c], A[c] = _to_child(E, r, V[p]), _to_child(E, r, A[p])
            if S is not None:
                vJ = S * qd[j["arm"]]
                V[c] = V[c] + vJ
                A[c] = A[c] + _cross_motion(V[c], vJ)
        return V, A

    def bias(self, V, A):
        """(C v)_b and (C v)_q by recursive Newton-Euler at zero acceleration."""
        F = {b: self.I[b].times(A[b]) + _cross_force(V[b], self.I[b].times(V[b])) for b in self.tree.bodies}
        for j in reversed(self.tree.joints):
            E, r, _ = self.X[j["child"]]
            F[j["parent"]] = F[j["parent"]] + _to_parent(E, r, F[j["child"]])
        Cq = ca.vertcat(*[ca.dot(self.X[self.arm_child[i]][2], F[self.arm_child[i]]) for i in range(self.n)])
        return self.Sb.T @ F[self.tree.base], Cq

    def end_effector(self, V):
        """(R_E, p_E, w_E, v_E) of the end-effector frame in the base's coordinates, from the twists V."""
        R_L, p_L = self.pose(self.tree.ee_body)
        R_e, p_e = self.tree.ee_pose
        VL = V[self.tree.ee_body]  # in the link's frame, at its origin
        w = VL[:3]
        return R_L @ R_e, p_L + R_L @ p_e, R_L @ w, R_L @ (VL[3:] + ca.cross(w, p_e))


def _inverse(S):
    """The inverse of a 1 x 1 or 3 x 3 symmetric positive-definite SX matrix, in closed form."""
    if S.shape == (1, 1):
        return 1 / S
    adj = ca.SX.zeros(3, 3)
    for i in range(3):
        for k in range(3):
            r = [x for x in range(3) if x != k]
            c = [x for x in range(3) if x != i]
            adj[i, k] = (-1) ** (i + k) * (S[r[0], c[0]] * S[r[1], c[1]] - S[r[0], c[1]] * S[r[1], c[0]])
    det = S[0, 0] * adj[0, 0] + S[0, 1] * adj[1, 0] + S[0, 2] * adj[2, 0]
    return adj / det


def _build(model: FreeFloatingModel, momentum, context, factors=None):
    """(ArmFunctions, the base-velocity Function) of the model (see :func:`tree_functions`)."""
    ctx = model._context if context is None else context
    names = None if factors is None else tuple(factors)
    f = ca.SX.sym("f", len(names)) if names is not None else None
    tree = _Tree(model, ctx, None if names is None else {name: f[i] for i, name in enumerate(names)})
    mode, n = model.mode, model.n
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    extra, extra_names = ([f], ["f"]) if f is not None else ([], [])  # the factors: a last input
    L = model._momentum(momentum)  # [h; P], refused by name as the model refuses it
    g = _Graph(tree, mode, q)

    X = g.solve_bb(g.Mbq)  # M_bb^-1 M_bq, once for v_b, H* and b*
    H = ca.SX.zeros(n, n)
    for i in range(n):  # Eq. (2-57), symmetric: the upper triangle, mirrored
        for k in range(i, n):
            H[i, k] = g.Mqq[i, k] - ca.dot(g.Mbq[:, i], X[:, k])
            H[k, i] = H[i, k]

    def dynamics_at(L_base, base_rate=None):
        free = isinstance(L_base, ca.SX) or np.any(L_base)
        p_b = g.base_momentum(ca.DM(L_base) if not isinstance(L_base, ca.SX) else L_base)
        if base_rate is None:  # Eq. (2-28) in general
            v_b = (g.solve_bb(p_b) if free else 0) - X @ qd
        else:  # planar: theta0' given, the translation from the linear momentum's rows
            t = g.t_rows
            v_t = (p_b[t] - g.Mbb[t, 2] * base_rate - g.Mbq[t, :] @ qd) / tree.mass
            v_b = ca.vertcat(v_t, base_rate)
        V, A = g.twists(v_b, qd)
        Cb, Cq = g.bias(V, A)
        return Cq - X.T @ Cb, V, v_b  # Eq. (2-56): M_qb M_bb^-1 = X^T, M_bb symmetric

    b, _, _ = dynamics_at(L)
    dynamics = ca.Function("tree_dynamics", [q, qd, *extra], [ca.cse(H), ca.cse(b)], ["q", "qd", *extra_names],
                           ["H", "b"])

    # the output: base-frame quantities (base at O, unrotated), then the base attitude applied
    if mode == "planar":
        base = ca.SX.sym("base", 2)
        c, s = ca.cos(base[0]), ca.sin(base[0])
        R0 = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
        rate = base[1]
    else:
        base = ca.SX.sym("base", 4)
        R0, rate = _quaternion_rotation(base), None
    L_base = ca.vertcat(R0.T @ L[:3], R0.T @ L[3:])  # the momentum in the base's frame
    _, V, _ = dynamics_at(L_base, rate)
    R_E, p_E, w, v_E = g.end_effector(V)
    p_W, v_W, w_W = R0 @ (p_E - g.p_cm), R0 @ v_E, R0 @ w
    if mode == "planar":
        theta_E = base[0] + ca.dot(ca.DM(model._axis_signs), q) + model._theta_offset
        x, xd = ca.vertcat(p_W[:2], theta_E), ca.vertcat(v_W[:2], w_W[2])
    else:
        x, xd = ca.vertcat(p_W, ca.reshape(R0 @ R_E, 9, 1)), ca.vertcat(v_W, w_W)
    output = ca.Function("tree_output", [q, qd, base, *extra], [ca.cse(x), ca.cse(xd)],
                         ["q", "qd", "base", *extra_names], ["x", "xd"])

    # the base's velocity from momentum conservation alone, at an attitude (planar theta0, spatial
    # the quaternion)
    att = base[:1] if mode == "planar" else base
    _, _, v_b = dynamics_at(L_base, None)
    if mode == "planar":
        v_W = ca.vertcat(R0[:2, :2] @ v_b[:2], v_b[2])
    else:
        v_W = ca.vertcat(R0 @ v_b[:3], R0 @ v_b[3:])
    base_velocity = ca.Function("tree_base_velocity", [q, qd, att, *extra], [ca.cse(v_W)],
                                ["q", "qd", "attitude", *extra_names], ["v_b"])
    return ArmFunctions(n=n, dynamics=dynamics, output=output), base_velocity


def tree_functions(model: FreeFloatingModel, momentum=None, context=None, factors=None) -> ArmFunctions:
    """The model's reduced dynamics and end-effector output as CasADi SX Functions.

    Args:
        model: a FreeFloatingModel (planar or spatial, any tree it accepts).
        momentum: the system's momentum about its CM in the world frame, in the model's form
            (planar (P_x, P_y, h_z) or h_z; spatial [h; P]); default zero. The dynamics take it
            with the base unrotated, as ``FreeFloatingModel.arm_dynamics`` without a base pose
            (at zero momentum H* and b* do not depend on the base pose).
        context: a context of ``model.plant`` whose link inertias to use; default the model's
            own (its inertia factors included).
        factors: instead of a context's inertias, the file's (the plant's defaults) times one
            factor per link named here (a sequence of link names; Eq. (5-15), the products
            ``apply_inertia_factors`` forms; links not named keep the file's): every Function then
            takes the factors as a last input ``f`` (in this order), so one graph serves every
            sample of a sweep's controller model.

    Returns:
        ArmFunctions: ``dynamics`` (q, q') -> (H*, b*) (Eq. (2-57), Eq. (2-56)) and ``output``
        (q, q', base) -> (x, x'), world frame, the system CM at the origin (Eq. (2-8)):

        * planar: base = [theta0, theta0']; x = [x_E, y_E, theta_E] (theta_E = theta0 +
          sum s_i q_i + c, winding kept, as ``FreeFloatingModel.theta_E``), x' = [x_E', y_E',
          theta_E']. The base turns at the given theta0' and translates so that the linear
          momentum is the given one; with theta0' from momentum conservation
          (:func:`tree_base_velocity`) x' is the end-effector's velocity of the free-floating system.
        * spatial: base = the base quaternion [w, x, y, z] (normalized inside); x = [p_E;
          vec(R_E)] (vec stacks R_E's columns), x' = [v_E; omega_E], the end-effector point's
          velocity and angular velocity; the base moves at the velocity that carries the
          momentum (:func:`tree_base_velocity`).
    """
    return _build(model, momentum, context, factors)[0]


def tree_base_velocity(model: FreeFloatingModel, momentum=None, context=None) -> ca.Function:
    """Function (q, q', attitude) -> v_b: the base velocity that carries the momentum (Eq. (2-28) in
    general), as ``FreeFloatingModel.base_velocity``: planar attitude [theta0] (rad), v_b = (x', y',
    theta') (m/s, rad/s); spatial attitude the quaternion [w, x, y, z], v_b = [w; v] of the base
    frame, world frame (rad/s, m/s). What an OCP integrates the base attitude with (theta0' =
    v_b[2]; the quaternion's rate (1/2) [0; w] * quat). Arguments as :func:`tree_functions`."""
    return _build(model, momentum, context)[1]


__all__ = ["tree_base_velocity", "tree_functions"]
