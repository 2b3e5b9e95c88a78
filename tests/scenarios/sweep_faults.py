"""Faults injected into chosen samples of a Monte-Carlo sweep, for the tests of its failure handling.

The sweep's executor offers a hook per sample (``sweep(..., hooks={id: "module:function"})``,
``sweep_executor.task_hook``): the function named is imported in the worker and called with the
task; it returns (edit, on_simulator). The production code knows none of the faults below.

    mc.sweep(out, ..., hooks=faults({3: "integrator", 7: "system_exit"}))
"""

from __future__ import annotations

import os
import signal

import numpy as np


def faults(kinds: dict) -> dict:
    """{sample id: kind} -> the sweep's ``hooks`` {sample id: "tests.scenarios.sweep_faults:kind"}."""
    unknown = sorted(set(kinds.values()) - set(KINDS))
    if unknown:
        raise ValueError(f"unknown fault kinds {unknown}; known: {', '.join(KINDS)}")
    return {i: f"{__name__}:{kind}" for i, kind in kinds.items()}


def _after(t_fault, action):
    """An on_simulator hook installing a monitor that calls ``action(context)`` once t > t_fault."""
    from pydrake.systems.framework import EventStatus

    def hook(sim):
        def monitor(ctx):
            if ctx.get_time() > t_fault:
                action(ctx)
            return EventStatus.Succeeded()
        sim.set_monitor(monitor)
    return hook


def _raise(exc):
    def action(ctx):
        raise exc
    return action


def _poison_state(ctx):
    x = ctx.get_continuous_state_vector().CopyToVector()
    x[:] = np.nan
    ctx.SetContinuousState(x)


def integrator(task):
    """An error-controlled integrator asked for 1e-14 with a 1e-3 s minimum step: it throws."""
    def hook(sim):
        integ = sim.get_mutable_integrator()
        integ.set_fixed_step_mode(False)
        integ.set_target_accuracy(1e-14)
        integ.set_requested_minimum_step_size(1e-3)
        integ.set_throw_on_minimum_step_size_violation(True)
    return None, hook


def system_exit(task):
    """A SystemExit from inside a Drake monitor (as pydrake may raise one)."""
    return None, _after(0.05, _raise(SystemExit("fault injected: SystemExit from a Drake monitor")))


def nan(task):
    """The state turns NaN: the metrics are not finite."""
    return None, _after(0.05, _poison_state)


def crash(task):
    """The worker process dies (as on a segfault), no exception to catch."""
    return None, _after(0.05, lambda ctx: os._exit(70))


def sigkill(task):
    """The worker is killed from outside (the OOM killer, a user's kill -9)."""
    return None, _after(0.05, lambda ctx: os.kill(os.getpid(), signal.SIGKILL))


def singular(task):
    """The thesis arm's path runs through a dynamic singularity (the sweep's check refuses it)."""
    def edit(sc):
        sc.base.trajectory.end = [-3.5, 2.5, 150.0]
    return edit, None


def raise_singular(task):
    """A robot run raises a DynamicSingularityError at t = 0.05 s."""
    from ffsms_drake.systems.controllers import DynamicSingularityError

    return None, _after(0.05, _raise(DynamicSingularityError("dynamic singularity (fault injected)")))


def raise_fpe(task):
    """A run raises a FloatingPointError at t = 0.05 s."""
    return None, _after(0.05, _raise(FloatingPointError("overflow encountered (fault injected)")))


KINDS = ("integrator", "system_exit", "nan", "crash", "sigkill", "singular", "raise_singular", "raise_fpe")
