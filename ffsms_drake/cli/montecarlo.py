"""``ffsms-drake montecarlo`` and ``montecarlo-report``: Section 5.3.1 as a resumable sweep.

Exit status: 0 done, 1 the run failed (every sample failed, or the store could not be written),
2 bad input (an option, a damaged store, an unreachable scheduler, a folder another process is
working on), 130 SIGINT and 143 SIGTERM. Each ends in one line on standard error; an
interrupted sweep keeps every row it stored and says how many, and ``--resume`` completes it.

``--runs RUN,RUN`` names the runs of each sample: on the thesis arm any of S1's controllers (default
pid,pd_mpc; PID and PD + MPC run as ensembles, the others sample by sample), stored with the sweep, so
``--resume`` with other runs is refused.

``--robot-scenario NAME_OR_YAML`` sweeps a robot from a model file instead of the thesis arm
(``scenarios.sweep_sampling``): Eq. (5-15) on its links' inertias, every run of the scenario (or
``--runs``) per sample, with every other option of the sweep
(the same store, --resume, --scheduler, --chunk, --perturb, --method sobol, --h-range, --model-h,
--plant: its MultibodyPlant by default, analytic its reduced dynamics).

``--h-range LO HI`` makes the plant's angular momentum about its CM (kg m^2/s) a parametric
uncertainty: sample i's uniform in [LO, HI] (from its own generator, so the Eq. (5-15) factors
are those of the sweep without it); ``--model-h H`` is what every controller assumes (default the
scenario's own, 0 for S1: a controller that ignores the momentum). Such samples run one at a
time, not in ensembles. A spatial robot draws each component of its angular momentum in [LO, HI]
and its controllers assume [H, H, H] with --model-h H. ``--p-range LO HI`` (with --robot-scenario)
adds the linear momentum, kg m/s: each of its components (planar P_x, P_y; spatial P_x, P_y, P_z)
uniform in [LO, HI] from a generator of its own; the angular part is then --h-range's draw, else
the scenario's own.
"""

from __future__ import annotations

import contextlib
import signal
import sys

