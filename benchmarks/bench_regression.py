"""Regression benchmark (issue #26): whole Section 4.5 and S1 runs on both plants, and the same
runs of another install side by side.

A case is one ``simulate`` of a scenario run (build, integrate, logs) on one plant:
``example`` (Section 4.5) pid and pd_mpc, ``s1`` pid and pd_mpc, each on the MultibodyPlant and
the analytic plant. The timed code is a tiny worker (``WORKER``) that only uses names both this
tree and older ones have (``load_scenario``, ``ScenarioConfig.run_config``,
``closed_loop.simulate`` and its ``on_simulator`` hook), so any install can run it.

    python benchmarks/bench_regression.py [--repeats 3] [--cases example:pid,s1:pd_mpc]
        [--plants multibody,analytic]
    python benchmarks/bench_regression.py --against /work/wt-old/.venv/bin/python [--repeats 3]

Without ``--against``: medians of ``--repeats`` runs per case in this checkout (one warm-up).
With it: one persistent worker per interpreter (this one and the other), driven case by case
and strictly alternating (which install goes first flips every round), so both see the same
machine load; prints each side's median, their ratio new / old and the derivative evaluations
(the same integrator work on both sides, or the ratio compares different runs).

Issue #26 against fd0e3a9 (a worktree of it with its own venv), medians of 5, load average 5 on
2 cores: 96cf904 took 1.24-1.31 times as long on the MultibodyPlant (analytic 0.97-1.0), all of
it 65f12b2 (96cf904 against 65f12b2 itself: 1.00-1.03). With the measurement as ports of the
plant (749aa97), new / old: MultibodyPlant 0.87 (Section 4.5 PID), 0.91 (PD + MPC), 0.90
(S1 PID), 0.94 (S1 PD + MPC); analytic 0.97-0.99. Instructions inside AdvanceTo
(``instructions.py``), the same cases: 0.88, 0.92, 0.91, 0.94 of fd0e3a9's.

With the dynamic-singularity stop through the Simulator's monitor (issue #26 item 6: the Cartesian
laws' shortfall integral and a Python monitor call at every step), ``instructions.py --scenario s1``
against fd0e3a9, 2026-12-24: PID analytic 1.479e9 / 1.446e9 = 1.023, PD + MPC analytic 5.954e9 /
5.723e9 = 1.040, PID MultibodyPlant 1.595e9 / 1.707e9 = 0.934, PD + MPC MultibodyPlant 6.503e9 /
6.627e9 = 0.981 (Section 4.5 is joint space: no stop, unchanged). A witness function that
isolated the crossing within the step took PD + MPC analytic to 1.069 and was left out.

The thesis arm's parameters in the Context (d9e4fe5) then took the analytic plant's runs to 1.20-1.22
of fd0e3a9's instructions, unnoticed for a session; ``instructions_compare.py`` now measures all eight
cases against fd0e3a9 in one command and ``tests/test_instructions_table.py`` holds its last result
to the issue's 1.05 (docs/benchmarks.md has the table).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

CASES = ("example:pid", "example:pd_mpc", "s1:pid", "s1:pd_mpc")
PLANTS = ("multibody", "analytic")

# The worker: reads one JSON case per line ({"case": "s1:pid", "plant": "multibody"}), runs it
# once and writes one JSON line back (wall time of the whole simulate, derivative evaluations).
# Old trees have the same names; nothing newer is used.
WORKER = r"""
import json, sys, time
from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.scenarios.scenario import load_scenario
for line in sys.stdin:
    req = json.loads(line)
    name, run = req["case"].split(":")
    cfg = load_scenario(name).run_config(run, plant=req["plant"])
    sims = []
    t = time.perf_counter()
    simulate(cfg, on_simulator=sims.append)
    wall = time.perf_counter() - t
    n = sims[0].get_integrator().get_num_derivative_evaluations()
    print(json.dumps({"wall": wall, "derivs": n}), flush=True)
