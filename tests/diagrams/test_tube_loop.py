"""The tube MPC through the loop configuration (controller.kind: tube_mpc, issue #21)."""

from __future__ import annotations

import numpy as np

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_parts import tube_designs
from ffsms_drake.scenarios.scenario import load_scenario


def test_the_nominal_mpc_gets_the_tubes_constraint_without_its_margins():
    sc = load_scenario("s2")
    tube = sc.run_config("tube_mpc_effort", plant="analytic", t_final=0.5)
    nominal = sc.run_config("tube_mpc_nominal", plant="analytic", t_final=0.5)
    model = tube.model_parameters()
    dt, dn = tube_designs(tube, model, tube.gains()), tube_designs(nominal, model, nominal.gains())
    for a, b in zip(dt, dn):
        assert a.e_max == b.e_max
        # e_max_factor: 1.2 times the tube's largest tightening, which the nominal does not subtract
        assert np.isclose(a.e_max, 1.2 * a.t_first_max) and a.t_first_max > 0
        assert b.t_inf == 0.0 and b.t_first_max == 0.0
    r = simulate(tube)
    assert np.array_equal(r.tube_e_max, [d.e_max for d in dt])
    assert np.all(np.abs(r.error[:, :3]) <= r.tube_e_max)


def test_s1_tube_mpc_rejects_the_constant_torques_like_pd_mpc():
    sc = load_scenario("s1")
    r = {run: simulate(sc.run_config(run, plant="analytic", t_final=1.0)) for run in ("pid", "tube_mpc")}
    e_pid, e_tube = (np.abs(r[k].error[:, :3]).max(axis=0) for k in ("pid", "tube_mpc"))
    # its LQR ancillary law on the incremental error model has integral action: lower than PID's peaks
    assert np.all(e_tube < 0.8 * e_pid)
    assert np.all(np.abs(r["tube_mpc"].error[-1, :3]) < 0.2 * e_tube)  # and the error decays
    assert r["tube_mpc"].tube_e_max is not None
