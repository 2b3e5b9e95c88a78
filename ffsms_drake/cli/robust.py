"""``ffsms-drake robust-comparison``: every controller on S2's Monte-Carlo and on S3 (issue #32, item 5).

Its own command, not part of ``run all``: S2's 200 samples with nine controllers cost about 40 core
minutes (docs/robust-control.md). Rerun on the same folder, it resumes the sweep's store and keeps
S3's runs; ``--force`` starts over. Exit status: 0 done, 1 the run failed (every sample failed, or
the store could not be written), 2 bad input (one line on standard error), 130 SIGINT, 143 SIGTERM.
``ffsms-drake report --out DIR`` then adds its section when it ran in ``DIR/robust_comparison``.
"""

from __future__ import annotations

import sys

from ffsms_drake.cli.main import UsageError


def run(args) -> int:
    """Run (or continue) the comparison into ``args.out``; the exit status."""
    from ffsms_drake.cli.montecarlo import _signals_interrupt, _Terminated
    from ffsms_drake.common.io import OutputError
    from ffsms_drake.common.yaml_config import ConfigError
    from ffsms_drake.scenarios.montecarlo import SweepConfigError, SweepRunError, stored_count
    from ffsms_drake.scenarios.robust_comparison import run as run_comparison

    with _signals_interrupt():
        try:
            m = run_comparison(args.out, samples=args.samples, workers=args.workers, force=args.force,
                               t_final=args.t_final)
        except (SweepConfigError, OutputError, ConfigError) as e:
            raise UsageError(str(e)) from e
        except SweepRunError as e:
            print(f"ffsms-drake robust-comparison: failed: {e}", file=sys.stderr)
            return 1
        except KeyboardInterrupt as e:
            terminated = isinstance(e, _Terminated)
            word = "terminated" if terminated else "interrupted"
            n = stored_count(f"{args.out}/sweep")
            stored = "no sample stored" if n is None else f"{n[0]} of {n[1]} samples stored"
            print(f"ffsms-drake robust-comparison: {word}; {stored} in {args.out}/sweep, the same command "
                  "continues it", file=sys.stderr)
            return 143 if terminated else 130
    s2 = m["s2"]
    print(f"robust-comparison: S2 {s2['ok']} ok, {s2['failed']} failed of {s2['total']}; S3 {len(m['s3']['runs'])} runs; "
          f"wrote {args.out}/REPORT.md")
    if s2["ok"] == 0:
        print("ffsms-drake robust-comparison: failed: every sample failed; their errors are in "
              f"{args.out}/sweep (ffsms-drake montecarlo-report {args.out}/sweep)", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    """Add the ``robust-comparison`` sub-command."""
    p = subparsers.add_parser("robust-comparison",
                              help="every controller on S2's Monte-Carlo and on S3 (issue #32; resumable)")
    p.add_argument("--out", required=True, help="its folder: sweep/ (the store), s3/, metrics.json, figures, REPORT.md")
    p.add_argument("--samples", type=int, default=200, help="S2's Monte-Carlo samples (default 200, as run all's)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--force", action="store_true", help="start over: delete the stored sweep and S3's runs")
    p.add_argument("--t-final", type=float, default=None, help="shorter horizon, s (quick checks; at least 1/128 s)")
    p.set_defaults(func=run)
