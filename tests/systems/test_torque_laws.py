"""FreeFloatingTorqueLaw and FreeFloatingController: ports, the tau output against the law,
the logged-torque recomputation, the refusals at run time (non-finite signals, a dynamic
singularity) and the PID integrator."""

from __future__ import annotations

import re

from pathlib import Path

import numpy as np
import pytest

from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.systems.controllers import FreeFloatingController
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant
from ffsms_drake.systems.torque_laws import DynamicSingularityError, FreeFloatingTorqueLaw, free_floating_torque_law
from tests.helpers import fix_stop_inputs

ROBOTS = Path(__file__).parents[2] / "scenarios" / "robots"
EE = ("end_effector", [0.0, 0.0, 0.0])
_CACHE: dict = {}


def _robot(name):
    """(model, plant, plant context) of the thesis arm, planar4 (planar) or spatial7 (spatial)."""
    if name not in _CACHE:
        source, mode = {"thesis": (ffsms_urdf(FFSMSParameters.nominal()), "planar"),
                        "planar4": (ROBOTS / "planar4.urdf", "planar"),
                        "spatial7": (ROBOTS / "spatial7.urdf", "spatial")}[name]
        if isinstance(source, Path):
            model = FreeFloatingModel.from_file(source, end_effector=EE, mode=mode)
        else:
            model = FreeFloatingModel.from_string(source, end_effector=EE, mode=mode)
        plant = FreeFloatingPlant(source, end_effector=EE, mode=mode)
        _CACHE[name] = model, plant, plant.CreateDefaultContext()
    return _CACHE[name]


def _measured(name, q, qdot):
    _, plant, ctx = _robot(name)
    plant.set_initial_state(ctx, q, qdot)
    return plant.GetOutputPort("measured").Eval(ctx).copy()


def _regular_state(rng, name):
    model, *_ = _robot(name)
    while True:
        q = rng.uniform(-1.5, 1.5, model.n)
        if model.singularity_measure(q) > 0.05:
            return q, 0.5 * rng.normal(size=model.n)


def _law(name, space, kind):
    model, *_ = _robot(name)
    m = model.n if space == "joint" else (3 if model.mode == "planar" else 6)
    g = ControlGains.pid() if kind == "pid" else ControlGains.pd()
    ki = g.ki[0] if kind == "pid" else 0.0
    return FreeFloatingLaw(model, space, g.kp[0], g.kd[0], np.full(m, ki),
                           kp_null=10.0, kd_null=5.0)


CASES = [(name, space, kind) for name in ("thesis", "planar4", "spatial7")
         for space in ("joint", "cartesian") for kind in ("pd", "pid", "pd+mpc")]


@pytest.mark.parametrize("name,space,kind", CASES)
def test_ports_and_tau_against_the_law(rng, name, space, kind):
    law = _law(name, space, kind)
    n, m = law.n, law.m
    sys = free_floating_torque_law(law, use_mpc=kind == "pd+mpc", singularity_threshold=1e-3)
    # a joint-space law reads the plant's joint_measured [q, q'], a Cartesian one the whole vector
    size = 2 * n if space == "joint" else 2 * n + (8 if law.mode == "planar" else 26)
    assert sys.GetInputPort("desired").size() == 3 * m and sys.GetInputPort("measured").size() == size
    assert sys.HasInputPort("integral") == (kind == "pid")
    assert sys.HasInputPort("u_mpc") == (kind == "pd+mpc")
    # + the singularity stop's sigma_0 and shortfall (systems.singularity_stop)
    assert sys.num_input_ports() == 2 + (kind != "pd") + 2 * (space == "cartesian")
    assert sys.GetOutputPort("tau").size() == n and sys.GetOutputPort("error").size() == 2 * m
    ctx = sys.CreateDefaultContext()
    assert ctx.num_continuous_states() == 0 and ctx.num_discrete_state_groups() == 0
    fix_stop_inputs(sys, ctx)
    q, qdot = _regular_state(rng, name)
    y = _measured(name, q, qdot)[:size]
    d = rng.normal(size=3 * m)
    z = rng.normal(size=m) if kind == "pid" else None
    u = rng.normal(size=m) if kind == "pd+mpc" else None
    sys.GetInputPort("desired").FixValue(ctx, d)
    sys.GetInputPort("measured").FixValue(ctx, y)
    if z is not None:
        sys.GetInputPort("integral").FixValue(ctx, z)
    if u is not None:
        sys.GetInputPort("u_mpc").FixValue(ctx, u)
    tau = sys.GetOutputPort("tau").Eval(ctx)
    assert np.array_equal(tau, law.torque(d, y, z, u))
    # the integral / MPC input enters the torque (the ports are read)
    if kind != "pd":
        assert not np.allclose(tau, law.torque(d, y))
    err = sys.GetOutputPort("error").Eval(ctx)
    if space == "joint":
        assert np.abs(err - np.concatenate([d[:n] - q, d[n:2 * n] - qdot])).max() <= 1e-14
    else:
        assert np.array_equal(err, law.error(d, y))


