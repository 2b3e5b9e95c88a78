"""The flexible study's numbers in docs/flexibility.md are a run's (docs/make_flexibility_tables.py)."""

import json

from tests.helpers import doc_tool


def _tool():
    return doc_tool("make_flexibility_tables")


def test_the_flexibility_blocks_are_the_runs():
    assert _tool().main(["--check"]) == 0, "stale: run .venv/bin/python docs/make_flexibility_tables.py"


def test_a_changed_number_is_stale(tmp_path):
    tool = _tool()
    data = json.loads(tool.RESULTS.read_text())
    data["cases"]["links"]["flexible_mpc"]["max_abs_position_error"][0] *= 2
    changed = tmp_path / "r.json"
    changed.write_text(json.dumps(data))
    assert tool.main(["--check", "--results", str(changed)]) == 1
