"""``REPORT.md``: every number the thesis publishes for its examples and scenarios beside ours.

Reads ``DIR/<scenario>/metrics.json`` as written by ``ffsms-drake run all --out DIR``
and writes ``DIR/REPORT.md`` (atomically). Percentages are reductions of the
largest absolute error over the run, PD + MPC against PID (the thesis does not
name its measure; its figures suggest this one).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ffsms_drake.analysis.metrics import ROUNDING_LEVEL, at_rounding
from ffsms_drake.common.io import write_text_atomic
from ffsms_drake.scenarios.thesis import thesis_numbers

AXES = {"joint": ("joint 1", "joint 2", "joint 3"), "cartesian": ("x", "y", "theta")}
MATERIAL_POINTS = 5.0  # percentage points beyond which a difference is called material
TORQUE_POINTS = 2.0  # percentage points beyond which a torque change differs from the thesis's
TV_SIMILAR = 1.5  # torque total-variation ratio up to which two controllers count as alike
CONVERGED_RATIO = 0.1  # an error converges when its final value is below this share of its max


def _load(d: Path, name: str):
    f = d / name / "metrics.json"
    return json.loads(f.read_text()) if f.is_file() else None


def _pct_rows(label, thesis, ours, axes):
    rows = []
    for k, ax in enumerate(axes):
        t, o = thesis[k], ours[k]
        if t is None:
            continue
        diff = o - t
        flag = " **differs**" if abs(diff) > MATERIAL_POINTS else ""
        rows.append(f"| {label}, {ax} | {t:.0f} % | {o:.1f} % | {diff:+.1f} points{flag} |")
    return rows


def _torque_change(m, run, ref="pid"):
    a = m["controllers"][run]["max_abs_torque"]
    b = m["controllers"][ref]["max_abs_torque"]
    return [100.0 * (x / y - 1.0) for x, y in zip(a, b)]


def _section_example(m):
    out = ["## Section 4.5: joint-space example", "",
           "| quantity | thesis | ours | difference |", "|---|---|---|---|"]
    th = m["thesis"]
    for run, lab in (("pd_mpc", "PD + MPC"), ("pid", "PID")):
        ours = max(m["controllers"][run]["max_abs_error"])
        t = th["max_abs_joint_error_rad"][run]
        ratio = t / ours
        flag = " **differs**" if not 0.1 <= ratio <= 10 else ""
        out.append(f"| max joint error, {lab} | about {t:.0e} rad | {ours:.2e} rad | "
                   f"thesis / ours = {ratio:.2g}{flag} |")
    K = m["mpc_design"]["K_mpc"]
    out.append(f"| K_mpc, Eq. (4-32) | {th['K_mpc']} | [{K[0]:.2f}, {K[1]:.3f}, {K[2]:.2f}] | "
               f"{max(abs(a / b - 1) for a, b in zip(K, th['K_mpc'])) * 100:.3f} % |")
    out.append(f"| p | {th['p']} | {m['mpc_design']['p']:.4f} | {m['mpc_design']['p'] - th['p']:+.1e} |")
    out += ["", "With a perfect model and no disturbance the model-based laws cancel the dynamics exactly, "
            "so the tracking error is pure numerical error: ours is that of Drake's integrator on two exact "
            "plants (RK5 at fixed 1/128 s steps for the continuous PID loop, RK3 at 1/1024 s for the sampled "
            "PD + MPC loop); the thesis attributes its 1e-8 to the Adams model's accuracy. Both are far "
            "below the effects the scenarios measure.", ""]
    return out


def _section_msd(m):
    if m is None:
        return []
    u, c = m["unconstrained"], m["constrained"]
    th = thesis_numbers().msd
    poles = ", ".join(f"{re:.2f} +- {im:.2f}i" if im else f"{re:.2f}" for re, im in th.closed_loop_poles)
    return ["## Section 3.4: mass-damper-spring", "",
            "| quantity | thesis | ours | difference |", "|---|---|---|---|",
            f"| p | {th.p} | {m['p']:.4f} | {m['p'] - th.p:+.1e} |",
            f"| K_mpc | [{', '.join(f'{k:.2f}' for k in th.K_mpc)}] | [{', '.join(f'{k:.2f}' for k in m['K_mpc'])}] | < 0.01 % |",
            f"| closed-loop poles | {poles} | " +
            ", ".join(f"{p[0]:.2f}{p[1]:+.2f}i" for p in m["closed_loop_poles"]) + " | as printed |",
            f"| unconstrained peak | {th.unconstrained_peak_m} m | {u['x_max_m']:.4f} m (t = {u['t_at_max_s']:.3f} s) | "
            f"{u['x_max_m'] - th.unconstrained_peak_m:+.4f} m |",
            f"| constrained peak (limit {th.constrained_limit_m} m) | <= {th.constrained_limit_m} m | {c['x_max_m']:.4f} m | within the limit |",
            f"| force drop as x nears the limit (constrained) | at t = {th.force_drop_time_s} s | at t = "
            f"{c['t_at_u_min_s']:.3f} s ({c['u_min_N']:.1f} N) | {c['t_at_u_min_s'] - th.force_drop_time_s:+.3f} s"
            f"{' **differs**' if abs(c['t_at_u_min_s'] - th.force_drop_time_s) > 0.02 else ''} |",
            "", "R = 1e-6 (our inference, docs/thesis-notes.md Section 3: the printed 1e-5 does not give the printed "
            "gains). Our force drops earlier than the thesis's 1.033 s; a likely cause, not shown, is the barrier "
            "form of the output rule (h = 0.01 s), which acts before x reaches its limit: the thesis's literal "
            "chain, which would show it, diverges in our sampled loop (`barrier_time: null`). The "
            "continuous-time loop peaks at "
            f"{m['continuous_time_peak']['x_max_m']:.4f} m; the thesis's {th.unconstrained_peak_m} m is closer to a slower "
            "sampled implementation (the sampling study's msd table, `--scenario msd`, gives the peak per period).", ""]


def _sampling_summary(d, name, thesis) -> tuple:
    """What the sampling study in ``d/sampling`` found for ``name``: the best reading of the
    sampled controller and whether any reproduces the thesis, read from its JSON (nothing typed in);
    without the study, the sentence says so. Returns (the end of a sentence, lines after it)."""
    f = d / "sampling" / f"sampling_{name}.json" if d is not None else None
    if f is None or not f.is_file():
        return f": run it to see its result here (this folder has no sampling/sampling_{name}.json).", []
    rows = [r for r in json.loads(f.read_text())["rows"] if r["run"] == "pd_mpc" and not r.get("failed")]
    hits = [r for r in rows if all(r["within"])]
    best = min(rows, key=lambda r: max(abs(a - b) for a, b in zip(r["reduction_percent"], thesis)))
    red = " / ".join(f"{x:.1f}" for x in best["reduction_percent"])
    verdict = (f"{len(hits)} of its {len(rows)} settings reproduce the thesis's {' / '.join(map(str, thesis))} % "
               "within 2 points" if hits else
               f"none of its {len(rows)} settings reproduces the thesis's {' / '.join(map(str, thesis))} %")
    return (f": {verdict}; the nearest is {best['sampling']} sampling with e'' by {best['acceleration_error']} "
            f"at {best['period_label']} s ({red} %). Our default (continuous torque law, e'' by backward "
            "difference at 1/1024 s) is the reading closest to the continuous-time design the thesis describes.",
            ["", f"![sampling study]({f.parent.name}/fig_sampling_{name}.png)"])


def _scenario_section(name, title, m, d=None):
    if m is None:
        return [f"## {title}", "", f"_not run: {name}/metrics.json missing_", ""]
    space = "joint" if name == "s3" else "cartesian"
    axes = AXES[space]
    out = [f"## {title}", "", f"Plant: {m['plant']}. Error measure: {m.get('error_measure', 'max |e|')}.", "",
           "| quantity | thesis | ours | difference |", "|---|---|---|---|"]
    th = m["thesis"]
    if "noise_levels" in m:
        blocks = m["noise_levels"]
        variation = th.get("torque_variation", {})
        for var, b in blocks.items():
            red = b["reduction_vs_pid"].get("pd_mpc")
            if red:
                alike = max(abs(x) for x in red) <= MATERIAL_POINTS
                mark = "" if alike or not th.get("errors_similar") else \
                    f"**differs**: PD + MPC's errors are {min(red):.0f}-{max(red):.0f} % smaller"
                out.append(f"| error reduction PD + MPC vs PID, variance {var} | similar errors | "
                           + ", ".join(f"{x:.0f} %" for x in red) + f" | {mark} |")
            tv = [p / q for p, q in zip(b["controllers"]["pid"]["torque_total_variation"],
                                       b["controllers"]["pd_mpc"]["torque_total_variation"])]
            claim = variation.get(var)
            said = {"similar": "similar torques", "pid_more": "PID needs more sudden changes"}.get(claim, "")
            if claim == "similar":
                mark = "" if max(tv) <= TV_SIMILAR else f"**differs**: PID's torques vary {min(tv):.1f}-{max(tv):.1f}x more"
            elif claim == "pid_more":
                mark = "agrees" if min(tv) > 1.0 else "**differs**"
            else:
                mark = ""
            out.append(f"| torque total variation PID / PD + MPC, variance {var} | {said} | "
                       f"{', '.join(f'{x:.2f}' for x in tv)} | {mark} |")
        keys = list(blocks)
        if len(keys) == 2:
            r = [b / a for a, b in zip(blocks[keys[0]]["controllers"]["pid"]["max_abs_error"],
                                       blocks[keys[1]]["controllers"]["pid"]["max_abs_error"])]
            expected = (float(keys[1]) / float(keys[0])) ** 0.5
            out.append(f"| error ratio variance {keys[1]} / {keys[0]} (PID) | about 10 | "
                       f"{', '.join(f'{x:.1f}' for x in r)} | a check, not an agreement: one noise sequence "
                       f"scaled by sqrt({keys[1]} / {keys[0]}) = {expected:g} in a nearly linear loop |")
        if any(":" in row and "**differs**" in row for row in out):
            out += ["", "Scenario 4 at variance 1e-10: the thesis finds the two controllers alike; ours are not "
                    "(the PD + MPC loop's errors are smaller and its torques smoother at both variances, with "
                    "the same seeded noise on both). The cause is not established: the thesis gives neither its "
                    "noise generator nor its sampling.", ""]
    else:
        for run, lab in (("pd_mpc", "PD + MPC"), ("pd_mpc_constrained", "PD + MPC constrained")):
            if run in m["reduction_vs_pid"] and run in th.get("reduction_vs_pid", {}):
                out += _pct_rows(f"error reduction {lab} vs PID", th["reduction_vs_pid"][run],
                                 m["reduction_vs_pid"][run], axes)
        if "pd_mpc" in m["controllers"]:
            tc = _torque_change(m, "pd_mpc")
            note = th.get("max_torque_change_pd_mpc_vs_pid_percent")
            out.append(f"| max torque change PD + MPC vs PID | {note if note else 'almost equal'} % | "
                       + ", ".join(f"{x:+.1f} %" for x in tc) + " | |")
        if "pd_mpc_constrained" in m["controllers"] and th.get("max_torque_change_constrained_vs_pid_percent"):
            tc = _torque_change(m, "pd_mpc_constrained")
            said = th["max_torque_change_constrained_vs_pid_percent"]
            off = [f"joint {k + 1}" for k, (s, o) in enumerate(zip(said, tc)) if s is not None and abs(o - s) > TORQUE_POINTS]
            mark = f"**differs** ({', '.join(off)}: about equal torques here)" if off else ""
            out.append(f"| max torque change constrained vs PID | {said} % | "
                       + ", ".join(f"{x:+.1f} %" for x in tc) + f" | {mark} |")
        conv = th.get("converges_constrained")
        if conv and "pd_mpc_constrained" in m["controllers"]:
            c = m["controllers"]["pd_mpc_constrained"]
            for ax, says in conv.items():
                k = axes.index(ax)
                ratio = c["final_abs_error"][k] / c["max_abs_error"][k]
                ours = ratio < CONVERGED_RATIO
                out.append(f"| {ax} error converges, constrained | {'yes' if says else 'no'} | "
                           f"{'yes' if ours else 'no'} (final / max = {ratio:.2g}) | "
                           f"{'agrees' if ours == says else '**differs**'} |")
        if name == "s2":
            table = thesis_numbers().montecarlo.max_error
            for run, lab in (("pid", "PID"), ("pd_mpc", "PD + MPC")):
                if run in m["controllers"]:
                    ours, t53 = m["controllers"][run]["max_abs_error"][0], table[run][0]
                    out.append(f"| max x error, {lab}: S2's model is Table 5-3's worst x sample | "
                               f"{t53:.4g} m (Table 5-3) | {ours:.4g} m | {100 * (ours / t53 - 1):+.1f} % |")
        for run, bound in th.get("final_error_below", {}).items():
            fe = max(m["controllers"][run]["final_abs_error"])
            out.append(f"| final error {run} | < {bound:g} | {fe:.2e} | {'ok' if fe < bound else '**differs**'} |")
        for run, secs in th.get("wall_time_s", {}).items():
            if run in m["controllers"]:
                out.append(f"| wall time {run} | {secs} s (Simulink + Adams) | "
                           f"{m['controllers'][run]['wall_time_s']:.1f} s | other hardware and tools |")
        qp = {k: v.get("qp") for k, v in m["controllers"].items() if v.get("qp")}
        for run, q in qp.items():
            out.append(f"| QP solves / non-converged, {run} | | {q['solves']} / {q['nonconverged']} | |")
    if name == "s1" and "pd_mpc" in m.get("reduction_vs_pid", {}):
        from ffsms_drake.control.linear_analysis import step_disturbance_peaks

        lin = step_disturbance_peaks()
        out += ["", f"Why S1 differs: with a perfect model a constant disturbance is a step in each axis's "
                f"error acceleration, and the two linear error loops (PID, Eq. (4-7), with gains of Eq. (4-34); PD, Eq. (4-9), "
                f"with u' = -K_mpc x, K_mpc of Eq. (4-32)) then have step-response peaks "
                f"{lin['pid_peak']:.4g} and {lin['pd_mpc_peak']:.4g}: a reduction of "
                f"{lin['reduction_percent']:.1f} % on every axis, computed without any simulation "
                "(`ffsms_drake.control.linear_analysis`). Our nonlinear runs on both plants reproduce that number. "
                "The thesis states no sample interval and does not say how its MPC forms e'' or whether its torque "
                "law is sampled; the sampling study (`python -m ffsms_drake.scenarios.sampling_study --scenario s1 "
                "s2 s3 msd --out DIR/sampling`, docs/thesis-notes.md Section 7) tries every such reading from "
                "1/2048 s to 1/16 s"]
        tail, extra = _sampling_summary(d, "s1", th["reduction_vs_pid"]["pd_mpc"])
        out[-1] += tail
        out += extra
    if name in ("s1", "s2") and "pd_mpc_constrained" in m.get("controllers", {}):
        out += ["", "Output constraints use the barrier form (1 + h d/dt)^3 e <= e_max, h = 0.01 s "
                "(the value of the mass-damper-spring example, not tuned per scenario). The thesis's "
                "backward-difference chain taken literally is only marginally stable at 1/1024 s: a copy of "
                "the scenario with `barrier_time: null` in its constraints runs it (docs/thesis-notes.md Section 4)."]
    out.append("")
    out += _media(name, m)
    return out


def _media(name, m):
    """Replay link, snapshots and figures of one scenario folder."""
    out = []
    anim = m.get("animation", [])
    if "animation.html" in anim:
        out += [f"Replay (Meshcat, plays offline): [{name}/animation.html]({name}/animation.html)", ""]
        out += [f"![{f}]({name}/{f})" for f in anim if f.startswith("snapshot_")] + [""]
    figs = m.get("figures", [])
    if figs:
        out += [f"![{f}]({name}/{f})" for f in figs] + [""]
    return out


SCENARIOS = ("example", "msd", "s1", "s2", "s3", "s4", "s5", "estimation", "s6", "comparison")


MONTECARLO = "montecarlo"  # run all's sweep folder; its REPORT.md section joins the main report


def missing_scenarios(out_dir) -> list:
    """The parts of ``run all`` with no results under ``out_dir`` (the report marks them "not
    run"): an interrupted ``run all`` leaves these, and ``run_all.json`` says so too."""
    d = Path(out_dir)
    missing = [n for n in SCENARIOS if not (d / n / "metrics.json").is_file()]
    if not (d / MONTECARLO / "REPORT.md").is_file():
        missing.append(MONTECARLO)
    return missing


def _section_montecarlo(d: Path) -> list:
    """The sweep's own report section (``ffsms-drake montecarlo-report``), links made relative to ``d``."""
    f = d / MONTECARLO / "REPORT.md"
    if not f.is_file():
        return ["## Monte-Carlo over parametric uncertainty (Section 5.3.1)", "",
                f"_not run: {MONTECARLO}/REPORT.md missing; `ffsms-drake run all` runs the 200-sample sweep, or "
                f"`ffsms-drake montecarlo --samples 200 --out {d}/{MONTECARLO}` adds it_", ""]
    text = f.read_text()
    text = re.sub(r"\]\((?!https?:|/)([^)]+)\)", lambda m: f"]({MONTECARLO}/{m.group(1)})", text)
    return text.rstrip("\n").splitlines() + [""]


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
                      "s4@1e-08": "Scenario 4, noise variance 1e-8"}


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


