"""Filter consistency on Scenario 4: NEES and NIS over 50 seeds inside their 95 % chi-square bounds.

Bar-Shalom's test (``ffsms_drake.estimation.consistency``): over M = 50 Monte-Carlo seeds, the
run-averaged NEES (chi2(7)) and NIS (chi2(14)) of each step must lie in their two-sided 95 %
regions at most steps, and the NIS averaged over all M T values (white for a consistent filter)
in its own region.

Why offline, on a recorded trajectory. The filter's statistics (its P_{k|k}, S_k and the
distribution of its errors and innovations) depend only on its model, the inputs u_k it is given,
the states it is linearized about and the noise: the closed loop only chooses the trajectory and
the torque. In the loop u_k is the held torque, a function of y_0..y_{k-1} through the controller,
known to the filter when it predicts; the Kalman filter's conditional statistics hold for any input
so chosen (the innovations stay white), so replaying S4's closed-loop trajectory and applied torque
to a filter poses the same consistency question as running it in the loop, at a fraction of the
cost (50 loops of 1 s with an EKF take 50 s; here 50 runs of 200 samples take about 9 s). The
noise is the loop's (``systems/noise.py``): sigma^2 = 1e-8, S4's higher variance, on every one of
the 14 signals, one independent draw per Ts = 1/1024 s; the filters are the loop's
(``make_estimator``): the default (Q, R) of ``default_covariances``, P0 = sigma^2 I and the prior
x_{0|-1} from the first noisy measurement, then updated with it (as ``KalmanEstimator`` does).
The record is S4's PID loop, sampled at Ts, on the analytic plant without noise, over 200 samples
from t = 3 s, the middle of the manoeuvre, where the arm moves fastest.

Two truths:

* ``model``: the states propagated by the filter's model with the recorded torque plus a process
  noise w_k ~ N(0, Q) of the filter's own Q, x_{k+1} = f(x_k, u_k) + w_k (they stay within
  ~1e-4 of the recorded trajectory). This is the consistency test proper: a filter is consistent
  with respect to its noise model; both filters pass, and a mistuned one (Q x 1e-4, R x 100) fails.
* ``loop``: the recorded closed-loop states themselves. The analytic plant is the filter's model
  (the RK4 model reproduces its samples to 1e-14), so this truth has no process noise at all, and
  the default Q, a margin for model error (``acceleration_std`` = 0.1 sigma / Ts), makes the filter
  conservative: its NEES averages 5.7, below the 95 % region [6.0, 8.1] (measured over 100
  samples). A filter whose Q matches this truth (Q = 0) passes. The loop's filters are therefore consistent where their
  model holds and err on the safe side (never overconfident) on S4.

One finding is marked xfail (strict): the initialisation uses y_0 twice (the prior from it, then
the update with it), so the first estimates are overconfident.
"""

import numpy as np
import pytest

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.estimation import consistency as cons
from ffsms_drake.estimation.ekf import ExtendedKalmanFilter, default_covariances
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.scenarios.scenario import load_scenario

TS = 1.0 / 1024.0
VAR = 1e-8  # S4's higher noise variance, on every signal
START = 3072  # t = 3 s
T = 200  # samples per run
M = 50  # seeds
FILTERS = {"ekf": ExtendedKalmanFilter, "ukf": UnscentedKalmanFilter}
MIN_NEES_FRACTION = 0.9  # see _check
SHORT = 100  # samples of the tests that only need the test to fail or one more tuning to pass (CI time)


def _s4_pid(t_final, noise=0.0):
    cfg = load_scenario("s4").run_config("pid", plant="analytic", t_final=t_final, noise_variance=noise)
    cfg.controller.sampling = "zoh"  # as in the loop with an estimator
    return cfg


