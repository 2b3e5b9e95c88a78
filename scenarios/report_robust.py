"""The ``REPORT.md`` section of the robust comparison (issue #32, ``scenarios/robust_comparison.py``), and
the short tables the docs quote (``docs/make_robust_tables.py``): our numbers only, the thesis has none."""

from __future__ import annotations

import json
from pathlib import Path

FOLDER = "robust_comparison"  # its folder under a ``run all`` folder
COMMAND = "ffsms-drake robust-comparison --out {d}/robust_comparison --workers 2"
TITLE = ("## Robust control compared: PID, PD + MPC, tube MPC, NMPC, multi-stage NMPC, min-max MPC, H-infinity, "
         "adaptive (issue #32, beyond the thesis)")


def _e(values) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _ms(st) -> str:
    if not st or st.get("median") is None:
        return "n/a"
    return f"{1e3 * st['median']:.3g} / {1e3 * st['p95']:.3g}"


def _label(m, run) -> str:
    return m.get("labels", {}).get(run, run)


def compute_cell(m, run) -> str:
    """A controller's compute time per step, median / p95 in ms, and where it comes from: the NMPCs'
    recorded solve times over S2's sweep, else one step replayed on S3's logged inputs."""
    s = m["s2"]["runs"].get(run, {})
    if s.get("solve_time_s"):
        return f"{_ms(s['solve_time_s'])} (solves, S2)"
    s3 = (m.get("s3") or {}).get("runs", {}).get(run)
    if s3 and s3.get("step_time_s"):
        return f"{_ms(s3['step_time_s'])} ({'solves' if s3['step_time_source'] == 'solve times' else 'replayed'}, S3)"
    return "n/a"


def _bound_cell(s) -> str:
    b = s["bound_exceeded"]
    return f"{b['any_axis']} ({', '.join(str(x) for x in b['per_axis'])})"


def check_lines(m) -> list:
    """The issue's checks, one line each: the worst-case ratios per axis and the verdict."""
    out = []
    for c in m.get("checks", []):
        fails = [ax for ax, ok in zip(("x", "y", "theta"), c["holds"]) if not ok]
        verdict = "holds on every axis" if not fails else f"**fails** on {', '.join(fails)}"
        per_sample = ""
        if "samples_at_or_below" in c:
            per_sample = (f" Per sample: at or below on {', '.join(map(str, c['samples_at_or_below']))} of "
                          f"{m['s2']['ok']} samples, the median ratio {', '.join(f'{r:.3g}' for r in c['median_ratio'])}.")
        out.append(f"- {_label(m, c['run'])} against {_label(m, c['reference'])}: worst-case ratio per axis "
                   f"(x, y, theta) {', '.join(f'{r:.3g}' for r in c['ratio'])}; {verdict}.{per_sample}")
    return out


def s2_table(m, short=False) -> list:
    """S2's Monte-Carlo per controller (``short``: the docs' columns)."""
    s2 = m["s2"]
    if short:
        lines = ["| controller | worst max abs error x, y (m), theta (rad) | median | samples over the bound | "
                 "compute per step, median / p95 (ms) |", "|---|---|---|---|---|"]
        for run, s in s2["runs"].items():
            lines.append(f"| {_label(m, run)} | {_e(s['max_abs_error']['worst'])} | {_e(s['max_abs_error']['median'])} | "
                         f"{s['bound_exceeded']['any_axis']} of {s2['ok']} | {compute_cell(m, run)} |")
        return lines
    lines = ["| controller | worst max abs error x, y (m), theta (rad) (samples) | median max abs error | "
             "worst torque peak (N m) | median torque total variation (N m) | samples over the bound: any (x, y, theta) "
             "| solver trouble | compute per step, median / p95 (ms) |", "|---|---|---|---|---|---|---|---|"]
    for run, s in s2["runs"].items():
        trouble = "n/a"
        if s.get("nmpc"):
            trouble = f"{s['nmpc']['failures']} failed of {s['nmpc']['solves']}, {s['nmpc']['fallbacks']} PD"
        elif s.get("qp") and s["qp"]["solves"]:  # the continuous Laguerre MPC solves no QP
            trouble = f"{s['qp']['nonconverged']} not converged of {s['qp']['solves']}, {s['qp']['fallbacks']} fallbacks"
        lines.append(f"| {_label(m, run)} | {_e(s['max_abs_error']['worst'])} ({', '.join(map(str, s['worst_sample']))}) | "
                     f"{_e(s['max_abs_error']['median'])} | {_e(s['max_abs_torque']['worst'])} | "
                     f"{_e(s['torque_total_variation']['median'])} | {_bound_cell(s)} | {trouble} | {compute_cell(m, run)} |")
    return lines


