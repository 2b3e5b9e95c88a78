"""Regenerate the flexible study's numbers in docs/flexibility.md from a run of ``run flexible``.

    ffsms-drake run flexible --out DIR                       # writes DIR/metrics.json
    cp DIR/metrics.json benchmarks/data/flexible_study.json
    python docs/make_flexibility_tables.py                   # rewrites the blocks between the markers
    python docs/make_flexibility_tables.py --check           # exit 1 if a block differs from the results

Every block sits between ``<!-- flexible:<name>:begin -->`` and ``<!-- flexible:<name>:end -->``.
Numbers are never typed into the docs (the team's rule).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "data" / "flexible_study.json"
DOC = ROOT / "docs" / "flexibility.md"
CASES = {"rigid": "rigid (thesis plant)", "rigid_rotors": "rotors welded", "links": "tubes (links 1, 2)"}
RUNS = {"pid": "PID", "pd_mpc": "PD + MPC", "pid_composite": "PID + fast term",
        "pd_mpc_composite": "PD + MPC + fast term", "pid_manifold": "PID + fast term about the slow manifold",
        "pd_mpc_manifold": "PD + MPC + fast term about the slow manifold", "flexible_mpc": "flexible MPC"}


def _g(x) -> str:
    return "-" if x is None else f"{x:.3g}"


def _list(xs) -> str:
    return "-" if xs is None else ", ".join(f"{x:.3g}" for x in xs)


def _case(case: str) -> str:
    if case in CASES:
        return CASES[case]
    return "k = " + f"{float(case.removeprefix('joints_k')):.0e}".replace("e+0", "e") + " N m/rad"


def results_table(m: dict) -> str:
    """The study's runs: errors, residual vibration and its decay, deflections, bending."""
    out = ["| case | controller | max abs error x, y (m), theta (rad) | residual vibration (m) / decay (1/s) | "
           "max deflection (rad) | RMS deflection rate after t_f (rad/s) | max bending (rad) | wall time (s) |",
           "|---|---|---|---|---|---|---|---|"]
    for case, block in m["cases"].items():
        for run, r in block.items():
            if run.startswith("_"):
                continue
            name = RUNS.get(run, run)
            if "failed" in r:
                why = r["failed"][:60].replace("|", "\\|")  # "|det J*|" in a table cell
                out.append(f"| {_case(case)} | {name} | unstable ({why}) | | | | | |")
                continue
            v = r["residual_vibration_m"]
            vib = "-" if v is None else f"{_g(v['amplitude'])} / {_g(v['decay_rate_per_s'])}" + (
                "" if v.get("less_reference") else " (absolute)")
            out.append(f"| {_case(case)} | {name} | {_list(r['max_abs_position_error'])} | {vib} | "
                       f"{_list(r.get('max_abs_deflection_rad'))} | {_list(r.get('rms_deflection_rate_after_t_f'))} | "
                       f"{_g(r.get('max_abs_bending_rad'))} | {r['wall_time_s']:.1f} |")
    return "\n".join(out)


def _pct(x) -> str:
    """A reduction in per cent, or "-" where there is none."""
    return "-" if x is None else f"{x:.0f} %"


def reduction_table(m: dict) -> str:
    """The flexible MPC's reductions against every other stable run of a case."""
    red = m.get("flexible_mpc_reduction_percent") or {}
    out = ["| case | against | residual vibration | max deflection | RMS deflection rate after t_f |",
           "|---|---|---|---|---|"]
    for key, r in red.items():
        run, case = key.split("@")

        out.append(f"| {_case(case)} | {RUNS.get(run, run)} | {_pct(r['residual_vibration_m'])} | "
                   f"{_pct(r['max_abs_deflection_rad'])} | {_pct(r['rms_deflection_rate_after_t_f'])} |")
    return "\n".join(out) + "\n\nA reduction is 100 (1 - MPC / other); a negative one: the MPC's is larger."


