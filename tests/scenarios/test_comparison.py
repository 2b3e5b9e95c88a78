"""The controller comparison (issue #21): violations counted, metrics, report section, CLI selection."""

from __future__ import annotations

import json
import subprocess
import sys
import types

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.controller_config import ConstraintsConfig
from ffsms_drake.diagrams.loop_config import LoopConfig, load_loop_config
from ffsms_drake.scenarios.comparison import compare_metrics, violations
from ffsms_drake.scenarios.scenario import load_scenario

CLI = [sys.executable, "-m", "ffsms_drake.cli"]


def _result(t, error, *, u_mpc=None, tau=None, tube_e_max=None):
    return types.SimpleNamespace(t=np.asarray(t, float), error=np.asarray(error, float), u_mpc=u_mpc,
                                 tau=np.zeros((len(t), 3)) if tau is None else np.asarray(tau, float),
                                 tube_e_max=tube_e_max)


def test_violations_count_the_samples_beyond_each_runs_own_limit():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    e = np.zeros((5, 6))
    e[1, 0] = 2e-6   # beyond 1e-6 m, inside the window [0, 1.2)
    e[3, 1] = 5e-6   # beyond, but outside the window
    e[2, 2] = np.radians(2e-4)  # theta: the limit is 1e-4 deg
    cfg = LoopConfig()
    cfg.trajectory.space = "cartesian"
    cfg.controller.kind = "pd_mpc"
    cfg.controller.mpc.constraints = ConstraintsConfig(output_max=[1e-6, 1e-6, 1e-4], output_window=[0.0, 1.2],
                                                       input_max=[0.5, 0.5, 0.5], input_window=[1.0, 3.0])
    u = np.zeros((5, 3))
    u[0, 0] = 0.9   # outside the input window: not counted
    u[4, 2] = -0.6  # inside: counted
    v = violations(cfg, _result(t, e, u_mpc=u))
    assert v == {"error": 2, "checked": 3, "u_mpc": 1}

    cfg.controller.kind = "tube_mpc"
    cfg.controller.mpc.constraints = None
    lim = np.array([3e-6, 3e-6, np.radians(1.0)])  # SI, over the whole run, as the run's designs hold it
    assert violations(cfg, _result(t, e, tube_e_max=lim)) == {"error": 1, "checked": 5, "e_max": lim.tolist()}

    cfg.controller.kind = "nmpc"
    cfg.controller.nmpc.tau_max = [10.0, 5.0, 1.0]
    tau = np.zeros((5, 3))
    tau[2] = [10.0, 5.0, 1.0]        # on the limit: not a violation
    tau[3] = [0.0, -5.1, 0.0]
    assert violations(cfg, _result(t, e, tau=tau)) == {"torque": 1, "checked": 5}

    cfg.controller.kind = "pid"
    assert violations(cfg, _result(t, e)) is None


def test_compare_metrics_of_a_short_run_and_the_report_section(tmp_path):
    from ffsms_drake.diagrams.closed_loop import simulate
    from ffsms_drake.scenarios.report_beyond import _section_comparison

    sc = load_scenario("s1")
    block = {}
    for run in ("pid", "pd_mpc"):
        cfg = sc.run_config(run, plant="analytic", t_final=0.25)
        m = compare_metrics(cfg, simulate(cfg))
        assert m["step_time_s"]["count"] > 0 and 0 < m["step_time_s"]["median"] <= m["step_time_s"]["max"]
        assert m["real_time_factor"] > 0
        block[run] = m
    assert block["pid"]["sample_period_s"] is None and block["pid"]["control_load"] is None
    assert block["pd_mpc"]["sample_period_s"] == 1 / 1024 and block["pd_mpc"]["control_load"]["median"] > 0
    d = tmp_path / "comparison"
    d.mkdir()
    (d / "metrics.json").write_text(json.dumps({"plant": "analytic", "scenarios": {"s1": block}, "figures": []}))
    text = "\n".join(_section_comparison(tmp_path))
    assert "### Scenario 1 (constant disturbances)" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| pd_mpc |"))
    assert f"{block['pd_mpc']['max_abs_error'][0]:.3g}" in row and "(none set)" in row


