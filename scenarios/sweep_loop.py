"""The sweep's one door to the closed loop: :func:`simulate` and a loop built once for many samples.

Every sample runs through ``diagrams.closed_loop`` (the one loop builder of every robot), from here only.
:class:`ReusedRobotLoop` builds a run's diagram once per (process, run) and gives each sample a fresh
Context holding what the sample changes (``closed_loop.simulate_built``), saving the URDF parses, the
MultibodyPlant finalizations and the law's set-up of every sample. What the Context holds:

- a file robot's plant inertias (``FreeFloatingPlant.set_inertia_factors``, applied by
  ``closed_loop.run_loop``) and its momentum;
- the thesis arm's plant: the Table 5-1 set and h_CM, numeric parameters of ``AnalyticFFSMSPlant``,
  or on the MultibodyPlant its own parameters (body inertias, the joint and end-effector frames'
  offsets) and a numeric h_CM (``MultibodyFFSMSPlant.set_parameters``);
- a file robot's controller model (``--perturb model``, a joint-space PD, PID, PD + MPC, PD + DMPC
  or PD + H-infinity run, no estimator, no thrusters): its inertia factors, a numeric parameter of
  the law's system (``FreeFloatingTorqueLaw.set_model_factors``), read by its torque compiled with
  them as inputs (``compile_joint_torque(factors=True)``);
- the thesis arm's controller model (``--perturb model``): the closed-form law's Table 5-1 set and
  h_CM, the law's numeric parameter ``model`` (``ModelBasedController.set_model_parameters``; :func:`thesis_model_in_context` says when nothing
  else is built from the model);
- the run's start on the sample's own plant (:meth:`ReusedRobotLoop.start_of`, ``loop_start``): the
  initial state (the thesis arm's inverse kinematics in Cartesian space, a file robot's q'(0) with
  momentum), a path planned on that plant (``systems.planner.PathPlanner``'s abstract parameter: a
  file robot's Cartesian quintic, which starts at the end-effector pose of the sample's plant, and
  every optimized plan, planned per sample on its plant and cached) and the Cartesian singularity
  threshold (5 % of that plant's measure at the start on a file robot; the law's numeric parameter,
  or the last entry of the law's ``model`` for the thesis arm's closed forms).

Still rebuilt per sample through :func:`simulate`, because it is not in a Context: the thesis arm
with a flexible plant or with ``plant_true`` acceleration errors (``ErrorAcceleration`` holds the plant's parameters); the thesis arm's
controller model when more than the closed-form law is built from it (an estimator's discrete model,
the NMPC, the adaptive law, a tube MPC's disturbance set, thrusters, or the general law of a
Cartesian run at h_CM != 0 on the model's URDF); a file robot's ``--perturb model`` run whose model
also feeds an estimator, a free-flying law, an NMPC or a tube (Python objects built on it), or in
Cartesian space, or without a C compiler; an NMPC whose path follows
the plant (it tracks a Python function of the quintic); a law that assumes the plant's momentum
(``model.momentum`` null with a sampled ``momentum``) is built on it.

A reused sample's numbers are those of the same sample run alone (``simulate``, or ``run``) bit for
bit, except a file robot's joint-space law: the reused diagram's computes its torque in compiled C
(``FreeFloatingLaw.compile_joint_torque``: Eq. (4-3) on the CasADi graph of its nominal model, built
once per (process, run), the library cached on disk) instead of numpy and the MultibodyPlant's
``arm_dynamics``: ~3 us a call instead of ~20 us, the same torque to rounding (signals to ~1e-16 of
their scale, metrics to ~1e-12). Every sample is bit for bit the same through any reused diagram,
whatever ran before, in whichever worker: resumes, 1 or 2 workers and Dask give identical rows.
Without a C compiler the law keeps the MultibodyPlant's. A ``--perturb model`` sample's torque takes
the factors as symbols, where the graph of a model built with them holds its inertias as constants
that CasADi folds: the same to rounding (~1e-15 relative). ``tests/scenarios/test_sweep_loop.py``
checks all of these.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ffsms_drake.diagrams.controller_config import NMPC_KINDS
from ffsms_drake.diagrams.loop_start import control_space, path_follows_plant
from ffsms_drake.systems.planner import PathPlanner

# Reused diagrams per process, most recent last: a worker runs one sweep's few runs at a time.
_CACHE_SIZE = 8
_cache: dict = {}


def simulate(cfg, *, on_simulator=None):
    """Simulate one run alone in a fresh diagram (any robot)."""
    from ffsms_drake.diagrams.closed_loop import simulate as simulate_loop

    return simulate_loop(cfg, on_simulator=on_simulator)


#: The thesis arm's controller kinds whose only model-built system is the closed-form law (its
#: parameters in the Context): PD, PID and the outer loops designed from the gains alone.
_CLOSED_FORM_KINDS = ("pd", "pid", "pd_mpc", "pd_dmpc", "pd_hinf", "minmax_mpc")


def thesis_model_in_context(cfg) -> bool:
    """Whether everything the thesis arm's controller builds from its model (``model.thesis_arm``,
    h_CM) is a closed-form law with them in its Context: PD, PID or an outer loop designed from the
    gains (a tube MPC with its declared ``w_bar``), no estimator (its discrete model), no thrusters,
    and in Cartesian space h_CM = 0 (else the general law on the model's URDF)."""
    c = cfg.controller
    kind_ok = c.kind in _CLOSED_FORM_KINDS or (c.kind == "tube_mpc" and c.tube.w_bar is not None)
    cartesian_ok = control_space(cfg) == "joint" or cfg.controller_h_cm() == 0.0
    return (cfg.is_thesis_arm and kind_ok and cartesian_ok and cfg.estimator.kind == "none"
            and cfg.thrusters is None and cfg.robot.flexibility is None)


def reusable(cfg) -> bool:
    """Whether a run's diagram does not depend on its sample (see the module's docstring)."""
    if cfg.model.momentum is None and cfg.momentum:  # the law assumes the plant's (sampled) momentum
        return False
    if cfg.controller.kind in NMPC_KINDS and path_follows_plant(cfg):  # it tracks a Python quintic
        return False
    if cfg.is_thesis_arm:
        plant_side = cfg.plant in ("analytic", "multibody") and cfg.robot.flexibility is None \
            and cfg.controller.mpc.acceleration_error != "plant_true"  # ErrorAcceleration holds the plant's
        return plant_side and (cfg.model.thesis_arm is None or thesis_model_in_context(cfg))
    return not cfg.model.inertia_factors or _model_factors_in_context(cfg)


# The controller kinds whose only use of the controller's model is the joint-space law's torque
# (an MPC or H-infinity outer loop on the per-axis error model, which holds no model).
_LAW_ONLY_KINDS = ("pd", "pid", "pd_mpc", "pd_dmpc", "pd_hinf")


def _model_factors_in_context(cfg) -> bool:
    """Whether a file robot's sampled controller model (``model.inertia_factors``) can live in the
    law's Context: a joint-space run (the compiled torque is the joint-space law's), its torque
    compiled with the factors as inputs (a C compiler) and nothing else built on that model (an
    estimator's discrete model, a free-flying law, an NMPC, a tube)."""
    from ffsms_drake.model.compiled_dynamics import c_compiler

    return (control_space(cfg) == "joint" and cfg.controller.kind in _LAW_ONLY_KINDS
            and cfg.estimator.kind == "none" and cfg.thrusters is None
            and cfg.robot.flexibility is None and c_compiler() is not None)


def _nominal(cfg):
    """``cfg`` without what a sample puts in the Context (the plant's inertia factors or thesis-arm
    parameters, a closed-form law's model, a file robot's controller-model factors, the plant's momentum)."""
    if cfg.is_thesis_arm:
        robot = dataclasses.replace(cfg.robot, thesis_arm=None)
        # a closed-form law's model and h_CM are in the Context (its Cartesian law's h_CM is 0)
        model = dataclasses.replace(cfg.model, thesis_arm=None, momentum=None) if thesis_model_in_context(cfg) \
            else cfg.model
    else:
        robot = dataclasses.replace(cfg.robot, inertia_factors={})
        model = dataclasses.replace(cfg.model, inertia_factors={})
    return dataclasses.replace(cfg, robot=robot, model=model, momentum=[], name="")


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
    """A loop built once (with the file's inertias, the thesis arm's Table 5-1 set) and run for many
    samples, each in a fresh Context holding what the sample changes: the plant's inertia factors or
    parameters and h_CM, a closed-form law's model, the path planned on the sample's plant and the
    singularity threshold at its start, and its initial state. Only for configs that
    :func:`reusable` accepts and whose :func:`_key` is the one it was built with."""

    def __init__(self, cfg):
        from ffsms_drake.diagrams.closed_loop import build_loop

        self.diagram, self.handles = build_loop(_nominal(cfg))
        law = self.handles["law"]
        # the law's model is the nominal one of every sample: compiled once, taking the model's factors
        # from the Context when the samples change them
        self.model_factors = bool(not cfg.is_thesis_arm and cfg.model.inertia_factors)
        if law is not None and not law.compile_joint_torque(factors=self.model_factors) and self.model_factors:
            raise RuntimeError("the controller model's factors need the law's torque compiled (no C compiler)")

    def start_of(self, cfg):
        """The LoopStart of sample ``cfg`` on its own plant, or None where it is the built one's (a
        file robot's joint-space quintic, which is the configuration's)."""
        from ffsms_drake.diagrams.loop_start import loop_start

        if cfg.is_thesis_arm:  # inverse kinematics on the sample's plant in Cartesian space, its h_CM
            return loop_start(cfg)
        if not path_follows_plant(cfg):
            return None
        model = self.handles["plant"].model  # its runs read the Context's inertias, not the model's
        model.set_inertia_factors(cfg.robot.inertia_factors or None)
        start = loop_start(cfg, model)
        built = self.handles["start"].R_ref
        if (start.R_ref is None) != (built is None) or (built is not None and not np.array_equal(start.R_ref, built)):
            raise RuntimeError("the sample's R_ref differs from the built law's: its diagram cannot be reused")
        return start

    def simulate(self, cfg, *, on_simulator=None):
        """Run ``cfg`` to ``cfg.t_final`` on a new Context of the built diagram; its LoopResult."""
        from ffsms_drake.diagrams.closed_loop import simulate_built

        cfg.validate()
        if not cfg.is_thesis_arm and bool(cfg.model.inertia_factors) != self.model_factors:
            raise ValueError("model.inertia_factors: this reused diagram was built "
                             f"{'with' if self.model_factors else 'without'} the controller model's factors")
        h, start = self.handles, self.start_of(cfg)
        if not cfg.is_thesis_arm and start is None and not self.model_factors:
            # the file robot's plant factors and momentum: closed_loop.run_loop sets them
            return simulate_built(self.diagram, h, cfg, on_simulator=on_simulator)

        def put_sample(sim):  # before the run starts
            root = sim.get_mutable_context()
            if cfg.is_thesis_arm:
                plant = h["plant"]
                plant.set_parameters(plant.GetMyMutableContextFromRoot(root), cfg.plant_parameters(), cfg.plant_h_cm())
                if thesis_model_in_context(cfg):
                    ctrl = h["controller"]
                    ctrl.set_model_parameters(ctrl.GetMyMutableContextFromRoot(root), cfg.model_parameters(),
                                              cfg.controller_h_cm())
            elif self.model_factors:  # the controller model's factors, in the law's Context
                ctrl = h["controller"]
                ctrl.set_model_factors(ctrl.GetMyMutableContextFromRoot(root), cfg.model.inertia_factors)
            planner = h["planner"]
            if isinstance(planner, PathPlanner):
                planner.set_path(planner.GetMyMutableContextFromRoot(root), start.trajectory.to_piecewise_polynomial())
            if getattr(h["singularity_stop"], "stops_at_singularity", False):  # the controller's Cartesian law
                ctrl = h["controller"]
                ctrl.set_singularity_threshold(ctrl.GetMyMutableContextFromRoot(root), start.singularity_threshold)
            if on_simulator is not None:
                on_simulator(sim)

        return simulate_built(self.diagram, h, cfg, on_simulator=put_sample, start=start)