@pytest.mark.parametrize("name,space,kind", [("planar4", "cartesian", "pid"),
                                             ("spatial7", "joint", "pd+mpc")])
def test_torque_series_equals_the_outputs(rng, name, space, kind):
    law = _law(name, space, kind)
    m = law.m
    sys = free_floating_torque_law(law, use_mpc=kind == "pd+mpc", singularity_threshold=1e-3)
    ctx = sys.CreateDefaultContext()
    fix_stop_inputs(sys, ctx)
    rows = 5
    states = [_regular_state(rng, name) for _ in range(rows)]
    measured = np.array([_measured(name, q, qd)[:law.layout.size] for q, qd in states])
    desired = rng.normal(size=(rows, 3 * m))
    integral = rng.normal(size=(rows, m)) if kind == "pid" else None
    u_mpc = rng.normal(size=(rows, m)) if kind == "pd+mpc" else None
    series = sys.torque_series(desired, measured, integral, u_mpc)
    assert series.shape == (rows, law.n)
    for i in range(rows):
        sys.GetInputPort("desired").FixValue(ctx, desired[i])
        sys.GetInputPort("measured").FixValue(ctx, measured[i])
        if integral is not None:
            sys.GetInputPort("integral").FixValue(ctx, integral[i])
        if u_mpc is not None:
            sys.GetInputPort("u_mpc").FixValue(ctx, u_mpc[i])
        assert np.array_equal(series[i], sys.GetOutputPort("tau").Eval(ctx))
    assert not np.allclose(series[0], series[1])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("port", ["tau", "error"])
def test_non_finite_measured_raises_with_the_time(rng, bad, port):
    law = _law("planar4", "cartesian", "pd")
    sys = free_floating_torque_law(law, singularity_threshold=1e-3)
    ctx = sys.CreateDefaultContext()
    ctx.SetTime(1.25)
    y = _measured("planar4", *_regular_state(rng, "planar4"))
    y[9] = bad
    fix_stop_inputs(sys, ctx)
    sys.GetInputPort("desired").FixValue(ctx, np.zeros(9))
    sys.GetInputPort("measured").FixValue(ctx, y)
    with pytest.raises(FloatingPointError, match=r"non-finite measured signals at t = 1\.250000 s"):
        sys.GetOutputPort(port).Eval(ctx)


