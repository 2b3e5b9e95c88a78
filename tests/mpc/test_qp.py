"""Hildreth's procedure (Eq. (3-38) to Eq. (3-43)) against OSQP and Clarabel through MathematicalProgram."""

import numpy as np
import pytest

from ffsms_drake.mpc.qp import active_set, dual_matrices, hildreth, solve_qp_mathprog

# Degenerate problems converge slowly under dual coordinate ascent; the cap is
# raised so that every problem of the set converges (the iteration counts are
# asserted below, not hidden).
MAX_ITER = 20000

KINDS = {
    # name: (count, strictly complementary)
    "generic": (40, True),
    "weakly_active": (30, False),
    "duplicate_rows": (30, True),
    "parallel_rows": (30, True),
    "dependent_rows": (30, True),
    "more_active_than_variables": (30, True),
    "siso_mpc_like": (30, True),
}


def _spd(rng, n):
    G = rng.standard_normal((n, n))
    return G @ G.T + 0.1 * np.eye(n)


def make_qp(rng, kind):
    """A feasible QP with a known solution eta* and active set.

    Built from the KKT conditions (Eq. (3-39)): pick eta*, the active rows and
    lam >= 0 on them, then f = -E eta* - A^T lam and b = A eta* (active) or
    A eta* + slack (inactive, slack >= 0.1).
    """
    n, nc = (3, 6) if kind == "more_active_than_variables" else (10, 6)
    E = _spd(rng, n)
    eta = rng.standard_normal(n)
    A = rng.standard_normal((nc, n))
    lam = np.zeros(nc)
    if kind == "generic":
        act = rng.choice(nc, rng.integers(0, 6), replace=False)
        lam[act] = rng.uniform(0.1, 2.0, act.size)
    elif kind == "weakly_active":
        act = rng.choice(nc, rng.integers(1, 6), replace=False)
        lam[act] = rng.uniform(0.1, 2.0, act.size)
        lam[act[0]] = 0.0  # active with a zero multiplier
    elif kind == "duplicate_rows":
        act = np.array([0, 1, 2])
        A[1] = A[0]
        lam[act] = rng.uniform(0.1, 2.0, 3)
    elif kind == "parallel_rows":
        act = np.array([0, 1, 3])
        A[1] = rng.uniform(0.5, 4.0) * A[0]
        A[2] = -A[0]  # the opposite side, inactive
        lam[act] = rng.uniform(0.1, 2.0, 3)
    elif kind == "dependent_rows":
        act = np.array([0, 1, 2, 4])
        A[2] = A[0] + rng.uniform(0.5, 2.0) * A[1]
        lam[act] = rng.uniform(0.1, 2.0, 4)
    elif kind == "more_active_than_variables":
        act = rng.choice(nc, rng.integers(4, 6), replace=False)
        lam[act] = rng.uniform(0.1, 2.0, act.size)
    elif kind == "siso_mpc_like":
        # every row a multiple of one vector, as in a per-axis MPC (rows c L0)
        l = rng.standard_normal(n)
        c = np.array([1.0, 3.0, -1.0, -2.0, 0.5, -0.7])
        A = c[:, None] * l[None, :]
        act = np.array([0, 1, 4])  # three upper bounds on l^T eta, one value
        lam[act] = rng.uniform(0.1, 2.0, 3)
    else:
        raise AssertionError(kind)
    b = A @ eta + rng.uniform(0.1, 1.0, nc)
    b[act] = A[act] @ eta
    f = -E @ eta - A.T @ lam
    return E, f, A, b, eta, set(act.tolist()), bool(np.all(lam == 0))


def _qp_set():
    rng = np.random.default_rng(20261214)
    out = []
    for kind, (count, strict) in KINDS.items():
        for _ in range(count):
            out.append((kind, strict) + make_qp(rng, kind))
    return out


QPS = _qp_set()


def test_the_random_set_has_at_least_200_problems_with_degenerate_ones():
    assert len(QPS) >= 200
    assert sum(1 for q in QPS if q[0] != "generic") >= 150


def _check_kkt(E, f, A, b, r):
    scale = 1.0 + np.abs(f).max() + np.abs(E).max() * np.abs(r.eta).max()
    assert np.abs(E @ r.eta + f + A.T @ r.lam).max() < 1e-7 * scale  # Eq. (3-39)
    assert (r.lam >= 0).all()
    assert (A @ r.eta - b).max() < 1e-7 * (1 + np.abs(b).max())
    assert np.abs(r.lam * (A @ r.eta - b)).max() < 1e-7 * scale


