"""The sections of ``REPORT.md`` beyond the thesis, with our numbers only: Scenario 5 (momentum),
state estimation, Scenario 6 (the PDW planner), the controllers side by side, robots from files."""

from __future__ import annotations

import json
from pathlib import Path

from ffsms_drake.scenarios.report_common import SCENARIOS, _fmt, _fmt_reduction, _load, _media


def _section_s5(d: Path) -> list:
    """Scenario 5 (#18): residual angular momentum; no thesis numbers exist for it."""
    m = _load(d, "s5")
    title = "## Scenario 5: residual angular momentum (beyond the thesis)"
    if not m:
        return [title, "", f"_not run: s5/metrics.json missing; `ffsms-drake run s5 --out {d}/s5` runs it_", ""]
    out = [title, "",
           "Scenario 1's path (Table 5-2) with the plant carrying an angular momentum h_CM about its CM, "
           "without S1's joint disturbance, so that the errors are the momentum's own; the controllers' "
           "model knows h exactly or underestimates it. The thesis assumes h_CM = 0 throughout and has no "
           f"numbers for this. Plant: {m['plant']}. Max |e| over the run per axis (x_E, y_E m; theta_E rad).",
           "", "| h_CM (kg m^2/s) | model h | PID max abs error | PD + MPC max abs error | reduction (%) | "
           "max abs torque PID (N m) | base turns (deg) |", "|---|---|---|---|---|---|---|"]
    for h, block in m["momentum_levels"].items():
        for f, b in block.items():
            c = b["controllers"]
            pid, mpc = c["pid"]["max_abs_error"], c["pd_mpc"]["max_abs_error"]
            red = _fmt_reduction(b["reduction_vs_pid"]["pd_mpc"], mpc, pid)
            out.append(f"| {h} | {float(f):g} h | {_fmt(pid)} | {_fmt(mpc)} | {red} | "
                       f"{_fmt(c['pid']['max_abs_torque'])} | {b['base_attitude_change_deg']:.2f} |")
    out += [""] + _media("s5", m)
    return out


def _section_estimation(d: Path) -> list:
    """State estimation (#19): S4 with EKF / UKF and S1 with a disturbance observer; no thesis numbers."""
    m = _load(d, "estimation")
    title = "## State estimation: EKF, UKF and a disturbance observer (beyond the thesis)"
    if not m:
        return [title, "", f"_not run: estimation/metrics.json missing; `ffsms-drake run estimation --out "
                f"{d}/estimation` runs it_", ""]
    out = [title, "",
           "The thesis feeds the raw noisy signals to its controllers and leaves filtering to future work. Here "
           "every controller runs sampled at 1/1024 s (which an estimator needs) and reads either the raw signals "
           "or the 14 signals rebuilt from an EKF's or a UKF's estimate (RK4 model of the controller's own "
           "parameters; R = the injected noise variance). The thesis has no numbers for this. Plant: "
           f"{m['plant']}. Max |e| over the run per axis (x_E, y_E m; theta_E rad); torque total variation "
           "sum |tau_k+1 - tau_k| per joint (N m).", "",
           "### Scenario 4 with estimation", "",
           "| variance | controller | estimator | max abs error | RMS error | torque total variation | max abs torque |",
           "|---|---|---|---|---|---|---|"]
    for var, block in m["s4"].items():
        for run, ests in block.items():
            for est, c in ests.items():
                out.append(f"| {var} | {run} | {est} | {_fmt(c['max_abs_error'])} | {_fmt(c['rms_error'])} | "
                           f"{_fmt(c['torque_total_variation'])} | {_fmt(c['max_abs_torque'])} |")
    out += ["", "### Scenario 1 with a disturbance observer", "",
            f"An EKF whose state carries the joint torque d (true value {_fmt(m['disturbance'])} N m, Eq. (5-5)), "
            f"sensors with noise variance {m['observer_noise_variance']:g}; with or without the estimated d fed "
            "forward. Time to 2 %: from when each estimate stays within 2 % of its true value.", "",
            "| controller | case | max abs error | final d estimate (N m) | time to 2 % (s) |", "|---|---|---|---|---|"]
    for run, cases in m["s1_observer"].items():
        for case, c in cases.items():
            dd = _fmt(c["d_final"]) if "d_final" in c else ""
            tt = _fmt(c["time_to_2_percent"]) if "time_to_2_percent" in c else ""
            out.append(f"| {run} | {case} | {_fmt(c['max_abs_error'])} | {dd} | {tt} |")
    out += [""] + _media("estimation", m)
    return out