def s3_table(m) -> list:
    """S3, one run each."""
    lines = ["| controller | max abs error q1, q2, q3 (rad) | torque peak (N m) | torque total variation (N m) | "
             "compute per step, median / p95 (ms) |", "|---|---|---|---|---|"]
    for run, s in m["s3"]["runs"].items():
        src = "solves" if s["step_time_source"] == "solve times" else "replayed"
        lines.append(f"| {_label(m, run)} | {_e(s['max_abs_error'])} | {_e(s['max_abs_torque'])} | "
                     f"{_e(s['torque_total_variation'])} | {_ms(s['step_time_s'])} ({src}) |")
    return lines


def _bound_text(m) -> str:
    b = m["s2"]["bound"]
    return (f"the thesis's S2 output constraint of Eq. (5-16), |e| <= {b[0]:g} m, {b[1]:g} m, 5e-6 deg "
            f"({b[2]:.3g} rad), counted on each sample's max |e| over the whole run (the thesis asks it from 4.5 s on, "
            "so ours is the stricter count)")


def section_lines(m, folder=FOLDER + "/") -> list:
    """The section's lines from the comparison's metrics ``m``; figures under ``folder``."""
    s2 = m["s2"]
    out = [TITLE, "",
           f"S2's Monte-Carlo (Section 5.3.2): {s2['samples']} of {s2['total']} samples stored, {s2['ok']} ok, "
           f"{s2['failed']} failed; the controller's model drawn from the Eq. (5-15) ranges (seed {s2['seed']}: the "
           "samples of `run all`'s Monte-Carlo), the plant nominal, S1's path without its disturbance, the "
           f"{s2['plant']} plant, {s2['t_final'] or 6.0:g} s. Per controller the worst case over the samples of "
           "the max |e| over the run (the samples where it falls) and the median; torque peaks and total variation "
           f"(the sum of |tau(k+1) - tau(k)| over the logged samples); the bound: {_bound_text(m)}. Compute per step: "
           "the NMPCs' recorded solve times (per sample their median and p95, then the median over the samples), "
           "the others one controller step replayed on 200 logged instants of S3's run (`diagrams/step_timing.py`); "
           "a shared 2-core machine, so the p95s carry its load.", ""]
    if s2["total"] > s2["samples"]:
        out += [f"_Incomplete: {s2['samples']} of {s2['total']} samples; the command below resumes it._", ""]
    if not s2["runs"]:
        return out + ["_no successful sample yet_", ""]
    out += s2_table(m) + [""]
    tube = s2["runs"].get("tube_mpc_eq_5_15", {})
    if "own_bound_exceeded" in tube:
        out += [f"The tube MPC's own stated bound e_max (its design, per sample; median {_e(tube['own_bound']['median'])}): "
                f"exceeded on {tube['own_bound_exceeded']} of {s2['ok']} samples.", ""]
    out += ["The issue's checks (worst case per axis, at or below the reference):", ""] + check_lines(m) + [""]
    out += [f"![max errors per controller]({folder}fig_max_errors_box.png)", "",
            f"![worst cases]({folder}fig_worst_case.png)", ""]
    if m.get("s3"):
        out += [f"Scenario 3 (Section 5.4), one run each, {m['s3']['plant']} plant: the captured object's estimate "
                "10 % off; the tube MPC, the multi-stage NMPC and the min-max MPC assume +-10 % (scenarios/s3.yaml).",
                ""] + s3_table(m) + [""]
    return out


def section_robust(d: Path) -> list:
    """The section of ``run all``'s report: from ``d/robust_comparison/metrics.json`` when the comparison was
    run there (its own command: it is not part of ``run all``), else how to produce it."""
    f = Path(d) / FOLDER / "metrics.json"
    if not f.is_file():
        return [TITLE, "", f"_not run: {FOLDER}/metrics.json missing; `{COMMAND.format(d=d)}` runs it (S2's "
                "200-sample Monte-Carlo with nine controllers, about 40 core minutes, resumable; not part of "
                "`run all`) and `ffsms-drake report` then adds it here_", ""]
    return section_lines(json.loads(f.read_text()))


__all__ = ["check_lines", "compute_cell", "s2_table", "s3_table", "section_lines", "section_robust"]