@pytest.fixture(scope="module")
def record():
    """(model, states X (T x 7), torques U (T - 1 x 3), U[k] held over [t_k, t_{k+1})) of S4's
    noise-free PID loop over samples START .. START + T - 1."""
    cfg = _s4_pid((START + T) / 1024.0)
    r = simulate(cfg)
    assert np.allclose(np.diff(r.t), TS, rtol=0, atol=1e-12) and len(r.t) == START + T + 1
    model = DiscreteFFSMSModel(cfg.model_parameters(), TS)
    X = np.array([model.state_from_measured(y) for y in r.measured[START:START + T]])
    # the log's tau at t_k is the value held over (t_{k-1}, t_k]: the torque over [t_k, t_{k+1}) is tau[k + 1]
    U = r.tau[START + 1:START + T]
    return model, X, U


@pytest.fixture(scope="module")
def monte_carlo(record):
    """Per seed 0..M-1: the ``model`` truth (with process noise Q) and the noisy measurements of
    both truths (independent draws of sigma^2 = VAR on the 14 signals per sample)."""
    model, X, U = record
    Q, _ = default_covariances(VAR, 7, False, TS)
    w, V = np.linalg.eigh(Q)
    sqrt_Q = V * np.sqrt(np.clip(w, 0.0, None))  # Q is singular (theta0 has no process noise)
    sigma = np.sqrt(VAR)
    out = {"model": [], "loop": []}
    Y_loop = np.array([model.h(x) for x in X])
    for seed in range(M):
        rng = np.random.default_rng(seed)
        xs = [X[0]]
        for k in range(T - 1):
            xs.append(model.f(xs[-1], U[k]) + sqrt_Q @ rng.standard_normal(7))
        xs = np.array(xs)
        ys = np.array([model.h(x) for x in xs]) + sigma * rng.standard_normal((T, 14))
        out["model"].append((xs, ys))
        out["loop"].append((X, Y_loop + sigma * rng.standard_normal((T, 14))))
    return out


def _run(record, runs, kind="ekf", q_scale=1.0, r_scale=1.0, steps=T):
    """(NEES M x steps, NIS M x steps) of the filter ``kind`` with (q_scale Q, r_scale R) over the
    first ``steps`` samples of ``runs``."""
    model, _, U = record
    Q, R = default_covariances(VAR, 7, False, TS)
    filt = FILTERS[kind](model, q_scale * Q, r_scale * R)
    P0 = r_scale * VAR * np.eye(7)  # the loop's P0: R's variance on every state
    E, N = [], []
    for xs, ys in runs:
        xs, ys = xs[:steps], ys[:steps]
        out = filt.run(model.state_from_measured(ys[0]), P0, U, ys)
        E.append(cons.nees(xs - out["x"], out["P"]))
        N.append(out["nis"])
    return np.array(E), np.array(N)


def _check(E, N):
    """(passes, NEES test, NIS test). The per-step NEES averages are correlated in time (a run's
    error persists over the filter's memory), so the number of steps inside is not binomial and
    the binomial rule of ``ChiSquareTest.passes`` (0.914 for 200 steps) is too strict for it:
    NEES needs MIN_NEES_FRACTION = 0.9 of the steps inside and its all-step average inside the
    per-step region. NIS values are white: the binomial rule, and the all-step average inside the
    exact region of M T values."""
    te, tn = cons.chi2_average_test(E, 7), cons.chi2_average_test(N, 14)
    ok = (te.passes(MIN_NEES_FRACTION) and te.lower <= te.mean.mean() <= te.upper
          and tn.passes() and tn.overall_inside)
    return ok, te, tn


def _describe(te, tn):
    return (f"NEES: {te.fraction_inside:.3f} inside [{te.lower:.2f}, {te.upper:.2f}], mean {te.mean.mean():.3f}; "
            f"NIS: {tn.fraction_inside:.3f} inside, mean {tn.overall_mean:.3f} in "
            f"[{tn.overall_lower:.3f}, {tn.overall_upper:.3f}]")


