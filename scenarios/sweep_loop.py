"""The sweep's one door to the closed loops: :func:`simulate` and a robot loop built once for many samples.

The thesis loop (``diagrams.closed_loop.simulate(ClosedLoopConfig)``) and the robot loop
(``diagrams.robot_loop.simulate_robot(RobotLoopConfig)``) are called from here only, so merging
them into one ``simulate(config)`` changes this module and no other of the sweep.

A robot sample whose factors sit on the plant in a joint-space run changes nothing the diagram is
built from: the planner's quintic and the controller (its law on the nominal model, no singularity
threshold) are those of the nominal robot, and the plant's inertias live in the Context
(``FreeFloatingPlant.set_inertia_factors``). :class:`ReusedRobotLoop` builds that diagram once per
(process, run) and gives each sample a fresh Context with its factors and initial state in it,
saving the URDF parses, the MultibodyPlant finalizations and the law's set-up of every sample.
Everything else is rebuilt per sample through :func:`simulate`, because today it is not in a
Context: a Cartesian run's quintic starts at the end-effector pose of the sample's own plant (its
CM is at the origin) and its singularity threshold is 5 % of that plant's measure at the start
(both constructor arguments of the planner and the controller); with ``--perturb model`` the
controller's factors are held by its FreeFloatingModel, a Python object; a law that assumes the
plant's momentum (``model_momentum`` null with a sampled ``momentum``) is built on it.
``tests/scenarios/test_sweep_loop.py`` checks that a sample through the reused diagram, after
others, equals the same sample run alone bit for bit.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

# Reused diagrams per process, most recent last: a worker runs one sweep's few runs at a time.
_CACHE_SIZE = 8
_cache: dict = {}


def simulate(cfg, *, on_simulator=None):
    """Simulate one run alone in a fresh diagram: the thesis loop or a robot's, by ``cfg``'s type."""
    from ffsms_drake.diagrams.robot_config import RobotLoopConfig

    if isinstance(cfg, RobotLoopConfig):
        from ffsms_drake.diagrams.robot_loop import simulate_robot

        return simulate_robot(cfg, on_simulator=on_simulator)
    from ffsms_drake.diagrams.closed_loop import simulate as simulate_thesis

    return simulate_thesis(cfg, on_simulator=on_simulator)


def reusable(cfg) -> bool:
    """Whether a robot run's diagram does not depend on its sample (see the module's docstring)."""
    return (cfg.trajectory.space == "joint" and not cfg.model_inertia_factors
            and not (cfg.model_momentum is None and cfg.momentum))


def _key(cfg) -> str:
    """What the diagram of ``cfg`` is built from: everything but what the Context holds."""
    return repr(dataclasses.replace(cfg, plant_inertia_factors={}, momentum=[], name=""))


def simulate_sample(cfg, *, on_simulator=None, reuse=True):
    """Simulate one robot or thesis run of a sample: through the process's reused diagram when
    :func:`reusable` (and ``reuse``), else alone in a fresh one (:func:`simulate`)."""
    from ffsms_drake.diagrams.robot_config import RobotLoopConfig

    if not (reuse and isinstance(cfg, RobotLoopConfig) and reusable(cfg)):
        return simulate(cfg, on_simulator=on_simulator)
    key = _key(cfg)
    loop = _cache.pop(key, None)
    if loop is None:
        loop = ReusedRobotLoop(cfg)
    _cache[key] = loop  # most recent last
    while len(_cache) > _CACHE_SIZE:
        del _cache[next(iter(_cache))]
    return loop.simulate(cfg, on_simulator=on_simulator)


class ReusedRobotLoop:
    """A robot loop built once (with the file's inertias) and run for many samples, each in a fresh
    Context holding its inertia factors and initial state. Only for configs that :func:`reusable`
    accepts and that differ from the one it was built with in ``plant_inertia_factors``,
    ``momentum`` and ``name`` only."""

    def __init__(self, cfg):
        from ffsms_drake.diagrams.robot_loop import build_robot_loop

        nominal = dataclasses.replace(cfg, plant_inertia_factors={}, momentum=[])
        self.diagram, self.handles = build_robot_loop(nominal)

    def simulate(self, cfg, *, on_simulator=None):
        """Run ``cfg`` to ``cfg.t_final``; the same steps as ``diagrams.robot_loop.simulate_robot``
        on a new Context of the built diagram. Returns its RobotLoopResult."""
        from pydrake.common import RandomGenerator
        from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

        from ffsms_drake.diagrams.closed_loop import logged
        from ffsms_drake.diagrams.robot_loop import RobotLoopResult

        cfg.validate()
        diagram, h = self.diagram, self.handles
        start, plant = h["start"], h["plant"]
        t0 = time.perf_counter()
        sim = Simulator(diagram, diagram.CreateDefaultContext())
        ApplySimulatorConfig(cfg.simulator_config(), sim)
        if on_simulator is not None:
            on_simulator(sim)
        ctx = sim.get_mutable_context()
        if h["noise"] is not None:
            diagram.SetRandomContext(ctx, RandomGenerator(int(cfg.noise_seed)))
        pctx = plant.GetMyMutableContextFromRoot(ctx)
        plant.set_inertia_factors(pctx, cfg.plant_inertia_factors or None)
        plant.set_initial_state(pctx, start.q0, np.zeros(plant.n), start.base_attitude, _momentum(cfg.momentum))
        hold = h["torque_hold"]
        if hold is not None:
            hctx = hold.GetMyMutableContextFromRoot(ctx)
            hctx.SetDiscreteState(hold.get_input_port().Eval(hctx))
        sim.Initialize()
        sim.AdvanceTo(cfg.t_final)
        t = h["log_desired"].FindLog(ctx).sample_times().copy()
        desired, measured = logged(h, ctx, "log_desired"), logged(h, ctx, "log_measured")
        law = h["law"]
        measured_used = logged(h, ctx, "log_measured_used") if h["noise"] else measured[:, :law.layout.size]
        tau = logged(h, ctx, "log_tau")
        tau_applied = logged(h, ctx, "log_tau_applied") if h["disturbance"] else tau
        error = np.array([law.error(d, y) for d, y in zip(desired, measured)])
        mpc = h["mpc"]
        qp = None if mpc is None else mpc.GetOutputPort("qp_stats").Eval(mpc.GetMyContextFromRoot(ctx)).copy()
        wall = time.perf_counter() - t0
        return RobotLoopResult(cfg, t, desired, measured, measured_used, tau, tau_applied, error,
                               logged(h, ctx, "log_error"), logged(h, ctx, "log_u_mpc"), qp, wall,
                               np.asarray(start.q0), plant.model.joint_names, start.singularity_threshold)


def _momentum(value):
    """``RobotLoopConfig.momentum`` as ``FreeFloatingPlant.set_initial_state`` takes it."""
    if value is None or len(value) == 0:
        return None
    return float(value[0]) if len(value) == 1 else list(value)
