"""Runs shared by the scenario tests."""

import pytest

from ffsms_drake.scenarios.scenario import load_scenario, run_scenario


@pytest.fixture(scope="session")
def s1_full():
    """Scenario 1 over its full 6 s on the analytic plant (all three runs), run once for
    test_chapter5.py and test_golden.py (about 2 s)."""
    return run_scenario(load_scenario("s1"), plant="analytic")
