"""The reduced-dynamics plant of a file robot (``plant: analytic``) against its MultibodyPlant.

Open loop on each shipped robot (planar4, spatial7): the same joint torques drive both plants
from the same start, with a non-zero momentum (angular and linear) and perturbed inertias, and at zero
momentum; every measured signal agrees to 1e-9 over 6 s, and the momentum about the CM, by
Drake's own sums on each plant's MultibodyPlant state, stays the set value to 1e-9.
"""

import functools

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.common.eigen_geometry import Quaternion
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Sine

from ffsms_drake.diagrams.plants import make_file_plant
from ffsms_drake.model.arm_model import ModelError
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.inertia_factors import apply_inertia_factors
from ffsms_drake.model.signals import MeasuredLayout
from ffsms_drake.scenarios.scenario import SCENARIO_DIR

EE = ("end_effector", [0.0, 0.0, 0.0])
ROBOTS = {"planar4": "planar", "spatial7": "spatial"}
MOMENTUM = {"planar": [0.4, -0.3, 6.0], "spatial": [3.0, -2.0, 4.0, 0.6, 0.2, -0.5]}  # (P_x, P_y, h_z), [h; P]
FACTORS = {"link2": 1.3, "base": 0.9}


def _path(robot):
    return SCENARIO_DIR / "robots" / f"{robot}.urdf"


@functools.cache
def _open_loop(kind, robot, moving):
    """6 s of sine torques from (q0, q0'), logged every 0.01 s; RK5 with error control at 1e-14
    (at 1e-12 the two plants differ by 1.4e-8 on spatial7, whose tool roll spins up to 69 rad:
    integration error, which halves the difference per decade of accuracy)."""
    mode = ROBOTS[robot]
    b = DiagramBuilder()
    plant = b.AddSystem(make_file_plant(kind, _path(robot), mode=mode, end_effector=EE))
    n = plant.n
    src = b.AddSystem(Sine(np.linspace(2.0, 0.5, n), np.linspace(0.9, 2.3, n), np.linspace(0.0, 1.3, n)))
    b.Connect(src.get_output_port(0), plant.GetInputPort("tau"))
    log = LogVectorOutput(plant.GetOutputPort("measured"), b, 0.01)
    log_x = LogVectorOutput(plant.GetOutputPort("multibody_state"), b, 0.01)
    sim = Simulator(b.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-14, max_step_size=0.1,
                                         use_error_control=True), sim)
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    plant.set_inertia_factors(pc, FACTORS)
    att = 0.3 if mode == "planar" else RotationMatrix(RollPitchYaw([0.1, 0.2, 0.3]))
    plant.set_initial_state(pc, np.radians(np.linspace(20.0, 60.0, n)), np.full(n, 0.1), att,
                            MOMENTUM[mode] if moving else None)
    sim.AdvanceTo(6.0)
    final = pc.get_continuous_state_vector().CopyToVector() if kind == "analytic" else None
    return (log.FindLog(ctx).sample_times(), log.FindLog(ctx).data().T.copy(), log_x.FindLog(ctx).data().T.copy(),
            final)


def _momenta(robot, states):
    """[h; P] about the CM (world) and the CM position of each MultibodyPlant state, by Drake's
    sums (inertias as the run's)."""
    model = FreeFloatingModel.from_file(_path(robot), mode=ROBOTS[robot], end_effector=EE)
    plant = model.plant
    ctx = plant.CreateDefaultContext()
    apply_inertia_factors(plant, ctx, FACTORS)
    out = []
    for x in states:
        plant.SetPositionsAndVelocities(ctx, x)
        p_cm = plant.CalcCenterOfMassPositionInWorld(ctx)
        L = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_cm)
        out.append((np.concatenate([L.rotational(), L.translational()]), p_cm, plant.CalcTotalMass(ctx)))
    return out


@pytest.mark.parametrize("moving", [True, False])
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_reduced_plant_agrees_with_the_multibody_plant_to_1e_9(robot, moving):
    t, mb, _, _ = _open_loop("multibody", robot, moving)
    t2, red, _, state = _open_loop("analytic", robot, moving)
    assert np.array_equal(t, t2) and t[-1] == pytest.approx(6.0)
    n = 4 if robot == "planar4" else 7
    assert np.ptp(mb[:, :n], axis=0).min() > 0.3  # every joint moves: a real test of the dynamics
    assert np.abs(mb - red).max() < 1e-9
    if ROBOTS[robot] == "spatial":
        assert abs(np.linalg.norm(state[:4]) - 1.0) < 1e-12  # the integrated quaternion stays unit


@pytest.mark.parametrize("moving", [True, False])
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_momentum_is_conserved_at_the_set_value_on_both_plants(robot, moving):
    """The full momentum [h; P] about the CM of each plant's MultibodyPlant state (Drake's sums)
    stays the set value to 1e-9 over 6 s, and the CM moves at P / M from the origin (the reduced
    plant's base position is integrated, not placed)."""
    mode = ROBOTS[robot]
    m = np.array(MOMENTUM[mode]) if moving else np.zeros(3)
    six = np.array([0.0, 0.0, m[2], m[0], m[1], 0.0]) if mode == "planar" else (m if moving else np.zeros(6))
    for kind in ("multibody", "analytic"):
        t, _, x, _ = _open_loop(kind, robot, moving)
        rows = _momenta(robot, x[::10])
        L = np.array([r[0] for r in rows])
        p = np.array([r[1] for r in rows])
        assert np.abs(L - six).max() < 1e-9, kind
        assert np.abs(p - np.outer(t[::10], six[3:]) / rows[0][2]).max() < 1e-9, kind


