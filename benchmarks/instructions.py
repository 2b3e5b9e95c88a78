"""Instruction counts of one closed-loop run, under valgrind's callgrind: a cost measure that repeats.

Wall time on a shared virtual machine varies by 30-60 % from minute to minute; the number of
instructions executed does not (the same count twice, whatever else the machine does). This
script runs one scenario run under ``valgrind --tool=callgrind``, counts only what executes
inside ``Simulator::AdvanceTo`` (the diagram's build, the imports and the results' assembly are
left out) and prints the total and the count per MPC period (1/1024 s).

``--symbolic-plant`` measures a lever that did not pay: the analytic plant split into one Python
system (measured signals, theta0', H^-1 and C* q' + g_h at the state) and a C++
SymbolicVectorSystem that integrates q'' = H^-1 (tau - C* q' - g_h), which saves one Python
callback per integrator stage, yet costs more than it saves (PD + MPC: Section 4.5 5.12e9
instructions against 4.49e9, S1 6.44e9 against 5.79e9): evaluating even a small Drake
symbolic expression, and the extra ports, cost more than a Python callback.

``--floor`` runs the same diagram with the Python bodies of the plant (derivatives, measured
signals), the torque law and the MPC update replaced by trivial ones that read the same input
ports and write the same outputs: what is left is the cost of the systems framework and the
Python/C++ crossings alone, the floor that faster arithmetic cannot go below.

    python benchmarks/instructions.py [--scenario example] [--controller pd_mpc] [--plant analytic]
                                      [--noise-variance 1e-8]
                                      [--floor | --symbolic-plant]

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


def _symbolic_split_plant():
    """Swap the analytic plant for a Python terms system + a C++ SymbolicVectorSystem integrator."""
    import numpy as np
    import pydrake.symbolic as sym
    from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import (
        Demultiplexer,
        MatrixGain,
        Multiplexer,
        SymbolicVectorSystem,
    )

    from ffsms_drake.model.reduced_model import reduced_model
    from ffsms_drake.systems import analytic_plant as ap

    class Terms(LeafSystem):
        """x (7) -> [measured (14), theta0', H^-1 (6, symmetric), C* q' + g_h (3)]."""

        def __init__(self, params, h_cm):
            super().__init__()
            self._model, self._h = reduced_model(params), h_cm
            self._x = self.DeclareVectorInputPort("x", 7)
            self.DeclareVectorOutputPort("out", BasicVector(24), self._calc,
                                         prerequisites_of_calc={self._x.ticket()})

        def _calc(self, context, output):
            x = self._x.Eval(context).tolist()
            q, u = x[1:4], x[4:7]
            meas = self._model.measured(x[0], q, u, self._h)
            (a, b, c, e, f, i), bias, th0d = self._model.bias(q, u, self._h)
            A, B, C = e * i - f * f, c * f - b * i, b * f - c * e
            det = a * A + b * B + c * C
            inv = (A, B, C, a * i - c * c, b * c - a * f, a * e - b * b)
            output.SetFromVector(meas + [th0d, *(v / det for v in inv), *bias])

    class SplitPlant(Diagram):
        def __init__(self, params, h_cm=0.0):
            super().__init__()
            bld = DiagramBuilder()
            x = sym.MakeVectorVariable(7, "x")
            th0d, A, B, C, E, F, I_, b1, b2, b3, t1, t2, t3 = sym.MakeVectorVariable(13, "u")
            r1, r2, r3 = t1 - b1, t2 - b2, t3 - b3
            f = np.array([th0d + 0.0, x[4] + 0.0, x[5] + 0.0, x[6] + 0.0, A * r1 + B * r2 + C * r3,
                          B * r1 + E * r2 + F * r3, C * r1 + F * r2 + I_ * r3])  # Eq. (2-56)
            u = np.array([th0d, A, B, C, E, F, I_, b1, b2, b3, t1, t2, t3])
            self._integ = bld.AddSystem(SymbolicVectorSystem(state=x, input=u, dynamics=f, output=x))
            terms = bld.AddSystem(Terms(params, float(h_cm)))
            split = bld.AddSystem(Demultiplexer([14, 10]))
            rhs_in = bld.AddSystem(Multiplexer([10, 3]))
            bld.Connect(self._integ.get_output_port(0), terms.get_input_port(0))
            bld.Connect(terms.get_output_port(0), split.get_input_port(0))
            bld.Connect(split.get_output_port(1), rhs_in.get_input_port(0))
            bld.Connect(rhs_in.get_output_port(0), self._integ.get_input_port(0))
            bld.ExportInput(rhs_in.get_input_port(1), "tau")
            bld.ExportOutput(split.get_output_port(0), "measured")
            th0d_of = bld.AddSystem(Demultiplexer([1, 9]))
            state_in = bld.AddSystem(Multiplexer([7, 1]))
            perm = np.zeros((8, 8))
            for row, col in enumerate([0, 1, 2, 3, 7, 4, 5, 6]):  # [theta0, q, theta0', q']
                perm[row, col] = 1.0
            state = bld.AddSystem(MatrixGain(perm))
            bld.Connect(split.get_output_port(1), th0d_of.get_input_port(0))
            bld.Connect(self._integ.get_output_port(0), state_in.get_input_port(0))
            bld.Connect(th0d_of.get_output_port(0), state_in.get_input_port(1))
            bld.Connect(state_in.get_output_port(0), state.get_input_port(0))
            bld.ExportOutput(state.get_output_port(0), "state")
            bld.BuildInto(self)

        def set_initial_state(self, context, q, qdot=(0.0, 0.0, 0.0), theta0=0.0):
            x = np.concatenate([[theta0], np.asarray(q, float), np.asarray(qdot, float)])
            self.GetMutableSubsystemContext(self._integ, context).SetContinuousState(x)

    ap.AnalyticFFSMSPlant = SplitPlant


def _child(args):
    from ffsms_drake.diagrams.closed_loop import simulate
    from ffsms_drake.scenarios.scenario import load_scenario

    if args.floor:
        _trivial_bodies()
    if args.symbolic_plant:
        _symbolic_split_plant()
    cfg = load_scenario(args.scenario).run_config(args.controller, plant=args.plant,
                                                  noise_variance=args.noise_variance)
    simulate(cfg)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="example")
    ap.add_argument("--controller", default="pd_mpc")
    ap.add_argument("--plant", default="analytic", choices=["analytic", "multibody"])
    ap.add_argument("--noise-variance", type=float, default=None,
                    help="measurement noise sigma^2 (S4's levels: 1e-10, 1e-8); default the scenario's own")
    ap.add_argument("--floor", action="store_true", help="trivial Python bodies (analytic plant only)")
    ap.add_argument("--symbolic-plant", action="store_true",
                    help="the analytic plant's integration in a C++ SymbolicVectorSystem (analytic plant only)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if (args.floor or args.symbolic_plant) and args.plant != "analytic":
        ap.error("--floor and --symbolic-plant replace the analytic plant; use --plant analytic")
    if args.floor and args.symbolic_plant:
        ap.error("--floor and --symbolic-plant measure different things; choose one")
    if args.child:
        return _child(args)
    if shutil.which("valgrind") is None:
        sys.exit("valgrind not found: install it (apt-get install valgrind) to count instructions")
    with tempfile.TemporaryDirectory() as d:
        cmd = ["valgrind", "--tool=callgrind", "--toggle-collect=*Simulator*AdvanceTo*",
               f"--callgrind-out-file={d}/cg.out", sys.executable, __file__, "--child",
               "--scenario", args.scenario, "--controller", args.controller, "--plant", args.plant]
        if args.noise_variance is not None:
            cmd += ["--noise-variance", repr(args.noise_variance)]
        cmd += ["--floor"] * args.floor + ["--symbolic-plant"] * args.symbolic_plant
        run = subprocess.run(cmd, capture_output=True, text=True)
    found = re.search(r"Collected : (\d+)", run.stderr)
    if run.returncode != 0 or found is None:
        sys.exit(f"the run under valgrind failed (exit {run.returncode}):\n{run.stderr[-2000:]}")
    n = int(found.group(1))
    from ffsms_drake.scenarios.scenario import load_scenario

    t_final = load_scenario(args.scenario).base.t_final
    label = (f"{args.scenario} {args.controller} {args.plant}"
             + (f" noise {args.noise_variance:g}" if args.noise_variance is not None else "") + (" (floor: trivial Python bodies)" if args.floor else "")
             + (" (C++ SymbolicVectorSystem integration)" if args.symbolic_plant else ""))
    print(f"{label}: {n:.4g} instructions in Simulator::AdvanceTo, "
          f"{n / (t_final * 1024):.0f} per 1/1024 s")


if __name__ == "__main__":
    main()
