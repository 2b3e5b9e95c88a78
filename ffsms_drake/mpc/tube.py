"""A robust (tube) MPC on the per-axis error model: constraint tightening with an ancillary LQR.

The model (per axis, as ``ffsms_drake.mpc.discrete_laguerre``)
-------------------------------------------------------------
The law commands x'' = x_d'' + K_D e' + K_P e + u_MPC, so the error obeys

    e'' = -K_D e' - K_P e - u + w,

w the model's acceleration error (``ffsms_drake.mpc.disturbance_set``). With u held over each
sample (zero-order hold) the exact sampled model on x_m = [e, e'] is

    x_m(k+1) = A_m x_m(k) + B_m u(k) + d_k,   d_k = int_0^dt e^{A_c (dt - s)} b w(t_k + s) ds,

b = [0, 1]^T, and Wang's incremental form X = [Delta e, Delta e', e] (``augment_discrete``) is

    X(k+1) = A X(k) + B Delta u(k) + G Delta d_k,   G = [I_2; C_m],   Delta d_k = d_k - d_{k-1}.

A constant w gives Delta d = 0 (integral action); what remains is the CHANGE of w per sample.
With w held over a sample, Delta d_k = -B_m Delta w_k, i.e. the disturbance enters X through
E = -B.

The disturbance set
-------------------
|w(t)| <= w_bar over the first sample and |w(t + dt) - w(t)| <= delta_bar for all t. The controller's
memory takes the plant at rest before t = 0 (d_{-1} = 0), so the first increment is d_0 itself:

    Delta d_0 in W = { int_0^dt e^{A_c (dt-s)} b v(s) ds : |v(s)| <= w_bar },
    Delta d_k in D = { the same with |v(s)| <= delta_bar },  k >= 1.

The support of G W in a direction g (what the tightening needs) is
h_W(g) = w_bar int_0^dt |g^T G e^{A_c s} b| ds, evaluated by a 64-node midpoint rule; it is
w_bar |g^T E| whenever the integrand keeps its sign over the sample (the usual case), which is
what a piecewise-constant (ZOH) disturbance attains.

The tube (constraint tightening; Chisci, Rossiter & Zappa, Automatica 37 (2001) 1019-1028)
-----------------------------------------------------------------------------------------
The input is Delta u = -K X + c with K the discrete LQR of (A, B, C^T C, r) (the limit of the
discrete Laguerre design with the same weights), A_K = A - B K. The MPC predicts from the
MEASURED state with the nominal model: X^(i) = A_K^i X + sum_{l < min(i, Nc)} A_K^(i-1-l) B c_l,
c_l = 0 for l >= Nc. The true state differs from the prediction by sum_l A_K^(i-1-l) G Delta d,
so |e(k+i)| <= e_max for every disturbance in the set if

    |C X^(i)| <= e_max - t_i,   t_i = sum_{j=0}^{i-1} h_D(C A_K^j),                     (k >= 1)
    |C X^(i)| <= e_max - t0_i,  t0_i = h_W(C A_K^(i-1)) + sum_{j=0}^{i-2} h_D(C A_K^j), (k = 0)

t_i nondecreasing to t_inf = sum_j h_D(C A_K^j), the support in direction C of the minimal robust
positively invariant set of the ancillary loop. The shifted plan (c_1 .. c_{Nc-1}, 0) meets the
next sample's tightened rows for every disturbance in the set (t_{i+1} - h_D(C A_K^i) = t_i, and
t0_{i+1} - h_W(C A_K^i) = t_i from k = 0 to k = 1), so a feasible QP stays feasible: recursive
feasibility, hence |e(t_k)| <= e_max at every sample. The rows run to i = n_rows, beyond which the
c = 0 continuation is implied by the rows kept (the terminal set; ``_rows_needed``). e_max <= the
largest tightening gives an empty set: ValueError.

Cost ("lqr", the default): J = (r + B^T P B) sum c_i^2, which is exactly the increase of the LQR
cost sum e^2 + r Delta u^2 over the ancillary law's (Rossiter, Kouvaritakis & Rice 1998; P the
Riccati solution): c = 0 and Delta u = -K X whenever no row binds. From rest with e_max above the
tightening the rows then never bind (the ancillary loop's own tube lies inside the constraint), so
this MPC is its ancillary law. Cost "effort": J = sum_{i<Nc} Delta u^(i)^2, whose unconstrained
answer is Delta u = 0 (the PD law alone, u held): the MPC acts only when the error constraint asks
it to, which is where the tube and the nominal MPC differ (docs/tube-mpc.md).

Units: e in the axis' unit (m or rad), u in that unit per s^2, dt in s, k counts samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.discrete_laguerre import augment_discrete, discrete_lqr, error_model_discrete
from ffsms_drake.mpc.qp import QPResult, hildreth

__all__ = ["COSTS", "TubeMPCDesign", "TubeStep", "design_tube_mpc", "solve_tube_step", "support_sequence"]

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


@dataclass(frozen=True)
class TubeStep:
    """One sample's answer: Delta u, c, and how it was found.

    status: "unconstrained" (no row violated, no QP), "solved", "feasible" (Hildreth stopped on
    its sweep limit with an answer that meets every row: kept), or "fallback" (no answer meeting
    the rows: c = 0, the ancillary law); iterations: Hildreth sweeps (0 without a QP).
    """

    du: float
    c: np.ndarray
    status: str
    iterations: int
    qp: QPResult | None


def support_sequence(A_K, G, A_c, b, dt, n, scale=1.0) -> np.ndarray:
    """h_j = scale int_0^dt |C A_K^j G e^{A_c s} b| ds, j = 0 .. n-1 (C = [0, 0, 1]).

    The support of C A_K^j G {int e^{A_c (dt-s)} b v(s) ds : |v| <= scale} (module docstring),
    by a midpoint rule with ``_NODES`` nodes.
    """
    s = (np.arange(_NODES) + 0.5) * (dt / _NODES)
    Xi = np.stack([scipy.linalg.expm(A_c * si) @ b for si in s], axis=1)  # (2, nodes)
    GXi = G @ Xi  # (3, nodes)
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


def solve_tube_step(design: TubeMPCDesign, X, u_prev: float = 0.0, *, first: bool = False,
                    tol: float = 1e-10, max_iter: int = 100) -> TubeStep:
    """Delta u at the measured X = [Delta e, Delta e', e] (module docstring).

    The unconstrained c = -F_unc X (0 with the default cost) is kept when it meets every row
    (no QP). Otherwise the QP min c^T H c + 2 c^T F X subject to the rows is solved by constraint
    generation: starting from the most violated row, the QP on the rows gathered so far is solved
    by Hildreth's procedure (``ffsms_drake.mpc.qp.hildreth``, at most ``max_iter`` sweeps), then the
    most violated remaining row joins, until none is (a subset's optimum that meets every row is
    the full QP's). Consecutive rows of a 1 ms prediction are nearly parallel, which makes Hildreth's
    dual ill-conditioned: when its answer stalls (a row of the subset still violated), the subset QP
    is solved exactly as a least-distance program (``_ldp_qp``). A plan meeting every row is all the
    guarantee needs, so a not-converged answer that meets them is kept ("feasible"). No such plan:
    c = 0, the ancillary law ("fallback").

    Args:
        design: the axis' design; X: (3,); u_prev: u(k-1) (for u_max rows);
        first: True at the first sample (the w_bar margins);
        tol, max_iter: Hildreth's tolerance and sweep limit.
    """
    d = design
    X = np.asarray(X, float)
    Nc = d.horizon
    c = -(d.F_unc @ X) if d.cost != "lqr" else np.zeros(Nc)
    du0 = float(-d.K @ X + c[0])
    if not _violates(d, X, c, u_prev, first):  # the common sample: no row binds, no QP
        return TubeStep(du0, c, "unconstrained", 0, None)
    A_rows, b_rows = _rows(d, X, u_prev, first)
    f = d.F @ X
    # accepted violation: a tenth of the rounding margin the tube's rows keep (``_ROUNDING``); the
    # nominal MPC keeps none, and accepts only rounding
    scale = (0.1 * _ROUNDING if d.tighten else 1e-12) * _row_scale(d, A_rows.shape[0])
    # constraint generation, one row at a time: consecutive rows of a 1 ms sampled prediction are
    # nearly parallel, and Hildreth's dual sweeps crawl on many of them at once; the few rows that
    # end up active are found by adding the most violated row until none is (a subset's optimum
    # that meets every row is the full QP's optimum)
    active = [int(np.argmax(A_rows @ c - b_rows))]
    iterations = 0
    result = None
    exact = False  # True once Hildreth stalled: the subset QPs are solved exactly (``_ldp_qp``)
    for _ in range(max(50, 4 * Nc)):
        if exact:
            result = _ldp_qp(d, f, A_rows[active], b_rows[active])
            if not result.converged:
                break
        else:
            result = hildreth(d.H, f, A_rows[active], b_rows[active], tol=tol, max_iter=max_iter,
                              E_inv=d.H_inv)
        iterations += max(result.iterations, 0)
        eta = result.eta
        if not np.all(np.isfinite(eta)):
            break
        viol = A_rows @ eta - b_rows
        if not exact and np.max(viol - scale) > 0.0:
            # Hildreth's dual crawls on nearly parallel rows: solve the KKT system of the rows it
            # found active exactly and keep that answer if it is feasible with lam >= 0
            eta = _polish(d, f, A_rows[active], b_rows[active], eta, result.lam)
            viol = A_rows @ eta - b_rows
        worst = int(np.argmax(viol - scale))
        if viol[worst] <= scale[worst]:
            # every row met: the guarantee needs a feasible plan, not the optimal one, so a
            # Hildreth answer that stopped on its sweep limit (nearly parallel rows make its dual
            # ill-conditioned) is kept when it meets them ("feasible", counted as not converged)
            c = eta
            status = "solved" if result.converged else "feasible"
            return TubeStep(float(-d.K @ X + c[0]), c, status, iterations, result)
        if worst in active:  # the row is in and still violated: Hildreth stalled on this subset
            if exact:
                break
            exact = True
            continue
        active.append(worst)
    return TubeStep(float(-d.K @ X), np.zeros(Nc), "fallback", iterations, result)


def _ldp_qp(d: TubeMPCDesign, f, A, b) -> QPResult:
    """min 1/2 c^T H c + f^T c subject to A c <= b, exactly, as a least-distance program.

    With H = R^T R and z = R c + R^-T f the problem is min |z| subject to G z >= h,
    G = -A R^-1, h = -(b + A H^-1 f), which Lawson & Hanson (Solving Least Squares Problems, 1974,
    Chapter 23) solve by one non-negative least-squares problem: u = argmin_{u >= 0}
    |[G^T; h^T] u - e_{n+1}|, r the residual, z = -r[:n] / r[n] (r = 0: infeasible). Used when
    Hildreth's sweeps stall on nearly parallel rows; SciPy's NNLS is an active-set method, exact to
    rounding.
    """
    n = d.horizon
    Rinv = d.R_inv
    G = -A @ Rinv
    h = -(b + A @ (d.H_inv @ f))
    Emat = np.vstack([G.T, h[None, :]])
    F = np.zeros(n + 1)
    F[n] = 1.0
    try:
        u, _ = scipy.optimize.nnls(Emat, F, maxiter=50 * (A.shape[0] + n))
    except RuntimeError:
        return QPResult(np.zeros(n), np.zeros(A.shape[0]), 0, False, "max_iterations", "nnls")
    r = Emat @ u - F
    if not abs(r[n]) > 1e-300:
        return QPResult(np.zeros(n), np.zeros(A.shape[0]), 0, False, "infeasible", "nnls")
    z = -r[:n] / r[n]
    c = Rinv @ (z - Rinv.T @ f)  # c = R^-1 (z - R^-T f)
    lam = u / abs(r[n])  # the multipliers, up to the LDP's scaling
    return QPResult(c, lam, 1, True, "solved", "nnls")


def _polish(d: TubeMPCDesign, f, A_act, b_act, eta, lam):
    """The equality-constrained optimum on the rows with lam > 0 (or ``eta`` if it fails)."""
    S = np.flatnonzero(lam > 0.0)
    if S.size == 0:
        return eta
    n = d.horizon
    K = np.zeros((n + S.size, n + S.size))
    K[:n, :n] = 2.0 * d.H  # J = c^T H c + 2 c^T F X: gradient 2 H c + 2 f
    K[:n, n:] = A_act[S].T
    K[n:, :n] = A_act[S]
    rhs = np.concatenate([-2.0 * f, b_act[S]])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    if not np.all(np.isfinite(sol)) or np.any(sol[n:] < 0.0):
        return eta
    return sol[:n]


def _violates(d: TubeMPCDesign, X, c, u_prev, first) -> bool:
    """Whether the perturbations c violate a row at X (without forming the rows)."""
    if d.e_max is not None:
        pred = d.free @ X
        if d.cost != "lqr":
            pred = pred + d.forced @ c
        bound = d.e_max * (1.0 - _rounding(d)) - (d.margins_first if first else d.margins)
        if np.any(np.abs(pred) > bound):
            return True
    if d.u_max is not None:
        pred = u_prev + d.u_free @ X + d.u_forced @ c
        bound = d.u_max * (1.0 - _rounding(d)) - (d.u_margins_first if first else d.u_margins)
        if np.any(np.abs(pred) > bound):
            return True
    return False


def _rounding(d: TubeMPCDesign) -> float:
    """The fraction of the limit the rows keep free: ``_ROUNDING`` for the tube, 0 for the nominal."""
    return _ROUNDING if d.tighten else 0.0


def _row_scale(d: TubeMPCDesign, n):
    """Per row, the limit it derives from (e_max or u_max), in the order ``_rows`` stacks them."""
    parts = []
    if d.e_max is not None:
        parts.append(np.full(2 * d.n_rows, d.e_max))
    if d.u_max is not None:
        parts.append(np.full(2 * d.horizon, d.u_max))
    out = np.concatenate(parts)
    assert out.size == n
    return out


def _rows(d: TubeMPCDesign, X, u_prev, first):
    """(A_cons, b) of the rows on c at the state X, or (None, None) without any."""
    mats, bs = [], []
    if d.e_max is not None:
        margin = d.margins_first if first else d.margins
        fe = d.free @ X
        bound = d.e_max * (1.0 - _rounding(d)) - margin
        mats += [d.forced, -d.forced]
        bs += [bound - fe, bound + fe]
    if d.u_max is not None:
        margin = d.u_margins_first if first else d.u_margins
        fu = u_prev + d.u_free @ X
        bound = d.u_max * (1.0 - _rounding(d)) - margin
        mats += [d.u_forced, -d.u_forced]
        bs += [bound - fu, bound + fu]
    if not mats:
        return None, None
    return np.vstack(mats), np.concatenate(bs)
