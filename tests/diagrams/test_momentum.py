"""Angular momentum h_CM != 0 on the thesis's planar 3-link arm (issue #18).

Open loop: the two plants agree and conserve h_CM (computed from each plant's own model, not
from its ``h_cm`` attribute); with the arm at rest the base turns at h / D (Eq. (2-28)).
Closed loop: the plants agree; a model that knows h tracks to rounding (Cartesian and joint
space); a misestimated h costs orders of magnitude, and PD + MPC recovers part of it. The
general Cartesian law on the thesis's URDF equals the thesis's law at h = 0 and, at h != 0,
makes the true plant's end-effector acceleration the commanded one (checked on the analytic
model, not the law's own). ``initial_configuration`` starts the arm against the drift.
"""

import functools

import numpy as np
import pytest

from ffsms_drake.control.gains import ControlGains
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.controller_parts import momentum_law
from ffsms_drake.diagrams.loop_start import initial_configuration, trajectory_of
from ffsms_drake.diagrams.open_loop import simulate_open_loop
from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.model.kinematics import (
    det_generalized_jacobian,
    end_effector_velocity,
    momentum_drift,
    momentum_terms,
)
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import reduced_model
from ffsms_drake.model.signals import THETA0, THETA0DOT, XDOT, X, measured_from_state
from ffsms_drake.scenarios.scenario import load_scenario
from ffsms_drake.systems.controllers import CartesianController, FreeFloatingController
from ffsms_drake.systems.multibody_plant import MultibodyFFSMSPlant

NOMINAL = FFSMSParameters.nominal()
CONSTANT_TORQUE = np.array([3.0, -2.0, 1.0])  # N m


# ---- open loop --------------------------------------------------------------------------------
@functools.cache
def _open_loop(kind, h, torque):
    """6 s from rest at Table 4-1's start under a constant torque (a Sine of frequency 0 and phase
    pi / 2), RK5 with error control at accuracy 1e-12, logged every 0.01 s."""
    return simulate_open_loop(plant_kind=kind, h_cm=h, accuracy=1e-12, integration_scheme="runge_kutta5",
                              amplitudes=np.array(torque), frequencies=np.zeros(3), phases=np.full(3, np.pi / 2))


def _multibody_momentum(mb, pc, x):
    """(h about the CM, |linear momentum|, |CM|) of MultibodyPlant state x, Drake's own sums."""
    mb.plant.SetPositionsAndVelocities(pc, x)
    p_cm = mb.plant.CalcCenterOfMassPositionInWorld(pc)
    L = mb.plant.CalcSpatialMomentumInWorldAboutPoint(pc, p_cm)
    return L.rotational()[2], np.abs(L.translational()).max(), np.abs(p_cm).max()


def _analytic_state_momentum(mb, pc, s):
    """h about the CM of the analytic plant's state s = (theta0, q, theta0', q'), by Drake: the state
    placed in a MultibodyPlant (CM at the origin, base linear velocity from zero linear momentum),
    so theta0' is checked against Drake's sums, not against Eq. (2-28)."""
    base, joints = mb.handles["base_joint"], mb.handles["joints"]
    base.set_translation(pc, [0.0, 0.0])
    base.set_rotation(pc, s[0])
    for j, qi in zip(joints, s[1:4]):
        j.set_angle(pc, qi)
    p_cm = mb.plant.CalcCenterOfMassPositionInWorld(pc)
    base.set_translation(pc, -p_cm[:2])
    v = np.zeros(mb.plant.num_velocities())
    ixy = [base.velocity_start(), base.velocity_start() + 1]
    rest = [base.velocity_start() + 2] + [j.velocity_start() for j in joints]
    v[rest] = [s[4], *s[5:8]]
    M = mb.plant.CalcMassMatrix(pc)  # rows x, y of M v are the linear momentum
    v[ixy] = np.linalg.solve(M[np.ix_(ixy, ixy)], -M[np.ix_(ixy, rest)] @ v[rest])
    mb.plant.SetVelocities(pc, v)
    p_cm = mb.plant.CalcCenterOfMassPositionInWorld(pc)
    return mb.plant.CalcSpatialMomentumInWorldAboutPoint(pc, p_cm).rotational()[2]