def sweep_table(m: dict) -> str:
    """The stiffness sweep: per run and stiffness, the largest position error and residual vibration."""
    s = m.get("stiffness_sweep")
    if not s:
        return "_no sweep in this run_"
    head = "| run | " + " | ".join(f"{k:.0e}".replace("e+0", "e") for k in s["stiffness"]) + " | good enough from |"
    out = [head, "|---" * (len(s["stiffness"]) + 2) + "|"]
    for run, b in s["runs"].items():
        cells = []
        for x in b["metrics"]:
            if "failed" in x:
                cells.append("unstable")
            else:
                v = x["residual_vibration_m"]
                cells.append(f"{max(x['max_abs_position_error'][:2]):.2g} / {_g(v and v['amplitude'])}")
        g = b["good_enough_from_stiffness"]
        out.append(f"| {RUNS.get(run, run)} | " + " | ".join(cells) + f" | {'none' if g is None else f'{g:g}'} |")
    return "\n".join(out) + ("\n\nEach cell: max |e_x|, |e_y| (m) / residual vibration (m), N m/rad across.")


def manifold_table(m: dict) -> str:
    """The fast term about the slow manifold against the rigid law and the plain fast term."""
    red = m.get("manifold_vibration_reduction_percent") or {}
    out = ["| case | run | against | residual vibration | RMS deflection rate after t_f |", "|---|---|---|---|---|"]
    for key, r in red.items():
        run, rest = key.split("@")
        case, other = rest.split("_vs_")

        out.append(f"| {_case(case)} | {RUNS.get(run, run)} | {RUNS.get(other, other)} | {_pct(r['residual_vibration_m'])} | "
                   f"{_pct(r['rms_deflection_rate_after_t_f'])} |")
    return "\n".join(out) + "\n\nA reduction is 100 (1 - manifold / other); a negative one: the manifold run's is larger."


def final_table(m: dict) -> str:
    """The sweep's residual vibration in the last second of the run (amplitude and decay rate), each
    compliance-aware run against the rigid law (PID) where the rigid law is stable."""
    s = m.get("stiffness_sweep")
    if not s or "pid" not in s["runs"]:
        return "_no sweep in this run_"
    others = [r for r in s["runs"] if r != "pid"]
    out = ["| k (N m/rad) | PID: last-second amplitude (m) / decay (1/s) | "
           + " | ".join(f"{RUNS.get(r, r)}: amplitude / decay / PID's amplitude over it" for r in others) + " |",
           "|---" * (len(others) + 2) + "|"]
    for i, k in enumerate(s["stiffness"]):
        ref = s["runs"]["pid"]["metrics"][i]
        if "failed" in ref or not ref.get("residual_vibration_m"):
            continue
        a0 = ref["residual_vibration_m"]
        cells = []
        for r in others:
            x = s["runs"][r]["metrics"][i]
            if "failed" in x or not x.get("residual_vibration_m"):
                cells.append("unstable")
                continue
            v = x["residual_vibration_m"]
            cells.append(f"{_g(v['final_amplitude'])} / {v['decay_rate_per_s']:.2f} / "
                         f"{a0['final_amplitude'] / v['final_amplitude']:.3g}x")
        out.append(f"| {k:.0e} | {_g(a0['final_amplitude'])} / {a0['decay_rate_per_s']:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(out) + ("\n\nThe last second of the 9 s runs (t_f + 2 s to t_f + 3 s), the static deflection taken "
                             "out as in the first; PID's amplitude over the run's: above 1x the compliance-aware "
                             "run vibrates less. Amplitudes near 1e-13 m are at the integrator's accuracy (its error control "
                             "is relative, about 1e-10 of the arm's metres), so only ratios above that floor mean anything.")


def blocks(m: dict) -> dict:
    """{block name: Markdown} of the study's metrics."""
    return {"results": results_table(m), "manifold": manifold_table(m), "mpc": reduction_table(m),
            "sweep": sweep_table(m), "final": final_table(m)}


def main(argv=None) -> int:
    """Rewrite (or ``--check``) docs/flexibility.md's blocks from ``--results``."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    if not args.results.is_file():
        raise SystemExit(f"make_flexibility_tables: {args.results} is missing (run flexible, copy its metrics.json)")
    from ffsms_drake.common.markdown_blocks import update_files

    return update_files(ROOT, {DOC.relative_to(ROOT): None}, "flexible", blocks(json.loads(args.results.read_text())),
                        args.check, "make_flexibility_tables")


if __name__ == "__main__":
    sys.exit(main())
