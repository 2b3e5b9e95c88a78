"""The ``REPORT.md`` section of the flexible study (issue #33, ``scenarios/flexible.py``): our numbers only."""

from __future__ import annotations

from pathlib import Path

from ffsms_drake.scenarios.report_common import _fmt, _load, _media


def _row(case: str, run: str, m: dict) -> str:
    if "failed" in m:
        return f"| {case} | {run} | unstable: {m['failed'][:90]} | | | | | |"
    v = m["residual_vibration_m"] or {"amplitude": float("nan"), "decay_rate_per_s": None}
    decay = "n/a" if v["decay_rate_per_s"] is None else f"{v['decay_rate_per_s']:.2f}"
    deflection, rate = m.get("max_abs_deflection_rad"), m.get("rms_deflection_rate_after_t_f")
    return (f"| {case} | {run} | {_fmt(m['max_abs_position_error'])} | {v['amplitude']:.3g} / {decay} | "
            f"{m['base_attitude_change_deg']:.2f} | {_fmt(m['max_abs_torque'])} | "
            f"{'-' if deflection is None else _fmt(deflection)} | {'-' if rate is None else _fmt(rate)} |")


def section_flexible(d: Path) -> list:
    """Flexible joints and links (#33): S1 on compliant plants, rigid laws against composite ones."""
    m = _load(d, "flexible")
    title = "## Flexible joints and flexible links (issue #33, beyond the thesis)"
    if not m:
        return [title, "", f"_not run: flexible/metrics.json missing; `ffsms-drake run flexible --out {d}/flexible` "
                "runs it_", ""]
    out = [title, "",
           f"Scenario 1's path and disturbance to t_final = {m['t_final']:g} s (the motion ends at t_f = {m['t_f']:g} s), "
           "the rigid controllers unchanged on flexible plants (they read the link-side angles), and the composite "
           "law: the same rigid law plus -k_v (theta' - q') on the joints' deflection rate (docs/flexibility.md). "
           "Residual vibration: the end-effector's (x_E, y_E) motion in the first second after t_f less the "
           "same controller's on the rigid limit (the rotors welded; the loop's own settling), a straight line "
           "fitted out; its decay rate over the following seconds (analysis/vibration.py).", "",
           "| case | controller | max abs error x, y (m), theta (rad) | residual vibration (m) / decay (1/s) | "
           "base turns (deg) | max abs torque (N m) | max deflection (rad) | RMS deflection rate after t_f (rad/s) |",
           "|---|---|---|---|---|---|---|---|"]
    for case, block in m["cases"].items():
        for run, r in block.items():
            if not run.startswith("_"):
                out.append(_row(case, run, r))

    def pct(v):
        return "n/a" if v is None else f"{v:.1f} %"

    red = m.get("composite_vibration_reduction_percent") or {}
    if red:
        out += ["", "The composite law against its rigid law where both are stable (reductions): "
                + "; ".join(f"{k}: residual vibration {pct(v['residual_vibration'])}, RMS deflection rate "
                            f"{pct(v['rms_deflection_rate_after_t_f'])}" for k, v in red.items()) + "."]
    spong = m.get("manifold_vibration_reduction_percent") or {}
    if spong:
        out += ["", "The fast term about the slow manifold (-k_v (theta' - q' - tau_rigid' / k), runs `_manifold`) "
                "against the rigid law and the plain fast term (reductions): "
                + "; ".join(f"{k}: residual vibration {pct(v['residual_vibration_m'])}, RMS deflection rate "
                            f"{pct(v['rms_deflection_rate_after_t_f'])}" for k, v in spong.items()) + "."]
    mpc = m.get("flexible_mpc_reduction_percent") or {}
    if mpc:
        out += ["", "The linear MPC on the flexible model (`flexible_mpc`) against every other stable run of its case "
                "(reductions): " + "; ".join(
                    f"{k}: residual vibration {pct(v['residual_vibration_m'])}, max deflection "
                    f"{pct(v['max_abs_deflection_rad'])}, RMS deflection rate {pct(v['rms_deflection_rate_after_t_f'])}"
                    for k, v in mpc.items()) + "."]
    sweep = m.get("stiffness_sweep")
    if sweep:
        out += ["", "Stiffness sweep: the smallest joint stiffness from which on each run stays within the "
                "study's factor of the rigid plant's error and vibration: "
                + "; ".join(f"{run}: {b['good_enough_from_stiffness']:g} N m/rad" if b["good_enough_from_stiffness"]
                            else f"{run}: none of the swept" for run, b in sweep["runs"].items()) + "."]
    out += [""] + _media("flexible", m)
    return out


__all__ = ["section_flexible"]
