"""Discrete-time Laguerre MPC: Liuping Wang, *Model Predictive Control System Design and
Implementation Using MATLAB* (Springer, 2009), Chapter 3.

This is the sampled-data counterpart of the thesis's continuous-time design
(``ffsms_drake.mpc.design``, Wang Chapter 6). Wang's symbols are kept: a, N, Np, A_l, L(k),
eta, phi(m), Omega, Psi, R_L, K_mpc.

The discrete Laguerre network (Wang Chapter 3, her MATLAB function ``lagd``)
-----------------------------------------------------------------------------
For a pole 0 <= a < 1 and N terms, with beta = 1 - a^2, the vector L(k) = [l_1(k) ... l_N(k)]^T of
the first N discrete Laguerre functions obeys

    L(k + 1) = A_l L(k),   L(0) = sqrt(beta) [1, -a, a^2, ..., (-a)^(N-1)]^T,

with A_l lower triangular Toeplitz: a on the diagonal and (-a)^(i-j-1) beta below it (row i,
column j, i > j). The functions are orthonormal over k = 0, 1, 2, ...:
sum_k L(k) L(k)^T = I, which is the identity A_l A_l^T + L(0) L(0)^T = I (``network_gram``).
With a = 0 the functions are unit pulses, l_j(k) = 1 for k = j - 1 only, and the design below
is Wang's Chapter 1 DMPC with control horizon Nc = N.

The design (Wang Chapter 3, her MATLAB function ``dmpc``)
---------------------------------------------------------
The design works on the discrete model it is given,

    x(k + 1) = A x(k) + B v(k),

and parameterises that model's input: each input j is v_j(k_i + k) = L_j(k)^T eta_j, with its
own pole a_j and N_j terms, eta = [eta_1; ...; eta_m] (sum N_j entries). On Wang's augmented
model x = [Delta x_m; y] (``augment_discrete``) the input v is the control increment Delta u,
exactly as in her Chapter 3; on a plain model v is the control u itself. Nothing in the
formulas depends on which. The prediction is

    x(k_i + m | k_i) = A^m x(k_i) + phi(m)^T eta,
    phi(m)^T = sum_{i=0}^{m-1} A^(m-i-1) B_L(i),   B_L(i) = [b_1 L_1(i)^T, ..., b_m L_m(i)^T],

and the cost

    J = sum_{m=1}^{Np} x(k_i + m | k_i)^T Q x(k_i + m | k_i) + eta^T R_L eta
      = eta^T Omega eta + 2 eta^T Psi x(k_i) + x(k_i)^T Gx x(k_i),
    Omega = sum_{m=1}^{Np} phi(m) Q phi(m)^T + R_L,   Psi = sum_{m=1}^{Np} phi(m) Q A^m,
    Gx = sum_{m=1}^{Np} (A^m)^T Q A^m,

is minimised by eta = -Omega^-1 Psi x(k_i). The receding-horizon law applies v(k_i) = L(0)^T eta,
i.e. v = -K x with K = L(0)^T Omega^-1 Psi (Wang's K_mpc), L(0)^T the m x (sum N_j) block
matrix whose row j holds L_j(0)^T.

R_L: Wang takes R diagonal and R_L = blockdiag(r_j I_Nj). Then, by orthonormality,
eta^T R_L eta = sum_{k >= 0} v(k)^T R v(k): the input weight runs over the whole future, the
state weight over Np samples. Here R may be any symmetric positive definite matrix: block (i, j)
of R_L is r_ij G_ij with the cross Gram G_ij = sum_k L_i(k) L_j(k)^T (the identity for i = j),
which keeps that identity, so J is the cost of DiscreteTimeLinearQuadraticRegulator(A, B, Q, R),
sum_{k >= 0} x(k)^T Q x(k) + v(k)^T R v(k), without its k = 0 state term (a constant), restricted
to inputs in the span of the Laguerre functions and with the state sum cut at Np. As N_j and
Np grow the span and the horizon fill out, and K tends to the discrete LQR gain of the same
(A, B, Q, R) (the limit Wang draws for her Laguerre DMPC; tests/mpc/test_discrete_laguerre.py
measures it). That is the comparison the tests make: same model, same Q and R.

Computation: the block matrix S = [[A, B_L(0)], [0, blockdiag(A_l1^T, ..., A_lm^T)]] has
S^m = [[A^m, phi(m)^T], [0, *]], so Omega - R_L, Psi and Gx are blocks of the finite Stein sum
sum_{m=1}^{Np} (S^m)^T blockdiag(Q, 0) S^m, formed with O(log Np) products by binary
doubling (``_stein_sum``) instead of Wang's Np-step loop (which the tests run as a check).

Constraints (Wang Chapter 3: her MATLAB function ``Mdu`` for Delta u, its cumulative sum for
u; solved by Hildreth's procedure, ``ffsms_drake.mpc.qp.hildreth``, as she does): with E = Omega and
f = Psi x(k_i) the QP is min 1/2 eta^T E eta + eta^T f subject to A_cons eta <= b (the same
minimiser as J). The rows are linear in eta:

* the model's input at the first samples, v(k_i + i) = L(i)^T eta (``input_constraints``;
  Delta u limits on Wang's augmented model);
* the control u(k_i + i) = u(k_i - 1) + sum_{j=0}^{i} L(j)^T eta on Wang's augmented model
  (``cumulative_input_constraints``; amplitude limits on u);
* any linear function of the predicted state, C x(k_i + m | k_i) = C A^m x(k_i) + C phi(m)^T eta
  (``state_constraints``; output limits).

The thesis's per-axis error model, discretised (``error_model_discrete``): e'' + K_D e' + K_P e
= -u_MPC on x_m = [e, e'] (``ffsms_drake.mpc.design.error_model``) with u_MPC held over each
sample (a zero-order hold, as the sampled controller delivers it) is, exactly,
x_m(k + 1) = A_d x_m(k) + B_d u(k) with [[A_d, B_d], [0, I]] = expm([[A_m, B_m], [0, 0]] Ts).
``error_model_discrete_design`` puts Wang's augmented model on it, x = [Delta e, Delta e', e],
v = Delta u, Q = C^T C (e weighted): the discrete counterpart of the thesis's continuous design
on [e', e'', e] with u' (an integrator in the loop in both).

Units: k counts samples; a is dimensionless; x and v in the units of the model at hand.
"""

from __future__ import annotations

from ffsms_drake.mpc.discrete_error_model import (
    augment_discrete,
    check_incremental_error_design,
    error_model_discrete,
    error_model_discrete_design,
)
from ffsms_drake.mpc.discrete_laguerre_design import (
    DiscreteLaguerreMPCDesign,
    design_discrete_laguerre_mpc,
    discrete_lqr,
    dominant_dlqr_pole,
)
from ffsms_drake.mpc.discrete_laguerre_network import (
    laguerre_functions,
    laguerre_network,
    network_gram,
)
from ffsms_drake.mpc.discrete_laguerre_qp import (
    cumulative_input_constraints,
    input_constraints,
    solve_constrained,
    state_constraints,
)

__all__ = [
    "DiscreteLaguerreMPCDesign",
    "augment_discrete",
    "check_incremental_error_design",
    "cumulative_input_constraints",
    "design_discrete_laguerre_mpc",
    "discrete_lqr",
    "dominant_dlqr_pole",
    "error_model_discrete",
    "error_model_discrete_design",
    "input_constraints",
    "laguerre_functions",
    "laguerre_network",
    "network_gram",
    "solve_constrained",
    "state_constraints",
]