"""


class Worker:
    """A persistent interpreter running ``WORKER``: one case per :meth:`run`, its start-up
    (imports of pydrake and the package) paid once."""

    def __init__(self, python: str):
        self.python = python
        # run from "/": with ``-c`` the current folder leads sys.path, and a checkout there would
        # shadow the interpreter's own install
        self.proc = subprocess.Popen([python, "-c", WORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, bufsize=1, cwd="/")

    def run(self, case: str, plant: str) -> dict:
        """Run ``case`` on ``plant`` once; {"wall": s, "derivs": n}."""
        self.proc.stdin.write(json.dumps({"case": case, "plant": plant}) + "\n")
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker {self.python} died on {case} ({plant})")
        return json.loads(line)

    def close(self):
        """End the worker (its stdin closed, it leaves its loop)."""
        try:
            self.proc.stdin.close()
        except BrokenPipeError:  # it died already (its traceback is on stderr)
            pass
        self.proc.wait()


def run_local(cases, plants, repeats):
    """Medians of ``repeats`` runs per case in this checkout (one warm-up run each)."""
    w = Worker(sys.executable)
    try:
        print(f"{'case':16s} {'plant':10s} {'median s':>9s} {'min':>7s} {'max':>7s} {'derivs':>7s}")
        for plant in plants:
            for case in cases:
                w.run(case, plant)
                res = [w.run(case, plant) for _ in range(repeats)]
                ts = [r["wall"] for r in res]
                print(f"{case:16s} {plant:10s} {statistics.median(ts):9.3f} {min(ts):7.3f} {max(ts):7.3f}"
                      f" {res[0]['derivs']:7d}")
    finally:
        w.close()


def run_against(cases, plants, repeats, other):
    """Alternate this install and ``other`` case by case; per-case medians and new / old."""
    new, old = Worker(sys.executable), Worker(other)
    sides = {"new": new, "old": old}
    try:
        keys = [(c, p) for p in plants for c in cases]
        for c, p in keys:  # warm-up: first-run costs (caches, lazy imports) on both sides
            new.run(c, p)
            old.run(c, p)
        times = {k: {"new": [], "old": []} for k in keys}
        derivs = {k: {} for k in keys}
        for i in range(repeats):
            order = ("new", "old") if i % 2 == 0 else ("old", "new")
            for k in keys:
                for side in order:
                    r = sides[side].run(*k)
                    times[k][side].append(r["wall"])
                    derivs[k][side] = r["derivs"]
    finally:
        new.close()
        old.close()
    print(f"new: {sys.executable}\nold: {other}\nmedians of {repeats} alternated runs (1 warm-up each)")
    print(f"{'case':16s} {'plant':10s} {'new s':>8s} {'old s':>8s} {'new/old':>8s} {'derivs new/old':>16s}")
    for k in keys:
        mn, mo = statistics.median(times[k]["new"]), statistics.median(times[k]["old"])
        d = derivs[k]
        print(f"{k[0]:16s} {k[1]:10s} {mn:8.3f} {mo:8.3f} {mn / mo:8.3f} {d['new']:>8d}/{d['old']:<7d}")


def main(argv=None) -> int:
    """Command line: this checkout's medians, or with ``--against`` the alternated comparison."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated scenario:run")
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--against", metavar="PYTHON", help="the other install's interpreter (the 'old' side)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    cases, plants = args.cases.split(","), args.plants.split(",")
    for c in cases:
        if c.count(":") != 1:
            ap.error(f"--cases: {c!r} is not scenario:run (e.g. s1:pd_mpc)")
    for p in plants:
        if p not in PLANTS:
            ap.error(f"--plants: {p!r} is not one of {', '.join(PLANTS)}")
    if args.against:
        run_against(cases, plants, args.repeats, args.against)
    else:
        run_local(cases, plants, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