@pytest.mark.parametrize("idx", range(len(QPS)), ids=[f"{q[0]}-{i}" for i, q in enumerate(QPS)])
def test_hildreth_matches_osqp_and_clarabel(idx):
    kind, strict, E, f, A, b, eta_star, act, no_multiplier = QPS[idx]
    h = hildreth(E, f, A, b, max_iter=MAX_ITER)
    assert h.converged and h.solver == "hildreth"
    if not act:
        assert h.status == "unconstrained"
    elif not no_multiplier:
        assert h.status == "solved"
    # (a weakly active optimum with lam = 0 may pass the feasibility test of
    # the unconstrained optimum or miss it by rounding: either status is right)
    assert np.abs(h.eta - eta_star).max() < 1e-6
    assert set(active_set(A, b, h.eta).tolist()) == act
    _check_kkt(E, f, A, b, h)
    for s in ("osqp", "clarabel"):
        r = solve_qp_mathprog(E, f, A, b, solver=s)
        assert r.converged and r.status == "solved" and r.solver == s
        assert np.abs(r.eta - h.eta).max() < 1e-6, s
        assert set(active_set(A, b, r.eta).tolist()) == act, s
        # The raw answers agree too where strict complementarity holds; on
        # weakly active constraints the interior point (Clarabel) reaches only
        # ~1e-5 without the polishing step.
        if strict:
            raw = solve_qp_mathprog(E, f, A, b, solver=s, polish=False)
            assert np.abs(raw.eta - h.eta).max() < 1e-6, (s, "raw")
            assert set(active_set(A, b, raw.eta).tolist()) == act, (s, "raw")


def test_hildreth_iteration_counts_on_the_random_set():
    its = np.array([hildreth(*q[2:6], max_iter=MAX_ITER).iterations for q in QPS])
    # reported, and bounded so that a slower variant would show
    assert np.median(its) < 100
    assert its.max() < MAX_ITER


def test_nondegenerate_multipliers_agree_and_eq_3_38_holds():
    rng = np.random.default_rng(5)
    E = _spd(rng, 8)
    A = rng.standard_normal((3, 8))
    eta = rng.standard_normal(8)
    lam = np.array([0.5, 1.0, 1.5])
    b = A @ eta
    f = -E @ eta - A.T @ lam
    h = hildreth(E, f, A, b, max_iter=MAX_ITER)
    Ei = np.linalg.inv(E)
    lam_338 = -np.linalg.solve(A @ Ei @ A.T, b + A @ Ei @ f)  # Eq. (3-38), all active
    np.testing.assert_allclose(h.lam, lam_338, rtol=1e-8)
    np.testing.assert_allclose(h.lam, lam, rtol=1e-8)
    for s in ("osqp", "clarabel"):
        np.testing.assert_allclose(solve_qp_mathprog(E, f, A, b, solver=s).lam, lam, rtol=1e-5)


def test_feasible_unconstrained_optimum_is_returned_with_zero_iterations():
    rng = np.random.default_rng(1)
    E = _spd(rng, 5)
    f = rng.standard_normal(5)
    A = rng.standard_normal((4, 5))
    eta = -np.linalg.solve(E, f)
    b = A @ eta + 1.0
    r = hildreth(E, f, A, b)
    assert (r.iterations, r.converged, r.status) == (0, True, "unconstrained")
    np.testing.assert_allclose(r.eta, eta, rtol=1e-12)
    np.testing.assert_array_equal(r.lam, 0.0)
    r0 = hildreth(E, f, np.zeros((0, 5)), np.zeros(0))
    assert r0.iterations == 0 and r0.lam.shape == (0,)


def test_dual_matrices_give_eta_of_eq_3_38_from_the_multipliers():
    kind, strict, E, f, A, b, eta_star, act, _ = next(q for q in QPS if len(q[7]) >= 2)
    r = hildreth(E, f, A, b, max_iter=MAX_ITER)
    assert np.count_nonzero(r.lam) >= 2
    M, H, cn = dual_matrices(np.linalg.inv(E), A)
    eta_unc = -np.linalg.solve(E, f)
    np.testing.assert_allclose(eta_unc - M @ r.lam, r.eta, rtol=1e-10, atol=1e-12)  # Eq. (3-38)
    np.testing.assert_allclose(H, A @ np.linalg.solve(E, A.T), rtol=1e-10, atol=1e-12)  # Eq. (3-41)
    np.testing.assert_allclose(cn, np.linalg.norm(np.linalg.solve(E, A.T), axis=0), rtol=1e-10)


