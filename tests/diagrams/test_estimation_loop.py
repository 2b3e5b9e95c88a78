"""State estimation in the closed loop (issue #19): configuration, ensembles and the loop itself.

The estimate logged at t_k is x_{k-1|k-1}: Drake publishes a step's logs before the discrete and
unrestricted updates of that instant, so ``estimate[1:]`` is compared with the truth at ``t[:-1]``
(the true state rebuilt from the plant's own, noise-free, measured output).
"""

import copy

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.diagrams.controller_config import (
    ConstraintsConfig,
    ControllerConfig,
    EstimatorConfig,
    MPCConfig,
)
from ffsms_drake.diagrams.ensemble import EnsembleError, check_ensemble, simulate_ensemble
from ffsms_drake.diagrams.loop_config import LoopConfig, load_loop_config
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.scenarios import estimation_study as es
from ffsms_drake.scenarios.scenario import load_scenario
from ffsms_drake.systems.discrete_laguerre_mpc import DiscreteLaguerreMPCController
from ffsms_drake.systems.estimators import KalmanEstimator

TS = 1.0 / 1024.0
S1_D = np.array([12.0, 6.0, 4.0])  # Eq. (5-5), N m


def _one_line_error(cfg, field):
    """The ConfigError of ``cfg.validate()``: one line, starting with ``field:``."""
    with pytest.raises(ConfigError) as ei:
        cfg.validate()
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(f"{field}: "), msg
    return msg


def _sampled(**kw):
    """A valid loop with an estimator: zoh at mpc.dt, noise so that R > 0 (kwargs override)."""
    base = dict(plant="analytic", controller=ControllerConfig(kind="pid", sampling="zoh"), noise_variance=1e-8,
                estimator=EstimatorConfig(kind="ekf"), t_final=0.1)
    base.update(kw)
    return LoopConfig(**base)


# -- configuration ----------------------------------------------------------------------------


def test_a_valid_estimator_configuration_passes_and_loads_from_yaml():
    _sampled().validate()
    _sampled(estimator=EstimatorConfig(kind="ukf", disturbance=True, feedforward=True)).validate()
    # R from measurement_variance: no noise needed
    _sampled(noise_variance=0.0, estimator=EstimatorConfig(kind="ekf", measurement_variance=1e-10)).validate()
    cfg = load_loop_config(data="""
plant: analytic
noise_variance: 1.0e-8
controller: {kind: pid, sampling: zoh}
estimator: {kind: ukf, disturbance: true, feedforward: true, sample_period: 0.0009765625}
""")
    assert (cfg.estimator.kind, cfg.estimator.disturbance, cfg.estimator.feedforward) == ("ukf", True, True)
    assert cfg.estimator_period() == TS


@pytest.mark.parametrize("cfg, field", [
    # an estimator with the continuous-time law
    (_sampled(controller=ControllerConfig(kind="pid", sampling="continuous")), "estimator"),
    (_sampled(controller=ControllerConfig(kind="pd_mpc", sampling="continuous")), "estimator"),
    # the estimator's period is not the controller's
    (_sampled(estimator=EstimatorConfig(kind="ekf", sample_period=1.0 / 512.0)), "estimator.sample_period"),
    (_sampled(noise_sampling_interval=1.0 / 2048.0), "estimator.sample_period"),
    (_sampled(controller=ControllerConfig(kind="pid", sampling="zoh", mpc=MPCConfig(dt=1.0 / 512.0))),
     "estimator.sample_period"),
    (_sampled(estimator=EstimatorConfig(kind="ekf", sample_period=-1.0)), "estimator.sample_period"),
    # R = 0: no noise and no measurement_variance
    (_sampled(noise_variance=0.0), "estimator.measurement_variance"),
    (_sampled(estimator=EstimatorConfig(kind="ukf", measurement_variance=0.0)), "estimator.measurement_variance"),
    # feed-forward without an estimated disturbance
    (_sampled(estimator=EstimatorConfig(kind="ekf", feedforward=True)), "estimator.feedforward"),
    (_sampled(estimator=EstimatorConfig(kind="none", disturbance=True, feedforward=True)), "estimator.feedforward"),
    # an unknown kind
    (_sampled(estimator=EstimatorConfig(kind="kalman")), "estimator.kind"),
    (_sampled(estimator=EstimatorConfig(kind="ekf", acceleration_std=0.0)), "estimator.acceleration_std"),
    (_sampled(estimator=EstimatorConfig(kind="ekf", initial_disturbance_std=float("nan"))),
     "estimator.initial_disturbance_std"),
    # the discrete MPC has no constraints yet
    (LoopConfig(plant="analytic", controller=ControllerConfig(
        kind="pd_dmpc", mpc=MPCConfig(constraints=ConstraintsConfig(input_max=[0.5, 0.5, 0.5])))),
     "controller.mpc.constraints"),
], ids=["continuous-pid", "continuous-pd_mpc", "period", "noise-period", "mpc-dt", "negative-period", "R0",
        "R0-explicit", "ff-no-d", "ff-no-estimator", "kind", "acceleration_std", "d-std", "dmpc-constraints"])
