"""``ffsms-drake montecarlo`` and ``montecarlo-report``: Section 5.3.1 as a resumable sweep."""

from __future__ import annotations

from ffsms_drake.cli.main import UsageError


def run(args) -> int:
    from ffsms_drake.scenarios.montecarlo import SweepConfigError, sweep
    from ffsms_drake.scenarios.montecarlo_report import write_report

    try:
        s = sweep(args.out, samples=args.samples, seed=args.seed, workers=args.workers,
                  scheduler=args.scheduler, resume=args.resume, force=args.force, plant=args.plant,
                  perturb=args.perturb, t_final=args.t_final, method=args.method, chunk=args.chunk)
    except SweepConfigError as e:
        raise UsageError(str(e)) from e
    print(f"montecarlo: {s['ok']} ok, {s['failed']} failed of {s['total']} ({s['ran']} run now in "
          f"{s['wall_time_s']:.1f} s)")
    if s["ok"] == 0:
        print("montecarlo: every sample failed", flush=True)
        write_report(args.out)
        return 1
    print(f"wrote {write_report(args.out)}")
    return 0


def report(args) -> int:
    from ffsms_drake.scenarios.montecarlo_report import write_report

    try:
        print(f"wrote {write_report(args.out)}")
    except FileNotFoundError as e:
        raise UsageError(str(e)) from e
    return 0


def register(subparsers) -> None:
    """Add the ``montecarlo`` and ``montecarlo-report`` sub-commands."""
    p = subparsers.add_parser("montecarlo", help="Monte-Carlo over parametric uncertainty (Section 5.3.1)")
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="folder of the sweep (montecarlo.sqlite, report, figures)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None,
                   help="a Dask scheduler address, or local:N for a LocalCluster of N workers")
    p.add_argument("--resume", action="store_true", help="run only the samples missing from DIR")
    p.add_argument("--force", action="store_true", help="start over, replacing an existing sweep in DIR")
    p.add_argument("--plant", choices=("analytic", "multibody"), default="analytic")
    p.add_argument("--perturb", choices=("plant", "model"), default="plant",
                   help="which side gets the sampled parameters: the plant (5.3.1) or the model (5.3.2)")
    p.add_argument("--t-final", type=float, default=None, help="shorter horizon, s (quick checks)")
    p.add_argument("--method", choices=("random", "sobol"), default="random",
                   help="random: uniform samples (thesis); sobol: Saltelli design of --samples base points "
                        "(a power of 2; runs samples x 24 simulations) for Sobol indices")
    p.add_argument("--chunk", type=int, default=None,
                   help="samples per ensemble chunk at most (default 100); changes no result, only speed "
                        "and how much a kill loses")
    p.set_defaults(func=run)
    r = subparsers.add_parser("montecarlo-report", help="analyse a sweep: Table 5-3, Figures 5-11 and 5-12")
    r.add_argument("out", help="the sweep's folder")
    r.set_defaults(func=report)
