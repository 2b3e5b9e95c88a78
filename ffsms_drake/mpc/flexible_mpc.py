"""A linear time-varying MPC on the flexible robot's own model (issue #33, item 3).

At each sample the flexible MultibodyPlant (rotors, springs, the links' pieces) is linearised about
its measured state and the torque held since the last sample by AutoDiffXd
(:func:`linearise_dynamics`): x' ~ f(x_0, u_0) + A (x - x_0) + B (u - u_0), x = [q; v] the plant's
positions and velocities. The affine model is discretised exactly for a zero-order hold
(:func:`discretise_affine`) and predicted over N samples (:func:`prediction_matrices`). The cost
weighs, at every predicted sample, the tracking error of the link-side coordinates (the
end-effector's pose or the link angles; their rates), the springs' deflection rates theta' - q'
and the pieces' bending rates phi' (what rings after a motion), and the torque increments; the
torques are bounded. The unconstrained optimum is a least-squares solve; when it breaks a torque
limit the QP is solved through MathematicalProgram (Clarabel; :class:`FlexibleMPC`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff


def linearise_dynamics(plant_ad, context_ad, x, u) -> tuple:
    """(A, B, f) of x' = f(x, u) at (x, u) for a MultibodyPlant in AutoDiffXd (``plant_ad``,
    its ``context_ad``): x = [q; v] (nq + nv), u the applied generalized forces (nv), A = df/dx,
    B = df/du and f = f(x, u), the plant's own time derivatives differentiated by AutoDiffXd."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    nx = x.size
    z = InitializeAutoDiff(np.concatenate([x, u]))[:, 0]
    plant_ad.SetPositionsAndVelocities(context_ad, z[:nx])
    plant_ad.get_applied_generalized_force_input_port().FixValue(context_ad, z[nx:])
    xdot = plant_ad.EvalTimeDerivatives(context_ad).CopyToVector()
    G = ExtractGradient(xdot)
    return G[:, :nx], G[:, nx:], ExtractValue(xdot).reshape(-1)


def discretise_affine(A, B, c, dt: float) -> tuple:
    """(A_d, B_d, c_d) of z' = A z + B w + c held over one sample dt (a zero-order hold):
    z_{k+1} = A_d z_k + B_d w_k + c_d, exact, from one matrix exponential."""
    nx, nu = B.shape
    M = np.zeros((nx + nu + 1, nx + nu + 1))
    M[:nx, :nx], M[:nx, nx:nx + nu], M[:nx, -1] = A, B, c
    E = scipy.linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:nx + nu], E[:nx, -1]


def prediction_matrices(A_d, B_d, c_d, C, N: int) -> tuple:
    """(G, s): the outputs y_k = C z_k, k = 1..N, of z_{k+1} = A_d z_k + B_d w_k + c_d from z_0 = 0,
    stacked as Y = G W + s (W = [w_0; ..; w_{N-1}])."""
    ny, nu = C.shape[0], B_d.shape[1]
    CA = [C]  # C A_d^i
    for _ in range(N - 1):
        CA.append(CA[-1] @ A_d)
    CB = [CAi @ B_d for CAi in CA]
    Cc = np.cumsum(np.array([CAi @ c_d for CAi in CA]), axis=0)  # sum_{i<k} C A^i c
    G = np.zeros((N * ny, N * nu))
    for k in range(N):
        for j in range(k + 1):
            G[k * ny:(k + 1) * ny, j * nu:(j + 1) * nu] = CB[k - j]
    return G, Cc.reshape(-1)


