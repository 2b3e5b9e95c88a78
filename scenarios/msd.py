"""Mass-damper-spring example of thesis Section 3.4 as a Drake diagram.

Plant m x'' + b x' + k x = u (Eq. (3-52)) as a pydrake LinearSystem with
output [x, x']; the Laguerre MPC (systems/laguerre_mpc.py) on the augmented
model of Eq. (3-54) fed with [x - x_d, x']; set-point x_d = 1 m, and in the
constrained run the output limit x <= 1.081 m (e = x - x_d <= 0.081 m).

``simulate`` builds and runs one case and returns the logs; ``run`` writes
Figures 3-4 and 3-5 and metrics.json.
"""


import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import scipy.linalg
import scipy.optimize
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, LinearSystem, LogVectorOutput

from ffsms_drake.common.io import atomic_output_dir
from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.common.yaml_config import load_config as load_checked
from ffsms_drake.mpc.constraints import ConstraintSchedule, Limits
from ffsms_drake.mpc.design import augment, design_laguerre_mpc
from ffsms_drake.systems.laguerre_mpc import QP_STATS_FIELDS, LaguerreMPCController

CONFIG_FILE = Path(__file__).with_name("msd.yaml")


def _default_simulator_config() -> SimulatorConfig:
    return SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-10, max_step_size=1.0 / 1024.0
    )


