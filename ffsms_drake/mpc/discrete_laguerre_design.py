"""The discrete Laguerre MPC design of Wang Chapter 3: Omega, Psi, R_L and K_mpc on a model (A, B).

``design_discrete_laguerre_mpc`` forms them from the finite Stein sum (``_stein_sum``) and
returns the frozen ``DiscreteLaguerreMPCDesign``; ``discrete_lqr`` and ``dominant_dlqr_pole``
are the discrete LQR it is compared with and its default pole. See
``ffsms_drake.mpc.discrete_laguerre`` for the formulas.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.design import check_abq, per_input
from ffsms_drake.mpc.discrete_laguerre_network import _cross_gram, laguerre_network


def discrete_lqr(A, B, Q, R):
    """(K, S) of pydrake's DiscreteTimeLinearQuadraticRegulator, R as for the design."""
    A, B, Q = check_abq(A, B, Q)
    return DiscreteTimeLinearQuadraticRegulator(A, B, Q, _R_matrix(R, B.shape[1]))


def dominant_dlqr_pole(A, B, Q, R) -> float:
    """Largest |z| of the closed-loop poles of the discrete LQR: the default Laguerre pole a.

    The discrete counterpart of ``ffsms_drake.mpc.design.dominant_lqr_pole`` (the thesis's
    default p, Section 3.4): Wang's guide is a near the dominant closed-loop pole.
    """
    A, B, Q = check_abq(A, B, Q)
    K, _ = DiscreteTimeLinearQuadraticRegulator(A, B, Q, _R_matrix(R, B.shape[1]))
    return float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))


