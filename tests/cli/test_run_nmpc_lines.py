"""The printed line of an NMPC run: its solve times, load and solves over the period (#28 item 4)."""

from ffsms_drake.cli.run import _print_run
from ffsms_drake.scenarios.output import solve_time_metrics


def test_an_nmpc_run_prints_its_real_time_account(capsys):
    nmpc = dict(solve_time_metrics([1e-3, 2e-3, 3e-3, 10e-3], 4e-3), delay="sample")
    _print_run("s1", "out", {"controllers": {"nmpc": {"max_abs_error": [1e-3], "wall_time_s": 1.0, "nmpc": nmpc},
                                             "pid": {"max_abs_error": [1e-3], "wall_time_s": 1.0}}})
    lines = capsys.readouterr().out.splitlines()
    account = [ln for ln in lines if "solves:" in ln]
    assert len(account) == 1  # the NMPC's, not the PID's
    assert "4 solves: median 2.50 ms" in account[0] and "max 10.00 ms" in account[0]
    assert "load 0.62 / " in account[0] and "/ 2.50;" in account[0]
    assert "1 over the period; delay sample" in account[0]
