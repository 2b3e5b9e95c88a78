"""The generalized inertia H*(q) of Eq. (2-48) and its q-derivatives, as arrays.

H* = S^T A S with A_ij = alpha_ij cos(psi_i - psi_j) (see ``barycentric``) and S
the lower-triangular matrix of ones mapping [theta0', q'] to body rates. A is
affine in the six cosines cos(psi_j - psi_i), i < j, so H* = h0 + Pc cos(delta)
with constant h0 and Pc per parameter set; dH*/dq_k = -Pc (sin(delta) * M[:, k])
with delta = M q. This keeps one evaluation at a handful of small array
operations and works unchanged on AutoDiffXd or symbolic arrays (the
reference forms and the derivatives of H build on it; the simulation's hot
path is the scalar ``ffsms_drake.model.reduced_model``).
"""

from __future__ import annotations

import functools

import numpy as np

from ffsms_drake.model.barycentric import inertia_coefficients
from ffsms_drake.model.parameters import FFSMSParameters

PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
# delta_p = psi_j - psi_i = q_{i+1} + ... + q_j for pair p = (i, j).
M_DELTA = np.array([[1.0 if i < k + 1 <= j else 0.0 for k in range(3)] for (i, j) in PAIRS])
S = np.tril(np.ones((4, 4)))


@functools.lru_cache(maxsize=256)
def _maps(params: FFSMSParameters):
    alpha = inertia_coefficients(params)
    h0 = (S.T @ np.diag(np.diag(alpha)) @ S).ravel()
    Pc = np.zeros((16, len(PAIRS)))
    for p, (i, j) in enumerate(PAIRS):
        E = np.zeros((4, 4))
        E[i, j] = E[j, i] = alpha[i, j]
        Pc[:, p] = (S.T @ E @ S).ravel()
    # PcM[p, k*16 + j] = Pc[j, p] M[p, k]: the derivative map, so dH* costs one product
    PcM = (Pc.T[:, None, :] * M_DELTA[:, :, None]).reshape(len(PAIRS), 48)
    return h0, Pc, PcM


def generalized_inertia_and_derivatives(params: FFSMSParameters, q):
    """(H*, dH*) at q: H* (4x4, kg m^2) of Eq. (2-48) in [theta0, q1, q2, q3] and
    dH*[k] = dH*/dq_k (3x4x4)."""
    h0, Pc, PcM = _maps(params)
    delta = M_DELTA @ q
    Hs = (h0 + Pc @ np.cos(delta)).reshape(4, 4)
    # dH*/dq_k = -sum_p Pc[:, p] sin(delta_p) M[p, k]: one contraction with the precomputed Pc M
    dHs = -(np.sin(delta) @ PcM).reshape(3, 4, 4)
    return Hs, dHs


def generalized_inertia_row0(params: FFSMSParameters, q):
    """(0D, 0Dq): the first row of H*, i.e. the momentum terms of Eq. (2-29), kg m^2."""
    h0, Pc, _ = _maps(params)
    row = h0[:4] + Pc[:4] @ np.cos(M_DELTA @ q)
    return row[0], row[1:]
