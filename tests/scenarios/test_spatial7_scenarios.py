"""The spatial 7-joint arm's analogues of S1, S2 and S5 (``spatial7_s1|s2|s5.yaml``, issue #27).

What each must show, on the shipped files: S1's integral action rejecting the constant
disturbance that leaves PD a steady error; S2's PD + MPC reducing PID's error under the
misestimated model; S5's momentum [h; P] kept by both plants (Drake's sums on the logged base
and joint states) and tracked to rounding when the model knows it, not when it is 20 % low.
"""

import numpy as np
import pytest

from ffsms_drake.cli.run import ROBOT_DRIVER, SCENARIOS
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.loop_start import file_model
from ffsms_drake.model.free_floating import BASE_JOINT
from ffsms_drake.model.signals import MeasuredLayout
from ffsms_drake.scenarios.robot import ROBOT_SCENARIOS, load_robot_scenario

NEW = ("spatial7_s1", "spatial7_s2", "spatial7_s5")


def test_the_scenarios_are_shipped_and_registered():
    for name in NEW:
        assert name in ROBOT_SCENARIOS and SCENARIOS[name] == ROBOT_DRIVER
        sc = load_robot_scenario(name)
        assert sc.base.robot.resolved_mode == "spatial" and {"pd", "pid", "pd_mpc"} <= set(sc.controllers)
    s2 = load_robot_scenario("spatial7_s2").base
    assert set(s2.model.inertia_factors) == set(file_model(s2).body_names)  # every link misestimated
    s5 = load_robot_scenario("spatial7_s5").base
    assert len(s5.momentum) == 6 and all(s5.momentum[3:])  # linear momentum too
    assert np.allclose(s5.model.momentum, 0.8 * np.array(s5.momentum), rtol=1e-15, atol=0)


def _spatial_momentum(cfg, measured):
    """[h; P] about the CM and the CM's position of each logged row (q, q', base pose and twist),
    by Drake's sums."""
    model = file_model(cfg)
    plant, lay = model.plant, MeasuredLayout(model.n, "spatial")
    ctx = plant.CreateDefaultContext()
    bj = plant.GetJointByName(BASE_JOINT)
    qi = [plant.GetJointByName(j).position_start() for j in model.joint_names]
    vi = [plant.GetJointByName(j).velocity_start() for j in model.joint_names]
    out = []
    for y in measured:
        x, v = np.zeros(plant.num_positions()), np.zeros(plant.num_velocities())
        x[bj.position_start():bj.position_start() + 7] = np.concatenate([y[lay.base_quaternion], y[lay.base_position]])
        v[bj.velocity_start():bj.velocity_start() + 6] = y[lay.base_twist]
        x[qi], v[vi] = y[lay.q], y[lay.qdot]
        plant.SetPositions(ctx, x)
        plant.SetVelocities(ctx, v)
        p_cm = plant.CalcCenterOfMassPositionInWorld(ctx)
        L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_cm)
        out.append(np.concatenate([L.rotational(), L.translational(), p_cm]))
    return np.array(out), plant.CalcTotalMass(ctx)


def test_s5_momentum_is_kept_by_both_plants_and_a_known_one_is_tracked_to_rounding():
    sc = load_robot_scenario("spatial7_s5")
    runs = {p: simulate(sc.run_config("pd", plant=p)) for p in ("multibody", "analytic")}
    mb, red = runs["multibody"], runs["analytic"]
    assert mb.t[-1] == pytest.approx(6.0)
    assert np.abs(mb.measured - red.measured).max() < 1e-9  # the two plants, closed loop, 6 s
    P = np.array(sc.base.momentum[3:])
    for r in (mb, red):
        L, mass = _spatial_momentum(sc.base, r.measured[::64])
        assert np.abs(L[:, :6] - np.array(sc.base.momentum)).max() < 1e-9
        # the CM drifts at P / M from the origin (1.3 cm/s): the base pose is integrated, not placed
        assert np.abs(L[:, 6:] - np.outer(r.t[::64], P) / mass).max() < 1e-9
    misestimated = np.abs(mb.error[:, :6]).max()
    known = sc.run_config("pd")
    known.model.momentum = None  # the plant's: the model knows it
    exact = np.abs(simulate(known).error[:, :6]).max()
    # measured 3.7e-13 and 1.1e-5: the arm starts moving against the drift (``loop_start._start_rate``),
    # so what is left is the misestimate's own
    assert exact < 1e-9 and misestimated > 1e-6


def test_s1_integral_action_rejects_the_constant_disturbance():
    sc = load_robot_scenario("spatial7_s1")
    final = {r: np.abs(simulate(sc.run_config(r)).error[-1, :6]).max() for r in ("pd", "pid")}
    # PD keeps a steady error against d (measured 4.6e-3); PID's integral removes it (8.2e-6)
    assert final["pd"] > 1e-3 and final["pid"] < 1e-2 * final["pd"]


def test_s2_pd_mpc_reduces_pids_error_under_the_misestimated_model():
    sc = load_robot_scenario("spatial7_s2")
    e = {r: np.abs(simulate(sc.run_config(r)).error[:, :7]).max(axis=0) for r in ("pid", "pd_mpc")}
    assert e["pid"].max() > 1e-5  # the misestimate costs PID 5.8e-5 rad (1e-12 with the file's model)
    assert np.all(e["pd_mpc"] < 0.6 * e["pid"])  # measured 51 % less on every joint


def test_s2_monte_carlo_on_the_model_runs_on_either_plant(tmp_path):
    from ffsms_drake.scenarios.montecarlo import sweep

    rows = {}
    for plant in ("multibody", "analytic"):
        s = sweep(tmp_path / plant, samples=2, seed=0, workers=1, plant=plant, perturb="model", t_final=0.2,
                  robot_scenario="spatial7_s2", report=True)
        assert s["ok"] == 2 and s["failed"] == 0
        rows[plant] = (tmp_path / plant / "samples.csv").read_text().splitlines()
    text = (tmp_path / "analytic" / "REPORT.md").read_text()
    assert "reduced-dynamics (analytic) plant" in text
    a = np.genfromtxt(rows["multibody"][1:], delimiter=",")[:, 5:]
    b = np.genfromtxt(rows["analytic"][1:], delimiter=",")[:, 5:]
    assert np.allclose(a, b, rtol=1e-9, atol=1e-12)  # the same sampled factors and errors
