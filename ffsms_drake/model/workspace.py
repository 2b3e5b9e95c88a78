"""Dynamic singularities and the path-dependent / path-independent workspace (Section 2.3.2).

j*(q1, q2) (Eq. (2-39)) vanishes on the curves q2(q1) of Eq. (2-42). Along each
of the two branches, the distance R (Eq. (2-45)) of the link-3 barycenter from
the system CM sweeps an interval [R_min, R_max]; the union of the two annuli is
the Path Dependent Workspace (PDW), where a dynamic singularity may occur
depending on the path; the rest of the reachable region is the Path
Independent Workspace (PIW). R does not depend on theta0 or q3 (Eq. (2-44)).

With angular momentum h_CM != 0 (issue #18) the end-effector's inertial position is no longer a
function of q alone: theta0(t) = theta0(0) + int (h_CM - D_q q') / D dt (Eq. (2-28)) grows even
with the arm at rest. The annuli above still hold unchanged, because a change of theta0 at fixed
q turns the whole system rigidly about its CM and R depends on (q1, q2) only: the PIW and the PDW
are the same sets of radii for every h_CM. What h_CM changes is which configuration a path
through a given point passes (the attitude the base has reached there, now also a function of
time), so whether a Cartesian path meets a singularity is decided by integrating it with h
(``ffsms_drake.planning.path_check``), as for h_CM = 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ffsms_drake.model.barycentric import a_coefficients, abcd
from ffsms_drake.model.parameters import FFSMSParameters


def j_star_coefficients(params: FFSMSParameters, q1):
    """(k0, k1, k2) of Eq. (2-41): j* = k0 + k1 sin q2 + k2 cos q2 (Eq. (2-40)); q1 in rad."""
    a, b, c, _ = abcd(params)
    A = a_coefficients(params)
    q1 = np.asarray(q1, dtype=float)
    s1, c1, s21, c21 = np.sin(q1), np.cos(q1), np.sin(2 * q1), np.cos(2 * q1)
    k0 = b * (a * A["a22"] - c * A["a02"]) * s1
    k1 = (
        -(a * b * A["a02"] + a * c * A["a01"] - 2 * b * c * A["a00"]) / 2
        + c * (-a * A["a11"] + b * A["a01"]) * c1
        + a * (b * A["a02"] - c * A["a01"]) * c21 / 2
    )
    k2 = a * (b * A["a12"] - c * A["a11"]) * s1 + a * (b * A["a02"] - c * A["a01"]) * s21 / 2
    return k0, k1, k2


def singular_q2(params: FFSMSParameters, q1):
    """The two branches q2(q1) of Eq. (2-42) with j* = 0, rad, NaN where none exists.

    Written with phi = atan2(k2, k1) instead of the printed arctan(k2/k1) and
    cos(phi)/k1: both give j* = k0 + rho sin(q2 + phi), rho = hypot(k1, k2);
    atan2 keeps it valid for k1 < 0, where the printed form swaps the branches.
    Results are wrapped to (-pi, pi].
    """
    k0, k1, k2 = j_star_coefficients(params, q1)
    rho = np.hypot(k1, k2)
    phi = np.arctan2(k2, k1)  # Eq. (2-43)
    with np.errstate(invalid="ignore"):
        s = -k0 / rho
        asn = np.where(np.abs(s) <= 1.0, np.arcsin(np.clip(s, -1.0, 1.0)), np.nan)
    wrap = lambda x: np.pi - np.mod(np.pi - x, 2 * np.pi)  # noqa: E731 - to (-pi, pi]
    return wrap(asn - phi), wrap(np.pi - asn - phi)  # Eq. (2-42)


def barycenter_radius(params: FFSMSParameters, q1, q2):
    """R(q1, q2) of Eq. (2-45): distance of the link-3 barycenter from the system CM, m."""
    a, b, c, _ = abcd(params)
    q1, q2 = np.asarray(q1, float), np.asarray(q2, float)
    return np.sqrt(a**2 + b**2 + c**2 + 2 * a * b * np.cos(q1) + 2 * a * c * np.cos(q1 + q2)
                   + 2 * b * c * np.cos(q2))  # Eq. (2-45)


@dataclasses.dataclass(frozen=True)
class Workspace:
    """Radii (m) bounding the workspace of the link-3 barycenter.

    Attributes:
        reach: (R_min, R_max) of the whole reachable region.
        pdw: the annuli ((R_min, R_max) per branch of Eq. (2-42)) of the PDW.
    """

    reach: tuple
    pdw: tuple

    def in_pdw(self, R) -> np.ndarray:
        """True where radius R lies in the PDW."""
        R = np.asarray(R, float)
        return np.any([(R >= lo) & (R <= hi) for lo, hi in self.pdw], axis=0)

    def piw_intervals(self) -> list:
        """The reachable radii outside the PDW, as a list of (lo, hi)."""
        merged = []
        for lo, hi in sorted(self.pdw):
            if merged and lo <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
            else:
                merged.append((lo, hi))
        out, start = [], self.reach[0]
        for lo, hi in merged:
            if lo > start + 1e-9:
                out.append((start, lo))
            start = max(start, hi)
        if start < self.reach[1] - 1e-9:
            out.append((start, self.reach[1]))
        return out


def _branch_extrema(params, branch: int, n: int):
    from scipy.optimize import minimize_scalar  # here: 0.1 s of import that a file robot's loop never needs

    q1 = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    q2 = singular_q2(params, q1)[branch]
    R = barycenter_radius(params, q1, q2)
    ok = np.isfinite(R)
    if not ok.any():
        return None
    dq = 2 * np.pi / n

    def refine(i, sign):
        f = lambda x: sign * barycenter_radius(params, x, singular_q2(params, x)[branch])  # noqa: E731
        res = minimize_scalar(lambda x: np.nan_to_num(f(x), nan=np.inf),
                              bounds=(q1[i] - dq, q1[i] + dq), method="bounded",
                              options={"xatol": 1e-12})
        return sign * res.fun if np.isfinite(res.fun) else sign * f(q1[i])

    idx = np.flatnonzero(ok)
    lo = min(refine(idx[np.argmin(R[ok])], 1.0), R[ok].min())
    hi = max(refine(idx[np.argmax(R[ok])], -1.0), R[ok].max())
    return (float(lo), float(hi))


def workspace(params: FFSMSParameters, n: int = 7200) -> Workspace:
    """PDW annuli and reach of the link-3 barycenter, from q1 sampled on [0, 2 pi) and refined."""
    a, b, c, _ = abcd(params)
    longest = max(a, b, c)
    reach = (max(0.0, 2 * longest - (a + b + c)), a + b + c)
    pdw = tuple(e for e in (_branch_extrema(params, k, n) for k in (0, 1)) if e is not None)
    return Workspace(reach=reach, pdw=pdw)


def in_pdw(params: FFSMSParameters, q, ws: Workspace | None = None) -> bool:
    """Whether configuration q (rad) places the link-3 barycenter in the PDW."""
    ws = ws or workspace(params)
    return bool(ws.in_pdw(barycenter_radius(params, q[0], q[1])))
