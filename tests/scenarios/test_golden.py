"""Golden values: the headline numbers of the README ("Headline results") and of REPORT.md, pinned
to what the code gives today, so that a change that moves a published figure fails here and the
README, REPORT and these values are updated together, on purpose.

Origin of every number: the code at the commit that added this file, run on this project's
2-core machine (the commands are in each comment). Tolerances are far above the run-to-run and
platform noise (the runs are deterministic, fixed-step) and below the README's last printed digit.

Cost: S2 and S3 in full on the analytic plant (about 3 s), an 8-sample Monte-Carlo sweep of 1 s
(about 3 s); S1 comes from the session fixture ``s1_full`` that test_chapter5.py uses too.
"""

import pytest

from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios import msd
from ffsms_drake.scenarios.example import closed_loop_poles
from ffsms_drake.scenarios.montecarlo_report import table_5_3
from ffsms_drake.scenarios.output import metrics_of, reductions_vs
from ffsms_drake.scenarios.scenario import load_scenario, run_scenario

# -- (a) reductions of the largest absolute error, PD + MPC vs PID, per axis, in % ----------------
#
# reduction_vs_pid of metrics.json (scenarios/chapter5.py: reductions_vs(metrics_of(results)), i.e.
# 100 (1 - max|e|_run / max|e|_PID), ffsms_drake.analysis.metrics.reduction_percent), full 6 s runs.
# Here on the analytic plant; `ffsms-drake run s1|s2|s3 --out DIR` on the MultibodyPlant plant (the
# README's table) gives the same to 5e-5 points: the largest difference is S2 y, 56.625542 against
# 56.625584 here. The README prints them rounded to 0.1 (x / y / theta; joints 1-3 for S3).
REDUCTIONS = {
    ("s1", "pd_mpc"): [34.673791, 34.787630, 34.789474],  # README: 34.7 / 34.8 / 34.8 %
    ("s1", "pd_mpc_constrained"): [94.772702, 90.111589, 89.648388],  # README: 94.8 / 90.1 / 89.6 %
    ("s2", "pd_mpc"): [50.365993, 56.625584, 51.784213],  # README: 50.4 / 56.6 / 51.8 %
    ("s2", "pd_mpc_constrained"): [67.002780, 56.625584, 63.254016],  # README: 67.0 / 56.6 / 63.3 %
    ("s3", "pd_mpc"): [51.817202, 51.916470, 49.752076],  # README: 51.8 / 51.9 / 49.8 %
}
REDUCTION_TOL = 0.05  # percentage points


@pytest.fixture(scope="module")
def reductions(s1_full):
    """{scenario: reduction_vs_pid} of the full runs on the analytic plant."""
    results = {"s1": s1_full}
    for name in ("s2", "s3"):
        results[name] = run_scenario(load_scenario(name), plant="analytic")
    return {name: reductions_vs(metrics_of(r)) for name, r in results.items()}


@pytest.mark.parametrize("scenario, run", sorted(REDUCTIONS))
def test_headline_reductions(reductions, scenario, run):
    got = reductions[scenario][run]
    assert got == pytest.approx(REDUCTIONS[scenario, run], abs=REDUCTION_TOL), (scenario, run, got)


def test_every_headline_run_is_pinned(reductions):
    """A run added to or dropped from S1-S3 has to be looked at here too."""
    assert {(s, r) for s, red in reductions.items() for r in red} == set(REDUCTIONS)


# -- (b) the MPC gains --------------------------------------------------------------------------
#
# FFSMS error model, Eq. (4-32): `ffsms-drake mpc-design` (omega_n 7.532, zeta 0.7, N 10, Tp 6,
# R 1e-6, p the dominant LQR pole), what example/metrics.json and REPORT.md print; README:
# K = [-153.99, -9.970, -1000.06], p = 5.5110. Mass-damper-spring, Section 3.4 (scenarios/msd.yaml,
# R = 1e-6): README [410.07, 86.00, 960.12], p = 2.3075.
FFSMS_K = [-153.989257044072, -9.970344857560846, -1000.0556607128213]
FFSMS_P = 5.511004786565224
MSD_K = [410.0740712279922, 86.00302939403693, 960.1186710952132]
MSD_P = 2.3075121735480524
GAIN_RTOL = 1e-6


def test_ffsms_mpc_gains_eq_4_32():
    design, _ = closed_loop_poles()
    assert design.K[0].tolist() == pytest.approx(FFSMS_K, rel=GAIN_RTOL)
    assert design.p[0] == pytest.approx(FFSMS_P, rel=GAIN_RTOL)


def test_mass_damper_spring_mpc_gains():
    design = msd.mpc_design(msd.load_config())
    assert design.K[0].tolist() == pytest.approx(MSD_K, rel=GAIN_RTOL)
    assert design.p[0] == pytest.approx(MSD_P, rel=GAIN_RTOL)


# -- (c) Monte-Carlo maxima of a fixed small sweep ----------------------------------------------
#
# `ffsms-drake montecarlo --samples 8 --seed 0 --t-final 1 --workers 1` (analytic plant, the S1
# path without its disturbance, plant parameters perturbed as in Section 5.3.1), then
# ``table_5_3`` of its rows (scenarios/montecarlo_report.py; ``montecarlo-report`` prints that table
# from larger sweeps): the largest max|e| over the samples per run and axis (x, y in m, theta in
# rad) and the sample that gives it. The README's Monte-Carlo row is the 200-sample, 6 s sweep,
# too long for the suite; this pins the same chain (sampling, ensembles, storage, table).
MC_MAXIMA = {
    "pid": ([3.187382405134276e-05, 1.8360534519867855e-05, 1.2474832157050031e-05], [2, 7, 1]),
    "pd_mpc": ([1.5923626112024358e-05, 9.273663438280622e-06, 6.288156466194295e-06], [2, 7, 1]),
}
MC_RTOL = 1e-6


@pytest.fixture(scope="module")
def mc_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_golden")
    summary = mc.sweep(out, samples=8, seed=0, workers=1, t_final=1.0)
    assert summary["ok"] == 8 and summary["failed"] == 0
    return table_5_3(mc.load_rows(out / mc.DB_NAME))


@pytest.mark.parametrize("run", sorted(MC_MAXIMA))
def test_monte_carlo_maxima_of_a_fixed_sweep(mc_table, run):
    maxima, samples = MC_MAXIMA[run]
    got = mc_table[run]
    assert [e["axis"] for e in got] == ["x", "y", "theta"]
    assert [e["max_error"] for e in got] == pytest.approx(maxima, rel=MC_RTOL)
    assert [e["sample"] for e in got] == samples