@pytest.mark.parametrize("h", [20.0, -35.0])
@pytest.mark.parametrize("torque", [(0.0, 0.0, 0.0), tuple(CONSTANT_TORQUE)])
def test_open_loop_plants_agree_and_conserve_momentum(h, torque):
    """Measured (h = 20 / -35, zero / constant torque): plants apart by 1.3e-15 / 2.2e-15 /
    1.4e-15 / 2.3e-15; h drift multibody 2.8e-14 / 1.2e-13 / 4.3e-14 / 1.8e-13, linear momentum
    <= 6.7e-14, CM <= 1e-15; analytic by Eq. (2-29) <= 5.7e-14, by Drake on its states <= 2.8e-14."""
    a, m = _open_loop("analytic", h, torque), _open_loop("multibody", h, torque)
    assert np.array_equal(a.t, m.t) and a.t[-1] == pytest.approx(6.0)
    # (a) the same motion; non-trivial: the base turns by 0.085 rad or more (zero torque: the drift)
    assert np.abs(a.measured - m.measured).max() < 1e-12
    assert np.abs(a.measured[-1, THETA0] - a.measured[0, THETA0]) > 0.05
    if any(torque):
        assert np.ptp(a.measured[:, :3], axis=0).min() > 0.5
    # (b) h_CM conserved: the multibody plant's by Drake about its CM, the analytic one's by
    # h = D theta0' + D_q q' (Eq. (2-28), Eq. (2-29)) and by Drake on the analytic state
    mb = MultibodyFFSMSPlant(NOMINAL)  # h_cm 0: only its MultibodyPlant's sums are used
    pc = mb.plant.CreateDefaultContext()
    hs, lin, cm = np.array([_multibody_momentum(mb, pc, x) for x in m.multibody_state]).T
    assert np.abs(hs - h).max() < 1e-12, f"multibody h drift {np.abs(hs - h).max():.1e}"
    assert lin.max() < 1e-12 and cm.max() < 1e-12
    h_eq = np.array([momentum_terms(NOMINAL, s[1:4])[0] * s[4] + momentum_terms(NOMINAL, s[1:4])[1] @ s[5:8]
                     for s in a.state])
    assert np.abs(h_eq - h).max() < 1e-12, f"analytic h drift {np.abs(h_eq - h).max():.1e}"
    h_drake = np.array([_analytic_state_momentum(mb, pc, s) for s in a.state[::50]])
    assert np.abs(h_drake - h).max() < 1e-12, f"analytic state, Drake's h {np.abs(h_drake - h).max():.1e}"


@pytest.mark.parametrize("h", [20.0, -35.0])
@pytest.mark.parametrize("kind", ["analytic", "multibody"])
def test_arm_at_rest_base_turns_at_h_over_D(kind, h):
    """Eq. (2-28) at q' = 0: theta0' = h / D (measured: equal to 2e-16 relative); theta0 then drifts
    monotonically, (theta0(t) - theta0(0)) / (h t / D) - 1 = 1.5e-4 / -2.6e-4 at 0.1 s and
    0.9 % / -1.5 % at 6 s, for h = 20 / -35 (the arm, loaded by the spin, moves by 3e-3 to 2e-2 rad)."""
    r = _open_loop(kind, h, (0.0, 0.0, 0.0))
    y0 = r.measured[0]
    assert np.all(y0[3:6] == 0.0)
    w = h / momentum_terms(NOMINAL, y0[:3])[0]
    assert y0[THETA0DOT] == pytest.approx(w, rel=1e-14)
    th = r.measured[:, THETA0]
    assert np.all(np.sign(h) * np.diff(th) > 0)
    assert (th[10] - th[0]) / (w * r.t[10]) == pytest.approx(1.0, abs=1e-3)
    assert (th[-1] - th[0]) / (w * r.t[-1]) == pytest.approx(1.0, abs=0.03)
    assert np.ptp(r.measured[:, :3], axis=0).min() > 1e-3  # the joints are not held: the spin loads them