def _infeasible():
    E = np.eye(4)
    f = np.array([1.0, -2.0, 0.5, 0.0])
    A = np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    b = np.array([-1.0, -1.0, 3.0])  # x1 <= -1 and x1 >= 1
    return E, f, A, b


def test_infeasible_problem_is_reported_as_such_by_all_three():
    E, f, A, b = _infeasible()
    h = hildreth(E, f, A, b, max_iter=200)
    assert not h.converged and h.status == "infeasible"
    assert np.all(np.isfinite(h.eta)) and h.iterations == 200
    # the near-optimal answer: x1 between the two walls, the rest unconstrained
    assert abs(h.eta[0]) < 1.0 + 1e-9
    np.testing.assert_allclose(h.eta[1:], [2.0, -0.5, 0.0], atol=1e-9)
    for s in ("osqp", "clarabel"):
        r = solve_qp_mathprog(E, f, A, b, solver=s)
        assert not r.converged and r.status == "infeasible", (s, r.status)
        assert np.all(np.isnan(r.eta))  # never a value to act on


def test_slow_but_feasible_problem_is_not_called_infeasible():
    kind, strict, E, f, A, b, eta_star, act, _ = max(
        QPS, key=lambda q: hildreth(*q[2:6], max_iter=MAX_ITER).iterations
    )
    r = hildreth(E, f, A, b, max_iter=3)
    assert not r.converged and r.status == "max_iterations"


def _msd_qps():
    from ffsms_drake.scenarios import msd

    cfg = msd.load_config()
    rec = []

    def keep(t, axis, E, f, A, b, result):
        rec.append((E, f, A, b, result))

    msd.simulate(constrained=True, config=cfg, t_final=1.3, on_qp=keep)
    cfg.u_max = 50.0  # both families and the input-priority switch
    msd.simulate(constrained=True, config=cfg, t_final=1.3, on_qp=keep)
    return rec


def test_hildreth_matches_the_solvers_on_the_msd_qps():
    qps = _msd_qps()
    assert len(qps) > 100 and {q[2].shape[0] for q in qps} == {1, 2}
    worst = {"osqp": 0.0, "clarabel": 0.0}
    for E, f, A, b, h in qps:
        assert h.converged
        # every row is c_i l (one input): the answer is the projection of the
        # unconstrained optimum onto the interval of s = l^T eta, in closed form
        l = A[0] / np.linalg.norm(A[0])
        c = A @ l
        Ei_l = np.linalg.solve(E, l)
        eta_unc = -np.linalg.solve(E, f)
        s_unc = l @ eta_unc
        hi = min([bi / ci for bi, ci in zip(b, c) if ci > 0], default=np.inf)
        lo = max([bi / ci for bi, ci in zip(b, c) if ci < 0], default=-np.inf)
        s_star = min(max(s_unc, lo), hi)
        eta_exact = eta_unc - Ei_l * (s_unc - s_star) / (l @ Ei_l)
        assert np.abs(h.eta - eta_exact).max() < 1e-9 * (1 + np.abs(eta_exact).max())
        for s in worst:
            r = solve_qp_mathprog(E, f, A, b, solver=s)
            assert r.converged
            worst[s] = max(worst[s], np.abs(r.eta - h.eta).max())
            assert set(active_set(A, b, r.eta)) == set(active_set(A, b, h.eta))
    assert max(worst.values()) < 1e-6, worst


@pytest.mark.parametrize("args, match", [
    ((np.eye(2)[:1], np.zeros(2), np.zeros((0, 2)), np.zeros(0)), "E must be a non-empty square"),
    ((np.eye(2), np.zeros(3), np.zeros((0, 2)), np.zeros(0)), r"f must have shape \(2,\)"),
    ((np.eye(2), np.zeros(2), np.zeros((1, 3)), np.zeros(1)), r"A_cons must have shape"),
    ((np.eye(2), np.zeros(2), np.zeros((1, 2)), np.zeros(2)), r"b must have shape \(1,\)"),
])
def test_bad_shapes_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        hildreth(*args)
    with pytest.raises(ValueError, match=match):
        solve_qp_mathprog(*args)


def test_bad_solver_and_indefinite_E():
    with pytest.raises(ValueError, match="solver must be one of"):
        solve_qp_mathprog(np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), solver="gurobi")
    with pytest.raises(ValueError, match="E must be positive definite"):
        hildreth(-np.eye(2), np.zeros(2), np.ones((1, 2)), np.zeros(1))