def test_setters_refuse_bad_input_naming_it():
    plant = make_file_plant("analytic", _path("planar4"), mode="planar", end_effector=EE)
    ctx = plant.CreateDefaultContext()
    with pytest.raises(ModelError, match="link 'wing'"):
        plant.set_inertia_factors(ctx, {"wing": 1.1})
    with pytest.raises(ModelError, match="link 'link1' must be a finite number > 0"):
        plant.set_inertia_factors(ctx, {"link1": -1.0})
    with pytest.raises(ModelError, match="momentum"):
        plant.set_initial_state(ctx, np.zeros(4), None, 0.0, [1.0, 2.0])
    with pytest.raises(ModelError, match="q must be 4"):
        plant.set_initial_state(ctx, np.zeros(3))


def test_the_context_holds_the_parameters():
    """Two contexts of one plant keep their own inertia factors and momentum (a sweep's samples)."""
    plant = make_file_plant("analytic", _path("spatial7"), mode="spatial", end_effector=EE)
    q = np.radians([0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0])
    ctxs = [plant.CreateDefaultContext() for _ in range(2)]
    plant.set_inertia_factors(ctxs[0], {"link3": 2.0})
    plant.set_initial_state(ctxs[0], q, None, None, [0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    plant.set_initial_state(ctxs[1], q)
    lay = MeasuredLayout(7, "spatial")
    ys = [plant.GetOutputPort("measured").Eval(c).copy() for c in ctxs]
    assert np.abs(ys[1][lay.base_twist]).max() == 0.0  # at rest, zero momentum
    assert np.abs(ys[0][lay.base_twist][:3]).max() > 1e-4  # turning with h
    assert not np.allclose(ys[0][lay.base_position], ys[1][lay.base_position])  # another CM: link3 heavier
    assert np.array_equal(plant.GetOutputPort("measured").Eval(ctxs[1]), ys[1])  # the first left no trace
    assert np.array_equal(plant.GetOutputPort("joint_measured").Eval(ctxs[0]), np.concatenate([q, np.zeros(7)]))
    X = RigidTransform(Quaternion(ys[0][lay.base_quaternion]), ys[0][lay.base_position])
    assert np.allclose(X.rotation().matrix(), np.eye(3), atol=1e-15)


def test_on_the_thesis_arm_it_equals_the_closed_form_analytic_plant():
    """The general reduced plant on the thesis arm's URDF and the thesis's own closed-form plant
    (``AnalyticFFSMSPlant``): the same 14 measured signals at random states with h_CM != 0, and over
    6 s of the same torques (two implementations of Eq. (2-56) and Eq. (2-28), one on Drake's sums)."""
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.model.urdf import ffsms_urdf
    from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant
    from ffsms_drake.systems.reduced_plant import ReducedFreeFloatingPlant

    params, h = FFSMSParameters.nominal(), 3.0
    general = ReducedFreeFloatingPlant(FreeFloatingModel.from_string(ffsms_urdf(params), end_effector=EE,
                                                                     mode="planar"))
    thesis = AnalyticFFSMSPlant(params, h)
    cg, ct = general.CreateDefaultContext(), thesis.CreateDefaultContext()
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd, th0 = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi)
        general.set_initial_state(cg, q, qd, th0, h)
        thesis.set_initial_state(ct, q, qd, th0)
        a, b = general.GetOutputPort("measured").Eval(cg), thesis.GetOutputPort("measured").Eval(ct)
        assert np.abs(a - b).max() < 1e-11
    logs = []
    for plant in (general, thesis):
        b = DiagramBuilder()
        b.AddSystem(plant)
        src = b.AddSystem(Sine([12.0, 6.0, 2.0], [0.9, 1.7, 2.3], [0.0, 0.6, 1.3]))
        b.Connect(src.get_output_port(0), plant.GetInputPort("tau"))
        log = LogVectorOutput(plant.GetOutputPort("measured"), b, 0.01)
        sim = Simulator(b.Build())
        ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-12, max_step_size=0.1,
                                             use_error_control=True), sim)
        pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
        q0 = np.radians([45.0, 110.0, 40.0])
        if plant is general:
            plant.set_initial_state(pc, q0, None, 0.0, h)
        else:
            plant.set_initial_state(pc, q0)
        sim.AdvanceTo(6.0)
        logs.append(log.FindLog(sim.get_context()).data())
    assert np.ptp(logs[1][:3], axis=1).min() > 0.05
    print(f"general vs closed-form analytic plant, 6 s: {np.abs(logs[0] - logs[1]).max():.1e}")
    assert np.abs(logs[0] - logs[1]).max() < 1e-9
