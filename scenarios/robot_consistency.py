"""Filter consistency on the spatial 7-joint robot: NEES and NIS of the EKF and the UKF over seeds.

    python -m ffsms_drake.scenarios.robot_consistency --out DIR [--seeds 50] [--steps 100] [--force]

The analogue for a robot from a file of ``tests/estimation/test_s4_consistency.py`` (the thesis
arm): Bar-Shalom's chi-square test (``ffsms_drake.estimation.consistency``) of the run-averaged
NEES (chi2(n_x), n_x = 17: the base's rotation error, q, q') and NIS (chi2(40), every measured
signal) per step, and of the NIS averaged over all seeds and steps.

Offline, on the loop's recorded motion, for the reason given there: the filter's statistics depend on
its model, the inputs it is given, the states it is linearized about and the noise, not on who
chose the torque. The record is ``spatial7_s4``'s PID loop without noise or filter, sampled at
its Ts = 1/256 s, from t = 3 s (the middle of the pose quintic, where the arm moves fastest). Per
seed, the truth is the filter's model driven by the recorded torque with a process noise of its own
Q in the error state, x_{k+1} = f(x_k, u_k) (+) w_k, w_k ~ N(0, Q), and the measurements
h(x_k) + v_k, v_k ~ N(0, sigma^2 I) with sigma^2 = 1e-8 (spatial7_s4's noise) on the 40 signals.
The filters are the loop's (``controller_parts.make_estimator``): the default (Q, R), P0 the
variance of the first measurement's state (``DiscreteArmModel.measured_state_variance``) and
x_{0|0} that state, not updated with y_0 again (as ``KalmanEstimator`` starts). The NEES is of
the error state x_true (-) x_{k|k}: the rotation vector of the attitude error, then q and q'.
"""

from __future__ import annotations

import argparse
import copy

import numpy as np

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_config import EstimatorConfig
from ffsms_drake.diagrams.controller_parts import discrete_model
from ffsms_drake.estimation import consistency as cons
from ffsms_drake.estimation.ekf import ExtendedKalmanFilter, default_covariances
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter
from ffsms_drake.scenarios.scenario import load_scenario

SCENARIO = "spatial7_s4"
VAR = 1e-8  # spatial7_s4's noise variance, on every signal
START_S = 3.0  # s: where the record starts
FILTERS = {"ekf": ExtendedKalmanFilter, "ukf": UnscentedKalmanFilter}


def loop_config(t_final: float):
    """spatial7_s4's PID loop, noise-free and without the filter (the motion to record)."""
    cfg = load_scenario(SCENARIO).run_config("pid", t_final=t_final)
    cfg.noise_variance = 0.0
    cfg.estimator = EstimatorConfig()
    return cfg


def record(steps: int):
    """(model, states X (steps x 18, stored), torques U (steps - 1 x 7), U[k] held over [t_k, t_{k+1}))
    of spatial7_s4's noise-free PID loop from START_S, at the filter's period Ts."""
    base = load_scenario(SCENARIO).base
    Ts = base.noise_sampling_interval
    k0 = int(round(START_S / Ts))
    cfg = loop_config((k0 + steps) * Ts)
    r = simulate(cfg)
    every = int(round(Ts / float(np.diff(r.t[:2])[0])))  # log rows per sample
    est = copy.deepcopy(cfg)
    est.estimator = copy.deepcopy(base.estimator)
    model = discrete_model(est)
    rows = np.arange(k0, k0 + steps) * every
    X = np.array([model.state_from_measured(y) for y in r.measured[rows]])
    # the log's tau at t_k is the value held over (t_{k-1}, t_k]: the one held from t_k is a row later
    U = r.tau[rows[:-1] + 1]
    return model, X, U


def covariances(model, kind: str = "ekf", q_scale: float = 1.0, r_scale: float = 1.0):
    """(Q, R, P0) of the loop's filter (``make_estimator``'s defaults at VAR), scaled."""
    Q, R = default_covariances(VAR, model.n_x, False, model.Ts, n_y=model.n_y,
                               velocity_pairs=model.velocity_pairs(), n_d=model.n)
    return q_scale * Q, r_scale * R, np.diag(model.measured_state_variance(r_scale * VAR))


def monte_carlo(model, X, U, seeds: int):
    """Per seed: (truth states, measurements): the model driven by U with process noise w ~ N(0, Q)."""
    Q, _, _ = covariances(model)
    w, V = np.linalg.eigh(Q)
    sqrt_Q = V * np.sqrt(np.clip(w, 0.0, None))  # Q is singular (the attitude has no process noise)
    sigma = np.sqrt(VAR)
    out = []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        xs = [X[0]]
        for k in range(len(X) - 1):
            xs.append(model.plus(model.f(xs[-1], U[k]), sqrt_Q @ rng.standard_normal(model.n_x)))
        ys = np.array([model.h(x) for x in xs]) + sigma * rng.standard_normal((len(X), model.n_y))
        out.append((np.array(xs), ys))
    return out


