"""MPC benchmark (issue 3): one Laguerre design, one Hildreth solve and one constrained sample.

Prints median wall times over repeated runs:

* ``design_laguerre_mpc`` for the FFSMS error model (n = 3, N = 10, Tp = 6 s);
  target 50 ms;
* ``hildreth`` on QPs with 6 constraints and 10 decision variables; target
  0.2 ms. Two kinds: a per-axis MPC QP (E = Omega, f = Psi x, input and output
  limit rows, all multiples of L0, one active) and random QPs with two
  of six constraints active. Each with and without the precomputed E^-1 that
  the controller passes;
* one constrained sample of one axis (both families active, the output rows
  binding) on the dual path (``DualStep``) and on the general path
  (``GeneralStep``), which the MPC system runs at every constrained sample.

    python benchmarks/bench_mpc.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_time  # noqa: E402

from ffsms_drake.control.gains import pd_gains  # noqa: E402
from ffsms_drake.mpc.constrained_step import DualStep, GeneralStep  # noqa: E402
from ffsms_drake.mpc.constraints import (  # noqa: E402
    error_output_constraints,
    input_amplitude_constraints,
    stack,
)
from ffsms_drake.mpc.design import augment, design_laguerre_mpc, error_model  # noqa: E402
from ffsms_drake.mpc.qp import hildreth  # noqa: E402

DT = 1.0 / 1024.0


def _per_call(fn, n_calls):
    def run():
        for _ in range(n_calls):
            fn()

    return run


def mpc_qp(design):
    """A 6-row, 10-variable QP of a per-axis controller (rows all multiples of L0).

    Input limits +-0.5 and the output limits +-1e-6 under two barrier times,
    with e just above its limit so that an output row is active.
    """
    x = np.array([1e-6, 0.0, 1.01e-6])
    A_cons, b = stack(
        input_amplitude_constraints(design.L0, DT, 0.0, -0.5, 0.5),
        error_output_constraints(design, x, x, DT, -1e-6, 1e-6, barrier_time=0.01),
        error_output_constraints(design, x, x, DT, -1e-6, 1e-6, barrier_time=0.02),
    )
    return design.Omega, design.Psi @ x, A_cons, b


def random_qp(rng):
    n, nc = 10, 6
    G = rng.standard_normal((n, n))
    E = G @ G.T + 0.1 * np.eye(n)
    A = rng.standard_normal((nc, n))
    eta = rng.standard_normal(n)
    lam = np.zeros(nc)
    lam[:2] = rng.uniform(0.1, 2.0, 2)
    b = A @ eta + rng.uniform(0.1, 1.0, nc)
    b[:2] = A[:2] @ eta
    return E, -E @ eta - A.T @ lam, A, b


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    A, B, C = augment(*error_model(*pd_gains(7.532, 0.7)))
    Q = C.T @ C
    d = design_laguerre_mpc(A, B, Q, 1e-6, 5.511, 10, 6.0)
    med, lo, hi = median_time(lambda: design_laguerre_mpc(A, B, Q, 1e-6, 5.511, 10, 6.0),
                              args.repeats)
    print(f"design_laguerre_mpc (n=3, N=10, Tp=6 s): median {med * 1e3:.3f} ms "
          f"(min {lo * 1e3:.3f}, max {hi * 1e3:.3f}); target 50 ms")

    rng = np.random.default_rng(0)
    cases = {"MPC QP (6 rows, 1 active)": [mpc_qp(d)] * 50}
    cases["random QPs (2 of 6 active)"] = [random_qp(rng) for _ in range(50)]
    n_calls = 200
    for name, qps in cases.items():
        E_invs = [np.linalg.inv(q[0]) for q in qps]
        its = [hildreth(*q).iterations for q in qps]
        for label, use_inv in (("E^-1 given", True), ("E^-1 computed", False)):
            k = [0]

            def one(qps=qps, E_invs=E_invs, use_inv=use_inv, k=k):
                i = k[0] % len(qps)
                k[0] += 1
                hildreth(*qps[i], E_inv=E_invs[i] if use_inv else None)

            med, lo, hi = median_time(_per_call(one, n_calls), args.repeats)
            print(f"hildreth, {name}, {label}: {med / n_calls * 1e3:.4f} ms per solve "
                  f"(mean of {n_calls} calls, median of {args.repeats} repeats; "
                  f"min {lo / n_calls * 1e3:.4f}, max {hi / n_calls * 1e3:.4f}); "
                  f"sweeps median {int(np.median(its))}, max {max(its)}; target 0.2 ms")
    r = hildreth(*cases["MPC QP (6 rows, 1 active)"][0])
    assert r.status == "solved", r.status

    x = (1e-6, 0.0, 1.01e-6)  # e just above its limit: the output rows bind
    udot_unc = -float(d.K[0] @ x)
    kw = dict(u_limits=(-0.5, 0.5), e_limits=(-1e-6, 1e-6), barrier_time=0.01)
    for label, step in (("dual path", DualStep(d, DT, **kw)), ("general path", GeneralStep(d, DT, **kw))):
        out = step.step(x, x, 0.0, udot_unc, True, True)
        assert out is not None and not out.fell_back

        def one(step=step):
            step.step(x, x, 0.0, udot_unc, True, True)

        med, lo, hi = median_time(_per_call(one, n_calls), args.repeats)
        print(f"constrained sample, {label}: {med / n_calls * 1e3:.4f} ms per sample "
              f"(min {lo / n_calls * 1e3:.4f}, max {hi / n_calls * 1e3:.4f}); {len(out.solves)} QP(s)")


if __name__ == "__main__":
    main()
