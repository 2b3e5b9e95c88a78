"""The NMPC's prediction models: one interval's map x_{k+1} = f(x_k, u_k) with its exact
Jacobians, the tracked error and the state read from the measured signals, for the thesis's arm
(its closed forms) and for any robot from a file (its MultibodyPlant model).

``ffsms_drake.mpc.nmpc.NonlinearMPC`` asks only this interface, so the thesis arm and the file
robots share its program, its preconditioner and its warm start:

* ``n`` joints, ``n_x`` states, ``m`` tracked axes, ``n_att`` leading attitude states (not
  weighted in joint space);
* ``step(x, u, seed_state)``: (f, df/dx or None, df/du), ``substeps`` classical RK4 steps of
  the reduced dynamics (Eq. (2-28), Eq. (2-56)) with u held, derivatives by forward-mode
  AutoDiffXd; ``step_value(x, u)``: f alone;
* ``cartesian_error(x, ref, with_gradient)``: the 2m tracked error at x against one reference
  row [position (m), rate (m)] and its x-Jacobian; planar y(x) - ref (the end-effector pose and
  rates, Eq. (2-9), Eq. (2-21)); spatial, the law's error (``control.free_floating_law``) with
  the attitude on SO(3): [p_d - p; log(R_d R^T); v_d - v; w_d - w], R_d = exp(r_d) R_ref;
* ``state_from_measured(y)`` and, where defined, ``output_offset(y, x)``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.free_floating_autodiff import Dual, FreeFloatingAutoDiff, concat
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.signals import MeasuredLayout

_CARTESIAN = slice(8, 14)  # x_E, y_E, theta_E and their rates among the thesis arm's 14 signals


class ThesisPrediction:
    """The thesis arm's interval map: ``DiscreteFFSMSModel.step_scalar`` (its closed forms).

    x = (theta0, q1, q2, q3, q1', q2', q3'); the tracked Cartesian outputs are its measured
    signals 8..13.
    """

    n, n_x, m, n_att, mode = 3, 7, 3, 1, "planar"

    def __init__(self, params: FFSMSParameters, dt: float, *, h_cm: float = 0.0, substeps: int = 1):
        self.params, self.dt, self.substeps = params, dt, substeps
        self.model = DiscreteFFSMSModel(params, dt, h_cm=h_cm, substeps=substeps)
        self.h_cm = self.model.h_cm
        self.layout = MeasuredLayout(3, "planar")

    def with_interval(self, dt: float) -> "ThesisPrediction":
        """The same model over another interval (the disturbance observer's one period)."""
        return ThesisPrediction(self.params, dt, h_cm=self.h_cm, substeps=self.substeps)

    def step_value(self, x, u) -> np.ndarray:
        """x_{k+1} at (x, u) on floats."""
        return np.array(self.model.step_scalar(np.asarray(x, float).tolist(), np.asarray(u, float).tolist()))

    def step(self, x, u, seed_state: bool):
        """(x_{k+1}, df/dx (None unless ``seed_state``), df/du) by one AutoDiffXd pass."""
        step = self.model.step_scalar
        if seed_state:
            a = InitializeAutoDiff(np.concatenate([x, u])).ravel().tolist()
            out = np.array(step(a[:7], a[7:]), dtype=object)  # Eq. (2-28), Eq. (2-56)
            FG = ExtractGradient(out)
            return ExtractValue(out).ravel(), FG[:, :7], FG[:, 7:]
        a = InitializeAutoDiff(np.asarray(u, float)).ravel().tolist()
        out = np.array(step(np.asarray(x, float).tolist(), a), dtype=object)  # Eq. (2-28), Eq. (2-56)
        return ExtractValue(out).ravel(), None, ExtractGradient(out)

    def cartesian_error(self, x, ref, with_gradient: bool):
        """(y(x) - ref, dy/dx or None): the end-effector pose and rates against one reference row."""
        meas = self.model.measured_scalar
        if with_gradient:
            out = np.array(meas(InitializeAutoDiff(np.asarray(x, float)).ravel().tolist())[_CARTESIAN],
                           dtype=object)  # Eq. (2-9), Eq. (2-21)
            return ExtractValue(out).ravel() - ref, ExtractGradient(out)
        return np.array(meas(np.asarray(x, float).tolist())[_CARTESIAN], dtype=float) - ref, None

    def state_from_measured(self, y) -> np.ndarray:
        """(theta0, q, q') from the 14 measured signals."""
        return self.model.state_from_measured(y)

    def output_offset(self, y, x) -> np.ndarray:
        """The measured end-effector pose and rate minus the model's at x (6)."""
        return y[_CARTESIAN] - self.model.h(x)[_CARTESIAN]


def _exp_rotation(r) -> np.ndarray:
    """The rotation matrix of a rotation vector r (rad; the law's ``task_space.exp_rotation``)."""
    angle = float(np.linalg.norm(r))
    if angle == 0.0:
        return np.eye(3)
    return RotationMatrix(AngleAxis(angle, np.asarray(r, float) / angle)).matrix()


def _rotation_vector(M: Dual) -> Dual:
    """log of the rotation matrix M (a Dual 3 x 3) as a rotation vector, with its gradient; the
    formula of ``task_space.rotation_vector`` below angles near pi."""
    w = Dual(0.5 * np.array([M.v[2, 1] - M.v[1, 2], M.v[0, 2] - M.v[2, 0], M.v[1, 0] - M.v[0, 1]]),
             0.5 * np.array([M.g[2, 1] - M.g[1, 2], M.g[0, 2] - M.g[2, 0], M.g[1, 0] - M.g[0, 1]]))
    c = 0.5 * (np.trace(M.v) - 1.0)
    dc = 0.5 * (M.g[0, 0] + M.g[1, 1] + M.g[2, 2])
    s = math.sqrt(float(w.v @ w.v))
    if s < 1e-6:  # phi = atan2(s, c) / s by its series (c > 0 here: the angle is small)
        phi, dphi_ds, dphi_dc = 1.0 / c - s * s / (3.0 * c**3), -2.0 * s / (3.0 * c**3), -1.0 / c**2
    else:
        ang = math.atan2(s, c)
        phi = ang / s
        dphi_ds = c / (s * (s * s + c * c)) - ang / (s * s)
        dphi_dc = -1.0 / (s * s + c * c)
    ds = (w.v @ w.g) / s if s > 0 else np.zeros(w.k)
    dphi = dphi_ds * ds + dphi_dc * dc
    return Dual(phi * w.v, phi * w.g + np.outer(w.v, dphi))


class FreeFloatingPrediction:
    """A file robot's interval map on its FreeFloatingModel (``model.free_floating_autodiff``).

    x = (q, q') in joint space; (theta0, q, q') planar and (base quaternion (w, x, y, z), q, q')
    spatial in Cartesian space. Zero momentum. The quaternion is renormalized after every RK4
    step (a unit quaternion in, a unit quaternion out, its derivative projected with it).

    Args:
        model: the controller's own FreeFloatingModel.
        space: "joint" or "cartesian".
        dt: the interval, s; substeps: RK4 steps per interval.
        R_ref: spatial Cartesian: the attitude the reference's rotation vector is measured from.
    """

    def __init__(self, model: FreeFloatingModel, space: str, dt: float, *, substeps: int = 1, R_ref=None):
        self.model, self.space, self.dt, self.substeps = model, space, dt, substeps
        self.mode, self.n = model.mode, model.n
        self.h_cm = 0.0
        self.ad = FreeFloatingAutoDiff(model, with_attitude=space == "cartesian")
        self.n_att, self.n_x = self.ad.n_att, self.ad.n_x
        self.m = self.n if space == "joint" else (3 if model.mode == "planar" else 6)
        self.R_ref = np.eye(3) if R_ref is None else np.asarray(R_ref, float)
        self.layout = MeasuredLayout(model.n, model.mode, joint_only=space == "joint")

    def with_interval(self, dt: float) -> "FreeFloatingPrediction":
        """The same model over another interval (the disturbance observer's one period)."""
        return FreeFloatingPrediction(self.model, self.space, dt, substeps=self.substeps, R_ref=self.R_ref)

    def _rk4(self, x: Dual, u: Dual) -> Dual:
        h = self.dt / self.substeps
        f = self.ad.rates
        for _ in range(self.substeps):
            k1 = f(x, u)
            k2 = f(x + k1.scale(h / 2), u)
            k3 = f(x + k2.scale(h / 2), u)
            k4 = f(x + k3.scale(h), u)
            x = x + (k1 + k2.scale(2.0) + k3.scale(2.0) + k4).scale(h / 6)
            if self.n_att == 4:
                qv, qg = x.v[:4], x.g[:4]
                r = float(np.linalg.norm(qv))
                P = (np.eye(4) - np.outer(qv, qv) / (r * r)) / r
                x = Dual(np.concatenate([qv / r, x.v[4:]]), np.concatenate([P @ qg, x.g[4:]]))
        return x

    def step_value(self, x, u) -> np.ndarray:
        """x_{k+1} at (x, u), values alone (the double plant)."""
        return self._rk4(Dual.constant(x, 0), Dual.constant(u, 0)).v

    def step(self, x, u, seed_state: bool):
        """(x_{k+1}, df/dx (None unless ``seed_state``), df/du), forward-mode AutoDiffXd."""
        nx = self.n_x
        if seed_state:
            z = Dual.seed(np.concatenate([x, u]))
            out = self._rk4(z[:nx], z[nx:])
            return out.v, out.g[:, :nx], out.g[:, nx:]
        out = self._rk4(Dual.constant(x, self.n), Dual.seed(u))
        return out.v, None, out.g

    def cartesian_error(self, x, ref, with_gradient: bool):
        """(e, de/dx or None) of one reference row (see the module): planar y(x) - ref, spatial the
        law's [p_d - p; log(R_d R^T); v_d - v; w_d - w]."""
        xd = Dual.seed(x) if with_gradient else Dual.constant(x, 0)
        p, R, w, v = self.ad.end_effector(xd)
        if self.mode == "planar":
            y = concat([p[:2], self.ad.planar_theta_E(xd), v[:2], w[2:3]])  # Eq. (2-9), Eq. (2-21)
            e = Dual(y.v - ref, y.g)
        else:
            R_d = _exp_rotation(ref[3:6]) @ self.R_ref
            e_R = _rotation_vector((R.T).matmul_const(R_d))  # log(R_d R^T) on SO(3)
            e = concat([Dual(ref[0:3] - p.v, -p.g), e_R, Dual(ref[6:9] - v.v, -v.g), Dual(ref[9:12] - w.v, -w.g)])
        return e.v, (e.g if with_gradient else None)

    def state_from_measured(self, y) -> np.ndarray:
        """x from the measured signals (the base quaternion normalized)."""
        L = self.layout
        y = np.asarray(y, float)
        q, qd = y[L.q], y[L.qdot]
        if self.n_att == 0:
            return np.concatenate([q, qd])
        if self.n_att == 1:
            return np.concatenate([[y[L.theta0]], q, qd])
        quat = y[L.base_quaternion]
        return np.concatenate([quat / np.linalg.norm(quat), q, qd])

    def output_offset(self, y, x) -> np.ndarray:
        """Planar: the measured end-effector pose and rate minus the model's at x (6); spatial: None
        (the offset of a rotation is not wired)."""
        if self.mode != "planar":
            return None
        L = self.layout
        e, _ = self.cartesian_error(x, np.zeros(6), False)
        return np.concatenate([y[L.ee_pose], y[L.ee_rate]]) - e


__all__ = ["FreeFloatingPrediction", "ThesisPrediction"]
