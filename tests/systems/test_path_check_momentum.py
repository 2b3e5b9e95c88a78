"""The perfect-tracking path check (``ffsms_drake.planning.path_check``) with angular momentum h_CM.

Beside ``test_planner.py``, which tests the rest of ``ffsms_drake.planning``. With h the joints
follow q' = J^-1 (x_d' - h momentum_drift) and the base theta0' = (h - D_q q') / D (Eq. (2-28)).
"""

import copy
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.loop_start import initial_configuration, trajectory_of
from ffsms_drake.model.kinematics import det_generalized_jacobian, jacobian, momentum_terms
from ffsms_drake.model.signals import THETA0, Q
from ffsms_drake.planning.path_check import InfeasiblePathError, predict_cartesian_path
from ffsms_drake.scenarios import chapter5
from ffsms_drake.scenarios.scenario import load_scenario
from ffsms_drake.systems.controllers import DynamicSingularityError

# Scenario 1's path ends at (-2.0 m, 1.8 m, 170 deg); no h in [-400, 500] kg m^2/s drives that into
# a dynamic singularity (min |det J*| >= 0.52 m^2 along it). This end pose, nearer the reach limit,
# is feasible at h = 0 (min |det J*| 0.298 m^2) and at h = +20 (0.687), refused at h = -20.
NEAR_REACH_END = [-2.18, 1.89, 167.5]  # m, m, deg


def _s1(h, *, end=None, kind="pid"):
    cfg = load_scenario("s1").run_config("pid", plant="analytic", h_cm=h)
    cfg.disturbance = [0.0, 0.0, 0.0]
    cfg.controller.kind = kind
    if end is not None:
        cfg.trajectory.end = list(end)
    return cfg


def _predict(cfg, h=None, **kw):
    params = cfg.plant_parameters()
    q0, _, th0 = initial_configuration(cfg, params)
    extra = {} if h is None else {"h_cm": h}
    return predict_cartesian_path(params, trajectory_of(cfg), q0, th0, cfg.t_final, **extra, **kw)


def _old_prediction(params, trajectory, q0, theta0, t_final, n=601):
    """The check before h_CM (its solver settings): q' = J^-1 x_d', theta0' = -D_q q' / D."""
    def rhs(t, z):
        q, th0 = z[:3], z[3]
        _, xd, _ = trajectory.evaluate(t)
        qd = np.linalg.solve(jacobian(params, q, th0), xd)
        D, Dq = momentum_terms(params, q)
        return np.concatenate([qd, [-(Dq @ qd) / D]])

    sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([q0, [theta0]]), t_eval=np.linspace(0.0, t_final, n),
                    rtol=1e-9, atol=1e-11, method="DOP853")
    return sol.t, sol.y[:3].T, sol.y[3]


def test_zero_momentum_is_the_old_prediction():
    cfg = _s1(0.0)
    params = cfg.plant_parameters()
    q0, _, th0 = initial_configuration(cfg, params)
    t, q, th = _old_prediction(params, trajectory_of(cfg), q0, th0, cfg.t_final)
    for pc in (_predict(cfg), _predict(cfg, 0.0)):
        assert np.array_equal(pc.t, t) and np.array_equal(pc.q, q) and np.array_equal(pc.theta0, th)
        assert np.array_equal(pc.det_J_star, [det_generalized_jacobian(params, qi) for qi in q])


@pytest.mark.parametrize("h", [50.0, -35.0])
def test_prediction_with_momentum_is_the_perfect_closed_loop(h):
    """S1's path without disturbance, PD on a perfect model that knows h, logged at every 1/128 s
    step; the prediction on the same grid. Measured: q apart by 7.8e-10 (h = 50) and 2.6e-9 (-35) rad,
    theta0 by 1.2e-10 and 6.9e-10 rad; the h = 0 prediction misses by 0.46 and 0.26 rad."""
    cfg = _s1(h, kind="pd")
    r = simulate(cfg)
    pc = _predict(cfg, h, n=769)  # 6 s / 768 = 1/128 s
    assert np.array_equal(pc.t, r.t)
    dq, dth = np.abs(r.measured[:, Q] - pc.q).max(), np.abs(r.measured[:, THETA0] - pc.theta0).max()
    assert dq < 1e-8 and dth < 1e-8, f"h = {h}: q {dq:.1e}, theta0 {dth:.1e} rad"
    zero = _predict(cfg, 0.0, n=769)
    assert np.abs(r.measured[:, Q] - zero.q).max() > 0.1


def test_no_physical_momentum_makes_s1_singular():
    """Measured min |det J*| over h = -400..400 (step 50): 0.60 m^2 (at 400) and more."""
    worst = min(_predict(_s1(float(h)), float(h)).min_abs_det for h in range(-400, 401, 50))
    assert worst > 0.4


def _deg3(text, after):
    """The three numbers after ``after`` in an error message."""
    m = re.search(re.escape(after) + r"\s*[\[(]\s*([-\d.]+)[,\s]+([-\d.]+)[,\s]+([-\d.]+)", text)
    assert m, text
    return np.array([float(x) for x in m.groups()])


def test_momentum_drives_a_near_reach_path_into_a_singularity():
    """Predicted: |det J*| < 0.1 at t = 5.526 s, q = (177.59, 2.78, 32.39) deg. The closed loop (PID,
    perfect model) stops there too: at t = 5.5297 s, q = (177.70, 2.60, 32.48) deg."""
    assert _predict(_s1(0.0, end=NEAR_REACH_END), 0.0).min_abs_det > 0.25
    assert _predict(_s1(20.0, end=NEAR_REACH_END), 20.0).min_abs_det > 0.5
    cfg = _s1(-20.0, end=NEAR_REACH_END)
    with pytest.raises(InfeasiblePathError, match=r"dynamic singularity: \|det J\*\| < 0.1 m\^2 at t = 5\.5") as e:
        _predict(cfg, -20.0)
    t_pred = float(re.search(r"at t = ([\d.]+) s", str(e.value)).group(1))
    q_pred = _deg3(str(e.value), "predicted q =")
    with pytest.raises(DynamicSingularityError, match="dynamic singularity at t = ") as stop:
        simulate(cfg)
    t_run = float(re.search(r"at t = ([\d.]+) s", str(stop.value)).group(1))
    assert t_run == pytest.approx(t_pred, abs=0.02)
    assert np.abs(_deg3(str(stop.value), "at q =") - q_pred).max() < 0.5


def test_check_scenario_refuses_the_momentum():
    s = copy.deepcopy(load_scenario("s1"))
    s.base.plant = "analytic"
    s.base.trajectory.end = list(NEAR_REACH_END)
    assert chapter5.check_scenario(s).min_abs_det > 0.25  # h = 0: feasible
    s.base.momentum = [-20.0]
    with pytest.raises(ConfigError, match=r"^trajectory: the planned path meets a dynamic singularity.*t = 5\.5"):
        chapter5.check_scenario(s)
