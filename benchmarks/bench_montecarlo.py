"""Monte-Carlo sweep benchmark: wall time and samples per second with 1 and 2 workers.

    python benchmarks/bench_montecarlo.py [--samples 200] [--repeats 3] [--t-final 6]
"""

from __future__ import annotations

import argparse
import io
import statistics
import tempfile

from ffsms_drake.scenarios.montecarlo import sweep


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=None)
    args = ap.parse_args(argv)
    med = {}
    for workers in (1, 2):
        ts = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as d:
                s = sweep(d, samples=args.samples, seed=0, workers=workers, t_final=args.t_final,
                          progress_stream=io.StringIO())
                ts.append(s["wall_time_s"])
        med[workers] = statistics.median(ts)
        print(f"{args.samples} samples (PID + PD + MPC, analytic plant, horizon {args.t_final or 6.0} s), "
              f"{workers} worker(s): median {med[workers]:.1f} s over {args.repeats} runs, "
              f"{args.samples / med[workers]:.2f} samples/s")
    print(f"speed-up with 2 workers: {med[1] / med[2]:.2f}")


if __name__ == "__main__":
    main()