# ---- closed loop --------------------------------------------------------------------------------
@functools.cache
def _closed(scenario, run, plant, h, factor=None, disturbance=True, kind=None):
    cfg = load_scenario(scenario).run_config(run, plant=plant, h_cm=h, model_factor=factor)
    if not disturbance:
        cfg.disturbance = [0.0, 0.0, 0.0]
    if kind is not None:
        cfg.controller.kind = kind
    return simulate(cfg)


def _max_e(r):
    return np.abs(r.error[:, :3]).max(axis=0)


@pytest.mark.parametrize("run, bound", [("pid", 5e-11), ("pd_mpc", 5e-10)])
def test_closed_loop_plants_agree_with_momentum(run, bound):
    """S1 (with its disturbance) at h = 20, the model exact (the general Cartesian law). Measured:
    analytic vs multibody 5.4e-12 (PID), 6.6e-11 (PD + MPC) over the 14 signals."""
    a, m = (_closed("s1", run, p, 20.0) for p in ("analytic", "multibody"))
    assert a.config.controller_h_cm() == a.config.plant_h_cm() == 20.0
    assert np.array_equal(a.t, m.t) and a.t[-1] == pytest.approx(6.0)
    d = np.abs(a.measured - m.measured).max()
    assert d < bound, f"{run}: plants apart by {d:.2e}"
    assert np.abs(a.measured[-1, THETA0] - a.measured[0, THETA0]) > 0.1  # the base does drift


@pytest.mark.parametrize("h", [0.0, 20.0, 50.0])
def test_exactly_known_momentum_tracks_to_rounding_cartesian(h):
    """S1's path without the disturbance, PID, the model's h = the plant's. Measured max |e| (m, m, rad):
    h = 0 (6.2e-12, 4.2e-12, 1.3e-12), 20 (6.4e-12, 4.6e-12, 1.3e-12), 50 (6.6e-12, 5.0e-12, 1.3e-12);
    final <= 1.1e-13; rate errors <= 5.9e-11."""
    r = _closed("s1", "pid", "analytic", h, disturbance=False)
    e = np.abs(r.error)
    assert np.all(e[:, :3].max(axis=0) < 2e-11), f"h = {h}: max |e| {e[:, :3].max(axis=0)}"
    assert np.all(e[-1, :3] < 1e-12) and np.all(e[:, 3:].max(axis=0) < 2e-10)
    if h:  # the momentum does act: the base's path departs from the h = 0 one (0.19 rad at h = 20, 0.47 at 50)
        zero = _closed("s1", "pid", "analytic", 0.0, disturbance=False)
        assert np.abs(r.measured[:, THETA0] - zero.measured[:, THETA0]).max() > 0.1


def test_exactly_known_momentum_tracks_to_rounding_joint_space():
    """The Section 4.5 example, PID, h = 20 known to the joint-space law (C*_h, g_h of Eq. (4-3)).
    Measured max |e| (1.3e-12, 2.0e-12, 5.0e-12) rad, as at h = 0."""
    r = _closed("example", "pid", "analytic", 20.0)
    assert r.config.trajectory.space == "joint" and not any(r.config.disturbance)
    assert np.all(_max_e(r) < 2e-11), f"max |e| {_max_e(r)}"
    assert np.all(np.abs(r.error[-1, :3]) < 1e-12)


