"""The tube MPC's offline design: the sampled error model, the ancillary gain, the tube's supports.

``design_tube_mpc`` builds the frozen ``TubeMPCDesign`` (prediction matrices from the measured
state, the tightening margins t_i from ``support_sequence``, the terminal rows from
``_rows_needed``); ``ffsms_drake.mpc.tube`` gives the construction and its guarantee.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.discrete_error_model import augment_discrete, error_model_discrete
from ffsms_drake.mpc.discrete_laguerre_design import discrete_lqr

_NODES = 64  # midpoint nodes of the support integral over one sample
_MAX_ROWS = 200_000  # refuse designs whose terminal set needs more rows than this
# the rows keep this fraction of e_max (u_max) free, so that the solver's tolerance (a tenth of it)
# and rounding cannot push a worst-case trajectory, which rides the limit exactly, past it
_ROUNDING = 1e-7


@dataclass(frozen=True, eq=False)
class TubeMPCDesign:
    """One axis of the tube MPC (immutable; arrays read-only). Module docstring for the math.

    Attributes:
        A, B, C: the incremental model X = [Delta e, Delta e', e], input Delta u, output e.
        E: -B, the column a sample-held w enters X through; G = [I_2; C_m] for Delta d.
        K: (3,) the ancillary LQR gain, Delta u = -K X + c.
        A_K: A - B K.
        dt, kp, kd, r: sample period (s), the PD gains, the LQR weight on Delta u.
        cost: "lqr" or "effort" (``design_tube_mpc``).
        e_max: the error constraint (axis unit) or None (no constraint: the ancillary law).
        u_max: limit on |u| or None.
        w_bar, delta_bar: the disturbance set (module docstring), axis unit per s^2.
        tighten: False for the nominal MPC (no margins).
        horizon: Nc, the number of free perturbations c.
        n_rows: the output rows kept, i = 1 .. n_rows (the terminal set included).
        h_delta, h_first: supports h_D(C A_K^j), h_W(C A_K^j), j = 0 .. n_rows - 1.
        margins: t_i, i = 1 .. n_rows (k >= 1), zeros when tighten is False.
        margins_first: t0_i for the first sample (k = 0), zeros when tighten is False.
        t_inf: lim t_i (0 when not tightening). t_first_max: max_i t0_i.
        free: (n_rows, 3) rows C A_K^i; forced: (n_rows, Nc) the effect of c on e^(i).
        u_margins, u_free, u_forced: the same for u (rows of sum_l Delta u^(l), i = 0 .. Nc-1),
            None without u_max.
        H, F: the QP's Hessian and linear map: J = c^T H c + 2 c^T F X + const.
        H_inv: H^-1; R_inv: R^-1 of H = R^T R (Cholesky). F_unc: (Nc, 3) the unconstrained c = -F_unc X (zero for cost "lqr").
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    G: np.ndarray
    K: np.ndarray
    A_K: np.ndarray
    dt: float
    kp: float
    kd: float
    r: float
    cost: str
    e_max: float | None
    u_max: float | None
    w_bar: float
    delta_bar: float
    tighten: bool
    horizon: int
    n_rows: int
    h_delta: np.ndarray
    h_first: np.ndarray
    margins: np.ndarray
    margins_first: np.ndarray
    t_inf: float
    t_first_max: float
    free: np.ndarray
    forced: np.ndarray
    u_margins: np.ndarray | None
    u_margins_first: np.ndarray | None
    u_free: np.ndarray | None
    u_forced: np.ndarray | None
    H: np.ndarray
    F: np.ndarray
    H_inv: np.ndarray
    R_inv: np.ndarray
    F_unc: np.ndarray

    @property
    def Ts(self) -> float:
        """The sample period (s), as the Laguerre designs name it."""
        return self.dt

    def predict_errors(self, X, c) -> np.ndarray:
        """The nominal predictions e^(i), i = 1 .. n_rows, from X with perturbations c."""
        return self.free @ np.asarray(X, float) + self.forced @ np.asarray(c, float)


def _input_response(A_c, b, dt) -> np.ndarray:
    """e^{A_c s} b at the midpoint nodes s of [0, dt], (2, nodes): the same for every axis with the
    same gains, so computed once per (A_c, b, dt) (each expm costs ~3 ms; an arm of m axes asks m times)."""
    A_c, b = np.asarray(A_c, float), np.asarray(b, float)
    key = (A_c.tobytes(), A_c.shape, b.tobytes(), b.shape, float(dt))
    if key not in _RESPONSES:
        s = (np.arange(_NODES) + 0.5) * (dt / _NODES)
        Xi = np.stack([scipy.linalg.expm(A_c * si) @ b for si in s], axis=1)
        Xi.setflags(write=False)
        _RESPONSES[key] = Xi
    return _RESPONSES[key]


_RESPONSES: dict = {}


def support_sequence(A_K, G, A_c, b, dt, n, scale=1.0) -> np.ndarray:
    """h_j = scale int_0^dt |C A_K^j G e^{A_c s} b| ds, j = 0 .. n-1 (C = [0, 0, 1]).

    The support of C A_K^j G {int e^{A_c (dt-s)} b v(s) ds : |v| <= scale} (module docstring),
    by a midpoint rule with ``_NODES`` nodes.
    """
    GXi = G @ _input_response(A_c, b, dt)  # (3, nodes)
    out = np.empty(n)
    row = np.array([0.0, 0.0, 1.0])
    for j in range(n):
        out[j] = np.abs(row @ GXi).sum() * (dt / _NODES)
        row = row @ A_K
    return scale * out


def _rows_needed(A_K, Nc, e_max, t_sup):
    """Rows i = 1 .. N whose bounds imply |C X^(i)| <= e_max - t_sup for every i > N.

    Terminal set (Gilbert & Tan 1991, here with an explicit bound): after Nc samples the
    prediction is z = X^(Nc) under A_K. Rows i = Nc, Nc+s, Nc+2s bound [C; C A_K^s; C A_K^2s] z
    by e_max, so ||z||_inf <= r_z = ||O_s^-1||_inf e_max; then |C A_K^n z| <= ||C A_K^n||_1 r_z,
    and once that is <= e_max - t_sup over p consecutive n with ||A_K^p||_inf = gamma < 1, it is so
    for every later n (||C A_K^(n+p)||_1 <= ||C A_K^n||_1 gamma). Returns N (>= Nc + 2s).
    """
    b_inf = e_max - t_sup
    Cr = np.array([0.0, 0.0, 1.0])
    # p: a power with ||A_K^p||_inf < 1 (exists: A_K is stable)
    P, p = A_K.copy(), 1
    while np.abs(P).sum(axis=1).max() >= 0.999:
        P, p = P @ A_K, p + 1
        if p > _MAX_ROWS:
            raise ValueError("the ancillary loop contracts too slowly for a terminal set")
    norms = [1.0]  # ||C A_K^n||_1, n = 0, 1, ...
    row = Cr.copy()
    best = None
    rows_c = [Cr.copy()]
    n_max = _MAX_ROWS
    s_grid = sorted(set(int(v) for v in np.unique(np.geomspace(1, 2000, 40).astype(int))))
    for n in range(1, n_max):
        row = row @ A_K
        rows_c.append(row.copy())
        norms.append(np.abs(row).sum())
        if n >= 2 * s_grid[-1] + p and n % 256 == 0:
            break
    norms = np.array(norms)
    rows_c = np.array(rows_c)
    for s in s_grid:
        if 2 * s >= len(rows_c):
            break
        O = np.vstack([rows_c[0], rows_c[s], rows_c[2 * s]])
        try:
            r_z = np.abs(np.linalg.inv(O)).sum(axis=1).max() * e_max
        except np.linalg.LinAlgError:
            continue
        ok = norms * r_z <= b_inf
        # first n0 such that ok[n0 : n0 + p] all hold
        run = 0
        n0 = None
        for n in range(len(ok)):
            run = run + 1 if ok[n] else 0
            if run >= p:
                n0 = n - p + 1
                break
        if n0 is None:
            continue
        N = max(Nc + 2 * s, Nc + n0)
        if best is None or N < best:
            best = N
    if best is None:
        # extend the norm sequence: only reached for extremely slow loops or tiny margins
        raise ValueError(f"e_max={e_max!r} leaves too small a margin over the tube "
                         f"(e_max - t = {b_inf:.3g}) for a terminal set within {len(norms)} rows")
    return int(best)


COSTS = ("lqr", "effort")


def design_tube_mpc(kp, kd, dt, *, R, e_max, w_bar, delta_bar, horizon=20, tighten=True,
                    u_max=None, cost="lqr") -> TubeMPCDesign:
    """Design one axis of the tube MPC (module docstring).

    Args:
        kp, kd: the PD gains K_P (1/s^2), K_D (1/s).
        dt: sample period (s).
        R: weight on the control derivative in the continuous design's units (as
            ``error_model_discrete_design``): the LQR weight on Delta u is r = R / dt^2.
        e_max: |e| <= e_max (axis unit), or None for no constraint (the ancillary law alone).
        w_bar: bound of |w| (axis unit / s^2): the first sample's increment.
        delta_bar: bound of |w(t + dt) - w(t)|: every later increment.
        horizon: Nc, the number of free perturbations c (samples), >= 1.
        tighten: True: tube MPC; False: the nominal MPC (same rows, no margins).
        u_max: optional |u| <= u_max, tightened by the ancillary law's input response.
        cost: "lqr" (default): the LQR cost increase, c = 0 unless a row binds (the ancillary law);
            "effort": sum_{i<Nc} Delta u^(i)^2, Delta u = 0 (the PD law alone, u held) unless a
            row binds: the MPC then acts only to keep the error constraint.

    Raises:
        ValueError: naming the bad argument; "e_max" when e_max <= the tightening (empty set).
    """
    kp = positive("kp", kp)
    kd = positive("kd", kd)
    dt = positive("dt", dt)
    r = positive("R", R) / dt**2
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {COSTS}, got {cost!r}")
    for name, v in (("w_bar", w_bar), ("delta_bar", delta_bar)):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number >= 0, got {v!r}") from None
        if not (math.isfinite(f) and f >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    w_bar, delta_bar = float(w_bar), float(delta_bar)
    if e_max is not None:
        e_max = positive("e_max", e_max)
    if u_max is not None:
        u_max = positive("u_max", u_max)
    if isinstance(horizon, (bool, np.bool_)) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    if not isinstance(tighten, (bool, np.bool_)):
        raise ValueError(f"tighten must be True or False, got {tighten!r}")
    Nc, tighten = int(horizon), bool(tighten)

    A_m, B_m, C_m = error_model_discrete(kp, kd, dt)
    A, B, C = augment_discrete(A_m, B_m, C_m)
    G = np.vstack([np.eye(2), C_m])
    E = -B[:, 0].copy()
    K_mat, P = discrete_lqr(A, B, C.T @ C, r)
    K = np.asarray(K_mat, float).reshape(3)
    A_K = A - np.outer(B[:, 0], K)
    if np.max(np.abs(np.linalg.eigvals(A_K))) >= 1.0:
        raise ValueError("R gives an ancillary loop that is not stable")
    A_c = np.array([[0.0, 1.0], [-kp, -kd]])
    b_c = np.array([0.0, 1.0])

    # supports and the largest tightening, over a horizon long enough that the tail is negligible
    n_sum = 1024
    while True:
        h_unit = support_sequence(A_K, G, A_c, b_c, dt, n_sum)
        if h_unit[-1] <= 1e-12 * h_unit.sum() or n_sum >= _MAX_ROWS:
            break
        n_sum *= 2
    # tail beyond n_sum: geometric with the spectral radius (a bound up to the transient factor,
    # which the 1e-12 cut makes irrelevant)
    rho = float(np.max(np.abs(np.linalg.eigvals(A_K))))
    tail = h_unit[-1] * rho / (1.0 - rho)
    t_inf_unit = float(h_unit.sum() + tail)
    if tighten:
        t_inf = delta_bar * t_inf_unit
        t0_seq = w_bar * h_unit + delta_bar * np.concatenate([[0.0], np.cumsum(h_unit)[:-1]])
        t_first_max = float(max(t0_seq.max(), t_inf))
    else:
        t_inf = t_first_max = 0.0
    t_sup = max(t_inf, t_first_max)

    if e_max is not None:
        if e_max <= t_sup:
            raise ValueError(f"e_max={e_max:.6g} is not above the tube's tightening {t_sup:.6g}: "
                             "the tightened constraint set is empty")
        # the rows' own bound: e_max less the rounding margin the tube keeps (``_rows``)
        n_rows = _rows_needed(A_K, Nc, e_max * (1.0 - (_ROUNDING if tighten else 0.0)), t_sup)
    else:
        n_rows = Nc + 2

    # output rows i = 1 .. n_rows: e^(i) = C A_K^i X + sum_l C A_K^(i-1-l) B c_l
    Cr = np.array([0.0, 0.0, 1.0])
    free = np.empty((n_rows, 3))
    imp = np.empty(n_rows)  # C A_K^j B, j = 0 .. n_rows-1
    row = Cr.copy()
    for i in range(n_rows):
        imp[i] = row @ B[:, 0]
        row = row @ A_K
        free[i] = row
    forced = np.zeros((n_rows, Nc))
    for l in range(Nc):
        forced[l:, l] = imp[: n_rows - l]
    h_d = np.zeros(n_rows)
    h_w = np.zeros(n_rows)
    if tighten:
        m = min(n_rows, n_sum)
        h_d[:m] = delta_bar * h_unit[:m]
        h_w[:m] = w_bar * h_unit[:m]
        if n_rows > n_sum:
            h_more = support_sequence(A_K, G, A_c, b_c, dt, n_rows)
            h_d, h_w = delta_bar * h_more, w_bar * h_more
    margins = np.cumsum(h_d)  # t_i = sum_{j<i} h_D(C A_K^j)
    margins_first = h_w + np.concatenate([[0.0], margins[:-1]])

    # input rows: u(k+i) = u(k-1) + sum_{l<=i} Delta u^(l), i = 0 .. Nc-1, Delta u^(l) = -K X^(l) + c_l
    u_free = u_forced = u_margins = u_margins_first = None
    if u_max is not None:
        Xf = np.empty((Nc, 3, 3))  # A_K^l
        Xc = np.zeros((Nc, 3, Nc))  # dX^(l)/dc
        Pw = np.eye(3)
        for l in range(Nc):
            Xf[l] = Pw
            if l > 0:
                Xc[l] = A_K @ Xc[l - 1]
                Xc[l][:, l - 1] += B[:, 0]
            Pw = A_K @ Pw
        du_free = np.stack([-K @ Xf[l] for l in range(Nc)])
        du_forced = np.stack([-K @ Xc[l] + np.eye(Nc)[l] for l in range(Nc)])
        u_free = np.cumsum(du_free, axis=0)
        u_forced = np.cumsum(du_forced, axis=0)
        # the disturbance's effect on sum_{l<=i} Delta u^(l) = -K sum_{l<=i} (X^(l) - X^(l)_nominal)
        u_margins = np.zeros(Nc)
        u_margins_first = np.zeros(Nc)
        if tighten:
            s = (np.arange(_NODES) + 0.5) * (dt / _NODES)
            GXi = G @ np.stack([scipy.linalg.expm(A_c * si) @ b_c for si in s], axis=1)
            # effect of the increment entering at step j (0-based) on u(k+i): -K sum_{l=j+1}^{i} A_K^(l-1-j)
            S = np.zeros((3, 3))
            hs = np.zeros(Nc)
            Pw = np.eye(3)
            for n in range(Nc):  # hs[n] = support of -K sum_{m<n} A_K^m G
                hs[n] = np.abs(-K @ S @ GXi).sum() * (dt / _NODES)
                S = S + Pw
                Pw = A_K @ Pw
            for i in range(Nc):
                u_margins[i] = delta_bar * hs[: i + 1].sum()
                u_margins_first[i] = w_bar * hs[i] + delta_bar * hs[:i].sum()
            if u_max <= max(u_margins.max(), u_margins_first.max()):
                raise ValueError(f"u_max={u_max:.6g} is not above the input tightening "
                                 f"{max(u_margins.max(), u_margins_first.max()):.6g}")

    # the QP's cost J = c^T H c + 2 c^T F X + const
    if cost == "lqr":
        # J_LQR(plan) - J_LQR(c = 0) = (r + B^T P B) sum c_i^2 (Rossiter, Kouvaritakis & Rice 1998)
        H = float(r + B[:, 0] @ P @ B[:, 0]) * np.eye(Nc)
        F = np.zeros((Nc, 3))
    else:
        # sum_{i<Nc} Delta u^(i)^2 with Delta u^(i) = -K X^(i) + c_i = Mx[i] X + Mc[i] c
        Mx, Mc = np.zeros((Nc, 3)), np.zeros((Nc, Nc))
        Phi, Gam = np.eye(3), np.zeros((3, Nc))
        for i in range(Nc):
            Mx[i], Mc[i] = -K @ Phi, -K @ Gam
            Mc[i, i] += 1.0
            Gam = A_K @ Gam
            Gam[:, i] += B[:, 0]
            Phi = A_K @ Phi
        H = Mc.T @ Mc
        F = Mc.T @ Mx
        H = 0.5 * (H + H.T)
    H_inv = np.linalg.inv(H)
    H_inv = 0.5 * (H_inv + H_inv.T)
    R_inv = scipy.linalg.solve_triangular(scipy.linalg.cholesky(H), np.eye(Nc))  # H = R^T R
    F_unc = H_inv @ F

    arrays = dict(A=A, B=B, C=C, E=E, G=G, K=K, A_K=A_K, h_delta=h_d, h_first=h_w, margins=margins,
                  margins_first=margins_first, free=free, forced=forced, u_margins=u_margins,
                  u_margins_first=u_margins_first, u_free=u_free, u_forced=u_forced, H=H, F=F,
                  H_inv=H_inv, R_inv=R_inv, F_unc=F_unc)
    for v in arrays.values():
        if v is not None:
            v.setflags(write=False)
    return TubeMPCDesign(dt=dt, kp=kp, kd=kd, r=r, cost=cost, e_max=e_max, u_max=u_max, w_bar=w_bar,
                         delta_bar=delta_bar, tighten=tighten, horizon=Nc, n_rows=n_rows, t_inf=t_inf,
                         t_first_max=t_first_max, **arrays)
