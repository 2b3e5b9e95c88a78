"""The sweep's robot loop built once: a sample through the reused diagram, after other samples,
is bit for bit the same sample in a freshly built one, and, to rounding, the same sample run alone
(``diagrams.closed_loop.simulate``: its joint-space law's (H*, b*) from the MultibodyPlant instead of
the reused loop's compiled ones, ``model.compiled_dynamics``)."""

import numpy as np
import pytest

from ffsms_drake.diagrams.closed_loop import build_loop, simulate, simulate_built
from ffsms_drake.scenarios import sweep_loop
from ffsms_drake.scenarios.robot import scenario_path
from ffsms_drake.scenarios.sweep_sampling import robot_factors, robot_scenario

T = 0.15  # s: the machinery is checked here; the physics of each loop elsewhere


def _cfg(name, run, index, **changes):
    sc, model = robot_scenario(str(scenario_path(name).resolve()))
    cfg = sc.run_config(run, t_final=T)
    cfg.robot.inertia_factors = robot_factors(model.body_names, 3, index)
    for k, v in changes.items():
        if k == "model_momentum":
            cfg.model.momentum = v
        else:
            setattr(cfg, k, v)
    return cfg


def _close(a, b):
    """Equal to rounding: the compiled (H*, b*) differ from the MultibodyPlant's in their last bits,
    and a closed loop carries that on (measured in a 1 s run: the signals to ~1e-16 of their largest
    value, the torques to ~2e-14, the metrics to ~3e-13 relative)."""
    assert np.array_equal(a.t, b.t) and np.array_equal(a.desired, b.desired)
    for field in ("measured", "tau", "error", "error_seen"):
        x, y = getattr(a, field), getattr(b, field)
        scale = max(np.abs(b.measured).max(), np.abs(b.tau).max())
        assert np.abs(x - y).max() <= 1e-12 * scale, field
    assert not np.array_equal(a.tau, b.tau), "the reused loop's law is the plant's: the compiled one is not used"


