"""Open-loop runs: a smooth torque profile driving either plant."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Sine

from ffsms_drake.diagrams.plants import make_plant
from ffsms_drake.model.parameters import FFSMSParameters

# A smooth, non-trivial test profile (N m): different frequencies and phases per joint.
DEFAULT_AMPLITUDES = np.array([12.0, 6.0, 2.0])
DEFAULT_FREQUENCIES = np.array([0.9, 1.7, 2.3])  # rad/s
DEFAULT_PHASES = np.array([0.0, 0.6, 1.3])  # rad


@dataclasses.dataclass
class OpenLoopResult:
    """Logged signals of an open-loop run (rows are time samples)."""

    t: np.ndarray
    measured: np.ndarray  # (n, 14)
    state: np.ndarray  # (n, 8)
    tau: np.ndarray  # (n, 3)
    multibody_state: np.ndarray | None  # (n, 12), MultibodyPlant only


def build_open_loop(plant_kind, params, *, h_cm=0.0, amplitudes=DEFAULT_AMPLITUDES,
                    frequencies=DEFAULT_FREQUENCIES, phases=DEFAULT_PHASES, publish_period=0.01):
    """Diagram Sine torques -> plant with loggers. Returns (diagram, handles)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", make_plant(plant_kind, params, h_cm))
    src = builder.AddNamedSystem("torque", Sine(np.asarray(amplitudes, float),
                                                np.asarray(frequencies, float),
                                                np.asarray(phases, float)))
    builder.Connect(src.get_output_port(0), plant.GetInputPort("tau"))
    handles = {"plant": plant, "torque": src}
    handles["log_measured"] = LogVectorOutput(plant.GetOutputPort("measured"), builder, publish_period)
    handles["log_state"] = LogVectorOutput(plant.GetOutputPort("state"), builder, publish_period)
    handles["log_tau"] = LogVectorOutput(src.get_output_port(0), builder, publish_period)
    if plant_kind == "multibody":
        handles["log_mb"] = LogVectorOutput(plant.GetOutputPort("multibody_state"), builder, publish_period)
    return builder.Build(), handles


def simulate_open_loop(*, plant_kind: str, params: FFSMSParameters | None = None,
                       q0=None, qdot0=None, theta0=0.0,
                       h_cm=0.0, t_final=6.0, accuracy=1e-10, integration_scheme="runge_kutta3",
                       publish_period=0.01, **profile) -> OpenLoopResult:
    """Run the open-loop diagram from rest (by default) and return the logs.

    Args:
        plant_kind: "multibody" or "analytic".
        params: true plant parameters (default nominal).
        q0, qdot0, theta0: initial joint angles (rad, default Table 4-1 start), rates (rad/s,
            default rest), base attitude (rad).
        accuracy, integration_scheme: Drake error-controlled integrator settings.
        profile: amplitudes, frequencies, phases of the Sine torque source.
    """
    params = params or FFSMSParameters.nominal()
    q0 = np.radians([45.0, 110.0, 40.0]) if q0 is None else np.asarray(q0, float)
    qdot0 = np.zeros(3) if qdot0 is None else np.asarray(qdot0, float)
    diagram, h = build_open_loop(plant_kind, params, h_cm=h_cm, publish_period=publish_period, **profile)
    sim = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=integration_scheme, accuracy=accuracy,
                                         max_step_size=0.1, use_error_control=True), sim)
    ctx = sim.get_mutable_context()
    h["plant"].set_initial_state(h["plant"].GetMyMutableContextFromRoot(ctx), q0, qdot0, theta0)
    sim.Initialize()
    sim.AdvanceTo(t_final)
    logs = {k: v.FindLog(ctx) for k, v in h.items() if k.startswith("log_")}
    lm = logs["log_measured"]
    return OpenLoopResult(
        t=lm.sample_times(),
        measured=lm.data().T.copy(),
        state=logs["log_state"].data().T.copy(),
        tau=logs["log_tau"].data().T.copy(),
        multibody_state=logs["log_mb"].data().T.copy() if "log_mb" in logs else None,
    )