def test_bad_estimator_configurations_are_refused_in_one_line_naming_the_field(cfg, field):
    _one_line_error(cfg, field)


def test_messages_say_what_is_wrong():
    assert "controller.sampling: zoh" in _one_line_error(
        _sampled(controller=ControllerConfig(kind="pid")), "estimator")
    assert "must be one of none, ekf, ukf, got 'kalman'" in _one_line_error(
        _sampled(estimator=EstimatorConfig(kind="kalman")), "estimator.kind")
    assert "0.000976562 s, got 0.00195312 s" in _one_line_error(
        _sampled(estimator=EstimatorConfig(kind="ekf", sample_period=1.0 / 512.0)), "estimator.sample_period")
    assert "got 0.0" in _one_line_error(_sampled(noise_variance=0.0), "estimator.measurement_variance")


def test_build_refuses_what_validate_refuses():
    with pytest.raises(ConfigError, match=r"^estimator: needs controller.sampling: zoh"):
        build_loop(_sampled(controller=ControllerConfig(kind="pid")))


# -- ensembles --------------------------------------------------------------------------------


def test_ensembles_refuse_an_estimator_and_the_discrete_mpc():
    # valid as single runs (R from measurement_variance, no noise: the ensemble's noise check passes)
    est = LoopConfig(plant="analytic", controller=ControllerConfig(kind="pid", sampling="zoh"),
                           estimator=EstimatorConfig(kind="ekf", measurement_variance=1e-8), t_final=0.1)
    est.validate()
    with pytest.raises(EnsembleError, match=r"^estimator: ensembles run without a state estimator$"):
        check_ensemble([est, copy.deepcopy(est)])
    with pytest.raises(EnsembleError, match=r"^estimator: "):
        simulate_ensemble([est])
    dmpc = LoopConfig(plant="analytic", controller=ControllerConfig(kind="pd_dmpc"), t_final=0.1)
    dmpc.validate()
    with pytest.raises(EnsembleError, match=r"^controller.kind: .*not pd_dmpc$"):
        check_ensemble([dmpc])
    assert issubclass(EnsembleError, ConfigError)
    check_ensemble([LoopConfig(plant="analytic", t_final=0.1)])  # the plain loop is still accepted


# -- wiring -----------------------------------------------------------------------------------


def test_wiring_of_an_estimator_and_the_feed_forward():
    diagram, h = build_loop(_sampled(estimator=EstimatorConfig(kind="ukf", disturbance=True,
                                                                      feedforward=True)))
    est = h["estimator"]
    assert isinstance(est, KalmanEstimator) and est.n_x == 10 and est.Ts == TS
    assert est.update_event == "unrestricted"  # ready when the hold samples at t_k
    assert type(est.filter).__name__ == "UnscentedKalmanFilter"
    assert np.allclose(np.diag(h["estimator_P0"])[-3:], 20.0**2) and np.allclose(np.diag(h["estimator_P0"])[:7], 1e-8)
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"estimator", "disturbance_feedforward", "torque_with_feedforward", "torque_hold", "noise"} <= names
    assert h["log_estimate"] is not None and h["log_nis"] is not None and h["log_tau"] is not None
    _, h0 = build_loop(_sampled(estimator=EstimatorConfig(kind="none")))
    assert h0["estimator"] is None and "log_estimate" not in h0


# -- in the loop: S4 with PID ------------------------------------------------------------------


def _s4(run, estimator, noise, t_final=1.0):
    s4 = load_scenario("s4")
    cfg = s4.run_config(run, plant="analytic", t_final=t_final, noise_variance=noise)
    cfg.controller.sampling = "zoh"
    cfg.estimator.kind = estimator
    return cfg


def _truth(r):
    """The true state (theta0, q, q') at each logged time, from the plant's noise-free output."""
    m = DiscreteFFSMSModel(r.config.model_parameters(), TS)
    return np.array([m.state_from_measured(y) for y in r.measured])


