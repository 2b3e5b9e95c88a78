"""The tube MPC's disturbance set from the declared uncertainty (ffsms_drake.mpc.disturbance_set)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ffsms_drake.analysis.sampling import FACTOR_NAMES, FACTORS, apply_factors, sample_factors
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.dynamics import forward_dynamics
from ffsms_drake.model.kinematics import base_rate, inverse_kinematics, jacobian, jacobian_dot
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.mpc.disturbance_set import (
    EQ_5_15_RANGES,
    FACTOR_ORDER,
    _cartesian_path,
    disturbance_bounds,
    disturbance_series,
    parameter_pairs,
)
from ffsms_drake.planning.path_check import predict_cartesian_path
from ffsms_drake.planning.quintic import QuinticTrajectory

P = FFSMSParameters.nominal()
GAINS = ControlGains.pd()
DT = 1.0 / 1024.0
TRAJ = QuinticTrajectory.from_boundary(6.0, np.array([0.2675, 1.9220, np.radians(195.0)]),
                                       np.array([-2.0, 1.8, np.radians(170.0)]))


def test_ranges_are_eq_5_15s():
    assert FACTOR_ORDER == FACTOR_NAMES
    assert EQ_5_15_RANGES == tuple((f[3], f[4]) for f in FACTORS)


def test_path_is_predict_cartesian_paths():
    ts = np.linspace(0.0, 6.0, 601)
    Q, TH = _cartesian_path(ReducedModel.stack([P]), [P], TRAJ, ts, 0.0, 1)
    q0 = inverse_kinematics(P, TRAJ.evaluate(0.0)[0], 0.0, 1)
    ref = predict_cartesian_path(P, TRAJ, q0, 0.0, 6.0, n=601)
    np.testing.assert_allclose(Q[:, :, 0], ref.q, atol=1e-7)
    np.testing.assert_allclose(TH[:, 0], ref.theta0, atol=1e-7)


def test_perfect_model_without_torque_gives_no_disturbance():
    b = disturbance_bounds(P, "cartesian", TRAJ, GAINS, DT)
    assert b.n_pairs == 1
    assert np.all(b.w_bar < 1e-10) and np.all(b.delta_bar < 1e-12)


def test_cartesian_w_against_the_array_model():
    # w = x_d'' - x'' with x'' = J q'' + J' q' from kinematics and forward_dynamics, at one time
    model = apply_factors(P, sample_factors(0, 3))
    t = 2.7
    ts = np.linspace(0.0, t, 271)  # the series integrates the path on its own grid
    w0, Md, _ = disturbance_series([(model, P)], "cartesian", TRAJ, ts)
    Q, TH = _cartesian_path(ReducedModel.stack([P]), [P], TRAJ, ts, 0.0, 1)
    q, th = Q[-1, :, 0], TH[-1, 0]
    x, v, a = TRAJ.evaluate(t)
    qd = np.linalg.solve(jacobian(P, q, th), v)
    thd = base_rate(P, q, qd)
    m = ReducedModel(model)
    tau = np.array(m.cartesian_torque(m.jacobian_star_and_dot(q.tolist(), qd.tolist()), q.tolist(),
                                      qd.tolist(), th, thd, a.tolist(), v.tolist()))
    d = np.array([12.0, 6.0, 4.0])
    qdd = forward_dynamics(P, q, qd, tau + d)
    xdd = jacobian(P, q, th) @ qdd + jacobian_dot(P, q, qd, th, thd) @ qd
    np.testing.assert_allclose(w0[-1, 0] + Md[-1, 0] @ d, a - xdd, rtol=1e-9, atol=1e-12)


def test_joint_w_against_the_array_model():
    jt = QuinticTrajectory.from_boundary(2.0, np.radians([45.0, 110.0, 40.0]), np.radians([60.0, 90.0, 20.0]))
    model = apply_factors(P, sample_factors(0, 1))
    ts = np.array([0.0, 0.7])
    w0, Md, min_det = disturbance_series([(model, P)], "joint", jt, ts)
    q, qd, a = jt.evaluate(0.7)
    tau = np.array(ReducedModel(model).joint_torque(q.tolist(), qd.tolist(), a.tolist()))
    d = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(w0[1, 0] + Md[1, 0] @ d, a - forward_dynamics(P, q, qd, tau + d),
                               rtol=1e-9, atol=1e-12)
    assert np.isinf(min_det[0])


def test_torque_bound_is_the_worst_vertex():
    b = disturbance_bounds(P, "cartesian", TRAJ, GAINS, DT, torque_bound=(12.0, 6.0, 4.0), safety_factor=1.0)
    ts = np.linspace(0.0, 6.0, 601)
    w0, Md, _ = disturbance_series([(P, P)], "cartesian", TRAJ, ts)
    best = 0.0
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                w = w0[:, 0] + Md[:, 0] @ np.array([12.0 * sx, 6.0 * sy, 4.0 * sz])
                best = np.maximum(best, np.abs(w).max(axis=0))
    np.testing.assert_allclose(b.w_max, best, rtol=1e-12)
    assert np.all(b.w_bar > 0.9 * np.abs(Md[0, 0] @ np.array([12.0, 6.0, 4.0])).min())


def test_pairs_cover_model_and_plant_perturbed():
    pairs = parameter_pairs(P, parameter_ranges=EQ_5_15_RANGES, samples=4, seed=0)
    assert pairs[0] == (P, P)
    assert len(pairs) == 1 + 3 * (4 + 2 + 22)
    assert any(m != P and p == P for m, p in pairs) and any(m == P and p != P for m, p in pairs)
    assert parameter_pairs(P) == [(P, P)]


def test_s2_bound_covers_scenario_2_samples_and_is_fast():
    t0 = time.perf_counter()
    b = disturbance_bounds(P, "cartesian", TRAJ, GAINS, DT, parameter_ranges=EQ_5_15_RANGES, samples=100, seed=1)
    wall = time.perf_counter() - t0
    print(f"\nS2 bound (100 samples, {b.n_pairs} pairs, {b.n_excluded} excluded) in {wall:.2f} s: "
          f"w_bar {b.w_bar}, delta_bar {b.delta_bar}, w_max {b.w_max}")
    assert wall < 20.0  # about 2 s here
    ts = np.linspace(0.0, 6.0, 601)
    pairs = [(apply_factors(P, sample_factors(0, i)), P) for i in range(20)]  # the sweep's, unseen
    w0, _, min_det = disturbance_series(pairs, "cartesian", TRAJ, ts)
    ok = min_det >= 0.1
    assert np.all(np.abs(w0[:, ok]).max(axis=(0, 1)) <= b.w_max)
    assert np.all(np.abs(np.diff(w0[:, ok], axis=0)).max(axis=(0, 1)) * DT / (ts[1] - ts[0]) <= b.delta_bar)


@pytest.mark.parametrize("kw, name", [
    (dict(torque_bound=(1.0, -1.0, 0.0)), "torque_bound"),
    (dict(torque_bound=(1.0, 2.0)), "torque_bound"),
    (dict(parameter_spread=1.5), "parameter_spread"),
    (dict(parameter_ranges=((1.0, 0.9),) * 11), "parameter_ranges"),
    (dict(safety_factor=0.5), "safety_factor"),
    (dict(samples=-1, parameter_spread=0.1), "samples"),
    (dict(grid=2), "grid"),
    (dict(h_cm=1.0), "h_cm"),
])
def test_bad_arguments_name_the_argument(kw, name):
    with pytest.raises(ValueError, match=name) as exc:
        disturbance_bounds(P, "cartesian", TRAJ, GAINS, DT, **kw)
    assert "\n" not in str(exc.value)


def test_bad_space_and_dt():
    with pytest.raises(ValueError, match="space"):
        disturbance_bounds(P, "polar", TRAJ, GAINS, DT)
    with pytest.raises(ValueError, match="dt"):
        disturbance_bounds(P, "cartesian", TRAJ, GAINS, 0.0)
