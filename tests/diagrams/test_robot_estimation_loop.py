"""Estimation in the loop on robots from model files (issue #27): the EKF / UKF on a DiscreteArmModel.

The estimate logged at t_k is x_{k-1|k-1} (a step's logs precede the instant's updates), so
``estimate[every:]`` is compared with the truth rebuilt from the plant's noise-free output a sample
earlier. Short horizons: these check the wiring and the estimate, the physics is in
``tests/model/test_discrete_arm_model.py`` and the consistency in ``tests/scenarios/test_robot_consistency.py``.
"""

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.diagrams.controller_parts import discrete_model
from ffsms_drake.scenarios.robot import load_robot_scenario

TS = 1.0 / 256.0
VAR = 1e-8


def _with_filter(name, run="pid", kind="ekf", t_final=0.25, **estimator):
    """A shipped robot scenario's run with noise VAR and a filter at TS (the controller sampled there)."""
    cfg = load_robot_scenario(name).run_config(run, t_final=t_final)
    cfg.noise_variance, cfg.noise_sampling_interval = VAR, TS
    cfg.controller.sampling, cfg.controller.mpc.dt = "zoh", TS
    cfg.estimator.kind = kind
    for k, v in estimator.items():
        setattr(cfg.estimator, k, v)
    return cfg


def _estimate_errors(cfg, r):
    """|x_true (-) x_{k|k}| per sample (rows) in the error state, and the model."""
    model = discrete_model(cfg)
    every = int(round(TS / (r.t[1] - r.t[0])))
    truth = [model.state_from_measured(y) for y in r.measured[:-every:every]]
    est = r.estimate[every::every]
    return np.array([np.abs(model.minus(x, e)) for x, e in zip(truth, est)]), model


def test_a_spatial_joint_space_law_reads_the_joint_part_of_an_estimate_of_every_sensor():
    cfg = _with_filter("spatial7_joint", disturbance=False)
    cfg.disturbance = []
    diagram, h = build_loop(cfg)
    n = 7
    assert h["noise"].GetInputPort("measured").size() == 2 * n + 26  # every sensor, not the encoders alone
    assert h["estimator"].n_x == 3 + 2 * n and h["estimator"].n_s == 4 + 2 * n
    assert h["controller"].GetInputPort("measured").size() == 2 * n
    r = simulate(cfg)
    err, model = _estimate_errors(cfg, r)
    assert np.all(np.isfinite(err))
    # after the first samples the estimate sits closer to the truth than one sensor's sigma = 1e-4
    # (a raw signal strays 3e-4 over these 60 samples): measured 7.9e-5 at most, rates included
    assert err[5:].max() < 1e-4
    q = r.estimate[:, :4]
    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() < 1e-15  # the quaternion stays unit
    assert r.nis is not None and np.all(r.nis[8:] > 0.0)  # 0 until the second sample (4 log rows each)


def test_the_ukf_runs_on_the_spatial_s4_analogue_and_tracks():
    cfg = load_robot_scenario("spatial7_s4").run_config("pd_mpc", t_final=0.1)
    cfg.estimator.kind = "ukf"
    r = simulate(cfg)
    err, model = _estimate_errors(cfg, r)
    assert err[5:, :3 + model.n].max() < 1e-4  # measured 7.5e-5
    assert np.abs(r.error[:, :6]).max() < 1e-4  # the arm follows its path on the estimate: measured 1.5e-5


def test_a_disturbance_observer_on_a_planar_robot_learns_d_and_its_feedforward_cancels_it():
    """planar4_cartesian's constant joint torques (4.6, 1.9, 0.25, 0.015) N m, learned by an EKF whose
    state carries d (the thesis arm's observer of Eq. (5-5), for 4 joints)."""
    results = {}
    for ff in (False, True):
        cfg = _with_filter("planar4_cartesian", t_final=1.5, disturbance=True, feedforward=ff)
        cfg.noise_variance = 1e-10  # S1's sensors (a Kalman filter needs R > 0)
        results[ff] = simulate(cfg)
    d = np.asarray(cfg.disturbance)
    for r in results.values():
        assert r.estimate.shape[1] == 1 + 2 * 4 + 4
        assert np.all(np.abs(r.estimate[-1, -4:] - d) < 0.05 * np.abs(d))  # measured within 1.2 %
    late = slice(-128, None)
    e_raw, e_ff = (np.abs(results[ff].error[late, :3]).max() for ff in (False, True))
    assert e_ff < 0.2 * e_raw  # measured 58 times smaller


def test_a_linear_momentum_is_refused_with_an_estimator_in_one_line():
    cfg = _with_filter("spatial7_joint")
    cfg.momentum = [0.0, 0.0, 0.1, 0.5, 0.0, 0.0]
    with pytest.raises(ConfigError) as ei:
        cfg.validate()
    msg = str(ei.value)
    assert msg.startswith("momentum: ") and "\n" not in msg and "angular momentum only" in msg
    cfg.momentum = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0]  # angular momentum alone is the model's
    cfg.validate()


@pytest.mark.parametrize("initial_variance, overconfident", [(None, False), (VAR, True)],
                         ids=["first-measurement variance", "sigma^2 on the attitude too"])
def test_the_loops_first_estimates_on_the_spatial_robot_are_consistent(initial_variance, overconfident):
    """In the loop (spatial7_s4's EKF, 10 seeds, the first 6 samples): P0 is the first measurement's own
    variance, 4 sigma^2 on each axis of the attitude a normalized noisy quaternion gives; sigma^2 there
    instead makes the start overconfident."""
    from ffsms_drake.estimation import consistency as cons

    E = []
    for seed in range(10):
        cfg = load_robot_scenario("spatial7_s4").run_config("pid", t_final=6 * TS)
        cfg.noise_seed, cfg.estimator.initial_variance = seed, initial_variance
        r = simulate(cfg)
        model = discrete_model(cfg)
        every = int(round(TS / (r.t[1] - r.t[0])))
        truth = [model.state_from_measured(y) for y in r.measured[:-every:every]]
        P = r.covariance[every::every].reshape(-1, model.n_x, model.n_x)
        E.append([cons.nees(model.minus(x, e), p) for x, e, p in zip(truth, r.estimate[every::every], P)])
    te = cons.chi2_average_test(np.array(E), model.n_x)
    # measured: NEES 16.4 at the first sample against the upper bound 20.8 (22.2 with sigma^2), then 14-16
    assert (te.mean[0] > te.upper) == overconfident, (np.round(te.mean, 2), te.upper)
    if not overconfident:
        assert np.all(te.mean <= te.upper), (np.round(te.mean, 2), te.upper)