@dataclass
class MsdConfig:
    """Scenario data (SI units); loaded from msd.yaml.

    Attributes:
        mass (kg), damping (N s/m), stiffness (N/m): Eq. (3-52).
        x_d: set-point (m). x_max: output limit of the constrained run (m).
        u_max: optional symmetric force limit (N) for the constrained run.
        barrier_time: how the output limit reaches u' (s), see
            ``ffsms_drake.mpc.constraints``; None for the thesis's literal chain.
        R, N, Tp (s), p (1/s, None for the dominant LQR pole): MPC design.
        dt: controller sample period (s). t_final: run length (s).
        log_period: logging period (s).
        simulator: integrator settings.
    """

    mass: float = 10.0
    damping: float = 5.0
    stiffness: float = 5.0
    x_d: float = 1.0
    x_max: float = 1.081
    u_max: Optional[float] = None
    barrier_time: Optional[float] = 0.01
    R: float = 1e-6
    N: int = 10
    Tp: float = 10.0
    p: Optional[float] = None
    dt: float = 1.0 / 1024.0
    t_final: float = 10.0
    log_period: float = 1.0 / 1024.0
    simulator: SimulatorConfig = field(default_factory=_default_simulator_config)


    def validate(self) -> None:
        """Raise ConfigError naming the first field out of its domain."""
        for name in ("mass", "x_max", "R", "Tp", "dt", "t_final", "log_period"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {v!r}")
        for name in ("damping", "stiffness"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("u_max", "barrier_time", "p"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be null or a finite number > 0, got {v!r}")
        if not math.isfinite(self.x_d):
            raise ConfigError(f"x_d must be a finite number, got {self.x_d!r}")
        if self.N < 1:
            raise ConfigError(f"N must be >= 1, got {self.N}")


def load_config(filename=CONFIG_FILE) -> MsdConfig:
    """MsdConfig from a YAML file (default: scenarios/msd.yaml), through the checked loader:
    an unknown key, a wrong type or a value out of its domain is named in the error."""
    cfg = load_checked(MsdConfig, filename=filename)
    cfg.validate()
    return cfg


def plant_model(cfg: MsdConfig):
    """(A_m, B_m, C_m) of Eq. (3-53), x_m = [x, x']."""
    A_m = np.array([[0.0, 1.0], [-cfg.stiffness / cfg.mass, -cfg.damping / cfg.mass]])
    B_m = np.array([[0.0], [1.0 / cfg.mass]])
    C_m = np.array([[1.0, 0.0]])
    return A_m, B_m, C_m


def mpc_design(cfg: MsdConfig):
    """The Laguerre MPC design of Section 3.4 on the model of Eq. (3-54), Q = C^T C."""
    A, B, C = augment(*plant_model(cfg))  # Eq. (3-54)
    Q = C.T @ C  # Eq. (3-55)
    return design_laguerre_mpc(A, B, Q, cfg.R, cfg.p, cfg.N, cfg.Tp)  # p = None: the dominant LQR pole


def schedule(cfg: MsdConfig) -> ConstraintSchedule:
    """Output limit e = x - x_d <= x_max - x_d (always on), optional force limit.

    The output limit reaches u' by the rule ``cfg.barrier_time``.
    """
    out = Limits((-math.inf,), (cfg.x_max - cfg.x_d,))
    inp = Limits.symmetric(cfg.u_max) if cfg.u_max is not None else None
    return ConstraintSchedule(input_limits=inp, output_limits=out, barrier_time=cfg.barrier_time)


@dataclass(frozen=True, eq=False)
class MsdRun:
    """Logs of one run.

    Attributes:
        t: sample times (s). x: position (m). xdot: velocity (m/s).
        t_u, u: times (s) and force (N) logged from the controller (the value
            held over the preceding sample period).
        qp_stats: final cumulative controller statistics, by field name.
        constrained: whether the output limit was on.
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    t_u: np.ndarray
    u: np.ndarray
    qp_stats: dict
    constrained: bool


def build_diagram(cfg: MsdConfig, *, constrained: bool, solver: str = "hildreth",
                  on_qp: Callable | None = None):
    """The diagram plant + MPC; returns (diagram, handles) with the loggers."""
    A_m, B_m, _ = plant_model(cfg)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "plant", LinearSystem(A_m, B_m, np.eye(2), np.zeros((2, 1)))
    )
    offset = builder.AddNamedSystem("offset", ConstantVectorSource([-cfg.x_d, 0.0]))
    error = builder.AddNamedSystem("error", Adder(2, 2))
    mpc = builder.AddNamedSystem(
        "mpc",
        LaguerreMPCController(
            mpc_design(cfg),
            dt=cfg.dt,
            schedule=schedule(cfg) if constrained else None,
            solver=solver,
            on_qp=on_qp,
        ),
    )
    builder.Connect(plant.get_output_port(), error.get_input_port(0))
    builder.Connect(offset.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), mpc.GetInputPort("x_m"))
    builder.Connect(mpc.GetOutputPort("u"), plant.get_input_port())
    x_log = LogVectorOutput(plant.get_output_port(), builder, cfg.log_period)
    u_log = LogVectorOutput(mpc.GetOutputPort("u"), builder, cfg.log_period)
    diagram = builder.Build()
    return diagram, dict(plant=plant, mpc=mpc, x_log=x_log, u_log=u_log)


def simulate(*, constrained: bool, config: MsdConfig | None = None,
             t_final: float | None = None, dt: float | None = None,
             log_period: float | None = None, solver: str = "hildreth",
             on_qp: Callable | None = None) -> MsdRun:
    """Run the example from rest at x = 0 and return the logs.

    Args:
        constrained: apply the output limit x <= x_max (and u_max if set).
        config: scenario data (default: scenarios/msd.yaml).
        t_final: run length (s), overrides the config.
        dt: controller sample period (s), overrides the config.
        log_period: logging period (s), overrides the config.
        solver: QP solver of the constrained controller.
        on_qp: QP callback passed to the controller (diagnostics).
    """
    cfg = config if config is not None else load_config()
    over = {k: v for k, v in (("t_final", t_final), ("dt", dt), ("log_period", log_period))
            if v is not None}
    cfg = replace(cfg, **over)
    diagram, h = build_diagram(cfg, constrained=constrained, solver=solver, on_qp=on_qp)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(cfg.simulator, simulator)
    simulator.Initialize()
    simulator.AdvanceTo(cfg.t_final)
    ctx = simulator.get_context()
    xl = h["x_log"].FindLog(ctx)
    ul = h["u_log"].FindLog(ctx)
    stats = h["mpc"].GetOutputPort("qp_stats").Eval(
        h["mpc"].GetMyContextFromRoot(ctx)
    )
    return MsdRun(
        t=xl.sample_times().copy(),
        x=xl.data()[0].copy(),
        xdot=xl.data()[1].copy(),
        t_u=ul.sample_times().copy(),
        u=ul.data()[0].copy(),
        qp_stats={k: int(v) for k, v in zip(QP_STATS_FIELDS, stats)},
        constrained=constrained,
    )


def continuous_peak(cfg: MsdConfig):
    """Peak (t, x) of the continuous-time closed loop x' = (A - B K) x from rest.

    The reference for the sampled runs; found exactly with matrix exponentials
    and a bounded scalar search around the first maximum.
    """
    d = mpc_design(cfg)
    Acl = d.A - d.B @ d.K
    x0 = np.array([0.0, 0.0, -cfg.x_d])  # [x', x'', x - x_d] at rest at x = 0

    def pos(t):
        return cfg.x_d + (scipy.linalg.expm(Acl * t) @ x0)[2]

    ts = np.linspace(0.0, cfg.t_final, 2001)
    vals = np.array([pos(t) for t in ts])
    i = int(np.argmax(vals))
    lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
    res = scipy.optimize.minimize_scalar(lambda t: -pos(t), bounds=(lo, hi),
                                         method="bounded", options={"xatol": 1e-10})
    return float(res.x), float(pos(res.x))


def metrics(cfg: MsdConfig, unc: MsdRun, con: MsdRun) -> dict:
    """Numbers reported in metrics.json."""
    d = mpc_design(cfg)
    t_c, x_c = continuous_peak(cfg)

    def peak(r):
        i = int(np.argmax(r.x))
        return {"x_max_m": float(r.x[i]), "t_at_max_s": float(r.t[i])}

    def force(r):
        i, j = int(np.argmin(r.u)), int(np.argmax(r.u))
        return {"u_min_N": float(r.u[i]), "t_at_u_min_s": float(r.t_u[i]),
                "u_max_N": float(r.u[j]), "t_at_u_max_s": float(r.t_u[j])}

    poles = d.closed_loop_poles()
    return {
        "p": d.p[0],
        "K_mpc": d.K[0].tolist(),
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in poles],
        "continuous_time_peak": {"x_max_m": x_c, "t_at_max_s": t_c},
        "unconstrained": {**peak(unc), **force(unc), "final_error_m": float(unc.x[-1] - cfg.x_d),
                          "qp_stats": unc.qp_stats},
        "constrained": {**peak(con), **force(con), "final_error_m": float(con.x[-1] - cfg.x_d),
                        "x_limit_m": cfg.x_max, "qp_stats": con.qp_stats},
        "dt_s": cfg.dt,
        "t_final_s": cfg.t_final,
    }


def run(out_dir, *, force: bool = False, config: MsdConfig | None = None) -> dict:
    """Run both cases and write fig_3_4_position_error.png, fig_3_5_force.png, metrics.json.

    Args:
        out_dir: result folder, written whole or not at all.
        force: replace an existing folder.
        config: scenario data (default: scenarios/msd.yaml).

    Returns:
        the metrics.
    """
    out = Path(out_dir)
    if out.exists() and not force:
        # Fail before the (seconds-long) runs; atomic_output_dir checks again.
        from ffsms_drake.common.io import OutputExistsError

        raise OutputExistsError(f"output folder {out} exists; pass --force to overwrite it")
    cfg = config if config is not None else load_config()
    unc = simulate(constrained=False, config=cfg)
    con = simulate(constrained=True, config=cfg)
    result = metrics(cfg, unc, con)
    with atomic_output_dir(out, force=force) as tmp:
        _plot(cfg, unc, con, Path(tmp))
        (Path(tmp) / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _plot(cfg: MsdConfig, unc: MsdRun, con: MsdRun, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(unc.t, unc.x, label="unconstrained")
    ax1.plot(con.t, con.x, label="constrained")
    ax1.axhline(cfg.x_max, color="k", ls="--", lw=0.8, label=f"limit {cfg.x_max} m")
    ax1.set_ylabel("position x (m)")
    ax1.legend(loc="center right")
    zoom = ax1.inset_axes([0.42, 0.12, 0.3, 0.5])  # the peak, where the limit acts
    for r in (unc, con):
        zoom.plot(r.t, r.x)
    zoom.axhline(cfg.x_max, color="k", ls="--", lw=0.8)
    zoom.set_xlim(0.8, 1.4)
    zoom.set_ylim(cfg.x_max - 0.03, cfg.x_max + 0.01)
    zoom.grid(True)
    ax1.grid(True)
    ax2.plot(unc.t, unc.x - cfg.x_d, label="unconstrained")
    ax2.plot(con.t, con.x - cfg.x_d, label="constrained")
    ax2.set_ylabel("error x - x_d (m)")
    ax2.set_xlabel("time (s)")
    ax2.grid(True)
    fig.suptitle("Figure 3-4: position and error, mass-damper-spring")
    fig.tight_layout()
    fig.savefig(folder / "fig_3_4_position_error.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(unc.t_u, unc.u, label="unconstrained")
    ax.plot(con.t_u, con.u, label="constrained")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force u (N)")
    ax.grid(True)
    ax.legend()
    fig.suptitle("Figure 3-5: control force, mass-damper-spring")
    fig.tight_layout()
    fig.savefig(folder / "fig_3_5_force.png", dpi=120)
    plt.close(fig)
