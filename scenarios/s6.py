"""Scenario 6 (beyond the thesis, issue #20): a target in the path-dependent workspace that the
straight quintic path cannot reach without crossing a dynamic singularity (``s6.yaml``).

    ffsms-drake run s6 --out DIR [--plant analytic] [--t-final T] [--force]

1. The thesis's straight quintic Cartesian path to the target is checked as today, and refused:
   the message is recorded (a target it accepted would make this scenario pointless: an error).
2. For each cost of ``COSTS`` the path is planned through the PDW (``planning.pdw_planner``) and
   tracked in joint space by every controller of the scenario on its plant, with S1's constant
   joint disturbance.

metrics.json: per cost, the plan (min |det J*|, base excursion, solver, time) and per run the
metrics, the final end-effector pose error against the target after tracking and the max torque.
"""

from __future__ import annotations

import copy

import numpy as np

from ffsms_drake.common.io import atomic_output_dir
from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.loop_start import planned_path
from ffsms_drake.model.kinematics import end_effector_pose
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.chapter5 import check_scenario
from ffsms_drake.scenarios.output import metrics_of, reductions_vs, write_json, write_timeseries
from ffsms_drake.scenarios.scenario import load_scenario

NAME = "s6"
COSTS = ("smooth", "base", "base-return")


def straight_path_refusal(scenario, plant=None, t_final=None) -> str:
    """The refusal the straight quintic path gets today (ConfigError's message)."""
    straight = copy.deepcopy(scenario)
    straight.base.trajectory.planner = "quintic"
    try:
        check_scenario(straight, plant, t_final)
    except ConfigError as e:
        return str(e)
    raise ConfigError(f"scenario {scenario.name!r}: the straight quintic path to trajectory.end is feasible; "
                      "this scenario needs a target it cannot reach")


def run(out_dir, *, plant=None, force=False, t_final=None, animate=False) -> dict:
    """Run Scenario 6 and write its results folder; returns the metrics."""
    scenario = load_scenario(NAME)
    scenario.validate(plant=plant, t_final=t_final)
    refusal = straight_path_refusal(scenario, plant, t_final)
    runs = list(scenario.controllers)
    plans = {}
    for cost in COSTS:  # every plan before anything is written: an infeasible one is refused here
        cfg = scenario.run_config(runs[0], plant=plant, t_final=t_final)
        cfg.trajectory.plan.cost = cost
        plans[cost] = planned_path(cfg)
    params = scenario.base.plant_parameters()
    tr = scenario.base.trajectory
    target = tr.si(tr.end)
    with atomic_output_dir(out_dir, force=force) as tmp:
        names, every, blocks = [], {}, {}

        def put(fig, fname):
            figures.save(fig, tmp / fname)
            names.append(fname)

        margin = tr.plan.margin_factor * min(scenario.run_config(r).singularity_threshold() for r in scenario.controllers)
        for cost, path in plans.items():
            res = {}
            for r in runs:
                cfg = scenario.run_config(r, plant=plant, t_final=t_final)
                cfg.trajectory.plan.cost = cost
                cfg.name += f"_{cost}"
                res[r] = simulate(cfg)
            m = metrics_of(res)
            for r, v in res.items():
                y = v.measured[-1]
                pose = end_effector_pose(params, y[0:3], y[6])
                m[r]["final_pose_error"] = (pose - target).tolist()
            blocks[cost] = {"plan": {"min_abs_det_J_star": float(path.min_abs_det_J_star), "margin": margin,
                                     "base_excursion_deg": float(np.degrees(path.base_excursion)),
                                     "final_theta0_deg": float(np.degrees(path.theta0[-1])),
                                     "final_pose_error": np.asarray(path.final_pose_error).tolist(),
                                     "objective": float(path.objective), "solver": path.solver,
                                     "solver_status": path.solver_status, "solve_time_s": float(path.solve_time_s)},
                            "controllers": m, "reduction_vs_pid": reductions_vs(m)}
            every.update({f"{r}@{cost}": v for r, v in res.items()})
            put(figures.plan_figure(params, path, f"Scenario 6: the {cost} plan", margin=margin),
                f"fig_s6_plan_{cost}.png")
            first = next(iter(res.values()))
            put(figures.three_panel(first.t, {r: (v.t, v.error[:, 0:3]) for r, v in res.items()},
                                    figures.JOINT_LABELS, ["e (rad)"] * 3,
                                    f"Scenario 6: joint errors tracking the {cost} plan"), f"fig_s6_errors_{cost}.png")
        # the singular set in joint space (Figure 2-3 (a)): where each plan's (q1, q2) passes it
        fig = figures.singular_curves_figure(params)
        ax = fig.axes[0]
        for (cost, path), color in zip(plans.items(), ("tab:green", "tab:orange", "tab:purple")):
            ax.plot(np.degrees(np.mod(path.q[:, 0], 2 * np.pi)), np.degrees(np.mod(path.q[:, 1], 2 * np.pi)), ".",
                    ms=1.5, color=color, label=f"{cost} plan")
        ax.legend(fontsize=7)
        ax.set_title("Scenario 6: the plans against the singular set, j* = 0 (Figure 2-3 (a))")
        put(fig, "fig_s6_singular_set.png")
        t0 = next(iter(plans.values())).t
        put(figures.single_panel(t0, {c: (p.t, np.degrees(p.theta0)[:, None]) for c, p in plans.items()},
                                 "theta0 (deg)", "Scenario 6: base attitude along each plan"), "fig_s6_base_attitude.png")
        first = next(iter(every.values()))
        metrics = {"scenario": NAME, "plant": plant or scenario.base.plant, "description": scenario.description,
                   "straight_path_refused": refusal, "target": {"x_m": float(tr.end[0]), "y_m": float(tr.end[1]),
                                                                "theta_deg": float(tr.end[2])},
                   "costs": blocks, "t_final": float(first.t[-1]),
                   "error_measure": "max over the run of |q_d - q| per joint (rad); final_pose_error: the "
                                    "end-effector's pose at the end against the target (m, m, rad)",
                   "thesis": {}, "figures": names}
        write_json(tmp / "metrics.json", metrics)
        write_timeseries(tmp / "timeseries.npz", every)
    return metrics
