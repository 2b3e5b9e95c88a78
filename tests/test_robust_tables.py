"""The robust comparison's numbers in docs/robust-control.md and docs/results.md are its results'
(docs/make_robust_tables.py from benchmarks/data/robust_comparison.json)."""

import json

from tests.helpers import doc_tool


def _tool():
    return doc_tool("make_robust_tables")


def test_the_robust_blocks_are_the_results():
    assert _tool().main(["--check"]) == 0, "stale: run .venv/bin/python docs/make_robust_tables.py"


def test_a_changed_number_is_stale(tmp_path):
    tool = _tool()
    data = json.loads(tool.RESULTS.read_text())
    data["s2"]["runs"]["minmax_mpc"]["max_abs_error"]["worst"][0] *= 2
    changed = tmp_path / "r.json"
    changed.write_text(json.dumps(data))
    assert tool.main(["--check", "--results", str(changed)]) == 1


def test_the_readme_line_quotes_the_results(capsys):
    tool = _tool()
    data = json.loads(tool.RESULTS.read_text())
    assert tool.main(["--readme"]) == 0
    line = capsys.readouterr().out
    worst = max(data["s2"]["runs"]["minmax_mpc"]["max_abs_error"]["worst"][:2])
    assert f"{worst:.2g} m" in line and "docs/robust-control.md" in line


def test_the_readme_carries_the_generated_line(capsys):
    from pathlib import Path

    assert _tool().main(["--readme"]) == 0
    line = capsys.readouterr().out.strip()
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert line in readme.splitlines(), "stale: paste `python docs/make_robust_tables.py --readme` into README.md"
