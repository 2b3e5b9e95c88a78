"""Issue #33: Scenario 1 on a compliant arm (``flexible.yaml``, docs/flexibility.md).

    ffsms-drake run flexible --out DIR [--t-final T] [--force]

S1's path and disturbance, the thesis's rigid controllers (PID, PD + MPC) and the composite law
(each rigid law plus the fast term -k_v (theta' - q')), on: the rigid plant; flexible joints at
three stiffnesses; flexible links (aluminium tubes). Per run: the largest tracking errors, the
end-effector's residual vibration after t_f (``analysis.vibration``), the base's attitude change,
the torques; a sweep of the joints' stiffness shows where the rigid design stops being good enough.
Always on the MultibodyPlant: ``--plant`` is ignored (a flexible plant has no analytic form), and
``--t-final`` before t_f leaves the residual vibration unmeasured (null).
"""

# no ``from __future__ import annotations``: pydrake's typed loader needs the real field types

import copy
import dataclasses
import math
import typing
from pathlib import Path

import numpy as np

from ffsms_drake.analysis.vibration import residual_vibration
from ffsms_drake.common.io import atomic_output_dir
from ffsms_drake.common.yaml_config import ConfigError, load_config
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.flexibility_config import (
    FlexibilityConfig,
    FlexibleJointsConfig,
    FlexibleLinksConfig,
    simulate_flexible,
)
from ffsms_drake.diagrams.flexible_mpc_config import FlexibleMPCConfig
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.output import write_json
from ffsms_drake.scenarios.scenario import load_scenario

Optional = typing.Optional
NAME = "flexible"
HERE = Path(__file__).resolve().parent


@dataclasses.dataclass
class JointLevels:
    """The flexible joints' stiffness levels (N m/rad), damping ratio, rotor (kg m^2) and gear ratio."""

    stiffness_levels: list[float] = dataclasses.field(default_factory=list)
    damping_ratio: float = 0.02
    rotor_inertia: float = 1.0e-4
    gear_ratio: float = 100.0

    def config(self, k: float) -> FlexibleJointsConfig:
        """The joints of stiffness k: d = 2 zeta sqrt(k B), B = N^2 J_m (the spring on its rotor)."""
        B = self.gear_ratio ** 2 * self.rotor_inertia
        d = 2.0 * self.damping_ratio * math.sqrt(k * B) if math.isfinite(k) else 0.0  # inf: welded
        return FlexibleJointsConfig(stiffness=[k], damping=[d],
                                    rotor_inertia=[self.rotor_inertia], gear_ratio=[self.gear_ratio])


@dataclasses.dataclass
class LinkTubes:
    """The flexible links: names, EI (N m^2), segments, tube radius (m), first-mode damping ratio."""

    links: list[str] = dataclasses.field(default_factory=list)
    EI: float = 7.5e4
    segments: int = 8
    radius: float = 0.05
    damping_ratio: float = 0.02


@dataclasses.dataclass
class Sweep:
    """The stiffness sweep (N m/rad), its runs and the "good enough" criterion (see flexible.yaml)."""

    stiffness: list[float] = dataclasses.field(default_factory=list)
    controllers: list[str] = dataclasses.field(default_factory=list)
    error_factor: float = 1.5
    vibration_max: float = 1.0e-5


@dataclasses.dataclass
class FlexibleStudy:
    """``flexible.yaml``: which scenario's path, which rigid runs, the compliance to put under them."""

    name: str = NAME
    description: str = ""
    scenario: str = "s1"
    #: the path's duration (s; null: the scenario's t_f, 6 s for S1)
    t_f: Optional[float] = None
    t_final: float = 9.0
    controllers: list[str] = dataclasses.field(default_factory=list)
    composite_gain: float = 30.0
    joints: JointLevels = dataclasses.field(default_factory=JointLevels)
    links: LinkTubes = dataclasses.field(default_factory=LinkTubes)
    sweep: Sweep = dataclasses.field(default_factory=Sweep)
    #: the linear MPC on the flexible model (``controller.kind: flexible_mpc``), a run ``flexible_mpc`` on
    #: every flexible case (null: none)
    flexible_mpc: Optional[FlexibleMPCConfig] = None
    #: each composite run also with the fast term about the slow manifold (``<run>_manifold``:
    #: ``controller.deflection_manifold``)
    manifold_runs: bool = False


