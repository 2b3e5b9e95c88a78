"""Estimation benchmark (issue #19): cost per filter update (median), and the S4 run with the EKF in
the loop against the run without it.

Part 1: one filter cycle (predict with the held torque, then update with the 14 signals;
``KalmanFilterBase.step``) of the EKF and the UKF on ``DiscreteFFSMSModel`` with n_x = 7 and with
the disturbance state, n_x = 10. Each repeat times ``--cycles`` consecutive cycles along a sampled
trajectory of the model (every cycle at a new state, so no Jacobian is reused) and divides; the
median over the repeats is printed, with the predict and update halves.

Part 2: Scenario 4's PID run (sampled at 1/1024 s, as an estimator needs; noise variance 1e-8)
with the estimator none, ekf and ukf, side by side in one process (one of each per repeat, in
turn); median wall time of ``simulate`` (diagram build excluded, as in bench_closed_loop.py), the
ratios to the run without a filter, and the filter's cost per sample in the loop next to part 1's.

    python benchmarks/bench_estimation.py [--repeats 5] [--cycles 200] [--t-final 6] [--plant multibody]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ffsms_drake.diagrams import closed_loop as cl
from ffsms_drake.estimation.ekf import ExtendedKalmanFilter, default_covariances
from ffsms_drake.estimation.ukf import UnscentedKalmanFilter
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.scenarios.scenario import load_scenario

TS = 1.0 / 1024.0
NOISE = 1e-8  # S4's higher variance
FILTERS = {"ekf": ExtendedKalmanFilter, "ukf": UnscentedKalmanFilter}


def _record(model, cycles, rng):
    """(x0, torques, measurements) along ``cycles`` samples of the model from a moving state."""
    x = np.zeros(model.n_x)
    x[:7] = [0.0, 0.8, 1.9, 0.7, 0.3, -0.2, 0.25]  # rad, rad/s: mid-manoeuvre
    if model.with_disturbance:
        x[7:] = [12.0, 6.0, 4.0]
    x0 = x.copy()
    us, ys = [], []
    for k in range(cycles):
        us.append(np.array([20.0, 5.0, 1.0]) * np.sin(2.0 * np.pi * k * TS))
        x = model.f(x, us[-1])
        ys.append(model.h(x) + np.sqrt(NOISE) * rng.standard_normal(model.n_y))
    return x0, us, ys


def bench_filters(repeats, cycles):
    print(f"filter cycle on DiscreteFFSMSModel (Ts = 1/1024 s, 14 signals): median of {repeats} repeats of "
          f"{cycles} cycles, per cycle")
    print(f"{'filter':8s} {'n_x':>4s} {'cycle ms':>9s} {'min':>7s} {'max':>7s} {'predict':>8s} {'update':>8s}")
    out = {}
    rng = np.random.default_rng(0)
    for with_d in (False, True):
        model = DiscreteFFSMSModel(FFSMSParameters.nominal(), TS, with_disturbance=with_d)
        Q, R = default_covariances(NOISE, model.n_x, with_d, TS)
        P0 = np.diag([NOISE] * 7 + [400.0] * (model.n_x - 7))
        x0, us, ys = _record(model, cycles, rng)
        for kind, cls in FILTERS.items():
            filt = cls(model, Q, R)
            cyc, pre, upd = [], [], []
            for rep in range(repeats + 1):  # the first is a warm-up
                x, P = x0, P0
                t0 = time.perf_counter()
                for u, y in zip(us, ys):
                    s = filt.step(x, P, u, y)
                    x, P = s.x, s.P
                t1 = time.perf_counter()
                x, P = x0, P0
                tp = tu = 0.0
                for u, y in zip(us, ys):
                    a = time.perf_counter()
                    xp, Pp = filt.predict(x, P, u)
                    b = time.perf_counter()
                    up = filt.update(xp, Pp, y)
                    tu += time.perf_counter() - b
                    tp += b - a
                    x, P = up.x, up.P
                if rep:
                    cyc.append((t1 - t0) / cycles)
                    pre.append(tp / cycles)
                    upd.append(tu / cycles)
            med = statistics.median(cyc)
            out[(kind, model.n_x)] = med
            print(f"{kind:8s} {model.n_x:4d} {1e3 * med:9.3f} {1e3 * min(cyc):7.3f} {1e3 * max(cyc):7.3f} "
                  f"{1e3 * statistics.median(pre):8.3f} {1e3 * statistics.median(upd):8.3f}")
    for n in (7, 10):
        print(f"ukf / ekf at n_x = {n}: {out[('ukf', n)] / out[('ekf', n)]:.2f}")
    return out


def time_run(cfg):
    """(wall time, derivative evaluations) of ``simulate(cfg)``, the diagram's build excluded."""
    sims = []
    r = cl.simulate(cfg, on_simulator=sims.append)
    return r.wall_time_s, sims[0].get_integrator().get_num_derivative_evaluations()


def bench_loop(repeats, t_final, plant, per_cycle):
    s4 = load_scenario("s4")
    cfgs = {}
    for est in ("none", "ekf", "ukf"):
        cfg = s4.run_config("pid", plant=plant, t_final=t_final, noise_variance=NOISE)
        cfg.controller.sampling = "zoh"
        cfg.estimator.kind = est
        cfgs[est] = cfg
    plant = cfgs["none"].plant
    print(f"\nScenario 4, PID sampled at 1/1024 s, noise {NOISE:g}, {plant} plant, {t_final:g} s simulated: "
          f"median of {repeats} runs each, in turn")
    ts = {est: [] for est in cfgs}
    derivs = {}
    for _ in range(repeats):
        for est, cfg in cfgs.items():
            w, d = time_run(cfg)
            ts[est].append(w)
            derivs[est] = d
    n = int(round(t_final / TS))
    med = {est: statistics.median(v) for est, v in ts.items()}
    print(f"{'estimator':10s} {'median s':>9s} {'min':>7s} {'max':>7s} {'derivs':>7s} {'/ none':>7s} "
          f"{'filter ms/sample':>17s} {'offline cycle ms':>17s}")
    for est, v in ts.items():
        extra = "" if est == "none" else (f" {1e3 * (med[est] - med['none']) / n:17.3f}"
                                          f" {1e3 * per_cycle[(est, 7)]:17.3f}")
        print(f"{est:10s} {med[est]:9.3f} {min(v):7.3f} {max(v):7.3f} {derivs[est]:7d} "
              f"{med[est] / med['none']:7.2f}{extra}")
    print(f"ukf / ekf in the loop: {med['ukf'] / med['ekf']:.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=200, help="filter cycles per repeat (part 1)")
    ap.add_argument("--t-final", type=float, default=6.0, help="S4 run length, s (part 2)")
    ap.add_argument("--plant", choices=("analytic", "multibody"), default=None,
                    help="part 2's plant (default: the scenario's, multibody)")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.cycles < 1 or not args.t_final > 0:
        ap.error("--repeats and --cycles must be >= 1 and --t-final > 0")
    per_cycle = bench_filters(args.repeats, args.cycles)
    bench_loop(args.repeats, args.t_final, args.plant, per_cycle)


if __name__ == "__main__":
    main()