def test_misestimated_momentum_cartesian():
    """S1's path without disturbance, plant h = 20. Measured max |e| (m, m, rad):
    exact PID (6.4e-12, 4.6e-12, 1.3e-12);
    model 0.8 h: PID (1.11e-6, 1.23e-6, 4.42e-7), PD + MPC (4.84e-7, 5.32e-7, 1.91e-7), 56-57 % lower;
    model 0 (the thesis's law, momentum ignored): PID (1.06e-5, 2.30e-5, 3.39e-6), 7.7-19x the 0.8 h PID."""
    exact = _max_e(_closed("s1", "pid", "analytic", 20.0, disturbance=False))
    pid = _max_e(_closed("s1", "pid", "analytic", 20.0, 0.8, disturbance=False))
    mpc = _max_e(_closed("s1", "pd_mpc", "analytic", 20.0, 0.8, disturbance=False))
    ignored = _closed("s1", "pid", "analytic", 20.0, 0.0, disturbance=False)
    assert ignored.config.controller_h_cm() == 0.0 and ignored.config.plant_h_cm() == 20.0
    numbers = f"exact {exact}, PID 0.8h {pid}, PD+MPC 0.8h {mpc}, PID h ignored {_max_e(ignored)}"
    assert np.all(pid > 1e4 * exact), numbers
    assert np.all(mpc < 0.6 * pid), numbers
    assert np.all(_max_e(ignored) > 4.0 * pid), numbers


def test_misestimated_momentum_joint_space():
    """The Section 4.5 example, plant h = 20, model 0.8 h. Measured max |e| (rad): PID (1.73e-6,
    1.57e-6, 1.37e-6), PD + MPC (7.47e-7, 6.76e-7, 6.23e-7), 55-57 % lower; exact (1.3e-12, 2.0e-12, 5.0e-12)."""
    exact = _max_e(_closed("example", "pid", "analytic", 20.0))
    pid = _max_e(_closed("example", "pid", "analytic", 20.0, 0.8))
    mpc = _max_e(_closed("example", "pd_mpc", "analytic", 20.0, 0.8))
    numbers = f"exact {exact}, PID 0.8h {pid}, PD+MPC 0.8h {mpc}"
    assert np.all(pid > 1e4 * exact), numbers
    assert np.all(mpc < 0.6 * pid), numbers


# ---- the general Cartesian law on the thesis's arm ---------------------------------------------
GAINS = ControlGains.pid(7.532, 0.7)


def _torque(ctrl, desired, y, z, u):
    """The controller's torque for fixed inputs, int e = z (beside it the Cartesian law's shortfall)."""
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("desired").FixValue(ctx, desired)
    ctrl.GetInputPort("measured").FixValue(ctx, y)
    ctrl.GetInputPort("u_mpc").FixValue(ctx, u)
    assert ctx.num_continuous_states() == 3 + 1
    ctrl.set_initial_integral(ctx, z)
    return ctrl.GetOutputPort("tau").Eval(ctx).copy()


def _cases(rng, h, count=20):
    """(q, q', theta0, measured, desired, int e, u_MPC) at random states away from singularities."""
    out = []
    while len(out) < count:
        q = rng.uniform(-np.pi, np.pi, 3)
        if abs(det_generalized_jacobian(NOMINAL, q)) < 0.3:
            continue
        qd, th0 = rng.normal(0.0, 0.5, 3), rng.uniform(-np.pi, np.pi)
        y = measured_from_state(NOMINAL, th0, q, qd, h)
        d = np.concatenate([y[X] + rng.normal(0, 0.05, 3), y[XDOT] + rng.normal(0, 0.05, 3), rng.normal(0, 0.3, 3)])
        out.append((q, qd, th0, y, d, rng.normal(0, 0.01, 3), rng.normal(0, 0.1, 3)))
    return out


def test_general_law_at_zero_momentum_is_the_thesis_law(rng):
    """PID gains with u_MPC and int e set, 20 random states: measured 3.6e-15 relative."""
    thesis = CartesianController(NOMINAL, GAINS, use_mpc=True)
    general = FreeFloatingController(momentum_law(NOMINAL, GAINS, 0.0), use_mpc=True, singularity_threshold=0.1)
    worst = 0.0
    for _, _, _, y, d, z, u in _cases(rng, 0.0):
        t1, t2 = _torque(thesis, d, y, z, u), _torque(general, d, y, z, u)
        worst = max(worst, np.abs(t1 - t2).max() / np.abs(t1).max())
    assert worst < 1e-10, f"{worst:.1e}"


