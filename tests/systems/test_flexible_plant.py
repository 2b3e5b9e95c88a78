"""The flexible plant: it converges to the rigid plant as the joints stiffen, conserves momentum,
and runs for a spatial robot from a file."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ffsms_drake.model.flexible_joints import JointFlexibility
from ffsms_drake.model.flexible_links import LinkFlexibility
from ffsms_drake.model.model_file import read_model_text
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.systems.flexible_plant import FlexiblePlant

THESIS = ffsms_urdf(FFSMSParameters.nominal())
Q0 = np.radians([45.0, 110.0, 40.0])


def _joints(k, d=2.0, n=3):
    return JointFlexibility((k,) * n, (d,) * n, (1e-4,) * n, (100.0,) * n)


def _run(fp, tau, t, q0, qd0, pose, momentum=None, error_control=False):
    b = DiagramBuilder()
    b.AddSystem(fp)
    src = b.AddSystem(ConstantVectorSource(tau))
    b.Connect(src.get_output_port(), fp.GetInputPort("tau"))
    sim = Simulator(b.Build())
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-10, max_step_size=1 / 256,
                                         use_error_control=True) if error_control else
                         SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=1 / 2048,
                                         use_error_control=False), sim)
    fc = fp.GetMyMutableContextFromRoot(sim.get_mutable_context())
    fp.set_initial_state(fc, q0, qd0, pose, momentum)
    m0 = fp.momentum(fc)
    sim.AdvanceTo(t)
    return fp.GetOutputPort("flexible_measured").Eval(fc), m0, fp.momentum(fc)


def test_flexible_joints_converge_to_the_rigid_plant_and_conserve_momentum():
    kw = dict(mode="planar", end_effector=("end_effector", [0, 0, 0]), h_cm=1.0)
    args = ([5.0, -3.0, 1.0], 0.5, Q0, [0.1, 0.0, 0.0], 0.2)
    rigid, _, _ = _run(FlexiblePlant(THESIS, joints=_joints(np.inf, 0.0), **kw), *args)
    positions, rates = [0, 1, 2, 6, 8, 9, 10], [3, 4, 5, 7, 11, 12, 13]  # q, theta0, x_E; their rates
    errors = []
    for k in (1e3, 1e4, 1e5):
        y, m0, m1 = _run(FlexiblePlant(THESIS, joints=_joints(k), **kw), *args)
        errors.append([np.abs(y[i] - rigid[i]).max() for i in (positions, rates)])
        assert m0[2] == pytest.approx(1.0, abs=1e-12)  # the h_CM asked for, rotors included
        assert np.abs(m1 - m0).max() < 1e-9
        assert np.abs(y[14:17] - y[:3]).max() > 0  # the motors lead their links: the springs deflect
    # the static deflection tau / k: positions converge as 1 / k; the springs' oscillation, excited by
    # the step of torque, leaves rate errors of amplitude tau / sqrt(k B), converging as 1 / sqrt(k)
    (p1, r1), (p2, r2), (p3, r3) = errors
    assert p2 < p1 / 5 and p3 < p2 / 5
    assert r2 < r1 and r3 < r2 / 2


def test_flexible_links_and_joints_on_a_spatial_file_robot_conserve_momentum():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scenarios" / "robots" / "spatial7.urdf"
    fp = FlexiblePlant(read_model_text(path), mode="spatial", end_effector=("end_effector", [0, 0, 0]),
                       joints=_joints(5e3, 1.0, 7),
                       links=LinkFlexibility(("link3", "link5"), (2e3, 2e3), (1.0, 1.0), 3))
    assert len(fp.rotor_joints) == 7 and len(fp.passive_joints) == 6
    q0 = np.radians([10, 40, 0, 70, 0, 30, 0])
    momentum = [0.5, -0.2, 0.1, 0.0, 0.0, 0.0]
    y, m0, m1 = _run(fp, [3.0, -2.0, 1.0, 1.0, 0.5, 0.2, 0.1], 0.1, q0, np.zeros(7), RotationMatrix(), momentum,
                     error_control=True)
    assert m0 == pytest.approx(momentum, abs=1e-12)
    assert np.abs(m1 - m0).max() < 1e-9
    assert y.size == fp.flexible_layout.size == 2 * 7 + 26 + 14 + 2 * 6  # the 6 pieces: strain gauges


def test_the_state_rebuilt_from_the_flexible_signals_is_the_plants_own():
    # the links', motors' and pieces' (strain gauges) signals, the base's attitude and rate: the
    # controller's model gets the velocities exactly, the positions up to the base's translation
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scenarios" / "robots" / "spatial7.urdf"
    kw = dict(mode="spatial", end_effector=("end_effector", [0, 0, 0]), joints=_joints(5e3, 1.0, 7),
              links=LinkFlexibility(("link3",), (2e3,), (1.0,), 3))
    fp, model = FlexiblePlant(read_model_text(path), **kw), FlexiblePlant(read_model_text(path), **kw)
    ctx = fp.CreateDefaultContext()
    pc = fp.plant_context(ctx)
    rng = np.random.default_rng(4)
    fp.set_initial_state(ctx, np.radians([10, 40, 0, 70, 0, 30, 0]), rng.normal(size=7), RotationMatrix())
    x = fp.plant.GetPositionsAndVelocities(pc)
    x[fp.plant.num_positions():] += 0.1 * rng.normal(size=fp.plant.num_velocities())  # motors and pieces move
    fp.plant.SetPositionsAndVelocities(pc, x)
    x = fp.plant.GetPositionsAndVelocities(pc)
    P = fp.momentum(ctx)[3:]
    mctx = model.CreateDefaultContext()
    model.state_from_measured(mctx, fp.GetOutputPort("flexible_measured").Eval(ctx), P)
    xm = model.plant.GetPositionsAndVelocities(model.plant_context(mctx))
    nq = fp.plant.num_positions()
    translation = [fp._base.position_start() + i for i in (4, 5, 6)]
    keep = [i for i in range(nq) if i not in translation]
    np.testing.assert_allclose(xm[keep], x[keep], atol=1e-12)
    np.testing.assert_allclose(xm[nq:], x[nq:], atol=1e-12)
