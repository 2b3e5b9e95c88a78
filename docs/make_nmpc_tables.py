"""Regenerate the NMPC's numbers in docs/results.md and docs/nmpc.md from the benchmark's results.

    python benchmarks/nmpc_real_time.py          # writes benchmarks/data/nmpc_real_time.json
    python docs/make_nmpc_tables.py              # rewrites the blocks between the markers
    python docs/make_nmpc_tables.py --check      # exit 1 if a block differs from the results

Every block sits between ``<!-- nmpc:<table>:begin -->`` and ``<!-- nmpc:<table>:end -->``; the
tables are ``benchmarks/nmpc_real_time.py``'s own Markdown (its ``markdown``), docs/results.md's the
S1 rows of its ``backends`` part. Numbers are never typed into the docs (the team's rule).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "data" / "nmpc_real_time.json"
FILES = {"docs/results.md": ("s1",), "docs/nmpc.md": ("backends", "meta", "moved", "delay", "study", "robots")}


def _bench():
    spec = importlib.util.spec_from_file_location("nmpc_real_time", ROOT / "benchmarks" / "nmpc_real_time.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def blocks(data: dict) -> dict:
    """{block name: Markdown} from the benchmark's results."""
    bench = _bench()
    out = dict(bench.markdown(data))
    if "backends" in data:
        s1 = dict(data, backends=[r for r in data["backends"] if r["problem"] == "S1"])
        meta = data.get("meta", {}).get("backends", {})
        la = meta.get("load_average")
        load = f", the 2-core machine's load average {la[0]:.1f} to {la[1]:.1f}" if la else ""
        out["s1"] = (bench.markdown(s1)["backends"] + f"\n\nS1, {meta.get('t_final_s', 6):g} s, analytic plant, "
                     f"period 1/64 s ({1e3 / 64:.1f} ms){load}; `python benchmarks/nmpc_real_time.py`, "
                     "all scenarios and the delay and horizon studies in [docs/nmpc.md](nmpc.md).")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    if not args.results.is_file():
        raise SystemExit(f"make_nmpc_tables: {args.results} is missing (run benchmarks/nmpc_real_time.py)")
    from ffsms_drake.common.markdown_blocks import update_files

    return update_files(ROOT, FILES, "nmpc", blocks(json.loads(args.results.read_text())), args.check,
                        "make_nmpc_tables")


if __name__ == "__main__":
    sys.exit(main())
