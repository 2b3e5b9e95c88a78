"""Scenario 5 (beyond the thesis): Scenario 1's path with residual angular momentum (``s5.yaml``).

    ffsms-drake run s5 --out DIR [--plant analytic] [--t-final T] [--force]

Every run of the scenario is repeated for each plant momentum h_CM of ``momentum_levels`` and,
for each, each factor of ``model_momentum_factors`` (the controllers' model assumes factor * h).
metrics.json carries, per h and factor, the usual per-run metrics, the reduction of PD + MPC
against PID and the base attitude's change over the run. The thesis has no numbers for it.
"""

from __future__ import annotations

import numpy as np

from ffsms_drake.common.io import atomic_output_dir
from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.diagrams.loop_start import initial_configuration, trajectory_of
from ffsms_drake.planning.path_check import InfeasiblePathError, predict_cartesian_path
from ffsms_drake.scenarios import figures
from ffsms_drake.scenarios.output import metrics_of, reductions_vs, write_json, write_timeseries
from ffsms_drake.scenarios.scenario import load_scenario

NAME = "s5"


def check(scenario, plant=None, t_final=None) -> dict:
    """Refuse, before anything runs, a momentum whose planned path is unreachable or meets a dynamic
    singularity (ConfigError naming h_CM, the time and the configuration); returns {h: min |det J*|}."""
    scenario.validate(plant=plant, t_final=t_final)
    if not scenario.momentum_levels:
        raise ConfigError(f"scenario {scenario.name!r}: momentum_levels: at least one h_CM is needed")
    run = next(iter(scenario.controllers))
    out = {}
    for h in scenario.momentum_levels:
        cfg = scenario.run_config(run, plant=plant, t_final=t_final, h_cm=h)
        params = cfg.plant_parameters()
        q0, _, th0 = initial_configuration(cfg, params)
        thr = min(scenario.run_config(r).singularity_threshold() for r in scenario.controllers)
        try:
            pc = predict_cartesian_path(params, trajectory_of(cfg), q0, th0, max(cfg.t_final, cfg.trajectory.t_f),
                                        threshold=thr, h_cm=h)
        except InfeasiblePathError as e:
            raise ConfigError(f"momentum_levels: h_CM = {h:g} kg m^2/s: {e}") from e
        out[f"{h:g}"] = pc.min_abs_det
    return out


def _key(h, f):
    return f"h{h:g}_model{f:g}"


def run(out_dir, *, plant=None, force=False, t_final=None, animate=False) -> dict:
    """Run Scenario 5 and write its results folder; returns the metrics."""
    scenario = load_scenario(NAME)
    dets = check(scenario, plant, t_final)
    plant_name = plant or scenario.base.plant
    with atomic_output_dir(out_dir, force=force) as tmp:
        names, blocks, every = [], {}, {}

        def put(fig, fname):
            figures.save(fig, tmp / fname)
            names.append(fname)

        attitude = {}
        for h in scenario.momentum_levels:
            block = blocks[f"{h:g}"] = {}
            for f in scenario.model_momentum_factors:
                res = {r: simulate(scenario.run_config(r, plant=plant, t_final=t_final, h_cm=h, model_factor=f))
                       for r in scenario.controllers}
                m = metrics_of(res)
                first = next(iter(res.values()))
                block[f"{f:g}"] = {"model_h_cm": h * f, "controllers": m, "reduction_vs_pid": reductions_vs(m),
                                   "base_attitude_change_deg": float(np.degrees(first.measured[-1, 6]
                                                                                - first.measured[0, 6]))}
                every.update({f"{r}@{_key(h, f)}": v for r, v in res.items()})
                if f == scenario.model_momentum_factors[0]:
                    attitude[f"h = {h:g}"] = (first.t, first.measured[:, 6:7])
                if f != 1.0:  # the misestimated model: the errors worth a figure
                    sfx = f"h_CM = {h:g} kg m^2/s, model {f:g} h"
                    t0 = first.t
                    put(figures.three_panel(t0, {r: (v.t, v.error[:, 0:3]) for r, v in res.items()},
                                            figures.CART_LABELS, ["e_x (m)", "e_y (m)", "e_theta (rad)"],
                                            f"Scenario 5: errors, {sfx}"), f"fig_s5_errors_{_key(h, f)}.png")
                    put(figures.three_panel(t0, {r: (v.t, v.tau) for r, v in res.items()}, figures.JOINT_LABELS,
                                            ["tau (N m)"] * 3, f"Scenario 5: joint torques, {sfx}"),
                        f"fig_s5_torques_{_key(h, f)}.png")
        t0 = next(iter(attitude.values()))[0]
        put(figures.single_panel(t0, {k: (t, np.degrees(y)) for k, (t, y) in attitude.items()}, "theta0 (deg)",
                                 "Scenario 5: base attitude over time (model exact)"), "fig_s5_base_attitude.png")
        first = next(iter(every.values()))
        metrics = {"scenario": NAME, "plant": plant_name, "description": scenario.description,
                   "momentum_levels": blocks, "path_check_min_abs_det_J_star": dets,
                   "t_final": float(first.t[-1]),
                   "error_measure": "max over the run of |desired - actual| per axis (true plant output)",
                   "thesis": {}, "figures": names}
        if animate:
            from ffsms_drake.scenarios.animation import write_animation

            h, f = scenario.momentum_levels[-1], scenario.model_momentum_factors[-1]
            pick = f"pd_mpc@{_key(h, f)}"
            metrics["animation"] = write_animation(tmp, scenario, every[pick], pick, mode_2d=animate == "2d")
        write_json(tmp / "metrics.json", metrics)
        write_timeseries(tmp / "timeseries.npz", every)
    return metrics