def _total_variation(tau):
    return np.abs(np.diff(tau, axis=0)).sum(axis=0)


@pytest.fixture(scope="module")
def s4_pid():
    """S4, PID sampled at 1/1024 s, analytic plant, 1 s, noise 1e-8: raw, EKF, UKF (about 3 s)."""
    return {est: simulate(_s4("pid", est, 1e-8)) for est in ("none", "ekf", "ukf")}


def test_the_ekf_estimate_tracks_the_true_state_to_a_few_sigma(s4_pid):
    r = s4_pid["ekf"]
    n = len(r.t)
    assert r.estimate.shape == (n, 7) and r.covariance.shape == (n, 49) and r.nis.shape == (n, 1)
    x = _truth(r)
    sigma = 1e-4
    # the filter starts from its first noisy measurement (the prior x_{0|-1}, logged at t = 0)
    assert 0 < np.abs(r.estimate[0] - x[0]).max() < 5 * sigma
    e = r.estimate[1:] - x[:-1]  # x_{k|k} against x(t_k)
    P = r.covariance[1:].reshape(-1, 7, 7)
    assert np.allclose(P, np.transpose(P, (0, 2, 1)), rtol=0, atol=1e-20)
    sd = np.sqrt(np.einsum("kii->ki", P))
    z = e / sd
    assert np.abs(z).max() < 5.0, np.abs(z).max(axis=0)  # measured 2.4
    assert np.all(np.sqrt((z**2).mean(axis=0)) < 2.0)  # measured 0.4 to 1.4 per state
    # and it is far better than a raw reading: rms errors well below sigma (measured 0.02 to 0.17 sigma)
    assert np.all(np.sqrt((e[10:] ** 2).mean(axis=0)) < 0.3 * sigma)
    # the shift matters: the same estimate against the truth one sample later is tens of sigma off
    assert np.abs((r.estimate[:-1] - x[:-1]) / sd).max() > 10.0
    # NIS: chi2(14) on average; the default Q is a margin the exact analytic plant does not need,
    # so the filter is slightly conservative (measured mean 13.5; see tests/estimation/test_s4_consistency.py)
    assert 12.0 < r.nis[2:, 0].mean() < 15.0


def test_the_estimate_smooths_the_torque_by_more_than_ten(s4_pid):
    raw, ekf = _total_variation(s4_pid["none"].tau), _total_variation(s4_pid["ekf"].tau)
    ratio = raw / ekf
    assert np.all(ratio > 10.0), ratio  # measured 36, 37, 46
    # and the tracking is no worse than with the raw signals (measured 0.49 to 0.73 of them)
    assert np.all(np.abs(s4_pid["ekf"].error[:, :3]).max(axis=0) < np.abs(s4_pid["none"].error[:, :3]).max(axis=0))


def test_ekf_and_ukf_agree_in_the_loop(s4_pid):
    ekf, ukf = s4_pid["ekf"], s4_pid["ukf"]
    assert np.array_equal(ekf.t, ukf.t)
    assert np.abs(ekf.estimate - ukf.estimate).max() < 1e-7  # measured 7.7e-9 (sigma 1e-4)
    assert np.abs(ekf.tau - ukf.tau).max() < 1e-5 * np.abs(ekf.tau).max()  # measured 2.4e-4 of 50 N m
    assert np.allclose(np.abs(ekf.error[:, :3]).max(axis=0), np.abs(ukf.error[:, :3]).max(axis=0), rtol=1e-3)
    assert ekf.nis[2:].mean() == pytest.approx(ukf.nis[2:].mean(), rel=1e-4)


def test_pd_mpc_with_the_ekf_tracks_as_well_as_with_the_raw_signals():
    """Regression: an MPC updating with the estimator (both unrestricted) read x_{k-1|k-1}, the
    previous sample's estimate, and tracked x_d(t_k) - x_{k-1|k-1}: max |e_x| 2e-4 m; the MPC now
    updates with the hold. Measured (noise 1e-10, 1 s): 1.89e-6, 1.69e-6 m, 9.3e-7 rad with the EKF
    against 1.50e-6, 6.5e-7 m, 1.1e-6 rad raw; the EKF's start is its first measurement, whose
    rate error (sigma) it forgets only over the first tenths of a second."""
    raw, ekf = (simulate(_s4("pd_mpc", est, 1e-10)) for est in ("none", "ekf"))
    _, h = build_loop(_s4("pd_mpc", "ekf", 1e-10))
    assert h["mpc"] is not None and h["estimator"] is not None
    e_raw, e_ekf = (np.abs(r.error[:, :3]).max(axis=0) for r in (raw, ekf))
    assert np.all(e_ekf < 3e-6), (e_ekf, e_raw)  # the lagging MPC gave 2e-4 m
    assert np.all(e_ekf < 3 * e_raw), (e_ekf, e_raw)  # measured 1.26, 2.58, 0.83 of the raw loop's


