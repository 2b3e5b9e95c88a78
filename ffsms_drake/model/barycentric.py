"""Barycentric vectors of the planar FFSMS (Section 2.2, Eq. (2-3) to Eq. (2-10), Eq. (2-30)).

With the system CM at the origin, the CM of body k and the end-effector are

    rho_k = sum_i s[i, k] e_i,     r_E = sum_i s[i, E] e_i,

where e_i is the unit vector along body i (angle phi_i = theta0 + q1 + ... + qi)
and s[i, k] are constant signed lengths: the planar form of Eq. (2-5), the
barycentric vectors l*_i, c*_i, r*_i all lying along their own body. The
end-effector lengths s[:, E] are the constants (a, b, c, d) of Eq. (2-10), and
the kinetic energy of Eq. (2-46) is 1/2 sum_ij alpha_ij cos(phi_i - phi_j) phi_i' phi_j'
with alpha = I + sum_k m_k s[:, k] s[:, k]^T, the coefficients a_ij of Eq. (2-30).
"""

from __future__ import annotations

import functools

import numpy as np

from ffsms_drake.model.parameters import FFSMSParameters


@functools.lru_cache(maxsize=256)
def barycentric_lengths(params: FFSMSParameters) -> np.ndarray:
    """Signed lengths s[i, k] (4 x 5): body i's share of rho_k; column 4 is the end-effector.

    Derived from the CM positions measured from the base CM (Figure 2-1):
    L[0, k] = r0 for k >= 1, and for links i >= 1, L[i, k] = l_i for k = i and
    l_i + r_i for k > i; subtracting the system CM gives Eq. (2-5).
    """
    m = np.asarray(params.m)
    l_ = np.concatenate([[0.0], params.l])  # l_0 unused: the base has no inboard joint
    r = np.asarray(params.r)
    L = np.zeros((4, 5))
    L[0, 1:] = r[0]
    for i in range(1, 4):
        L[i, i] = l_[i]
        L[i, i + 1 :] = l_[i] + r[i]
    s = L - (L[:, :4] @ m)[:, None] / m.sum()  # Eq. (2-3) to Eq. (2-5): measured from the system CM
    s.setflags(write=False)
    return s


@functools.lru_cache(maxsize=256)
def end_effector_lengths(params: FFSMSParameters) -> np.ndarray:
    """The constants (a, b, c, d) of Eq. (2-10), m."""
    e = barycentric_lengths(params)[:, 4].copy()
    e.setflags(write=False)
    return e


@functools.lru_cache(maxsize=256)
def inertia_coefficients(params: FFSMSParameters) -> np.ndarray:
    """alpha (4 x 4), kg m^2: T = 1/2 sum_ij alpha_ij cos(phi_i - phi_j) phi_i' phi_j'.

    alpha_ij are the a_ij of Eq. (2-30), with alpha_03 = a m3 l3,
    alpha_13 = b m3 l3 and alpha_23 = c m3 l3 as in Eq. (2-29).
    """
    s = barycentric_lengths(params)[:, :4]
    m = np.asarray(params.m)
    alpha = np.diag(params.I) + (s * m[None, :]) @ s.T  # Eq. (2-27): D_ij
    alpha.setflags(write=False)
    return alpha


def abcd(params: FFSMSParameters) -> tuple:
    """(a, b, c, d) of Eq. (2-10) as floats, m."""
    return tuple(float(x) for x in end_effector_lengths(params))


def a_coefficients(params: FFSMSParameters) -> dict:
    """The closed forms a_00 ... a_33 of Eq. (2-30) (plus the a m3 l3 terms of Eq. (2-29)).

    Kept literally as printed, so the tests can check them against the
    barycentric derivation in :func:`inertia_coefficients`.
    """
    m0, m1, m2, m3 = params.m
    I0, I1, I2, I3 = params.I
    l1, l2, l3 = params.l
    r0, r1, r2, _ = params.r
    M = params.M
    a, b, c, _ = abcd(params)
    return {
        "a00": I0 + m0 * (m1 + m2 + m3) * r0**2 / M,
        "a01": m0 * r0 * (l1 * (m1 + m2 + m3) + r1 * (m2 + m3)) / M,
        "a02": m0 * r0 * (l2 * (m2 + m3) + r2 * m3) / M,
        "a03": a * m3 * l3,
        "a11": I1 + (m0 * m1 * l1**2 + m1 * (m2 + m3) * r1**2 + m0 * (m2 + m3) * (l1 + r1) ** 2) / M,
        "a12": (l1 * m0 + (m0 + m1) * r1) * (l2 * (m2 + m3) + m3 * r2) / M,
        "a13": b * m3 * l3,
        "a22": I2 + (m2 * m3 * r2**2 + m2 * (m0 + m1) * l2**2 + m3 * (m0 + m1) * (l2 + r2) ** 2) / M,
        "a23": c * m3 * l3,
        "a33": I3 + m3 * (m0 + m1 + m2) * l3**2 / M,
    }