#: The run of ``FlexibleStudy.flexible_mpc``.
MPC_RUN = "flexible_mpc"


def _run_config(study: FlexibleStudy, sc, run: str, t_end: float):
    """The LoopConfig of ``run``: one of the scenario's (``_composite``: with the fast term;
    ``_manifold``: the fast term about the slow manifold, Spong's), or ``flexible_mpc`` (the
    scenario's path and disturbance, the MPC of ``study.flexible_mpc``)."""
    if run == MPC_RUN:
        cfg = sc.run_config(study.controllers[0], t_final=t_end)
        cfg.controller.kind = MPC_RUN
        cfg.controller.flexible_mpc = copy.deepcopy(study.flexible_mpc)
        return cfg
    cfg = sc.run_config(_rigid_of(run), t_final=t_end)
    if run != _rigid_of(run):
        cfg.controller.deflection_damping = [study.composite_gain]
        cfg.controller.deflection_manifold = run.endswith("_manifold")
    return cfg


def _rigid_of(run: str) -> str:
    """The rigid law of a composite run (``pid_composite``, ``pid_manifold``: ``pid``)."""
    return run.removesuffix("_composite").removesuffix("_manifold")


def load_study(path=None) -> FlexibleStudy:
    """The study of ``path`` (default the shipped ``flexible.yaml``)."""
    study = load_config(FlexibleStudy, filename=path or HERE / "flexible.yaml")
    if not study.joints.stiffness_levels:
        raise ConfigError("joints.stiffness_levels: at least one stiffness (N m/rad)")
    if not (math.isfinite(study.composite_gain) and study.composite_gain >= 0):
        raise ConfigError(f"composite_gain: must be finite and >= 0 (N m s/rad), got {study.composite_gain}")
    return study


def _link_damping(loop, tubes: LinkTubes) -> list:
    """Per flexible link, the passive joints' damping that gives its first mode (the rest of the arm
    held, at the start) the damping ratio ``tubes.damping_ratio`` (``model.beam_modes``)."""
    from ffsms_drake.diagrams.flexibility_config import make_flexible_plant
    from ffsms_drake.model.beam_modes import damping_for_ratio

    fp = make_flexible_plant(loop)
    ctx = fp.plant.CreateDefaultContext()
    out = {}
    for link in tubes.links:
        joints = [j for j in fp.passive_joints if j.name().startswith(f"{link}_flex")]
        out[link] = damping_for_ratio(fp.plant, ctx, joints, tubes.damping_ratio)
    return out


def _configs(study: FlexibleStudy, t_final=None):
    """{case: {run: LoopConfig}}: the rigid plant, each joint stiffness, the flexible links."""
    sc = load_scenario(study.scenario)
    if study.t_f is not None:
        sc.base.trajectory.t_f = float(study.t_f)
    t_end = float(t_final if t_final is not None else study.t_final)
    cases = {}

    def runs(flex, composite):
        fast = ("_composite", "_manifold") if study.manifold_runs else ("_composite",)
        names = [r for run in study.controllers for r in ((run,) + tuple(run + f for f in fast) if composite else (run,))]
        if flex is not None and study.flexible_mpc is not None:
            names.append(MPC_RUN)
        out = {}
        for run in names:
            out[run] = _run_config(study, sc, run, t_end)
            out[run].robot.flexibility = copy.deepcopy(flex)
        return out

    cases["rigid"] = runs(None, False)
    # the flexible plant's own rigid limit: the rotors welded to their links (their inertia unmodelled)
    cases["rigid_rotors"] = runs(FlexibilityConfig(joints=study.joints.config(math.inf)), False)
    for k in study.joints.stiffness_levels:
        cases[f"joints_k{k:g}"] = runs(FlexibilityConfig(joints=study.joints.config(k)), True)
    if study.links.links:
        t = study.links
        flex = FlexibilityConfig(links=FlexibleLinksConfig(links=list(t.links), EI=[t.EI], damping=[0.0],
                                                           segments=t.segments, radius=t.radius))
        probe = sc.run_config(study.controllers[0], t_final=t_end)
        probe.robot.flexibility = flex
        modes = _link_damping(probe, t)
        flex.links.damping = [modes[link][1] for link in t.links]
        cases["links"] = runs(flex, False)
        cases["links"]["_modes"] = modes
    return cases, sc


