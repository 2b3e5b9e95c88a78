"""The sweep's one door to the closed loop: :func:`simulate` and a robot loop built once for many samples.

Every sample runs through ``diagrams.closed_loop`` (the one loop builder of every robot), from here only.
A robot sample whose factors sit on the plant in a joint-space run changes nothing the diagram is
built from: the planner's quintic and the controller (its law on the nominal model, no singularity
threshold) are those of the nominal robot, and the plant's inertias live in the Context
(``FreeFloatingPlant.set_inertia_factors``, applied by ``closed_loop.run_loop``). :class:`ReusedRobotLoop`
builds that diagram once per (process, run) and gives each sample a fresh Context with its factors
and initial state in it (``closed_loop.simulate_built``), saving the URDF parses, the MultibodyPlant
finalizations and the law's set-up of every sample. With ``--perturb model`` (a joint-space PD, PID,
PD + MPC, PD + DMPC or PD + H-infinity run, no estimator, no thrusters) the controller model's
factors are a numeric parameter of the law's system (``FreeFloatingTorqueLaw.set_model_factors``), read
by its torque compiled with them as inputs (``compile_joint_torque(factors=True)``). A thesis-arm
sample that runs alone (its plant side sampled: h_CM != 0 on the analytic plant, or any sample on the
MultibodyPlant) reuses its diagram the same way: the Table 5-1 set and h_CM are numeric parameters
of ``AnalyticFFSMSPlant``, or the MultibodyPlant's own parameters (body inertias, joint and
end-effector frame offsets) and a numeric h_CM in ``MultibodyFFSMSPlant``, set in the run's Context,
and its start (inverse kinematics on the sample's plant in Cartesian space) is the run's initial
state; the thesis arm's ensembles (``diagrams.ensemble``) keep one diagram per shape likewise.
Everything else is rebuilt per sample through :func:`simulate`, because today it is not in a
Context: the thesis arm with the optimized planner (its path is planned on the sample's plant), with
``acceleration_error: plant_true`` (``ErrorAcceleration`` holds the plant's parameters) or with
flexible joints, the thesis arm's controllers with ``--perturb model`` (their parameters are
constructor arguments of ``systems.controllers``); a Cartesian run's quintic starts at the
end-effector pose of the sample's own plant (its CM is at the origin) and its singularity threshold
is 5 % of that plant's measure at the start (both constructor arguments of the planner and the
controller); a file robot's ``--perturb model`` run whose model also feeds an estimator, a
free-flying law, an NMPC or a tube (Python objects built on it), or without a C compiler; a law that
assumes the plant's momentum (``model.momentum`` null with a sampled ``momentum``) is built on it.

The reused diagram's joint-space law computes its torque in compiled C
(``FreeFloatingLaw.compile_joint_torque``: Eq. (4-3) on the CasADi graph of its nominal model, built
once per (process, run), the library cached on disk) instead of numpy and the MultibodyPlant's
``arm_dynamics``: ~3 us a call instead of ~20 us, the same torque to rounding. So a reused
sample's numbers equal the same sample run alone (``simulate``, or ``run``) to rounding, not bit for bit (signals to ~1e-16 of their scale, metrics to ~1e-12), and bit for bit
the same sample through any reused diagram, whatever ran before, in whichever worker: resumes, 1
or 2 workers and Dask give identical rows. Without a C compiler the law keeps the MultibodyPlant's.
A ``--perturb model`` sample's torque takes the factors as symbols, where the graph of a model built
with them holds its inertias as constants that CasADi folds: the same to rounding (~1e-15 relative).
The thesis arm's reused samples equal the sample run alone bit for bit (the Context holds the very
values a plant built with them holds). ``tests/scenarios/test_sweep_loop.py`` checks all of these.
"""

from __future__ import annotations

import dataclasses

# Reused diagrams per process, most recent last: a worker runs one sweep's few runs at a time.
_CACHE_SIZE = 8
_cache: dict = {}


def simulate(cfg, *, on_simulator=None):
    """Simulate one run alone in a fresh diagram (any robot)."""
    from ffsms_drake.diagrams.closed_loop import simulate as simulate_loop

    return simulate_loop(cfg, on_simulator=on_simulator)


def reusable(cfg) -> bool:
    """Whether a run's diagram does not depend on its sample (see the module's docstring)."""
    if cfg.model.momentum is None and cfg.momentum:  # the law assumes the plant's (sampled) momentum
        return False
    if cfg.is_thesis_arm:
        # plant_true's ErrorAcceleration holds the plant's parameters (a constructor argument)
        return (cfg.plant in ("analytic", "multibody") and cfg.robot.flexibility is None
                and cfg.trajectory.planner != "optimized" and cfg.controller.mpc.acceleration_error != "plant_true")
    if cfg.trajectory.space != "joint":
        return False
    return not cfg.model.inertia_factors or _model_factors_in_context(cfg)


