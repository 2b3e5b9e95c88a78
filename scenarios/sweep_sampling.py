"""What one sample of a Monte-Carlo sweep is: its sampled factors and the runs they configure.

A sweep is defined by its scenario; a small "sample model" per robot kind turns (seed, sample id)
into factors and the run configurations of that sample:

- the thesis arm (``task["scenario"]`` None): the Eq. (5-15) factors on m, l, r
  (``ffsms_drake.analysis.sampling``) applied to S1 without its disturbance, on the plant
  (Section 5.3.1) or on the controllers' model (5.3.2); the runs PID and PD + MPC, or those of
  ``--runs`` (any of S1's controllers);
- a robot from a URDF/SDFormat file (``task["scenario"]`` the robot scenario's path): one factor
  per link with mass (``FreeFloatingModel.body_names``, base first), the base's in
  [0.80, 1.05], every other link's in [0.95, 1.05], each scaling its link's mass and rotational
  inertia together (``robot.inertia_factors`` of the run's LoopConfig, or ``model.inertia_factors`` with
  ``--perturb model``); the file's lengths and centre-of-mass offsets are not perturbed. Every
  run (controller) of the scenario file, or those of ``--runs``.

Sample ``i`` of seed ``s`` draws its factors from ``numpy.random.default_rng([s, i])`` (row ``i``
of a seeded Saltelli design with ``--method sobol``), and its momentum (``--h-range LO HI``) from
``default_rng([s, i, 1])``, so the factors are those of the sweep without it. The momentum drawn:
the thesis arm's and a planar robot's h_CM (kg m^2/s, uniform in [LO, HI]); a spatial robot's
angular momentum about its CM, each of its three world components uniform in [LO, HI], with zero
linear momentum: the loop's ``momentum`` = [h_x, h_y, h_z, 0, 0, 0]. ``--model-h H`` is what
every controller assumes: H (thesis, planar), [H, H, H, 0, 0, 0] (spatial); without it the
thesis's controllers assume S1's 0 and a robot's its scenario's ``model.momentum`` (null: the
plant's own).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

#: Eq. (5-15) for a robot from a file: the base's mass factor, and every other massive link's.
BASE_BAND = (0.80, 1.05)
LINK_BAND = (0.95, 1.05)


# ---------------------------------------------------------------------------
# The thesis arm
# ---------------------------------------------------------------------------


def put_parameters(spec, params) -> None:
    """Make the thesis arm of ``spec`` (a loop's ``robot`` or ``model``) hold ``params``: a sample's
    own inertias, none scaled; a captured object stays."""
    spec.thesis_arm = dataclasses.replace(spec.arm(), m=list(params.m), I=list(params.I), l=list(params.l),
                                          r=list(params.r), scale_inertias_with_mass=False)


@functools.lru_cache(maxsize=1)
def scenario_model_h() -> float:
    """The angular momentum S1's controllers assume, kg m^2/s (``--model-h``'s default): 0."""
    from ffsms_drake.scenarios.scenario import load_scenario

    return load_scenario("s1").base.controller_h_cm()


def task_h_cm(task: dict) -> tuple[float, float]:
    """(plant h_CM, model h_CM) of a thesis ``task``, kg m^2/s: the plant's drawn from the task's
    "h_range" (``sampling.sample_h_cm``, seeded by (seed, id) alone), else 0 (S1's); the model's the
    task's "model_h", else S1's own (0)."""
    from ffsms_drake.analysis.sampling import sample_h_cm

    h_range, model_h = task.get("h_range"), task.get("model_h")
    h = 0.0 if h_range is None else sample_h_cm(task["seed"], task["id"], h_range)
    return h, float(scenario_model_h() if model_h is None else model_h)


def thesis_sample(task: dict, edit=None):
    """(scenario, {run: LoopConfig}, factors, FFSMSParameters) of a thesis ``task``; with the task's
    "h_range" or "model_h" the configs' momentum (plant) and model.momentum too (:func:`task_h_cm`).
    The configs are those of the task's "runs" (S1's controllers), PID and PD + MPC without it.
    ``edit(scenario)``, if given, changes the scenario before the configs are made (a test's hook)."""
    from ffsms_drake.analysis.sampling import apply_factors, saltelli_factors, sample_factors
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.scenarios.scenario import load_scenario
    from ffsms_drake.scenarios.sweep_store import THESIS_RUNS

    if task.get("method", "random") == "sobol":
        factors = saltelli_factors(task["seed"], task["n_base"])[task["id"]]
    else:
        factors = sample_factors(task["seed"], task["id"])
    params = apply_factors(FFSMSParameters.nominal(), factors)
    sc = load_scenario("s1")
    sc.base.disturbance = [0.0, 0.0, 0.0]  # Section 5.3: parametric uncertainty only
    put_parameters(sc.base.robot if task["perturb"] == "plant" else sc.base.model, params)
    if task.get("h_range") is not None or task.get("model_h") is not None:
        sc.base.set_h_cm(*task_h_cm(task))
    if edit is not None:
        edit(sc)
    runs = task.get("runs") or THESIS_RUNS
    cfgs = {run: sc.run_config(run, plant=task["plant"], t_final=task.get("t_final")) for run in runs}
    return sc, cfgs, factors, params


# ---------------------------------------------------------------------------
# A robot from a file
# ---------------------------------------------------------------------------


def robot_factors(body_names, seed: int, index: int) -> dict:
    """The inertia factors of sample ``index`` of seed ``seed``: {link: factor}.

    Eq. (5-15) for a robot from a file: uniform factors, the first link of ``body_names`` (the
    base, as ``FreeFloatingModel.body_names`` lists it) in ``BASE_BAND``, every other link in
    ``LINK_BAND``; a link's factor scales its mass and its rotational inertia together. The
    draws come from ``numpy.random.default_rng([seed, index])``, so they depend on (seed, index) only.
    """
    names = list(body_names)
    if not names:
        raise ValueError("body_names is empty: the robot has no link with mass")
    if len(set(names)) != len(names):
        raise ValueError(f"body_names has duplicates: {names}")
    if int(index) < 0:
        raise ValueError(f"index must be >= 0, got {index}")
    u = np.random.default_rng([int(seed), int(index)]).random(len(names))
    lo, hi = _bands(len(names))
    return {n: float(f) for n, f in zip(names, lo + (hi - lo) * u)}


def _bands(n: int):
    lo = np.array([BASE_BAND[0]] + [LINK_BAND[0]] * (n - 1))
    hi = np.array([BASE_BAND[1]] + [LINK_BAND[1]] * (n - 1))
    return lo, hi


def robot_problem(body_names) -> dict:
    """SALib's problem definition for a robot's inertia factors (the bands of :func:`robot_factors`)."""
    lo, hi = _bands(len(body_names))
    return {"num_vars": len(body_names), "names": list(body_names),
            "bounds": [[float(a), float(b)] for a, b in zip(lo, hi)]}


@functools.lru_cache(maxsize=8)
def _robot_saltelli(body_names: tuple, seed: int, n_base: int) -> np.ndarray:
    from SALib.sample import sobol as sobol_sample

    X = sobol_sample.sample(robot_problem(body_names), n_base, calc_second_order=True, seed=int(seed))
    X.setflags(write=False)
    return X


def robot_saltelli_factors(body_names, seed: int, n_base: int) -> np.ndarray:
    """Saltelli's design over a robot's factors: n_base (2 k + 2) rows, k = len(body_names); seeded,
    so every worker rebuilds the same matrix (cached per process, read-only)."""
    if not (isinstance(n_base, int) and n_base >= 2 and n_base & (n_base - 1) == 0):
        raise ValueError(f"the Sobol base sample count must be a power of 2 >= 2, got {n_base!r}")
    return _robot_saltelli(tuple(body_names), int(seed), n_base)


def sample_momentum(seed: int, index: int, h_range, mode: str, p_range=None, own=()) -> list:
    """A robot's momentum of sample ``index`` (the loop's ``momentum``): planar [h_z], the draw
    of ``sampling.sample_h_cm``; spatial [h_x, h_y, h_z, 0, 0, 0], each h uniform in ``h_range``
    from the same generator ``default_rng([seed, index, 1])`` (kg m^2/s; no linear momentum).
    With ``p_range`` (kg m/s) the linear momentum too, each component uniform in it from
    ``default_rng([seed, index, 2])``: planar [P_x, P_y, h_z], spatial [h; P]; the angular part
    is then ``h_range``'s draw, or (``h_range`` None) that of ``own``, the scenario's momentum."""
    from ffsms_drake.analysis.sampling import sample_h_cm

    planar = mode == "planar"
    if h_range is not None:
        if planar:
            h = [sample_h_cm(seed, index, h_range)]
        else:
            lo, hi = (float(v) for v in h_range)
            h = [float(x) for x in lo + (hi - lo) * np.random.default_rng([int(seed), int(index), 1]).random(3)]
    else:  # the scenario's angular momentum: planar [h_z] or [P_x, P_y, h_z], spatial [h; P]
        own = list(own or [])
        h = ([float(own[-1])] if own else [0.0]) if planar else ([float(x) for x in own[:3]] if own else [0.0] * 3)
    if p_range is None:
        return h if planar else h + [0.0, 0.0, 0.0]
    lo, hi = (float(v) for v in p_range)
    P = [float(x) for x in lo + (hi - lo) * np.random.default_rng([int(seed), int(index), 2]).random(2 if planar else 3)]
    return P + h if planar else h + P


def model_momentum(model_h, mode: str):
    """What ``--model-h H`` makes every robot controller assume (the loop's ``model.momentum``):
    planar [H], spatial [H, H, H, 0, 0, 0]; None (no --model-h): the scenario's own."""
    if model_h is None:
        return None
    return [float(model_h)] if mode == "planar" else [float(model_h)] * 3 + [0.0, 0.0, 0.0]


@functools.lru_cache(maxsize=8)
def robot_scenario(path: str):
    """The robot scenario of file ``path`` and its nominal model: (ScenarioConfig, FreeFloatingModel),
    loaded once per process."""
    from ffsms_drake.diagrams.loop_start import file_model
    from ffsms_drake.scenarios.robot import load_robot_scenario

    sc = load_robot_scenario(path)
    return sc, file_model(sc.base)


def robot_axes(sc, model) -> list:
    """The error axes of robot scenario ``sc``: the joints (also for an optimized plan, tracked in joint
    space), or the planar/spatial end-effector axes."""
    from ffsms_drake.diagrams.loop_start import control_space

    if control_space(sc.base) == "joint":
        return list(model.joint_names)
    if sc.base.robot.resolved_mode == "planar":
        return ["x_E", "y_E", "theta_E"]
    return ["x_E", "y_E", "z_E", "attitude x", "attitude y", "attitude z"]


def robot_sample(task: dict, edit=None):
    """(scenario, {run: LoopConfig}, factors, params) of a robot ``task``: its sampled inertia
    factors on the plant (or the model with perturb "model"), its momentum with "h_range", what the
    controllers assume with "model_h". ``edit(scenario)`` as in :func:`thesis_sample` (on a copy)."""
    import copy

    sc, model = robot_scenario(task["scenario"])
    bodies = list(model.body_names)
    if task.get("method", "random") == "sobol":
        row = robot_saltelli_factors(bodies, task["seed"], task["n_base"])[task["id"]]
        factors = {b: float(f) for b, f in zip(bodies, row)}
    else:
        factors = robot_factors(bodies, task["seed"], task["id"])
    if edit is not None:
        sc = copy.deepcopy(sc)
        edit(sc)
    params = {"inertia_factors": factors}
    mode = sc.base.robot.resolved_mode
    if task.get("h_range") is not None or task.get("p_range") is not None:
        params["momentum"] = sample_momentum(task["seed"], task["id"], task.get("h_range"), mode,
                                             task.get("p_range"), sc.base.momentum)
    cfgs = {}
    for run in task["runs"]:
        cfg = sc.run_config(run, plant=task.get("plant"), t_final=task.get("t_final"))
        if task["perturb"] == "plant":
            cfg.robot.inertia_factors = dict(factors)
        else:
            cfg.model.inertia_factors = dict(factors)
        if "momentum" in params:
            cfg.momentum = list(params["momentum"])
        if task.get("model_h") is not None:
            cfg.model.momentum = model_momentum(task["model_h"], mode)
        cfgs[run] = cfg
    return sc, cfgs, list(factors.values()), params