def _same(a, b):
    for field in ("t", "desired", "measured", "tau", "error", "error_seen"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert (a.qp_stats is None) == (b.qp_stats is None)
    if a.qp_stats is not None:
        assert np.array_equal(a.qp_stats, b.qp_stats)


@pytest.mark.parametrize("name, runs", [("planar4_joint", ["pd", "pid", "pd_mpc"]), ("spatial7_joint", ["pid"])])
def test_a_reused_diagram_gives_each_sample_its_own_run_bit_for_bit(name, runs):
    for run in runs:
        a, b = _cfg(name, run, 0), _cfg(name, run, 1)
        assert sweep_loop.reusable(a)
        loop = sweep_loop.ReusedRobotLoop(a)
        got = [loop.simulate(c) for c in (b, a, b)]  # b after a fresh build, a after b, b again
        fresh_a, fresh_b = sweep_loop.ReusedRobotLoop(a).simulate(a), sweep_loop.ReusedRobotLoop(b).simulate(b)
        _same(got[0], fresh_b)
        _same(got[1], fresh_a)
        _same(got[2], fresh_b)
        alone_a, alone_b = simulate(a), simulate(b)
        _close(got[1], alone_a)
        _close(got[2], alone_b)
        assert not np.array_equal(alone_a.error, alone_b.error), "the factors change nothing: the test is void"


def test_a_sampled_momentum_is_in_the_context_when_the_law_does_not_read_it():
    cfg = _cfg("planar4_joint", "pid", 2, momentum=[3.0], model_momentum=[0.0])
    assert sweep_loop.reusable(cfg)
    loop = sweep_loop.ReusedRobotLoop(_cfg("planar4_joint", "pid", 0, model_momentum=[0.0]))
    _same(loop.simulate(cfg), sweep_loop.ReusedRobotLoop(cfg).simulate(cfg))
    _close(loop.simulate(cfg), simulate(cfg))


def test_what_is_built_from_the_sample_is_rebuilt():
    nmpc = _cfg("planar4_cartesian", "nmpc", 0)
    assert not sweep_loop.reusable(nmpc)  # it tracks the sample's quintic as a Python function
    model_side = _model_cfg("planar4_joint", "pid", 0)
    model_side.estimator.kind = "ekf"
    assert not sweep_loop.reusable(model_side)  # the estimator's discrete model holds the controller's model
    assert not sweep_loop.reusable(_model_cfg("planar4_cartesian", "pid", 0))  # its law is not compiled
    assert not sweep_loop.reusable(_cfg("planar4_joint", "pid", 0, momentum=[3.0]))  # the law assumes it
    cfg = _cfg("planar4_cartesian", "pid", 1)
    _same(sweep_loop.simulate_sample(cfg), simulate(cfg))


def test_simulate_sample_keeps_one_diagram_per_run():
    sweep_loop._cache.clear()
    a, b = _cfg("planar4_joint", "pd", 0), _cfg("planar4_joint", "pd", 1)
    _same(sweep_loop.simulate_sample(a), sweep_loop.ReusedRobotLoop(a).simulate(a))
    (loop,) = sweep_loop._cache.values()
    _same(sweep_loop.simulate_sample(b), sweep_loop.ReusedRobotLoop(a).simulate(b))
    assert list(sweep_loop._cache.values()) == [loop]
    sweep_loop.simulate_sample(_cfg("planar4_joint", "pid", 0))
    assert len(sweep_loop._cache) == 2


def test_a_robot_sweep_worker_imports_no_plotting_and_no_scipy_solvers():
    """A worker's start is part of every sweep's time: running a robot sample (in a fresh
    interpreter, as a spawned worker) imports neither matplotlib nor scipy.optimize /
    scipy.integrate, which only the thesis arm's checks and the figures use (0.4 s a worker)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from ffsms_drake.scenarios.robot import scenario_path\n"
        "from ffsms_drake.scenarios.sweep_executor import run_sample\n"
        "row = run_sample({'id': 0, 'seed': 0, 'perturb': 'plant', 'plant': 'multibody', 't_final': 0.05,\n"
        "                  'method': 'random', 'n_base': None, 'h_range': None, 'model_h': None,\n"
        "                  'scenario': str(scenario_path('planar4_joint').resolve()), 'runs': ['pd_mpc']})\n"
        "assert row['status'] == 'ok', row['error']\n"
        "print(sorted(m for m in ('matplotlib', 'scipy.optimize', 'scipy.integrate') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout


def _reused_equals_alone(a, b):
    """Samples ``a`` and ``b`` share a reused diagram; run b after its build, a after b and b again,
    each bit for bit the same sample built alone. (the three runs, a alone, b alone)."""
    assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
    loop = sweep_loop.ReusedRobotLoop(a)
    got = [loop.simulate(c) for c in (b, a, b)]
    alone_a, alone_b = simulate(a), simulate(b)
    _same(got[0], alone_b)
    _same(got[1], alone_a)
    _same(got[2], alone_b)
    return got, alone_a, alone_b


def _thesis_cfg(run, index, h_cm, plant="analytic"):
    from ffsms_drake.scenarios.sweep_sampling import thesis_sample

    task = {"id": index, "seed": 0, "perturb": "plant", "plant": plant, "t_final": T, "method": "random",
            "h_range": [h_cm, h_cm], "model_h": 0.0}
    return thesis_sample(task)[1][run]


@pytest.mark.parametrize("run", ["pid", "pd_mpc"])
def test_the_thesis_arm_reuses_one_diagram_with_its_parameters_and_h_cm_in_the_context(run):
    """A thesis sample on the analytic plant (S1, Cartesian): its Table 5-1 set and h_CM are numeric
    parameters of the plant, so one diagram runs sample after sample, each bit for bit alone."""
    a, b = _thesis_cfg(run, 0, 2.0), _thesis_cfg(run, 1, -1.5)
    assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
    loop = sweep_loop.ReusedRobotLoop(a)
    got = [loop.simulate(c) for c in (b, a)]
    alone_a, alone_b = simulate(a), simulate(b)
    _same(got[0], alone_b)
    _same(got[1], alone_a)
    assert not np.array_equal(alone_a.measured, alone_b.measured)
    follows = _thesis_cfg(run, 0, 2.0)
    follows.model.momentum = None  # the controller assumes the plant's sampled h_CM
    assert not sweep_loop.reusable(follows)


@pytest.mark.parametrize("run", ["pid", "pd_mpc"])
def test_the_thesis_arm_on_the_multibody_plant_reuses_one_diagram_bit_for_bit(run):
    """The MultibodyPlant's side of the same: a sample's Table 5-1 set in the plant's Context (body
    inertias, joint and end-effector frame offsets) and h_CM in a numeric parameter; two samples in
    either order through one diagram, each bit for bit the same sample built alone."""
    a, b = _thesis_cfg(run, 0, 2.0, plant="multibody"), _thesis_cfg(run, 1, -1.5, plant="multibody")
    assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
    assert sweep_loop._key(a) != sweep_loop._key(_thesis_cfg(run, 0, 2.0))  # not the analytic plant's diagram
    assert a.plant_parameters() != b.plant_parameters()
    loop = sweep_loop.ReusedRobotLoop(a)
    got = [loop.simulate(c) for c in (b, a, b)]  # b after a fresh build, a after b, b again
    alone_a, alone_b = simulate(a), simulate(b)
    _same(got[0], alone_b)
    _same(got[1], alone_a)
    _same(got[2], alone_b)
    assert not np.array_equal(alone_a.measured, alone_b.measured)


def test_a_thesis_sample_whose_diagram_holds_the_plant_is_rebuilt():
    cfg = _thesis_cfg("pd_mpc", 0, 0.0, plant="multibody")
    cfg.controller.mpc.acceleration_error = "plant_true"  # ErrorAcceleration is built on the plant's parameters
    assert not sweep_loop.reusable(cfg)


def _model_cfg(name, run, index):
    """``_cfg`` with the sample's factors on the controller's model (``--perturb model``)."""
    cfg = _cfg(name, run, index)
    cfg.model.inertia_factors, cfg.robot.inertia_factors = cfg.robot.inertia_factors, {}
    return cfg


@pytest.mark.parametrize("name, runs", [("planar4_joint", ["pid", "pd_mpc"]), ("spatial7_joint", ["pd"])])
def test_a_reused_diagram_takes_the_controller_models_factors_from_the_context(name, runs):
    """``--perturb model``: the law's torque compiled with the model's factors as inputs, the factors a
    numeric parameter of the law's system. Bit for bit across reuse order (b fresh, a after b, b
    again, in one diagram); to rounding against the sample built alone (``simulate``: the law on the
    MultibodyPlant with the factors applied; measured in a 1 s run as ``_close`` states) and against a
    reused diagram whose graph holds the sample's inertias as constants (CasADi folds those)."""
    for run in runs:
        a, b = _model_cfg(name, run, 0), _model_cfg(name, run, 1)
        assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
        assert sweep_loop._key(a) != sweep_loop._key(_cfg(name, run, 0))  # the plant side's diagram differs
        loop = sweep_loop.ReusedRobotLoop(a)
        got = [loop.simulate(c) for c in (b, a, b)]
        _same(got[0], got[2])
        _same(got[0], sweep_loop.ReusedRobotLoop(b).simulate(b))
        alone_a, alone_b = simulate(a), simulate(b)
        _close(got[1], alone_a)
        _close(got[2], alone_b)
        assert not np.array_equal(alone_a.error, alone_b.error), "the factors change nothing: the test is void"
        diagram, h = build_loop(b)  # the sample's model in the law's graph as constants
        assert h["law"].compile_joint_torque()
        _close(got[2], simulate_built(diagram, h, b))
        with pytest.raises(ValueError, match="model.inertia_factors"):
            loop.simulate(_cfg(name, run, 0))  # a plant-side sample is not this diagram's