def _section_s6(d: Path) -> list:
    """Scenario 6 (#20): a target in the PDW by an optimized plan; no thesis numbers exist for it."""
    m = _load(d, "s6")
    title = "## Scenario 6: a target in the path-dependent workspace (beyond the thesis)"
    if not m:
        return [title, "", f"_not run: s6/metrics.json missing; `ffsms-drake run s6 --out {d}/s6` runs it_", ""]
    tg = m["target"]
    out = [title, "",
           f"From Scenario 1's start to ({tg['x_m']:g} m, {tg['y_m']:g} m, {tg['theta_deg']:g} deg). The thesis "
           f"moves inside the PIW only; its straight quintic path here is refused before it runs: "
           f"_{m['straight_path_refused']}_. Instead a joint path is planned through the PDW under each cost "
           "(`ffsms_drake.planning.pdw_planner`) and tracked in joint space with Scenario 1's joint torques. "
           f"Plant: {m['plant']}. The thesis has no numbers for this.", "",
           "| cost | min abs det J* (m^2) | base excursion (deg) | final base attitude (deg) | planning (s) | "
           "run | max abs joint error (rad) | final pose error after tracking | max abs torque (N m) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for cost, b in m["costs"].items():
        p = b["plan"]
        for run, c in b["controllers"].items():
            out.append(f"| {cost} | {p['min_abs_det_J_star']:.3f} (margin {p['margin']:g}) | "
                       f"{p['base_excursion_deg']:.2f} | {p['final_theta0_deg']:.2f} | {p['solve_time_s']:.1f} | "
                       f"{run} | {_fmt(c['max_abs_error'])} | {_fmt(c['final_pose_error'])} | "
                       f"{_fmt(c['max_abs_torque'])} |")
    out += [""] + _media("s6", m)
    return out


_COMPARISON_TITLES = {"s1": "Scenario 1 (constant disturbances)", "s2": "Scenario 2, worst case (Table 5-3 model)",
                      "s3": "Scenario 3 (captured object)", "s4@1e-10": "Scenario 4, noise variance 1e-10",
                      "s4@1e-08": "Scenario 4, noise variance 1e-8",
                      "planar4_cartesian": "Planar 4-joint robot (S1-like constant disturbances, x_E, y_E m, theta_E rad)",
                      "spatial7_constrained": "Spatial 7-joint robot (S1-like constant disturbances, x, y, z m, "
                                              "attitude rad)"}


def _ms(x) -> str:
    return "n/a" if x is None else f"{1e3 * x:.3g}"


def _violations(v) -> str:
    if not v:
        return "(none set)"
    parts = [f"{k} {v[k]}" for k in ("error", "u_mpc", "torque") if k in v]
    return ", ".join(parts) + f" of {v['checked']}" if "checked" in v else ", ".join(parts)


def _fallbacks(c) -> str:
    """A run's solver trouble: the NMPC's failed solves and PD fallbacks, or the QP MPCs' counts."""
    if c.get("nmpc"):
        n = c["nmpc"]
        return f"{n['failures']} failed of {n['solves']}, {n['fallbacks']} PD"
    q = c.get("qp")
    if q:
        return f"{q['nonconverged']} not converged of {q['solves']} QPs, {q['fallbacks']} fallbacks"
    return "n/a"


def _section_comparison(d: Path) -> list:
    """The controllers side by side (#21): PID, PD + Laguerre MPC, NMPC, tube MPC; no thesis numbers."""
    m = _load(d, "comparison")
    title = "## The controllers side by side: PID, PD + Laguerre MPC, nonlinear MPC, tube MPC (beyond the thesis)"
    if not m:
        return [title, "", f"_not run: comparison/metrics.json missing; `ffsms-drake run comparison --out "
                f"{d}/comparison` runs it_", ""]
    out = [title, "",
           "The thesis compares PID with PD + Laguerre MPC and names nonlinear and robust MPC as the next "
           "comparisons. `nmpc` is a multiple-shooting nonlinear MPC on the reduced dynamics (Eq. (2-56)) of the "
           "controller's model, commanding the torques itself (`ffsms_drake.mpc.nmpc`); `tube_mpc` is PD + a tube "
           "MPC on the per-axis error model whose error constraint holds for every disturbance of a set derived "
           "from the declared uncertainty (docs/tube-mpc.md). Errors: max and RMS over the run of |desired - "
           "actual| per axis (x_E, y_E m, theta_E rad; joints rad in Scenario 3). Violations: logged samples "
           "beyond a run's own limit (error, u_MPC or torque). Solver trouble: the NMPC's solves that failed (their "
           "step applies the last plan shifted) and the samples that fell back to the PD law; the QP MPCs' QPs "
           "that did not converge and their fallbacks (docs/nmpc.md, docs/tube-mpc.md). Step time: one control step's compute time "
           "(the NMPC's solves as they ran; the others replayed on the run's logged inputs), median / max, in "
           f"ms; load = median step time / sample period. RTF: simulated / wall time of the whole run. Plant: "
           f"{m['plant']}.", ""]
    for key, block in m["scenarios"].items():
        out += [f"### {_COMPARISON_TITLES.get(key, key)}", "",
                "| run | max abs error | RMS error | max abs torque (N m) | max torque rate (N m/s) | violations | "
                "solver trouble | step time median / max (ms) | load | RTF |", "|---|---|---|---|---|---|---|---|---|---|"]
        for run, c in block.items():
            st, load = c["step_time_s"], c.get("control_load")
            load_text = "n/a" if not load else f"{load['median']:.2g}"
            out.append(f"| {run} | {_fmt(c['max_abs_error'])} | {_fmt(c['rms_error'])} | {_fmt(c['max_abs_torque'])} | "
                       f"{_fmt(c['max_abs_torque_rate'])} | {_violations(c.get('violations'))} | {_fallbacks(c)} | "
                       f"{_ms(st['median'])} / {_ms(st['max'])} | {load_text} | {c['real_time_factor']:.3g} |")
        out.append("")
    mc = m.get("montecarlo")
    if mc:
        out += [f"### Scenario 2 Monte-Carlo: {mc['samples']} samples (Eq. (5-15) model, nominal {mc['plant']} plant)", "",
                "| run | worst max abs error | mean max abs error | samples violating the error limit | "
                "worst max abs torque (N m) | step time median / max (ms) |", "|---|---|---|---|---|---|"]
        for run, s_ in mc["summary"].items():
            v = s_.get("samples_with_error_violations")
            out.append(f"| {run} | {_fmt(s_['worst_max_abs_error'])} | {_fmt(s_['mean_max_abs_error'])} | "
                       f"{'(none set)' if v is None else v} | {_fmt(s_['worst_max_abs_torque'])} | "
                       f"{_ms(s_['median_step_time_s'])} / {_ms(s_['max_step_time_s'])} |")
        out.append("")
    out += _media("comparison", m)
    return out


def robot_runs(d: Path) -> list:
    """The shipped robot scenarios, then every other folder in ``d`` whose metrics.json is a run on a
    robot from a model file (a user's own scenario), by name."""
    from ffsms_drake.scenarios.robot import ROBOT_SCENARIOS

    own = []
    for f in [d / "metrics.json", *sorted(d.glob("*/metrics.json"))]:  # a run's own folder, or a folder of runs
        name = "." if f.parent == d else f.parent.name
        if name in ROBOT_SCENARIOS or name in SCENARIOS or not f.is_file():
            continue
        try:
            m = json.loads(f.read_text())
        except (OSError, ValueError):
            continue  # not a run's metrics: not ours to report
        if isinstance(m, dict) and isinstance(m.get("robot"), dict) and m["robot"].get("file"):
            own.append(name)
    return list(ROBOT_SCENARIOS) + own


def _section_robots(d: Path) -> list:
    """Robots from model files (#17): no thesis numbers exist for them; ours only."""
    out = ["## Robots from model files (beyond the thesis)", "",
           "The laws of Chapter 4 generalized to n joints (``ffsms_drake.control.free_floating_law``) on two "
           "robots this project ships as URDF files, simulated on Drake's MultibodyPlant built from the file. "
           "The thesis has no numbers for them. Joint-space scenarios: perfect model, no disturbance; Cartesian "
           "scenarios: constant joint torques d_i = 0.1 H*_ii(q0), the proportion of the thesis's Scenario 1. "
           "Errors: max over the run of |desired - actual| per axis (joints in rad; Cartesian m, then rad).", ""]
    for name in robot_runs(d):
        m = _load(d, name)
        if not m:
            out += [f"### {name}", "", f"_not run: {name}/metrics.json missing; `ffsms-drake run {name} --out "
                    f"{d}/{name}` runs it_", ""]
            continue
        r = m.get("robot", {})
        folder, name = name, (m.get("scenario", name) if name == "." else name)
        out += [f"### {name}", "", f"{m.get('description', '')}. Robot `{r.get('file')}` ({r.get('mode')}, "
                f"{len(r.get('joints', []))} joints), {m.get('space')} space.", "",
                "| run | max abs error per axis | reduction vs PID (%) | max abs torque (N m) | wall (s) |",
                "|---|---|---|---|---|"]
        red = m.get("reduction_vs_pid", {})
        ctrl = m.get("controllers", {})
        for run, c in ctrl.items():
            rr = (_fmt_reduction(red[run], c["max_abs_error"], ctrl["pid"]["max_abs_error"]) if run in red
                  else "(reference)" if run == "pid" else "")
            out.append(f"| {run} | {_fmt(c['max_abs_error'])} | {rr} | {_fmt(c['max_abs_torque'])} | "
                       f"{c.get('wall_time_s', float('nan')):.2f} |")
        out += [""] + _plan_lines(m) + _media(folder, m)
    return out


def _plan_lines(m: dict) -> list:
    """A robot scenario's optimized plan (Scenario 6 on that robot): the straight path's fate and the plan."""
    pc = m.get("path_check") or {}
    p = pc.get("plan")
    if not p:
        return []
    straight = (f"its straight quintic Cartesian path is refused before it runs: _{pc['straight_path_refused']}_"
                if pc.get("straight_path_refused") else "its straight quintic Cartesian path would pass the check")
    finals = "; ".join(f"{r} {_fmt(c['final_pose_error'])}" for r, c in m.get("controllers", {}).items()
                       if "final_pose_error" in c)
    return [f"An optimized plan (`ffsms_drake.planning.pdw_planner`, cost {p['cost']}) to the end pose, tracked "
            f"in joint space; {straight}. The plan keeps the singularity measure at {p['min_singularity_measure']:.4g} "
            f"or above (margin {p['margin']:.4g}, the controllers' threshold {p['threshold']:.4g}), turns the base "
            f"by at most {p['base_excursion_deg']:.2f} deg and meets the end pose to {_fmt(p['final_pose_error'])}; "
            f"planned by {p['solver']} in {p['solve_time_s']:.1f} s. End-effector pose at the end against the "
            f"target (m, m, rad): {finals}.", ""] + _cost_table(pc.get("costs", {}))


def _cost_table(costs: dict) -> list:
    """The plans of every cost (the base-sparing ones beside the tracked one)."""
    if not costs:
        return []
    out = ["| plan cost | min singularity measure | base turn (deg) | final base turn (deg) | planning (s) |",
           "|---|---|---|---|---|"]
    for cost, p in costs.items():
        out.append(f"| {cost} | {p['min_singularity_measure']:.4g} (margin {p['margin']:.4g}) | "
                   f"{p['base_excursion_deg']:.2f} | {p['final_theta0_deg']:.2f} | {p['solve_time_s']:.1f} |")
    return out + [""]
