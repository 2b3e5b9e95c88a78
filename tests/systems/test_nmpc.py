"""The sampled NMPC controller (ffsms_drake.systems.nmpc) in closed loops built here with Drake:
perfect-model tracking of Section 4.5's joint path, failure handling, S1's disturbance rejected
by the offset-free estimate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, TriggerType
from pydrake.systems.primitives import LogVectorOutput

from ffsms_drake.control.gains import ControlGains
from ffsms_drake.diagrams.loop_config import LoopConfig, TrajectoryConfig
from ffsms_drake.diagrams.loop_start import initial_configuration, trajectory_of
from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.mpc.nmpc import NMPCSettings, NonlinearMPC
from ffsms_drake.systems.disturbance import TorqueDisturbance
from ffsms_drake.systems.nmpc import NMPC_STATS_FIELDS, NonlinearMPCController
from ffsms_drake.systems.planner import QuinticPlanner

PARAMS = FFSMSParameters.nominal()
PERIOD = 1.0 / 64.0
S1_TRAJECTORY = TrajectoryConfig(space="cartesian", start=[0.2675, 1.9220, 195.0], end=[-2.0, 1.8, 170.0])
S1_DISTURBANCE = (12.0, 6.0, 4.0)


def run_loop(t_final, *, trajectory=None, settings=None, disturbance=None, gain=0.5, patch=None, plant="analytic"):
    """Planner -> NMPC -> (+ disturbance) -> plant, integrated like auto_simulator (RK3, 1/1024 s).

    Returns (t, desired (n, 9), measured (n, 14), tau (n, 3), stats dict, controller)."""
    cfg = LoopConfig()
    if trajectory is not None:
        cfg = dataclasses.replace(cfg, trajectory=trajectory)
    traj = trajectory_of(cfg)
    b = DiagramBuilder()
    pl = b.AddNamedSystem("plant", make_plant(plant, PARAMS))
    planner = b.AddNamedSystem("planner", QuinticPlanner(traj))
    ocp = NonlinearMPC(PARAMS, cfg.trajectory.space, settings or NMPCSettings())
    if patch is not None:
        patch(ocp)
    ctrl = b.AddNamedSystem("nmpc", NonlinearMPCController(ocp, traj.evaluate, period=PERIOD,
                                                           fallback_gains=ControlGains.pd(), disturbance_gain=gain))
    b.Connect(pl.GetOutputPort("measured"), ctrl.GetInputPort("measured"))
    b.Connect(planner.GetOutputPort("desired"), ctrl.GetInputPort("desired"))
    tau = ctrl.GetOutputPort("tau")
    if disturbance is not None:
        dist = b.AddNamedSystem("disturbance", TorqueDisturbance(disturbance))
        b.Connect(tau, dist.GetInputPort("tau"))
        tau = dist.GetOutputPort("tau_total")
    b.Connect(tau, pl.GetInputPort("tau"))
    logs = [LogVectorOutput(port, b, 1.0 / 256.0) for port in
            (planner.GetOutputPort("desired"), pl.GetOutputPort("measured"), ctrl.GetOutputPort("tau"))]
    # every integrator step (1/1024 s): each sample's row at least once
    ctrl.solve_log = LogVectorOutput(ctrl.GetOutputPort("solve_time"), b, publish_triggers={TriggerType.kPerStep},
                                     publish_period=0.0)
    diagram = b.Build()
    sim = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-10,
                                         max_step_size=1.0 / 1024.0, use_error_control=False), sim)
    ctx = sim.get_mutable_context()
    pl.set_initial_state(pl.GetMyMutableContextFromRoot(ctx), *initial_configuration(cfg, PARAMS))
    sim.AdvanceTo(t_final)
    t = logs[0].FindLog(ctx).sample_times()
    des, meas, taus = (lg.FindLog(ctx).data().T for lg in logs)
    stats = dict(zip(NMPC_STATS_FIELDS, ctrl.GetOutputPort("stats").Eval(ctrl.GetMyContextFromRoot(ctx))))
    ctrl.solve_times = NonlinearMPCController.solve_times_from_log(ctrl.solve_log.FindLog(ctx).data().T)
    return t, des, meas, taus, stats, ctrl


def test_perfect_model_tracks_the_section_4_5_path():
    # the whole 6 s run (384 solves) takes about 5 s here
    t, des, meas, taus, stats, ctrl = run_loop(6.0)
    err = np.abs(des[:, 0:3] - meas[:, 0:3]).max()
    assert err < 1e-6, err
    assert t[-1] == pytest.approx(6.0)
    assert stats["solves"] == 384  # a sample at every 1/64 s on [0, 6)
    assert stats["failures"] == 0 and stats["fallbacks"] == 0
    s = NonlinearMPCController.solve_time_summary(ctrl.solve_times)
    assert s["count"] == stats["solves"] and 0 < s["median"] <= s["p95"] <= s["max"]
    # the arm did move: a tracking error this small is not a plant at rest
    assert np.abs(meas[-1, 0:3] - meas[0, 0:3]).max() > 1.0


def test_forced_failure_falls_back_to_pd_and_counts():
    # a budget no solve can meet: every solve fails, no plan ever exists, the PD law applies
    t, des, meas, taus, stats, _ = run_loop(0.25, settings=NMPCSettings(time_budget=1e-7))
    assert stats["solves"] == 16 and stats["failures"] == 16 and stats["fallbacks"] == 16
    assert np.all(np.isfinite(taus))
    assert np.abs(des[:, 0:3] - meas[:, 0:3]).max() < 1e-3  # the PD law still tracks


def _failing_every_other_solve(ocp, nan=False):
    solve = ocp.solve
    calls = [0]

    def patched(*args, **kwargs):
        sol = solve(*args, **kwargs)
        calls[0] += 1
        if calls[0] % 2 == 0:
            u = np.full_like(sol.u, np.nan) if nan else sol.u
            return dataclasses.replace(sol, u=u, success=nan)  # nan: "success" with NaN torques
        return sol

    ocp.solve = patched


@pytest.mark.parametrize("nan", [False, True])
def test_a_failed_solve_uses_the_shifted_plan(nan):
    t, des, meas, taus, stats, _ = run_loop(0.5, patch=lambda ocp: _failing_every_other_solve(ocp, nan))
    assert stats["solves"] == 32 and stats["failures"] == 16 and stats["fallbacks"] == 0
    assert np.all(np.isfinite(taus))
    assert np.abs(des[:, 0:3] - meas[:, 0:3]).max() < 1e-6  # the plan's next torque is as good


def test_torque_limit_holds_in_the_loop():
    tm = 20.0
    t, des, meas, taus, stats, _ = run_loop(0.25, trajectory=S1_TRAJECTORY, disturbance=S1_DISTURBANCE,
                                            settings=NMPCSettings(tau_max=(tm, tm, tm)))
    assert np.abs(taus).max() <= tm  # exactly: the applied torque is clipped (IPOPT relaxes its bounds by 1e-8)
    assert np.abs(taus).max() > 0.99 * tm  # binding: the disturbance alone needs 12 N m plus the path
    assert stats["failures"] == 0


def test_s1_disturbance_is_rejected_by_the_estimate():
    errs = {}
    for gain in (0.0, 0.5):
        t, des, meas, *_ = run_loop(0.5, trajectory=S1_TRAJECTORY, disturbance=S1_DISTURBANCE, gain=gain)
        late = t >= 0.25  # after the estimate has converged (ratio 0.5 per 1/64 s)
        errs[gain] = np.abs(des[late, 0:3] - meas[late, 8:11]).max(axis=0)
    # without the estimate the re-planning leaves an offset of several 1e-6 m; with it, 20x less
    assert np.all(errs[0.5] < errs[0.0] / 10), errs
    assert errs[0.0][:2].max() > 5e-6


def test_bad_controller_arguments():
    ocp = NonlinearMPC(PARAMS, "joint", NMPCSettings())
    traj = trajectory_of(LoopConfig())
    with pytest.raises(ValueError, match="period"):
        NonlinearMPCController(ocp, traj.evaluate, period=0.0, fallback_gains=ControlGains.pd())
    with pytest.raises(ValueError, match="disturbance_gain"):
        NonlinearMPCController(ocp, traj.evaluate, period=PERIOD, fallback_gains=ControlGains.pd(),
                               disturbance_gain=2.5)
    with pytest.raises(ValueError, match="fallback_gains"):
        NonlinearMPCController(ocp, traj.evaluate, period=PERIOD, fallback_gains=(1, 2))


def test_output_offset_tracks_the_measured_pose_with_wrong_kinematics():
    # the controller's links 5 % longer than the plant's: its model puts the end-effector centimetres
    # off; the output offset makes the plan track the measured pose instead
    p = PARAMS
    wrong = type(p)(m=p.m, I=p.I, l=tuple(1.05 * v for v in p.l), r=tuple(1.05 * v for v in p.r))

    def with_wrong_model(ocp):
        ocp.__init__(wrong, ocp.space, ocp.settings)

    t, des, meas, *_ = run_loop(0.5, trajectory=S1_TRAJECTORY, patch=with_wrong_model)
    err = np.abs(des[:, 0:3] - meas[:, 8:11]).max()
    assert err < 1e-4, err
