"""The NMPC through the loop configuration (controller.kind: nmpc, issue #21), with and without an EKF."""

from __future__ import annotations

import numpy as np

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.scenarios.scenario import load_scenario


def test_the_nmpc_behind_an_ekf_passes_less_noise_on():
    sc = load_scenario("s4")
    late = {}
    for estimator in ("none", "ekf"):
        cfg = sc.run_config("nmpc", plant="analytic", t_final=1.0, noise_variance=1e-10)
        cfg.estimator.kind = estimator
        r = simulate(cfg)
        assert r.nmpc_stats["solves"] == 64 and r.nmpc_stats["fallbacks"] == 0
        assert (r.estimate is not None) == (estimator == "ekf")
        late[estimator] = np.abs(r.error[r.t >= 0.5, :3]).max(axis=0)  # after the filter's start transient
    # a deadbeat law on raw signals follows the noise (sigma 1e-5); on x_{k|k} it does not
    assert np.all(late["ekf"] < late["none"] / 5), late
    assert np.all(late["ekf"] < 3e-6), late