from ffsms_drake.cli.main import UsageError


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised as a KeyboardInterrupt so the sweep stops its workers exactly as on SIGINT."""


@contextlib.contextmanager
def _signals_interrupt():
    """SIGINT and SIGTERM raise in the main process only (the sweep's workers are spawned and ignore
    SIGINT); a second signal while the sweep cleans up is ignored, so the clean-up is not cut short."""
    def handler(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise _Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _interrupted_line(out, terminated: bool) -> str:
    from ffsms_drake.scenarios.montecarlo import DB_NAME, stored_count

    word = "terminated" if terminated else "interrupted"
    n = stored_count(out)
    if n is None:
        return f"ffsms-drake montecarlo: {word}; no sample stored in {out}"
    return (f"ffsms-drake montecarlo: {word}; {n[0]} of {n[1]} samples stored in {out}/{DB_NAME}, "
            "resume with --resume")


def _parse_runs(text) -> list:
    runs = [r.strip() for r in str(text).split(",")]
    if not all(runs):
        raise UsageError(f"--runs must be run names separated by commas (e.g. pid,pd_mpc), got {text!r}")
    return runs


def run(args) -> int:
    """Run the sweep, then its report; the exit status (see the module's docstring)."""
    for attr, default in (("perturb", "plant"), ("method", "random")):
        if getattr(args, attr, None) is None:
            setattr(args, attr, default)
    runs = None if getattr(args, "runs", None) is None else _parse_runs(args.runs)
    from ffsms_drake.common.io import OutputError
    from ffsms_drake.scenarios.montecarlo import SweepConfigError, SweepRunError, sweep

    with _signals_interrupt():  # around the except clauses too: a second signal waits for the message
        try:
            s = sweep(args.out, samples=args.samples, seed=args.seed, workers=args.workers,
                      scheduler=args.scheduler, resume=args.resume, force=args.force, plant=args.plant,
                      perturb=args.perturb, t_final=args.t_final, method=args.method, chunk=args.chunk,
                      report=True, h_range=getattr(args, "h_range", None), model_h=getattr(args, "model_h", None),
                      p_range=getattr(args, "p_range", None),
                      robot_scenario=getattr(args, "robot_scenario", None), runs=runs)
        except (SweepConfigError, OutputError) as e:  # bad options, a damaged store, a locked folder
            raise UsageError(str(e)) from e
        except SweepRunError as e:
            print(f"ffsms-drake montecarlo: failed: {e}", file=sys.stderr)
            return 1
        except KeyboardInterrupt as e:
            terminated = isinstance(e, _Terminated)
            print(_interrupted_line(args.out, terminated), file=sys.stderr)
            return 143 if terminated else 130
    print(f"montecarlo: {s['ok']} ok, {s['failed']} failed of {s['total']} ({s['ran']} run now in "
          f"{s['wall_time_s']:.1f} s)")
    if s.get("report") is None:  # a sweep that wrote no report (a stand-in in the tests)
        from ffsms_drake.scenarios.montecarlo_report import write_report

        s["report"] = write_report(args.out)
    if s["ok"] == 0:
        print(f"ffsms-drake montecarlo: failed: every one of the {s['total']} samples failed; their errors "
              f"are in {s['report']}", file=sys.stderr)
        return 1
    print(f"wrote {s['report']}")
    return 0


def report(args) -> int:
    """Write the report of a sweep folder (read-only on the store; see ``montecarlo_report``)."""
    from ffsms_drake.common.io import OutputError
    from ffsms_drake.scenarios.montecarlo import StoreError
    from ffsms_drake.scenarios.montecarlo_report import write_report

    try:
        print(f"wrote {write_report(args.out)}")
    except (FileNotFoundError, StoreError, OutputError) as e:  # no sweep, a damaged store, an unwritable folder
        raise UsageError(str(e)) from e
    return 0


def register(subparsers) -> None:
    """Add the ``montecarlo`` and ``montecarlo-report`` sub-commands."""
    p = subparsers.add_parser("montecarlo", help="Monte-Carlo over parametric uncertainty (Section 5.3.1)")
    p.add_argument("--samples", type=int, default=200)
    p.add_argument("--seed", type=int, default=0, help="sweep seed, 0 .. 2**63 - 1")
    p.add_argument("--out", required=True, help="folder of the sweep (montecarlo.sqlite, report, figures)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None,
                   help="a Dask scheduler address (tcp://HOST:PORT), or local:N for a LocalCluster of N "
                        "workers (not with --workers; needs pip install 'ffsms-drake[mc]')")
    p.add_argument("--resume", action="store_true", help="run only the samples missing from DIR")
    p.add_argument("--force", action="store_true",
                   help="start over, replacing an existing sweep (store and report) in DIR")
    p.add_argument("--plant", choices=("analytic", "multibody"), default=None,
                   help="default analytic (the thesis arm's sweep), multibody with --robot-scenario")
    p.add_argument("--perturb", choices=("plant", "model"), default=None,
                   help="which side gets the sampled parameters: the plant (5.3.1, default) or the model (5.3.2)")
    p.add_argument("--t-final", type=float, default=None,
                   help="shorter horizon, s (quick checks; at least 1/128 s)")
    p.add_argument("--method", choices=("random", "sobol"), default=None,
                   help="random: uniform samples (thesis, default); sobol: Saltelli design of --samples base points "
                        "(a power of 2; runs samples x 24 simulations) for Sobol indices")
    p.add_argument("--chunk", type=int, default=None,
                   help="samples per ensemble chunk at most (default 100; 1 with --robot-scenario); changes no "
                        "result, only speed and how much a kill loses")
    p.add_argument("--h-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="perturb the plant's angular momentum about its CM, kg m^2/s: sample i's uniform in "
                        "[LO, HI] (default: 0, as in Section 5.3.1); the Eq. (5-15) factors stay those of the "
                        "sweep without it; such samples run one at a time (slower)")
    p.add_argument("--p-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="with --robot-scenario: perturb the plant's linear momentum too, kg m/s: each component "
                        "of sample i's uniform in [LO, HI] (the full [h; P] of a spatial robot)")
    p.add_argument("--model-h", type=float, default=None, metavar="H",
                   help="the angular momentum every controller's model assumes, kg m^2/s (default: the "
                        "scenario's own, 0 for S1: a controller that ignores the momentum)")
    p.add_argument("--robot-scenario", default=None, metavar="NAME_OR_YAML",
                   help="sweep a robot from a model file instead: a shipped robot scenario (planar4_joint, "
                        "planar4_cartesian, spatial7_joint, spatial7_cartesian, spatial7_constrained, spatial7_s1, "
                        "spatial7_s2 (the S2 analogue's: with --perturb model), spatial7_s5) or a robot scenario YAML; "
                        "Eq. (5-15) on its link inertias; every other option applies")
    p.add_argument("--runs", default=None, metavar="RUN,RUN",
                   help="the runs to simulate, e.g. pid,pd_mpc,nmpc: on the thesis arm any of S1's controllers "
                        "(default pid,pd_mpc), with --robot-scenario its scenario's (default: its default_runs, "
                        "else all); a --resume must name the same")
    p.set_defaults(func=run)
    r = subparsers.add_parser("montecarlo-report", help="analyse a sweep: Table 5-3, Figures 5-11 and 5-12")
    r.add_argument("out", help="the sweep's folder (read-only on its store; may be a live sweep)")
    r.set_defaults(func=report)