def test_dynamic_singularity_stops_the_cartesian_law(rng):
    law = _law("thesis", "cartesian", "pd")
    sys = free_floating_torque_law(law, singularity_threshold=0.1)
    ctx = sys.CreateDefaultContext()
    ctx.SetTime(2.5)
    sys.GetInputPort("desired").FixValue(ctx, np.zeros(9))
    y = _measured("thesis", np.zeros(3), np.zeros(3))  # the stretched arm
    assert law.singularity_measure(y) < 1e-12
    sys.GetInputPort("measured").FixValue(ctx, y)
    sys.GetInputPort("shortfall").FixValue(ctx, [0.0])
    sys.GetInputPort("sigma_0").FixValue(ctx, [1.0])
    # below the threshold: zero torque (no 1 / det J*), and the shortfall rate threshold - det J* after it
    assert np.all(sys.GetOutputPort("tau").Eval(ctx) == 0.0)
    out = sys.GetOutputPort("tau_and_shortfall").Eval(ctx)
    assert np.all(out[:3] == 0.0) and out[3] == pytest.approx(0.1 - law.signed_singularity_measure(y), abs=1e-15)
    # nothing integrated yet: the monitor lets the run go on; once the shortfall is, it stops, with the time
    status = sys.singularity_status(ctx)
    assert status.severity() == status.Severity.kDidNothing
    sys.GetInputPort("shortfall").FixValue(ctx, [1e-9])
    status = sys.singularity_status(ctx)
    assert status.severity() == status.Severity.kReachedTermination
    assert re.search(r"t = 2\.500000 s: the singularity measure went below 0.1 in the step ending here \(.* now\) at q = ", status.message())
    # the error output does not stop: only the torque needs J*^-1
    assert sys.GetOutputPort("error").Eval(ctx).shape == (6,)
    # at a regular posture the same system computes a torque, with a zero shortfall rate
    q = np.array([0.3, 1.2, -0.8])
    y = _measured("thesis", q, np.zeros(3))
    assert law.singularity_measure(y) > 0.1
    sys.GetInputPort("measured").FixValue(ctx, y)
    sys.GetInputPort("shortfall").FixValue(ctx, [0.0])
    sys.GetInputPort("sigma_0").FixValue(ctx, [1.0])
    tau = sys.GetOutputPort("tau").Eval(ctx)
    assert np.all(np.isfinite(tau)) and np.any(tau != 0.0)
    assert np.array_equal(sys.GetOutputPort("tau_and_shortfall").Eval(ctx), np.append(tau, 0.0))
    assert sys.singularity_status(ctx).severity() == status.Severity.kDidNothing
    # the measure is det J*, signed: a start at negative det J* runs with sigma_0 = -1 (initialization event)
    det = np.linalg.det(law.model.J_star(q, law.base_pose(y)))
    assert sys.GetOutputPort("singularity_measure").Eval(ctx)[0] == pytest.approx(det, rel=1e-12)
    assert det > 0.1
    q_neg = np.array([0.3, -1.2, 0.8])
    y_neg = _measured("thesis", q_neg, np.zeros(3))
    sys.GetInputPort("measured").FixValue(ctx, y_neg)
    assert law.signed_singularity_measure(y_neg) < -0.1
    sys.GetInputPort("sigma_0").FixValue(ctx, [0.0])  # not known: |det J*|
    assert sys.GetOutputPort("tau_and_shortfall").Eval(ctx)[-1] == 0.0
    sys.GetInputPort("sigma_0").FixValue(ctx, [-1.0])  # a run that started at negative det J*
    assert sys.GetOutputPort("tau_and_shortfall").Eval(ctx)[-1] == 0.0
    # arriving at the positive det J* of q from there means det J* crossed zero: below, no torque
    sys.GetInputPort("measured").FixValue(ctx, y)
    out = sys.GetOutputPort("tau_and_shortfall").Eval(ctx)
    assert np.all(out[:3] == 0.0) and out[3] == pytest.approx(0.1 + det, rel=1e-12)
    # the joint-space law has no singularity check
    joint = free_floating_torque_law(_law("thesis", "joint", "pd"))
    jctx = joint.CreateDefaultContext()
    joint.GetInputPort("desired").FixValue(jctx, np.zeros(9))
    joint.GetInputPort("measured").FixValue(jctx, _measured("thesis", np.zeros(3), np.zeros(3))[:6])
    assert np.all(np.isfinite(joint.GetOutputPort("tau").Eval(jctx)))


