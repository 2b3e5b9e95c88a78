"""The flexible study's driver on a small study: one stiffness, PID and its composite law."""

import json

from ffsms_drake.scenarios import flexible
from ffsms_drake.scenarios.report_flexible import section_flexible

SMALL = """name: flexible
scenario: s1
t_f: 1.0
t_final: 2.1
controllers: [pid]
composite_gain: 30.0
joints: {stiffness_levels: [1.0e6], damping_ratio: 0.02}
sweep: {stiffness: [1.0e6], controllers: [pid_composite]}
flexible_mpc: {dt: 0.0078125, horizon: 16}
manifold_runs: true
"""


def test_small_study_writes_its_measures(tmp_path):
    study = tmp_path / "small.yaml"
    study.write_text(SMALL)
    m = flexible.run(tmp_path / "flexible", study_file=study)
    assert set(m["cases"]) == {"rigid", "rigid_rotors", "joints_k1e+06"}
    flex = m["cases"]["joints_k1e+06"]
    assert set(flex) == {"pid", "pid_composite", "pid_manifold", "flexible_mpc"}
    assert "flexible_mpc" in m["cases"]["rigid_rotors"] and "flexible_mpc" not in m["cases"]["rigid"]
    for run in flex.values():
        assert len(run["max_abs_deflection_rad"]) == 3 and max(run["max_abs_deflection_rad"]) > 0
        assert run["residual_vibration_m"]["final_amplitude"] is None  # 1.1 s after t_f: one window
        assert run["residual_vibration_m"]["less_reference"]  # the rigid limit's motion taken out
    assert "pid@joints_k1e+06" in m["composite_vibration_reduction_percent"]
    assert set(m["manifold_vibration_reduction_percent"]) == {"pid_manifold@joints_k1e+06_vs_pid",
                                                              "pid_manifold@joints_k1e+06_vs_pid_composite"}
    assert {"pid@joints_k1e+06", "pid_manifold@joints_k1e+06", "pid@rigid_rotors"} <= set(
        m["flexible_mpc_reduction_percent"])
    swept = m["stiffness_sweep"]["runs"]["pid_composite"]
    assert len(swept["metrics"]) == 1 and "max_abs_position_error" in swept["metrics"][0]
    assert swept["good_enough_from_stiffness"] == (1e6 if swept["good_enough"] == [True] else None)
    assert json.loads((tmp_path / "flexible" / "metrics.json").read_text())["figures"] == m["figures"]
    section = "\n".join(section_flexible(tmp_path))  # the REPORT.md section reads that folder
    assert "| joints_k1e+06 | pid_composite |" in section and "fig_flexible_stiffness_sweep.png" in section
    assert "| joints_k1e+06 | flexible_mpc |" in section and "pid_manifold@joints_k1e+06_vs_pid:" in section