def _true_acceleration(q, qd, th0, tau, h, eps=1e-5):
    """x'' of the true plant under tau: the analytic forward dynamics (ReducedModel.rates, Eq. (2-28),
    Eq. (2-56)) and a central difference of the analytic x' (Eq. (2-20), Eq. (2-21)) along them."""
    th0d, *qdd = reduced_model(NOMINAL).rates(q.tolist(), qd.tolist(), tau.tolist(), h)
    qdd = np.array(qdd)

    def xdot(s):
        return end_effector_velocity(NOMINAL, q + s * qd, qd + s * qdd, th0 + s * th0d, h)

    return (xdot(eps) - xdot(-eps)) / (2.0 * eps)


@pytest.mark.parametrize("h", [20.0, -35.0])
def test_general_law_gives_the_commanded_acceleration_with_momentum(rng, h):
    """At h != 0 the general law's torque makes the true x'' = x_d'' + K_D e' + K_P e + K_I int e + u_MPC.
    Measured (20 states): 7.2e-11 (h = 20), 1.3e-10 (h = -35) relative; the thesis's h = 0 law
    misses by 7.4e-3 and 1.1e-2 relative."""
    general = FreeFloatingController(momentum_law(NOMINAL, GAINS, h), use_mpc=True, singularity_threshold=0.1)
    thesis = CartesianController(NOMINAL, GAINS, use_mpc=True)
    kp, kd, ki = (np.asarray(g, float) for g in (GAINS.kp, GAINS.kd, GAINS.ki))
    worst = worst_thesis = 0.0
    for q, qd, th0, y, d, z, u in _cases(rng, h):
        a = d[6:9] + kd * (d[3:6] - y[XDOT]) + kp * (d[0:3] - y[X]) + ki * z + u
        x_dd = _true_acceleration(q, qd, th0, _torque(general, d, y, z, u), h)
        worst = max(worst, np.abs(x_dd - a).max() / np.abs(a).max())
        x_dd = _true_acceleration(q, qd, th0, _torque(thesis, d, y, z, u), h)
        worst_thesis = max(worst_thesis, np.abs(x_dd - a).max() / np.abs(a).max())
    assert worst < 1e-9, f"general law: {worst:.1e}"
    assert worst_thesis > 1e-3, f"the h = 0 law would pass too: {worst_thesis:.1e}"


# ---- the start ----------------------------------------------------------------------------------
@pytest.mark.parametrize("v0", [[0.0, 0.0, 0.0], [0.05, -0.02, 3.0]])
@pytest.mark.parametrize("kind", ["analytic", "multibody"])
def test_initial_configuration_starts_on_the_planned_velocity(kind, v0):
    """S1 with h = 20 (and a nonzero x_d'(0): m/s, m/s, deg/s): the plant's measured x' at t = 0 is
    x_d'(0), measured to 2.8e-17; at q' = 0 it would be h momentum_drift (0.036, 0.005, 0.019)."""
    cfg = load_scenario("s1").run_config("pid", plant=kind, h_cm=20.0)
    cfg.trajectory.v0 = list(v0)
    params = cfg.plant_parameters()
    q0, qd0, th0 = initial_configuration(cfg, params)
    pose, vel, _ = trajectory_of(cfg).evaluate(0.0)
    plant = make_plant(kind, params, cfg.plant_h_cm())
    ctx = plant.CreateDefaultContext()
    plant.set_initial_state(ctx, q0, qd0, th0)
    y = plant.GetOutputPort("measured").Eval(ctx)
    assert np.abs(y[X] - pose).max() < 1e-12
    assert np.abs(y[XDOT] - vel).max() < 1e-12
    assert np.abs(qd0).max() > 1e-2  # the arm does move against the drift
    plant.set_initial_state(ctx, q0, np.zeros(3), th0)
    drift = plant.GetOutputPort("measured").Eval(ctx)[XDOT]
    assert np.abs(drift - 20.0 * momentum_drift(params, q0, th0)).max() < 1e-12
    assert np.abs(drift).max() > 0.03