@dataclass(frozen=True, eq=False)
class DiscreteLaguerreMPCDesign:
    """A discrete-time Laguerre MPC design (immutable; arrays are read-only).

    Attributes:
        A, B: the design model x(k+1) = A x(k) + B v(k), (n, n) and (n, m).
        Q: (n, n) state weight; R: (m, m) input weight (v's).
        a: the Laguerre pole a_j of each input; N: the number of terms N_j of each input.
        Np: prediction horizon (samples).
        Ts: sample period (s) the model was discretised with, or None if not given.
        Omega: (sum N_j) x (sum N_j) Hessian, R_L included.
        Psi: (sum N_j) x n.
        Gx: sum_{m=1}^{Np} (A^m)^T Q A^m, (n, n): J = eta^T Omega eta + 2 eta^T Psi x + x^T Gx x.
        R_L: the input weight on eta, (sum N_j) x (sum N_j) (module docstring).
        L0: m x (sum N_j) block matrix L(0)^T, row j holding L_j(0)^T in its block.
        A_L: blockdiag(A_l1, ..., A_lm), so that the rows of input j at sample k are
            L0 @ (A_L^T)^k (``L_rows``).
        K: m x n gain of the receding-horizon law v(k_i) = -K x(k_i), K = L0 Omega^-1 Psi.
        Omega_inv: Omega^-1 (Hildreth's E^-1).
        Omega_inv_Psi: Omega^-1 Psi, so eta(x) = -Omega_inv_Psi x.
        S: the block matrix [[A, B_L(0)], [0, A_L^T]] whose powers give A^m and phi(m)^T.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    a: tuple
    N: tuple
    Np: int
    Ts: float | None
    Omega: np.ndarray
    Psi: np.ndarray
    Gx: np.ndarray
    R_L: np.ndarray
    L0: np.ndarray
    A_L: np.ndarray
    K: np.ndarray
    Omega_inv: np.ndarray
    Omega_inv_Psi: np.ndarray
    S: np.ndarray

    @property
    def n(self) -> int:
        """Number of states of the design model."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def n_eta(self) -> int:
        """Number of Laguerre coefficients, sum N_j."""
        return int(sum(self.N))

    def _x(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"x must have shape ({self.n},), got {x.shape}")
        return x

    def eta(self, x) -> np.ndarray:
        """Unconstrained optimal coefficients eta = -Omega^-1 Psi x, shape (sum N_j,)."""
        return -self.Omega_inv_Psi @ self._x(x)

    def u(self, x) -> np.ndarray:
        """The receding-horizon input v(k_i) = L(0)^T eta = -K x, shape (m,).

        v is the design model's input: Delta u on Wang's augmented model, u on a plain one.
        """
        return -self.K @ self._x(x)

    def cost(self, x, eta) -> float:
        """J(eta) = eta^T Omega eta + 2 eta^T Psi x + x^T Gx x at the state x."""
        x = self._x(x)
        eta = self._eta(eta)
        return float(eta @ self.Omega @ eta + 2.0 * eta @ (self.Psi @ x) + x @ self.Gx @ x)

    def J_min(self, x) -> float:
        """The optimal cost x^T (Gx - Psi^T Omega^-1 Psi) x."""
        x = self._x(x)
        return float(x @ self.Gx @ x - (self.Psi @ x) @ (self.Omega_inv_Psi @ x))

    def _eta(self, eta) -> np.ndarray:
        eta = np.asarray(eta, dtype=float)
        if eta.shape != (self.n_eta,):
            raise ValueError(f"eta must have shape ({self.n_eta},), got {eta.shape}")
        return eta

    def L_rows(self, k: int) -> np.ndarray:
        """The m x (sum N_j) matrix mapping eta to v(k_i + k): row j holds L_j(k)^T in its block."""
        k = _nonnegative_int("k", k)
        return self.L0 @ np.linalg.matrix_power(self.A_L.T, k)

    def phi(self, m: int) -> np.ndarray:
        """phi(m), (sum N_j) x n: x(k_i + m | k_i) = A^m x(k_i) + phi(m)^T eta."""
        m = _nonnegative_int("m", m)
        n = self.n
        return np.linalg.matrix_power(self.S, m)[:n, n:].T.copy()

    def predict(self, x, eta, steps: int) -> np.ndarray:
        """x(k_i + m | k_i) for m = 0 .. steps by simulating the model; shape (steps + 1, n)."""
        x = self._x(x)
        eta = self._eta(eta)
        steps = _nonnegative_int("steps", steps)
        out = np.empty((steps + 1, self.n))
        out[0] = x
        ell = eta.copy()  # blockdiag(A_l^T)^k applied on the right: v(k) = L0 (A_L^T)^k eta
        for k in range(steps):
            out[k + 1] = self.A @ out[k] + self.B @ (self.L0 @ ell)
            ell = self.A_L.T @ ell
        return out

    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of A - B K, sorted by modulus then angle."""
        ev = np.linalg.eigvals(self.A - self.B @ self.K)
        return ev[np.lexsort((np.angle(ev), np.abs(ev)))]


def design_discrete_laguerre_mpc(A, B, Q, R, a, N, Np, *, Ts=None) -> DiscreteLaguerreMPCDesign:
    """Design the discrete-time Laguerre MPC of Wang Chapter 3 on the model (A, B).

    Args:
        A: (n, n) discrete state matrix.
        B: (n, m) input matrix (a vector is one column); the input v is what the Laguerre
            functions parameterise (Delta u on Wang's augmented model, u on a plain one).
        Q: (n, n) symmetric positive semi-definite state weight.
        R: input weight: a scalar (every input), a length-m vector (a diagonal), or a
            symmetric positive definite m x m matrix.
        a: Laguerre pole(s), 0 <= a < 1: one for every input or a length-m sequence, or None
            for ``dominant_dlqr_pole(A, B, Q, R)``.
        N: number(s) of Laguerre terms, integers >= 1: one or a length-m sequence.
        Np: prediction horizon, integer >= 1 (samples).
        Ts: optional sample period (s), recorded in the design for the sampled controller.

    Returns:
        the frozen DiscreteLaguerreMPCDesign.

    Raises:
        ValueError: naming the offending argument.
    """
    A, B, Q = check_abq(A, B, Q)
    n, m = B.shape
    R = _R_matrix(R, m)
    Np = _positive_int("Np", Np)
    if Ts is not None:
        Ts = positive("Ts", Ts)
    if a is None:
        a = dominant_dlqr_pole(A, B, Q, R)
        if not a < 1.0:
            raise ValueError(f"a=None: the discrete LQR pole {a} is not inside the unit circle")
    a_t = per_input("a", a, m, float)
    N_t = per_input("N", N, m, int)
    nets = [laguerre_network(ai, Ni) for ai, Ni in zip(a_t, N_t)]
    a_t = tuple(float(ai) for ai in a_t)
    N_t = tuple(int(Ni) for Ni in N_t)

    n_eta = sum(N_t)
    off = np.concatenate([[0], np.cumsum(N_t)]).astype(int)
    L0 = np.zeros((m, n_eta))
    A_L = np.zeros((n_eta, n_eta))
    S = np.zeros((n + n_eta, n + n_eta))
    S[:n, :n] = A
    for j, (A_l, l0) in enumerate(nets):
        s = slice(off[j], off[j + 1])
        L0[j, s] = l0
        A_L[s, s] = A_l
        S[:n, n + off[j] : n + off[j + 1]] = np.outer(B[:, j], l0)  # B_L(0)
    S[n:, n:] = A_L.T

    Qc = np.zeros_like(S)
    Qc[:n, :n] = Q
    W = _stein_sum(S, Qc, Np)
    if not np.all(np.isfinite(W)):
        raise ValueError("the predictions overflow: A is too unstable for this Np")

    R_L = np.zeros((n_eta, n_eta))
    for i in range(m):
        for j in range(m):
            if R[i, j] == 0.0:
                continue
            si, sj = slice(off[i], off[i + 1]), slice(off[j], off[j + 1])
            if i == j:
                R_L[si, sj] = R[i, i] * np.eye(N_t[i])
            else:
                R_L[si, sj] = R[i, j] * _cross_gram(nets[i][0], nets[i][1], nets[j][0], nets[j][1])
    R_L = 0.5 * (R_L + R_L.T)
    Omega = W[n:, n:] + R_L
    Psi = W[n:, :n].copy()
    Gx = W[:n, :n].copy()
    try:
        cho = scipy.linalg.cho_factor(Omega)
    except np.linalg.LinAlgError:
        raise ValueError("Omega is not positive definite; check R and Q") from None
    Omega_inv_Psi = scipy.linalg.cho_solve(cho, Psi)
    Omega_inv = scipy.linalg.cho_solve(cho, np.eye(n_eta))
    Omega_inv = 0.5 * (Omega_inv + Omega_inv.T)
    K = L0 @ Omega_inv_Psi

    arrays = dict(A=A, B=B, Q=Q, R=R, Omega=Omega, Psi=Psi, Gx=Gx, R_L=R_L, L0=L0, A_L=A_L,
                  K=K, Omega_inv=Omega_inv, Omega_inv_Psi=Omega_inv_Psi, S=S)
    for v in arrays.values():
        v.setflags(write=False)
    return DiscreteLaguerreMPCDesign(a=a_t, N=N_t, Np=Np, Ts=Ts, **arrays)


def _stein_sum(S: np.ndarray, Qc: np.ndarray, Np: int) -> np.ndarray:
    """sum_{m=1}^{Np} (S^m)^T Qc S^m by binary doubling, O(log Np) products.

    W(2k) = W(k) + (S^k)^T W(k) S^k and W(k + 1) = S^T (Qc + W(k)) S, over the bits of Np
    from the most significant.
    """
    nn = S.shape[0]
    W = np.zeros((nn, nn))
    P = np.eye(nn)  # S^k
    for bit in bin(Np)[2:]:
        W = W + P.T @ W @ P
        P = P @ P
        if bit == "1":
            W = S.T @ (Qc + W) @ S
            P = P @ S
    return 0.5 * (W + W.T)


def _vector(name, v, size) -> np.ndarray:
    try:
        arr = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric") from None
    arr = np.full(size, float(arr)) if arr.ndim == 0 else arr.reshape(-1)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got shape {np.shape(v)}")
    return arr


def _positive_int(name, v) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    return int(v)


def _nonnegative_int(name, v) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    return int(v)


def _R_matrix(R, m) -> np.ndarray:
    """R as a symmetric positive definite m x m matrix (a scalar or a vector is a diagonal)."""
    try:
        arr = np.array(R, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("R must be numeric") from None
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.ndim == 1:
        if arr.shape != (m,):
            raise ValueError(f"R must have {m} diagonal entries, got shape {arr.shape}")
        arr = np.diag(arr)
    if arr.ndim != 2 or arr.shape != (m, m):
        raise ValueError(f"R must have shape ({m}, {m}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("R must be finite")
    scale = max(1e-300, float(np.abs(arr).max()))
    if np.abs(arr - arr.T).max() > 1e-12 * scale:
        raise ValueError("R must be symmetric")
    arr = 0.5 * (arr + arr.T)
    if np.linalg.eigvalsh(arr).min() <= 0.0:
        raise ValueError("R must be positive definite")
    return arr
