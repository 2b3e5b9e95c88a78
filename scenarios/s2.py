"""Scenario 2 of Chapter 5 (driver in ``chapter5``; configuration in ``s2.yaml``)."""

from ffsms_drake.scenarios import chapter5


def run(out_dir, *, plant=None, force=False, t_final=None, animate=False, runs=None) -> dict:
    """Run Scenario 2 and write its results folder (see ``chapter5.run``; ``runs`` picks runs by name)."""
    return chapter5.run("s2", out_dir, plant=plant, force=force, t_final=t_final, animate=animate, runs=runs)
