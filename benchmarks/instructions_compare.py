"""Instruction counts of the Section 4.5 and S1 runs on both plants, this install against another (issue #26).

Issue #26 asks the thesis's runs to be no slower than at fd0e3a9 (ratio <= 1.05). Wall time on this
shared machine varies by tens of percent from minute to minute; the instructions executed inside
``Simulator::AdvanceTo`` do not (``instructions.py``: valgrind's callgrind, the same count twice,
whatever else runs). This script runs ``instructions.py`` for each case under this interpreter and
under ``--against`` (an install of the other tree, e.g. a worktree of fd0e3a9 with its own venv; the
timed child only uses names both trees have), two at a time, and writes the counts and their ratios
to ``--out`` (JSON) and, with ``--docs``, into the generated block of docs/benchmarks.md.

    python benchmarks/instructions_compare.py --against /work/wt-old/.venv/bin/python \
        --label fd0e3a9 [--out benchmarks/data/instructions_vs_fd0e3a9.json] [--docs]
    python benchmarks/instructions_compare.py --docs-only   # the block from the JSON as it is

A case takes about 100 times its wall time under valgrind: the 16 runs about 15 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = [(s, c, p) for s in ("example", "s1") for c in ("pid", "pd_mpc") for p in ("analytic", "multibody")]
DEFAULT_OUT = ROOT / "benchmarks" / "data" / "instructions_vs_fd0e3a9.json"
DOCS = ROOT / "docs" / "benchmarks.md"
BEGIN, END = "<!-- instructions:table:begin -->", "<!-- instructions:table:end -->"


def count(python: str, case) -> float:
    """Instructions inside AdvanceTo of one case under ``python``."""
    scenario, controller, plant = case
    out = subprocess.run([python, str(ROOT / "benchmarks" / "instructions.py"), "--scenario", scenario,
                          "--controller", controller, "--plant", plant], capture_output=True, text=True)
    m = re.search(r"([0-9.]+e[+-]?[0-9]+) instructions", out.stdout)
    if out.returncode != 0 or m is None:
        raise SystemExit(f"instructions.py {scenario} {controller} {plant} under {python} failed: "
                         f"{(out.stderr or out.stdout).strip().splitlines()[-1:]}")
    return float(m.group(1))


def table(data: dict) -> str:
    """The markdown table of ``data`` (this script's JSON)."""
    rows = ["| run | plant | instructions, this tree | " + data["label"] + " | ratio |", "|---|---|---|---|---|"]
    names = {"example": "Section 4.5", "s1": "S1", "pid": "PID", "pd_mpc": "PD + MPC"}
    for r in data["cases"]:
        rows.append(f"| {names[r['scenario']]} {names[r['controller']]} | {r['plant']} | {r['new']:.4g} | "
                    f"{r['old']:.4g} | {r['new'] / r['old']:.3f} |")
    return "\n".join(rows)


def write_docs(data: dict, path: Path = DOCS) -> None:
    """Put :func:`table` between the markers of ``path``."""
    from ffsms_drake.common.markdown_blocks import update_files

    update_files(path.parent, {path.name: ["table"]}, "instructions", {"table": table(data)}, False,
                 "instructions_compare")


def main(argv=None) -> int:
    """Measure (or, with --docs-only, only write the docs block); 0 on success."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", help="the other install's python")
    ap.add_argument("--label", default="fd0e3a9", help="the other tree's name in the table")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--docs", action="store_true", help="also write the table into docs/benchmarks.md")
    ap.add_argument("--docs-only", action="store_true", help="write the docs block from --out, measure nothing")
    a = ap.parse_args(argv)
    if a.docs_only:
        write_docs(json.loads(a.out.read_text()))
        return 0
    if not a.against:
        ap.error("--against PYTHON is needed (or --docs-only)")
    with cf.ThreadPoolExecutor(2) as pool:  # one case of each tree at a time: 2 cores
        new = {c: pool.submit(count, sys.executable, c) for c in CASES}
        old = {c: pool.submit(count, a.against, c) for c in CASES}
        cases = [{"scenario": s, "controller": c, "plant": p, "new": new[(s, c, p)].result(),
                  "old": old[(s, c, p)].result()} for s, c, p in CASES]
    data = {"label": a.label, "cases": cases}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(data, indent=1) + "\n")
    print(table(data))
    if a.docs:
        write_docs(data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