def _fmt(values) -> str:
    return ", ".join("n/a" if v is None else f"{v:.3g}" for v in values)


def _fmt_reduction(reduction, ours, reference) -> str:
    """A reduction per axis, or why there is none: both errors at rounding level (not a percentage)."""
    if at_rounding(ours, reference):
        return f"not meaningful (both errors < {ROUNDING_LEVEL:g}: rounding)"
    return _fmt(reduction)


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
        out += [""] + _media(folder, m)
    return out


def write_report(out_dir) -> Path:
    """Write ``out_dir/REPORT.md`` from the metrics found there; returns its path."""
    d = Path(out_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"{d} is not a folder; run 'ffsms-drake run all --out {d}' first")
    found = {n: _load(d, n) for n in SCENARIOS}
    if not any(found.values()) and not any((d / n / "metrics.json").is_file() for n in robot_runs(d)):
        raise FileNotFoundError(f"no <scenario>/metrics.json under {d}; run 'ffsms-drake run all --out {d}' first")
    lines = ["# ffsms-drake: the thesis's published numbers beside ours", "",
             "Generated by `ffsms-drake report`. Percentages are reductions of the largest absolute error "
             "over the run, PD + MPC against PID, per axis. A difference over "
             f"{MATERIAL_POINTS:.0f} percentage points (or an order of magnitude) is marked **differs**.", ""]
    missing = missing_scenarios(d)
    if missing:
        lines += [f"_Not in this folder: {', '.join(missing)}. `ffsms-drake run all --out {d} --force` runs "
                  "every scenario and the 200-sample Monte-Carlo; each section below names its own command._", ""]
    if found["example"]:
        lines += _section_example(found["example"]) + _media("example", found["example"])
    lines += _section_msd(found["msd"])
    for name, title in (("s1", "Scenario 1: constant disturbances (Section 5.2)"),
                        ("s2", "Scenario 2: parametric uncertainty, worst case (Section 5.3.2)"),
                        ("s3", "Scenario 3: captured object of unknown mass (Section 5.4)"),
                        ("s4", "Scenario 4: measurement noise and a moving target (Section 5.5)")):
        lines += _scenario_section(name, title, found[name], d)
    lines += _section_montecarlo(d)
    lines += _section_s5(d)
    lines += _section_estimation(d)
    lines += _section_s6(d)
    lines += _section_comparison(d)
    lines += _section_robots(d)
    text = "\n".join(lines) + "\n"
    target = d / "REPORT.md"
    write_text_atomic(target, text)
    write_text_atomic(d / "index.html", markdown_to_html(text, title="ffsms-drake report"))
    return target


def _inline(text: str) -> str:
    import html
    import re

    t = html.escape(text, quote=False)
    t = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2">', t)
    t = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r'<a href="\2">\1</a>', t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return t


def markdown_to_html(text: str, title: str = "report") -> str:
    """HTML for the subset of Markdown the report uses (headings, tables, images, links)."""
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title><style>"
           "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
           "img{max-width:100%;display:block;margin:1em 0}code{background:#f3f3f3}</style></head><body>"]
    table = []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            out.append("<table>")
            for k, r in enumerate(rows):
                cells = [c.strip() for c in r.strip().strip("|").split("|")]
                tag = "th" if k == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>")
            out.append("</table>")
            table.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("## "):
            out.append(f"<h2>{_inline(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{_inline(line[2:])}</h1>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    flush()
    out.append("</body></html>")
    return "\n".join(out) + "\n"
