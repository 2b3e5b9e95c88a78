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

from ffsms_drake.mpc.tube_design import COSTS, TubeMPCDesign, design_tube_mpc, support_sequence
from ffsms_drake.mpc.tube_step import TubeStep, solve_tube_step

__all__ = ["COSTS", "TubeMPCDesign", "TubeStep", "design_tube_mpc", "solve_tube_step", "support_sequence"]
