"""solve_time_metrics: a sampled NMPC's real-time account (issue #28 item 4)."""

import pytest

from ffsms_drake.scenarios.output import solve_time_metrics


def test_load_and_the_solves_over_the_period():
    m = solve_time_metrics([1e-3, 2e-3, 3e-3, 10e-3], 4e-3)
    assert m["solve_time_s"]["count"] == 4
    assert m["solve_time_s"]["median"] == pytest.approx(2.5e-3)
    assert m["solve_time_s"]["max"] == pytest.approx(10e-3)
    assert m["over_period"] == 1  # only the 10 ms solve missed its 4 ms sample
    assert m["load"]["median"] == pytest.approx(0.625) and m["load"]["max"] == pytest.approx(2.5)
    assert m["load"]["p95"] == pytest.approx(m["solve_time_s"]["p95"] / 4e-3)


def test_a_run_without_solves():
    assert solve_time_metrics([], 1 / 64) == {"solve_time_s": None, "over_period": 0, "load": None}