@dataclasses.dataclass(frozen=True)
class FlexibleMPCSettings:
    """The MPC's sample ``dt`` (s), horizon ``N`` (samples), weights and torque limits.

    ``q_position``, ``q_rate``: per tracked axis, on the error (1/m^2 or 1/rad^2) and its rate;
    ``q_deflection_rate``: on each spring's and piece's rate (s^2/rad^2); ``q_joint_rate``: on each
    arm joint's rate q' (s^2/rad^2; it damps the null space of a redundant arm, whose motion the
    task's error does not see); ``r_rate``: per joint, on the torque increment of each sample
    (1/(N m)^2); ``tau_max``: per joint (N m), or None.
    """

    dt: float
    N: int
    q_position: tuple
    q_rate: tuple
    q_deflection_rate: float
    r_rate: tuple
    q_joint_rate: float = 0.0
    tau_max: tuple | None = None


class FlexibleMPC:
    """The condensed QP of one sample: min_W sum_k |W_y (G_k W + s_k - r_k)|^2 + |R (w_k - w_{k-1})|^2
    subject to |u_0 + w_k| <= tau_max, W the torque changes from the held torque u_0.

    Args:
        settings: a :class:`FlexibleMPCSettings`.
        n: joints (inputs).
    """

    def __init__(self, settings: FlexibleMPCSettings, n: int):
        s = self.settings = settings
        self.n, N = n, s.N
        D = np.eye(N) - np.eye(N, k=-1)  # w_k - w_{k-1}, w_{-1} = 0 (the held torque)
        self._Rd = np.kron(D, np.diag(np.sqrt(np.asarray(s.r_rate, float))))

    def weights(self, m: int, n_defl: int) -> np.ndarray:
        """The square roots of the per-sample output weights (m positions, m rates, deflection rates,
        the n joint rates)."""
        s = self.settings
        q = np.concatenate([np.broadcast_to(np.asarray(s.q_position, float), m),
                            np.broadcast_to(np.asarray(s.q_rate, float), m), np.full(n_defl, s.q_deflection_rate),
                            np.full(self.n, s.q_joint_rate)])
        return np.sqrt(q)

    def solve(self, G, s, r, w_y, u_0) -> tuple:
        """(W as N x n, constrained): the optimal torque changes from the held torque ``u_0`` for the
        prediction Y = G W + s, targets ``r`` (stacked as Y), output weights ``w_y`` (one sample's)."""
        N, n = self.settings.N, self.n
        Wy = np.tile(w_y, N)
        A = np.vstack([Wy[:, None] * G, self._Rd])
        b = np.concatenate([Wy * (r - s), np.zeros(N * n)])
        H, f = A.T @ A, A.T @ b
        W = scipy.linalg.solve(H, f, assume_a="pos")
        lim = self.settings.tau_max
        if lim is None:
            return W.reshape(N, n), False
        hi = np.tile(np.asarray(lim, float), N) - np.tile(u_0, N)
        lo = -np.tile(np.asarray(lim, float), N) - np.tile(u_0, N)
        if np.all(W <= hi) and np.all(W >= lo):  # the unconstrained optimum is the QP's
            return W.reshape(N, n), False
        return self._qp(H, f, lo, hi).reshape(N, n), True

    def _qp(self, H, f, lo, hi) -> np.ndarray:
        # an interior-point solver: the bounds hold to its tolerance without tuning (OSQP's ADMM needs
        # thousands of iterations for 1e-9 on a Hessian as ill-conditioned as the springs make it)
        from pydrake.solvers import ClarabelSolver, MathematicalProgram

        prog = MathematicalProgram()
        W = prog.NewContinuousVariables(f.size, "W")
        prog.AddQuadraticCost(H, -f, W, is_convex=True)  # 1/2 W'HW - f'W: the least squares' own
        prog.AddBoundingBoxConstraint(lo, hi, W)
        res = ClarabelSolver().Solve(prog)
        if not res.is_success():
            raise RuntimeError(f"the flexible MPC's QP failed: {res.get_solution_result()}")
        return np.clip(res.GetSolution(W), lo, hi)


__all__ = ["FlexibleMPC", "FlexibleMPCSettings", "discretise_affine", "linearise_dynamics", "prediction_matrices"]