# The controller kinds whose only use of the controller's model is the joint-space law's torque
# (an MPC or H-infinity outer loop on the per-axis error model, which holds no model).
_LAW_ONLY_KINDS = ("pd", "pid", "pd_mpc", "pd_dmpc", "pd_hinf")


def _model_factors_in_context(cfg) -> bool:
    """Whether a file robot's sampled controller model (``model.inertia_factors``) can live in the
    law's Context: its torque compiled with the factors as inputs (a C compiler) and nothing else
    built on that model (an estimator's discrete model, a free-flying law, an NMPC, a tube)."""
    from ffsms_drake.model.compiled_dynamics import c_compiler

    return (cfg.controller.kind in _LAW_ONLY_KINDS and cfg.estimator.kind == "none" and cfg.thrusters is None
            and cfg.robot.flexibility is None and c_compiler() is not None)


def _nominal(cfg):
    """``cfg`` without what a sample puts in the Context (the plant's inertia factors or thesis-arm
    parameters, its momentum, a file robot's controller-model factors)."""
    if cfg.is_thesis_arm:
        return dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, thesis_arm=None), momentum=[], name="")
    return dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, inertia_factors={}),
                               model=dataclasses.replace(cfg.model, inertia_factors={}), momentum=[], name="")


def _key(cfg) -> str:
    """What the diagram of ``cfg`` is built from: everything but what the Context holds (and whether
    the law takes its model's factors from the Context)."""
    return repr((_nominal(cfg), bool(not cfg.is_thesis_arm and cfg.model.inertia_factors)))


def simulate_sample(cfg, *, on_simulator=None, reuse=True):
    """Simulate one robot or thesis run of a sample: through the process's reused diagram when
    :func:`reusable` (and ``reuse``), else alone in a fresh one (:func:`simulate`)."""
    if not (reuse and reusable(cfg)):
        return simulate(cfg, on_simulator=on_simulator)
    from ffsms_drake.common.recent import most_recent

    loop = most_recent(_cache, _key(cfg), lambda: ReusedRobotLoop(cfg), _CACHE_SIZE)
    return loop.simulate(cfg, on_simulator=on_simulator)


class ReusedRobotLoop:
    """A robot loop built once (with the file's inertias) and run for many samples, each in a fresh
    Context holding its inertia factors and initial state. Only for configs that :func:`reusable`
    accepts and that differ from the one it was built with in ``robot.inertia_factors``,
    ``momentum`` and ``name`` only."""

    def __init__(self, cfg):
        from ffsms_drake.diagrams.closed_loop import build_loop

        self.diagram, self.handles = build_loop(_nominal(cfg))
        law = self.handles["law"]
        # the law's model is the nominal one of every sample: compiled once, taking the model's factors
        # from the Context when the samples change them
        self.model_factors = bool(not cfg.is_thesis_arm and cfg.model.inertia_factors)
        if law is not None and not law.compile_joint_torque(factors=self.model_factors) and self.model_factors:
            raise RuntimeError("the controller model's factors need the law's torque compiled (no C compiler)")

    def simulate(self, cfg, *, on_simulator=None):
        """Run ``cfg`` to ``cfg.t_final`` on a new Context of the built diagram; its LoopResult."""
        from ffsms_drake.diagrams.closed_loop import simulate_built

        cfg.validate()
        if not cfg.is_thesis_arm:  # the file robot's factors and momentum: closed_loop.run_loop sets them
            if bool(cfg.model.inertia_factors) != self.model_factors:
                raise ValueError("model.inertia_factors: this reused diagram was built "
                                 f"{'with' if self.model_factors else 'without'} the controller model's factors")
            if not self.model_factors:
                return simulate_built(self.diagram, self.handles, cfg, on_simulator=on_simulator)
            ctrl = self.handles["controller"]

            def set_model(sim):  # the controller model's factors, in the law's Context
                ctrl.set_model_factors(ctrl.GetMyMutableContextFromRoot(sim.get_mutable_context()),
                                       cfg.model.inertia_factors)
                if on_simulator is not None:
                    on_simulator(sim)

            return simulate_built(self.diagram, self.handles, cfg, on_simulator=set_model)
        from ffsms_drake.diagrams.loop_start import initial_configuration

        plant, params = self.handles["plant"], cfg.plant_parameters()

        def set_parameters(sim):  # the thesis arm's Table 5-1 set and h_CM, before the run starts
            plant.set_parameters(plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), params,
                                 cfg.plant_h_cm())
            if on_simulator is not None:
                on_simulator(sim)

        # the start on the sample's own plant (Cartesian space: its inverse kinematics, its h_CM)
        start = initial_configuration(cfg, params)
        return simulate_built(self.diagram, self.handles, cfg, initial_state=start, on_simulator=set_parameters)