def test_an_absent_comparison_is_marked_not_run(tmp_path):
    from ffsms_drake.scenarios.report_beyond import _section_comparison

    assert "_not run: comparison/metrics.json missing" in "\n".join(_section_comparison(tmp_path))


def test_default_runs_are_the_thesis_s_and_unknown_runs_are_refused():
    sc = load_scenario("s1")
    assert sc.runs() == ["pid", "pd_mpc", "pd_mpc_constrained"]
    assert sc.runs(["pid", "nmpc"]) == ["pid", "nmpc"]
    with pytest.raises(ConfigError, match="has no run 'lqr'"):
        sc.runs(["pid", "lqr"])


@pytest.mark.parametrize("args, fragment", [
    (["run", "s1", "--controllers", "pid,lqr"], "has no run 'lqr'"),
    (["run", "s1", "--controllers", "pid,,nmpc"], "--controllers must be run names separated by commas"),
    (["run", "all", "--controllers", "pid"], "--controllers goes with one scenario, not 'all'"),
    (["run", "s5", "--controllers", "pid"], "--controllers goes with s1, s2, s3, s4 or a scenario file, not s5"),
])
def test_bad_controllers_are_one_line_errors(tmp_path, args, fragment):
    r = subprocess.run([*CLI, *args, "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("yaml, fragment", [
    ("controller: {kind: nmpc, nmpc: {solver: osqp}}", "controller.nmpc.solver: must be one of snopt, ipopt"),
    ("controller: {kind: nmpc, nmpc: {period: 0}}", "controller.nmpc.period: must be a finite number > 0"),
    ("controller: {kind: nmpc, nmpc: {tau_max: [1, 2]}}", "controller.nmpc.tau_max: must be one number or 3 (joints), finite and > 0"),
    ("controller: {kind: nmpc}\nnoise_variance: 1.0e-10\nestimator: {kind: ekf, sample_period: 0.01}",
     "estimator.sample_period: must divide controller.nmpc.period = 0.015625 s, got 0.01 s"),
    ("controller: {kind: nmpc}\nnoise_variance: 1.0e-10\nestimator: {kind: ekf, disturbance: true, "
     "feedforward: true}", "estimator.feedforward: is not for nmpc"),
    ("controller: {kind: tube_mpc, tube: {w_bar: [1, 1, 1]}}", "controller.tube: w_bar and delta_bar go together"),
    ("controller: {kind: tube_mpc, tube: {parameter_spread: 1.5}}", "controller.tube.parameter_spread: must be"),
    ("controller: {kind: tube_mpc, tube: {e_max: [1, 0, 1]}}", "controller.tube.e_max: must be 3 finite numbers"),
    ("controller: {kind: tube_mpc, mpc: {constraints: {output_max: [1, 1, 1]}}}",
     "controller.mpc.constraints: belong to pd_mpc"),
])
def test_bad_nmpc_and_tube_settings_name_the_field(yaml, fragment):
    with pytest.raises(ConfigError, match=None) as err:
        load_loop_config(data=yaml)
    assert fragment in str(err.value)


def test_run_s1_with_the_four_controllers(tmp_path):
    r = subprocess.run([*CLI, "run", "s1", "--controllers", "pid,pd_mpc,nmpc,tube_mpc", "--plant", "analytic",
                        "--t-final", "0.5", "--out", str(tmp_path / "s1"), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert list(m["controllers"]) == ["pid", "pd_mpc", "nmpc", "tube_mpc"]
    assert m["controllers"]["nmpc"]["nmpc"]["solves"] == 32  # 0.5 s at 1/64 s
    assert m["controllers"]["nmpc"]["nmpc"]["fallbacks"] == 0
    # S1's constant torques: the NMPC's disturbance estimate beats PID's integral by far after 0.5 s
    assert max(m["controllers"]["nmpc"]["final_abs_error"]) < max(m["controllers"]["pid"]["final_abs_error"]) / 10
    assert set(m["reduction_vs_pid"]) == {"pd_mpc", "nmpc", "tube_mpc"}