def test_the_record_is_the_closed_loop_and_the_model_reproduces_it(record, monte_carlo):
    model, X, U = record
    assert X.shape == (T, 7) and U.shape == (T - 1, 3)
    assert np.abs(X[:, 4:]).max() > 0.05  # the arm is moving (rad/s)
    step = np.array([model.f(X[k], U[k]) for k in range(T - 1)])
    assert np.abs(step - X[1:]).max() < 1e-12  # measured 2e-15: the analytic plant is the model
    # the model truth stays on the recorded trajectory to well within the noise's scale of 1e-4
    drift = max(np.abs(xs - X).max() for xs, _ in monte_carlo["model"])
    assert 1e-7 < drift < 1e-3


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_nees_and_nis_over_50_seeds_are_inside_their_95_percent_bounds_on_s4(record, monte_carlo, kind):
    E, N = _run(record, monte_carlo["model"], kind)
    ok, te, tn = _check(E, N)
    assert te.runs == M and te.steps == T and (te.lower, te.upper) == pytest.approx(cons.chi2_bounds(7, M))
    # measured (both filters): NEES 0.915 of the steps inside, mean 7.31 (7.07 over the last 100);
    # NIS 0.945 inside, mean 14.07 in [13.896, 14.104]. The steps outside are the first nine (see
    # the xfail test below) and a few single ones.
    assert ok, _describe(te, tn)
    assert te.lower <= te.mean[T // 2:].mean() <= te.upper


@pytest.mark.parametrize("q_scale, r_scale", [(1e-4, 1.0), (1.0, 100.0)], ids=["Q/1e4", "R*100"])
def test_a_mistuned_filter_fails_the_same_test(record, monte_carlo, q_scale, r_scale):
    E, N = _run(record, monte_carlo["model"], "ekf", q_scale, r_scale, steps=SHORT)
    ok, te, tn = _check(E, N)
    assert not ok, _describe(te, tn)
    assert te.fraction_inside < 0.5 and not tn.overall_inside
    late = te.mean[SHORT // 2:]
    if q_scale < 1:  # overconfident: measured NEES 194 on average, NIS 16.8
        assert np.all(late > te.upper) and tn.overall_mean > tn.overall_upper
    else:  # pessimistic: measured NEES 0.67, NIS 0.16
        assert np.all(late < te.lower) and tn.overall_mean < tn.overall_lower


def test_on_the_loops_own_states_a_matched_filter_passes_and_the_default_is_conservative(record, monte_carlo):
    """The loop's truth has no process noise: Q = 0 is the matched tuning and passes; the default Q
    fails the test on the safe side only (its covariance is larger than its errors)."""
    ok, te, tn = _check(*_run(record, monte_carlo["loop"], "ekf", q_scale=0.0, steps=SHORT))
    assert ok, _describe(te, tn)  # measured NEES 0.94 of the steps inside, mean 7.18; NIS mean 13.96
    ok, te, tn = _check(*_run(record, monte_carlo["loop"], "ekf", steps=SHORT))
    # measured NEES mean 5.68 (5.31 over the last 50 steps) below [6.00, 8.07]; NIS mean 13.65 below 13.854
    assert not ok, _describe(te, tn)
    assert te.mean[SHORT // 2:].mean() < te.lower and tn.overall_mean < tn.overall_lower
    assert np.all(te.mean[10:] < te.upper)  # never overconfident once the start is forgotten (max 6.4)


def test_the_loops_first_estimates_are_not_overconfident():
    """In the loop itself (S4, PID, EKF, noise 1e-8, 50 seeds, the first 8 samples)."""
    E = []
    for seed in range(M):
        cfg = _s4_pid(8 * TS, noise=VAR)
        cfg.estimator.kind = "ekf"
        cfg.noise_seed = seed
        r = simulate(cfg)
        model = DiscreteFFSMSModel(cfg.model_parameters(), TS)
        x = np.array([model.state_from_measured(y) for y in r.measured])
        P = r.covariance.reshape(-1, 7, 7)
        E.append(cons.nees(x[:-1] - r.estimate[1:], P[1:]))  # the estimate logged at t_{k+1} is x_{k|k}
    te = cons.chi2_average_test(np.array(E), 7)
    assert np.all(te.mean[:4] <= te.upper), (np.round(te.mean, 2), te.upper)