def test_the_law_refuses_factors_it_does_not_take():
    cfg = _cfg("planar4_joint", "pd", 0)
    diagram, h = build_loop(cfg)
    ctrl = h["controller"]
    with pytest.raises(ValueError, match="model_factors: this law's torque holds its model's inertias"):
        ctrl.set_model_factors(ctrl.GetMyMutableContextFromRoot(diagram.CreateDefaultContext()), {"base": 1.1})
    assert h["law"].compile_joint_torque(factors=True)
    with pytest.raises(ValueError, match="model_factors: no link with mass named nowhere"):
        ctrl.set_model_factors(ctrl.GetMyMutableContextFromRoot(diagram.CreateDefaultContext()), {"nowhere": 1.1})


def _thesis_model_cfg(scenario, run, index, h_cm=0.0):
    """A thesis-arm run of ``scenario`` on the analytic plant with sample ``index``'s Eq. (5-15)
    factors on the controllers' model (``--perturb model``) and the model's h_CM."""
    from ffsms_drake.analysis.sampling import apply_factors, sample_factors
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.scenarios.scenario import load_scenario
    from ffsms_drake.scenarios.sweep_sampling import put_parameters

    sc = load_scenario(scenario)
    put_parameters(sc.base.model, apply_factors(FFSMSParameters.nominal(), sample_factors(0, index)))
    sc.base.set_h_cm(0.0, h_cm)
    return sc.run_config(run, plant="analytic", t_final=T)


@pytest.mark.parametrize("scenario, run, h_cm", [("s1", "pid", (0.0, 0.0)), ("s1", "pd_mpc", (0.0, 0.0)),
                                                 ("example", "pid", (0.5, -1.0))])