def test_refusals():
    law = _law("thesis", "cartesian", "pd")
    with pytest.raises(ValueError, match="singularity_threshold is needed"):
        free_floating_torque_law(law)
    with pytest.raises(ValueError, match="singularity_threshold"):
        free_floating_torque_law(law, singularity_threshold=0.0)
    with pytest.raises(ValueError, match="singularity_threshold is needed"):
        FreeFloatingController(law)
    with pytest.raises(TypeError, match="must be a FreeFloatingLaw"):
        free_floating_torque_law(object(), singularity_threshold=0.1)
    with pytest.raises(ValueError, match="integral_time_step"):
        FreeFloatingController(_law("thesis", "joint", "pid"), integral_time_step=-0.01)


@pytest.mark.parametrize("name,space", [("planar4", "joint"), ("spatial7", "cartesian")])
@pytest.mark.parametrize("kind", ["pd", "pid", "pd+mpc"])
def test_controller_diagram(rng, name, space, kind):
    law = _law(name, space, kind)
    m = law.m
    c = FreeFloatingController(law, use_mpc=kind == "pd+mpc", singularity_threshold=1e-3)
    assert c.HasInputPort("u_mpc") == (kind == "pd+mpc")
    assert c.HasOutputPort("integral") == (kind == "pid")
    assert c.GetOutputPort("tau").size() == law.n and c.GetOutputPort("error").size() == 2 * m
    ctx = c.CreateDefaultContext()
    # + the singularity stop's shortfall (continuous) and sigma_0 (discrete) in Cartesian space
    assert ctx.num_continuous_states() == (m if kind == "pid" else 0) + (space == "cartesian")
    assert ctx.num_discrete_state_groups() == (space == "cartesian")
    q, qdot = _regular_state(rng, name)
    y = _measured(name, q, qdot)[:law.layout.size]
    d = rng.normal(size=3 * m)
    c.GetInputPort("desired").FixValue(ctx, d)
    c.GetInputPort("measured").FixValue(ctx, y)
    u = rng.normal(size=m) if kind == "pd+mpc" else None
    if u is not None:
        c.GetInputPort("u_mpc").FixValue(ctx, u)
    z = None
    if kind == "pid":
        z = rng.normal(size=m)
        c.set_initial_integral(ctx, z)
        assert np.array_equal(c.GetOutputPort("integral").Eval(ctx), z)
        # d/dt int e = e, the position half of the error; the law's shortfall stays 0 at a regular state
        e = law.error(d, y)[:m]
        integ = c.GetSubsystemByName("integral")
        de = integ.EvalTimeDerivatives(c.GetSubsystemContext(integ, ctx)).CopyToVector()
        assert np.abs(de - e).max() <= 1e-14
        if space == "cartesian":
            sf = c.GetSubsystemByName("law_shortfall")
            assert np.array_equal(sf.EvalTimeDerivatives(c.GetSubsystemContext(sf, ctx)).CopyToVector(), [0.0])
    assert np.array_equal(c.GetOutputPort("tau").Eval(ctx), law.torque(d, y, z, u))


def test_controller_discrete_integral(rng):
    law = _law("planar4", "joint", "pid")
    c = FreeFloatingController(law, integral_time_step=0.01)
    ctx = c.CreateDefaultContext()
    assert ctx.num_continuous_states() == 0
    assert ctx.num_discrete_state_groups() == 1 and ctx.get_discrete_state_vector().size() == 4
    q, qdot = _regular_state(rng, "planar4")
    y = _measured("planar4", q, qdot)[:law.layout.size]
    d = rng.normal(size=12)
    c.GetInputPort("desired").FixValue(ctx, d)
    c.GetInputPort("measured").FixValue(ctx, y)
    z = rng.normal(size=4)
    ctx.SetDiscreteState(z)
    assert np.array_equal(c.GetOutputPort("integral").Eval(ctx), z)
    assert np.array_equal(c.GetOutputPort("tau").Eval(ctx), law.torque(d, y, z))
    # one forward-Euler step: z + h e
    nxt = c.EvalUniquePeriodicDiscreteUpdate(ctx).get_vector().CopyToVector()
    assert np.abs(nxt - (z + 0.01 * (d[:4] - q))).max() <= 1e-14
