"""The instruction counts in docs/benchmarks.md are benchmarks/data/instructions_vs_fd0e3a9.json's
(benchmarks/instructions_compare.py), and issue #26's bound holds on them."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("instructions_compare", ROOT / "benchmarks" / "instructions_compare.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_docs_block_is_the_measurement():
    tool = _tool()
    data = json.loads(tool.DEFAULT_OUT.read_text())
    text = tool.DOCS.read_text()
    block = text.split(tool.BEGIN, 1)[1].split(tool.END, 1)[0].strip()
    assert block == tool.table(data), "stale: run python benchmarks/instructions_compare.py --docs-only"
    assert len(data["cases"]) == 8


def test_the_thesis_runs_are_no_slower_than_at_fd0e3a9():
    """Issue #26: Section 4.5 and S1 on both plants within 1.05 of fd0e3a9's instructions (a repeatable
    count, measured by the script, not timed here)."""
    data = json.loads(_tool().DEFAULT_OUT.read_text())
    worst = max(data["cases"], key=lambda r: r["new"] / r["old"])
    assert worst["new"] / worst["old"] <= 1.05, worst
