"""``ffsms-drake run``: run a scenario and write its results folder."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

from ffsms_drake.cli.main import UsageError
from ffsms_drake.common.io import exclusive_lock, write_text_atomic
from ffsms_drake.diagrams.plants import PLANT_KINDS

# scenario name -> module with run(out_dir, *, plant, force, t_final)
SCENARIOS = {
    "example": "ffsms_drake.scenarios.example",
    "msd": "ffsms_drake.scenarios.msd",
    "s1": "ffsms_drake.scenarios.s1",
    "s2": "ffsms_drake.scenarios.s2",
    "s3": "ffsms_drake.scenarios.s3",
    "s4": "ffsms_drake.scenarios.s4",
}


def available() -> dict:
    """Scenario names whose driver module is installed."""
    out = {}
    for name, mod in SCENARIOS.items():
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError:
            continue
        out[name] = mod
    return out


def _run_one(name, out_dir, *, plant, t_final, force, animate=False):
    if name.endswith((".yaml", ".yml")):  # a user's scenario file
        from ffsms_drake.scenarios import chapter5

        return chapter5.run(name, out_dir, plant=plant, force=force, t_final=t_final, animate=animate)
    module = importlib.import_module(available()[name])
    if name == "msd":  # the Chapter 3 example has no FFSMS plant, horizon or animation
        return module.run(out_dir, force=force)
    return module.run(out_dir, plant=plant, force=force, t_final=t_final, animate=animate)


MANIFEST = "run_all.json"


def _run_and_print(args, name, target) -> dict:
    animate = ("2d" if args.top_view else True) if args.animate else False
    m = _run_one(name, target, plant=args.plant, t_final=args.t_final, force=args.force, animate=animate)
    if not args.json:
        print(f"{name}: wrote {target}")
        for run_name, c in m.get("controllers", {}).items():
            e = ", ".join(f"{x:.3e}" for x in c["max_abs_error"])
            print(f"  {run_name:20s} max |e| = [{e}]  wall {c.get('wall_time_s', float('nan')):.2f} s")
    return m


def _run_all(args, todo, out) -> dict:
    """Every scenario into ``out/<name>``, under a lock on ``out``; ``out/run_all.json`` lists
    what was asked and what is done, so an interrupted run says which scenarios are missing."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.force:  # refuse before anything runs
        raise UsageError(f"output folder {out} exists and is not empty; pass --force to overwrite "
                         "the scenarios' folders in it")
    results = {}
    with exclusive_lock(out):
        out.mkdir(parents=True, exist_ok=True)
        manifest = {"scenarios": todo, "done": [], "complete": False}
        write_text_atomic(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        for name in todo:
            results[name] = _run_and_print(args, name, out / name)
            manifest["done"].append(name)
            manifest["complete"] = len(manifest["done"]) == len(todo)
            write_text_atomic(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return results


def run(args) -> int:
    names = available()
    is_file = args.scenario.endswith((".yaml", ".yml"))
    if is_file and not Path(args.scenario).is_file():
        raise UsageError(f"scenario file {args.scenario} does not exist")
    if not is_file and args.scenario != "all" and args.scenario not in names:
        raise UsageError(f"unknown scenario {args.scenario!r}; choose from: {', '.join(names)}, all")
    if args.t_final is not None and not (math.isfinite(args.t_final) and args.t_final > 0):
        raise UsageError(f"--t-final must be a finite number > 0 (s), got {args.t_final}")
    if args.scenario == "msd" and (args.plant is not None or args.t_final is not None or args.animate):
        raise UsageError("msd takes neither --plant, --t-final nor --animate")
    if args.top_view and not args.animate:
        raise UsageError("--top-view goes with --animate")
    out = Path(args.out)
    if args.scenario != "all":
        results = {args.scenario: _run_and_print(args, args.scenario, out)}
    else:
        results = _run_all(args, list(names), out)
    if args.json:
        print(json.dumps(results if args.scenario == "all" else results[args.scenario], indent=2))
    return 0


def register(subparsers) -> None:
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser("run", help="run a thesis scenario and write metrics, figures and logs")
    p.add_argument("scenario", help=f"one of: {', '.join(SCENARIOS)}, all; or a scenario YAML file")
    p.add_argument("--out", required=True, help="result folder (written whole, or not at all)")
    p.add_argument("--plant", choices=PLANT_KINDS, default=None,
                   help="plant to simulate (default: the scenario's, MultibodyPlant)")
    p.add_argument("--t-final", type=float, default=None, help="shorter horizon, s (for quick checks)")
    p.add_argument("--force", action="store_true", help="replace an existing result folder")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--animate", action="store_true",
                   help="also write animation.html (a Meshcat replay playable offline) and top-view snapshots")
    p.add_argument("--top-view", action="store_true",
                   help="with --animate: Meshcat's 2-D render mode (orthographic view from above)")
    p.set_defaults(func=run)