# -- in the loop: S1's disturbance observer -----------------------------------------------------


@pytest.fixture(scope="module", params=["pid", "pd_mpc"])
def s1_observer(request):
    """S1 (d = (12, 6, 4) N m), analytic plant, 1 s, noise 1e-10, sampled: raw, the EKF observer,
    and the observer with its estimate fed forward."""
    s1 = load_scenario("s1")
    ctrl = es.controllers(s1)[request.param]
    runs = {}
    for label, est, ff in (("raw", "none", False), ("observer", "ekf", False), ("feedforward", "ekf", True)):
        runs[label] = simulate(es._config(s1, request.param, ctrl, plant="analytic", t_final=1.0,
                                          noise=es.OBSERVER_NOISE, estimator=est, disturbance=est != "none",
                                          feedforward=ff))
    return runs


def test_the_disturbance_observer_converges_to_the_constant_torques(s1_observer):
    for label in ("observer", "feedforward"):
        r = s1_observer[label]
        assert r.estimate.shape[1] == 10
        d_hat = r.estimate[-1, -3:]
        assert np.all(np.abs(d_hat - S1_D) < 0.02 * S1_D), d_hat  # measured 12.028, 5.975, 4.021
        sd = np.sqrt(np.diag(r.covariance[-1].reshape(10, 10))[-3:])
        assert np.all(np.abs(d_hat - S1_D) < 4 * sd), (d_hat, sd)
        assert np.all(sd < 0.01 * 20.0)  # from initial_disturbance_std = 20 N m
        t2 = es.time_to_within(r.t[:-1], r.estimate[1:, -3:], S1_D)
        assert all(v is not None and v < 0.2 for v in t2), t2  # measured 0.006, 0.009, 0.078 s
    # the same observer with or without the feed-forward (its input is the commanded torque)
    assert np.abs(s1_observer["observer"].estimate[-1] - s1_observer["feedforward"].estimate[-1]).max() < 1e-3


def test_feeding_the_estimated_disturbance_forward_cancels_most_of_the_error(s1_observer):
    e = {k: np.abs(r.error[:, :3]).max(axis=0) for k, r in s1_observer.items()}
    # the observer alone does not change the tracking (it only estimates d)
    assert np.allclose(e["observer"], e["raw"], rtol=0.05), e
    # PID: 1.27e-4 m -> 2.8e-6 m in x (1/45); PD + MPC: 8.2e-5 m -> 2.2e-6 m (1/38)
    assert np.all(e["feedforward"] < 0.1 * e["observer"]), e
    assert np.all(e["feedforward"] < 0.1 * e["raw"]), e
    r = s1_observer["feedforward"]
    assert np.abs(r.tau_applied - r.tau - S1_D).max() < 1e-12  # d acts on the plant, unknown to the loop


# -- the discrete Laguerre MPC ------------------------------------------------------------------


@pytest.mark.parametrize("sampling", ["continuous", "zoh"])
def test_pd_dmpc_tracks_s1_as_pd_mpc_does_and_better_than_pid(sampling):
    s1 = load_scenario("s1")
    err = {}
    for kind in ("pid", "pd_mpc", "pd_dmpc"):
        cfg = s1.run_config("pid" if kind == "pid" else "pd_mpc", plant="analytic", t_final=1.0)
        cfg.controller.kind, cfg.controller.sampling = kind, sampling
        if kind == "pd_dmpc":
            _, h = build_loop(cfg)
            assert isinstance(h["mpc"], DiscreteLaguerreMPCController)
        r = simulate(cfg)
        err[kind] = np.abs(r.error[:, :3]).max(axis=0)
        if kind != "pid":
            assert np.abs(r.u_mpc).max() > 1e-3  # the MPC is working against d
    ratio = err["pd_dmpc"] / err["pd_mpc"]
    # measured 8.39e-5 vs 8.35e-5 m in x (continuous), 8.32e-5 vs 8.24e-5 m (zoh): ratios 1.006 and 1.010
    assert np.all(np.abs(ratio - 1.0) < 0.03), ratio
    assert np.all(err["pd_dmpc"] < 0.8 * err["pid"]), err  # measured 0.66 of PID's
