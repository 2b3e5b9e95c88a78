"""Instruction counts of one closed-loop run, under valgrind's callgrind: a cost measure that repeats.

Wall time on a shared virtual machine varies by 30-60 % from minute to minute; the number of
instructions executed does not (the same count twice, whatever else the machine does). This
script runs one scenario run under ``valgrind --tool=callgrind``, counts only what executes
inside ``Simulator::AdvanceTo`` (the diagram's build, the imports and the results' assembly are
left out) and prints the total and the count per MPC period (1/1024 s).

``--floor`` runs the same diagram with the Python bodies of the plant (derivatives, measured
signals), the torque law and the MPC update replaced by trivial ones that read the same input
ports and write the same outputs: what is left is the cost of the systems framework and the
Python/C++ crossings alone, the floor that faster arithmetic cannot go below.

    python benchmarks/instructions.py [--scenario example] [--controller pd_mpc] [--plant analytic] [--floor]

valgrind is needed (``apt-get install valgrind``); a run takes about 100 times its wall time.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile


def _trivial_bodies():
    """Replace the Python arithmetic of the loop's systems by bodies with the same port traffic."""
    from ffsms_drake.systems import analytic_plant as ap
    from ffsms_drake.systems import controllers as ct
    from ffsms_drake.systems import laguerre_mpc as lm

    def derivatives(self, context, out):
        x = context.get_continuous_state_vector().CopyToVector().tolist()
        self.tau_port.Eval(context).tolist()
        out.SetFromVector([0.0] * len(x))

    def measured(self, context, out):
        x = context.get_continuous_state_vector().CopyToVector().tolist()
        out.SetFromVector(x + x)

    def tau(self, context, out):
        v = self.inputs_port.Eval(context).tolist()
        out.SetFromVector(v[9:12])

    def update(self, context, discrete_state):
        self._x_port.Eval(context).tolist()

    ap.AnalyticFFSMSPlant.DoCalcTimeDerivatives = derivatives
    ap.AnalyticFFSMSPlant._calc_measured = measured
    ct.JointSpaceTorqueLaw._calc_tau = tau
    ct.CartesianTorqueLaw._calc_tau = tau
    lm.LaguerreMPCController._update = update


def _child(args):
    from ffsms_drake.diagrams.closed_loop import simulate
    from ffsms_drake.scenarios.scenario import load_scenario

    if args.floor:
        _trivial_bodies()
    cfg = load_scenario(args.scenario).run_config(args.controller, plant=args.plant)
    simulate(cfg)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="example")
    ap.add_argument("--controller", default="pd_mpc")
    ap.add_argument("--plant", default="analytic", choices=["analytic", "multibody"])
    ap.add_argument("--floor", action="store_true", help="trivial Python bodies (analytic plant only)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.floor and args.plant != "analytic":
        ap.error("--floor replaces the analytic plant's bodies; use --plant analytic")
    if args.child:
        return _child(args)
    if shutil.which("valgrind") is None:
        sys.exit("valgrind not found: install it (apt-get install valgrind) to count instructions")
    with tempfile.TemporaryDirectory() as d:
        cmd = ["valgrind", "--tool=callgrind", "--toggle-collect=*Simulator*AdvanceTo*",
               f"--callgrind-out-file={d}/cg.out", sys.executable, __file__, "--child",
               "--scenario", args.scenario, "--controller", args.controller, "--plant", args.plant]
        if args.floor:
            cmd.append("--floor")
        run = subprocess.run(cmd, capture_output=True, text=True)
    found = re.search(r"Collected : (\d+)", run.stderr)
    if run.returncode != 0 or found is None:
        sys.exit(f"the run under valgrind failed (exit {run.returncode}):\n{run.stderr[-2000:]}")
    n = int(found.group(1))
    from ffsms_drake.scenarios.scenario import load_scenario

    t_final = load_scenario(args.scenario).base.t_final
    label = f"{args.scenario} {args.controller} {args.plant}" + (" (floor: trivial Python bodies)" if args.floor else "")
    print(f"{label}: {n:.4g} instructions in Simulator::AdvanceTo, "
          f"{n / (t_final * 1024):.0f} per 1/1024 s")


if __name__ == "__main__":
    main()