def test_the_thesis_arms_model_is_in_the_controllers_context(scenario, run, h_cm):
    """``--perturb model`` on the thesis arm: the closed-form law's Table 5-1 set and h_CM are a
    numeric parameter of its controller, so one diagram runs both samples, each bit for bit alone."""
    a, b = _thesis_model_cfg(scenario, run, 0, h_cm[0]), _thesis_model_cfg(scenario, run, 1, h_cm[1])
    got, alone_a, alone_b = _reused_equals_alone(a, b)
    assert not np.array_equal(alone_a.tau, alone_b.tau), "the model changes nothing: the test is void"
    with_estimator = _thesis_model_cfg(scenario, run, 0)
    with_estimator.estimator.kind = "ekf"
    assert not sweep_loop.reusable(with_estimator)  # its discrete model is built from the parameters


@pytest.mark.parametrize("name, run", [("planar4_cartesian", "pid"), ("planar4_cartesian", "pd_mpc"),
                                       ("spatial7_cartesian", "pid")])
def test_a_cartesian_sample_gets_its_own_start_and_threshold_in_the_context(name, run):
    """A file robot's Cartesian quintic starts at the end-effector pose of the sample's plant and its
    threshold is 5 % of that plant's measure there: the planner's path and the law's threshold are
    parameters of the Context, so one diagram runs both samples, each bit for bit alone (the
    Cartesian law is not compiled)."""
    a, b = _cfg(name, run, 0), _cfg(name, run, 1)
    got, alone_a, alone_b = _reused_equals_alone(a, b)
    assert got[0].singularity_threshold == alone_b.singularity_threshold != alone_a.singularity_threshold
    assert not np.array_equal(alone_a.desired, alone_b.desired), "the start does not move: the test is void"


def _s6(index):
    """S6's PID on the analytic plant with sample ``index``'s Eq. (5-15) factors on the plant."""
    from ffsms_drake.analysis.sampling import apply_factors, sample_factors
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.scenarios.scenario import load_scenario
    from ffsms_drake.scenarios.sweep_sampling import put_parameters

    sc = load_scenario("s6")
    put_parameters(sc.base.robot, apply_factors(FFSMSParameters.nominal(), sample_factors(0, index)))
    return sc.run_config("pid", plant="analytic", t_final=T)


def test_the_thesis_arms_optimized_plan_is_the_planners_parameter():
    """The optimized planner plans each sample's path on its plant (per sample, cached); the path is the
    abstract parameter of the planner's Context, so S6's diagram is built once, each sample bit for bit alone."""
    a, b = _s6(0), _s6(1)
    assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
    loop = sweep_loop.ReusedRobotLoop(a)
    got = [loop.simulate(c) for c in (b, a, b)]  # b after the build, a after b, b after a
    alone_b = simulate(b)
    _same(got[0], alone_b)
    _same(got[1], simulate(a))
    _same(got[2], alone_b)
    assert not np.array_equal(got[0].desired, got[1].desired), "one path for both: the test is void"


@pytest.mark.slow  # three plans of the 4-joint arm, ~7 s each
def test_a_file_robots_optimized_plan_is_the_planners_parameter():
    """planar4_s6 (tracked in joint space, its reused law compiled): each sample's plan in the reused
    diagram, bit for bit a fresh reused build of that sample and to rounding the sample alone."""
    a, b = _cfg("planar4_s6", "pid", 0), _cfg("planar4_s6", "pid", 1)
    for c in (a, b):
        c.trajectory.plan.segments = 4  # a short plan: the machinery is checked here
    assert sweep_loop.reusable(a) and sweep_loop._key(a) == sweep_loop._key(b)
    loop = sweep_loop.ReusedRobotLoop(a)
    got = [loop.simulate(c) for c in (b, a, b)]  # b after the build, a after b, b after a
    fresh_b = sweep_loop.ReusedRobotLoop(b).simulate(b)
    _same(got[0], fresh_b)
    _same(got[2], fresh_b)
    _close(got[1], simulate(a))
    assert not np.array_equal(got[0].desired, got[1].desired), "one path for both: the test is void"


@pytest.mark.parametrize("run", ["pid", "pd_mpc"])
def test_the_thesis_arms_model_side_on_the_multibody_plant_reuses_one_diagram(run):
    """``--perturb model --plant multibody``: the plant's Context parameters (nominal here) and the
    closed-form law's model in the controller's Context together; each sample bit for bit alone."""
    from ffsms_drake.scenarios.sweep_sampling import thesis_sample

    def cfg(i):
        task = {"id": i, "seed": 0, "perturb": "model", "plant": "multibody", "t_final": T, "method": "random"}
        return thesis_sample(task)[1][run]

    a, b = cfg(0), cfg(1)
    got, alone_a, alone_b = _reused_equals_alone(a, b)
    assert not np.array_equal(alone_a.tau, alone_b.tau), "the model changes nothing: the test is void"