def filter_runs(model, U, runs, kind: str = "ekf", q_scale: float = 1.0, r_scale: float = 1.0, steps=None):
    """(NEES runs x steps, NIS runs x steps) of the filter ``kind`` over ``runs`` (as the loop starts:
    x_{0|0} from y_0, no update with it; NIS 0 there, so the NIS arrays start at the second sample)."""
    Q, R, P0 = covariances(model, kind, q_scale, r_scale)
    filt = FILTERS[kind](model, Q, R)
    E, N = [], []
    for xs, ys in runs:
        T = len(xs) if steps is None else steps
        x, P = model.state_from_measured(ys[0]), P0
        e, nis = [model.minus(xs[0], x) @ np.linalg.solve(P, model.minus(xs[0], x))], []
        for k in range(1, T):
            s = filt.step(x, P, U[k - 1], ys[k])
            x, P = s.x, s.P
            d = model.minus(xs[k], x)
            e.append(float(d @ np.linalg.solve(P, d)))
            nis.append(s.nis)
        E.append(e)
        N.append(nis)
    return np.array(E), np.array(N)


def tests_of(E, N, model):
    """(NEES test, NIS test) of ``consistency.chi2_average_test``."""
    return cons.chi2_average_test(E, model.n_x), cons.chi2_average_test(N, model.n_y)


def summary(te, tn) -> dict:
    """The numbers of one filter's tests (JSON)."""
    return {"nees": {"dof": te.dof, "runs": te.runs, "steps": te.steps, "mean": float(te.mean.mean()),
                     "bounds_95": [te.lower, te.upper], "fraction_of_steps_inside": te.fraction_inside},
            "nis": {"dof": tn.dof, "mean": tn.overall_mean, "bounds_95_all_values": [tn.overall_lower, tn.overall_upper],
                    "bounds_95_per_step": [tn.lower, tn.upper], "fraction_of_steps_inside": tn.fraction_inside,
                    "inside": tn.overall_inside}}


def run(out_dir, *, seeds: int = 50, steps: int = 100, force: bool = False) -> dict:
    """Both filters over ``seeds`` seeds of ``steps`` samples; writes metrics.json and fig_consistency.png."""
    from ffsms_drake.common.io import atomic_output_dir
    from ffsms_drake.scenarios import figures
    from ffsms_drake.scenarios.output import write_json

    model, X, U = record(steps)
    runs = monte_carlo(model, X, U, seeds)
    metrics = {"scenario": f"{SCENARIO}_consistency", "noise_variance": VAR, "Ts": model.Ts, "start_s": START_S,
               "n_x": model.n_x, "n_y": model.n_y, "filters": {}}
    series_e, series_n = {}, {}
    t = START_S + model.Ts * np.arange(steps)
    for kind in FILTERS:
        E, N = filter_runs(model, U, runs, kind)
        te, tn = tests_of(E, N, model)
        metrics["filters"][kind] = summary(te, tn)
        series_e[kind.upper()] = (t, te.mean)
        series_n[kind.upper()] = (t[1:], tn.mean)
    for series, test, ts in ((series_e, te, t), (series_n, tn, t[1:])):
        series["95 % region (lower)"] = (ts, np.full(ts.size, test.lower))
        series["95 % region (upper)"] = (ts, np.full(ts.size, test.upper))
    with atomic_output_dir(out_dir, force=force) as tmp:
        for what, series, dof in (("nees", series_e, model.n_x), ("nis", series_n, model.n_y)):
            fig = figures.single_panel(t, series, f"{what.upper()} averaged over {seeds} seeds (chi2({dof}))",
                                       f"{SCENARIO}: {what.upper()} of the EKF and the UKF (the curves nearly coincide)")
            figures.save(fig, tmp / f"fig_consistency_{what}.png")
        metrics["figures"] = ["fig_consistency_nees.png", "fig_consistency_nis.png"]
        write_json(tmp / "metrics.json", metrics)
    return metrics


def main(argv=None) -> None:
    """Command line: ``--out DIR [--seeds N] [--steps T] [--force]``; prints the tests' numbers."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--force", action="store_true")
    a = p.parse_args(argv)
    m = run(a.out, seeds=a.seeds, steps=a.steps, force=a.force)
    for kind, s in m["filters"].items():
        e, n = s["nees"], s["nis"]
        print(f"{kind}: NEES mean {e['mean']:.3f} in [{e['bounds_95'][0]:.3f}, {e['bounds_95'][1]:.3f}] "
              f"({e['fraction_of_steps_inside']:.3f} of the steps); NIS mean {n['mean']:.3f} in "
              f"[{n['bounds_95_all_values'][0]:.3f}, {n['bounds_95_all_values'][1]:.3f}]")


if __name__ == "__main__":
    main()
