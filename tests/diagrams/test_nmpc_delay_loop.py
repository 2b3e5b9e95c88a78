"""controller.nmpc.delay through the one loop: the NMPC's torque reaching the plant a sample, or a
measured solve time, late (issue #28 item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import build_loop, simulate_built
from ffsms_drake.diagrams.loop_config import load_loop_config
from ffsms_drake.diagrams.loop_result import logged
from ffsms_drake.scenarios.scenario import load_scenario

T_FINAL = 0.125  # 8 samples of 1/64 s: wiring, not tracking


def _run(delay):
    cfg = load_scenario("s1").run_config("nmpc", plant="analytic", t_final=T_FINAL)
    cfg.controller.nmpc.backend, cfg.controller.nmpc.solver, cfg.controller.nmpc.delay = "casadi", "sqp_rti", delay
    diagram, h = build_loop(cfg)
    sims = []
    r = simulate_built(diagram, h, cfg, on_simulator=sims.append)
    return cfg, h, r, sims[0].get_context()


def test_sample_delay_applies_the_command_one_period_late():
    cfg, h, r, ctx = _run("sample")
    command = logged(h, ctx, "log_tau_command")
    t = r.t
    lag = int(np.flatnonzero(np.isclose(t, cfg.controller.nmpc.period))[0])  # rows per period
    assert np.allclose(np.diff(t), t[1])  # a uniform log
    assert np.any(np.abs(command[lag:]) > 1.0)  # the NMPC commands torque, so the comparison can fail
    np.testing.assert_array_equal(r.tau[lag:], command[:-lag])
    np.testing.assert_array_equal(r.tau[:lag], 0.0)
    assert r.nmpc_stats["solves"] == 8


def test_solve_time_delay_switches_at_each_measured_solve_time():
    cfg, h, r, ctx = _run("solve_time")
    period = cfg.controller.nmpc.period
    command = logged(h, ctx, "log_tau_command")
    s = r.solve_times
    assert s.size == 8
    # a log at t records the state before the updates at t: the latest sample is t_k < t
    k = np.maximum(np.ceil(r.t / period - 1e-9) - 1, 0).astype(int)
    expected_late = (r.t > 0) & ((r.t - k * period < s[k]) | (s[k] >= period))
    late = np.any(r.tau != command, axis=1)
    np.testing.assert_array_equal(late[1:], expected_late[1:])
    # the steps that straddle t_k + s_k see the old torque in their first stages
    _, _, r_none, _ = _run("none")
    assert np.any(np.abs(r.error - r_none.error) > 0)


def test_no_delay_adds_no_system():
    cfg = load_scenario("s1").run_config("nmpc", plant="analytic", t_final=T_FINAL)
    assert cfg.controller.nmpc.delay == "none"
    _, h = build_loop(cfg)
    assert h["computation_delay"] is None and h["log_tau_command"] is None


def test_an_unknown_delay_names_the_field():
    with pytest.raises(ConfigError) as err:
        load_loop_config(data="controller: {kind: nmpc, nmpc: {delay: half}}")
    assert "controller.nmpc.delay: must be one of none, solve_time, sample" in str(err.value)
    assert "\n" not in str(err.value)


def _s1_error(t_final, **nmpc):
    cfg = load_scenario("s1").run_config("nmpc", plant="analytic", t_final=t_final)
    cfg.controller.nmpc.backend, cfg.controller.nmpc.solver = "casadi", "sqp_rti"
    for k, v in nmpc.items():
        setattr(cfg.controller.nmpc, k, v)
    diagram, h = build_loop(cfg)
    return np.abs(simulate_built(diagram, h, cfg).error[:, :3]).max(axis=0)


def test_a_sample_delay_is_compensated_by_planning_one_period_ahead():
    # 1/2 s: the disturbance estimate's transient, where S1's max errors are
    none = _s1_error(0.5)
    compensated = _s1_error(0.5, delay="sample")
    raw = _s1_error(0.5, delay="sample", compensate_delay=False)
    assert np.all(compensated > none)  # the delay costs tracking...
    assert np.all(compensated < 5 * none), (compensated, none)  # ...within a few times today's error
    assert not np.all(raw < 1e3 * none), raw  # the deadbeat NMPC planning for t_k diverges under it


def test_a_file_robot_takes_the_same_delay():
    # the one loop: the file robot's NMPC behind the same ComputationDelay (4 solves of 1/64 s)
    cfg = load_scenario("planar4_joint").run_config("pid", t_final=1 / 16)
    cfg.controller.kind, cfg.disturbance, cfg.controller.nmpc.delay = "nmpc", [], "sample"
    diagram, h = build_loop(cfg)
    assert h["computation_delay"] is not None and h["controller"].lead == cfg.controller.nmpc.period
    sims = []
    r = simulate_built(diagram, h, cfg, on_simulator=sims.append)
    command = logged(h, sims[0].get_context(), "log_tau_command")
    lag = int(np.flatnonzero(np.isclose(r.t, cfg.controller.nmpc.period))[0])
    assert np.any(command[lag:] != 0)
    np.testing.assert_array_equal(r.tau[lag:], command[:-lag])
    assert r.nmpc_stats["solves"] == 4 and r.nmpc_stats["fallbacks"] == 0