def _metrics(r, y, t_f: float, ref=None) -> dict:
    """The run's measures: errors, residual vibration of the end-effector (x_E, y_E; less the
    reference run ``ref``, the same controller on the rigid limit, when given), base, torques."""
    from ffsms_drake.model.signals import MeasuredLayout

    lay = r.layout
    pose = lay.ee_pose

    def vibration(cols):
        if r.t[-1] < t_f + 0.01:  # a run cut short (``--t-final``): nothing after the motion to measure
            return None
        return residual_vibration(r.t, r.measured[:, pose][:, cols], t_f,
                                  reference=None if ref is None else (ref.t, ref.measured[:, pose][:, cols]))

    m = {"max_abs_position_error": np.abs(r.error[:, :3]).max(0).tolist(),
         "max_abs_rate_error": np.abs(r.error[:, 3:6]).max(0).tolist(),
         "residual_vibration_m": vibration(slice(0, 2)),
         "residual_vibration_theta_E_rad": vibration(slice(2, 3)),
         "base_attitude_change_deg": float(np.degrees(r.measured[-1, lay.theta0] - r.measured[0, lay.theta0])),
         "base_attitude_range_deg": float(np.degrees(np.ptp(r.measured[:, lay.theta0]))),
         "max_abs_torque": np.abs(r.tau).max(0).tolist(),
         "rms_torque": np.sqrt((r.tau ** 2).mean(0)).tolist(),
         "wall_time_s": r.wall_time_s}
    if y is not None:
        fl = MeasuredLayoutOf(r)
        springs = fl.motors and r.config.robot.flexibility.joints.stiffness[0] < math.inf
        m["max_abs_deflection_rad"] = np.abs(y[:, fl.theta_m] - y[:, fl.q]).max(0).tolist() if springs else None
        # the fast subsystem's activity after the motion: what the composite law's term damps
        after = r.t >= t_f
        m["rms_deflection_rate_after_t_f"] = np.sqrt(((y[after][:, fl.theta_mdot] - y[after][:, fl.qdot]) ** 2)
                                                     .mean(0)).tolist() if springs and after.any() else None
        pieces = y.shape[1] - MeasuredLayout(lay.n, lay.mode, motors=True).size
        if pieces:  # flexible links: their pieces' bending phi (strain gauges), the largest of any piece
            fb = MeasuredLayout(lay.n, lay.mode, motors=True, segments=pieces // 2)
            m["max_abs_bending_rad"] = float(np.abs(y[:, fb.phi]).max())
            m["rms_bending_rate_after_t_f"] = float(np.sqrt((y[after][:, fb.phidot] ** 2).mean())) \
                if after.any() else None
    return m


def _reduction(m: dict, mpc: dict, key: str):
    """100 (1 - b / a) of a run's measure ``key`` (a) and the MPC's (b): the residual vibration's
    amplitude, or the worst joint's entry; None where one is missing."""
    a, b = m.get(key), mpc.get(key)
    if a is None or b is None:
        return None
    a, b = (x["amplitude"] if key == "residual_vibration_m" else max(x) if isinstance(x, list) else x for x in (a, b))
    return None if a <= 0 else 100.0 * (1.0 - b / a)


def _mpc_reduction(blocks: dict) -> dict:
    """Per case, the flexible MPC's reductions (%) against each other stable run of the case (the
    rigid laws, the composite ones): of the residual vibration's amplitude, the largest deflection
    (the joints' worst) and the RMS deflection rate after t_f."""
    out = {}
    for case, block in blocks.items():
        mpc = block.get(MPC_RUN)
        if mpc is None or "failed" in mpc:
            continue
        for run, m in block.items():
            if run != MPC_RUN and not run.startswith("_") and "failed" not in m:
                out[f"{run}@{case}"] = {k: _reduction(m, mpc, k) for k in
                                        ("residual_vibration_m", "max_abs_deflection_rad",
                                         "rms_deflection_rate_after_t_f")}
    return out


def MeasuredLayoutOf(r):
    """The flexible layout of a run's robot (motor angles after the rigid signals)."""
    from ffsms_drake.model.signals import MeasuredLayout

    return MeasuredLayout(r.layout.n, r.layout.mode, motors=r.config.robot.flexibility.joints is not None)


def _simulate(cfg):
    if cfg.robot.flexibility is None:
        return simulate(cfg, log_torque=True), None
    return simulate_flexible(cfg)


def _sweep(study: FlexibleStudy, sc, t_end: float, rigid: dict, references: dict) -> dict:
    """Per swept stiffness and run, the measures; and per run the smallest stiffness from which on
    the run stays "good enough" against the rigid plant's (``Sweep``)."""
    s, out = study.sweep, {"stiffness": list(s_ for s_ in study.sweep.stiffness), "runs": {}}
    for run in s.controllers:
        base = run if run == MPC_RUN else _rigid_of(run)
        ref = rigid[base]
        rows = []
        for k in s.stiffness:
            cfg = _run_config(study, sc, run, t_end)
            cfg.robot.flexibility = FlexibilityConfig(joints=study.joints.config(k))
            try:
                r, y = simulate_flexible(cfg)
                rows.append(_metrics(r, y, sc.base.trajectory.t_f, references[base]))
            except RuntimeError as e:  # an unstable loop: the integrator gives up
                rows.append({"failed": str(e).splitlines()[0]})
        err_ref = max(ref["max_abs_position_error"][:2])
        good = [("failed" not in m and max(m["max_abs_position_error"][:2]) <= s.error_factor * err_ref
                 and (m["residual_vibration_m"] is None or m["residual_vibration_m"]["amplitude"] <= s.vibration_max))
                for m in rows]
        first = next((i for i in range(len(good)) if all(good[i:])), None)
        out["runs"][run] = {"metrics": rows, "good_enough": good,
                            "good_enough_from_stiffness": None if first is None else s.stiffness[first]}
    return out


def _sweep_figure(sweep: dict, rigid: dict):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    k = np.asarray(sweep["stiffness"])
    for run, block in sweep["runs"].items():
        rows = block["metrics"]
        err = [max(m["max_abs_position_error"][:2]) if "failed" not in m else np.nan for m in rows]
        vib = [m["residual_vibration_m"]["amplitude"] if "failed" not in m and m["residual_vibration_m"]
               else np.nan for m in rows]
        axes[0].loglog(k, err, "o-", label=run)
        axes[1].loglog(k, vib, "o-", label=run)
    swept = {r.removesuffix("_composite") for r in sweep["runs"]}
    for m in (m for r, m in rigid.items() if r in swept):
        axes[0].axhline(max(m["max_abs_position_error"][:2]), ls="--", lw=0.8, color="k")
    axes[0].set(xlabel="joint stiffness k (N m/rad)", ylabel="max |e_x|, |e_y| (m)", title="tracking error")
    axes[1].set(xlabel="joint stiffness k (N m/rad)", ylabel="amplitude (m)",
                title="residual vibration after t_f, less the rigid limit's motion")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("S1 on flexible joints: the stiffness sweep (dashed: the rotors welded, the rigid limit; "
                 "a missing point: the loop went unstable)")
    fig.tight_layout()
    return fig


def run(out_dir, *, plant=None, force=False, t_final=None, animate=False, study_file=None) -> dict:
    """Run the study (``study_file``, default ``flexible.yaml``) and write its results folder;
    returns the metrics."""
    study = load_study(study_file)
    cases, sc = _configs(study, t_final)
    for runs in cases.values():
        for name, cfg in runs.items():
            if not name.startswith("_"):
                cfg.validate()
    t_f = sc.base.trajectory.t_f
    t_end = next(iter(cases["rigid"].values())).t_final  # --t-final before t_f: no residual vibration
    with atomic_output_dir(out_dir, force=force) as tmp:
        names, blocks, results = [], {}, {}

        def put(fig, fname):
            figures.save(fig, tmp / fname)
            names.append(fname)

        for case, runs in cases.items():
            block = blocks[case] = {}
            for name, cfg in runs.items():
                if name.startswith("_"):
                    continue
                try:
                    r, y = _simulate(cfg)
                except RuntimeError as e:  # the loop went unstable: a dynamic singularity, or worse
                    block[name] = {"failed": str(e).splitlines()[0]}
                    continue
                results[f"{name}@{case}"] = r
                limit = None if case in ("rigid", "rigid_rotors") else \
                    results.get(f"{name if name == MPC_RUN else _rigid_of(name)}@rigid_rotors")
                block[name] = _metrics(r, y, t_f, limit)
            if "_modes" in runs:
                block["_link_first_modes"] = {k: {"omega_1_rad_s": w, "passive_joint_damping": d}
                                              for k, (w, d) in runs["_modes"].items()}
        for case in cases:
            if case in ("rigid", "rigid_rotors"):
                continue
            sel = {k.split("@")[0]: v for k, v in results.items() if k.endswith(f"@{case}")}
            if not sel:
                continue
            put(figures.three_panel(next(iter(sel.values())).t, {r: (v.t, v.error[:, 0:3]) for r, v in sel.items()},
                                    figures.CART_LABELS, ["e_x (m)", "e_y (m)", "e_theta (rad)"],
                                    f"S1 on a flexible arm ({case}): errors"), f"fig_flexible_errors_{case}.png")
        limits = {run: results[f"{run}@rigid_rotors"] for run in study.controllers + [MPC_RUN]
                  if f"{run}@rigid_rotors" in results}
        sweep = _sweep(study, sc, t_end, blocks["rigid_rotors"], limits) if study.sweep.stiffness else None
        if sweep is not None:
            put(_sweep_figure(sweep, blocks["rigid_rotors"]), "fig_flexible_stiffness_sweep.png")
        reduction, manifold = {}, {}
        for case, block in blocks.items():
            for run in study.controllers:
                c, s_ = block.get(f"{run}_composite"), block.get(f"{run}_manifold")
                for other in (run, f"{run}_composite"):  # Spong's fast term against the rigid and the plain
                    if s_ is not None and "failed" not in s_ and "failed" not in block[other]:
                        manifold[f"{run}_manifold@{case}_vs_{other}"] = {
                            k: _reduction(block[other], s_, k) for k in ("residual_vibration_m",
                                                                         "rms_deflection_rate_after_t_f")}
                if c is not None and "failed" not in c and "failed" not in block[run] and \
                        c["residual_vibration_m"] is not None:
                    a, b = block[run]["residual_vibration_m"]["amplitude"], c["residual_vibration_m"]["amplitude"]
                    ra, rb = (max(x["rms_deflection_rate_after_t_f"]) for x in (block[run], c))
                    reduction[f"{run}@{case}"] = {
                        "residual_vibration": 100.0 * (1.0 - b / a) if a > 0 else None,
                        "rms_deflection_rate_after_t_f": 100.0 * (1.0 - rb / ra) if ra > 0 else None}
        metrics = {"scenario": NAME, "plant": "multibody (flexible)", "description": study.description,
                   "t_f": t_f, "t_final": t_end, "cases": blocks, "stiffness_sweep": sweep,
                   "composite_vibration_reduction_percent": reduction,
                   "manifold_vibration_reduction_percent": manifold,
                   "flexible_mpc_reduction_percent": _mpc_reduction(blocks),
                   "controllers": {k: {"max_abs_error": np.abs(v.error).max(0).tolist(),
                                       "wall_time_s": v.wall_time_s} for k, v in results.items()},
                   "figures": names}
        write_json(tmp / "metrics.json", metrics)
    return metrics


__all__ = ["FlexibleStudy", "load_study", "run"]
