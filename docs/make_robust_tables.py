"""Regenerate the robust comparison's tables in docs/robust-control.md and docs/results.md from its results.

    ffsms-drake robust-comparison --out DIR --workers 2           # S2's 200 samples and S3 (resumable)
    cp DIR/metrics.json benchmarks/data/robust_comparison.json
    cp DIR/fig_max_errors_box.png docs/images/robust_max_errors_box.png    # the figures of the same run
    cp DIR/fig_worst_case.png docs/images/robust_worst_case.png
    python docs/make_robust_tables.py             # rewrites the blocks between the markers
    python docs/make_robust_tables.py --check     # exit 1 if a block differs from the results
    python docs/make_robust_tables.py --readme    # print the README's line (the merger's)

Every block sits between ``<!-- robust:<table>:begin -->`` and ``<!-- robust:<table>:end -->``; the
tables are ``scenarios/report_robust.py``'s, the very ones of REPORT.md's section. Numbers are never
typed into the docs (the team's rule).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "data" / "robust_comparison.json"
FILES = {"docs/results.md": ("s2",), "docs/robust-control.md": ("s2", "s2_full", "s3"), "README.md": ("s2",)}


def blocks(m: dict) -> dict:
    """{block name: Markdown} from the comparison's metrics."""
    from ffsms_drake.scenarios.report_robust import check_lines, s2_table, s3_table

    s2 = m["s2"]
    where = (f"S2's Monte-Carlo, {s2['ok']} of {s2['total']} samples ok (seed {s2['seed']}, the model perturbed, "
             f"{s2['plant']} plant); the bound: Eq. (5-16)'s 5e-6 m, 5e-6 m, 5e-6 deg on each sample's max |e| over "
             "the run; `ffsms-drake robust-comparison`, the tables by `docs/make_robust_tables.py`.")
    out = {"s2": "\n".join(s2_table(m, short=True) + ["", where, ""] + check_lines(m)),
           "s2_full": "\n".join(s2_table(m)),
           "s3": "\n".join(s3_table(m)) if m.get("s3") else "_S3 not run_"}
    return out


def readme_line(m: dict) -> str:
    """The README's one line on the comparison (the merger adds it)."""
    r = m["s2"]["runs"]
    worst = {k: max(r[k]["max_abs_error"]["worst"][:2]) for k in ("pd_mpc", "minmax_mpc", "nmpc", "multistage_nmpc")
             if k in r}
    return (f"Robust control (issue #32): on S2's {m['s2']['ok']}-sample Monte-Carlo the min-max MPC's worst "
            f"position error is {worst['minmax_mpc']:.2g} m against PD + Laguerre MPC's {worst['pd_mpc']:.2g} m, the multi-stage NMPC's "
            f"{worst['multistage_nmpc']:.2g} m against the nominal NMPC's {worst['nmpc']:.2g} m; every controller "
            "side by side in [docs/robust-control.md](docs/robust-control.md).")


def main(argv=None) -> int:
    """Rewrite (or ``--check``) the blocks; ``--readme`` prints the README's line."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--readme", action="store_true")
    args = ap.parse_args(argv)
    if not args.results.is_file():
        raise SystemExit(f"make_robust_tables: {args.results} is missing (run ffsms-drake robust-comparison)")
    m = json.loads(args.results.read_text())
    if args.readme:
        print(readme_line(m))
        return 0
    from ffsms_drake.common.markdown_blocks import update_files

    return update_files(ROOT, FILES, "robust", blocks(m), args.check, "make_robust_tables")


if __name__ == "__main__":
    sys.exit(main())
